"""Runtime benchmark: N simulated tile processes + coordinator over Zenoh on loopback.

Prints, with the settings used:
* tick lateness p50/p99 (ms) from every tile state,
* commanded-phase skew p99 (ms): on one host every process shares CLOCK_MONOTONIC, so
  each tile's (array time − monotonic) is its phase offset; the skew is the largest
  difference between two tiles' offsets at the same moment,
* a reference tick: the CPU (µs) of a tile-tick in memory in a process ticking alongside,
  after each period asleep and run straight (the host's idle penalty moves from run to
  run, and with it every lone tile's cost),
* pattern change: delay from the put to apply_at (ms), and how each tile switched
  (first tick with the new version minus apply_at, ms),
* CPU per agent process (% of one core) and RSS (MB),
* the CPU cost of one tile-tick (µs, all tile processes' threads), by thread (the tick
  loop, Zenoh's rx, tx, app and net threads: CPU and wake-ups, from /proc), with ``--probe``
  (default) its split into control, encode/decode, backend, transport and the loop
  (``bench/probe.py``), and the coordinator's (router's) CPU per tile-tick.

Lateness is sampled by the states: at a state rate below the tick rate, from the ticks
that sent one (chosen by their deadline, not by how late they ran). ``--tile-arg`` passes
flags to every tile process (``--tile-arg=--state-rate=0``); ``--code DIR`` runs another
checkout's tiles and coordinator (the bench itself and its monitor stay this checkout's,
``PYTHONPATH=DIR`` does both). ``--compare DIR --rounds N`` runs this checkout (or
``--code``) and DIR in turn, N pairs, alternating which goes first, and prints a line a
run and the two codes side by side: CPU per process, per µs of the reference tick, and
the ratio within each pair (the host's speed drifts between runs; within a pair it
is about the same).

Usage: python bench/bench_runtime.py [--grid 2x5] [--rate 100] [--duration 20]
       [--compare DIR --rounds N]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import probe
from procstat import cpu_seconds, machine_cpu, rss_mb, thread_counts, thread_split
from yardsticks import floor_lateness, floor_process, reference_cost, reference_process

from sim.monitor import Monitor
from sim.spawn import ArrayProcesses, SpawnConfig

BENCH = Path(__file__).resolve().parent


def child_env(code: str | None, probe_dir: str | None) -> dict[str, str]:
    """The tiles' and coordinator's PYTHONPATH: ``code`` (another checkout) first, the
    probes (``bench/probe_site``) before it when ``probe_dir`` is set."""
    path = [str(BENCH / "probe_site"), str(BENCH)] if probe_dir else []
    path += [os.path.abspath(code)] if code else []
    rest = os.environ.get("PYTHONPATH")
    env = {"PYTHONPATH": os.pathsep.join(path + ([rest] if rest else []))} if path else {}
    if probe_dir:
        env["DMS_PROBE_DIR"] = probe_dir
    return env


def measure(grid: str, rate: float, duration: float, agents_per_process: int = 1, *,
            tile_args: tuple[str, ...] = (), code: str | None = None,
            use_probe: bool = True, env: dict[str, str] | None = None) -> dict:
    """Run an array, change the pattern half-way, return the figures (see module doc)."""
    initial = json.dumps({"preset": "A", "phi_max": 0.08})
    probe_dir = tempfile.mkdtemp(prefix="dms-probe-") if use_probe else None
    procs = ArrayProcesses(SpawnConfig(grid=grid, pattern=initial, rate=rate,
                                       agents_per_process=agents_per_process,
                                       tile_args=("--neighbour-timeout", "1.0",
                                                  "--overrun-limit", "10000", *tile_args),
                                       env={**child_env(code, probe_dir), **(env or {})}))
    here = os.getcwd()
    if code:  # ``python -m`` finds packages in the working directory first
        os.chdir(code)
    try:
        procs.start()
    finally:
        os.chdir(here)
    reference = floor = None
    try:
        with Monitor(procs.endpoint, history=1_000_000) as mon:
            n = len(procs.tiles)
            assert mon.wait_for(lambda m: len(m.latest) == n and all(
                s["mode"] == "active" for s in m.latest.values()), 120), {
                t: (s["mode"], s["reason"]) for t, s in mon.snapshot().items()}
            # the reference warms up before the window (and the tiles settle meanwhile)
            reference = reference_process(rate, duration + 3.0)
            time.sleep(2.0)
            mon.clear_history()  # the warm-up (undecoded: decoding is left for after the run)
            pids = {p.pid for p in procs.agents.values()}
            coord = procs.coordinator.pid if procs.coordinator else None
            cpu0 = {pid: cpu_seconds(pid) for pid in pids}
            threads0 = {pid: thread_counts(pid) for pid in pids}
            coord0 = cpu_seconds(coord) if coord else 0.0
            floor = floor_process(rate, duration)
            probe0 = probe.read(probe_dir) if probe_dir else {}
            m0 = machine_cpu()
            w0 = time.monotonic()
            time.sleep(duration / 2)
            v0 = max(s["version"] for s in mon.snapshot().values())
            t_put = time.monotonic()
            mon.put(mon.keys.pattern_set, json.dumps({"f_s": 0.5}).encode())
            assert mon.wait_for(lambda m: all(s["version"] > v0 for s in m.latest.values()), 10)
            time.sleep(duration / 2)
            w1 = time.monotonic()
            m1 = machine_cpu()
            cpu1 = {pid: cpu_seconds(pid) for pid in pids}
            threads1 = {pid: thread_counts(pid) for pid in pids}
            coord1 = cpu_seconds(coord) if coord else 0.0
            probe1 = probe.read(probe_dir) if probe_dir else {}
            rss = {pid: rss_mb(pid) for pid in pids}
            with mon.lock:
                hist = {tid: [s for _, s in h] for tid, h in mon.history.items()}
                pattern = mon.patterns[-1]
                pattern = next(p for p in mon.patterns if p["version"] == v0 + 1)
            floor_cpu, floor_late = floor_lateness(floor)
            ref_cold, ref_warm = reference_cost(reference)
    finally:
        for side in (reference, floor):  # still running only when the run failed
            if side is not None and side.poll() is None:
                side.kill()
                side.wait()
        codes = procs.stop()
        if probe_dir:
            shutil.rmtree(probe_dir, ignore_errors=True)

    late = np.array([s["lateness"] for h in hist.values() for s in h if s["t"] is not None])
    # the coordinator validating the change takes CPU from the tiles for a moment
    quiet = np.array([s["lateness"] for h in hist.values() for s in h if s["t"] is not None
                      and not t_put - 0.1 <= s["mono"] <= t_put + 1.0])
    worst_at = sorted(((s["lateness"], s["mono"] - t_put) for h in hist.values() for s in h
                       if s["t"] is not None), reverse=True)[: max(1, len(late) // 100)]
    grid_t = np.arange(w0 + 0.5, w1 - 0.5, 0.02)
    offs = []
    for h in hist.values():
        st = [s for s in h if s["t"] is not None]
        offs.append(np.interp(grid_t, [s["mono"] for s in st], [s["t"] - s["mono"] for s in st]))
    offs = np.array(offs)
    skew = offs.max(axis=0) - offs.min(axis=0)
    apply_at = pattern["apply_at"]
    put_to_apply = apply_at - float(np.median(offs)) - t_put
    first_new, last_old = [], []
    for h in hist.values():
        first_new.append(min(s["t"] for s in h if s["version"] == v0 + 1 and s["t"] is not None))
        last_old.append(max(s["t"] for s in h if s["version"] == v0 and s["t"] is not None))
    elapsed = w1 - w0
    ticks = sum(h[-1]["counters"]["ticks"] - h[0]["counters"]["ticks"] for h in hist.values())
    # the states' ticks cover their own span; the processes' CPU the window
    span = float(np.mean([h[-1]["mono"] - h[0]["mono"] for h in hist.values()]))
    ticks_per_s = ticks / max(span, 1e-9)
    tile_cpu = sum(cpu1[p] - cpu0[p] for p in pids)
    received = sum(len(h) for h in hist.values())
    n_links = sum(len(h[-1]["material"]) for h in hist.values())
    return {
        "grid": grid, "tiles": len(hist), "rate": rate, "agents_per_process": agents_per_process,
        "processes": len(pids), "seconds": elapsed,
        "machine_cpu": (m1[0] - m0[0]) / max(1, m1[1] - m0[1]),
        "cpu_per_process": float(np.mean([100 * (cpu1[p] - cpu0[p]) / elapsed for p in pids])),
        "cpu_max_process": max(100 * (cpu1[p] - cpu0[p]) / elapsed for p in pids),
        "lateness_p50_ms": 1e3 * float(np.percentile(late, 50)),
        "lateness_p99_ms": 1e3 * float(np.percentile(late, 99)),
        "floor_cpu": floor_cpu,
        "floor_p50_ms": 1e3 * float(np.percentile(floor_late, 50)),
        "floor_p99_ms": 1e3 * float(np.percentile(floor_late, 99)),
        "reference_tick_us": ref_cold,
        "reference_warm_us": ref_warm,
        "lateness_p99_quiet_ms": 1e3 * float(np.percentile(quiet, 99)),
        "worst_1pct_near_put": float(np.mean([-0.1 <= dt <= 1.0 for _, dt in worst_at])),
        "skew_p50_ms": 1e3 * float(np.percentile(skew, 50)),
        "skew_p99_ms": 1e3 * float(np.percentile(skew, 99)),
        "put_to_apply_ms": 1e3 * put_to_apply,
        "apply_spread_ms": 1e3 * (max(first_new) - min(first_new)),
        "first_tick_after_apply_ms": 1e3 * (max(first_new) - apply_at),
        "all_switched_at_apply": bool(max(last_old) < apply_at <= min(first_new)),
        "ticks_per_s": ticks_per_s,
        "tile_tick_us": 1e6 * tile_cpu / max(1.0, ticks_per_s * elapsed),
        "router_tick_us": 1e6 * (coord1 - coord0) / max(1.0, ticks_per_s * elapsed),
        "coordinator_cpu": 100 * (coord1 - coord0) / elapsed,
        # the array's own share of the machine (tiles and coordinator), whatever else runs
        "array_cpu": (tile_cpu + coord1 - coord0) / elapsed / (os.cpu_count() or 1),
        "split_us": probe.split(probe0, probe1) if probe_dir else None,
        "threads_per_tick": thread_split(threads0, threads1, ticks_per_s * elapsed),
        "state_rate": _state_rate(hist),
        "states_received_per_s": received / span,
        "messages_sent_per_s": received / span + ticks_per_s * n_links / max(1, len(hist)),
        "rss_mb_total": float(sum(rss.values())),
        "exit_codes": sorted({c for c in codes.values() if c is not None}),
        "load": os.getloadavg()[0],
    }


def _state_rate(hist: dict[int, list]) -> float:
    """States per tile per second seen by the monitor."""
    return float(np.mean([(len(h) - 1) / max(1e-9, h[-1]["mono"] - h[0]["mono"])
                          for h in hist.values()]))


def split_line(r: dict) -> str:
    """One tile-tick's CPU in µs: total, and its split when the probes ran."""
    s = r.get("split_us")
    head = f"{r['tile_tick_us']:6.0f} µs of CPU per tile-tick (tile processes, all threads)"
    if not s:
        return head
    return (f"{head}; probed {s['total']:.0f} = control {s['control']:.0f} + encode/decode "
            f"{s['codec']:.0f} + backend {s['backend']:.0f} + transport {s['transport']:.0f} "
            f"(loop thread {s['transport_loop']:.0f}, Zenoh threads {s['zenoh_threads']:.0f}) "
            f"+ loop {s['loop']:.0f}; {s['encodes_per_tick']:.2f} encodes and "
            f"{s['decodes_per_tick']:.2f} decodes a tick")


def threads_line(r: dict) -> str:
    """Each thread's µs of CPU and wake-ups per tile-tick (from /proc, 10 ms resolution
    summed over all tile processes)."""
    return ", ".join(f"{name} {us:.0f} µs ({wakes:.2f} wake-ups)"
                     for name, (us, wakes) in r["threads_per_tick"].items())


def add_common(ap: argparse.ArgumentParser) -> None:
    """Flags shared with bench_scale.py."""
    ap.add_argument("--tile-arg", action="append", default=[], metavar="FLAG",
                    help="a flag for every tile process, e.g. --tile-arg=--state-rate=0")
    ap.add_argument("--code", default=None, metavar="DIR",
                    help="run the tiles and coordinator from this checkout (e.g. /work/old)")
    ap.add_argument("--no-probe", action="store_true", help="no CPU-time probes in the tiles")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="2x5")
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--agents-per-process", type=int, default=1)
    ap.add_argument("--compare", default=None, metavar="DIR",
                    help="also run this checkout's tiles and coordinator, interleaved")
    ap.add_argument("--rounds", type=int, default=1, help="pairs of runs with --compare")
    add_common(ap)
    args = ap.parse_args()

    def run(code: str | None) -> dict:
        return measure(args.grid, args.rate, args.duration, args.agents_per_process,
                       tile_args=tuple(args.tile_arg), code=code, use_probe=not args.no_probe)

    if args.compare is None:
        report(run(args.code), args.code, args.tile_arg)
    else:
        compare(run, (args.code, args.compare), args.rounds, args)


def report(r: dict, code: str | None, tile_args: list[str]) -> None:
    """Every figure of one run."""
    print(f"settings: grid {r['grid']} ({r['tiles']} tiles in {r['processes']} processes), "
          f"{r['rate']:g} Hz ticks, {r['state_rate']:.1f} states/s per tile, "
          f"{r['seconds']:.1f} s measured, {os.cpu_count()} cores, load avg {r['load']:.2f}, "
          f"code {code or 'this checkout'}, tile flags {tile_args or '-'}")
    print(f"tick lateness      p50 {r['lateness_p50_ms']:6.2f} ms   p99 "
          f"{r['lateness_p99_ms']:6.2f} ms   ({r['ticks_per_s']:.0f} ticks/s)")
    print(f"  machine floor      p50 {r['floor_p50_ms']:6.2f} ms   p99 {r['floor_p99_ms']:6.2f} ms"
          f"   CPU {r['floor_cpu']:.1f} % (a process doing nothing but tick, alongside)")
    print(f"  reference tick     {r['reference_tick_us']:6.0f} µs after a period asleep, "
          f"{r['reference_warm_us']:.0f} µs run straight (two tiles in memory, alongside)")
    print(f"  away from the change p99 {r['lateness_p99_quiet_ms']:6.2f} ms; "
          f"{100 * r['worst_1pct_near_put']:.0f} % of the worst 1 % of ticks fell in the 1.1 s "
          "around the put")
    print(f"phase skew         p50 {r['skew_p50_ms']:6.3f} ms   p99 {r['skew_p99_ms']:6.3f} ms")
    print(f"pattern change     put → apply_at {r['put_to_apply_ms']:6.1f} ms; every tile switched "
          f"at apply_at: {r['all_switched_at_apply']}; spread of first new ticks "
          f"{r['apply_spread_ms']:.2f} ms")
    print(f"CPU                {r['cpu_per_process']:5.2f} % of one core per process "
          f"(the busiest {r['cpu_max_process']:.2f} %); machine "
          f"{100 * r['machine_cpu']:.0f} % busy, {100 * r['array_cpu']:.0f} % by the array; "
          f"RSS {r['rss_mb_total']:.0f} MB in all; "
          f"coordinator {r['coordinator_cpu']:.1f} % ({r['router_tick_us']:.0f} µs a tile-tick)")
    per_ref = per_reference(r)
    if not math.isnan(per_ref):  # the host's speed: the figures follow it
        print(f"  per reference    {per_ref:.4f} % of a core a process per "
              "µs of the reference tick")
    print(f"tile-tick          {split_line(r)}")
    print(f"  by thread        {threads_line(r)}")
    print(f"messages           {r['messages_sent_per_s']:.0f}/s sent by tiles; monitor received "
          f"{r['states_received_per_s']:.0f} states/s")
    print(f"exit codes         {r['exit_codes']}")


def per_reference(r: dict) -> float:
    """% of a core a process per µs of the reference tick (nan without a reference)."""
    ref = r["reference_tick_us"]
    return r["cpu_per_process"] / ref if ref > 0 else float("nan")  # nan > 0 is False


def compare(run: Callable[[str | None], dict], codes: tuple[str | None, str], rounds: int,
            args: argparse.Namespace) -> None:
    """``rounds`` pairs of runs of the two codes, alternating which goes first; a line a
    run, then each code's range and the ratio within the pairs."""
    names = [c or "this checkout" for c in codes]
    print(f"settings: grid {args.grid}, {args.rate:g} Hz ticks, {args.duration:g} s a run, "
          f"{os.cpu_count()} cores, {rounds} interleaved pair(s) of {names[0]} and "
          f"{names[1]}, tile flags {args.tile_arg or '-'}, "
          f"probes {'off' if args.no_probe else 'on'}", flush=True)
    print(f"{'%/proc':>7} {'max':>6} {'ref µs':>6} {'%/µs ref':>8} {'µs/tick':>7} "
          f"{'loop µs':>7} {'late p99':>8} {'skew p99':>8} {'at':>3} {'coord %':>7} "
          f"{'busy %':>6}  code", flush=True)
    got: list[list[dict]] = [[], []]
    for k in range(rounds):
        for i in ((0, 1) if k % 2 == 0 else (1, 0)):
            r = run(codes[i])
            got[i].append(r)
            loop = r["threads_per_tick"].get("loop", (float("nan"), 0.0))[0]
            print(f"{r['cpu_per_process']:7.2f} {r['cpu_max_process']:6.2f} "
                  f"{r['reference_tick_us']:6.0f} {per_reference(r):8.4f} "
                  f"{r['tile_tick_us']:7.0f} {loop:7.0f} {r['lateness_p99_ms']:8.2f} "
                  f"{r['skew_p99_ms']:8.3f} {'yes' if r['all_switched_at_apply'] else 'NO':>3} "
                  f"{r['coordinator_cpu']:7.1f} {100 * r['machine_cpu']:6.0f}  {names[i]}",
                  flush=True)
    for name, rs in zip(names, got, strict=True):
        cpu = [r["cpu_per_process"] for r in rs]
        ref = [per_reference(r) for r in rs]
        print(f"{name}: {min(cpu):.2f}–{max(cpu):.2f} % of a core a process (median "
              f"{float(np.median(cpu)):.2f}), {min(ref):.4f}–{max(ref):.4f} % per µs of "
              "reference")
    pairs = [a["cpu_per_process"] / b["cpu_per_process"] for a, b in zip(*got, strict=True)]
    print(f"{names[0]} / {names[1]}, pair by pair: "
          + ", ".join(f"{x:.2f}" for x in pairs) + f" (median {float(np.median(pairs)):.2f})")


if __name__ == "__main__":
    main()
