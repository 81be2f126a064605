#!/usr/bin/python3
"""Runs pipelines/deviation_monitor.py on a small pipeline (sfmetatest ring, static tree,
control model with a scripted 3 mm deviation from 0.4 s) and checks that it prints the level as
it changes and reacts to the threshold change it makes at 0.8 s."""
import os
import re
import subprocess
import sys
import tempfile

src = os.environ["SF_SOURCE_DIR"]
tmp = tempfile.mkdtemp(prefix="sf-example-")
tree = os.path.join(tmp, "tree.json")
control = os.path.join(tmp, "control.jsonl")
with open(tree, "w") as f:
    f.write('{"static": [{"parent": "sf_base", "child": "camera", "position": [0, 0, 0], '
            '"quaternion": [1, 0, 0, 0]}]}\n')
with open(control, "w") as f:
    for i in range(0, 200):
        t = i * 0.01
        z = 60.0 if t < 0.4 else 63.0  # the sfmetatest ring is at camera (0, 0, 60)
        f.write('{"name": "connector0", "parent": "sf_base", "time": %.3f, '
                '"position": [0, 0, %.1f], "quaternion": [1, 0, 0, 0]}\n' % (t, z))

pipeline = (
    "videotestsrc num-buffers=60 ! video/x-raw,width=64,height=48,framerate=50/1 ! sfmetatest ! "
    f"framexform config={tree} ! deviationsink name=dev control=file://{control} "
    "acceptable=1 unacceptable=5"
)
p = subprocess.run([sys.executable, os.path.join(src, "pipelines", "deviation_monitor.py"),
                    "--pipeline", pipeline, "--set", "0.8:unacceptable=2.5"],
                   capture_output=True, text=True, timeout=60)
print(p.stdout)
print(p.stderr, file=sys.stderr)
assert p.returncode == 0, p.returncode
lines = [l for l in p.stdout.splitlines() if l.startswith("t=")]
levels = [(float(m.group(1)), float(m.group(2)), m.group(3)) for m in
          (re.match(r"t=(\S+) level=(\S+) status=(\S+)", l) for l in lines) if m]
# ok at 0 first, then warning at 0.5 (3 mm between 1 and 5), then alarm after the change
assert levels[0][1] == 0.0 and levels[0][2] == "ok", levels
assert any(abs(l - 0.5) < 1e-3 and s == "warning" and 0.39 <= t < 0.8 for t, l, s in levels), levels
set_line = [l for l in lines if "set unacceptable=2.5" in l]
assert set_line, lines
t_set = float(set_line[0].split()[0][2:])
assert any(l == 1.0 and s == "alarm" and t >= t_set for t, l, s in levels), levels
assert any(l.startswith("WARNING from dev: Deviation alarm") for l in p.stdout.splitlines())
print("example: ok")
