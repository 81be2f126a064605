#!/usr/bin/env bash
# Records annotated video (H.264 in MP4, or Matroska with SF_MUX=matroskamux and a .mkv name)
# with the detections as JSON Lines next to it, from the camera or any source.
# Usage: pipelines/record.sh OUT.mp4   (writes OUT.mp4 and OUT.jsonl)
. "$(dirname "$0")/lib.sh"
OUT=${1:-${SF_OUT:-annotated.mp4}}
MUX=${SF_MUX:-mp4mux}
SRC=${SF_SOURCE:-"decklinkvideosrc mode=1080i50 connection=sdi ! video/x-raw,format=UYVY ! deinterlace"}
sf_run "$SRC ! $(sf_analysis) ! metajson location=${OUT%.*}.jsonl ! detectoverlay ! videoconvert ! \
 x264enc speed-preset=veryfast tune=zerolatency ! h264parse ! $MUX ! filesink location=$OUT"
