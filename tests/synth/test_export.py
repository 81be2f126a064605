#!/usr/bin/python3
"""sf-synth-export writes a complete 20-frame dataset (randomised scenes) that reads back."""
import json
import os
import subprocess
import sys
import tempfile

import cv2

tool = sys.argv[1]
with tempfile.TemporaryDirectory() as d:
    out = os.path.join(d, "ds")
    r = subprocess.run([tool, "-o", out, "-n", "20", "-W", "320", "-H", "180", "--randomize",
                        "--scene-frames", "10", "--seed", "4"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "20/20 frames" in r.stderr, "no progress bar: " + r.stderr
    for sub in ("frames", "masks", "diffuse"):
        files = sorted(os.listdir(os.path.join(out, sub)))
        assert files == ["%06d.png" % i for i in range(20)], (sub, files)
    img = cv2.imread(os.path.join(out, "frames", "000007.png"))
    mask = cv2.imread(os.path.join(out, "masks", "000007.png"), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (180, 320, 3) and mask.shape == (180, 320)
    assert set(mask.flatten()) <= {0, 255}
    truth = [json.loads(l) for l in open(os.path.join(out, "truth.jsonl"))]
    assert len(truth) == 20
    for i, t in enumerate(truth):
        assert t["frame"] == i and t["truth"]["frame_number"] == i
        assert abs(t["running_time"] - i * 20000000) <= 1
        assert t["truth"]["arm_pixel_count"] == int((cv2.imread(
            os.path.join(out, "masks", "%06d.png" % i), cv2.IMREAD_GRAYSCALE) > 0).sum())
    # Two randomised scenes: different arm set-ups (segment counts or diameters).
    assert os.path.exists(os.path.join(out, "scenes", "0000.json"))
    assert os.path.exists(os.path.join(out, "scenes", "0001.json"))
    s0 = json.load(open(os.path.join(out, "scenes", "0000.json")))
    s1 = json.load(open(os.path.join(out, "scenes", "0001.json")))
    assert s0["arm"] != s1["arm"]
    tracker = [json.loads(l) for l in open(os.path.join(out, "tracker.jsonl"))]
    assert len(tracker) == 40 and tracker[2]["name"] == "endoscope_locator"
    assert abs(tracker[2]["time"] - 0.02) < 1e-9
    control = [json.loads(l) for l in open(os.path.join(out, "control.jsonl"))]
    assert control[0]["name"] == "connector0" and control[0]["parent"] == "sf_base"
    tree = json.load(open(os.path.join(out, "tree.json")))
    assert tree["moving"][0]["source"].startswith("file:///")
    # Bad arguments and bad scene files are reported, not crashed on.
    r = subprocess.run([tool, "-n", "3"], capture_output=True, text=True)
    assert r.returncode == 2 and "--output" in r.stderr
    bad = os.path.join(d, "bad.json")
    open(bad, "w").write('{"arm": {"ring_width": "wide"}}')
    r = subprocess.run([tool, "-o", out, "-s", bad], capture_output=True, text=True)
    assert r.returncode == 1 and "arm.ring_width" in r.stderr, r.stderr
print("dataset ok")
