# Shared by the pipeline scripts (sourced, not run).
# - Uses the build tree's plugin when run from a checkout (unless SF_INSTALLED=1).
# - SF_SOURCE replaces the capture source (tests use armsynthsrc/videotestsrc with the same caps),
#   SF_SINK the final sink, and SF_PRINT=1 prints the pipeline instead of running it.
SF_TOP=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ -z "${SF_INSTALLED:-}" ] && [ -d "$SF_TOP/build/gst" ]; then
  export GST_PLUGIN_PATH_1_0="$SF_TOP/build/gst${GST_PLUGIN_PATH_1_0:+:$GST_PLUGIN_PATH_1_0}"
  export LD_LIBRARY_PATH="$SF_TOP/build/gst/meta${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
fi
# Example configuration shipped next to the scripts (override with the variables).
SF_CALIBRATION=${SF_CALIBRATION:-$SF_TOP/pipelines/endoscope-1920x1080.yaml}
SF_TREE=${SF_TREE:-$SF_TOP/pipelines/tree-live.json}
SF_CONTROL=${SF_CONTROL:-udp://127.0.0.1:5006}

# The analysis chain: ring detection on the camera's own frames, then specular removal and arm
# detection on RGB, registration. ringdetect reads UYVY/YUY2/I420/NV12 in place (the first
# videoconvert passes those through and converts anything else): on the benchmark that is more
# accurate than after videoconvert's RGB conversion (docs/ringdetect.md, fourteenth session), and
# despecular does not change which rings are found (docs/despecular.md).
sf_analysis() {
  printf '%s' "videoconvert ! ringdetect calibration=$SF_CALIBRATION ! videoconvert ! " \
    "despecular ! svmdetect calibration=$SF_CALIBRATION ! framexform config=$SF_TREE"
}

sf_run() {
  if [ -n "${SF_PRINT:-}" ]; then
    printf '%s\n' "$1"
  else
    set -f  # the description is split on spaces, never globbed
    # shellcheck disable=SC2086
    exec gst-launch-1.0 -e $1
  fi
}
