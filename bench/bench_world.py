"""World benchmark: the physics world with N live tiles, beside the same tiles without it.

Two runs of ``--duration`` s each on one machine, the same grid and pattern (B along +x at
the paper's slack tilt, so plates move, strips go taut and an object rolls):

* ``sim``: coordinator + N ``tilenode --backend sim`` processes (the agents' own figures);
* ``world``: coordinator + ``sim world`` (one cylinder) + N ``tilenode --backend world``.

For each: tick lateness p50/p99 (ms) from every tile state, overruns, CPU per agent (% of
a core), and for the world its real-time factor (simulated s per wall s), its capacity
(simulated s per CPU s spent stepping), its CPU, the array time it skipped, from
``dms/world/status``.

    python bench/bench_world.py --grid 3x3 --duration 30 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
from procstat import cpu_seconds

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.cli.steer import world_tolerance
from sim.objects.runner import resolve_pattern
from sim.spawn import SpawnConfig
from sim.world.live import LiveArray

TILE_ARGS = ("--neighbour-timeout", "0.5", "--clock-timeout", "0.5", "--overrun-limit", "50")


def one(grid: str, world: bool, duration: float, timestep: float) -> dict:
    phi = resolve_pattern("B", 240.0, 100.0, "slack")[1]["phi_max"]
    pattern = json.dumps({"preset": "B", "phi_max": phi})
    cfg = SpawnConfig(grid=grid, pattern=pattern, tolerance=world_tolerance(240.0, 100.0),
                      world=("cylinder@0,0",) if world else None, steer=False,
                      world_args=("--timestep", str(timestep)), tile_args=TILE_ARGS)
    with LiveArray(cfg, history=100_000) as live:
        assert live.monitor is not None and live.watch is not None
        mon, watch = live.monitor, live.watch
        if not mon.wait_for(lambda m: live.all_active(), 120.0):
            raise RuntimeError("tiles did not go active: " + live.procs.log("tile1")[-800:])
        time.sleep(2.0)  # past the arm ramp
        pids = {tid: p.pid for tid, p in live.procs.agents.items()}
        cpu0 = {tid: cpu_seconds(pid) for tid, pid in pids.items()}
        wcpu0 = cpu_seconds(live.procs.world.pid) if live.procs.world else 0.0
        mon.clear_history()
        n_status = len(watch.statuses)
        t0 = time.monotonic()
        time.sleep(duration)
        wall = time.monotonic() - t0
        cpu = {tid: (cpu_seconds(pid) - cpu0[tid]) / wall for tid, pid in pids.items()}
        wcpu = (cpu_seconds(live.procs.world.pid) - wcpu0) / wall if live.procs.world else None
        hist = mon.history
        late = np.array([s.lateness for q in hist.values() for _, s in q]) * 1e3
        overruns = {tid: q[-1][1].counters.get("overruns", 0) - q[0][1].counters.get(
            "overruns", 0) for tid, q in hist.items() if q}
        modes = sorted({s.mode for s in mon.snapshot().values()})
        statuses = watch.statuses[n_status:]
        out = {"grid": grid, "backend": "world" if world else "sim", "duration_s": wall,
               "lateness_ms": {"p50": float(np.percentile(late, 50)),
                               "p99": float(np.percentile(late, 99)),
                               "max": float(late.max())} if late.size else None,
               "states": int(late.size), "overruns": sum(overruns.values()), "modes": modes,
               "agent_cpu_pct": {"mean": 100 * float(np.mean(list(cpu.values()))),
                                 "max": 100 * float(np.max(list(cpu.values())))}}
        if world and statuses:
            rtf = [s.rtf for s in statuses]
            out["world"] = {
                "cpu_pct": 100 * wcpu, "rtf_mean": float(np.mean(rtf)),
                "rtf_min": float(np.min(rtf)),
                "capacity_mean": float(np.mean([s.capacity for s in statuses])),
                "skipped_s": statuses[-1].skipped - statuses[0].skipped,
                "behind_ms_max": 1e3 * max(s.behind for s in statuses),
                "timestep_s": timestep, "stretch_mm_max": max(s.stretch for s in statuses),
                "unstable": statuses[-1].unstable, "rung": statuses[-1].rung}
        return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", default="3x3")
    ap.add_argument("--duration", type=float, default=30.0, help="s measured per run")
    ap.add_argument("--timestep", type=float, default=0.0025, help="world timestep (s)")
    ap.add_argument("--only", choices=("sim", "world"), default=None)
    ap.add_argument("--json", default=None, metavar="FILE")
    args = ap.parse_args()
    runs = [w for w in (False, True) if args.only is None or args.only == ("world" if w
                                                                            else "sim")]
    results = []
    for world in runs:
        r = one(args.grid, world, args.duration, args.timestep)
        results.append(r)
        print(json.dumps(r), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"load_before": os.getloadavg(),
                                               "runs": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
