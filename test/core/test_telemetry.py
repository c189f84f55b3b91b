"""~/signals batches (core, no ROS): every sample kept, stamps exact, the layout documented."""

from __future__ import annotations

import array
from types import SimpleNamespace

import pytest

from flexlink_control.core.telemetry import SignalBatcher, unpack


class Dim(SimpleNamespace):
    def __init__(self):
        super().__init__(label="", size=0, stride=0)


class Msg(SimpleNamespace):
    def __init__(self):
        super().__init__(layout=SimpleNamespace(dim=[], data_offset=0), data=array.array("d"))


NAMES = ["sigma", "u_applied", "theta_d"]


def test_round_trip_keeps_every_sample_and_exact_stamps():
    b = SignalBatcher(NAMES, 10, Msg, Dim)
    out = []
    for k in range(25):
        sec, ns = divmod(1_797_913_000_000_000_000 + k * 1_000_000, 1_000_000_000)
        if b.add(sec, ns, (0.1 * k, -0.5 + k, 0.785)):
            out.append(b.message())
    out.append(b.message())  # the rest (5)
    assert b.message() is None
    assert [m.layout.dim[0].size for m in out] == [10, 10, 5]
    m = out[0]
    assert m.layout.dim[1].label == "stamp_sec,stamp_nanosec,sigma,u_applied,theta_d"
    assert m.layout.dim[1].size == m.layout.dim[1].stride == 5
    assert m.layout.dim[0].stride == 50 and len(m.data) == 50
    rows = [r for m in out for r in unpack(m)]
    assert len(rows) == 25
    for k, r in enumerate(rows):
        t = r.header.stamp.sec * 1_000_000_000 + r.header.stamp.nanosec
        assert t == 1_797_913_000_000_000_000 + k * 1_000_000  # to the nanosecond
        assert r.name == NAMES and r.position == pytest.approx([0.1 * k, -0.5 + k, 0.785])


def test_a_joint_state_passes_through():
    js = SimpleNamespace(position=[1.0], name=["sigma"])
    assert unpack(js) == [js]


def test_bad_batches_refused():
    with pytest.raises(ValueError, match="at least 1 sample"):
        SignalBatcher(NAMES, 0, Msg, Dim)
    m = Msg()
    m.layout.dim = [Dim()]
    with pytest.raises(ValueError, match="2 layout dimensions"):
        unpack(m)
    b = SignalBatcher(NAMES, 2, Msg, Dim)
    b.add(1, 2, (0.0, 0.0, 0.0))
    m = b.message()
    m.data = m.data[:3]
    with pytest.raises(ValueError, match="holds 3"):
        unpack(m)
