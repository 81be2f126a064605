#!/usr/bin/env bash
# Live analysis of a DeckLink capture (1080i50 UYVY over SDI), deinterlaced, shown on screen.
# Usage: pipelines/capture-decklink.sh        (SF_DEVICE=N selects the card, default 0)
# Needs gstreamer1.0-plugins-bad's decklink element and Blackmagic's driver.
. "$(dirname "$0")/lib.sh"
SRC=${SF_SOURCE:-"decklinkvideosrc device-number=${SF_DEVICE:-0} mode=1080i50 connection=sdi video-format=8bit-yuv ! video/x-raw,format=UYVY,width=1920,height=1080"}
SINK=${SF_SINK:-"autovideosink sync=false"}
sf_run "$SRC ! deinterlace ! $(sf_analysis) ! detectoverlay ! videoconvert ! $SINK"
