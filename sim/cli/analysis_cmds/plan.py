"""``sim plan``: the largest feasible value of one pattern parameter for an array.

Feasible means: every pose of every tile on the cycle is reachable and
L_min ≤ L + tolerance on every link of a row of ``--tiles`` tiles. The
planner returns the largest value v such that *every* value from the lower
bound up to v is feasible (the runtime ramps amplitudes up from zero) while keeping
``--margin`` mm of α below the limit (default 2 mm, as the coordinator plans presets A and
B, so the pattern does not ride the tiles' α guard once a period; ``--margin 0``: the
largest feasible value, exactly on the limit).

Exit status: 0 when a feasible value exists; 1 when none does (a plain
message, or ``"feasible": false`` with ``--json``); 2 for bad input.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from sim.cli.analysis_cmds import common
from sim.cli.analysis_cmds.sweep import LOOPED, Axis, sweep_lmin
from sim.cli.pattern_args import add_pattern_args, check_count, pattern_update, resolve_pattern
from tilenode.analysis import planner as analysis
from tilenode.core.geometry import TileGeometry
from tilenode.core.patterns import PAPER_PHI_CAP, Pattern, SinePattern, to_dict, with_fields
from tilenode.errors import InfeasibleError, ParamError

HELP = "largest feasible value of a pattern parameter (φ_max by default) for D and L"
AMPLITUDES = ("phi_max", "phi_f", "phi_b", "h_max", "vib_a")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = common.add_command(subparsers, "plan", HELP, run)
    p.add_argument("--spacing", type=common.number, required=True, metavar="MM",
                   help="tile spacing D (mm)")
    p.add_argument("--material", type=common.number, required=True, metavar="MM",
                   help="material length L between neighbours (mm)")
    p.add_argument("--vary", default="phi_max", metavar="FIELD",
                   help="parameter to maximise (default phi_max; e.g. h_max, r0, phi_f)")
    p.add_argument("--tiles", type=int, default=3, help="tiles in the row (default 3)")
    p.add_argument("--tolerance", type=common.number, default=0.0, metavar="MM",
                   help="allowed α excess over L (mm, default 0)")
    p.add_argument("--lower", type=common.number, metavar="X",
                   help="search from (default 0 for amplitudes, else the current value)")
    p.add_argument("--upper", type=common.number, metavar="X",
                   help="search up to (default 5π/36 for tilts, else the parameter's limit)")
    common.add_geometry_args(p)
    add_pattern_args(p)


def bounds(pattern: Pattern, field: str, lower: float | None,
           upper: float | None) -> tuple[float, float]:
    """Search range for ``field``: explicit, else 0 … 5π/36 for tilts, 0 … limit for amplitudes."""
    spec = pattern.SPECS[field]
    lo = lower if lower is not None else (0.0 if field in AMPLITUDES else getattr(pattern, field))
    hi = upper
    if hi is None:
        hi = PAPER_PHI_CAP if field.startswith("phi") else spec.hi
        if field == "h_max" and isinstance(pattern, SinePattern):
            hi = min(hi, pattern.r0 - 1e-3)
    for name, v in (("lower", lo), ("upper", hi)):
        spec.check(field, v)
        if name == "upper" and v <= lo:
            raise ParamError("upper", v, f"upper > lower = {lo:g}")
    return float(lo), float(hi)


def run(args: argparse.Namespace) -> int:
    geometry = common.geometry_from_args(args)
    spacing = analysis.check_spacing(args.spacing, geometry)
    material = analysis.check_material(args.material)
    tiles = check_count("tiles", args.tiles, 2, 50)
    common.check_range("tolerance", args.tolerance, 0.0, 100.0, "mm")
    field = args.vary.replace("-", "_")
    update = pattern_update(args)
    if field == "phi_max":
        update.setdefault("phi_max", 0.0)  # replaced by the search
    pattern, planned = resolve_pattern(update, spacing, material, tiles=tiles, slack=args.slack,
                                       tolerance=args.tolerance, geometry=geometry,
                                       margin=args.margin)
    if field not in pattern.SPECS:
        raise ParamError("vary", args.vary, f"a {pattern.kind} parameter: "
                         + " ".join(pattern.SPECS))
    lo, hi = bounds(pattern, field, args.lower, args.upper)
    links = analysis.chain_links(spacing, tiles, float(pattern.delta), material)
    head: dict[str, Any] = {"field": field, "lower": lo, "upper": hi, "spacing": spacing,
                            "material": material, "tiles": tiles, "tolerance": args.tolerance,
                            "margin": args.margin,
                            "pattern_name": args.pattern or pattern.kind,
                            "planned_phi_max": planned}
    try:
        res = analysis.plan(pattern, links, field, lo, hi, geometry, args.tolerance,
                            margin=args.margin)
    except InfeasibleError as e:
        return _report_infeasible(args, head, e)
    out = _summary(res, links, geometry, head)
    if args.out:
        _plot(args.out, pattern, field, lo, hi, spacing, tiles, geometry, out)
        out["out"] = args.out
    if args.json:
        common.emit_json(out)
    else:
        _print(out)
    return 0


def _summary(res: analysis.PlanResult, links: list[analysis.Link], geometry: TileGeometry,
             head: dict[str, Any]) -> dict[str, Any]:
    at = analysis.link_lmin(res.pattern, links, geometry)
    out = dict(head, feasible=True, value=res.value, at_upper=res.value >= res.upper,
               lmin=res.lmin, links=res.links, reachable=bool(np.all(at.reachable)),
               pattern=to_dict(res.pattern))
    if res.field.startswith("phi"):
        sl = analysis.link_lmin(with_fields(res.pattern, **{res.field: res.with_slack}),
                                links, geometry)
        out.update(with_slack=res.with_slack, slack_lmin=sl.worst,
                   slack_reachable=bool(np.all(sl.reachable)))
    return out


def _report_infeasible(args: argparse.Namespace, head: dict[str, Any], e: InfeasibleError) -> int:
    reason = e.reason.removeprefix("no feasible value: ")
    out = dict(head, feasible=False, value=None, reason=reason, link=e.link, lmin=e.lmin)
    if args.json:
        common.emit_json(out)
    else:
        print(f"no feasible {head['field']} for pattern {head['pattern_name']} at "
              f"D = {head['spacing']:g} mm, L = {head['material']:g} mm: {reason} "
              f"(at {head['field']} = {head['lower']:g})")
    return 1


def _fmt(field: str, v: float) -> str:
    return common.deg(v) if field.startswith(("phi", "p_", "delta")) else f"{v:.3f}"


def _print(o: dict[str, Any]) -> None:
    f = o["field"]
    print(f"plan {f} for pattern {o['pattern_name']} on {o['tiles']} tiles: "
          f"D = {o['spacing']:g} mm, L = {o['material']:g} mm, tolerance {o['tolerance']:g} mm, "
          f"margin {o['margin']:g} mm")
    if o["planned_phi_max"] is not None:
        print(f"  phi_max (planned first): {common.deg(o['planned_phi_max'])}")
    cap = " (the top of the search range: feasible all the way)" if o["at_upper"] else ""
    kept = f" keeping {o['margin']:g} mm of α below the limit" if o["margin"] else ""
    print(f"  largest feasible {f}{kept}: {_fmt(f, o['value'])}{cap}")
    print(f"  searched [{_fmt(f, o['lower'])}, {_fmt(f, o['upper'])}]; every value from the "
          "lower bound up to it is feasible")
    links = ", ".join(f"{k} {v:.2f} mm" for k, v in o["links"].items())
    print(f"  L_min there: {links} (L = {o['material']:g} mm); every pose reachable: "
          + ("yes" if o["reachable"] else "NO"))
    if "with_slack" in o:
        ok = o["slack_lmin"] <= o["material"] + o["tolerance"] and o["slack_reachable"]
        print(f"  with the paper's slack (+π/18, capped 5π/36): {_fmt(f, o['with_slack'])}, "
              f"L_min {o['slack_lmin']:.2f} mm, reachable "
              + ("yes" if o["slack_reachable"] else "NO")
              + ("" if ok else " — exceeds L in the model; the paper used it on hardware "
                 "to absorb backlash and compliance"))


def _plot(path: str, pattern: Pattern, field: str, lo: float, hi: float, spacing: float,
          tiles: int, geometry: TileGeometry, out: dict[str, Any]) -> None:
    from sim.cli.analysis_cmds import plots

    top = max(hi, out.get("with_slack", hi))
    ax = Axis(field, np.linspace(lo, top, 60 if field not in LOOPED else 20))
    if math.isclose(top, lo):
        ax = Axis(field, np.array([lo]))
    sweep = sweep_lmin(pattern, [ax], spacing, tiles, geometry)
    common.save_figure(plots.plan_figure(sweep, out), path)
