"""Vectorised L_min sweeps over the spacing D and pattern parameters (pure, no I/O).

A sweep axis is ``field=start:stop:n`` (n evenly spaced values, both ends
included; angles accept ``pi`` expressions). ``spacing`` varies the link
offsets; any other field is a pattern parameter given to
:func:`tilenode.analysis.planner.link_lmin` as an array, so a whole grid is one
numpy evaluation. Fields that set the period (frequencies, ``t_s``) cannot be
arrays there and are looped over instead.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.cli.pattern_args import parse_value
from tilenode.analysis import planner as analysis
from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.core.patterns import Pattern, merge, with_fields
from tilenode.errors import ParamError

#: Fields that set the common period: looped over, not vectorised.
LOOPED = frozenset({"f_s", "f_h", "t_s", "vib_f"})
MAX_CELLS = 250_000


@dataclass(frozen=True)
class Axis:
    """One sweep axis: a field name and its values (mm, rad, Hz or s)."""

    field: str
    values: NDArray[np.float64]


@dataclass(frozen=True)
class SweepResult:
    """L_min (mm) and reachability on the sweep grid (shape: one entry per axis)."""

    axes: tuple[Axis, ...]
    lmin: NDArray[np.float64]
    reachable: NDArray[np.bool_]
    samples: int
    convergence: float | None  # max change (mm) when the sampling was doubled, if checked


def parse_axis(text: str) -> Axis:
    """Parse ``field=start:stop:n`` (``p_s=0:2pi:50``); raises :class:`ParamError`."""
    name, sep, rng = text.partition("=")
    name = name.strip().replace("-", "_")
    parts = rng.split(":")
    if not sep or len(parts) != 3 or not name:
        raise ParamError("sweep", text, "field=start:stop:n, e.g. p_s=0:2pi:50")
    lo, hi = (parse_value(name, p) for p in parts[:2])
    try:
        n = int(parts[2])
    except ValueError:
        raise ParamError("sweep", text, "n is an integer count, e.g. p_s=0:2pi:50") from None
    if not 1 <= n <= 10_000:
        raise ParamError("sweep", text, "1 <= n <= 10000 values per axis")
    return Axis(name, np.linspace(lo, hi, n))


def check_axes(pattern: Pattern, axes: Sequence[Axis], geometry: TileGeometry) -> None:
    """Validate fields and every corner of the grid through :func:`patterns.merge`."""
    if not 1 <= len(axes) <= 2:
        raise ParamError("sweep", len(axes), "1 or 2 sweep axes")
    names = [a.field for a in axes]
    if len(set(names)) != len(names):
        raise ParamError("sweep", " ".join(names), "distinct fields")
    if int(np.prod([a.values.size for a in axes])) > MAX_CELLS:
        raise ParamError("sweep", "x".join(str(a.values.size) for a in axes),
                         f"at most {MAX_CELLS} cells")
    for ax in axes:
        if ax.field != "spacing" and ax.field not in pattern.SPECS:
            raise ParamError("sweep", ax.field,
                             "spacing or a parameter of this pattern: " + " ".join(pattern.SPECS))
    fields = [a for a in axes if a.field != "spacing"]
    for ax in axes:
        if ax.field == "spacing":
            for d in (ax.values.min(), ax.values.max()):
                analysis.check_spacing(float(d), geometry)
    for corner in itertools.product(*[(a.values.min(), a.values.max()) for a in fields]):
        merge(pattern, {a.field: float(v) for a, v in zip(fields, corner, strict=True)})


def sweep_lmin(
    pattern: Pattern,
    axes: Sequence[Axis],
    spacing: float | None,
    tiles: int = 2,
    geometry: TileGeometry = DEFAULT_GEOMETRY,
    verify: bool = False,
    chunk: int = 500,
    update: Callable[[int], None] | None = None,
) -> SweepResult:
    """L_min over the grid of ``axes`` (worst link of a ``tiles`` row along Δ).

    ``spacing`` (mm) is used unless ``spacing`` is an axis. ``verify`` repeats
    each evaluation with twice the samples, keeps the larger value and reports
    the largest change. ``update(n)`` is called as cells complete.
    """
    check_axes(pattern, axes, geometry)
    vec = [a for a in axes if a.field not in LOOPED]
    loop = [a for a in axes if a.field in LOOPED]
    shape = tuple(a.values.size for a in axes)
    lmin = np.empty(shape)
    reach = np.empty(shape, bool)
    samples, change = 0, 0.0
    for combo in itertools.product(*[range(a.values.size) for a in loop]):
        base = with_fields(
            pattern, **{a.field: float(a.values[i]) for a, i in zip(loop, combo, strict=True)})
        lm, ok, n, ch = _vector_block(base, vec, spacing, tiles, geometry, verify, chunk, update)
        samples, change = max(samples, n), max(change, ch)
        # vector axes come out in their given order; place them among the looped indices
        index: list[int | slice] = []
        it = iter(combo)
        for a in axes:
            index.append(next(it) if a.field in LOOPED else slice(None))
        lmin[tuple(index)] = lm
        reach[tuple(index)] = ok
    return SweepResult(tuple(axes), lmin, reach, samples, change if verify else None)


def _vector_block(
    pattern: Pattern, vec: Sequence[Axis], spacing: float | None, tiles: int,
    geometry: TileGeometry, verify: bool, chunk: int, update: Callable[[int], None] | None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], int, float]:
    """One vectorised evaluation over the non-looped axes (chunked over pattern cells)."""
    fields = [a for a in vec if a.field != "spacing"]
    sp = next((a for a in vec if a.field == "spacing"), None)
    spacings = sp.values if sp is not None else np.array([analysis.check_spacing(
        spacing if spacing is not None else float("nan"), geometry)])
    delta = float(np.ravel(pattern.delta)[0])
    links = [ln for d in spacings for ln in analysis.chain_links(float(d), tiles, delta)]
    grids = np.meshgrid(*[a.values for a in fields], indexing="ij") if fields else []
    pshape = tuple(a.values.size for a in fields)
    flat = [g.ravel() for g in grids]
    cells = int(np.prod(pshape)) if fields else 1
    out = np.empty((cells, spacings.size))
    ok = np.empty((cells, spacings.size), bool)
    samples, change = 0, 0.0
    for lo in range(0, cells, chunk):
        sl = slice(lo, min(lo + chunk, cells))
        p = with_fields(pattern, **{a.field: g[sl] for a, g in zip(fields, flat,
                                                                           strict=True)})
        res = analysis.link_lmin(p, links, geometry, verify=False)
        lm, rc = res.lmin, res.reachable
        if verify:
            fine = analysis.link_lmin(p, links, geometry, samples=2 * res.samples, verify=False)
            change = max(change, float(np.max(np.abs(fine.lmin - lm))))
            lm, rc = np.maximum(lm, fine.lmin), rc & fine.reachable
        lm = lm.reshape(-1, spacings.size, tiles - 1)
        rc = rc.reshape(-1, spacings.size, tiles - 1)
        out[sl] = lm.max(axis=-1)
        ok[sl] = rc.all(axis=-1)
        samples = max(samples, res.samples)
        if update is not None:
            update((sl.stop - sl.start) * (spacings.size if sp is not None else 1))
    out = out.reshape((*pshape, spacings.size))
    ok = ok.reshape((*pshape, spacings.size))
    order = [a.field for a in vec]
    if sp is not None:
        pos = order.index("spacing")
        out, ok = np.moveaxis(out, -1, pos), np.moveaxis(ok, -1, pos)
    else:
        out, ok = out[..., 0], ok[..., 0]
    return out, ok, samples, change
