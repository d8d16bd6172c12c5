"""The α filter of one tile against one neighbour (the controller alone, no array): it
slows within max_accel towards α = L and stops there, brakes in time at speed, finds the
edge of a step, and holds α ≤ L next to a neighbour that stops commanding or faults."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from alpha_support import DT, MAX_ACCEL, SPEC, at_limit, motion, peak

from sim.invariants import InvariantChecker
from sim.virtual import VirtualBus
from tilenode.core.arrayspec import LinkSpec
from tilenode.core.kinematics import alpha, forward, inverse
from tilenode.core.patterns import SinePattern, Versioned
from tilenode.hardware.motor import MotorConfig
from tilenode.node.control import HOLD, Controller, TickResult
from tilenode.node.neighbours import Neighbour
from tilenode.wire import codec

L = 100.0
LINK = {"E": LinkSpec("E", (1, 0), (240.0, 0.0), L)}


def level(r: float) -> tuple[float, float, float]:
    return (0.0, 0.0, r)


def neighbour_for_limit_at(r: float) -> Neighbour:
    """A still, level neighbour east, lower, so that α = L when this tile is level at r mm
    (α = √(90² + Δr²) between level plates at D = 240 mm)."""
    pose = level(r - math.sqrt(L * L - 90.0 * 90.0))
    assert alpha(level(r), pose, (240.0, 0.0)) == pytest.approx(L, abs=1e-9)
    return Neighbour(pose, pose, "hold", 0.0)


def _ramping_up(neighbour: Neighbour) -> tuple[Controller, float]:
    """A tile armed at r = 40 mm whose pattern holds it level at 90 mm (the arm ramp
    moves it up at up to 0.6 rad/s), next to ``neighbour``."""
    c = Controller(LINK)
    c.offer_pattern(Versioned(1, 0.0, SinePattern(phi_max=0.0, h_max=0.0, r0=90.0)))
    theta, ok = inverse(level(40.0))
    assert ok and theta is not None
    c.tick(0.0, DT, theta, {"E": neighbour})
    c.arm(0.0, theta)
    return c, 0.0


def _follow(c: Controller, nb: Neighbour, t: float, ticks: int,
            ) -> tuple[list[np.ndarray], list[float], TickResult, float]:
    """Tick ``c`` next to the still neighbour ``nb`` east ``ticks`` times after array time
    ``t`` (s), never over max_accel: (its commanded legs, α of each command, the last
    result, the last t)."""
    cmds, alphas = [], []
    for _ in range(ticks):
        t += DT
        res = c.tick(t, DT, c.theta_cmd, {"E": nb})
        assert not c.over_accel, (t, res.reason)
        cmds.append(np.array(res.theta))
        alphas.append(alpha(res.cmd, nb.pose, (240.0, 0.0)))
    return cmds, alphas, res, t


@pytest.mark.timeout(60)
def test_crossing_towards_the_limit_slows_within_max_accel_and_stops_at_alpha_equal_l() -> None:
    nb = neighbour_for_limit_at(66.0)
    c, t = _ramping_up(nb)
    cmds, alphas, res, t = _follow(c, nb, t, 200)
    assert max(alphas) <= L + 1e-9 and max(alphas) > L - 0.2  # it gets there, not past
    assert c.cmd[2] == pytest.approx(66.0, abs=0.2) and res.reason.startswith(
        "alpha near L on E") and res.applied == 0.0
    reversals, accel = motion(cmds)
    assert reversals == 0 and accel <= MAX_ACCEL + 1e-6
    assert np.max(np.abs(np.diff(cmds, axis=0))) > 0.5 * DT  # it came at speed
    # the neighbour moves away: the tile rejoins its pattern, smoothly
    free = neighbour_for_limit_at(120.0)
    for _ in range(150):
        t += DT
        res = c.tick(t, DT, c.theta_cmd, {"E": free})
        cmds.append(np.array(res.theta))
    assert c.cmd == pytest.approx(level(90.0), abs=1e-9) and res.reason == "" and \
        res.applied == 1.0
    reversals, accel = motion(cmds)
    assert reversals == 0 and accel <= MAX_ACCEL + 1e-6


@pytest.mark.timeout(60)
def test_alpha_wins_over_max_accel_only_when_a_neighbour_jumps_and_the_state_says_so() -> None:
    far = neighbour_for_limit_at(120.0)
    c, t = _ramping_up(far)
    for _ in range(55):  # mid-ramp: moving up at speed
        t += DT
        c.tick(t, DT, c.theta_cmd, {"E": far})
    speed = max(abs(v) for v in c.speed)
    assert speed > MAX_ACCEL * DT  # more than one tick at max_accel can take away
    before = c.theta_cmd
    # the neighbour's next message puts the limit 0.01 mm of α ahead: no braking within
    # max_accel can stop in time
    here = c.cmd[2]
    jump = neighbour_for_limit_at(here + 0.01 / (math.sqrt(L * L - 8100.0) / L))
    t += DT
    res = c.tick(t, DT, c.theta_cmd, {"E": jump})
    assert c.over_accel and res.reason.startswith("alpha at L on E: ")
    assert res.alpha["E"] <= L + 1e-9 and alpha(res.cmd, jump.pose, (240.0, 0.0)) <= L + 1e-9
    moved = max(abs(a - b) for a, b in zip(res.theta, before, strict=True))
    assert moved < speed * DT - MAX_ACCEL * DT * DT  # harder than the bound: α wins


@pytest.mark.timeout(60)
def test_approaching_the_limit_at_speed_brakes_in_time_within_max_accel() -> None:
    """A 2 Hz, 15 mm height oscillation (legs at up to ~2 rad/s) towards a still neighbour
    whose limit cuts it at r = 78 mm: braking after reaching the limit would need far more
    than max_accel, so the tile must start braking before it."""
    nb = neighbour_for_limit_at(78.0)
    c = Controller(LINK)
    pattern = SinePattern(f_s=2.0, f_h=2.0, phi_max=0.0, h_max=15.0, r0=70.0)
    c.offer_pattern(Versioned(1, 0.0, pattern))
    theta, ok = inverse(pattern.pose(0.0, 0.0))
    assert ok and theta is not None
    c.tick(0.0, DT, theta, {"E": nb})
    c.arm(0.0, theta)
    cmds, alphas, _, _ = _follow(c, nb, 0.0, 300)
    v = np.diff(np.array(cmds), axis=0) / DT
    assert np.abs(v).max() > 1.5  # at speed
    assert L - 0.2 < max(alphas) <= L + 1e-9
    _, accel = motion(cmds)
    assert accel <= MAX_ACCEL + 1e-6


def _guard_for_limit_at(r: float, forward) -> tuple:
    c = Controller(LINK)
    g = c.guard
    g.forward = forward
    g.begin({"E": neighbour_for_limit_at(r)})
    return g


@pytest.mark.timeout(60)
def test_bisection_returns_only_fractions_it_found_safe_where_alpha_is_not_monotone() -> None:
    # along this step the height goes 60 → 80 mm with a dip back to 60 in the middle: α
    # (limit at r = 66 mm) is safe near s = 0 and s = 0.55, unsafe between and at the end
    def forward(theta):
        s = theta[0] / 0.1
        r = 60.0 + 20.0 * s if abs(s - 0.55) > 0.06 else 60.0
        return level(r)

    g = _guard_for_limit_at(66.0, forward)
    v = g.filter((0.0, 0.0, 0.0), level(60.0), (0.1, 0.1, 0.1), None, lambda: 0.0, DT)
    assert g.headroom(g.worst(v.pose)) >= 0.0  # whatever it found, it is safe
    assert v.alphas["E"] <= L + 1e-9 and 0.0 <= v.s < 1.0


@pytest.mark.timeout(60)
def test_alpha_is_monotone_along_one_tick_steps_near_the_limit_and_bisection_finds_the_edge(
        ) -> None:
    """On the real kinematics, along random one-tick steps (legs at up to max_speed) that
    cross the limit, α has no interior maximum above its ends, and the guard's fraction is
    the largest safe prefix of a dense scan to within the bisection's 2⁻⁹."""
    rng = random.Random(7)
    checked = 0
    for _ in range(300):
        pose0 = (rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 0.2), rng.uniform(55, 85))
        theta0, ok = inverse(pose0)
        if not ok or theta0 is None:
            continue
        step = [rng.uniform(-1, 1) * 2.5 * DT for _ in range(3)]
        theta1 = tuple(a + b for a, b in zip(theta0, step, strict=True))
        p0, p1 = forward(theta0), forward(theta1)
        ahead = (pose0[0] + rng.uniform(-0.3, 0.3), rng.uniform(0.0, 0.2), rng.uniform(40, 100))
        a0, a1 = alpha(p0, ahead, (240.0, 0.0)), alpha(p1, ahead, (240.0, 0.0))
        if not a0 < a1:
            continue
        lim = 0.5 * (a0 + a1)  # the step crosses the limit halfway in α
        link = {"E": LinkSpec("E", (1, 0), (240.0, 0.0), lim)}
        c = Controller(link)
        c.guard.brake_accel = math.inf  # no braking barrier: the hard edge alone
        c.guard.begin({"E": Neighbour(ahead, ahead, "hold", 0.0)})
        dense = [alpha(forward(tuple(a + k / 512 * b for a, b in zip(theta0, step,
                                                                     strict=True))),
                        ahead, (240.0, 0.0)) for k in range(513)]
        assert max(dense) <= max(a0, a1) + 1e-9  # no bump between the ends
        edge = next(k for k, a in enumerate(dense) if a > lim) - 1
        v = c.guard.filter(theta0, p0, theta1, p1, lambda: 0.0, DT)
        assert v.alphas["E"] <= lim + 1e-9
        assert abs(v.s - edge / 512) <= 2.0 ** -9 + 1 / 512
        checked += 1
    assert checked > 60


@pytest.mark.timeout(60)
@pytest.mark.parametrize(("f", "rejoins"), [(2.0, True), (2.5, False)])
def test_a_pattern_beyond_the_bounds_is_commanded_within_max_speed_and_max_accel(
        f: float, rejoins: bool) -> None:
    """Tilt and height at 2 Hz ask more than 2.5 rad/s of a leg (the tile lags there and
    lands on the pattern again where it asks less); at 2.5 Hz also more than 40 rad/s²
    (the tile lags it throughout)."""
    c = Controller({})
    pattern = SinePattern(f_s=f, f_h=f, phi_max=0.08, h_max=15.0)
    c.offer_pattern(Versioned(1, 0.0, pattern))
    theta, ok = inverse(pattern.pose(0.0, 0.0))
    assert ok and theta is not None
    c.tick(0.0, DT, theta, {})
    c.arm(0.0, theta)
    t, cmds, exact = 0.0, [], 0
    for _ in range(300):
        t += DT
        res = c.tick(t, DT, c.theta_cmd, {})
        cmds.append(np.array(res.theta))
        exact += res.cmd == pattern.pose(t, 0.0)
    want = np.array([inverse(pattern.pose(k * DT, 0.0))[0] for k in range(100, 301)])
    asked = np.diff(want, axis=0) / DT
    assert np.abs(asked).max() > 2.5
    assert ((np.abs(np.diff(asked, axis=0)) / DT).max() > MAX_ACCEL) == (not rejoins)
    v = np.diff(np.array(cmds), axis=0) / DT
    assert np.abs(v).max() <= 2.5 + 1e-9
    assert (np.abs(np.diff(v, axis=0)) / DT).max() <= MAX_ACCEL + 1e-6
    assert (exact > 100) == rejoins  # on the pattern for a good part of every cycle


def _b_at_limit_before_peak(before: float) -> tuple[VirtualBus, InvariantChecker]:
    """2 × 3 armed on B planned to its limit, stopped ``before`` s before α reaches L."""
    bus = VirtualBus(SPEC, initial=at_limit("B"), seed=1,
                     motor=MotorConfig(substep=0.002))
    chk = InvariantChecker()
    bus.run(40, chk)
    bus.arm()
    bus.run(150, chk)
    t_peak, period = peak("B")
    node = bus.nodes[1]
    assert bus.run_until(lambda b: (t_peak - node.sync.array_time(b.now)) % period < before,
                         int(period * 100), chk)
    return bus, chk


@pytest.mark.timeout(120)
def test_alpha_stays_within_l_of_a_neighbour_that_stops_commanding_while_its_legs_settle(
        ) -> None:
    """B at its limit: tile 1 dies just before α reaches L, its neighbour 2 brakes and
    holds while tile 3 next to it runs on at the limit. Tile 2's legs still move after its
    last command; it shares that command while they settle, so tile 3 keeps α ≤ L against
    wherever tile 2's plate is (found by the stateful test)."""
    bus, chk = _b_at_limit_before_peak(0.15)
    bus.run(8, chk)
    bus.kill_tile(1)
    bus.run(1, chk)
    bus.put(bus.keys.pattern_set, codec.encode(at_limit("A")))
    bus.run(60, chk)
    assert bus.nodes[2].controller.mode == HOLD and chk.worst["alpha_cmd_excess"] > -0.2


@pytest.mark.timeout(120)
@pytest.mark.parametrize("before_peak", [0.1, 0.05, 0.02])
def test_alpha_stays_within_l_of_a_neighbour_whose_device_faults_at_the_limit(
        before_peak: float) -> None:
    """B at its limit: tile 2's device is unplugged ``before_peak`` s before α reaches L.
    It stops commanding, but its motors run on to their last setpoint; tiles 1, 3 and 5 run
    on at the limit and must keep α ≤ L against wherever its plate is."""
    bus, chk = _b_at_limit_before_peak(before_peak)
    bus.backends[2].inject("unplugged")
    bus.run(60, chk)
    assert bus.nodes[2].controller.mode == "fault" and chk.worst["alpha_cmd_excess"] > -0.2


def test_a_neighbour_heard_long_ago_is_extrapolated_only_a_few_ticks() -> None:
    """After a stall of this tile's own process (1.2 s at 50 Hz) every neighbour's last
    message is old; the guard checks where a late neighbour would be had it stepped on, but
    only a few ticks ahead: imagined 60 ticks ahead it would be far from any pose the plate
    can reach in that time, and the tile would report (and fight) an α no plate has."""
    from tilenode.core.geometry import DEFAULT_GEOMETRY
    from tilenode.node.guard import AlphaGuard

    dt = 0.02
    guard = AlphaGuard({"E": LinkSpec("E", (1, 0), (240.0, 0.0), 100.0)}, DEFAULT_GEOMETRY,
                       forward)
    cmd, nxt = (0.0, 0.05, 70.0), (0.0, 0.053, 70.4)  # one tick of a swing
    nb = Neighbour(next_pose=nxt, pose=cmd, mode="active", heard=0.0, cmd=cmd, t=10.0)
    mine = (0.0, 0.0, 70.0)
    guard.begin({"E": nb}, t=10.0 + 1.2, dt=dt)
    worst = guard.worst(mine, exact=True)[0]
    assert worst < alpha(mine, nxt, (240.0, 0.0)) + 5.0  # mm: a few ticks of its motion
    guard.begin({"E": nb}, t=10.0, dt=dt)  # on time (its next pose is for now): as shared
    assert guard.worst(mine, exact=True)[0] == pytest.approx(
        max(alpha(mine, nxt, (240.0, 0.0)), alpha(mine, cmd, (240.0, 0.0))), abs=1e-9)
