#!/usr/bin/env bash
# Analysis of a recording (any container/codec decodebin knows), shown on screen.
# Usage: pipelines/replay.sh FILE
. "$(dirname "$0")/lib.sh"
FILE=${1:-${SF_FILE:-}}
if [ -z "${SF_SOURCE:-}" ] && [ -z "$FILE" ]; then
  echo "usage: $0 FILE" >&2
  exit 2
fi
SRC=${SF_SOURCE:-"filesrc location=$FILE ! decodebin"}
SINK=${SF_SINK:-"autovideosink"}
sf_run "$SRC ! $(sf_analysis) ! detectoverlay ! videoconvert ! $SINK"
