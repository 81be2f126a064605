#!/usr/bin/env bash
# Live analysis of a V4L2 camera (a USB frame grabber or endoscope camera), shown on screen.
# Usage: pipelines/capture-v4l2.sh   (SF_DEVICE=/dev/video0, SF_CAPS to pick size and rate)
. "$(dirname "$0")/lib.sh"
CAPS=${SF_CAPS:-"video/x-raw,width=1280,height=720,framerate=50/1"}
SF_CALIBRATION=${SF_CALIBRATION_720:-$SF_TOP/pipelines/endoscope-1280x720.yaml}
SRC=${SF_SOURCE:-"v4l2src device=${SF_DEVICE:-/dev/video0} ! $CAPS"}
SINK=${SF_SINK:-"autovideosink sync=false"}
sf_run "$SRC ! $(sf_analysis) ! detectoverlay ! videoconvert ! $SINK"
