"""Flags shared by the object commands: the object, the trial protocol, the pattern, outputs."""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import os
from collections.abc import Sequence
from typing import Any

from sim.cli.pattern_args import add_pattern_args, pattern_update
from tilenode.errors import ParamError

#: Most cells one ``sim trials`` run takes.
MAX_CELLS = 5000


def add_object_args(p: argparse.ArgumentParser) -> None:
    """``--object`` (preset or TOML file) and the flags that define or change an object."""
    g = p.add_argument_group("object (sizes mm, mass g)")
    g.add_argument("--object", help="cylinder (default), rod, disk, cube, or FILE.toml "
                                    "(keys: name preset shape size_mm mass_g density_kg_m3 "
                                    "friction rolling_mm torsional_mm)")
    g.add_argument("--shape", help="user-defined shape: cylinder (axis across the row), disk, "
                                   "cube, box, sphere")
    g.add_argument("--size", metavar="MM[,MM..]",
                   help="sizes (mm): cylinder/disk diameter,length; cube edge; box x,y,z; "
                        "sphere diameter")
    g.add_argument("--mass-g", dest="mass_g", type=float, help="object mass (g)")
    g.add_argument("--friction", type=float, help="sliding friction on the surface (0 < μ <= 2)")
    g.add_argument("--rolling", type=float, help="rolling friction length (mm)")


def add_protocol_args(p: argparse.ArgumentParser, trial: bool = True) -> None:
    """The row (tiles), the φ mode and the pattern flags; with ``trial`` the time limit and
    start jitter too."""
    if trial:
        p.add_argument("--duration", type=float, default=20.0, metavar="S",
                       help="time limit in s (default 20)")
        p.add_argument("--jitter", type=float, default=5.0,
                       help="start perturbation ±mm (with seed)")
    p.add_argument("--phi", default="slack",
                   help="planned φ_max of A/B: slack (the paper's hardware rule, default) or "
                        "planned (model-exact)")
    p.add_argument("--tiles", type=int, default=3,
                   help="tiles in the row (2..12, default 3); the goal is the last one's far edge")
    add_pattern_args(p, slack=False)


def object_from_args(args: argparse.Namespace) -> Any:
    """The object: a preset name / file, or a validated :class:`ObjectSpec` when changed."""
    from sim.objects.specs import get_object, make_object

    changes = {"shape": args.shape, "size": _sizes(args.size), "mass_g": args.mass_g,
               "friction": args.friction, "rolling": args.rolling}
    changes = {k: v for k, v in changes.items() if v is not None}
    if not changes:
        name = args.object or "cylinder"
        obj = get_object(name)
        return obj if name.endswith(".toml") else name  # a file is read once, here
    # a shape without --object starts from scratch; any other change edits the object
    base = None if args.object is None and args.shape else get_object(args.object or "cylinder")
    return make_object(base, **changes)


def _sizes(text: str | None) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ParamError("size", text, "comma-separated sizes in mm, e.g. 40,170") from None


def pattern_params(args: argparse.Namespace) -> tuple[str | None, tuple[tuple[str, Any], ...]]:
    """The preset given with ``--pattern`` (or None) and the pattern fields set by flags."""
    upd = pattern_update(args)
    name = upd.pop("preset", None)
    return name, tuple(upd.items())


def check_pattern(name: str, params: Sequence[tuple[str, Any]],
                  sweep: Sequence[tuple[str, Sequence[float]]] = ()) -> None:
    """Validate a preset with fields (and every corner of a sweep) before running anything."""
    from tilenode.core.patterns import PRESETS, merge

    if name and name not in PRESETS:
        raise ParamError("pattern", name, "one of " + ", ".join(PRESETS))
    base = ({"preset": name} if name else {}) | dict(params)
    for corner in itertools.product(*[(min(v), max(v)) for _, v in sweep]):
        pat = merge(None, base | {f: float(v) for (f, _), v in zip(sweep, corner, strict=True)},
                    planned_phi=0.0)
        if abs(math.remainder(float(pat.delta), 2 * math.pi)) > 1e-9:
            raise ParamError("delta", pat.delta, "0 rad (the simulated row runs along +x)")


def parse_sweeps(texts: Sequence[str]) -> list[tuple[str, list[float]]]:
    """``FIELD=START:STOP:N`` axes (at most two, distinct), as (field, values)."""
    from sim.cli.analysis_cmds.sweep import parse_axis

    axes = [parse_axis(t) for t in texts]
    if len(axes) > 2:
        raise ParamError("sweep", len(axes), "1 or 2 sweep axes")
    names = [a.field for a in axes]
    if len(set(names)) != len(names):
        raise ParamError("sweep", " ".join(names), "distinct fields")
    return [(a.field, [float(v) for v in a.values]) for a in axes]


def default_workers() -> int:
    """Worker processes: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def check_cells(n: int) -> int:
    """Raise :class:`ParamError` for a grid beyond :data:`MAX_CELLS` cells."""
    if n > MAX_CELLS:
        raise ParamError("cells", n, f"at most {MAX_CELLS} cells per run")
    return n


def write_csv(path: str, cells: Sequence[Any], sweep_fields: Sequence[str]) -> None:
    """One row per cell: pattern, L, D, swept fields, status, trials, pass time, slack rule."""
    cols = ["pattern", "material_mm", "spacing_mm", *sweep_fields, "status", "trials",
            "successes", "passed_at_s", "slack_rule", "first_failure"]
    try:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for c in cells:
                fail = next((t["reason"] for t in c.trials if not t["ok"]), "")
                when = c.passed_at
                w.writerow([c.pattern, c.material, c.spacing,
                            *[c.sweep.get(f) for f in sweep_fields], c.status, len(c.trials),
                            sum(t["ok"] for t in c.trials),
                            "" if when is None else f"{when:.3f}", c.slack_rule, fail])
    except OSError as e:
        raise ParamError("csv", path, "a writable file path", str(e)) from e


def write_json(path: str, doc: dict[str, Any]) -> None:
    """Write ``doc`` as indented JSON; an unwritable path raises :class:`ParamError`."""
    from sim.cli.analysis_cmds.common import plain

    try:
        with open(path, "w") as fh:
            json.dump(plain(doc), fh, indent=1)
    except OSError as e:
        raise ParamError("json", path, "a writable file path", str(e)) from e


def needs(args: argparse.Namespace, physics: bool = True) -> None:
    """The extras a command needs (mujoco; matplotlib with ``--out``), checked before any work."""
    from tilenode.extras import require

    require(*(["mujoco"] if physics else []), *(["matplotlib"] if args.out else []))
