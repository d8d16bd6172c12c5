"""MotorModel's linear path: clamp-free PD legs jump n substeps as A^n e and must land
where the plain substep loop lands (1e-9 rad, rad/s), and take the jump when tracking."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tilenode.hardware.motor import MotorConfig, MotorModel
from tilenode.hardware.motor_linear import LinearPD, linear_pd

#: the defaults (underdamped), an overdamped pair (real eigenvalues: Lyapunov metric),
#: a slow-substep one and a tight-limit one
CONFIGS = [
    MotorConfig(),
    MotorConfig(pos_kp=10.0, vel_kp=200.0),
    MotorConfig(substep=0.0025),
    MotorConfig(max_speed=0.8, max_accel=15.0, watchdog=0.05),
]


def _pair(cfg: MotorConfig, theta0: list[float], speed0: list[float]) -> tuple[MotorModel, ...]:
    fast, loop = MotorModel(theta0, cfg), MotorModel(theta0, cfg)
    loop.linear_path = False
    for m in (fast, loop):
        m.speed = np.clip(np.array(speed0), -cfg.max_speed, cfg.max_speed)
    return fast, loop


_leg = st.floats(0.0, 7 * math.pi / 18)
_legs = st.lists(_leg, min_size=3, max_size=3)
_speeds = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)
_op = st.one_of(
    st.tuples(st.just("target"), _legs),
    st.tuples(st.just("near"), st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3)),
    st.tuples(st.just("hold"), st.none()),
    st.tuples(st.just("step"), st.floats(0.0, 0.2)),
    st.tuples(st.just("step"), st.sampled_from([0.001, 0.01, 0.02, 0.0199999, 0.1, 0.2])),
)


@settings(max_examples=300, deadline=None)
@given(cfg=st.sampled_from(CONFIGS), theta0=_legs, speed0=_speeds,
       ops=st.lists(_op, min_size=1, max_size=60))
def test_linear_path_lands_where_the_substep_loop_lands(
        cfg: MotorConfig, theta0: list[float], speed0: list[float], ops: list) -> None:
    """Random states, targets (far and near the current angles), dt 0-0.2 s, holds and
    watchdog expiry (steps without a new setpoint): within 1e-9 rad and rad/s after every
    call, and the same watchdog clock to the bit."""
    fast, loop = _pair(cfg, theta0, speed0)
    for op, x in ops:
        for m in (fast, loop):
            if op == "target":
                m.set_target(x)
            elif op == "near":
                m.set_target(m.theta + np.array(x))
            elif op == "hold":
                m.hold()
            else:
                m.step(x)
        assert np.max(np.abs(fast.theta - loop.theta)) <= 1e-9
        assert np.max(np.abs(fast.speed - loop.speed)) <= 1e-9
        assert fast.watchdog_tripped == loop.watchdog_tripped
        assert fast._since_setpoint == loop._since_setpoint


def _track(m: MotorModel, dt: float, seconds: float, t0: float = 0.0) -> float:
    """Pattern-like tracking: each leg follows 0.6 + 0.1 sin(2 pi f t) rad, f 0.5-1 Hz,
    with a new setpoint every tick of ``dt`` s."""
    t = t0
    for _ in range(round(seconds / dt)):
        t += dt
        m.set_target([0.6 + 0.1 * math.sin(2 * math.pi * f * t) for f in (0.5, 0.75, 1.0)])
        m.step(dt)
    return t


@pytest.mark.parametrize("dt", [0.01, 0.02, 0.035])
def test_tracking_takes_the_jump(dt: float) -> None:
    """Once the legs have caught up, nearly every leg step is a jump: the counter would
    stay at zero if the fast path were silently never used."""
    m = MotorModel(np.full(3, 0.6))
    t = _track(m, dt, 1.0)
    m.linear_jumps = m.loop_substeps = 0
    ticks = round(2.0 / dt)
    _track(m, dt, 2.0, t)
    assert m.linear_jumps >= 0.95 * 3 * ticks
    substeps = 3 * ticks * round(dt / m.config.substep)
    assert m.loop_substeps <= 0.1 * substeps


def test_saturated_step_falls_back_to_the_loop() -> None:
    """A 1 rad step saturates speed (and acceleration at first): the first 20 ms are all
    plain substeps, as in the loop (up to the rounding of the last substep's length), and
    the jump comes only once the leg is near its target."""
    fast, loop = _pair(MotorConfig(), [0.1, 0.1, 0.1], [0.0, 0.0, 0.0])
    for m in (fast, loop):
        m.set_target([1.1, 1.1, 1.1])
        m.step(0.02)
    assert fast.linear_jumps == 0 and fast.loop_substeps == 60
    assert np.max(np.abs(fast.theta - loop.theta)) <= 1e-12
    assert np.max(np.abs(fast.speed - loop.speed)) <= 1e-12
    assert np.all(fast.speed > 0.5)  # well on its way, not yet near the target
    for _ in range(50):  # 1 s: settled
        for m in (fast, loop):
            m.set_target([1.1, 1.1, 1.1])
            m.step(0.02)
    assert fast.linear_jumps > 0
    assert np.max(np.abs(fast.theta - loop.theta)) <= 1e-12


def test_target_on_the_leg_limit_is_never_jumped_and_stops_at_it() -> None:
    """Overshoot past theta_max would clamp: a target on the limit has no room, so those
    legs run the loop (same result), and the leg ends at rest on the limit."""
    cfg = MotorConfig()
    hi = 7 * math.pi / 18
    fast, loop = _pair(cfg, [hi - 0.05] * 3, [0.0] * 3)
    for _ in range(20):
        for m in (fast, loop):
            m.set_target([hi] * 3)
            m.step(0.02)
    assert fast.linear_jumps == 0
    assert np.max(np.abs(fast.theta - loop.theta)) <= 1e-12
    assert fast.theta.tolist() == [hi] * 3 and fast.speed.tolist() == [0.0] * 3


def test_leg_at_rest_on_its_target_is_left_as_it_is() -> None:
    m = MotorModel([0.3, 0.6, 0.9])
    m.set_target([0.3, 0.6, 0.9])
    m.step(0.05)
    assert m.theta.tolist() == [0.3, 0.6, 0.9] and m.speed.tolist() == [0.0] * 3
    assert m.linear_jumps == 0 and m.loop_substeps == 0


@settings(max_examples=200, deadline=None)
@given(cfg=st.sampled_from(CONFIGS), u=st.floats(-1.0, 1.0), s=st.floats(-3.0, 3.0),
       scale=st.floats(0.0, 1.0))
def test_the_bound_proves_the_free_run_clamp_free(
        cfg: MotorConfig, u: float, s: float, scale: float) -> None:
    """Any e inside the proved radius stays clear of every speed and acceleration clamp
    for 3000 substeps of the free linear model (the bound is over all k)."""
    lin = linear_pd(cfg)
    assert lin is not None
    w = np.array(lin.w).reshape(2, 2)
    e = np.array([u, s])
    norm = float(np.linalg.norm(w @ e))
    if norm == 0.0:
        return
    e *= scale * math.sqrt(lin.r2_const) / norm
    a = np.array(lin.a).reshape(2, 2)
    kp, kv = cfg.pos_kp, cfg.vel_kp
    for _ in range(3000):
        assert abs(kp * e[0]) <= cfg.max_speed
        assert abs(kv * (-kp * e[0] - e[1])) <= cfg.max_accel
        assert abs(e[1]) <= cfg.max_speed
        e = a @ e


def _screened_agrees(lin: LinearPD, u: float, s: float) -> bool:
    w00, w01, w10, w11 = lin.w
    z0, z1 = w00 * u + w01 * s, w10 * u + w11 * s  # as MotorModel._step_linear has it
    return lin.admits_at(u, s, z0 * z0 + z1 * z1) == lin.admits(u, s)


@settings(max_examples=300, deadline=None)
@given(cfg=st.sampled_from(CONFIGS), u=st.floats(-1.0, 1.0), s=st.floats(-3.0, 3.0),
       scale=st.floats(0.0, 6.0))
def test_the_screened_facet_check_answers_as_the_full_one(
        cfg: MotorConfig, u: float, s: float, scale: float) -> None:
    """admits_at (only the facets its ||W e||^2 does not clear) gives admits' answer, for
    states from inside the proved ball (scale ≤ 1) to past the last screened facet (about
    4.5 here)."""
    lin = linear_pd(cfg)
    assert lin is not None
    w = np.array(lin.w).reshape(2, 2)
    norm2 = float(np.sum((w @ np.array([u, s])) ** 2))
    if norm2 == 0.0:
        return
    k = scale * math.sqrt(lin.r2_const / norm2)
    assert _screened_agrees(lin, u * k, s * k)


@pytest.mark.parametrize("cfg", CONFIGS)
def test_the_screen_is_right_where_it_is_tight(cfg: MotorConfig) -> None:
    """Every facet, at and around its limit along the direction in which ||W e|| is
    smallest for it (where |c e| <= ||c W^-1|| ||W e|| holds with equality): admits_at
    answers as admits (a screen 1e-4 too generous fails here)."""
    lin = linear_pd(cfg)
    assert lin is not None
    w_inv = np.linalg.inv(np.array(lin.w).reshape(2, 2))
    for c0, c1, lim in lin.facets:
        g = np.array([c0, c1]) @ w_inv  # c e = g · (W e)
        for t in (0.999, 0.99999, 1.0, 1.00001, 1.00005, 1.001, 1.01):
            u, s = (w_inv @ (g * (t * lim / float(g @ g)))).tolist()
            assert _screened_agrees(lin, u, s), (c0, c1, lim, t)


def test_gains_that_do_not_contract_keep_the_loop() -> None:
    """An unstable discretisation (kv h > 2) has no linear path; the model still runs."""
    cfg = MotorConfig(vel_kp=2500.0)
    assert linear_pd(cfg) is None
    m = MotorModel([0.5] * 3, cfg)
    m.set_target([0.6] * 3)
    m.step(0.02)
    assert m.linear_jumps == 0 and np.all(np.isfinite(m.theta))


@pytest.mark.timeout(60)
@settings(max_examples=150, deadline=None)
@given(cfg=st.sampled_from(CONFIGS), theta0=_legs, speed0=_speeds,
       dts=st.lists(st.floats(0.0, 0.2), min_size=1, max_size=12),
       watchdog=st.booleans())
def test_a_stop_in_closed_form_lands_where_the_substep_loop_lands(
        cfg: MotorConfig, theta0: list[float], speed0: list[float], dts: list[float],
        watchdog: bool) -> None:
    """Holding (or stopped by the watchdog) from any speed, near the limits or not."""
    fast, loop = _pair(cfg, theta0, speed0)
    for m in (fast, loop):
        if watchdog:
            m.set_target(theta0)
            m._since_setpoint = cfg.watchdog + 0.01
        else:
            m.hold()
    for dt in dts:
        fast.step(dt)
        loop.step(dt)
        assert np.abs(fast.theta - loop.theta).max() <= 1e-9
        assert np.abs(fast.speed - loop.speed).max() <= 1e-9
        assert fast._since_setpoint == loop._since_setpoint


def test_a_hold_from_tracking_speed_takes_the_closed_form() -> None:
    """Holding mid-range legs at a tracking speed: every 20 ms call after the clamp is
    one closed-form step per leg (the counter fails the test if the path is never taken)."""
    m = MotorModel([0.6, 0.7, 0.8])
    m.speed = np.array([0.5, -0.4, 0.3])  # rad/s: under max_accel / vel_kp = 0.75
    m.hold()
    for _ in range(50):
        m.step(0.02)
    assert m.stop_jumps == 150 and m.loop_substeps == 0
    assert np.abs(m.speed).max() < 1e-30  # 8 % less a substep: at rest in 1 s


@settings(max_examples=200, deadline=None)
@given(theta0=_legs, speed0=_speeds, target=_legs,
       dts=st.lists(st.floats(1e-9, 0.000999), min_size=1, max_size=8))
def test_a_lone_partial_substep_is_the_substep_loop_to_the_bit(
        theta0: list[float], speed0: list[float], target: list[float], dts: list[float]) -> None:
    """Steps shorter than a substep (a command a few µs after a read) take a shortcut past
    the bound; they move the legs exactly as the substep loop does, watchdog clock too.
    (Within 1e-12 of a whole substep the linear path runs a whole one: not tested here.)"""
    cfg = MotorConfig()
    fast, loop = _pair(cfg, theta0, speed0)
    for m in (fast, loop):
        m.set_target(target)
    for dt in dts:
        for m in (fast, loop):
            m.step(dt)
        assert fast.theta.tolist() == loop.theta.tolist()
        assert fast.speed.tolist() == loop.speed.tolist()
        assert fast._since_setpoint == loop._since_setpoint
    assert fast.linear_jumps == 0


def test_state_arrays_are_read_only_snapshots() -> None:
    """theta, speed and target (rad, rad/s) are arrays of shape (3,) that cannot be written
    in place (that would not reach the model); assigning theta or speed sets the state."""
    m = MotorModel([0.5, 0.6, 0.7])
    for a in (m.theta, m.speed, m.target):
        assert a.shape == (3,) and a.dtype == np.float64
        with pytest.raises(ValueError):
            a[0] = 1.0
    m.speed = np.array([0.1, -0.2, 0.3])
    m.theta = [0.4, 0.5, 0.6]
    assert m.speed.tolist() == [0.1, -0.2, 0.3] and m.theta.tolist() == [0.4, 0.5, 0.6]
    th, sp = m.legs()
    th[0] = sp[0] = 9.0  # copies
    assert m.theta.tolist() == [0.4, 0.5, 0.6] and m.speed.tolist() == [0.1, -0.2, 0.3]
    with pytest.raises(ValueError):
        m.set_target([0.1, 0.2])
