"""``sim lmin``: the material length a pattern needs, at one setting or over sweeps."""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from sim.cli.analysis_cmds import common
from sim.cli.analysis_cmds.sweep import Axis, SweepResult, parse_axis, sweep_lmin
from sim.cli.pattern_args import (
    add_pattern_args,
    check_count,
    needs_plan,
    pattern_update,
    resolve_pattern,
)
from tilenode.analysis import kinematics
from tilenode.analysis import planner as analysis
from tilenode.core.patterns import Pattern, to_dict
from tilenode.errors import ParamError

HELP = "L_min (mm) of a periodic pattern on a row of tiles, or sweeps of it"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = common.add_command(subparsers, "lmin", HELP, run)
    p.add_argument("--spacing", type=common.number, metavar="MM",
                   help="tile spacing D (mm); required unless swept")
    p.add_argument("--material", type=common.number, metavar="MM",
                   help="material length L (mm): reports feasibility; plans φ_max for A/B")
    p.add_argument("--tiles", type=int, default=3,
                   help="tiles in the row (phase indices 0..N-1, default 3 as in the paper)")
    p.add_argument("--tolerance", type=common.number, default=0.0, metavar="MM",
                   help="allowed α excess over L (mm, default 0)")
    p.add_argument("--sweep", action="append", default=[], metavar="FIELD=START:STOP:N",
                   help="sweep spacing or a pattern field, e.g. spacing=210:400:50, "
                        "p_s=0:2pi:50, phi_max=0:pi/6:50; give two for a 2D grid")
    p.add_argument("--verify", action="store_true",
                   help="sweeps: repeat with doubled sampling and report the largest change")
    common.add_geometry_args(p)
    add_pattern_args(p)


def run(args: argparse.Namespace) -> int:
    geometry = common.geometry_from_args(args)
    tiles = check_count("tiles", args.tiles, 2, 50)
    if args.material is not None:
        analysis.check_material(args.material)
    common.check_range("tolerance", args.tolerance, 0.0, 100.0, "mm")
    axes = [parse_axis(s) for s in args.sweep]
    swept = {a.field for a in axes}
    if "spacing" not in swept:
        if args.spacing is None:
            raise ParamError("spacing", None, "--spacing D with D > plate edge (mm)",
                             "it is required unless --sweep varies it")
        analysis.check_spacing(args.spacing, geometry)
    update = pattern_update(args)
    if "phi_max" in swept:  # the sweep sets it; no planning needed
        update.setdefault("phi_max", float(next(a for a in axes if a.field == "phi_max").values[0]))
    if "spacing" in swept and needs_plan(update):
        raise ParamError("phi_max", None, "give --phi-max when sweeping spacing",
                                  "preset φ_max is planned for one spacing")
    pattern, planned = resolve_pattern(update, args.spacing, args.material, tiles=tiles,
                                       slack=args.slack, tolerance=args.tolerance,
                                       geometry=geometry, margin=args.margin)
    if axes:
        return _run_sweep(args, pattern, axes, tiles, geometry)
    return _run_single(args, pattern, planned, tiles, geometry)


def _run_single(args: argparse.Namespace, pattern: Pattern, planned: float | None, tiles: int,
                geometry: Any) -> int:
    links = analysis.chain_links(args.spacing, tiles, float(pattern.delta))
    res = analysis.link_lmin(pattern, links, geometry)
    worst = int(np.argmax(res.lmin))
    out: dict[str, Any] = {
        "lmin": res.worst, "reachable": bool(np.all(res.reachable)),
        "links": {ln.name: float(v) for ln, v in zip(links, res.lmin, strict=True)},
        "worst_link": links[worst].name, "t_worst": float(res.t_worst[worst]),
        "period": res.period, "samples": res.samples, "spacing": args.spacing, "tiles": tiles,
        "material": args.material, "pattern": to_dict(pattern), "planned_phi_max": planned,
    }
    if args.material is not None:
        out["feasible"] = bool(out["reachable"] and res.worst <= args.material + args.tolerance)
    if args.out:
        from sim.cli.analysis_cmds import plots

        t = np.linspace(0.0, res.period, 2000)
        ka = np.array([ln.k_a for ln in links])[:, None]
        kb = np.array([ln.k_b for ln in links])[:, None]
        off = np.array([ln.offset for ln in links])[:, None, :]
        a = kinematics.alpha(pattern.poses(t, ka), pattern.poses(t, kb), off,
                             geometry.plate_edge, geometry.plate_height)
        common.save_figure(plots.alpha_time_figure(t, a, [ln.name for ln in links],
                                                   args.material, res.worst), args.out)
        out["out"] = args.out
    if args.json:
        common.emit_json(out)
        return 0
    name = args.pattern or pattern.kind
    print(f"L_min = {res.worst:.2f} mm for pattern {name} at D = {args.spacing:g} mm, "
          f"{tiles} tiles (worst link {links[worst].name}, t = {out['t_worst']:.3f} s "
          f"of a {res.period:g} s period)")
    print("every pose reachable: " + ("yes" if out["reachable"] else "NO"))
    if planned is not None:
        print(f"planned phi_max = {common.deg(planned)}" + (" incl. slack" if args.slack else ""))
    if args.material is not None:
        verdict = "feasible" if out["feasible"] else "NOT feasible"
        print(f"material L = {args.material:g} mm: {verdict}")
    print("pattern: " + " ".join(f"{k}={v:.4g}" for k, v in to_dict(pattern).items()
                                 if k != "kind"))
    return 0


def _run_sweep(args: argparse.Namespace, pattern: Pattern, axes: list[Axis], tiles: int,
               geometry: Any) -> int:
    cells = int(np.prod([a.values.size for a in axes]))
    t0 = time.monotonic()
    with common.progress(cells, "L_min sweep") as update:
        res = sweep_lmin(pattern, axes, args.spacing, tiles, geometry, args.verify,
                         update=update)
    elapsed = time.monotonic() - t0
    out: dict[str, Any] = {
        "sweep": [{"field": a.field, "values": a.values} for a in axes],
        "lmin": res.lmin, "reachable": res.reachable, "samples": res.samples,
        "convergence_mm": res.convergence, "elapsed_s": elapsed, "spacing": args.spacing,
        "tiles": tiles, "material": args.material, "pattern": to_dict(pattern),
        "lmin_range": [float(np.min(res.lmin)), float(np.max(res.lmin))],
    }
    if args.out:
        from sim.cli.analysis_cmds import plots

        common.save_figure(plots.sweep_figure(res, args.material), args.out)
        out["out"] = args.out
    if args.json:
        common.emit_json(out)
        return 0
    _print_sweep(res, elapsed, args.material)
    return 0


def _print_sweep(res: SweepResult, elapsed: float, material: float | None) -> None:
    dims = " x ".join(f"{a.field} [{a.values[0]:.4g}, {a.values[-1]:.4g}] ({a.values.size})"
                      for a in res.axes)
    print(f"L_min sweep over {dims}: {res.lmin.size} cells in {elapsed:.2f} s, "
          f"{res.samples} samples per period")
    print(f"L_min from {np.min(res.lmin):.2f} to {np.max(res.lmin):.2f} mm; "
          f"unreachable cells: {int(np.sum(~res.reachable))}")
    if res.convergence is not None:
        print(f"doubling the sampling changed L_min by at most {res.convergence:.4f} mm")
    if material is not None:
        ok = res.reachable & (res.lmin <= material)
        print(f"cells feasible with L = {material:g} mm: {int(ok.sum())} of {ok.size}")
    if len(res.axes) == 1:
        ax = res.axes[0]
        step = max(1, ax.values.size // 10)
        for i in range(0, ax.values.size, step):
            mark = "" if res.reachable[i] else "  (unreachable)"
            print(f"  {ax.field} = {ax.values[i]:10.4f}   L_min = {res.lmin[i]:8.2f} mm{mark}")
