#!/usr/bin/python3
"""Watch the STIFF-FLOP deviation warning level of a running pipeline.

Runs a GStreamer pipeline that ends in `deviationsink`, prints the warning level whenever it
changes (and every status change), prints the alarm warnings and the end of an alarm, and can
change the thresholds while the pipeline plays, to show how the level reacts.

  deviation_monitor.py [--pipeline DESC] [--sink NAME] [--min-change 0.01]
                       [--set SECONDS:PROPERTY=VALUE ...]

Example:
  deviation_monitor.py --pipeline "armsynthsrc ! ringdetect ! framexform config=tree.json ! \
      deviationsink name=dev control=udp://127.0.0.1:5006 acceptable=2 unacceptable=4" \
      --set 10:unacceptable=3
"""
import argparse
import sys

import gi

gi.require_version("Gst", "1.0")
from gi.repository import GLib, Gst  # noqa: E402

DEFAULT_PIPELINE = (
    "armsynthsrc ! ringdetect ! framexform config=pipelines/tree.json ! "
    "deviationsink name=dev control=udp://127.0.0.1:5006"
)


def parse_set(text):
    try:
        when, assignment = text.split(":", 1)
        prop, value = assignment.split("=", 1)
        return float(when), prop, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--set expects SECONDS:PROPERTY=VALUE, got {text!r}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pipeline", default=DEFAULT_PIPELINE)
    ap.add_argument("--sink", default="dev", help="name of the deviationsink element")
    ap.add_argument("--min-change", type=float, default=0.01,
                    help="print the level when it moved at least this much")
    ap.add_argument("--set", type=parse_set, action="append", default=[],
                    help="at running time SECONDS set PROPERTY (acceptable, unacceptable, ...)")
    args = ap.parse_args()

    Gst.init(None)
    try:
        pipeline = Gst.parse_launch(args.pipeline)
    except GLib.Error as e:
        print(f"cannot build the pipeline: {e.message}", file=sys.stderr)
        return 2
    sink = pipeline.get_by_name(args.sink)
    if sink is None:
        print(f"no element named {args.sink!r} in the pipeline", file=sys.stderr)
        return 2
    pending = sorted(args.set)
    loop = GLib.MainLoop()
    state = {"level": None, "status": None, "rc": 0}

    def on_message(bus, msg):
        t = msg.type
        if t == Gst.MessageType.ELEMENT:
            s = msg.get_structure()
            if s is None or s.get_name() != "stiffflop-deviation":
                return True
            rt = s.get_value("running-time") / 1e9
            level = s.get_value("level")
            status = s.get_value("status")
            while pending and rt >= pending[0][0]:
                _, prop, value = pending.pop(0)
                sink.set_property(prop, value)
                print(f"t={rt:.3f} set {prop}={value:g}", flush=True)
            last = state["level"]
            if status != state["status"] or last is None or abs(level - last) >= args.min_change:
                print(f"t={rt:.3f} level={level:.3f} status={status} "
                      f"max-deviation-mm={s.get_value('max-deviation-mm'):.2f} "
                      f"reason={s.get_value('reason')!r}", flush=True)
                state["level"], state["status"] = level, status
        elif t == Gst.MessageType.WARNING:
            err, _ = msg.parse_warning()
            print(f"WARNING from {msg.src.get_name()}: {err.message}", flush=True)
        elif t == Gst.MessageType.INFO:
            err, _ = msg.parse_info()
            print(f"INFO from {msg.src.get_name()}: {err.message}", flush=True)
        elif t == Gst.MessageType.ERROR:
            err, dbg = msg.parse_error()
            print(f"ERROR from {msg.src.get_name()}: {err.message}", file=sys.stderr, flush=True)
            state["rc"] = 1
            loop.quit()
        elif t == Gst.MessageType.EOS:
            loop.quit()
        return True

    bus = pipeline.get_bus()
    bus.add_signal_watch()
    bus.connect("message", on_message)
    if pipeline.set_state(Gst.State.PLAYING) == Gst.StateChangeReturn.FAILURE:
        # the error message explains why; collect it
        msg = bus.timed_pop_filtered(Gst.SECOND, Gst.MessageType.ERROR)
        if msg:
            print(f"ERROR: {msg.parse_error()[0].message}", file=sys.stderr)
        pipeline.set_state(Gst.State.NULL)
        return 1
    try:
        loop.run()
    except KeyboardInterrupt:
        pass
    pipeline.set_state(Gst.State.NULL)
    bus.remove_signal_watch()
    return state["rc"]


if __name__ == "__main__":
    sys.exit(main())
