"""Closed-loop steering on a 3 × 3 array, on the virtual clock (sim.world.virtual).

Seeded runs: the object starts on tile (0, 0) (shifted by up to ±5 mm by the seed), a
goal ``{"tile": [2, 2]}`` is put on ``dms/object/<name>/goal`` and the run succeeds when
the object is held within 40 mm of the goal's centre for 5 s; the time to goal is when
that hold began (s after the goal). ``--redirect I,J`` puts a second goal, as a user
would, ``--redirect-at`` s after the first (or, without it, when the object first reaches
the first goal's column); the run then succeeds when the object is held at the second
goal, and the time from the redirect to that hold is reported. ``--fault`` kills the
tile under the object while it moves and checks that its neighbours hold, the world
runs on and the steering reports the object stuck.

    nice -n 19 python bench/world_steer.py --object disk --seeds 0-4 --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.cli.steer import slide_preset, world_tolerance
from sim.objects.runner import resolve_pattern
from sim.world.layout import make_layout
from sim.world.steer import SteerConfig
from sim.world.virtual import VirtualWorld

D, L = 240.0, 100.0
HOLD_R, HOLD_S = 40.0, 5.0


def steer_config(rows: int, cols: int) -> SteerConfig:
    phi = resolve_pattern("B", D, L, "slack")[1]["phi_max"]
    return SteerConfig(rows=rows, cols=cols, spacing=D, roll_phi=phi,
                       slide_preset=slide_preset(D, L))


def held_since(path, goal, t_from: float, radius: float = HOLD_R, hold: float = HOLD_S):
    """Array time the object began a stay of ``hold`` s within ``radius`` mm of ``goal``
    (after ``t_from``), or None."""
    start = None
    for p in path:
        if p.t < t_from:
            continue
        inside = math.hypot(p.pos[0] - goal[0], p.pos[1] - goal[1]) <= radius
        if inside and start is None:
            start = p.t
        elif not inside:
            start = None
        if start is not None and p.t - start >= hold:
            return start
    return None


def run(obj: str, seed: int, goal: tuple[int, int], limit: float, redirect=None,
        fault: bool = False, redirect_at: float | None = None) -> dict:
    name = obj.split("@")[0]
    lay = make_layout("3x3", D, L, [obj])
    c0, w0 = time.process_time(), time.monotonic()
    vw = VirtualWorld(lay, tolerance=world_tolerance(D, L), steer=steer_config(3, 3),
                      seed=seed)
    vw.run(3.0)  # tiles arm, the object settles
    key = f"dms/object/{name}/goal"
    vw.put(key, json.dumps({"tile": list(goal)}).encode())
    t_goal = vw.latest(name).t
    target = (goal[0] * D, goal[1] * D)
    out: dict = {"seed": seed, "object": name, "goal": list(goal)}
    state = {"redirected": None, "killed": None}

    def each(w: VirtualWorld) -> bool:
        p = w.latest(name)
        due = p.t - t_goal >= redirect_at if redirect_at is not None else \
            abs(p.pos[0] - target[0]) < 60
        if redirect is not None and state["redirected"] is None and due:
            w.put(key, json.dumps({"tile": list(redirect)}).encode())
            state["redirected"] = p.t
        if fault and state["killed"] is None and p.over.kind == "tile" and \
                p.over.tiles[0] != [0, 0]:
            tid = w.layout.tiles and {v: k for k, v in w.layout.tiles.items()}[
                tuple(p.over.tiles[0])]
            w.kill_tile(tid)
            state["killed"] = (tid, p.t, p.over.tiles[0])
        return fault and state["killed"] is not None and p.t - state["killed"][1] > 8.0

    vw.run(limit, each)
    path = vw.poses[name]
    final = redirect if redirect is not None else goal
    final_xy = (final[0] * D, final[1] * D)
    since = held_since(path, final_xy, state["redirected"] or t_goal)
    out.update(
        ok=since is not None, time_to_goal=None if since is None else since - t_goal,
        end=[round(v, 1) for v in path[-1].pos],
        end_distance=math.hypot(path[-1].pos[0] - final_xy[0], path[-1].pos[1] - final_xy[1]),
        steer=[(round(s.t - t_goal, 1), s.mode, s.reason) for s in vw.steer_log],
        world_unstable=vw.world.unstable, world_rung=vw.world.rung,
        world_skipped=vw.world.skipped,
        versions=vw.coordinator.book.active.version if vw.coordinator.book.active else 0,
        cpu=time.process_time() - c0, wall=time.monotonic() - w0,
        sim=vw.latest(name).t - t_goal,
        track=[(round(q.t - t_goal, 1), round(q.pos[0]), round(q.pos[1]))
               for q in path[::max(1, len(path) // 400)]])
    if redirect is not None:
        at = state["redirected"]
        out["redirect"] = {"to": list(redirect), "at": None if at is None else at - t_goal,
                           "time_to_goal": None if since is None or at is None
                           else since - at}
    if fault:
        tid, at, idx = state["killed"] or (None, None, None)
        st = vw.world.last_status
        out["fault"] = {"killed": tid, "index": idx, "at": None if at is None else at - t_goal,
                        "modes": vw.modes(), "world_ticks": vw.world.ticks,
                        "world_t": vw.world.sim_time,
                        "world_status": None if st is None else st.tiles,
                        "steer_mode": vw.steer.steering[name].mode,
                        "steer_reason": vw.steer.steering[name].reason}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--object", default="disk", help="object kind (default disk)")
    ap.add_argument("--seeds", default="0-4", help="seeds, e.g. 0-4 or 1,3")
    ap.add_argument("--yaw", type=float, default=None, metavar="DEG",
                    help="the object's yaw at its start (degrees; a cylinder rolls across "
                         "its axis, which is along y at 0)")
    ap.add_argument("--goal", default="2,2", help="goal tile I,J (default 2,2)")
    ap.add_argument("--redirect", default=None, metavar="I,J",
                    help="a second goal (see --redirect-at)")
    ap.add_argument("--redirect-at", type=float, default=None, metavar="S",
                    help="s after the first goal to put the second (default: when the "
                         "object reaches the first goal's column)")
    ap.add_argument("--fault", action="store_true", help="kill the tile under the object")
    ap.add_argument("--limit", type=float, default=200.0, help="s of virtual time per run")
    ap.add_argument("--json", default=None, metavar="FILE")
    args = ap.parse_args()
    lo, _, hi = args.seeds.partition("-")
    seeds = range(int(lo), int(hi or lo) + 1) if "," not in args.seeds else \
        [int(s) for s in args.seeds.split(",")]
    goal = tuple(int(v) for v in args.goal.split(","))
    redirect = tuple(int(v) for v in args.redirect.split(",")) if args.redirect else None
    results = []
    for seed in seeds:
        place = f"{args.object}@0,0" + ("" if args.yaw is None else f":{args.yaw:g}")
        r = run(place, seed, goal, args.limit, redirect, args.fault,
                args.redirect_at)
        results.append(r)
        print(json.dumps({k: v for k, v in r.items() if k not in ("steer", "track")}),
              flush=True)
    ok = sum(r["ok"] for r in results)
    times = [r["time_to_goal"] for r in results if r["time_to_goal"] is not None]
    summary = {"runs": len(results), "held": ok,
               "time_to_goal_s": {"min": min(times), "max": max(times),
                                  "mean": sum(times) / len(times)} if times else None}
    print(json.dumps(summary), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": summary, "runs": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
