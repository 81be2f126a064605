#!/usr/bin/env bash
# Live analysis of a V4L2 camera (a USB frame grabber or endoscope camera), shown on screen.
# Usage: pipelines/capture-v4l2.sh   (SF_DEVICE=/dev/video0, SF_CAPS to pick size and rate)
# An MJPEG camera (most USB cameras at 720p and above): SF_MJPEG=1 decodes it with jpegdec, whose
# full-range I420 with centred chroma ringdetect reads in place, as the caps say.
. "$(dirname "$0")/lib.sh"
if [ -n "${SF_MJPEG:-}" ]; then
  CAPS=${SF_CAPS:-"image/jpeg,width=1280,height=720,framerate=30/1"}
  DECODE=" ! jpegdec"
else
  CAPS=${SF_CAPS:-"video/x-raw,width=1280,height=720,framerate=50/1"}
  DECODE=""
fi
SF_CALIBRATION=${SF_CALIBRATION_720:-$SF_TOP/pipelines/endoscope-1280x720.yaml}
SRC=${SF_SOURCE:-"v4l2src device=${SF_DEVICE:-/dev/video0} ! $CAPS$DECODE"}
SINK=${SF_SINK:-"autovideosink sync=false"}
sf_run "$SRC ! $(sf_analysis) ! detectoverlay ! videoconvert ! $SINK"
