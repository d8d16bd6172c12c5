"""Kinematics of tiles and α between tiles, vectorised over any leading array shape.

The batch form of :mod:`tilenode.core.kinematics`, which is the reference: the same
function names, conventions and results (``tests/test_kinematics.py`` checks agreement to
1e-9 for FK, IK, reachability, corners and α with link offsets). The tables (leg units,
corner order, edge matchings, facing corners) are taken from the reference; the formulas
are written again in numpy because one-pose ``math`` and whole-array numpy do not share
code without losing the speed of one or the other. The pose convention (canonical poses
``(δ, φ ≥ 0, r)``, any representation accepted on input) is documented there.

The pose helpers (:func:`canonical`, :func:`tilt_vector`, :func:`from_tilt_vector`,
:func:`wrap_angle`, :func:`signed_to_canonical`) come from :mod:`tilenode.core.batchpose`,
where the patterns' and blends' batch forms use them. Beyond the reference:
:func:`joints`, :func:`mirror_normal`, :func:`plate_rotation`, :func:`plate_centre`
(drawing and physics) and :func:`increase_factor`.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tilenode.core import kinematics as ref
from tilenode.core.batchpose import (
    canonical,
    from_tilt_vector,
    signed_to_canonical,
    tilt_vector,
    wrap_angle,
)
from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry

Array = NDArray[np.float64]

__all__ = [
    "alpha", "canonical", "corners", "forward", "from_tilt_vector", "increase_factor",
    "inverse", "joints", "mirror_normal", "plate_centre", "plate_rotation", "reachable",
    "signed_to_canonical", "tilt_vector", "wrap_angle",
]

_PI = math.pi


@functools.lru_cache(maxsize=16)
def _units(geometry: TileGeometry) -> Array:
    u = np.array([(ux, uy, 0.0) for ux, uy in ref.leg_units(geometry)])  # (3 legs, xyz)
    u.setflags(write=False)
    return u


def joints(theta: ArrayLike, geometry: TileGeometry = DEFAULT_GEOMETRY) -> Array:
    """Central joint positions J_i (mm, base frame) for leg angles ``theta`` (..., 3) rad.

    Returns an array (..., 3 legs, 3 xyz).
    """
    th = np.asarray(theta, dtype=float)
    a = geometry.half_leg
    u = _units(geometry)
    out = (geometry.base_radius + a * np.cos(th))[..., None] * u
    out[..., 2] = a * np.sin(th)
    return out


def forward(theta: ArrayLike, geometry: TileGeometry = DEFAULT_GEOMETRY) -> Array:
    """Forward kinematics: leg angles (..., 3) rad → canonical poses (..., 3)."""
    j = joints(theta, geometry)
    e1 = j[..., 1, :] - j[..., 0, :]
    e2 = j[..., 2, :] - j[..., 0, :]
    # component-wise cross product: np.cross costs more than the maths for one pose
    nx = e1[..., 1] * e2[..., 2] - e1[..., 2] * e2[..., 1]
    ny = e1[..., 2] * e2[..., 0] - e1[..., 0] * e2[..., 2]
    nz = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    norm = np.where(nz < 0, -norm, norm)
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    j0 = j[..., 0, :]
    out = np.empty((*nz.shape, 3))
    out[..., 2] = 2.0 * (nx * j0[..., 0] + ny * j0[..., 1] + nz * j0[..., 2])
    out[..., 1] = 2.0 * np.arccos(np.clip(nz, -1.0, 1.0))
    delta, tilt = np.arctan2(ny, nx), np.hypot(nx, ny)
    # a tilt above LEVEL_EPS whose φ rounds to 0 is level too: δ = 0, as forward gives it
    level = (tilt <= ref.LEVEL_EPS) | (out[..., 1] == 0.0)
    out[..., 0] = np.where(~level & (tilt > ref.LEVEL_EPS),
                           np.where(delta <= -_PI, _PI, delta),
                           np.where(level, 0.0, np.nan))  # NaN: legs unknown
    return out


def mirror_normal(pose: ArrayLike) -> Array:
    """Unit normal n (..., 3) of the mirror plane, i.e. the direction of O_B O_E."""
    p = np.asarray(pose, dtype=float)
    delta, phi = p[..., 0], p[..., 1]
    half = phi / 2.0
    return np.stack(
        [np.sin(half) * np.cos(delta), np.sin(half) * np.sin(delta), np.cos(half)], axis=-1
    )


def inverse(
    pose: ArrayLike, geometry: TileGeometry = DEFAULT_GEOMETRY
) -> tuple[Array, NDArray[np.bool_]]:
    """Inverse kinematics: poses (..., 3), any representation → ``(theta, ok)``.

    ``theta`` (..., 3) rad is NaN for legs with no real solution (where the reference
    returns None for the whole pose); ``ok`` (...) is True where every leg has a solution
    within ``geometry.theta_min ≤ θ ≤ geometry.theta_max`` (± the reference's
    ``LIMIT_TOL``). The branch is the one that gives θ ≤ π/2 for level poses.
    """
    p = np.asarray(pose, dtype=float)
    n = mirror_normal(p)
    d = p[..., 2] / 2.0
    a = geometry.half_leg
    u = _units(geometry)
    c = np.einsum("...k,ik->...i", n, u)  # n·u_i, (..., 3)
    nz = n[..., 2:3]
    amp = np.hypot(c, nz)
    psi = np.arctan2(c, nz)
    s = (d[..., None] - geometry.base_radius * c) / (a * amp)
    with np.errstate(invalid="ignore"):
        theta = np.arcsin(np.where(np.abs(s) <= 1.0 + 1e-9, np.clip(s, -1.0, 1.0), np.nan)) - psi
    tol = ref.LIMIT_TOL
    in_limits = (theta >= geometry.theta_min - tol) & (theta <= geometry.theta_max + tol)
    ok = np.all(np.isfinite(theta) & in_limits, axis=-1) & np.all(np.isfinite(p), axis=-1)
    return theta, ok


def reachable(pose: ArrayLike, geometry: TileGeometry = DEFAULT_GEOMETRY) -> NDArray[np.bool_]:
    """True where the pose (..., 3) has a leg solution within the leg limits."""
    return inverse(pose, geometry)[1]


def plate_rotation(pose: ArrayLike) -> Array:
    """Rotation matrices (..., 3, 3) from plate frame to base frame.

    Rotation by φ about the horizontal axis k = (−sin δ, cos δ, 0): no twist.
    """
    p = np.asarray(pose, dtype=float)
    delta, phi = p[..., 0], p[..., 1]
    kx, ky = -np.sin(delta), np.cos(delta)
    c, s = np.cos(phi), np.sin(phi)
    v = 1.0 - c
    rot = np.empty((*phi.shape, 3, 3))
    rot[..., 0, 0] = c + kx * kx * v
    rot[..., 0, 1] = kx * ky * v
    rot[..., 0, 2] = ky * s
    rot[..., 1, 0] = kx * ky * v
    rot[..., 1, 1] = c + ky * ky * v
    rot[..., 1, 2] = -kx * s
    rot[..., 2, 0] = -ky * s
    rot[..., 2, 1] = kx * s
    rot[..., 2, 2] = c
    return rot


def plate_centre(pose: ArrayLike) -> Array:
    """End-effector centre O_E (..., 3) in mm, base frame: r·n with n at polar angle φ/2."""
    p = np.asarray(pose, dtype=float)
    return p[..., 2:3] * mirror_normal(p)


_CORNER_SIGNS = np.array(ref.CORNER_SIGNS)


def corners(pose: ArrayLike, edge: float = 150.0, height: float = 0.0,
            offset: ArrayLike | None = None) -> Array:
    """Plate corners (..., 4, 3) in mm in the tile's base frame, moved by ``offset``
    (..., 2) mm if given; see :func:`tilenode.core.kinematics.corners`."""
    p = np.asarray(pose, dtype=float)
    delta, phi, r = p[..., 0], p[..., 1], p[..., 2]
    cd, sd = np.cos(delta), np.sin(delta)
    c, s = np.cos(phi), np.sin(phi)
    v = 1.0 - c
    half = edge / 2.0
    sh, ch = np.sin(phi / 2.0), np.cos(phi / 2.0)
    vecs = np.empty((*phi.shape, 3, 3))  # rows: plate x axis, plate y axis, centre
    vecs[..., 0, 0] = (c + sd * sd * v) * half
    vecs[..., 0, 1] = -sd * cd * v * half
    vecs[..., 0, 2] = -cd * s * half
    vecs[..., 1, 0] = vecs[..., 0, 1]
    vecs[..., 1, 1] = (c + cd * cd * v) * half
    vecs[..., 1, 2] = -sd * s * half
    vecs[..., 2, 0] = (r * sh + height * s) * cd
    vecs[..., 2, 1] = (r * sh + height * s) * sd
    vecs[..., 2, 2] = r * ch + height * c
    # corners = centre ± x axis ± y axis (broadcast: einsum was half the cost of α here)
    sx, sy = _CORNER_SIGNS[:, 0:1], _CORNER_SIGNS[:, 1:2]
    out = (sx * vecs[..., None, 0, :] + sy * vecs[..., None, 1, :]) + vecs[..., None, 2, :]
    if offset is not None:
        out[..., :2] += np.asarray(offset, dtype=float)[..., None, :]
    return out


_M1, _M2 = (np.array(col, dtype=np.intp) for col in zip(*ref.MATCHINGS, strict=True))
_CHUNK = 16384


def alpha(
    pose_a: ArrayLike,
    pose_b: ArrayLike,
    offset: ArrayLike,
    edge: float = 150.0,
    height: float = 0.0,
) -> Array:
    """α in mm between tiles at poses (..., 3) with base offsets (..., 2) mm (b minus a),
    all broadcast together; see :func:`tilenode.core.kinematics.alpha`."""
    pa = np.asarray(pose_a, dtype=float)
    pb = np.asarray(pose_b, dtype=float)
    off = np.asarray(offset, dtype=float)
    shape = np.broadcast_shapes(pa.shape[:-1], pb.shape[:-1], off.shape[:-1])
    pa = np.broadcast_to(pa, (*shape, 3)).reshape(-1, 3)
    pb = np.broadcast_to(pb, (*shape, 3)).reshape(-1, 3)
    off = np.broadcast_to(off, (*shape, 2)).reshape(-1, 2)
    out = np.empty(pa.shape[0])
    for lo in range(0, pa.shape[0], _CHUNK):
        sl = slice(lo, lo + _CHUNK)
        out[sl] = _alpha_of(corners(pa[sl], edge, height),
                            corners(pb[sl], edge, height, off[sl]), off[sl])
    return out.reshape(shape)


def alpha_of_corners(ca: ArrayLike, cb: ArrayLike, offset: ArrayLike) -> Array:
    """α in mm from plate corners (..., 4, 3) of a and of b (b's already moved by its base
    offset, as :func:`corners` with ``offset`` gives them) and the offsets (..., 2) mm,
    broadcast together: :func:`alpha` for corners computed once and shared by links."""
    ca = np.asarray(ca, dtype=float)
    cb = np.asarray(cb, dtype=float)
    off = np.asarray(offset, dtype=float)
    shape = np.broadcast_shapes(ca.shape[:-2], cb.shape[:-2], off.shape[:-1])
    ca = np.broadcast_to(ca, (*shape, 4, 3)).reshape(-1, 4, 3)
    cb = np.broadcast_to(cb, (*shape, 4, 3)).reshape(-1, 4, 3)
    off = np.broadcast_to(off, (*shape, 2)).reshape(-1, 2)
    out = np.empty(ca.shape[0])
    for lo in range(0, ca.shape[0], _CHUNK):
        sl = slice(lo, lo + _CHUNK)
        out[sl] = _alpha_of(ca[sl], cb[sl], off[sl])
    return out.reshape(shape)


def _alpha_of(ca: Array, cb: Array, off: Array) -> Array:
    """α (n,) of corners (n, 4, 3) against (n, 4, 3) at offsets (n, 2)."""
    res, done = _alpha_facing(ca, cb, off)
    if not done.all():
        rest = ~done
        res[rest] = _alpha_search(ca[rest], cb[rest])
    return res


def _alpha_search(ca: Array, cb: Array) -> Array:
    """α over every edge matching of corners (n, 4, 3) against (n, 4, 3)
    (:func:`tilenode.core.kinematics.alpha_corners`)."""
    diff = ca[:, :, None, :] - cb[:, None, :, :]
    dist = np.sqrt(np.einsum("nijk,nijk->nij", diff, diff)).reshape(-1, 16)
    d1 = dist[:, _M1]
    d2 = dist[:, _M2]
    best = np.argmin(d1 + d2, axis=-1)[:, None]
    return np.take_along_axis(np.maximum(d1, d2), best, axis=-1)[:, 0]


# The reference's facing plans for a link along +x, −x, +y, −y.
_PLANS = [ref.facing_plan(o) for o in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))]
_FRONT = np.array([p.front for p in _PLANS if p is not None])
_BACK = np.array([p.back for p in _PLANS if p is not None])
_STRAIGHT_FIRST = np.array([p.straight_first for p in _PLANS if p is not None])
_ALL_STRAIGHT_FIRST = bool(_STRAIGHT_FIRST.all())  # then a tie is simply s1 <= s2


def _alpha_facing(ca: Array, cb: Array, off: Array) -> tuple[Array, NDArray[np.bool_]]:
    """α where the facing edges provably give it (see :func:`tilenode.core.kinematics.
    alpha_facing`), and which elements that was; the rest need the full search.

    Links along a grid axis only: every other edge matching pairs at least one corner
    that does not face the other tile, and on the link axis such a pair is at least
    ``lo_back`` apart and any pair ``lo_any``; a facing matching shorter than their sum
    is the shortest of all.
    """
    n = ca.shape[0]
    dx, dy = off[:, 0], off[:, 1]
    along_x, along_y = (dy == 0) & (dx != 0), (dx == 0) & (dy != 0)
    case = np.where(along_x, np.where(dx > 0, 0, 1), np.where(dy > 0, 2, 3))
    sign = np.where(along_x, np.sign(dx), np.sign(dy))[:, None]
    front, back = _FRONT[case], _BACK[case]
    proj_a = np.where(along_x[:, None], ca[..., 0], ca[..., 1]) * sign
    proj_b = np.where(along_x[:, None], cb[..., 0], cb[..., 1]) * sign
    near_a, near_b = proj_a.max(axis=1), proj_b.min(axis=1)
    back_a = np.take_along_axis(proj_a, back, axis=1).max(axis=1)
    back_b = np.take_along_axis(proj_b, front, axis=1).min(axis=1)
    lo_any = np.maximum(near_b - near_a, 0.0)
    lo_back = np.minimum(back_b - near_a, near_b - back_a)
    rows = np.arange(n)
    pa0, pa1 = ca[rows, front[:, 0]], ca[rows, front[:, 1]]
    qb0, qb1 = cb[rows, back[:, 0]], cb[rows, back[:, 1]]
    diff = np.stack([pa0 - qb0, pa1 - qb1, pa0 - qb1, pa1 - qb0], axis=1)
    d = np.sqrt(np.einsum("nij,nij->ni", diff, diff))
    s1, s2 = d[:, 0] + d[:, 1], d[:, 2] + d[:, 3]
    straight = s1 <= s2 if _ALL_STRAIGHT_FIRST else (s1 < s2) | (
        (s1 == s2) & _STRAIGHT_FIRST[case])
    res = np.where(straight, np.maximum(d[:, 0], d[:, 1]), np.maximum(d[:, 2], d[:, 3]))
    done = (along_x | along_y) & (np.minimum(s1, s2) < lo_back + lo_any)
    return res, done


def increase_factor(spacing: ArrayLike, edge: float = 150.0) -> Array:
    """The paper's traversable-distance increase factor (2D + w) / (3w) for 3 tiles."""
    return (2.0 * np.asarray(spacing, dtype=float) + edge) / (3.0 * edge)
