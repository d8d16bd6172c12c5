"""``sim cycle``: α, heights and the strip's slope over one period of a pattern, for one link.

The kinematic account of a hand-over (no physics): when the strip between
tile k and k+1 is taut (α ≥ L) and which way it slopes. See
:mod:`sim.objects.cycle`.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from sim.cli.analysis_cmds import common
from sim.cli.objects_args import add_protocol_args, check_pattern, needs, pattern_params
from tilenode.errors import ParamError

HELP = "α, tile heights and the taut strip's slope over one period (kinematics of a hand-over)"


def register(subparsers: Any) -> None:
    """Add the ``cycle`` subcommand."""
    p = common.add_command(subparsers, "cycle", HELP, run)
    add_protocol_args(p, trial=False)
    p.add_argument("--spacing", type=common.number, default=240.0, metavar="MM",
                   help="tile spacing D (mm, default 240)")
    p.add_argument("--material", type=common.number, default=100.0, metavar="MM",
                   help="material length L (mm, default 100)")
    p.add_argument("--link", type=int, default=0, help="the link's west tile k (default 0)")
    p.add_argument("--step", type=common.number, default=0.25, metavar="S",
                   help="time step of the printed table (s, default 0.25)")


def run(args: argparse.Namespace) -> int:
    needs(args, physics=False)
    from sim.objects import cycle as cyc
    from sim.objects.runner import TILES_RANGE, resolve_pattern
    from tilenode.analysis import planner

    name, params = pattern_params(args)
    name = "A" if name is None and not params else name or ""
    check_pattern(name, params)
    planner.check_spacing(args.spacing)
    planner.check_material(args.material)
    lo, hi = TILES_RANGE
    if not lo <= args.tiles <= hi:
        raise ParamError("tiles", args.tiles, f"{lo} <= tiles <= {hi}")
    if not 0 <= args.link <= args.tiles - 2:
        raise ParamError("link", args.link, f"0 <= link <= {args.tiles - 2} (tiles - 2)")
    pattern, info = resolve_pattern(name, args.spacing, args.material, args.phi, params,
                                    args.tiles)
    period = pattern.period()
    common.check_range("step", args.step, period / 2000, period, "s")
    c = cyc.pair_cycle(pattern, args.spacing, args.material, args.link)
    spans = cyc.taut_spans(c)
    rows = [c.at(t) for t in np.arange(0.0, period - 1e-9, args.step)]
    out = {"pattern": name, "params": [list(p) for p in params], "planning": info,
           "spacing": args.spacing, "material": args.material, "link": args.link,
           "period": period, "rows": rows, "taut": [s.__dict__ | {"direction": s.direction}
                                                    for s in spans]}
    if args.out:
        common.save_figure(_figure(c, spans, name), args.out)
    if args.json:
        common.emit_json(out)
        return 0
    _print(c, rows, spans, name, info, period)
    return 0


def _print(c: Any, rows: list[dict[str, float]], spans: list[Any], name: str,
           info: dict[str, Any], period: float) -> None:
    k = c.link
    phi = f", φ_max {info['phi_max']:.4f} rad" if info.get("phi_max") is not None else ""
    rule = " (slack rule)" if info.get("slack_rule") else ""
    print(f"pattern {name or 'custom'}{phi}{rule}, D = {c.spacing:g} mm, L = {c.material:g} mm, "
          f"link {k}-{k + 1}, period {period:g} s")
    flat = "alpha_flat" in rows[0]
    head = (f"{'t s':>6} {f'tilt{k} rad':>10} {f'tilt{k + 1} rad':>10} {f'r{k} mm':>7} "
            f"{f'r{k + 1} mm':>7} {'alpha mm':>9}" + (f" {'α(h=0) mm':>10}" if flat else "")
            + f" {'drop mm':>8}")
    print(head)
    for r in rows:
        line = (f"{r['t']:6.2f} {r['tilt_a']:+10.3f} {r['tilt_b']:+10.3f} {r['r_a']:7.1f} "
                f"{r['r_b']:7.1f} {r['alpha']:9.1f}")
        if flat:
            line += f" {r['alpha_flat']:10.1f}"
        mark = "  taut" if r["alpha"] >= c.material else ""
        print(line + f" {r['drop']:+8.1f}{mark}")
    print("tilt > 0 slopes down towards +x (travel); drop = height of tile "
          f"{k}'s east edge above tile {k + 1}'s west edge")
    if not spans:
        print(f"the strip is never taut: α stays below L = {c.material:g} mm "
              f"(max {float(np.max(c.alpha)):.1f} mm)")
    for s in spans:
        hi = f"tile {k} higher by {s.height_peak:.1f} mm" if s.height_peak >= 0 else \
            f"tile {k + 1} higher by {-s.height_peak:.1f} mm"
        print(f"taut {s.start:.2f}-{s.end:.2f} s: drop {s.drop_start:+.1f} mm as it goes taut, "
              f"{s.drop_first_half:+.1f} mm mean over the first half, {s.drop_mean:+.1f} mm "
              f"over all: slopes {s.direction}; peak α {s.alpha_peak:.1f} mm at "
              f"{s.t_peak:.2f} s, drop {s.drop_peak:+.1f} mm there ({hi})")


def _figure(c: Any, spans: list[Any], name: str) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4.5))
    a1, a2 = fig.subplots(2, 1, sharex=True)
    a1.plot(c.t, c.alpha, label="α (corner-to-corner distance)")
    if c.alpha_flat is not None:
        a1.plot(c.t, c.alpha_flat, ls="--", label="α without the height oscillation")
    a1.axhline(c.material, color="k", lw=0.8, label="L")
    for s in spans:
        a1.axvspan(s.start, s.end, color="0.9", zorder=0)
    a1.set_ylabel("α (mm)")
    a1.legend(fontsize=7)
    a1.set_title(f"pattern {name or 'custom'}, D={c.spacing:g} mm, L={c.material:g} mm, "
                 f"link {c.link}-{c.link + 1}", fontsize=9)
    a2.plot(c.t, c.drop, label=f"drop: east edge {c.link} − west edge {c.link + 1}")
    a2.plot(c.t, c.r_a - c.r_b, ls="--", label=f"r{c.link} − r{c.link + 1}")
    a2.axhline(0.0, color="k", lw=0.8)
    for s in spans:
        a2.axvspan(s.start, s.end, color="0.9", zorder=0)
    a2.set_xlabel("t (s)")
    a2.set_ylabel("height difference (mm)")
    a2.legend(fontsize=7)
    fig.tight_layout()
    return fig
