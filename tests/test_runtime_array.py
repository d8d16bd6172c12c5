"""Multi-process runtime tests: a coordinator and 10 tile processes over real Zenoh (loopback)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.monitor import Monitor
from sim.spawn import ArrayProcesses, SpawnConfig
from tilenode.core.patterns import Versioned, phase_index

pytestmark = pytest.mark.timeout(180)

# φ_max below the planner's maximum so that f_s = 0.5 Hz stays feasible (L = 100 mm, D = 240 mm)
INITIAL = json.dumps({"preset": "A", "phi_max": 0.08})


def _pattern(msg: dict) -> tuple[int, float, object]:
    v = Versioned.from_dict(msg)
    return v.version, v.apply_at, v.pattern


@pytest.fixture(scope="module")
def array():
    # generous fault timeouts: this test is about pattern changes, and a loaded 2-core
    # machine can stall a process for longer than the default 0.12 s heartbeat timeout
    # and a longer apply_at lead, so a pattern message delayed by the load still arrives in time
    procs = ArrayProcesses(SpawnConfig(grid="2x5", pattern=INITIAL, tile_args=(
        "--neighbour-timeout", "1.0", "--clock-timeout", "1.0", "--overrun-limit", "100"),
        coordinator_args=("--lead", "0.3")))
    procs.start()
    try:
        with Monitor(procs.endpoint, history=3000) as mon:
            ok = mon.wait_for(lambda m: len(m.latest) == 10 and all(
                s["mode"] == "active" for s in m.latest.values()), timeout=60)
            assert ok, {t: (s["mode"], s["reason"]) for t, s in mon.snapshot().items()}
            yield procs, mon
    finally:
        codes = procs.stop()
    assert all(c == 0 for c in codes.values()), codes


def _wait_version(mon: Monitor, version: int, timeout: float = 15.0) -> bool:
    return mon.wait_for(lambda m: len(m.latest) == 10 and all(
        s["version"] >= version for s in m.latest.values()), timeout)


def test_put_f_s_applies_on_every_tile_at_apply_at_in_phase(array) -> None:
    _procs, mon = array
    v0 = max(s["version"] for s in mon.snapshot().values())
    mon.put(mon.keys.pattern_set, json.dumps({"f_s": 0.5}).encode())
    assert _wait_version(mon, v0 + 1), mon.errors
    assert mon.wait_for(lambda m: all(s["t"] > m.patterns[-1]["apply_at"] + 3.0
                                      for s in m.latest.values()), 10)
    version, apply_at, pattern = _pattern(mon.patterns[-1])
    assert version == v0 + 1 and pattern.f_s == 0.5
    with mon.lock:
        hist = {tid: list(h) for tid, h in mon.history.items()}
    for tid, h in hist.items():
        states = [s for _, s in h if s["t"] is not None]
        old = [s["t"] for s in states if s["version"] == v0]
        new = [s["t"] for s in states if s["version"] == version]
        assert old and new, tid
        # the switch happens at apply_at on every tile (between its last old and first new tick)
        assert max(old) < apply_at <= min(new) + 1e-9, (tid, max(old), apply_at, min(new))
        assert min(new) - apply_at < 0.25  # one tick, plus whatever stall the load causes
        # after the 1 s blend the command is exactly the pattern formula at the phase index
        k = phase_index(tuple(states[-1]["index"]), pattern.delta)
        settled = [s for s in states if s["version"] == version and s["t"] > apply_at + 1.1
                   and s["mode"] == "active"]
        later = [s for s in states if s["t"] > apply_at + 1.1]
        assert len(settled) > 20, (tid, len(later), {(s["mode"], s["reason"]) for s in later})
        cmd = np.array([s["cmd"] for s in settled])
        expect = pattern.poses(np.array([s["t"] for s in settled]), k)
        err = np.abs(cmd - expect).max(axis=-1)
        bad = [(s["t"], s["reason"], s["cmd"]) for s, e in zip(settled, err, strict=True)
               if e >= 1e-6]
        # a tick the host stalled leaves the legs behind; the filter then catches up within
        # the speed and acceleration bounds (and says so) instead of jumping: only such
        # ticks, and few of them, may differ from the formula (one stall of 0.1–0.3 s takes a
        # few states at 20 Hz to catch up within max_accel)
        assert all(r.startswith("catching up") for _, r, _ in bad), (tid, bad[:3])
        assert len(bad) <= max(3, 0.05 * len(settled)), (tid, len(bad), len(settled), bad[:3])
        margins = [s["margin"] for s in states if s["margin"] is not None]
        assert min(margins) >= -1e-6, (tid, min(margins))


BAD_PUTS = [
    (b"\xc1\xff\x00garbage", "payload"),
    (b"[1, 2, 3]", "payload"),
    (b'{"f_s": "fast"}', "f_s"),
    (b'{"f_s": NaN}', "payload"),
    (b'{"bogus": 1}', "bogus"),
    (b'{"f_s": -1}', "f_s"),
    (b'{"phi_max": 0.3}', "phi_max"),
    (b'{"phi_max": 1.2, "r0": 120}', "phi_max"),
]


def test_bad_puts_are_rejected_with_a_clear_error_and_change_nothing(array) -> None:
    procs, mon = array
    before = max(s["version"] for s in mon.snapshot().values())
    patterns_before = len(mon.patterns)
    for payload, field in BAD_PUTS:
        n = len(mon.errors)
        mon.put(mon.keys.pattern_set, payload)
        assert mon.wait_for(lambda m, n=n: len(m.errors) > n, 5), payload
        err = mon.errors[-1]
        assert err["field"] == field, (payload, err)
        assert err["message"] and err["allowed"], err
        assert err["version"] == before
    # the pattern is re-published once a second: only ever the same version
    assert {p["version"] for p in mon.patterns[patterns_before:]} <= {before}
    assert all(procs.alive().values())
    assert procs.coordinator is not None and procs.coordinator.poll() is None
    assert all(s["version"] == before for s in mon.snapshot().values())
    infeasible = [e for e in mon.errors if e["field"] == "phi_max"][-2]
    assert infeasible["value"] == 0.3 and infeasible["link"]
    assert infeasible["best"] is not None and 0.05 < infeasible["best"] < 0.3
    assert infeasible["lmin"] > infeasible["material"] == 100.0
    unreachable = mon.errors[-1]
    assert "workspace" in unreachable["reason"]
