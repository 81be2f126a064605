#!/usr/bin/python3
"""False-alarm benchmark of the whole observer (issue 9): an unperturbed armsynthsrc scene.

armsynthsrc renders an animated, unperturbed scene (sensor noise, specular highlights, arm and
camera moving) with its tracker and control-model side streams; the frames go through the real
detectors (despecular ! svmdetect ! ringdetect ! framexform) and two deviationsinks with the
issue's limits (acceptable 2 mm, unacceptable 4 mm), one without and one with smoothing. Any
alarm is a false alarm, since the arm follows the commanded shape exactly. Prints a table of
statuses, alarm episodes, the false-alarm rate and the distribution of the worst deviation, and
exits with 1 if the smoothed sink raised an alarm (the goal: none in 10,000 frames).

The side streams do not depend on the image size (checked: identical files at 1920x1080 and
160x90), so the first pass renders them at 64x36 to save time.

Usage: bench_false_alarms.py [--frames 10000] [--width 1920 --height 1080] [--seed 1]
                             [--out DIR] [--noise 2]
"""
import argparse
import json
import math
import os
import sys
import tempfile
import time

import gi

gi.require_version("Gst", "1.0")
from gi.repository import Gst  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "pipelines"))
import demo  # noqa: E402  (write_calibration, run)


def percentile(sorted_vals, p):
    if not sorted_vals:
        return float("nan")
    k = min(len(sorted_vals) - 1, max(0, int(math.ceil(p / 100.0 * len(sorted_vals))) - 1))
    return sorted_vals[k]


def analyse(path, fps):
    rows = [json.loads(line) for line in open(path)]
    counts = {}
    reasons = {}
    episodes = 0
    longest = 0
    run_len = 0
    prev = None
    first_alarm = None
    devs = []
    conn_devs = []
    for i, r in enumerate(rows):
        st = r["status"]
        counts[st] = counts.get(st, 0) + 1
        if st == "unknown":
            reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
        if st == "alarm":
            run_len += 1
            longest = max(longest, run_len)
            if prev != "alarm":
                episodes += 1
                if first_alarm is None:
                    first_alarm = i
        else:
            run_len = 0
        prev = st
        d = r.get("max_deviation_mm")
        if st != "unknown" and d is not None:
            devs.append(d)
        for c in r.get("connectors", []):
            if c.get("deviation_mm") is not None:
                conn_devs.append(c["deviation_mm"])
    devs.sort()
    conn_devs.sort()
    return {
        "frames": len(rows), "counts": counts, "reasons": reasons, "episodes": episodes,
        "longest": longest, "first_alarm": first_alarm, "devs": devs, "conn": conn_devs,
        "hours": len(rows) / fps / 3600.0,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=10000)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--fps", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--noise", type=float, default=2.0)
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    Gst.init(None)

    out = args.out or tempfile.mkdtemp(prefix="sf-false-alarms-")
    os.makedirs(out, exist_ok=True)
    w, h, n, fps = args.width, args.height, args.frames, args.fps
    cal = os.path.join(out, f"endoscope-{w}x{h}.yaml")
    demo.write_calibration(cal, w, h)
    tracker, control, tree = (os.path.join(out, f)
                              for f in ("tracker.jsonl", "control.jsonl", "tree.json"))
    scene = f"armsynthsrc num-buffers={n} seed={args.seed} noise={args.noise} animate=true"

    print(f"false-alarm benchmark: {n} frames of an unperturbed armsynthsrc scene "
          f"(seed {args.seed}, noise {args.noise} DN, highlights on, animated), {w}x{h}@{fps}")
    t0 = time.monotonic()
    err = demo.run(f"{scene} tracker-location={tracker} control-location={control} "
                   f"tree-location={tree} ! video/x-raw,width=64,height=36,framerate={fps}/1 ! "
                   f"fakesink sync=false")
    if err:
        print(f"error (side streams): {err}", file=sys.stderr)
        return 2
    t_side = time.monotonic() - t0

    limits = "acceptable=2 unacceptable=4"
    logs = {s: os.path.join(out, f"deviation-smoothing{s}.jsonl") for s in (1, 3)}
    q = "queue max-size-buffers=4"
    desc = (f"{scene} calibration={cal} ! video/x-raw,width={w},height={h},framerate={fps}/1 ! "
            f"despecular ! svmdetect calibration={cal} ! ringdetect calibration={cal} ! "
            f"framexform config={tree} ! tee name=t "
            f"t. ! {q} ! deviationsink name=dev control=file://{control} {limits} smoothing=1 "
            f"location={logs[1]} sync=false "
            f"t. ! {q} ! deviationsink control=file://{control} {limits} smoothing=3 "
            f"location={logs[3]} sync=false")
    t1 = time.monotonic()
    err = demo.run(desc, progress_total=n if sys.stderr.isatty() else 0, progress_sink="dev")
    if err:
        print(f"error (analysis): {err}", file=sys.stderr)
        return 2
    t_ana = time.monotonic() - t1

    print(f"side streams {t_side:.1f} s; analysis {t_ana:.1f} s "
          f"({n / t_ana:.1f} frames/s wall, whole chain, this machine's load included)\n")
    print("| deviationsink | frames | ok | warning | alarm | unknown | alarm episodes | "
          "longest alarm (frames) | false alarms per hour at %d fps |" % fps)
    print("|---|---|---|---|---|---|---|---|---|")
    res = {}
    for s in (1, 3):
        a = analyse(logs[s], fps)
        res[s] = a
        c = a["counts"]
        print(f"| smoothing {s} | {a['frames']} | {c.get('ok', 0)} | {c.get('warning', 0)} | "
              f"{c.get('alarm', 0)} | {c.get('unknown', 0)} | {a['episodes']} | {a['longest']} | "
              f"{a['episodes'] / a['hours']:.1f} |")
    print("\nworst-connector deviation per decided frame (mm; smoothing 1), and per connector:")
    print("| set | n | median | 95 % | 99 % | 99.9 % | max |")
    print("|---|---|---|---|---|---|---|")
    for name, vals in (("worst per frame", res[1]["devs"]), ("every connector", res[1]["conn"])):
        print(f"| {name} | {len(vals)} | {percentile(vals, 50):.2f} | {percentile(vals, 95):.2f} | "
              f"{percentile(vals, 99):.2f} | {percentile(vals, 99.9):.2f} | "
              f"{(vals[-1] if vals else float('nan')):.2f} |")
    if res[1]["reasons"]:
        print("\nunknown decisions by reason (smoothing 1):")
        for k, v in sorted(res[1]["reasons"].items(), key=lambda kv: -kv[1]):
            print(f"  {v:6d}  {k}")
    if res[1]["first_alarm"] is not None:
        print(f"\nfirst alarm (smoothing 1) at frame {res[1]['first_alarm']}")
    ok = res[3]["counts"].get("alarm", 0) == 0
    print(f"\ngoal: no alarm in {n} unperturbed frames (smoothing 3): "
          f"{'met' if ok else 'MISSED'}; logs in {out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
