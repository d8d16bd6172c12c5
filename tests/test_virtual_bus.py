"""The virtual bus itself (routing, liveliness, determinism) and agent behaviours it pins down."""

from __future__ import annotations

import numpy as np
import pytest

from sim.invariants import InvariantChecker
from sim.virtual import VirtualBus
from tilenode.analysis import kinematics as kin
from tilenode.analysis import planner
from tilenode.core.arrayspec import ArraySpec, grid_tiles
from tilenode.core.patterns import merge
from tilenode.node.control import ACTIVE, FAULT, HOLD, INACTIVE, ControlConfig
from tilenode.wire import codec

SPEC = ArraySpec(tiles=grid_tiles(2, 3))  # ids 1..3 on j = 0, 4..6 on j = 1
INITIAL = {"preset": "A", "phi_max": 0.08}


def _armed_bus(**kw) -> tuple[VirtualBus, InvariantChecker]:
    bus = VirtualBus(SPEC, initial=INITIAL, **kw)
    chk = InvariantChecker()
    bus.run(40, chk)  # arming needs a steady heartbeat for agent.STEADY = 0.3 s
    assert set(bus.modes().values()) == {INACTIVE}
    bus.arm()
    bus.run(150, chk)
    assert set(bus.modes().values()) == {ACTIVE}, bus.modes()
    return bus, chk


def test_links_reach_exactly_the_facing_neighbour() -> None:
    bus = VirtualBus(SPEC, initial=INITIAL)
    bus.run(12)  # the first pattern applies lead = 0.08 s after the coordinator starts
    # tile 2 at (1, 0) has W (tile 1), E (tile 3), N (tile 5); nothing to the south
    assert sorted(bus.nodes[2].neighbours) == ["E", "N", "W"]
    assert sorted(bus.nodes[1].neighbours) == ["E", "N"]
    assert bus.nodes[2].neighbours["W"].heard == pytest.approx(bus.now - bus.dt)  # 1 tick
    assert bus.nodes[2].neighbours.tokens() == {"E": True, "N": True, "W": True}
    assert bus.coordinator is not None and bus.coordinator.tiles_up == {
        str(t) for t in SPEC.tiles}
    assert bus.state(6)["mode"] == INACTIVE


@pytest.mark.timeout(360)  # two long runs, CPU-bound: slow on a loaded host
def test_runs_are_deterministic() -> None:
    a, _ = _armed_bus()
    b, _ = _armed_bus()
    assert a.states == b.states
    assert np.array_equal(a.backends[4].model.theta, b.backends[4].model.theta)


def test_killed_tile_neighbours_hold_at_once_and_revived_tile_rejoins() -> None:
    bus, chk = _armed_bus()
    bus.kill_tile(2)
    bus.run(1, chk)  # liveliness delete: seen at the next tick
    assert {t: m for t, m in bus.modes().items() if t in (1, 3, 5)} == {1: HOLD, 3: HOLD,
                                                                         5: HOLD}
    assert bus.coordinator is not None and "2" not in bus.coordinator.tiles_up
    bus.run(50, chk)
    bus.start_tile(2)
    bus.run(40, chk)
    assert bus.nodes[2].controller.mode == INACTIVE
    bus.arm()
    bus.run(200, chk)
    assert set(bus.modes().values()) == {ACTIVE}
    k = {t: a.controller.k for t, a in bus.nodes.items()}
    t = bus.nodes[2].sync.array_time(bus.now)
    target = bus.nodes[2].controller.current.pattern.pose(t, k[2])
    assert np.allclose(bus.nodes[2].controller.cmd, target, atol=1e-6)  # in phase again


def test_coordinator_death_ramps_to_rest_within_limits_and_holds() -> None:
    bus, chk = _armed_bus()
    bus.kill_coordinator()
    bus.run(25, chk)  # within the 0.3 s clock timeout: still following the pattern
    assert set(bus.modes().values()) == {ACTIVE}
    bus.run(10, chk)
    assert set(bus.modes().values()) == {HOLD}
    assert bus.run_until(lambda b: not any(a.controller.resting for a in b.nodes.values()),
                         600, chk)
    assert chk.worst["ramp_speed"] <= bus.control.ramp_speed + 1e-9
    rest = np.asarray(bus.control.rest)
    for tid in bus.nodes:
        last = kin.forward(bus.backends[tid].sent, bus.geometry)  # the last setpoint
        assert np.allclose(last[1:], rest[1:], atol=1e-3)
        assert np.allclose(bus.pose(tid)[1:], rest[1:], atol=0.05)  # motor tracking lag


@pytest.mark.parametrize("lag", [0.0, 0.04, 0.25])
def test_a_host_stall_longer_than_the_clock_timeout_is_not_a_lost_coordinator(lag) -> None:
    """0.35 s with nothing running (> the 0.3 s clock timeout), the coordinator's next clock
    up to 0.25 s after the tiles resume: the silence was the host's, the tiles stay active."""
    bus, chk = _armed_bus()
    bus.stall(0.35, coordinator_lag=lag)
    bus.run(60, chk)
    assert set(bus.modes().values()) == {ACTIVE}, {
        t: a.controller.reason for t, a in bus.nodes.items()}


def test_a_coordinator_that_dies_during_a_host_stall_is_lost_a_timeout_after_it() -> None:
    bus, chk = _armed_bus()
    bus.kill_coordinator()
    bus.stall(0.35)
    bus.run(29, chk)  # 0.29 s after the tiles resumed: the coordinator may yet be heard
    assert set(bus.modes().values()) == {ACTIVE}
    bus.run(3, chk)
    assert set(bus.modes().values()) == {HOLD}
    assert {a.controller.reason for a in bus.nodes.values()} == {"coordinator clock lost"}


@pytest.mark.parametrize("announce", [True, False])
def test_coordinator_restart_holds_whatever_arrives_first(announce: bool) -> None:
    """A new epoch on the clock (array time restarted) must not be applied as a phase step
    while the tile still follows the old pattern, even if the clock beats the pattern."""
    bus, chk = _armed_bus()
    bus.kill_coordinator()
    bus.run(10, chk)  # shorter than the clock timeout: tiles are still active
    assert set(bus.modes().values()) == {ACTIVE}
    c = bus.start_coordinator(announce=announce)
    bus.run(2, chk)
    assert all(a.sync.epoch == c.epoch for a in bus.nodes.values())
    assert set(bus.modes().values()) == {HOLD}, {t: a.controller.reason for t, a in
                                                 bus.nodes.items()}
    bus.run(120, chk)  # the pattern of the new epoch arrives (republished after 1 s)
    assert set(bus.modes().values()) == {HOLD}  # nothing moves until re-armed
    assert all(a.controller.current is not None and a.controller.current.version == 1
               for a in bus.nodes.values())
    bus.arm()
    bus.run(150, chk)
    assert set(bus.modes().values()) == {ACTIVE}


def test_unplugged_tile_faults_holds_and_needs_a_rearm() -> None:
    bus, chk = _armed_bus()
    bus.backends[2].inject("unplugged")
    bus.run(1, chk)
    assert bus.nodes[2].controller.mode == FAULT and "unplugged" in bus.state(2)["reason"]
    bus.run(30, chk)  # the checker asserts no setpoint and legs still after 0.15 s
    bus.backends[2].inject(None)
    bus.run(30, chk)
    assert bus.nodes[2].controller.mode == HOLD  # replugging alone does not move it
    bus.arm()
    bus.run(150, chk)
    assert bus.nodes[2].controller.mode == ACTIVE


def test_rearm_while_active_or_ramping_keeps_the_setpoint_continuous() -> None:
    """An arm put while a tile moves must not jump its setpoint back to the (lagging)
    measured legs: the checker bounds the step between consecutive setpoints."""
    bus, chk = _armed_bus()
    bus.put(bus.keys.pattern_set, codec.encode({"f_s": 2.0, "f_h": 2.0}))
    bus.run(200, chk)
    assert bus.errors == [] and chk.worst["speed"] > 1.5  # legs near the speed limit
    for _ in range(8):  # re-arm at different phases of the motion
        bus.arm()
        bus.run(13, chk)
    assert set(bus.modes().values()) == {ACTIVE}
    bus.kill_coordinator()
    bus.run(40, chk)  # now ramping to rest
    assert all(a.controller.resting for a in bus.nodes.values())
    c = bus.start_coordinator()
    bus.run(5, chk)
    assert all(a.sync.epoch == c.epoch for a in bus.nodes.values())
    bus.arm()
    bus.run(100, chk)


def test_forwarded_command_reaches_the_next_tile() -> None:
    bus, chk = _armed_bus()
    cmd = {"op": "forward", "dir": "N", "hops": 2, "cmd": {"op": "hold", "reason": "fwd test"}}
    bus.put(bus.keys.tile_cmd(2), codec.encode(cmd))
    bus.run(3, chk)
    a5 = bus.nodes[5]  # (1, 1), north of tile 2 at (1, 0)
    assert a5.controller.mode == HOLD and a5.controller.reason == "fwd test"
    assert all(a.stats["bad_messages"] == 0 for a in bus.nodes.values())
    # a command that cannot be re-encoded (a 31-digit int) is rejected where it arrives
    bus.put(bus.keys.tile_cmd(3), b'{"op": "forward", "dir": "N", "hops": 2, "cmd": {"x": 1' +
            b"0" * 30 + b"}}")
    bus.run(2, chk)
    assert bus.nodes[3].stats["bad_messages"] == 1
    assert bus.state(3)["error"].startswith(bus.keys.tile_cmd(3) + ": cmd")


@pytest.mark.parametrize("op", ["arm", "forward"])
def test_a_neighbour_cannot_arm_or_relay_through_a_link_port(op: str) -> None:
    """A tile identity may put on its own link ports; a command forwarded there may only
    make its neighbours safer (hold, disarm): a forged arm leaves every tile inactive."""
    bus = VirtualBus(ArraySpec(tiles=grid_tiles(1, 3)), initial={"preset": "A",
                                                                 "phi_max": 0.08})
    chk = InvariantChecker()
    bus.run(60, chk)
    assert set(bus.modes().values()) == {INACTIVE}
    inner = {"op": "arm"} if op == "arm" else {"op": "forward", "dir": "E", "hops": 2,
                                               "cmd": {"op": "arm"}}
    forged = codec.encode({"fwd": {"op": "forward", "dir": "E", "hops": 2, "cmd": inner}})
    for _ in range(10):  # tile 1 (0, 0) says it on its E port, to tile 2 at (1, 0)
        bus.put(bus.keys.link((0, 0), "E"), forged)
        bus.run(5, chk)
    assert set(bus.modes().values()) == {INACTIVE}, bus.modes()
    assert bus.state(2)["error"].startswith(f"{op} refused: forwarded from neighbour W")
    assert bus.state(3)["error"] == ""  # a refused command is not passed on
    # the operator's arm still works, and a forwarded hold still travels
    bus.arm()
    bus.run(20, chk)
    assert set(bus.modes().values()) == {ACTIVE}
    hold = {"fwd": {"op": "forward", "dir": "E", "hops": 2, "cmd": {"op": "hold",
                                                                  "reason": "nb says stop"}}}
    bus.put(bus.keys.link((0, 0), "E"), codec.encode(hold))
    bus.run(3, chk)
    assert bus.modes() == {1: ACTIVE, 2: HOLD, 3: HOLD}


def test_tiles_use_the_array_tolerance_the_coordinator_validated_with() -> None:
    """--tolerance reaches the tiles: a pattern that needs 1.5 of the array's 3 mm of
    tolerance is accepted by the coordinator and run by tiles with the same tolerance up
    to α ≈ L + 1.5 mm; tiles at tolerance 0 would keep α ≤ L, refusing at run time what
    the coordinator accepted."""
    spec = ArraySpec(spacing=240.0, material=100.0, tolerance=3.0, tiles=grid_tiles(1, 3))
    links = planner.chain_links(240.0, 3, material=100.0)
    base = merge(None, {"preset": "B"})
    phi = planner.plan(base, links, "phi_max", 0.0, 0.6, tolerance=1.5).value
    exact = planner.plan(base, links, "phi_max", 0.0, 0.6, tolerance=0.0).value
    assert phi > exact + 1e-3  # the tolerance buys tilt
    worst: dict[float, float] = {}
    for tol in (3.0, 0.0):
        bus = VirtualBus(spec, initial={"preset": "B", "phi_max": phi},
                         control=ControlConfig(tolerance=tol))
        chk = InvariantChecker()  # α of the commanded poses, against L + 3 mm
        bus.run(60, chk)
        bus.arm()
        bus.run(600, chk)
        assert bus.errors == []  # the coordinator accepted it
        worst[tol] = chk.worst["alpha_cmd_excess"] + 3.0  # worst commanded α − L (mm)
    assert worst[3.0] > 1.0  # the tiles used the tolerance the coordinator allowed
    assert worst[0.0] <= 1e-6  # without it they would not have


def test_an_early_arm_is_kept_until_the_tile_is_ready_and_answered_in_the_state() -> None:
    """An arm right after start-up (neighbours not yet steady) is carried out as soon as
    every tile is ready (within 0.3 s here), and each tile says so in its state."""
    bus = VirtualBus(ArraySpec(tiles=grid_tiles(1, 3)), initial={"preset": "A",
                                                                 "phi_max": 0.08})
    chk = InvariantChecker()
    bus.run(5, chk)
    bus.put(bus.keys.arm, codec.encode({"op": "arm", "id": "r1"}))
    bus.run(2, chk)
    early = {t: bus.state(t)["arm"] for t in bus.nodes}
    assert all(a["id"] == "r1" and a["result"] == "pending" for a in early.values()), early
    assert "steady heartbeat" in early[2]["reason"] or "clock" in early[2]["reason"]
    assert ACTIVE not in bus.modes().values()
    assert bus.run_until(lambda b: set(b.modes().values()) == {ACTIVE}, 60, chk)
    assert {t: bus.state(t)["arm"]["result"] for t in bus.nodes} == {1: "armed", 2: "armed",
                                                                     3: "armed"}


def test_an_arm_the_tile_cannot_carry_out_is_refused_with_the_reason_after_its_wait() -> None:
    bus = VirtualBus(ArraySpec(tiles=grid_tiles(1, 3)), initial={"preset": "A",
                                                                 "phi_max": 0.08})
    chk = InvariantChecker()
    bus.run(60, chk)
    bus.kill_tile(3)
    bus.run(5, chk)
    bus.put(bus.keys.arm, codec.encode({"op": "arm", "id": 7}))
    bus.run(400, chk)  # 4 s: still waiting for the neighbour
    assert bus.state(2)["arm"] == {"id": 7, "result": "pending",
                                   "reason": "waiting for neighbour E"}
    assert bus.modes() == {1: ACTIVE, 2: INACTIVE}
    bus.run(110, chk)  # past the 5 s wait
    assert bus.state(2)["arm"] == {"id": 7, "result": "refused",
                                   "reason": "waiting for neighbour E"}
    assert bus.state(2)["error"] == "arm refused: waiting for neighbour E"
    bus.start_tile(3)  # the neighbour comes back: a refused arm stays refused
    bus.run(100, chk)
    assert bus.modes()[2] == INACTIVE


def _pending_arm(rid: int) -> VirtualBus:
    """1 × 3 running, tile 3 killed, tile 2 asked to arm (``rid``): its arm waits."""
    bus = VirtualBus(ArraySpec(tiles=grid_tiles(1, 3)), initial={"preset": "A",
                                                                 "phi_max": 0.08})
    bus.run(60)
    bus.kill_tile(3)
    bus.run(5)
    bus.put(bus.keys.tile_cmd(2), codec.encode({"op": "arm", "id": rid}))
    bus.run(10)
    assert bus.state(2)["arm"]["result"] == "pending"
    return bus


def test_a_hold_before_the_tile_is_ready_refuses_its_pending_arm() -> None:
    # the operator's hold wins: the tile must not start moving once its neighbour is back
    bus = _pending_arm(9)
    bus.put(bus.keys.tile_cmd(2), codec.encode({"op": "hold", "reason": "operator"}))
    bus.run(2)
    assert bus.state(2)["arm"] == {"id": 9, "result": "refused",
                                   "reason": "a hold came before the tile was ready"}
    assert bus.state(2)["error"] == "arm refused: a hold came before the tile was ready"
    bus.start_tile(3)
    bus.run(100)  # 1 s with the neighbour back: the refused arm is not carried out
    assert bus.modes()[2] != ACTIVE


def test_a_disarm_drops_a_pending_arm() -> None:
    bus = _pending_arm(4)
    bus.put(bus.keys.tile_cmd(2), codec.encode({"op": "disarm", "id": 5}))
    bus.run(2)
    assert bus.state(2)["arm"] == {"id": 5, "result": "disarmed", "reason": ""}
    bus.start_tile(3)
    bus.run(100)  # 1 s with the neighbour back, within the arm's 5 s: it stays disarmed
    assert bus.modes()[2] == INACTIVE


def _arm_reason(bus: VirtualBus, tid: int) -> str:
    """Arm one tile and return why it waits (its pending answer's reason)."""
    bus.put(bus.keys.tile_cmd(tid), codec.encode({"op": "arm", "id": "p"}))
    bus.run(2)
    answer = bus.state(tid)["arm"]
    assert answer["id"] == "p" and answer["result"] == "pending", answer
    return answer["reason"]


def test_arm_waits_for_a_steady_heartbeat_from_a_restarted_neighbour() -> None:
    bus = VirtualBus(ArraySpec(tiles=grid_tiles(1, 3)), initial={"preset": "A",
                                                                 "phi_max": 0.08})
    bus.run(60)
    bus.kill_tile(3)
    bus.run(20)
    bus.start_tile(3)
    bus.run(10)  # tile 3's links are back for 0.1 s, less than the 0.3 s asked for
    assert _arm_reason(bus, 2) == "waiting for a steady heartbeat from E"
    assert bus.run_until(lambda b: b.modes()[2] == ACTIVE, 40)


def test_arm_waits_for_a_pattern() -> None:
    bus = VirtualBus(ArraySpec(tiles=grid_tiles(1, 2)), coordinator=False)
    bus.run(40)  # neighbours steady, no coordinator
    bus.start_coordinator(announce=False)  # its first pattern message is lost
    bus.run(50)  # the clock settles; the pattern comes with the 1 s republish
    assert _arm_reason(bus, 1) == "no pattern yet"
    assert bus.run_until(lambda b: b.modes()[1] == ACTIVE, 100)


def test_arm_waits_for_the_clock_estimate_to_settle() -> None:
    bus = VirtualBus(ArraySpec(tiles=grid_tiles(1, 2)), initial={"preset": "A",
                                                                 "phi_max": 0.08})
    bus.run(60)  # neighbours steady
    bus.kill_coordinator()
    bus.run(5)
    bus.start_coordinator()  # a new epoch: the tiles estimate its clock afresh
    bus.run(8)  # a few clock messages: still within the 0.3 s settling time
    assert _arm_reason(bus, 1) == "clock estimate still settling"
    assert bus.run_until(lambda b: b.modes()[1] == ACTIVE, 60)


def test_a_silent_neighbour_whose_token_stays_is_lost_after_the_neighbour_timeout() -> None:
    """A stalled tile (its process blocked, its liveliness token still up) is found by the
    missing heartbeat alone: its neighbour holds within the 0.12 s timeout (+ one tick)."""
    silent = {"on": False}

    def drop(key: str, dest: object) -> bool:  # tile 3 at (2, 0) stops talking to tile 2
        return silent["on"] and key == "dms/link/2/0/W" and dest == 2

    bus = VirtualBus(ArraySpec(tiles=grid_tiles(1, 3)), initial={"preset": "A",
                                                                 "phi_max": 0.08}, drop=drop)
    chk = InvariantChecker()
    bus.run(60, chk)
    bus.arm()
    bus.run(50, chk)
    assert set(bus.modes().values()) == {ACTIVE}
    silent["on"] = True
    t0 = bus.now
    assert bus.run_until(lambda b: b.modes()[2] == HOLD, 30, chk)
    assert bus.state(2)["reason"] == "neighbour E lost"
    assert 0.12 <= bus.now - t0 <= 0.12 + 2 * bus.dt + 1e-9
    assert bus.modes()[1] == ACTIVE  # a hold spreads only to the tile that lost its neighbour
