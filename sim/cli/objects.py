"""``sim trial`` and ``sim trials``: object-manipulation trials in MuJoCo.

Both take every pattern flag of ``sim lmin`` (``--pattern``, ``--kind``,
``--f-s``, ``--phi-max``, the states fields, ...), an object (preset, TOML
file or flags) and a row of ``--tiles`` tiles. ``sim trials`` runs a grid
over presets, L, D and up to two ``--sweep FIELD=START:STOP:N`` pattern fields.
Also registers ``sim cycle`` and ``sim sensitivity``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any

from sim.cli import objects_cycle, objects_sensitivity
from sim.cli.objects_args import (
    add_object_args,
    add_protocol_args,
    check_cells,
    check_pattern,
    default_workers,
    needs,
    object_from_args,
    parse_sweeps,
    pattern_params,
    write_csv,
    write_json,
)
from tilenode.errors import ParamError


def register(subparsers: Any) -> None:
    """Add the ``trial``, ``trials``, ``cycle`` and ``sensitivity`` subcommands."""
    p = subparsers.add_parser("trial", help="simulate one object-translation trial")
    add_object_args(p)
    add_protocol_args(p)
    p.add_argument("--spacing", type=float, default=240.0, metavar="MM",
                   help="tile spacing D in mm (default 240)")
    p.add_argument("--material", type=float, default=100.0, metavar="MM",
                   help="material length L in mm (default 100)")
    p.add_argument("--seed", type=int, default=None, help="perturb the start position")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--out", metavar="FILE.png", help="write the x(t) trajectory plot")
    p.set_defaults(func=_trial)

    g = subparsers.add_parser("trials", help="simulate a grid of cells: presets x L x D x sweeps")
    add_object_args(g)
    add_protocol_args(g)
    g.add_argument("--patterns", help="comma list of presets (default A,B for rolling objects)")
    g.add_argument("--spacing", default="180:340:20", metavar="MM[:MM:STEP]",
                   help="D values in mm: start:stop:step or a comma list (default 180:340:20)")
    g.add_argument("--material", default="0:200:50", metavar="MM[:MM:STEP]",
                   help="L values in mm: start:stop:step or a comma list (default 0:200:50)")
    g.add_argument("--sweep", action="append", default=[], metavar="FIELD=START:STOP:N",
                   help="sweep a pattern field (or spacing/material), e.g. p_s=0:2pi:9; "
                        "give two for a 2D heat map")
    g.add_argument("--trials", type=int, default=3, help="trials per cell (>= 3)")
    g.add_argument("--seed", type=int, default=0, help="seed of the first trial in each cell")
    g.add_argument("--workers", type=int, default=default_workers(),
                   help="worker processes (default: the cores available)")
    g.add_argument("--json", nargs="?", const="-", metavar="FILE",
                   help="the grid as JSON: on stdout, or written to FILE")
    g.add_argument("--csv", dest="csv_file", metavar="FILE",
                   help="write one row per cell as CSV to this file")
    g.add_argument("--out", metavar="FILE.png", help="write the grid figure or sweep heat map")
    g.set_defaults(func=_trials)
    objects_cycle.register(subparsers)
    objects_sensitivity.register(subparsers)


def _spec(args: argparse.Namespace, obj: Any, pattern: str, params: tuple[tuple[str, Any], ...],
          spacing: float, material: float) -> Any:
    from sim.objects.runner import PHI_MODES, TrialSpec, check_spec

    if args.phi not in PHI_MODES:
        raise ParamError("phi", args.phi, "one of " + ", ".join(PHI_MODES))
    spec = TrialSpec(obj, pattern, spacing, material, args.seed, args.duration, args.phi,
                     args.jitter, params, args.tiles)
    check_spec(spec)
    return spec


def _trial(args: argparse.Namespace) -> int:
    needs(args)
    from sim.objects import rules
    from sim.objects.runner import default_pattern, run_trial

    obj = object_from_args(args)
    name, params = pattern_params(args)
    if name is None and not params:
        name = default_pattern(obj, args.spacing, args.material)
    check_pattern(name or "", params)
    spec = _spec(args, obj, name or "", params, args.spacing, args.material)
    res = run_trial(spec)
    if args.out and res.t:
        from sim.objects.plots import trajectory_figure

        trajectory_figure(res, args.out)
    if args.json:
        print(json.dumps(res.to_dict(), default=float))
        return 0
    sym = rules.SYMBOLS[res.status] + ("*" if res.slack_rule else "")
    when = f" at t={res.passed_at:.2f} s" if res.passed_at is not None else ""
    obj_name = getattr(obj, "name", obj)
    print(f"{obj_name} {spec.label} D={args.spacing:g} L={args.material:g} "
          f"tiles={args.tiles}: {sym}{when}" + (f" ({res.reason})" if res.reason else ""))
    pl = res.planning
    if res.slack_rule:
        print(f"  * {pl['planner']}")
    if res.t:
        phi = ""
        if pl.get("phi_planned") is not None:
            phi = f"phi_max={pl['phi_max']:.4f} rad (planned {pl['phi_planned']:.4f}) "
        print(f"  {phi}L_min={pl['lmin']:.1f} mm reachable={pl['reachable']} "
              f"x_end={res.x[-1]:.1f} mm far_edge={res.far_edge:.1f} mm "
              f"max_stretch={res.max_stretch:.2f} mm max_tile_lag={res.max_lag:.1f} mm")
        print(f"  simulated {res.sim_time:.2f} s in {res.wall:.2f} s wall "
              f"({res.sim_time / max(res.wall, 1e-9):.1f}x real time)")
    return 0


def _grid_inputs(args: argparse.Namespace, obj: Any) -> tuple[list[str], tuple[tuple[str, Any],
                                                                              ...]]:
    from sim.objects.runner import default_pattern
    from sim.objects.specs import get_object

    name, params = pattern_params(args)
    if name is not None and args.patterns:
        raise ParamError("pattern", name, "--pattern NAME or --patterns LIST, not both")
    if args.patterns:
        names = [p.strip() for p in args.patterns.split(",") if p.strip()]
    elif name is not None:
        names = [name]
    elif params:
        names = [""]
    elif get_object(obj).shape in ("cylinder", "sphere"):
        names = ["A", "B"]
    else:
        names = [default_pattern(obj, _single(args.spacing, "spacing"),
                                 _single(args.material, "material"))]
    if not names:
        raise ParamError("patterns", args.patterns, "a comma list of presets")
    return names, params


def _single(text: str, name: str) -> float:
    from sim.objects import rules

    values = rules.parse_values(text, name, 0.0, 5000.0)
    if len(values) != 1:
        raise ParamError("patterns", None, "give --patterns for a grid of a disk, cube or box",
                         f"the Table III row is chosen for one {name} only")
    return values[0]


def _trials(args: argparse.Namespace) -> int:
    needs(args)
    from sim.objects import grid, rules

    obj = object_from_args(args)
    names, params = _grid_inputs(args, obj)
    axes = parse_sweeps(args.sweep)
    spacings = rules.parse_values(args.spacing, "spacing", 150.0, 5000.0)
    materials = rules.parse_values(args.material, "material", 0.0, 5000.0)
    fixed = {"spacing": spacings, "material": materials}
    for f, values in axes:
        if f in fixed:
            fixed[f] = values
    spacings, materials = fixed["spacing"], fixed["material"]
    axes = [(f, v) for f, v in axes if f not in fixed]
    if not (3 <= args.trials <= 100):
        raise ParamError("trials", args.trials, "3 <= trials <= 100")
    if not (1 <= args.workers <= 64):
        raise ParamError("workers", args.workers, "1 <= workers <= 64")
    for n in names:  # validate before spawning workers
        check_pattern(n, params, axes)
    base = _spec(args, obj, names[0], params, spacings[0], materials[0])
    for d in (min(spacings), max(spacings)):
        _spec(args, obj, names[0], params, d, materials[0])
    cells_in = grid.cells_for(base, [(n, params) for n in names], spacings, materials, axes)
    bar = grid.progress_bar(check_cells(len(cells_in)))
    try:
        cells = grid.run_cells(cells_in, args.trials, 3, args.workers, bar.update)
    finally:
        bar.close()
    obj_name = getattr(obj, "name", obj)
    tabs = grid.sweep_tables(cells, axes) if axes else grid.tables(cells, materials, spacings)
    if args.json != "-":  # on stdout the JSON is all there is
        for name, text in tabs.items():
            what = "rows D mm, columns L mm" if not axes else "swept fields"
            print(f"{obj_name}, pattern {name} ({what}; ✓ mean pass time s):\n{text}\n")
        if any(c.slack_rule for c in cells):
            print("* the planner found no feasible φ_max: run with the paper's slack rule, "
                  "φ_max = 0 + π/18")
    _outputs(args, obj, names, params, axes, spacings, materials, cells, tabs)
    sys.stdout.flush()
    return 0


def _outputs(args: argparse.Namespace, obj: Any, names: list[str], params: Any, axes: Any,
             spacings: list[float], materials: list[float], cells: list[Any],
             tabs: dict[str, str]) -> None:
    title = (f"{getattr(obj, 'name', obj)}: {args.trials} trials per cell, 3 consecutive "
             f"successes, {args.duration:g} s limit, {args.tiles} tiles")
    if args.json:
        doc = {"object": dataclasses.asdict(obj) if not isinstance(obj, str) else obj,
               "patterns": names, "params": [list(p) for p in params],
               "sweep": [{"field": f, "values": v} for f, v in axes],
               "spacings": spacings, "materials": materials, "tiles": args.tiles,
               "trials": args.trials, "need": 3, "duration": args.duration, "phi": args.phi,
               "seed": args.seed, "jitter": args.jitter, "tables": tabs,
               "cells": [c.to_dict() for c in cells]}
        if args.json == "-":
            from sim.cli.analysis_cmds.common import emit_json

            emit_json(doc)
        else:
            write_json(args.json, doc)
    if args.csv_file:
        write_csv(args.csv_file, cells, [f for f, _ in axes])
    if args.out:
        from sim.objects import plots

        try:
            if axes:
                plots.sweep_figure(cells, axes, args.out, title)
            else:
                plots.grid_figure(cells, materials, spacings, args.out, title)
        except (OSError, ValueError) as e:
            raise ParamError("out", args.out, "a writable image path such as grid.png",
                             str(e)) from e

