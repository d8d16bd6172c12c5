"""Runtime benchmark: N simulated tile processes + coordinator over Zenoh on loopback.

Prints, with the settings used:
* tick lateness p50/p99 (ms) from every tile state,
* commanded-phase skew p99 (ms): on one host every process shares CLOCK_MONOTONIC, so
  each tile's (array time − monotonic) is its phase offset; the skew is the largest
  difference between two tiles' offsets at the same moment,
* pattern change: delay from the put to apply_at (ms), and how each tile switched
  (first tick with the new version minus apply_at, ms),
* CPU per agent process (% of one core) and RSS (MB).

Usage: python bench/bench_runtime.py [--grid 2x5] [--rate 100] [--duration 20]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from sim.monitor import Monitor
from sim.spawn import ArrayProcesses, SpawnConfig

TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="2x5")
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--duration", type=float, default=20.0)
    args = ap.parse_args()
    initial = json.dumps({"preset": "A", "phi_max": 0.08})
    procs = ArrayProcesses(SpawnConfig(grid=args.grid, pattern=initial, rate=args.rate))
    procs.start()
    try:
        with Monitor(procs.endpoint, history=100_000) as mon:
            n = len(procs.tiles)
            assert mon.wait_for(lambda m: len(m.latest) == n and all(
                s["mode"] == "active" for s in m.latest.values()), 60), {
                t: (s["mode"], s["reason"]) for t, s in mon.snapshot().items()}
            time.sleep(2.0)
            pids = {tid: p.pid for tid, p in procs.agents.items()}
            cpu0 = {tid: cpu_seconds(pid) for tid, pid in pids.items()}
            w0 = time.monotonic()
            with mon.lock:
                for h in mon.history.values():
                    h.clear()
            time.sleep(args.duration / 2)
            v0 = max(s["version"] for s in mon.snapshot().values())
            t_put = time.monotonic()
            mon.put(mon.keys.pattern_set, json.dumps({"f_s": 0.5}).encode())
            assert mon.wait_for(lambda m: all(s["version"] > v0 for s in m.latest.values()), 10)
            time.sleep(args.duration / 2)
            w1 = time.monotonic()
            cpu1 = {tid: cpu_seconds(pid) for tid, pid in pids.items()}
            rss = {tid: rss_mb(pid) for tid, pid in pids.items()}
            with mon.lock:
                hist = {tid: [s for _, s in h] for tid, h in mon.history.items()}
                pattern = mon.patterns[-1]
    finally:
        codes = procs.stop()

    late = np.array([s["lateness"] for h in hist.values() for s in h if s["t"] is not None])
    # phase offset of each tile over time (array time − shared monotonic clock)
    grid = np.arange(w0 + 0.5, w1 - 0.5, 0.02)
    offs = []
    for h in hist.values():
        st = [s for s in h if s["t"] is not None]
        mono = np.array([s["mono"] for s in st])
        off = np.array([s["t"] - s["mono"] for s in st])
        offs.append(np.interp(grid, mono, off))
    offs = np.array(offs)
    skew = offs.max(axis=0) - offs.min(axis=0)
    apply_at = pattern["apply_at"]
    mean_off = float(np.median(offs))
    put_to_apply = apply_at - mean_off - t_put
    switch = []
    for h in hist.values():
        new = [s["t"] for s in h if s["version"] == pattern["version"] and s["t"] is not None]
        old = [s["t"] for s in h if s["version"] == v0 and s["t"] is not None]
        switch.append((min(new) - apply_at, max(old) - apply_at))
    sw = np.array(switch)
    elapsed = w1 - w0
    cpu = {tid: 100 * (cpu1[tid] - cpu0[tid]) / elapsed for tid in cpu0}
    print(f"settings: grid {args.grid} ({len(hist)} tile processes), {args.rate:g} Hz ticks, "
          f"{elapsed:.1f} s measured, {os.cpu_count()} cores, load avg {os.getloadavg()[0]:.2f}")
    print(f"tick lateness      p50 {1e3 * np.percentile(late, 50):6.2f} ms   "
          f"p99 {1e3 * np.percentile(late, 99):6.2f} ms   ({late.size} ticks)")
    print(f"phase skew         p50 {1e3 * np.percentile(skew, 50):6.3f} ms   "
          f"p99 {1e3 * np.percentile(skew, 99):6.3f} ms   max {1e3 * skew.max():.3f} ms")
    print(f"pattern change     put → apply_at {1e3 * put_to_apply:6.1f} ms; first new tick "
          f"after apply_at {1e3 * sw[:, 0].min():.2f}..{1e3 * sw[:, 0].max():.2f} ms; "
          f"last old tick before it {1e3 * sw[:, 1].max():.2f} ms (< 0 on every tile: "
          f"{bool((sw[:, 1] < 0).all())})")
    c = np.array(list(cpu.values()))
    print(f"CPU per agent      mean {c.mean():5.2f} %   max {c.max():5.2f} % of one core; "
          f"RSS mean {np.mean(list(rss.values())):.1f} MB")
    print(f"exit codes         {sorted(set(codes.values()))}")


if __name__ == "__main__":
    main()
