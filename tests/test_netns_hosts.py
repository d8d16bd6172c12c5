"""Several hosts for real on one machine: a coordinator host and two tile hosts in Linux
network namespaces joined through a bridge, a Zenoh router per host (topology "router per
host" of docs/topologies). Needs root and ``ip netns`` (skipped otherwise).

Array 1x4: tiles 1, 2 on host a, tiles 3, 4 on host b. Tiles 2, 3 and 4 run with skewed
clocks (``--test-clock-offset/--test-clock-drift``); tile 1 keeps the host clock so its own
``mono`` can time events. The figures are printed (``pytest -s``); the README lists them.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from faultkit import MOVING, all_active, in_phase, states
from netns_kit import Hosts, RemoteMonitor, unavailable
from netns_skew import skew

pytestmark = pytest.mark.timeout(120)

GRID, RATE = "1x4", 50.0  # Hz: gentle on a shared 2-core machine
PLACE = {1: "a", 2: "a", 3: "b", 4: "b"}
INDEX = {1: (0, 0), 2: (1, 0), 3: (2, 0), 4: (3, 0)}
SKEW = {2: ("-3", "-150"), 3: ("5", "200"), 4: ("5", "200")}  # s, ppm
#: s; relaxed from 0.12 and 0.3 like the other process tests (and the overrun limit from 5
#: to 100: a tile once held on "5 control-loop overruns in a row" under CI's load): other
#: jobs load this 2-core machine to 10+, which delays messages by more than the defaults
NEIGHBOUR_TIMEOUT, CLOCK_TIMEOUT = 0.5, 0.6
SETTLE = 4.0  # s after all tiles are active, before measuring the skew
LOCAL = "tcp/127.0.0.1:7447"  # each host's own router, on its loopback
TOPO = Path(__file__).resolve().parent.parent / "docs" / "topologies" / "router-per-host"
GEOM = ["--grid", GRID, "--spacing", "240", "--material", "100"]


class Array:
    def __init__(self, hosts: Hosts, logs: Path, variant: str = "config-files") -> None:
        """``variant``: topology (b) with the docs/topologies files (``config-files``) or
        with flags only (``flags``), or topology (a) (``single-router``: the coordinator's
        own session is the router, tiles connect to it across the network)."""
        self.hosts, self.logs, self.procs = hosts, logs, []
        hub = f"tcp/{hosts.addr['c']}:7447"
        self.mon_a: RemoteMonitor | None = None
        if variant == "single-router":
            self.tile_connect = hub
            self._start("c", "coordinator", ["-m", "coordinator", "--listen", hub, "--listen",
                                              LOCAL, "--pattern", MOVING, *GEOM])
            self._wait_log("coordinator", "pattern v1")
            self.mon_c = RemoteMonitor(hosts, "c", LOCAL, logs / "observer-c.log")
        else:
            self.tile_connect = LOCAL
            for h in ("c", "a", "b"):
                where = ["--listen", LOCAL] + (["--listen", hub] if h == "c" else
                                               ["--connect", hub])
                conf = TOPO / ("router-coordinator-host.json5" if h == "c" else
                               "router-tile-host.json5")
                self._start(h, f"router-{h}", [
                    "-m", "sim", "router", *where,
                    *(["--zenoh-config", str(conf)] if variant == "config-files" else [])])
                self._wait_log(f"router-{h}", "router listening")
            self.mon_c = RemoteMonitor(hosts, "c", LOCAL, logs / "observer-c.log")
            self.mon_a = RemoteMonitor(hosts, "a", LOCAL, logs / "observer-a.log")
            self._start("c", "coordinator", ["-m", "coordinator", "--mode", "client",
                                              "--connect", LOCAL, "--pattern", MOVING, *GEOM])
        for tid, h in PLACE.items():
            skewed = SKEW.get(tid)
            self._start(h, f"tile{tid}", [
                "-m", "tilenode", "--id", str(tid), "--index", "{},{}".format(*INDEX[tid]),
                "--backend", "sim", "--connect", self.tile_connect, "--rate", str(RATE), *GEOM,
                "--arm", "--neighbour-timeout", str(NEIGHBOUR_TIMEOUT),
                "--clock-timeout", str(CLOCK_TIMEOUT), "--overrun-limit", "100",
                "--state-rate", "0",  # the figures count states per tick
                *(["--test-clock-offset", skewed[0], "--test-clock-drift", skewed[1]]
                  if skewed else [])])

    def _start(self, host: str, name: str, args: list[str]) -> None:
        self.procs.append(self.hosts.popen(host, args, self.logs / f"{name}.log"))

    def _wait_log(self, name: str, text: str, timeout: float = 20.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if text in (self.logs / f"{name}.log").read_text(errors="replace"):
                return
            time.sleep(0.05)
        raise TimeoutError(f"{name}: no '{text}' after {timeout} s")

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for mon in (getattr(self, "mon_c", None), getattr(self, "mon_a", None)):
            if mon is not None:
                mon.close()
        end = time.monotonic() + 8.0
        for p in self.procs:
            try:
                p.wait(max(0.1, end - time.monotonic()))
            except Exception:
                p.kill()
                p.wait(5)


@pytest.fixture(params=["config-files"])
def array(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Array]:
    """The array; routers from docs/topologies/router-per-host files, or (param
    ``"flags"``) from flags only, i.e. ``tilenode.runtime.zconfig.ROUTER_DEFAULTS``."""
    why = unavailable()
    if why:
        pytest.skip(why)
    with Hosts(["c", "a", "b"]) as hosts:
        arr = None
        try:
            arr = Array(hosts, tmp_path, request.param)
            yield arr
        finally:
            if arr is not None:
                arr.close()
            hosts.kill_all()  # whatever is still running in the namespaces


def _transitions(mon: RemoteMonitor, tid: int, since: float) -> list[tuple]:
    """(rx − since, mode, reason) at each change of tile ``tid``'s mode or reason, and gaps."""
    out, prev, last = [], None, None
    with mon.lock:
        for rx, s in mon.history[tid]:
            if rx < since:
                continue
            key = (s["mode"], s["reason"])
            if key != prev or (last is not None and rx - last > 0.2):
                out.append((round(rx - since, 3), *key))
            prev, last = key, rx
    return out


def _dump(mon: RemoteMonitor) -> dict:
    return {t: (s["mode"], s["reason"]) for t, s in mon.snapshot().items()}


def test_skewed_tile_clocks_on_three_hosts_agree_in_phase(array: Array) -> None:
    mon = array.mon_c
    assert mon.wait_for(lambda m: all_active(m, 4), 60), _dump(mon)
    time.sleep(SETTLE)  # the offsets slew (5 ms/s) from a first estimate taken under load
    start = time.monotonic()
    time.sleep(5.0)
    with mon.lock:
        samples = {tid: [(rx, s["t"]) for rx, s in mon.history[tid]
                         if rx >= start and s["t"] is not None and s["mode"] == "active"]
                   for tid in PLACE}
    offsets = {tid: (mon.latest[tid]["offset"], mon.latest[tid]["offset_err"]) for tid in PLACE}
    fig = skew(samples)
    short = skew(samples, window=0.25)
    print(f"\nskewed clocks {SKEW} (s, ppm); tile offsets (s, ±s): "
          + ", ".join(f"{t}: {o:+.4f} ±{e * 1e3:.2f} ms" for t, (o, e) in offsets.items())
          + f"\ncommanded-phase skew over {fig['seconds']:.1f} s: filtered p50 "
          f"{fig['filtered_p50'] * 1e3:.2f} ms p99 {fig['filtered_p99'] * 1e3:.2f} ms; raw "
          f"(incl. delivery jitter) p50 {fig['raw_p50'] * 1e3:.2f} ms p99 "
          f"{fig['raw_p99'] * 1e3:.2f} ms; per tile lead (ms) {fig['per_tile_ms']}; "
          f"filtered over 0.25 s windows p50 {short['filtered_p50'] * 1e3:.2f} ms p99 "
          f"{short['filtered_p99'] * 1e3:.2f} ms")
    # the skewed tiles really run on other clocks: their offsets differ by the test offsets
    assert abs((offsets[3][0] - offsets[1][0]) + 5.0) < 0.05
    assert abs((offsets[2][0] - offsets[1][0]) - 3.0) < 0.05
    lead = fig["per_tile_ms"].values()
    # Documented loose bounds, not the 2 ms goal: the measurement goes through two
    # Python routers and an observer on a 2-core machine that other jobs load to 8-12, which
    # adds ms of delay. Measured (README): systematic 0.4-1.1 ms and windowed p99 2.6-5.4 ms
    # at load 2-10, up to 6 and 15 ms at load 12.
    assert max(lead) - min(lead) <= 10.0, fig
    assert fig["filtered_p99"] <= 0.030, fig
    for tid in PLACE:
        n, err = in_phase(mon, tid, samples[tid][0][1])
        assert n > 100 and err < 1e-6


def _first_rx(mon: RemoteMonitor, tid: int, after: float, pred) -> float | None:
    with mon.lock:
        return next((rx for rx, s in mon.history[tid] if rx >= after and pred(s)), None)


@pytest.mark.parametrize("array", ["config-files", "flags", "single-router"], indirect=True)
def test_link_down_holds_the_tiles_behind_it_and_all_converge_after_rearm(
        array: Array) -> None:
    mon, mon_a = array.mon_c, array.mon_a
    assert mon.wait_for(lambda m: all_active(m, 4), 60), _dump(mon)
    time.sleep(1.5)
    t_down = time.monotonic()
    array.hosts.link("a", up=False)
    # host a's tiles lose the coordinator's clock: they hold and ramp to rest (seen on host a;
    # in topology (a) host a has no router to observe through: checked after the link returns)
    assert mon_a is None or mon_a.wait_for(
        lambda m: all(m.latest[t]["mode"] == "hold" for t in (1, 2)), 5)
    # tile 3 loses its neighbour 2 (on host a) and holds: the documented safe behaviour
    assert mon.wait_for(lambda m: m.latest[3]["mode"] == "hold", 5), _dump(mon)
    time.sleep(3.0)
    t_up = time.monotonic()
    array.hosts.link("a", up=True)
    hold = {t: _first_rx(mon_a, t, t_down, lambda s: s["mode"] == "hold") - t_down
            for t in (1, 2)} if mon_a else {}
    hold[3] = _first_rx(mon, 3, t_down, lambda s: s["mode"] == "hold") - t_down
    reasons = {}
    if mon_a:
        with mon_a.lock:
            reasons = {t: next(s["reason"] for rx, s in mon_a.history[t]
                               if rx >= t_down and s["mode"] == "hold") for t in (1, 2)}
    with mon.lock:
        reasons[3] = next(s["reason"] for rx, s in mon.history[3]
                          if rx >= t_down and s["mode"] == "hold")
        during = [s for rx, s in mon.history[4] if t_down <= rx <= t_up]
    # tile 1 (its only neighbour is on its own host) holds for the lost clock; tile 2 for
    # whichever it notices first: the clock or its neighbour E (tile 3, across the cut)
    if mon_a:
        assert reasons[1] == "coordinator clock lost", reasons
        assert reasons[2] in ("coordinator clock lost", "neighbour E lost"), reasons
    assert reasons[3] == "neighbour W lost", reasons
    # tile 4 neighbours only tile 3, which is still there (holding): it carries on, in phase
    # except where its α guard slows it next to the held plate (where tile 3 stopped
    # decides whether the pattern brings tile 4 that close to L)
    assert len(during) > 0.5 * RATE * (t_up - t_down), len(during)  # DROP: some are lost
    assert all(s["mode"] == "active" for s in during), _dump(mon)
    n4, err4 = in_phase(mon, 4, during[0]["t"], excused=("alpha near L on W",))
    assert err4 < 1e-6
    # the link returns: host a's tiles are seen again, still holding, until re-armed
    assert mon.wait_for(lambda m: all(
        (_first_rx(m, t, t_up + 0.2, lambda s: True) or 0) > 0 for t in (1, 2)), 30), _dump(mon)
    back = max(_first_rx(mon, t, t_up + 0.2, lambda s: True) for t in (1, 2)) - t_up
    time.sleep(1.0)
    assert all(mon.latest[t]["mode"] == "hold" for t in (1, 2, 3)), _dump(mon)
    for t in (1, 2):  # held since the clock was lost (seen from host c once it is back)
        assert mon.latest[t]["reason"].startswith("coordinator clock lost"), _dump(mon)
        reasons.setdefault(t, mon.latest[t]["reason"])
    assert np.abs(mon.latest[1]["speed"]).max() < 1e-3
    t_arm = time.monotonic()
    t_arm_array = mon.latest[4]["t"]
    mon.put(mon.keys.arm, json.dumps({"arm": True}).encode())
    assert mon.wait_for(lambda m: all_active(m, 4), 15), (
        _dump(mon), {t: (mon.latest[t]["error"], _transitions(mon, t, t_down)) for t in PLACE})
    active = time.monotonic() - t_arm
    time.sleep(4.0)  # the re-arm ramp from the measured pose, then the pure pattern
    for tid in PLACE:
        if tid in (1, 2) and mon_a:
            print(f"\ntile {tid} seen on c since the link went down:",
                  _transitions(mon, tid, t_down), "\non a:", _transitions(mon_a, tid, t_down))
        n, err = in_phase(mon, tid, t_arm_array + 3.0)
        assert n > 0.8 * RATE * 0.8 and err < 1e-6, (tid, n, err, round(t_arm - t_down, 3),
                                                     _transitions(mon, tid, t_down))
    print(f"\nlink of host a down {t_up - t_down:.1f} s: hold after {hold} s (1, 2: "
          f"{reasons[1]!r}, {reasons[2]!r}; 3: {reasons[3]!r}); tile 4 active throughout "
          f"({n4} states in phase); host a's tiles seen again {back:.2f} s after the link "
          f"returned; all active {active:.2f} s after the re-arm, in phase within {err:.1e}")
    assert len(states(mon, 1)) > 0
