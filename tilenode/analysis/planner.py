"""Workspaces, L_min of periodic patterns, and the feasibility planner.

Pure numpy, no I/O. Lengths mm, angles rad, times s, frequencies Hz.

* :func:`workspace` samples one tile's leg angles over their limits.
* :func:`link_lmin` is the material length a pattern needs on one link: the
  maximum of α over one common period, refined until a finer sampling
  changes it by less than ``tol`` (default 0.1 mm); it also reports whether
  every pose on the cycle is reachable.
* :func:`plan` finds the largest value of one parameter (φ_max by default)
  for which every value from the lower bound up to it is feasible on every
  link (the runtime ramps amplitudes up from zero, so the whole ramp must be
  safe), optionally keeping a margin below the limit (:data:`DEFAULT_MARGIN`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tilenode.analysis import kinematics as kin
from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.core.patterns import PAPER_PHI_CAP, Pattern, SinePattern, with_fields
from tilenode.errors import InfeasibleError, ParamError

Array = NDArray[np.float64]

#: The paper's slack allowance added to the planned tilt (rad), capped at PAPER_PHI_CAP.
PAPER_SLACK = math.pi / 18

#: mm of α a *planned* value keeps below the limit L + tolerance (the coordinator's planned
#: φ_max of presets A and B, ``sim plan``): the largest feasible value puts α exactly on L
#: once a period, where every tile's α guard holds it back each time; 2 mm keeps the
#: pattern clear of the guard's braking zone at the presets' speeds. 0 plans to the limit.
DEFAULT_MARGIN = 2.0


def workspace(n: int = 25, geometry: TileGeometry = DEFAULT_GEOMETRY) -> tuple[Array, Array]:
    """Single-tile workspace: ``n``³ leg-angle samples over their limits.

    Returns ``(theta, pose)``: (n³, 3) leg angles (rad) and (n³, 3) poses (δ, φ, r).
    """
    g = np.linspace(geometry.theta_min, geometry.theta_max, n)
    theta = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return theta, kin.forward(theta, geometry)


def shared_workspace(
    pose_b: ArrayLike,
    offset: ArrayLike,
    material: float,
    n: int = 25,
    geometry: TileGeometry = DEFAULT_GEOMETRY,
    tolerance: float = 0.0,
) -> tuple[Array, NDArray[np.bool_]]:
    """Poses of tile a reachable while tile b holds ``pose_b`` and L ≥ α.

    Returns ``(pose_a, ok)``: sampled poses of a (n³, 3) and a mask where
    α(a, b) ≤ material + tolerance.
    """
    _, pose_a = workspace(n, geometry)
    a = kin.alpha(pose_a, np.asarray(pose_b, float), offset,
                  geometry.plate_edge, geometry.plate_height)
    return pose_a, a <= material + tolerance


@dataclass(frozen=True)
class Link:
    """A material link from tile a to tile b.

    ``k_a``/``k_b`` are phase indices, ``offset`` = base of b − base of a (mm),
    ``material`` the strip length L (mm), ``name`` a label such as ``"(0,0)E"``.
    """

    k_a: float
    k_b: float
    offset: tuple[float, float]
    material: float = math.inf
    name: str = ""


def chain_links(
    spacing: float, n_tiles: int = 2, delta: float = 0.0, material: float = math.inf
) -> list[Link]:
    """Links of a straight row of ``n_tiles`` along Δ at spacing D (mm), phase indices 0..n−1."""
    off = (spacing * math.cos(delta), spacing * math.sin(delta))
    return [Link(k, k + 1, off, material, f"{k}-{k + 1}") for k in range(n_tiles - 1)]


@dataclass(frozen=True)
class LminResult:
    """L_min per link (mm) with where it occurs and whether the cycle is reachable."""

    lmin: Array  # (..., links)
    t_worst: Array  # array time (s) of the maximum α
    reachable: NDArray[np.bool_]  # every pose of both tiles on the cycle reachable
    period: float
    samples: int

    @property
    def worst(self) -> float:
        return float(np.max(self.lmin))


def _samples_for(pattern: Pattern, period: float) -> int:
    if isinstance(pattern, SinePattern):
        f = np.max(np.abs([np.max(pattern.f_s), np.max(pattern.f_h)]))
    else:
        f = max(float(np.max(pattern.vib_f)), 1.0 / float(np.min(pattern.t_s)))
    return int(max(64, min(200_000, math.ceil(64 * period * max(f, 1e-3)))))


def _batched(pattern: Pattern) -> tuple[tuple[int, ...], Pattern]:
    """Batch shape of array-valued parameters, and the pattern with them given trailing axes."""
    shapes = [np.shape(getattr(pattern, f.name)) for f in dataclasses.fields(pattern)]
    shape = np.broadcast_shapes(*shapes)
    if not shape:
        return (), pattern
    extra = (1, 1)  # link axis, time axis
    changes = {
        f.name: np.broadcast_to(np.asarray(getattr(pattern, f.name), float), shape).reshape(
            shape + extra
        )
        for f in dataclasses.fields(pattern)
    }
    return shape, with_fields(pattern, **changes)


def _alpha_at(
    pattern: Pattern, links: Sequence[Link], t: Array, geometry: TileGeometry
) -> tuple[Array, NDArray[np.bool_]]:
    """α (..., links, samples) and reachability at times t (..., links, samples)."""
    ka = np.array([ln.k_a for ln in links])[:, None]
    kb = np.array([ln.k_b for ln in links])[:, None]
    off = np.array([ln.offset for ln in links], float)[:, None, :]
    pa = pattern.poses(t, ka)
    pb = pattern.poses(t, kb)
    a = kin.alpha(pa, pb, off, geometry.plate_edge, geometry.plate_height)
    ok = kin.reachable(pa, geometry) & kin.reachable(pb, geometry)
    return a, ok


def _alpha_at_common(
    pattern: Pattern, links: Sequence[Link], t: Array, geometry: TileGeometry
) -> tuple[Array, NDArray[np.bool_]]:
    """:func:`_alpha_at` at the same times t (samples,) on every link: each tile's poses,
    their reachability and plate corners computed once per phase index, not once per link
    end (a grid's links share a few phase indices: 39 links of 10 × 20 tiles along Δ, 21
    indices)."""
    ks = np.array([(ln.k_a, ln.k_b) for ln in links], float)
    uniq, inv = np.unique(ks, return_inverse=True)
    inv = inv.reshape(ks.shape)
    poses = pattern.poses(t, uniq[:, None])  # (..., indices, samples, 3)
    ok_k = kin.reachable(poses, geometry)
    plates = kin.corners(poses, geometry.plate_edge, geometry.plate_height)
    off = np.array([ln.offset for ln in links], float)[:, None, :]  # (links, 1, 2)
    ia, ib = inv[:, 0], inv[:, 1]
    cb = plates[..., ib, :, :, :]  # a new array: moved by each link's offset in place
    cb[..., :2] += off[..., None, :]
    a = kin.alpha_of_corners(plates[..., ia, :, :, :], cb, off)
    return a, ok_k[..., ia, :] & ok_k[..., ib, :]


def link_lmin(
    pattern: Pattern,
    links: Sequence[Link],
    geometry: TileGeometry = DEFAULT_GEOMETRY,
    tol: float = 0.1,
    samples: int | None = None,
    verify: bool | None = None,
) -> LminResult:
    """L_min (mm) of ``pattern`` on each link, converged to ``tol`` mm.

    The period is sampled with at least 64 points per period of the fastest
    oscillation, and the maximum is refined locally (to 1/256 of the coarse
    step). With ``verify`` (default for scalar patterns) the coarse sampling
    is doubled until the result changes by less than ``tol``.

    Pattern parameters may be numpy arrays of a common shape S for a
    vectorised sweep (frequencies must then be scalars, so the period is
    common); results then have shape S + (links,).
    """
    if not links:
        raise ParamError("links", 0, "at least one link")
    shape, bp = _batched(pattern)
    period = _period_of(pattern)
    n = samples or _samples_for(pattern, period)
    if verify is None:
        verify = not shape
    best, tbest, reach = _lmin_pass(bp, links, shape, period, n, geometry)
    for _ in range(6):
        if not verify:
            break
        n *= 2
        finer, tfiner, rfiner = _lmin_pass(bp, links, shape, period, n, geometry)
        done = bool(np.all(np.abs(finer - best) < tol))
        tbest = np.where(finer > best, tfiner, tbest)
        best, reach = np.maximum(best, finer), reach & rfiner
        if done:
            break
    return LminResult(best, np.mod(tbest, period), reach, period, n)


#: Fields that set a pattern's period: they must be single values in a vectorised call.
_PERIOD_FIELDS = ("f_s", "f_h", "t_s", "vib_f")
#: Amplitudes whose being zero drops an oscillation from the period.
_AMPLITUDE_FIELDS = ("h_max", "vib_a")


def _period_of(pattern: Pattern) -> float:
    """Common period (s) of a possibly array-valued pattern.

    Amplitude fields are taken at their largest magnitude, so an oscillation
    that is off in some batch elements (``h_max = 0``) still sets the period.
    """
    changes: dict[str, float] = {}
    for f in dataclasses.fields(pattern):
        v = np.asarray(getattr(pattern, f.name), float)
        if f.name in _PERIOD_FIELDS and v.size > 1 and np.ptp(v) > 0:
            raise ParamError(f.name, "an array", "a single value in a vectorised call",
                             "it sets the common period")
        changes[f.name] = float(np.max(np.abs(v))) if f.name in _AMPLITUDE_FIELDS else float(
            v.ravel()[0])
    return with_fields(pattern, **changes).period()


def _lmin_pass(
    bp: Pattern, links: Sequence[Link], shape: tuple[int, ...], period: float, n: int,
    geometry: TileGeometry,
) -> tuple[Array, Array, NDArray[np.bool_]]:
    """One coarse sampling of n points per period plus local refinement of the maximum."""
    t = np.linspace(0.0, period, n, endpoint=False)
    a, ok = _alpha_at_common(bp, links, t, geometry)
    reach = np.all(ok, axis=-1)
    idx = np.argmax(a, axis=-1)
    best = np.take_along_axis(a, idx[..., None], -1)[..., 0]
    tbest = t[idx]
    step = period / n
    for _ in range(3):
        tf = tbest[..., None] + np.linspace(-step, step, 9)
        af, okf = _alpha_at(bp, links, tf, geometry)
        reach &= np.all(okf, axis=-1)
        j = np.argmax(af, axis=-1)
        cand = np.take_along_axis(af, j[..., None], -1)[..., 0]
        better = cand > best
        best = np.where(better, cand, best)
        tbest = np.where(better, np.take_along_axis(tf, j[..., None], -1)[..., 0], tbest)
        step /= 4.0
    return best, tbest, reach


def lmin(
    pattern: Pattern,
    spacing: float,
    geometry: TileGeometry = DEFAULT_GEOMETRY,
    tol: float = 0.1,
) -> LminResult:
    """L_min (mm) between two neighbours (phase indices 0 and 1) at spacing D along Δ."""
    check_spacing(spacing, geometry)
    delta = float(np.ravel(pattern.delta)[0])
    res = link_lmin(pattern, chain_links(spacing, 2, delta), geometry, tol)
    return dataclasses.replace(res, lmin=res.lmin[..., 0], t_worst=res.t_worst[..., 0],
                               reachable=res.reachable[..., 0])


def check_spacing(spacing: float, geometry: TileGeometry = DEFAULT_GEOMETRY) -> float:
    """Validate a tile spacing D (mm): finite and larger than the plate edge."""
    if isinstance(spacing, bool) or not isinstance(spacing, (int, float)) or not math.isfinite(
        spacing
    ):
        raise ParamError("spacing", spacing, "a finite number of mm")
    if spacing <= geometry.plate_edge or spacing > 5000:
        raise ParamError(
            "spacing", spacing, f"{geometry.plate_edge:g} < D <= 5000 mm",
            "plates of neighbouring tiles would overlap" if spacing <= geometry.plate_edge else "",
        )
    return float(spacing)


def check_material(material: float) -> float:
    """Validate a material length L (mm): finite and ≥ 0."""
    if isinstance(material, bool) or not isinstance(material, (int, float)) or not (
        math.isfinite(material) and 0 <= material <= 5000
    ):
        raise ParamError("material", material, "0 <= L <= 5000 mm")
    return float(material)


def feasible(
    pattern: Pattern, links: Sequence[Link], geometry: TileGeometry = DEFAULT_GEOMETRY,
    tolerance: float = 0.0,
) -> tuple[NDArray[np.bool_], LminResult]:
    """Feasibility per batch element: reachable and L_min ≤ L + tolerance on every link."""
    res = link_lmin(pattern, links, geometry)
    mat = np.array([ln.material for ln in links])
    ok = np.all(res.reachable & (res.lmin <= mat + tolerance), axis=-1)
    return ok, res


@dataclass(frozen=True)
class PlanResult:
    """Planner output.

    ``value``: the largest feasible value of ``field`` (keeping ``margin`` mm of α below
    the limit); ``with_slack``: that plus the paper's slack allowance (π/18 for tilts,
    capped at 5π/36), which the paper used on hardware to compensate backlash and
    compliance — it is NOT guaranteed to satisfy L ≥ α by the model. ``lmin`` the
    worst-link L_min at ``value`` (mm), ``links`` the per-link L_min there.
    """

    field: str
    value: float
    upper: float
    with_slack: float
    lmin: float
    links: dict[str, float]
    pattern: Pattern
    margin: float = 0.0


def plan(
    pattern: Pattern,
    links: Sequence[Link],
    field: str = "phi_max",
    lower: float = 0.0,
    upper: float = PAPER_PHI_CAP,
    geometry: TileGeometry = DEFAULT_GEOMETRY,
    tolerance: float = 0.0,
    resolution: float = 1e-4,
    margin: float = 0.0,
) -> PlanResult:
    """Largest ``field`` in [lower, upper] such that every value in [lower, it] is feasible
    with L_min ≤ L + tolerance − ``margin`` (mm) on every link.

    Raises :class:`InfeasibleError` when even ``lower`` is infeasible.
    """
    if field not in pattern.SPECS:
        raise ParamError("vary", field, f"one of {' '.join(pattern.SPECS)}")
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not (
            0.0 <= margin <= 100.0):
        raise ParamError("margin", margin, "0 <= margin <= 100 mm")
    tolerance = tolerance - margin
    grid = np.linspace(lower, upper, 33)
    ok, res = feasible(with_fields(pattern, **{field: grid}), links, geometry, tolerance)
    if not ok[0]:
        worst = int(np.argmax(res.lmin[0] - np.array([ln.material for ln in links])))
        raise InfeasibleError(
            field, float(lower), f"{field} in [{lower:g}, {upper:g}]",
            f"no feasible value: link {links[worst].name} needs L >= {res.lmin[0][worst]:.1f} mm"
            + (f" (+ the {margin:g} mm planning margin)" if margin else "")
            if res.reachable[0].all() else "no feasible value: poses outside the workspace",
            link=links[worst].name, lmin=float(res.lmin[0][worst]),
            material=links[worst].material, best=None,
        )
    bad = np.nonzero(~ok)[0]
    if bad.size == 0:
        value = float(upper)
    else:
        lo, hi = float(grid[bad[0] - 1]), float(grid[bad[0]])
        while hi - lo > resolution:
            mid = 0.5 * (lo + hi)
            good, _ = feasible(with_fields(pattern, **{field: mid}), links, geometry,
                               tolerance)
            lo, hi = (mid, hi) if bool(good) else (lo, mid)
        value = lo
    final = with_fields(pattern, **{field: value})
    fres = link_lmin(final, links, geometry)
    slack = min(value + PAPER_SLACK, PAPER_PHI_CAP) if field.startswith("phi") else value
    return PlanResult(field, value, float(upper), max(slack, value), fres.worst,
                      {ln.name: float(v) for ln, v in zip(links, fres.lmin, strict=True)}, final,
                      float(margin))
