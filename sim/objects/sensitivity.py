"""Sensitivity of trial outcomes to the model's uncertain constants.

Each :data:`SETTINGS` entry changes one group of constants (object friction,
tile force limits, strip mass and damping, rolling friction, timestep) from
the documented values in :mod:`sim.objects.specs`; :func:`run` runs a few
seeded trials per setting and cell, every trial to its end (no early stop),
and :func:`markdown` tabulates successes and mean pass times.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import multiprocessing as mp
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from sim.objects.runner import TrialSpec, run_trial
from sim.objects.specs import DEFAULT_WORLD, get_object, make_object


@dataclass(frozen=True)
class Setting:
    """One variation: ``world`` and ``obj`` map field names to values."""

    label: str
    world: tuple[tuple[str, float], ...] = ()
    obj: tuple[tuple[str, float], ...] = ()


_W = DEFAULT_WORLD
SETTINGS: tuple[Setting, ...] = (
    Setting("documented values"),
    Setting("object friction μ 0.15", obj=(("friction", 0.15),)),
    Setting("object friction μ 0.35", obj=(("friction", 0.35),)),
    Setting("tile force limits ÷3 (10 N, 1 N·m)", world=(("tile_force", 10.0),
                                                          ("tile_torque", 1.0))),
    Setting("tile force limits ×3 (90 N, 9 N·m)", world=(("tile_force", 90.0),
                                                          ("tile_torque", 9.0))),
    Setting("strip mass ×0.5", world=(("strip_density", _W.strip_density / 2),)),
    Setting("strip mass ×2", world=(("strip_density", _W.strip_density * 2),)),
    Setting("strip damping ×0.1", world=(("strip_damping", _W.strip_damping / 10),)),
    Setting("strip damping ×10", world=(("strip_damping", _W.strip_damping * 10),)),
    Setting("rolling friction 0 mm", obj=(("rolling", 0.0),)),
    Setting("rolling friction 1 mm", obj=(("rolling", 1.0),)),
    Setting("timestep 1 ms", world=(("timestep", 0.001),)),
    Setting("timestep 3 ms", world=(("timestep", 0.003),)),
)


def apply(setting: Setting, spec: TrialSpec) -> TrialSpec:
    """``spec`` with the setting's world and object values."""
    changes: dict[str, Any] = dict(setting.world)
    world = dataclasses.replace(spec.world, **changes)
    obj = spec.object
    if setting.obj:
        values: dict[str, Any] = dict(setting.obj)
        obj = make_object(get_object(spec.object), **values)
    return dataclasses.replace(spec, world=world, object=obj)


@dataclass(frozen=True)
class Outcome:
    """One trial's result under one setting."""

    setting: int
    cell: int
    seed: int
    ok: bool
    passed_at: float | None
    reason: str
    timestep: float


def _one(job: tuple[int, int, int, TrialSpec]) -> Outcome:
    i, j, seed, spec = job
    res = run_trial(dataclasses.replace(spec, seed=seed))
    return Outcome(i, j, seed, res.ok, res.passed_at, res.reason,
                   float(res.planning.get("timestep", spec.world.timestep)))


def run(cells: Sequence[TrialSpec], trials: int = 3, settings: Sequence[Setting] = SETTINGS,
        workers: int = 1, progress: Callable[[int], Any] | None = None) -> list[Outcome]:
    """``trials`` seeded trials (seeds 0..trials−1) per setting and cell."""
    jobs = [(i, j, seed, apply(s, c)) for i, s in enumerate(settings)
            for j, c in enumerate(cells) for seed in range(trials)]
    out: list[Outcome] = []
    if workers <= 1:
        for job in jobs:
            out.append(_one(job))
            if progress:
                progress(1)
    else:
        with cf.ProcessPoolExecutor(max_workers=workers,
                                    mp_context=mp.get_context("spawn")) as pool:
            for res in pool.map(_one, jobs):
                out.append(res)
                if progress:
                    progress(1)
    return out


def summary(outcomes: Sequence[Outcome], i: int, j: int) -> str:
    """``3/3 ✓ 6.6 s`` (successes/trials, mean pass time) or ``0/3 (timeout)``."""
    mine = [o for o in outcomes if o.setting == i and o.cell == j]
    ok = [o for o in mine if o.ok]
    text = f"{len(ok)}/{len(mine)}"
    if ok:
        mean = sum(o.passed_at or 0.0 for o in ok) / len(ok)
        text += f" ✓ {mean:.1f} s"
    fails = sorted({o.reason for o in mine if not o.ok})
    if fails:
        text += " (" + ", ".join(fails) + ")"
    return text


def markdown(outcomes: Sequence[Outcome], cells: Sequence[TrialSpec],
             settings: Sequence[Setting] = SETTINGS) -> str:
    """A markdown table: settings in rows, cells in columns."""
    heads = [f"{getattr(c.object, 'name', c.object)} {c.label} {c.material:g}:{c.spacing:g}"
             for c in cells]
    lines = ["| setting | " + " | ".join(heads) + " |",
             "|---|" + "---|" * len(cells)]
    for i, s in enumerate(settings):
        lines.append(f"| {s.label} | " + " | ".join(summary(outcomes, i, j)
                                                    for j in range(len(cells))) + " |")
    return "\n".join(lines)
