"""Scale curve: 10, 25, 50, 100 simulated tiles at 50 and 100 Hz, as separate processes
and as grouped agents (``tilenode group``), on this machine.

Prints one row per setting: machine CPU, tick lateness p50/p99, phase skew p99,
put → apply_at, spread of the switch, messages per second, memory.

Usage: python bench/bench_scale.py [--duration 12] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os

from bench_runtime import measure

GRIDS = {10: "2x5", 25: "5x5", 50: "5x10", 100: "10x10"}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=12.0)
    ap.add_argument("--sizes", default="10,25,50,100")
    ap.add_argument("--rates", default="50,100")
    ap.add_argument("--group", type=int, default=0,
                    help="agents per grouped process (default 0: one process per core, "
                         "since a process's Python runs on one core at a time)")
    ap.add_argument("--max-processes", type=int, default=25,
                    help="largest array also run as one process per tile")
    ap.add_argument("--json", default=None, help="write the rows to this file")
    args = ap.parse_args()
    rows = []
    print(f"{'tiles':>5} {'Hz':>4} {'procs':>5} {'CPU%':>5} {'late p50':>8} {'late p99':>8} "
          f"{'skew p99':>8} {'put→apply':>9} {'spread':>7} {'msg/s':>7} {'RSS MB':>7} "
          f"{'floor p99':>9}  load")
    for n in [int(x) for x in args.sizes.split(",")]:
        for rate in [float(x) for x in args.rates.split(",")]:
            per_core = -(-n // (os.cpu_count() or 1))
            modes = [args.group or per_core] + ([1] if n <= args.max_processes else [])
            for per in modes:
                try:
                    r = measure(GRIDS[n], rate, args.duration, per)
                except AssertionError as e:
                    print(f"{n:>5} {rate:>4.0f} per={per}: did not run: {str(e)[:120]}",
                          flush=True)
                    continue
                rows.append(r)
                print(f"{n:>5} {rate:>4.0f} {r['processes']:>5} {100 * r['machine_cpu']:>5.0f} "
                      f"{r['lateness_p50_ms']:>8.2f} {r['lateness_p99_ms']:>8.2f} "
                      f"{r['skew_p99_ms']:>8.3f} {r['put_to_apply_ms']:>9.1f} "
                      f"{r['apply_spread_ms']:>7.2f} {r['messages_sent_per_s']:>7.0f} "
                      f"{r['rss_mb_total']:>7.0f} {r['floor_p99_ms']:>9.2f}  {r['load']:.1f}",
                      flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    print(f"({os.cpu_count()} cores; lateness and skew in ms; CPU% = whole machine busy; "
          "floor p99 = lateness of a process that only ticks, alongside)")


if __name__ == "__main__":
    main()
