#!/usr/bin/python3
"""Alarm-delay benchmark of the whole observer (issue 9): a scripted deviation seen through the
real detectors.

armsynthsrc renders the false-alarm benchmark's scene (seed 1, sensor noise, highlights, arm and
camera moving) with one scripted external-force deviation of the arm (default 5 mm at the tip,
from 2 s to 4 s, and from 1 s to 2 s in a second run: the arm's pose, and so how well the tip
ring is seen, differs). The frames go through despecular ! svmdetect ! ringdetect ! framexform
and six deviationsinks with the issue's limits (acceptable 2 mm, unacceptable 4 mm): smoothing 1
and 3, each with the default uncertainty margin (1 sigma), with 2 sigma and with the margin off.
The true
deviation per frame comes from the renderer's truth (actual minus commanded connector
positions). Per sink it prints the first frame whose true deviation reaches `unacceptable`
(frame k), the first alarm at or after it and the delay in frames, the fraction of the frames
with a true deviation >= unacceptable that were in alarm, and alarm frames outside the
deviation (false alarms). The issue's goal for exact inputs: alarm at k, k + 1 with smoothing.

Usage: bench_alarm_delay.py [--windows 2:4,1:2] [--perturbation-mm 5]
                            [--width 1920 --height 1080] [--seed 1] [--out DIR]
"""
import argparse
import json
import math
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
# the false-alarm benchmark's set-up: Gst, the StiffFlop typelib (None without it), demo
# (pipelines/demo.py: write_calibration, run) and the probed pipeline run
from bench_false_alarms import Gst, StiffFlop, demo, run_probed  # noqa: E402

UNACCEPTABLE = 4.0
DEFAULT_MARGIN = 1.0  # deviationsink's default uncertainty-margin
# (smoothing, uncertainty-margin)
SINKS = [(1, 1.0), (3, 1.0), (1, 2.0), (3, 2.0), (1, 0.0), (3, 0.0)]


def true_deviation(frame_json):
    """Largest |actual - commanded| over the truth's connectors (mm), or None without truth."""
    fr = json.loads(frame_json)
    cs = (fr.get("truth") or {}).get("connectors") or []
    best = None
    for c in cs:
        a, m = c.get("actual"), c.get("commanded")
        if not a or not m or any(x is None for x in a + m):
            continue
        d = math.sqrt(sum((x - y) ** 2 for x, y in zip(a, m)))
        best = d if best is None else max(best, d)
    return best


def run_window(args, start, end, out):
    """One scripted deviation from `start` to `end` s; prints its table, returns (ok, error)."""
    os.makedirs(out, exist_ok=True)
    w, h, fps = args.width, args.height, args.fps
    n = int(round((end + 1.0) * fps))  # one second after the deviation to see it end
    cal = os.path.join(out, f"endoscope-{w}x{h}.yaml")
    demo.write_calibration(cal, w, h)
    tracker, control, tree = (os.path.join(out, f)
                              for f in ("tracker.jsonl", "control.jsonl", "tree.json"))
    scene = (f"armsynthsrc num-buffers={n} seed={args.seed} noise={args.noise} animate=true "
             f"perturbation-mm={args.perturbation_mm} perturbation-start={start} "
             f"perturbation-end={end}")
    print(f"scripted deviation {args.perturbation_mm} mm from {start} s to {end} s, {n} frames")
    err = demo.run(f"{scene} tracker-location={tracker} control-location={control} "
                   f"tree-location={tree} ! video/x-raw,width=64,height=36,framerate={fps}/1 ! "
                   f"fakesink sync=false")
    if err:
        return False, f"side streams: {err}"
    limits = f"acceptable=2 unacceptable={UNACCEPTABLE}"
    q = "queue max-size-buffers=4"
    logs = [os.path.join(out, f"deviation-s{s}-m{m:g}.jsonl") for s, m in SINKS]
    branches = "".join(
        f"t. ! {q} ! deviationsink {'name=dev ' if i == 0 else ''}control=file://{control} "
        f"{limits} smoothing={s} uncertainty-margin={m} location={logs[i]} sync=false "
        for i, (s, m) in enumerate(SINKS))
    desc = (f"{scene} calibration={cal} ! video/x-raw,width={w},height={h},framerate={fps}/1 ! "
            f"despecular ! svmdetect calibration={cal} ! ringdetect calibration={cal} ! "
            f"framexform name=fx config={tree} ! tee name=t {branches}")
    truth = []
    err = run_probed(desc, n, lambda j: truth.append(true_deviation(j)))
    if err:
        return False, f"analysis: {err}"

    over = [i for i, d in enumerate(truth) if d is not None and d >= UNACCEPTABLE - 1e-9]
    if not over:
        return False, "the true deviation never reaches unacceptable: nothing to measure"
    k = over[0]
    deviated = set(over)
    # frames where the true deviation is above acceptable but under unacceptable are neither
    # required nor false alarms
    grey = {i for i, d in enumerate(truth) if d is not None and 2.0 < d < UNACCEPTABLE}
    print(f"true deviation >= {UNACCEPTABLE} mm: frames {k}-{over[-1]} ({len(over)} frames); "
          f"max true deviation {max(d for d in truth if d is not None):.2f} mm\n")
    print("| smoothing | uncertainty margin | first alarm | delay (frames) | "
          "deviated frames in alarm | false alarm frames |")
    print("|---|---|---|---|---|---|")
    ok = True
    for (s, m), path in zip(SINKS, logs):
        rows = [json.loads(line) for line in open(path)]
        alarms = [i for i, r in enumerate(rows) if r["status"] == "alarm"]
        first = next((i for i in alarms if i >= k), None)
        caught = sum(1 for i in alarms if i in deviated)
        false = sum(1 for i in alarms if i not in deviated and i not in grey and
                    not (i > over[-1] and i <= over[-1] + s))  # a smoothed alarm ends late
        delay = first - k if first is not None else None
        print(f"| {s} | {m:g}{' (default)' if m == DEFAULT_MARGIN else ''} | "
              f"{first if first is not None else 'none'} | "
              f"{delay if delay is not None else '-'} | {caught}/{len(over)} | {false} |")
        if m == DEFAULT_MARGIN and (delay is None or delay > (s - 1) // 2):
            ok = False
    print()
    return ok, ""


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--windows", default="2:4,1:2",
                    help="scripted deviations start:end (s), one run each")
    ap.add_argument("--perturbation-mm", type=float, default=5.0)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--fps", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--noise", type=float, default=2.0)
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    Gst.init(None)
    if StiffFlop is None:
        print("the StiffFlop typelib is needed for the truth (GI_TYPELIB_PATH)", file=sys.stderr)
        return 2
    out = args.out or tempfile.mkdtemp(prefix="sf-alarm-delay-")
    print(f"alarm-delay benchmark: armsynthsrc (seed {args.seed}, noise {args.noise} DN, "
          f"highlights on, animated), {args.width}x{args.height}@{args.fps}; acceptable 2 mm, "
          f"unacceptable {UNACCEPTABLE} mm\n")
    t0 = time.monotonic()
    ok = True
    for i, win in enumerate(args.windows.split(",")):
        start, end = (float(x) for x in win.split(":"))
        good, err = run_window(args, start, end, os.path.join(out, f"window{i}"))
        if err:
            print(f"error ({err})", file=sys.stderr)
            return 2
        ok &= good
    print(f"{time.monotonic() - t0:.1f} s; goal: alarm at frame k (k + 1 with smoothing 3) with "
          f"the default margin ({DEFAULT_MARGIN:g}) in every window: "
          f"{'met' if ok else 'MISSED'}; logs in {out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
