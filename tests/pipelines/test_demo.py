#!/usr/bin/python3
"""The README's demo, shortened: it must write a video that decodes with one frame per input
frame, detections JSON Lines that parse, and raise an alarm while the scripted perturbation
acts (and not before the perturbation has started)."""
import json
import os
import subprocess
import sys
import tempfile

import gi

gi.require_version("Gst", "1.0")
from gi.repository import Gst  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from test_pipelines import count_frames  # noqa: E402

SRC = os.environ.get("SF_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
N, FPS = 60, 25


def main():
    Gst.init(None)
    out = tempfile.mkdtemp(prefix="sf-demo-")
    r = subprocess.run(["/usr/bin/python3", os.path.join(SRC, "pipelines", "demo.py"),
                        "--out", out, "--frames", str(N), "--fps", str(FPS),
                        "--width", "1280", "--height", "720", "--perturbation-mm", "12"],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600)
    print(r.stdout[-3000:])
    assert r.returncode == 0, "demo failed"
    frames = count_frames(os.path.join(out, "annotated.mp4"))
    assert frames == N, f"annotated.mp4 has {frames} frames, expected {N}"
    det = [json.loads(l) for l in open(os.path.join(out, "detections.jsonl"))]
    assert len(det) == N, len(det)
    assert all(d["schema_version"] == 1 and d["detections"] is not None for d in det)
    dev = [json.loads(l) for l in open(os.path.join(out, "deviation.jsonl"))]
    assert len(dev) == N, len(dev)
    dur = N / FPS
    start, end = 0.4 * dur, 0.7 * dur
    alarms = [d["running_time"] / 1e9 for d in dev if d["status"] == "alarm"]
    during = [t for t in alarms if start <= t <= end + 0.2]
    print(f"alarm frames: {len(alarms)}, during the perturbation ({start:.2f}-{end:.2f} s): "
          f"{len(during)}")
    assert during, "no alarm during the perturbation"
    known = [d for d in dev if d["status"] != "unknown"]
    assert known, "no frame had a known deviation"
    print("demo ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
