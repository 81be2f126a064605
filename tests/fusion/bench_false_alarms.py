#!/usr/bin/python3
"""False-alarm benchmark of the whole observer (issue 9): an unperturbed armsynthsrc scene.

armsynthsrc renders an animated, unperturbed scene (sensor noise, specular highlights, arm and
camera moving) with its tracker and control-model side streams; the frames go through the real
detectors (despecular ! svmdetect ! ringdetect ! framexform) and two deviationsinks with the
issue's limits (acceptable 2 mm, unacceptable 4 mm), one without and one with smoothing. Any
alarm is a false alarm, since the arm follows the commanded shape exactly. Prints a table of
statuses, alarm episodes, the false-alarm rate and the distribution of the worst deviation, and
exits with 1 if the smoothed sink raised an alarm (the goal: none in 10,000 frames).

To say where the alarms come from, a probe after framexform compares every detected ring with
the renderer's truth (through the StiffFlop typelib, camera frame): centre and normal error per
ring index, and whether the other solution of the circle-pose ambiguity (alt_center) was the
right one. Each alarm frame is then attributed to the detector error of the connector that
raised it.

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

try:
    gi.require_version("StiffFlop", "1.0")
    from gi.repository import StiffFlop  # noqa: E402
except (ValueError, ImportError):
    StiffFlop = None

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "pipelines"))
import demo  # noqa: E402  (write_calibration, run)


def percentile(sorted_vals, p):
    if not sorted_vals:
        return float("nan")
    k = min(len(sorted_vals) - 1, max(0, int(math.ceil(p / 100.0 * len(sorted_vals))) - 1))
    return sorted_vals[k]


def _norm(v):
    return math.sqrt(sum(x * x for x in v))


def _sub(a, b):
    return [x - y for x, y in zip(a, b)]


def nees_of(err_vec, cov6):
    """(NEES e^T C^-1 e, sigma_max mm) of a centre error against the ring's covariance (upper
    triangle xx xy xz yy yz zz, mm^2), or (None, None) without a usable one."""
    if not cov6 or len(cov6) != 6 or any(x is None for x in cov6):
        return None, None
    xx, xy, xz, yy, yz, zz = cov6
    c = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
    det = (c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1])
           - c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0])
           + c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0]))
    if not det > 0:
        return None, None
    inv = [[(c[(i + 1) % 3][(j + 1) % 3] * c[(i + 2) % 3][(j + 2) % 3]
             - c[(i + 1) % 3][(j + 2) % 3] * c[(i + 2) % 3][(j + 1) % 3]) / det
            for i in range(3)] for j in range(3)]
    e = err_vec
    nees = sum(e[i] * inv[i][j] * e[j] for i in range(3) for j in range(3))
    # largest eigenvalue of the symmetric 3x3 by power iteration (plenty for sigma_max)
    v = [1.0, 0.7, 0.4]
    lam = 0.0
    for _ in range(60):
        w = [sum(c[i][j] * v[j] for j in range(3)) for i in range(3)]
        lam = _norm(w)
        if lam <= 0:
            break
        v = [x / lam for x in w]
    return nees, math.sqrt(max(0.0, lam))


def ring_errors(frame_json):
    """Per detected ring of one frame: (index, true index, centre error mm, normal error deg,
    alt centre error mm, NEES of the centre error under the ring's center_cov (None without),
    sigma_max of center_cov (mm), true distance mm) against the nearest true ring (camera
    frame), or [] without truth."""
    fr = json.loads(frame_json)
    det = (fr.get("detections") or {}).get("rings") or []
    truth = (fr.get("truth") or {}).get("rings") or []
    out = []
    for r in det:
        c = r.get("center")
        if not c or any(x is None for x in c) or not truth:
            continue
        t = min(truth, key=lambda t: _norm(_sub(c, t["center"])))
        err = _norm(_sub(c, t["center"]))
        n, tn = r.get("normal") or [0, 0, 1], t["normal"]
        dot = abs(sum(a * b for a, b in zip(n, tn))) / max(1e-12, _norm(n) * _norm(tn))
        ang = math.degrees(math.acos(min(1.0, dot)))
        alt = r.get("alt_center")
        alt_err = _norm(_sub(alt, t["center"])) if alt and None not in alt else float("nan")
        nees, smax = nees_of(_sub(c, t["center"]), r.get("center_cov"))
        out.append((r["index"], t["index"], err, ang, alt_err, nees, smax, _norm(t["center"])))
    return out


CHI2_3_99 = 11.34  # chi^2 with 3 degrees of freedom, 99 %


def print_nees(by_ring):
    """The centre covariance against the truth: NEES per ring and per distance bin (a consistent
    covariance: mean 3, 1 % beyond 11.34), and whether the > 3 mm errors were flagged by a wide
    covariance (sigma_max > 1 mm)."""
    def row(name, es):
        ok = [e for e in es if e[5] is not None]
        ns = sorted(e[5] for e in ok)
        sm = sorted(e[6] for e in ok)
        big = [e for e in es if e[2] > 3.0]
        wide = [e for e in big if e[6] is not None and e[6] > 1.0]
        unexplained = [e for e in big if e[5] is not None and e[5] > CHI2_3_99]
        mean = sum(ns) / len(ns) if ns else float("nan")
        beyond = sum(1 for x in ns if x > CHI2_3_99)
        print(f"| {name} | {len(es)} | {len(ok)} | {mean:.2f} | {percentile(ns, 50):.2f} | "
              f"{100.0 * beyond / max(1, len(ns)):.1f} % | {percentile(sm, 50):.3f} | "
              f"{percentile(sm, 99):.3f} | {len(big)} | {len(wide)} | {len(unexplained)} |")
    print("\nring centre covariance against the truth (NEES = e^T C^-1 e; consistent: mean 3, "
          "1 % beyond 11.34):")
    print("| ring / true distance | detections | with covariance | mean NEES | median NEES | "
          "NEES > 11.34 | sigma_max median (mm) | sigma_max 99 % (mm) | > 3 mm | "
          "> 3 mm with sigma_max > 1 mm | > 3 mm with NEES > 11.34 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    every = []
    for k in sorted(by_ring):
        row(f"ring {k}", by_ring[k])
        every += by_ring[k]
    bins = {}
    for e in every:
        b = int(e[7] // 40) * 40 if e[7] >= 80 else int(e[7] // 10) * 10
        bins.setdefault(b, []).append(e)
    for b in sorted(bins):
        row(f"{b}-{b + (40 if b >= 80 else 10)} mm", bins[b])
    row("all", every)


def cause_of(errs, connector):
    """Names the detector error behind an alarm on `connector` (3 mm: clearly wrong), from the
    ring errors of the frames the decision was made on."""
    cand = [e for e in errs if e[1] == connector] or errs
    if not cand:
        return "no ring compared"
    e = max(cand, key=lambda e: e[2])
    if e[2] < 3.0:
        return "no detector error > 3 mm (association or registration)"
    if e[3] > 20.0 and e[4] < 0.5 * e[2]:
        return f"ring {e[1]}: wrong ambiguity branch"
    return f"ring {e[1]}: centre off by > 3 mm, right branch"


def analyse(path, fps, smoothing=1):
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
    alarm_connectors = {}
    for i, r in enumerate(rows):
        st = r["status"]
        counts[st] = counts.get(st, 0) + 1
        if st == "unknown":
            reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
        if st == "alarm":
            # the connector that raised it: the largest median over the sink's window (the
            # log's connectors are the raw per-frame deviations)
            per = {}
            for q in rows[max(0, i - smoothing + 1):i + 1]:
                for c in q.get("connectors", []):
                    per.setdefault(c["index"], []).append(c["deviation_mm"])
            if per:
                alarm_connectors[i] = max(per, key=lambda k: sorted(per[k])[len(per[k]) // 2])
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
        "hours": len(rows) / fps / 3600.0, "alarm_connectors": alarm_connectors,
    }


def run_probed(desc, n, on_frame):
    """Runs the pipeline `desc` (an element named fx, a deviationsink named dev) to EOS and calls
    on_frame(json) with every buffer's metadata after fx (needs the StiffFlop typelib; without
    it the pipeline runs unprobed). Returns the error string, empty on success."""
    count = [0]

    def setup(pipe):
        if StiffFlop is None:
            return
        pad = pipe.get_by_name("fx").get_static_pad("src")

        def probe(_pad, info):
            on_frame(StiffFlop.buffer_to_json(info.get_buffer(), count[0], Gst.CLOCK_TIME_NONE))
            count[0] += 1
            return Gst.PadProbeReturn.OK
        pad.add_probe(Gst.PadProbeType.BUFFER, probe)

    return demo.run(desc, progress_total=n if sys.stderr.isatty() else 0, progress_sink="dev",
                    setup=setup)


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
            f"framexform name=fx config={tree} ! tee name=t "
            f"t. ! {q} ! deviationsink name=dev control=file://{control} {limits} smoothing=1 "
            f"location={logs[1]} sync=false "
            f"t. ! {q} ! deviationsink control=file://{control} {limits} smoothing=3 "
            f"location={logs[3]} sync=false")
    ring_log = []  # per frame: ring_errors()
    t1 = time.monotonic()
    err = run_probed(desc, n, lambda j: ring_log.append(ring_errors(j)))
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
        a = analyse(logs[s], fps, s)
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
    if ring_log:
        print("\nring detections against the renderer's truth (camera frame):")
        print("| ring | detections | centre error median (mm) | 99 % | > 3 mm | "
              "> 3 mm on the wrong ambiguity branch |")
        print("|---|---|---|---|---|---|")
        by_ring = {}
        for errs in ring_log:
            for e in errs:
                by_ring.setdefault(e[1], []).append(e)
        for k in sorted(by_ring):
            es = by_ring[k]
            ce = sorted(e[2] for e in es)
            big = [e for e in es if e[2] > 3.0]
            wrong = [e for e in big if e[3] > 20.0 and e[4] < 0.5 * e[2]]
            print(f"| {k} | {len(es)} | {percentile(ce, 50):.2f} | {percentile(ce, 99):.2f} | "
                  f"{len(big)} | {len(wrong)} |")
        print_nees(by_ring)
        for s_ in (1, 3):
            causes = {}
            for i, c in res[s_]["alarm_connectors"].items():
                # the smoothed alarm comes from the last s_ frames: the worst of them names it
                window = [e for f in ring_log[max(0, i - s_ + 1):i + 1] for e in f]
                why = cause_of(window, c) if i < len(ring_log) else "no ring log"
                causes[why] = causes.get(why, 0) + 1
            if causes:
                print(f"\nalarm frames by cause (smoothing {s_}):")
                for k, v in sorted(causes.items(), key=lambda kv: -kv[1]):
                    print(f"  {v:6d}  {k}")
    elif StiffFlop is None:
        print("\n(no StiffFlop typelib: detector errors not attributed)")
    if res[1]["first_alarm"] is not None:
        print(f"\nfirst alarm (smoothing 1) at frame {res[1]['first_alarm']}")
    ok = res[3]["counts"].get("alarm", 0) == 0
    print(f"\ngoal: no alarm in {n} unperturbed frames (smoothing 3): "
          f"{'met' if ok else 'MISSED'}; logs in {out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
