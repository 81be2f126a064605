#!/usr/bin/env bash
# Two-exposure HDR capture: a camera alternating long and short exposures in one stream is
# merged by hdrmerge (half the input rate), then analysed and shown.
# Usage: pipelines/hdr-capture.sh   (SF_DEVICE=/dev/video0; the camera must alternate exposures)
. "$(dirname "$0")/lib.sh"
SRC=${SF_SOURCE:-"v4l2src device=${SF_DEVICE:-/dev/video0} ! video/x-raw,width=1920,height=1080,framerate=50/1"}
SINK=${SF_SINK:-"autovideosink sync=false"}
sf_run "$SRC ! videoconvert ! hdrmerge mode=alternating ! $(sf_analysis) ! detectoverlay ! videoconvert ! $SINK"
