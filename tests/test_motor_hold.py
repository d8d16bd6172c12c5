"""MotorModel.hold: the legs stop within max_accel and stay still (no integrator creep)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tilenode.hardware.motor import MotorModel


def test_hold_after_motion_stops_within_max_accel_and_stays() -> None:
    m = MotorModel(np.full(3, 0.5))
    m.set_target(np.full(3, 1.2))
    for _ in range(100):
        m.step(0.01)
    m.set_target(np.full(3, 0.5))
    for _ in range(20):
        m.step(0.01)
    assert np.max(np.abs(m.speed)) > 0.0
    m.hold()
    for _ in range(15):  # 0.15 s: far longer than speed / max_accel
        m.step(0.01)
    assert np.max(np.abs(m.speed)) < 1e-4
    th = m.theta.copy()
    for _ in range(100):  # and it stays where it stopped
        m.step(0.01)
    assert np.max(np.abs(m.theta - th)) < 1e-5


_ops = st.lists(st.tuples(st.sampled_from(["target", "hold", "step"]),
                          st.floats(-0.5, 2.0), st.floats(0.0, 0.05)), min_size=1, max_size=40)


@settings(max_examples=150, deadline=None)
@given(theta0=st.floats(-0.5, 2.0), ops=_ops, linear=st.booleans())
def test_pd_fast_path_equals_the_general_cascade_to_the_bit(
        theta0: float, ops: list, linear: bool) -> None:
    """With zero integral gains (the defaults) the model takes a shortcut; its legs must
    move exactly as the full PI cascade moves them (setpoints, holds, watchdog stops,
    mechanical limits, odd step lengths): to the bit substep by substep, and within
    1e-12 rad, rad/s when clamp-free runs jump as A^n e."""
    fast, full = MotorModel(np.full(3, theta0)), MotorModel(np.full(3, theta0))
    full.fast_path = False
    fast.linear_path = linear
    for op, x, dt in ops:
        for m in (fast, full):
            if op == "target":
                m.set_target([x, 0.5 * x, 1.0 - x])
            elif op == "hold":
                m.hold()
            else:
                m.step(dt)
        if linear:
            assert np.max(np.abs(fast.theta - full.theta)) <= 1e-12
            assert np.max(np.abs(fast.speed - full.speed)) <= 1e-12
        else:
            assert fast.theta.tolist() == full.theta.tolist()
            assert fast.speed.tolist() == full.speed.tolist()
