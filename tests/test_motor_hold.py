"""MotorModel.hold: the legs stop within max_accel and stay still (no integrator creep)."""

from __future__ import annotations

import numpy as np

from tilenode.motor import MotorModel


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
