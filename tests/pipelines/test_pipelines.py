#!/usr/bin/python3
"""Every script in pipelines/ is parsed, linked and run for a few frames, with the hardware
source replaced by armsynthsrc in the same caps, and the outputs checked: the recording decodes
with the expected frame count and its detections parse; the replay reads that recording back."""
import json
import os
import subprocess
import sys
import tempfile

import gi

gi.require_version("Gst", "1.0")
from gi.repository import Gst  # noqa: E402

SRC = os.environ.get("SF_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
PIPES = os.path.join(SRC, "pipelines")
N = 6
W, H = 320, 180


def describe(script, env, *args):
    e = dict(os.environ, SF_PRINT="1", **env)
    out = subprocess.run(["bash", os.path.join(PIPES, script), *args], env=e, check=True,
                         stdout=subprocess.PIPE, text=True).stdout.strip()
    assert out, f"{script} printed no pipeline"
    return out


def run(desc, timeout_s=120):
    pipe = Gst.parse_launch(desc)
    pipe.set_state(Gst.State.PLAYING)
    msg = pipe.get_bus().timed_pop_filtered(timeout_s * Gst.SECOND,
                                            Gst.MessageType.EOS | Gst.MessageType.ERROR)
    pipe.set_state(Gst.State.NULL)
    assert msg is not None, f"timed out: {desc}"
    if msg.type == Gst.MessageType.ERROR:
        err, dbg = msg.parse_error()
        raise AssertionError(f"{err.message} ({dbg}) in: {desc}")


def count_frames(path):
    pipe = Gst.parse_launch(f"filesrc location={path} ! decodebin ! fakesink name=s sync=false")
    n = [0]
    pipe.get_by_name("s").get_static_pad("sink").add_probe(
        Gst.PadProbeType.BUFFER, lambda *_: (n.__setitem__(0, n[0] + 1), Gst.PadProbeReturn.OK)[1])
    pipe.set_state(Gst.State.PLAYING)
    msg = pipe.get_bus().timed_pop_filtered(60 * Gst.SECOND,
                                            Gst.MessageType.EOS | Gst.MessageType.ERROR)
    pipe.set_state(Gst.State.NULL)
    assert msg and msg.type == Gst.MessageType.EOS, "recording does not decode"
    return n[0]


def main():
    Gst.init(None)
    tmp = tempfile.mkdtemp(prefix="sf-pipelines-")
    cal = os.path.join(tmp, "cal.yaml")
    with open(cal, "w") as f:
        f.write("%YAML:1.0\n---\nimage_width: 320\nimage_height: 180\n"
                "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                "   data: [ 228.5, 0., 159.5, 0., 228.5, 89.5, 0., 0., 1. ]\n")
    tree, tracker, control = (os.path.join(tmp, n) for n in ("tree.json", "tracker.jsonl",
                                                              "control.jsonl"))
    # The side streams the chain scripts read, from the same synthetic scene.
    run(f"armsynthsrc num-buffers={2 * N} tree-location={tree} tracker-location={tracker} "
        f"control-location={control} ! video/x-raw,width={W},height={H} ! fakesink")
    common = {"SF_CALIBRATION": cal, "SF_CALIBRATION_720": cal, "SF_TREE": tree,
              "SF_CONTROL": f"file://{control}", "SF_SINK": "fakesink"}
    synth = f"armsynthsrc num-buffers={N}"
    cases = [
        ("capture-decklink.sh",
         f"{synth} ! video/x-raw,format=UYVY,width={W},height={H},framerate=50/1"),
        ("capture-v4l2.sh", f"{synth} ! video/x-raw,width={W},height={H},framerate=50/1"),
        # An MJPEG camera: jpegdec's full-range, jpeg-sited I420 reaches ringdetect in place.
        ("capture-v4l2.sh", f"{synth} ! video/x-raw,width={W},height={H},framerate=50/1 ! "
                            "jpegenc ! jpegdec"),
        ("hdr-capture.sh",
         f"{synth} exposure-mode=alternate ! video/x-raw,width={W},height={H},framerate=50/1"),
        ("full-chain.sh", f"{synth} ! video/x-raw,format=UYVY,width={W},height={H}"),
    ]
    for script, source in cases:
        desc = describe(script, dict(common, SF_SOURCE=source))
        run(desc)
        print(f"ok {script}")

    out = os.path.join(tmp, "rec.mp4")
    desc = describe("record.sh", dict(common, SF_SOURCE=f"{synth} ! video/x-raw,width={W},"
                                      f"height={H},framerate=50/1"), out)
    run(desc)
    frames = count_frames(out)
    assert frames == N, f"recording has {frames} frames, expected {N}"
    lines = [json.loads(l) for l in open(os.path.join(tmp, "rec.jsonl"))]
    assert len(lines) == N and all(l["schema_version"] == 1 for l in lines), lines[:1]
    # Registration ran on every frame (at this size the rings are too small for a pose, so the
    # status may say so, but it must be one of the documented ones, never "none").
    valid = {"ok", "no-tracker-data", "stale", "out-of-volume", "gap", "future", "no-pose"}
    assert all(l["detections"]["registration"]["status"] in valid for l in lines), lines[0]
    print("ok record.sh")

    desc = describe("replay.sh", common, out)
    run(desc)
    print("ok replay.sh")
    print("all pipelines ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
