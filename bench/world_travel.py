"""Travel in any direction on a 3 × 3 array with the live runtime (virtual clock).

For each case (object, preset, Δ): coordinator, nine agents on world backends and the
world run on the virtual clock (sim.world.virtual, no steering); the tiles arm on a level
pattern, then the preset is put with travel direction Δ (B with the paper's slack tilt,
phased so the tile under the object starts where the offline trial starts). Reported: the
time the object's centre passes the far edge of the last tile along Δ, having stayed within
100 mm of the line along Δ through its start while over the array (None: it did not),
where it ended, how far along Δ it got while over the array (mm from tile (0, 0)'s
centre) and when it was first over each tile (s after the put), the coordinator's answer
if it refused the update, the worst L − α any tile reported (the α guard allows down to
−tolerance) and the share of ticks in which a tile's α guard cut its step (``applied`` <
1). ``--seed`` fixes the coordinator's epoch and ``--jitter`` the object's start offset,
so a run repeats exactly.

    nice -n 19 python bench/world_travel.py --json out.json [--case N ...]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.cli.steer import world_tolerance
from sim.objects.runner import resolve_pattern
from sim.world.layout import make_layout
from sim.world.steer import START_LEAD
from sim.world.virtual import VirtualWorld
from tilenode.core.patterns import PAPER_PHI_CAP, PRESETS, TWO_PI
from tilenode.runtime.transport import Message
from tilenode.wire.messages import PatternError, TileState, decode

D, L = 240.0, 100.0
#: (object, preset, Δ rad, parameters put with the preset)
CASES: list[tuple[str, str, float, dict]] = [
    ("cylinder@0,0", "B", 0.0, {}), ("cylinder@0,0:90", "B", math.pi / 2, {}),
    ("disk@0,0", "S100_240", 0.0, {}), ("disk@0,0", "S100_240", math.pi / 2, {}),
    # the diagonal: the cylinder's axis across it (yaw +45°), B as along x; P_s scaled so
    # that each x/y link has the 1D phase step (√2) or tile (1, 1) is one step after (0, 0)
    ("cylinder@0,0:45", "B", math.pi / 4, {}),
    ("cylinder@0,0:45", "B", math.pi / 4, {"p_s": math.pi / 2 * math.sqrt(2)}),
    ("cylinder@0,0:45", "B", math.pi / 4, {"p_s": math.pi / 2 / math.sqrt(2)}),
    # ... and tilted to the paper's cap (the coordinator accepts it on the diagonal)
    ("cylinder@0,0:45", "B", math.pi / 4, {"p_s": math.pi / 2 / math.sqrt(2), "phi_max": 0.40}),
    ("cylinder@0,0:45", "B", math.pi / 4,
     {"p_s": math.pi / 2 / math.sqrt(2), "phi_max": PAPER_PHI_CAP}),
    # the 6-state row as is (refused), and with Φ_F below the largest the coordinator names
    ("disk@0,0", "S100_240", math.pi / 4, {}),
    ("disk@0,0", "S100_240", math.pi / 4, {"phi_f": 0.36}),
    # a rod (the cylinder at 300 mm) is long enough to bridge the corners it crosses
    ("rod@0,0:45", "B", math.pi / 4, {"p_s": math.pi / 2 / math.sqrt(2)}),
    ("rod@0,0:45", "B", math.pi / 4, {"p_s": math.pi / 2 / math.sqrt(2), "phi_max": 0.40}),
]


def update_for(preset: str, delta: float, t_start: float, extra: dict | None = None) -> dict:
    """The pattern update for a case; ``extra`` parameters override the preset's."""
    if preset != "B":
        return {"preset": preset, "delta": delta, **(extra or {})}
    p = PRESETS["B"]
    phi = resolve_pattern("B", D, L, "slack")[1]["phi_max"]
    return {"preset": "B", "delta": delta, "phi_max": phi,
            "ph_s": math.remainder(-TWO_PI * p["f_s"] * t_start + p.get("ph_s", 0.0), TWO_PI),
            "ph_h": math.remainder(-TWO_PI * p["f_h"] * t_start + p.get("ph_h", 0.0), TWO_PI),
            **(extra or {})}


def run_case(obj: str, preset: str, delta: float, limit: float, extra: dict | None = None,
             seed: int = 0, jitter: float = 0.0) -> dict:
    name = obj.split("@")[0]
    vw = VirtualWorld(make_layout("3x3", D, L, [obj]), tolerance=world_tolerance(D, L),
                      seed=seed, jitter=jitter)
    states: list[TileState] = []
    vw.observe("dms/tile/*/state", lambda m: states.append(decode(TileState, m.payload)))
    refused: list[dict | None] = [None]  # the coordinator's answer to a refused update

    def on_error(m: Message) -> None:
        e = decode(PatternError, m.payload)
        refused[0] = {"message": e.message, "link": e.link, "lmin_mm": e.lmin,
                      "material_mm": e.material, "best": e.best}

    vw.observe("dms/pattern/error", on_error)
    vw.run(3.0)
    c0 = time.process_time()
    t0 = vw.latest(name).t
    update = update_for(preset, delta, t0 + START_LEAD, extra)
    vw.put("dms/pattern/set", json.dumps(update).encode())
    c, s = math.cos(delta), math.sin(delta)
    # the far edge of the last tile along Δ: its centre's projection plus the half footprint
    ks = [i * c + j * s for i, j in vw.layout.tiles.values()]
    far = max(ks) * D + 75.0 * (abs(c) + abs(s))
    cut, ticks, across, furthest = [0], [0], [0.0], [0.0]
    # "i,j" → s after the put when first over that tile / the corner right of and above it
    reached: dict[str, float] = {}
    corners: dict[str, float] = {}
    off_by: dict[str, float] = {}  # "i,j" → the most off the line (mm) until first over it

    def each(w: VirtualWorld) -> bool:
        for a in w.agents.values():
            ticks[0] += 1
            cut[0] += a.node.controller.applied < 0.999
        p = w.latest(name)
        if p.over.kind != "off":  # how far off the line along Δ through its start
            across[0] = max(across[0], abs(-p.pos[0] * s + p.pos[1] * c))
            furthest[0] = max(furthest[0], p.pos[0] * c + p.pos[1] * s)
        if p.over.kind in ("tile", "corner"):
            key = "{},{}".format(*min(p.over.tiles))
            (reached if p.over.kind == "tile" else corners).setdefault(key, round(p.t - t0, 2))
            if p.over.kind == "tile":
                off_by.setdefault(key, round(across[0], 1))
        return p.pos[0] * c + p.pos[1] * s > far

    vw.run(limit, each)
    p = vw.latest(name)
    # passed: beyond the far edge along Δ, having stayed within 100 mm of the line
    along = p.pos[0] * c + p.pos[1] * s > far
    passed = p.t - t0 if along and across[0] < 100.0 else None
    margins = [st.margin for st in states if st.margin is not None and st.t is not None and
               st.t >= t0]
    return {"object": obj, "preset": preset, "delta": round(delta, 4), "params": extra or {},
            "passed_s": passed,
            "end": [round(v, 1) for v in p.pos], "end_over": p.over.to_dict(),
            "max_off_line_mm": round(across[0], 1), "furthest_along_mm": round(furthest[0], 1),
            "tiles_reached_s": reached, "corners_reached_s": corners,
            "off_line_until_mm": off_by, "refused": refused[0],
            "world_unstable": vw.world.unstable, "world_rung": vw.world.rung,
            "min_margin_mm": min(margins) if margins else None,
            "tolerance_mm": vw.array.tolerance,
            "guard_cut_share": cut[0] / max(1, ticks[0]), "modes": sorted(set(vw.modes().values())),
            "cpu_s": time.process_time() - c0}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=float, default=40.0, help="s of virtual time per case")
    ap.add_argument("--json", default=None, metavar="FILE")
    ap.add_argument("--seed", type=int, default=0,
                    help="the coordinator's epoch and the start jitter (the same seed gives "
                    "the same run)")
    ap.add_argument("--jitter", type=float, default=0.0,
                    help="shift the object's start by up to ± this in x and y (mm)")
    ap.add_argument("--case", type=int, action="append", default=None,
                    help=f"run only this case (0..{len(CASES) - 1}; repeatable)")
    args = ap.parse_args()
    out = []
    for n in args.case if args.case is not None else range(len(CASES)):
        obj, preset, delta, extra = CASES[n]
        r = run_case(obj, preset, delta, args.limit, extra, args.seed, args.jitter)
        r["seed"], r["jitter_mm"] = args.seed, args.jitter
        out.append(r)
        print(json.dumps(r), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
