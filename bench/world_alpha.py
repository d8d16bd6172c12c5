"""Where a tile's reported α comes from, in one travel case (virtual clock, no steering).

A tile reports (``TileState.margin``) L − α of its command against the worst of its
neighbour's shared poses: the one it plans next, the one it commands and the one measured
in the world (a plate held back or thrown by the material). This splits that worst α per
tick and link into the three, so a reported excess over the tolerance can be told apart:
commanded (what the α guard forbids) or measured (the physics).

    nice -n 19 python bench/world_alpha.py --object disk@0,0 --preset S100_240 --delta 0
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.world_travel import D, L, update_for
from sim.cli.steer import world_tolerance
from sim.world.layout import make_layout
from sim.world.steer import START_LEAD
from sim.world.virtual import VirtualWorld
from tilenode.core.kinematics import alpha

OFFSET = {"E": (D, 0.0), "W": (-D, 0.0), "N": (0.0, D), "S": (0.0, -D)}


def run(obj: str, preset: str, delta: float, limit: float) -> dict:
    name = obj.split("@")[0]
    vw = VirtualWorld(make_layout("3x3", D, L, [obj]), tolerance=world_tolerance(D, L))
    vw.run(3.0)
    t0 = vw.latest(name).t
    vw.put("dms/pattern/set", json.dumps(update_for(preset, delta, t0 + START_LEAD)).encode())
    limit_mm = L + vw.array.tolerance
    worst: dict[str, list] = {k: [0.0, None, None, None] for k in ("next", "cmd", "meas")}
    over = dict.fromkeys(worst, 0)
    unstable: list[float] = []

    def each(w: VirtualWorld) -> bool:
        t = w.latest(name).t - t0
        if w.world.unstable > len(unstable):
            unstable.append(round(t, 2))
        for a in w.agents.values():
            own = a.node.controller.cmd
            if own is None:
                continue
            for d in a.node.neighbours:
                nb = a.node.neighbours[d]
                poses = {"next": nb.next_pose, "cmd": nb.cmd, "meas": nb.pose}
                for k, theirs in poses.items():
                    if theirs is None:
                        continue
                    v = alpha(own, theirs, OFFSET[d])
                    if v > worst[k][0]:
                        worst[k] = [v, round(t, 2), list(a.node.config.index), d]
                    over[k] += v > limit_mm + 1e-6
        return False

    vw.run(limit, each)
    return {"object": obj, "preset": preset, "delta": delta, "limit_mm": limit_mm,
            "worst_alpha": {k: {"alpha_mm": round(v[0], 2), "t": v[1], "tile": v[2],
                                "link": v[3]} for k, v in worst.items()},
            "ticks_over": over, "world_unstable_at": unstable,
            "end": [round(v, 1) for v in vw.latest(name).pos]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--object", default="disk@0,0")
    ap.add_argument("--preset", default="S100_240")
    ap.add_argument("--delta", type=float, default=0.0, help="travel direction Δ (rad)")
    ap.add_argument("--limit", type=float, default=40.0, help="s of virtual time")
    args = ap.parse_args()
    print(json.dumps(run(args.object, args.preset, args.delta, args.limit), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
