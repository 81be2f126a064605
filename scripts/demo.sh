#!/usr/bin/env bash
# The main job: installs and builds (scripts/setup.sh), then runs the demo on the built-in
# synthetic scene (pipelines/demo.py): out/annotated.mp4 (overlay beside the 3-D view),
# out/detections.jsonl, out/deviation.jsonl, and the warning level changes on the terminal.
# Options are passed on to pipelines/demo.py (e.g. --frames 500, --width 1280 --height 720).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
BUILD=${SF_BUILD_DIR:-build}
export GST_PLUGIN_PATH_1_0="$PWD/$BUILD/gst"
export GST_REGISTRY_1_0="$PWD/$BUILD/demo-registry.bin"
export LD_LIBRARY_PATH="$PWD/$BUILD/gst/meta${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
exec /usr/bin/python3 pipelines/demo.py --out out "$@"
