"""Scale curve: 10 to 200 simulated tiles at 50 and 100 Hz, as separate processes and as
grouped agents (``tilenode group``), on this machine.

Prints the settings and one row per setting: machine CPU, tick lateness p50/p99, phase
skew p99, put → apply_at, spread of the switch, whether every tile switched at apply_at,
states received per tile per second, memory, the floor, and the CPU of one tile-tick in µs
(all tile processes' threads; with the probes, its split into control, encode/decode,
backend, transport and loop, see ``bench/probe.py``) and of the coordinator (the router)
per tile-tick.

Interleaved comparisons: ``--compare DIR`` (repeatable) runs every row also with another
checkout's tiles and coordinator, ``--rounds N`` times, alternating which goes first;
the ``code`` column names the checkout (``.`` this one).

Usage: python bench/bench_scale.py [--duration 12] [--sizes 100] [--rates 50]
       [--tile-arg=--state-rate=0] [--code /work/old] [--compare DIR --rounds 2]
"""

from __future__ import annotations

import argparse
import json
import os

from bench_runtime import add_common, measure

GRIDS = {10: "2x5", 25: "5x5", 50: "5x10", 100: "10x10", 150: "10x15", 200: "10x20"}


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
    ap.add_argument("--compare", action="append", default=[], metavar="DIR",
                    help="also run every row with this checkout, interleaved")
    ap.add_argument("--rounds", type=int, default=1, help="runs of every row and checkout")
    add_common(ap)
    args = ap.parse_args()
    codes = [args.code, *args.compare]
    print(f"settings: {os.cpu_count()} cores, {args.duration:g} s per row, code "
          f"{[c or 'this checkout' for c in codes]}, {args.rounds} round(s), tile flags "
          f"{args.tile_arg or '-'}, probes {'off' if args.no_probe else 'on'}", flush=True)
    rows = []
    print(f"{'tiles':>5} {'Hz':>4} {'procs':>5} {'CPU%':>5} {'arr%':>4} {'late p50':>8} "
          f"{'late p99':>8} "
          f"{'skew p99':>8} {'put→apply':>9} {'spread':>7} {'at':>3} {'st/s':>5} "
          f"{'RSS MB':>7} {'floor p99':>9} {'ref µs':>6} {'load':>5} {'µs/tick':>7} {'router':>6}  "
          "split µs: control codec backend transport (loop thread + Zenoh) loop  code")
    for n in [int(x) for x in args.sizes.split(",")]:
        for rate in [float(x) for x in args.rates.split(",")]:
            per_core = -(-n // (os.cpu_count() or 1))
            modes = [args.group or per_core] + ([1] if n <= args.max_processes else [])
            runs = [(per, k, code) for per in modes for k in range(args.rounds)
                    for code in (codes if k % 2 == 0 else codes[::-1])]
            for per, _, code in runs:
                try:
                    r = measure(GRIDS[n], rate, args.duration, per,
                                tile_args=tuple(args.tile_arg), code=code,
                                use_probe=not args.no_probe)
                except AssertionError as e:
                    print(f"{n:>5} {rate:>4.0f} per={per}: did not run: {str(e)[:120]}",
                          flush=True)
                    continue
                r["code"] = code or "."
                rows.append(r)
                s = r["split_us"]
                split = "-" if not s else (
                    f"{s['control']:.0f} {s['codec']:.0f} {s['backend']:.0f} "
                    f"{s['transport']:.0f} ({s['transport_loop']:.0f} + "
                    f"{s['zenoh_threads']:.0f}) {s['loop']:.0f}")
                print(f"{n:>5} {rate:>4.0f} {r['processes']:>5} {100 * r['machine_cpu']:>5.0f} "
                      f"{100 * r['array_cpu']:>4.0f} "
                      f"{r['lateness_p50_ms']:>8.2f} {r['lateness_p99_ms']:>8.2f} "
                      f"{r['skew_p99_ms']:>8.3f} {r['put_to_apply_ms']:>9.1f} "
                      f"{r['apply_spread_ms']:>7.2f} "
                      f"{'yes' if r['all_switched_at_apply'] else 'NO':>3} "
                      f"{r['state_rate']:>5.1f} {r['rss_mb_total']:>7.0f} "
                      f"{r['floor_p99_ms']:>9.2f} {r['reference_tick_us']:>6.0f} {r['load']:>5.1f} "
                      f"{r['tile_tick_us']:>7.0f} "
                      f"{r['router_tick_us']:>6.0f}  {split}  {r['code']}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    print("(lateness and skew in ms; CPU% = whole machine busy, other jobs included; arr% = "
          "the share of the machine the tiles and the coordinator used; floor "
          "p99 = lateness of a process that only ticks, alongside; ref µs = a tile-tick in "
          "memory after each period asleep, in a process alongside (bench_runtime.py); at = "
          "every tile switched at apply_at; st/s = states per tile per second; µs/tick = CPU "
          "of the tile processes per tile-tick; router = the coordinator's)")


if __name__ == "__main__":
    main()
