#!/usr/bin/python3
"""The gst-stiffflop demo: the whole observer on the built-in synthetic scene.

A two-segment arm with three green rings is rendered by armsynthsrc with its tracker and
control-model side streams and one scripted perturbation (an external force pushes the arm
away from the commanded shape). The frames go through despecular, svmdetect, ringdetect and
framexform; deviationsink compares the registered rings with the control model and posts the
warning level, which this program prints whenever the status changes. The annotated video
(detectoverlay beside modelview's 3-D view) is written to OUT/annotated.mp4, the detections to
OUT/detections.jsonl and the deviation decisions to OUT/deviation.jsonl.

Usage: pipelines/demo.py [--out DIR] [--frames N] [--width W --height H] [--snapshot PNG]
Run it through scripts/demo.sh, which builds the plugin first.
"""
import argparse
import os
import subprocess
import sys
import time

import gi

gi.require_version("Gst", "1.0")
from gi.repository import Gst  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def write_calibration(path, w, h, hfov_deg=70.0):
    """An OpenCV calibration file for a pinhole endoscope of the given field of view."""
    import math
    f = 0.5 * w / math.tan(math.radians(hfov_deg) / 2)
    with open(path, "w") as out:
        out.write("%YAML:1.0\n---\n")
        out.write(f"image_width: {w}\nimage_height: {h}\n")
        out.write("camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n")
        out.write(f"   data: [ {f:.6f}, 0., {w / 2 - 0.5}, 0., {f:.6f}, {h / 2 - 0.5}, 0., 0., 1. ]\n")
        out.write("distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n")
        out.write("   data: [ 0., 0., 0., 0., 0. ]\n")


def run(desc, on_message=None, progress_total=0, progress_sink=None, setup=None):
    """Runs a pipeline description to EOS; returns an error string or None. setup(pipeline), if
    given, is called before the pipeline starts (e.g. to add pad probes)."""
    pipe = Gst.parse_launch(desc)
    if setup:
        setup(pipe)
    bus = pipe.get_bus()
    counter = {"n": 0}
    if progress_sink:
        pad = pipe.get_by_name(progress_sink).get_static_pad("sink")

        def probe(_pad, _info):
            counter["n"] += 1
            return Gst.PadProbeReturn.OK
        pad.add_probe(Gst.PadProbeType.BUFFER, probe)
    pipe.set_state(Gst.State.PLAYING)
    err = None
    last = 0.0
    while True:
        msg = bus.timed_pop_filtered(100 * Gst.MSECOND, Gst.MessageType.ANY)
        if progress_total and time.monotonic() - last > 0.5:
            last = time.monotonic()
            done = counter["n"]
            bar = "#" * int(30 * done / progress_total)
            sys.stderr.write(f"\r  [{bar:<30}] {done}/{progress_total} frames")
            sys.stderr.flush()
        if msg is None:
            continue
        if msg.type == Gst.MessageType.EOS:
            break
        if msg.type == Gst.MessageType.ERROR:
            e, dbg = msg.parse_error()
            err = f"{e.message} ({dbg})"
            break
        if on_message:
            on_message(msg)
    pipe.set_state(Gst.State.NULL)
    if progress_total:
        sys.stderr.write(f"\r  [{'#' * 30}] {counter['n']}/{progress_total} frames\n")
    return err


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out")
    ap.add_argument("--frames", type=int, default=250)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--fps", type=int, default=25)
    ap.add_argument("--perturbation-mm", type=float, default=12.0)
    ap.add_argument("--snapshot", default="", help="also write this PNG of an annotated frame")
    args = ap.parse_args()
    Gst.init(None)

    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    w, h, fps, n = args.width, args.height, args.fps, args.frames
    dur = n / fps
    cal = os.path.join(out, f"endoscope-{w}x{h}.yaml")
    write_calibration(cal, w, h)
    caps = f"video/x-raw,width={w},height={h},framerate={fps}/1"
    # The perturbation: from 40 % to 70 % of the clip.
    scene = (f"armsynthsrc num-buffers={n} calibration={cal} "
             f"perturbation-mm={args.perturbation_mm} perturbation-start={0.4 * dur:.3f} "
             f"perturbation-end={0.7 * dur:.3f}")
    tracker, control, tree = (os.path.join(out, f) for f in ("tracker.jsonl", "control.jsonl",
                                                                 "tree.json"))

    print(f"== 1/2 rendering the scene's tracker and control-model streams ({n} frames)")
    err = run(f"{scene} tracker-location={tracker} control-location={control} "
              f"tree-location={tree} ! {caps} ! fakesink name=sink sync=false",
              progress_total=n, progress_sink="sink")
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 1

    limits = "acceptable=3 unacceptable=6 smoothing=5 hysteresis=1"
    ctl = f"control=file://{control} {limits}"
    view_w = (w // 2) & ~1
    video = os.path.join(out, "annotated.mp4")
    desc = (
        f"{scene} ! {caps} ! videoconvert ! despecular ! svmdetect calibration={cal} ! "
        f"ringdetect calibration={cal} ! framexform config={tree} ! tee name=t "
        f"t. ! queue max-size-bytes=0 max-size-time=2000000000 ! deviationsink name=dev {ctl} "
        f"location={os.path.join(out, 'deviation.jsonl')} sync=false "
        f"t. ! queue max-size-bytes=0 max-size-time=2000000000 ! "
        f"metajson location={os.path.join(out, 'detections.jsonl')} ! "
        f"detectoverlay {ctl} ! videoconvert ! comp.sink_0 "
        f"t. ! queue max-size-bytes=0 max-size-time=2000000000 ! modelview {ctl} ! "
        f"video/x-raw,width={view_w},height={h} ! videoconvert ! comp.sink_1 "
        f"compositor name=comp sink_1::xpos={w} ! video/x-raw,format=I420 ! tee name=v "
        f"v. ! queue ! x264enc speed-preset=ultrafast tune=zerolatency ! h264parse ! mp4mux ! "
        f"filesink location={video} name=sink "
    )
    if args.snapshot:
        desc += (f"v. ! queue ! videorate drop-only=true ! video/x-raw,framerate=1/1 ! "
                 f"videoconvert ! pngenc snapshot=false ! "
                 f"multifilesink location={os.path.join(out, 'frame-%02d.png')} ")
    state = {"status": None, "alarms": 0}

    def on_message(msg):
        s = msg.get_structure()
        if msg.type == Gst.MessageType.ELEMENT and s and s.get_name() == "stiffflop-deviation":
            status = s.get_string("status")
            if status != state["status"]:
                t = s.get_uint64("running-time")[1] / 1e9
                lvl = s.get_double("level")[1]
                dev = s.get_double("max-deviation-mm")[1]
                reason = s.get_string("reason") or ""
                sys.stderr.write("\n")
                print(f"  t={t:6.2f} s  status {status:<8} level {lvl:5.2f}  "
                      f"max deviation {dev:6.2f} mm  {reason}")
                state["status"] = status
                if status == "alarm":
                    state["alarms"] += 1
        elif msg.type == Gst.MessageType.WARNING:
            e, _ = msg.parse_warning()
            sys.stderr.write("\n")
            print(f"  WARNING: {e.message}")

    print(f"== 2/2 analysing {n} frames of {w}x{h}: despecular ! svmdetect ! ringdetect ! "
          f"framexform ! deviationsink, detectoverlay | modelview -> {video}")
    t0 = time.monotonic()
    err = run(desc, on_message, progress_total=n, progress_sink="dev")
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"== done in {time.monotonic() - t0:.1f} s: {video}, "
          f"{os.path.join(out, 'detections.jsonl')}, {os.path.join(out, 'deviation.jsonl')}; "
          f"{state['alarms']} alarm(s)")
    if args.snapshot:
        frames = sorted(f for f in os.listdir(out) if f.startswith("frame-") and f.endswith(".png"))
        if frames:
            pick = frames[min(len(frames) - 1, int(0.55 * len(frames)))]
            subprocess.run(["cp", os.path.join(out, pick), args.snapshot], check=True)
            print(f"== snapshot {args.snapshot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
