"""The α filter holds α ≤ L without chattering: bounded commanded leg speed, acceleration and
velocity reversals through arming, pattern changes at the limit, limit crossings, holds and
the ramp to rest; it stops at once only when nothing else keeps α ≤ L, and says so."""

from __future__ import annotations

import math

import numpy as np
import pytest
from alpha_support import DT, MAX_ACCEL, SPEC, at_limit, motion

from sim.invariants import InvariantChecker
from sim.virtual import VirtualBus
from tilenode.hardware.motor import MotorConfig
from tilenode.node.control import ACTIVE, HOLD
from tilenode.wire import codec


@pytest.fixture(scope="module")
def switched_at_the_limit() -> dict:
    """B planned to the limit, then A at its limit, then B again (puts), 6 s each."""
    bus = VirtualBus(SPEC, initial=at_limit("B"), motor=MotorConfig(substep=0.002))
    chk = InvariantChecker()
    sent: dict[int, list] = {tid: [] for tid in SPEC.tiles}
    states: list[dict] = []
    violations: list[str] = []

    def each(b: VirtualBus) -> None:
        if not violations:  # the first violation is the test's to report
            try:
                chk(b)
            except AssertionError as e:
                violations.append(str(e))
        for tid, backend in b.backends.items():
            sent[tid].append(backend.sent.copy() if backend.commanded else None)
            st = b.state(tid)
            if st is not None:
                states.append(st)

    bus.run(40, each)
    bus.arm()
    bus.run(600, each)
    bus.put(bus.keys.pattern_set, codec.encode(at_limit("A")))
    bus.run(600, each)
    bus.put(bus.keys.pattern_set, codec.encode(at_limit("B")))
    bus.run(600, each)
    return {"bus": bus, "check": chk, "sent": sent, "states": states, "violations": violations}


@pytest.mark.timeout(300)
def test_pattern_switches_at_the_limit_reverse_a_leg_at_most_6_times_a_second_within_max_accel(
        switched_at_the_limit: dict) -> None:
    run = switched_at_the_limit
    bus, chk = run["bus"], run["check"]
    stats = {tid: motion(s) for tid, s in run["sent"].items()}
    reversals = max(r for r, _ in stats.values())
    accel = max(a for _, a in stats.values())
    assert reversals <= 6 and accel <= MAX_ACCEL + 1e-6, (
        f"worst 1 s: {reversals} reversals of a leg's commanded velocity, commanded "
        f"acceleration up to {accel:.0f} rad/s² (per tile: {stats})")
    assert run["violations"] == []  # α ≤ L, speed, leg limits: every invariant held
    assert set(bus.modes().values()) == {ACTIVE}
    assert chk.worst["alpha_cmd_excess"] > -0.5  # the run does reach α = L ...
    assert chk.worst["alpha_cmd_excess"] <= 1e-6  # ... and never passes it


@pytest.mark.timeout(300)
def test_state_says_which_link_holds_the_tile_back_and_what_fraction_it_applied(
        switched_at_the_limit: dict) -> None:
    states = [s for s in switched_at_the_limit["states"] if s["mode"] == ACTIVE]
    limited = [s for s in states if s["reason"].startswith("alpha near L on ")]
    following = [s for s in states if s["reason"] == ""]
    assert len(limited) > 50 and len(following) > 1000
    assert all(0.0 <= s["applied"] < 1.0 for s in limited)
    assert {s["reason"].split(" on ")[1].split(":")[0] for s in limited} <= {
        "E", "W", "N", "S", "E,W", "W,N", "E,N", "E,W,N", "W,S", "E,S", "E,W,S"}
    assert all(s["applied"] == 1.0 for s in following)
    # an older tile's state, without the field, reads as following its pattern
    old = {k: v for k, v in following[0].items() if k != "applied"}
    from tilenode.wire.messages import TileState, decode

    assert decode(TileState, codec.encode(old)).applied == 1.0


def _armed(initial: dict, **kw) -> tuple[VirtualBus, InvariantChecker]:
    bus = VirtualBus(SPEC, initial=initial, motor=MotorConfig(substep=0.002), **kw)
    chk = InvariantChecker()
    bus.run(40, chk)
    bus.arm()
    bus.run(150, chk)
    assert set(bus.modes().values()) == {ACTIVE}
    return bus, chk


class Setpoints:
    """Each tick, the commanded leg velocity of every tile (rad/s; None: not commanding)."""

    def __init__(self, bus: VirtualBus, chk: InvariantChecker) -> None:
        self.bus, self.chk = bus, chk
        self.last = {tid: b.sent.copy() for tid, b in bus.backends.items() if b.commanded}
        self.speed: dict[int, np.ndarray | None] = dict.fromkeys(bus.backends)

    def tick(self) -> None:
        self.bus.tick()
        self.chk(self.bus)
        for tid, b in self.bus.backends.items():
            prev = self.last.pop(tid, None)
            if b.commanded:
                self.speed[tid] = None if prev is None else (b.sent - prev) / DT
                self.last[tid] = b.sent.copy()
            else:
                self.speed[tid] = None


@pytest.mark.timeout(120)
def test_hold_brakes_from_the_commanded_speed_within_max_accel_then_holds() -> None:
    bus, chk = _armed({"preset": "B", "f_s": 0.5, "f_h": 1.0, "phi_max": 0.08})
    sp = Setpoints(bus, chk)
    while sp.speed[2] is None or np.max(np.abs(sp.speed[2])) < 0.6:
        sp.tick()
    v0 = sp.speed[2]
    bus.put(bus.keys.tile_cmd(2), codec.encode({"op": "hold", "reason": "test hold"}))
    speeds = [v0]
    for _ in range(20):
        sp.tick()
        if sp.speed[2] is None:
            break
        speeds.append(sp.speed[2])
    assert bus.nodes[2].controller.mode == HOLD and bus.backends[2].held
    assert len(speeds) - 1 <= math.ceil(np.max(np.abs(v0)) / MAX_ACCEL / DT) + 1
    steps = np.abs(np.diff(np.array(speeds), axis=0)) / DT
    assert len(speeds) >= 3 and steps.max() <= MAX_ACCEL + 1e-6, speeds  # not 0 at once
    assert np.max(np.abs(speeds[-1])) <= MAX_ACCEL * DT  # the last braking step
    assert bus.nodes[2].controller.reason == "test hold"


@pytest.mark.timeout(120)
def test_ramp_to_rest_continues_from_the_commanded_speed_within_max_accel() -> None:
    bus, chk = _armed({"preset": "B", "f_s": 0.5, "f_h": 1.0, "phi_max": 0.08})
    sp = Setpoints(bus, chk)
    sp.tick()
    bus.kill_coordinator()
    last = {}
    while all(a.controller.mode == ACTIVE for a in bus.nodes.values()):
        last = dict(sp.speed)
        sp.tick()
    assert max(float(np.max(np.abs(v))) for v in last.values()) > 0.3  # moving at loss
    for tid, a in bus.nodes.items():
        assert a.controller.mode == HOLD and a.controller.resting
        jump = float(np.max(np.abs(sp.speed[tid] - last[tid]))) / DT
        assert jump <= MAX_ACCEL + 1e-6, (tid, last[tid], sp.speed[tid])
    assert bus.run_until(lambda b: not any(a.controller.resting for a in b.nodes.values()),
                         600, chk)
