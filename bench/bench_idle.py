"""What an idle gap costs the next tick: a tile's tick after the process slept.

Runs a row of ``--tiles`` tiles in memory (``sim.virtual``, pattern A; default 2), all
ticking in one wake-up, and times the CPU of the calling thread for each bus tick (µs an
agent tick), with the process asleep for a gap between ticks. The gaps are interleaved,
round by round. On the 2-core VMs this project is measured on, a tick after more than
about 1 ms of idle costs up to three times a tick run straight after another: caches and
predictors go cold while the core idles. It is why a tile alone in its process (asleep
most of its 10 or 20 ms period) costs more CPU a tick than the tiles of a group, whose
ticks run back to back in clusters (:func:`tilenode.node.config.group_phases`).

    python bench/bench_idle.py [--gaps 0,0.5,1,2,5,10,20] [--tiles 2] [--ticks 300]
                               [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from sim.virtual import VirtualBus
from tilenode.core.arrayspec import ArraySpec, grid_tiles


def warm_bus(tiles: int) -> VirtualBus:
    """A row of ``tiles`` tiles in memory (pattern A), armed and past its start-up."""
    bus = VirtualBus(ArraySpec(tiles=grid_tiles(1, tiles)),
                     initial={"preset": "A", "phi_max": 0.08}, state_rate=20)
    bus.run(40)
    bus.arm()
    bus.run(100)
    return bus


def tick_cost(bus: VirtualBus, gap_s: float, ticks: int, *, paced: bool = False) -> float:
    """µs of thread CPU an agent tick, with ``gap_s`` s of sleep before every bus tick, or
    ``paced``: bus ticks on deadlines ``gap_s`` s apart (a tile's period), sleeping to each."""
    cpu = 0.0
    deadline = time.monotonic()
    for _ in range(ticks):
        if paced:
            deadline += gap_s
            time.sleep(max(0.0, deadline - time.monotonic()))
        elif gap_s:
            time.sleep(gap_s)
        t0 = time.thread_time()
        bus.run(1)
        cpu += time.thread_time() - t0
    return cpu / ticks / len(bus.agents) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--gaps", default="0,0.5,1,2,5,10,20", help="idle gaps (ms)")
    ap.add_argument("--tiles", type=int, default=2, help="tiles in the row (all tick in "
                    "one wake-up)")
    ap.add_argument("--ticks", type=int, default=300, help="bus ticks a gap and round")
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    gaps = [float(g) for g in a.gaps.split(",")]
    bus = warm_bus(a.tiles)
    costs: dict[float, list[float]] = {g: [] for g in gaps}
    for _ in range(a.rounds):
        for g in gaps:
            costs[g].append(tick_cost(bus, g / 1000.0, a.ticks))
    print(f"settings: {a.tiles} tiles in memory (sim.virtual, pattern A), {a.ticks} bus ticks "
          f"a gap, {a.rounds} interleaved rounds, {os.cpu_count()} cores, load "
          f"{os.getloadavg()[0]:.2f}")
    base = statistics.median(costs[gaps[0]])
    print(f"{'gap ms':>7} {'µs/tick median':>15} {'min':>7} {'max':>7} {'× first':>8}")
    for g in gaps:
        c = costs[g]
        print(f"{g:7g} {statistics.median(c):15.1f} {min(c):7.1f} {max(c):7.1f} "
              f"{statistics.median(c) / base:8.2f}")


if __name__ == "__main__":
    main()
