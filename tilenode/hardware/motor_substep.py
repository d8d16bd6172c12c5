"""The motor model's per-leg arithmetic in plain floats: the substep schedule of a step
and the PD cascade's substeps (:class:`~tilenode.hardware.motor.MotorModel`). Pure.

Plain floats, leg by leg: for three legs numpy's per-call cost exceeds the arithmetic.
"""

from __future__ import annotations

Limits = tuple[float, float, float, float, float, float]


def substeps_of(dt: float, sub: float, since: float) -> tuple[int, float, float]:
    """``dt`` (s) as n full substeps of ``sub`` s and a partial one (s), and the watchdog
    clock ``since`` advanced substep by substep, exactly as the substep loop adds it."""
    remaining, n, part = dt, 0, 0.0
    while remaining >= sub and remaining > 1e-12:
        remaining -= sub
        since += sub
        n += 1
    if remaining > 1e-12:
        since += remaining
        part = remaining
    return n, part, since


def pd_substeps(th: float, sp: float, tg: float, n: int, h: float, stop: bool,
                lim: Limits) -> tuple[float, float]:
    """One leg of the PD cascade (zero integral gains) over ``n`` substeps of ``h`` s:
    angle ``th`` (rad) and speed ``sp`` (rad/s) towards ``tg`` (rad), or to a stop
    (``stop``: zero velocity setpoint). ``lim`` = (pos_kp, vel_kp, max_speed, max_accel,
    theta_min, theta_max). The reference the closed-form paths are checked against."""
    pkp, vkp, vmax, amax, lo, hi = lim
    for _ in range(n):
        if stop:
            if sp == 0.0 and lo <= th <= hi:
                break  # nothing moves: every term below is zero
            v_set = 0.0
        else:
            v_set = pkp * (tg - th)
            v_set = vmax if v_set > vmax else -vmax if v_set < -vmax else v_set
        acc = vkp * (v_set - sp)
        acc = amax if acc > amax else -amax if acc < -amax else acc
        sp += acc * h
        sp = vmax if sp > vmax else -vmax if sp < -vmax else sp
        th += sp * h
        if th < lo:
            th, sp = lo, 0.0
        elif th > hi:
            th, sp = hi, 0.0
    return th, sp

