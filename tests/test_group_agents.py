"""Several agents in one process (``tilenode group``) behave like separate processes."""

from __future__ import annotations

import time

import pytest
from faultkit import MOVING, all_active, first, in_phase, links_seen, states

from sim.monitor import Monitor
from sim.spawn import ArrayProcesses, SpawnConfig

pytestmark = pytest.mark.timeout(120)


def test_grouped_agents_follow_the_pattern_and_change_version_together() -> None:
    procs = ArrayProcesses(SpawnConfig(grid="2x3", pattern=MOVING, agents_per_process=3,
                                       state_rate=0,
                                       tile_args=("--neighbour-timeout", "0.5", "--clock-timeout",
                                                  "1.0", "--overrun-limit", "100")))
    with procs, Monitor(procs.endpoint, history=5000) as mon:
        assert len({p.pid for p in procs.agents.values()}) == 2  # 6 tiles, 2 processes
        assert mon.wait_for(lambda m: all_active(m, 6), 60), {
            t: (s["mode"], s["reason"]) for t, s in mon.snapshot().items()}
        v0 = mon.latest[1]["version"]
        mon.put(mon.keys.pattern_set, b'{"f_s": 0.5}')
        assert mon.wait_for(lambda m: all(s["version"] > v0 for s in m.latest.values()), 10)
        t0 = max(s["t"] for s in mon.snapshot().values())
        time.sleep(3.0)
        for tid in range(1, 7):
            n, err = in_phase(mon, tid, t0 + 1.5)
            assert n > 20 and err < 1e-6, (tid, n, err)
            # each keeps its own links: corner tiles have 2, the middle ones 3
            assert len(mon.latest[tid]["material"]) == (3 if tid in (2, 5) else 2)
        # an observer on Zenoh sees the links inside a group (mirrored while it listens)
        # as well as those between groups, at the tick rate
        seen = links_seen(mon)
        inside, across = mon.keys.link((0, 0), "E"), mon.keys.link((0, 0), "N")
        assert seen.get(inside, 0) > 50 and seen.get(across, 0) > 50, seen
    assert all(c == 0 for c in procs.stop().values())


def _switch(mon: Monitor, v0: int) -> dict[int, tuple[float, float, float]]:
    """Tile → (last tick of v0, apply_at of v0 + 1, first tick of v0 + 1), array time s."""
    pattern = next(p for p in mon.patterns if p["version"] == v0 + 1)
    out = {}
    for tid in range(1, 7):
        st = [s for s in states(mon, tid) if s["t"] is not None]
        out[tid] = (max(s["t"] for s in st if s["version"] == v0), pattern["apply_at"],
                    min(s["t"] for s in st if s["version"] == v0 + 1))
    return out


@pytest.mark.parametrize("per_process", [3, 1], ids=["grouped", "separate"])
def test_the_same_array_grouped_and_separate_moves_the_same_and_holds_for_a_dead_tile(
        per_process: int) -> None:
    """2 × 3 tiles, as two groups of a row each (links along a row in memory, across rows
    over Zenoh) or as six processes: the same switch at apply_at, the same pattern, and when
    tile 2 dies (injected in its group; SIGKILL alone) its neighbours 1, 3 (same row) and 5
    (other row) hold while 4 and 6 carry on."""
    grouped = per_process > 1
    die_after = 8.0  # s after tile 2's first active tick (grouped)
    procs = ArrayProcesses(SpawnConfig(
        grid="2x3", pattern=MOVING, agents_per_process=per_process, state_rate=0,
        tile_args=("--neighbour-timeout", "0.5", "--clock-timeout", "1.0",
                   "--overrun-limit", "100",
                   *(["--test-die", f"2:{die_after}"] if grouped else []))))
    with procs, Monitor(procs.endpoint, history=20000) as mon:
        assert len({p.pid for p in procs.agents.values()}) == 6 // per_process
        assert mon.wait_for(lambda m: all_active(m, 6), 60), {
            t: (s["mode"], s["reason"]) for t, s in mon.snapshot().items()}
        v0 = mon.latest[1]["version"]
        mon.put(mon.keys.pattern_set, b'{"f_s": 0.5}')
        assert mon.wait_for(lambda m: all(s["version"] > v0 for s in m.latest.values()), 10)
        t0 = max(s["t"] for s in mon.snapshot().values())
        time.sleep(2.5)
        for tid, (old, apply_at, new) in _switch(mon, v0).items():
            assert old < apply_at <= new + 1e-9 and new - apply_at < 0.25, (tid, old, new)
        for tid in range(1, 7):
            n, err = in_phase(mon, tid, t0 + 1.0)
            assert n > 50 and err < 1e-6, (tid, n, err)
        if grouped:  # tile 2 dies by itself; the rest of its group carries on
            assert mon.wait_for(lambda m: m.latest[1]["mode"] == "hold", 15)
            t_kill = states(mon, 2)[-1]["mono"]  # its last tick
            assert procs.agents[2].poll() is None
        else:
            t_kill = time.monotonic()
            procs.agents[2].kill()
            procs.agents[2].wait(5)
            assert mon.wait_for(lambda m: m.latest[1]["mode"] == "hold", 5)
        time.sleep(1.0)
        for tid, d in ((1, "E"), (3, "W"), (5, "S")):
            hold = first(mon, tid, t_kill, lambda s: s["mode"] == "hold")
            assert hold is not None and hold["reason"] == f"neighbour {d} lost", (tid, hold)
            # liveliness: in memory (1, 3 grouped) or through the router (5, and all apart)
            assert hold["mono"] - t_kill < 0.3, (tid, hold["mono"] - t_kill)
        for tid in (4, 6):
            after = [s for s in states(mon, tid) if s["mono"] > t_kill]
            assert len(after) > 50 and all(s["mode"] == "active" for s in after), tid
    codes = procs.stop()
    assert all(c == 0 for t, c in codes.items() if grouped or t != "tile2"), codes
