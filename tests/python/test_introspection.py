#!/usr/bin/python3
"""Python (PyGObject) reads detections through the StiffFlop typelib."""
import json
import sys

import gi

gi.require_version("Gst", "1.0")
gi.require_version("StiffFlop", "1.0")
from gi.repository import Gst, StiffFlop  # noqa: E402


def main():
    Gst.init(None)
    pipe = Gst.parse_launch(
        "videotestsrc num-buffers=2 ! video/x-raw,format=RGB,width=640,height=480 ! "
        "sfmetatest ! videoscale ! video/x-raw,width=320,height=240 ! appsink name=sink sync=false")
    sink = pipe.get_by_name("sink")
    pipe.set_state(Gst.State.PLAYING)
    sample = sink.emit("pull-sample")
    assert sample is not None, "no sample"
    buf = sample.get_buffer()

    text = StiffFlop.buffer_to_json(buf, 0, Gst.CLOCK_TIME_NONE)
    frame = json.loads(text)
    assert frame["schema_version"] == 1, frame
    rings = frame["detections"]["rings"]
    assert len(rings) == 1, rings
    assert abs(rings[0]["edges"][0]["cx"] - 80.0) < 1e-9, rings[0]

    assert StiffFlop.buffer_get_n_rings(buf) == 1
    ok, x, y, z = StiffFlop.buffer_get_ring_center(buf, 0, False)
    assert ok and abs(z - 60.0) < 1e-9, (ok, x, y, z)
    ok, *_ = StiffFlop.buffer_get_ring_center(buf, 0, True)
    assert not ok, "unregistered ring reported a registered position"
    ok, dist = StiffFlop.buffer_get_arm_distance(buf)
    assert ok and abs(dist - 52.0) < 1e-9, dist
    assert StiffFlop.buffer_get_registration_status(buf) == "none"

    # JSON written by one side parses on the other.
    other = Gst.Buffer.new()
    assert StiffFlop.buffer_add_meta_from_json(other, text)
    assert StiffFlop.buffer_get_n_rings(other) == 1
    try:
        StiffFlop.buffer_add_meta_from_json(Gst.Buffer.new(), '{"schema_version": 7}')
        raise AssertionError("bad JSON accepted")
    except gi.repository.GLib.Error as e:
        assert "schema_version" in e.message, e.message

    pipe.set_state(Gst.State.NULL)
    print("python introspection: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
