#!/usr/bin/env bash
# The main job: installs and builds (scripts/setup.sh), then runs the demo pipeline on the
# built-in synthetic scene and writes out/annotated.mp4 and out/detections.jsonl.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
BUILD=${SF_BUILD_DIR:-build}
FRAMES=${SF_DEMO_FRAMES:-500}
export GST_PLUGIN_PATH_1_0="$PWD/$BUILD/gst"
export GST_REGISTRY_1_0="$PWD/$BUILD/demo-registry.bin"
export LD_LIBRARY_PATH="$PWD/$BUILD/gst/meta${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
mkdir -p out
have() { gst-inspect-1.0 "$1" >/dev/null 2>&1; }

if have armsynthsrc; then
  SRC="armsynthsrc num-buffers=$FRAMES"
else
  SRC="videotestsrc num-buffers=$FRAMES pattern=ball"
fi
CHAIN=""
for e in despecular svmdetect ringdetect; do
  have "$e" && CHAIN="$CHAIN ! $e"
done
OVERLAY=""
have detectoverlay && OVERLAY="! detectoverlay"

echo "== running the demo: $FRAMES frames of 1280x720@50 -> out/annotated.mp4, out/detections.jsonl"
gst-launch-1.0 -e $SRC ! video/x-raw,width=1280,height=720,framerate=50/1 ! videoconvert \
  $CHAIN ! metajson location=out/detections.jsonl $OVERLAY ! videoconvert ! \
  x264enc speed-preset=ultrafast tune=zerolatency ! mp4mux ! filesink location=out/annotated.mp4
echo "== wrote out/annotated.mp4 and out/detections.jsonl ($(wc -l < out/detections.jsonl) frames)"
