#!/usr/bin/env bash
# The whole observer on a live camera: detection, registration with the tracker poses of the
# tree configuration, and the deviation from the control model, posted on the bus as
# stiffflop-deviation messages (gst-launch -m prints them) and shown in the overlay.
# Usage: pipelines/full-chain.sh   (SF_TREE=tree.json, SF_CONTROL=udp://127.0.0.1:5006)
. "$(dirname "$0")/lib.sh"
SRC=${SF_SOURCE:-"decklinkvideosrc mode=1080i50 connection=sdi ! video/x-raw,format=UYVY ! deinterlace"}
SINK=${SF_SINK:-"autovideosink sync=false"}
LIMITS="acceptable=${SF_ACCEPTABLE:-2} unacceptable=${SF_UNACCEPTABLE:-4}"
sf_run "$SRC ! $(sf_analysis) ! tee name=t \
 t. ! queue ! deviationsink control=$SF_CONTROL $LIMITS \
 t. ! queue ! detectoverlay control=$SF_CONTROL $LIMITS ! videoconvert ! $SINK"
