"""The scale model of docs/scale.md: per-host CPU, per-router message rates and cross-host
traffic of a grouped array over several hosts (topology (b): a router per host).

Pure arithmetic over the array's layout and the costs measured on this machine (the
defaults, from ``bench/bench_scale.py`` and ``bench/bench_hosts.py``; see docs/scale.md).
Prints, for the layout given, one row per host and one for the coordinator host.

Usage: python bench/scale_model.py [--grid 20x50] [--hosts 2x5] [--rate 50]
       [--state-rate 20] [--mesh] [--tile-us 250] [--route-us 50]
       python bench/scale_model.py --grid 5x9 --hosts 1x3   (the 3-host namespace run)
"""

from __future__ import annotations

import argparse
import collections
from dataclasses import dataclass

from tilenode.core.arrayspec import grid_tiles, parse_grid
from tilenode.runtime.group import SHARED_QUERY_INTERVAL
from tilenode.wire.keys import DIRECTIONS


@dataclass(frozen=True)
class Costs:
    """Measured costs (this 2-core VM; docs/scale.md)."""

    tile_us: float = 140.0  # CPU per tile-tick in a group of 50, its Zenoh threads included
    route_us: float = 33.0  # router CPU per message routed (in and out once), netns hosts
    query_us: float = 400.0  # coordinator CPU per clock-sync query answered
    state_b: float = 602.0  # bytes on the wire per state (516 B payload)
    link_b: float = 205.0  # per link message (109 B payload)
    query_b: float = 150.0  # per query or reply
    clock_b: float = 120.0  # per clock message


def host_blocks(rows: int, cols: int, hrows: int, hcols: int) -> dict[tuple[int, int], int]:
    """Grid index → host number: the grid cut into hrows × hcols blocks."""
    out = {}
    for j in range(rows):
        for i in range(cols):
            out[(i, j)] = (j * hrows // rows) * hcols + i * hcols // cols
    return out


def model(grid: str, hosts: str, rate: float, state_rate: float, costs: Costs,
          mesh: bool = False, sync_hz: float = 2.0, clock_hz: float = 20.0,
          procs_per_host: int = 2, observers: int = 1) -> dict:
    rows, cols = parse_grid(grid)
    hrows, hcols = parse_grid(hosts)
    place = host_blocks(rows, cols, hrows, hcols)
    tiles = grid_tiles(rows, cols)
    n_hosts = hrows * hcols
    per_host = collections.Counter(place[idx] for idx in tiles.values())
    cross = collections.Counter()  # (from host, to host) → link directions
    for idx in tiles.values():
        for di, dj in DIRECTIONS.values():
            nb = (idx[0] + di, idx[1] + dj)
            if nb in place and place[nb] != place[idx]:
                cross[(place[idx], place[nb])] += 1
    states = min(state_rate, rate) if state_rate > 0 else rate
    hosts_out = []
    c_routes = 0.0  # routings at the coordinator host's router
    c_rx = c_tx = c_queries = 0.0
    for h in range(n_hosts):
        n = per_host[h]
        out_links = sum(v for (a, _), v in cross.items() if a == h) * rate
        in_links = sum(v for (_, b), v in cross.items() if b == h) * rate
        st = n * states
        # the agents of a group process share clock-sync queries: at most one a
        # SHARED_QUERY_INTERVAL per process
        q = min(n * sync_hz, procs_per_host / SHARED_QUERY_INTERVAL)
        c_queries += q
        routes = st + out_links + in_links + 2 * q + clock_hz * procs_per_host
        tx = st * costs.state_b + out_links * costs.link_b + q * costs.query_b
        rx = in_links * costs.link_b + q * costs.query_b + clock_hz * costs.clock_b
        hosts_out.append({"host": h, "tiles": n, "tile_cpu": n * rate * costs.tile_us * 1e-6,
                          "router_msgs": routes, "router_cpu": routes * costs.route_us * 1e-6,
                          "cross_links_out": out_links, "tx_Bps": tx, "rx_Bps": rx})
        c_routes += st * observers + 2 * q + clock_hz + (0 if mesh else out_links)
        # with a mesh, the links go from host to host, not through the coordinator's host
        c_rx += tx - (out_links * costs.link_b if mesh else 0.0)
        c_tx += rx - (in_links * costs.link_b if mesh else 0.0)
    n_tiles = len(tiles)
    return {"hosts": hosts_out, "tiles": n_tiles, "cross_link_msgs": sum(cross.values()) * rate,
            "coordinator_router_msgs": c_routes,
            "coordinator_router_cpu": c_routes * costs.route_us * 1e-6,
            "coordinator_queries": c_queries,
            "coordinator_cpu": c_queries * costs.query_us * 1e-6,
            "coordinator_rx_Bps": c_rx, "coordinator_tx_Bps": c_tx}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="20x50")
    ap.add_argument("--hosts", default="2x5", help="blocks of the grid, ROWSxCOLS")
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--state-rate", type=float, default=20.0)
    ap.add_argument("--mesh", action="store_true",
                    help="tile-host routers also connect to their neighbours' routers")
    ap.add_argument("--procs-per-host", type=int, default=2,
                    help="tile processes (groups) per host")
    ap.add_argument("--tile-us", type=float, default=Costs.tile_us)
    ap.add_argument("--route-us", type=float, default=Costs.route_us)
    ap.add_argument("--query-us", type=float, default=Costs.query_us)
    args = ap.parse_args()
    costs = Costs(tile_us=args.tile_us, route_us=args.route_us, query_us=args.query_us)
    m = model(args.grid, args.hosts, args.rate, args.state_rate, costs, args.mesh,
              procs_per_host=args.procs_per_host)
    print(f"{m['tiles']} tiles, grid {args.grid}, hosts {args.hosts}, {args.rate:g} Hz, states "
          f"{args.state_rate:g} Hz, {'mesh' if args.mesh else 'star'} of routers; "
          f"{m['cross_link_msgs']:.0f} link messages/s cross hosts; costs {costs}")
    print(f"{'host':>4} {'tiles':>5} {'tile CPU':>9} {'router msg/s':>12} {'router CPU':>10} "
          f"{'tx kB/s':>8} {'rx kB/s':>8}")
    for h in m["hosts"]:
        print(f"{h['host']:>4} {h['tiles']:>5} {h['tile_cpu']:>8.2f}c {h['router_msgs']:>12.0f} "
              f"{h['router_cpu']:>9.2f}c {h['tx_Bps'] / 1e3:>8.1f} {h['rx_Bps'] / 1e3:>8.1f}")
    print(f"coordinator host: router {m['coordinator_router_msgs']:.0f} msg/s = "
          f"{m['coordinator_router_cpu']:.2f} cores; coordinator ("
          f"{m['coordinator_queries']:.0f} clock-sync answers/s) "
          f"{m['coordinator_cpu']:.2f} of its one thread; rx "
          f"{m['coordinator_rx_Bps'] / 1e6:.2f} MB/s, tx {m['coordinator_tx_Bps'] / 1e6:.2f} MB/s "
          "(c = cores)")


if __name__ == "__main__":
    main()
