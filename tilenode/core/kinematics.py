"""Kinematics of one tile and the α distance between two tiles, one pose at a time.

This module is the reference implementation: the agents' per-tick path uses it on plain
floats, and :mod:`tilenode.analysis.kinematics` is the same maths vectorised for batch
analysis (same function names; ``tests/test_kinematics.py`` checks that the two agree to
1e-9). Plain ``math`` because numpy's per-call overhead is ten times the arithmetic for a
single pose, and every tile evaluates these a hundred times a second.

Pose convention
---------------
A pose is ``(δ, φ, r)`` in (rad, rad, mm):

* ``φ ≥ 0`` is the tilt of the END-EFFECTOR PLATE from horizontal;
* ``δ ∈ (−π, π]`` is the azimuth the plate slopes down towards (its upward normal is
  ``(sin φ cos δ, sin φ sin δ, cos φ)``); ``δ = 0`` when ``φ = 0``;
* ``r = |O_B O_E|`` is the distance from the base centre to the plate centre.

That is the *canonical* form, and every public function that returns a pose (here, in
:mod:`tilenode.analysis.kinematics`, the patterns and the blends) returns it. Inputs may
be any representation: a signed tilt ``(δ, −φ, r)`` is the pose ``(δ + π, φ, r)``, and
δ may lie outside (−π, π]; :func:`canonical` converts. Along a pattern that swings the
plate through level, canonical δ jumps by π while the plate moves smoothly: to plot or
compare tilts use :func:`tilt_vector` ``(φ cos δ, φ sin δ)``, which is continuous and the
same for every representation of a pose (as are IK, the plate corners and α).

The mechanism is mirror-symmetric about the plane through the three central joints, so
O_E is the mirror image of O_B in that plane and O_B O_E is at polar angle ``φ/2`` (not
φ). Reading φ as the polar angle of O_B O_E (a literal reading of the paper's eq. 2)
makes the paper's own operating points unreachable (φ_max = π/9 at r0 = 70 mm would need
θ > 7π/18); with φ as plate tilt they are all reachable. The plate frame is the base
frame carried by the mirror: rotated by φ about the horizontal axis perpendicular to δ,
with no twist about its normal.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

from tilenode.core.compiled import kernels
from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry

TWO_PI = 2.0 * math.pi
#: Slack (rad) on the leg limits in :func:`inverse`: poses computed by :func:`forward` at
#: the limits come back up to ~1e-8 rad outside them near the flat pose (r → 0).
LIMIT_TOL = 1e-7
#: |n_xy| (sin φ/2) below which :func:`forward` calls the plate level (δ = 0).
LEVEL_EPS = 1e-9


#: A tile pose ``(δ, φ, r)`` in (rad, rad, mm), as a plain tuple (see "Pose convention").
#: Not a named tuple: on the tick path a tuple subclass costs 0.3 µs to build and 0.5 µs
#: more to turn into an array, several times a tick (7 µs of a 75 µs control step).
Pose = tuple[float, float, float]
#: The three leg angles ``(θ₁, θ₂, θ₃)`` in rad, as a plain tuple.
Legs = tuple[float, float, float]
#: Leg angles (or speeds) not measured, and the legs at rest: the two constant ``Legs``.
NAN3: Legs = (math.nan, math.nan, math.nan)
ZERO3: Legs = (0.0, 0.0, 0.0)
Vec = tuple[float, float, float]
#: Anything with three numbers: a tuple, a list, a numpy row.
Triple = Sequence[float]


def floats3(v: Any) -> tuple[float, float, float]:
    """Three numbers (a pose or leg angles) as plain floats: arithmetic on numpy scalars is
    several times slower, and these feed every per-tick formula."""
    p = v.tolist() if hasattr(v, "tolist") else v
    return (float(p[0]), float(p[1]), float(p[2]))


def wrap_angle(a: float) -> float:
    """An angle (rad) in (−π, π]; NaN for a non-finite one."""
    if -math.pi < a <= math.pi:
        return a
    if not math.isfinite(a):
        return math.nan
    a = math.remainder(a, TWO_PI)
    return math.pi if a <= -math.pi else a


def canonical(pose: Triple) -> Pose:
    """The canonical form of a pose in any representation: φ ≥ 0, δ ∈ (−π, π], δ = 0 at
    φ = 0. A signed tilt ``(δ, −φ, r)`` becomes ``(δ + π, φ, r)``; a canonical pose comes
    back as the same numbers."""
    delta, phi, r = pose
    if phi < 0.0:
        phi = -phi
        delta = delta + math.pi if delta <= 0.0 else delta - math.pi
    elif phi == 0.0:
        return (0.0, 0.0, float(r))
    return (wrap_angle(float(delta)), float(phi), float(r))


def tilt_vector(pose: Triple) -> tuple[float, float]:
    """``(φ cos δ, φ sin δ)`` (rad): the tilt as one vector, continuous through level and
    equal for every representation of a pose: the quantity to plot, compare and blend."""
    delta, phi = pose[0], pose[1]
    return (phi * math.cos(delta), phi * math.sin(delta))


def from_tilt_vector(tx: float, ty: float, r: float) -> Pose:
    """The canonical pose with tilt vector (tx, ty) (rad) and height r (mm)."""
    phi = math.hypot(tx, ty)
    if not phi > 0.0:
        return (0.0 if phi == 0.0 else math.nan, phi, r)
    delta = math.atan2(ty, tx)
    return (math.pi if delta <= -math.pi else delta, phi, r)


def leg_units(geometry: TileGeometry) -> tuple[tuple[float, float], ...]:
    """(cos Φ_i, sin Φ_i) of the three leg azimuths."""
    return geometry.leg_units


def forward(theta: Triple, geometry: TileGeometry = DEFAULT_GEOMETRY) -> Pose:
    """Forward kinematics: leg angles (rad) → canonical pose; NaN if a leg is unknown."""
    t0, t1, t2 = theta
    if not (math.isfinite(t0) and math.isfinite(t1) and math.isfinite(t2)):
        return (math.nan, math.nan, math.nan)
    a, rad = geometry.half_leg, geometry.base_radius
    (u0x, u0y), (u1x, u1y), (u2x, u2y) = geometry.leg_units
    # unrolled over the legs: the same arithmetic as one loop, without its frames
    ρ = rad + a * math.cos(t0)
    x0, y0, z0 = ρ * u0x, ρ * u0y, a * math.sin(t0)
    ρ = rad + a * math.cos(t1)
    x1, y1, z1 = ρ * u1x, ρ * u1y, a * math.sin(t1)
    ρ = rad + a * math.cos(t2)
    x2, y2, z2 = ρ * u2x, ρ * u2y, a * math.sin(t2)
    ex, ey, ez = x1 - x0, y1 - y0, z1 - z0
    fx, fy, fz = x2 - x0, y2 - y0, z2 - z0
    nx = ey * fz - ez * fy
    ny = ez * fx - ex * fz
    nz = ex * fy - ey * fx
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    if nz < 0:
        norm = -norm
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    r = 2.0 * (nx * x0 + ny * y0 + nz * z0)
    # max(−1, min(1, nz)) as conditionals (the same value, NaN included): builtins cost more
    c = nz if nz < 1.0 else 1.0
    phi = 2.0 * math.acos(c if c > -1.0 else -1.0)
    # φ can round to 0 with a tilt still above LEVEL_EPS: level, so δ = 0 (canonical)
    if phi > 0.0 and math.sqrt(nx * nx + ny * ny) > LEVEL_EPS:
        delta = math.atan2(ny, nx)
        if delta <= -math.pi:
            delta = math.pi
    else:
        delta = 0.0
    return (delta, phi, r)


def inverse(pose: Triple, geometry: TileGeometry = DEFAULT_GEOMETRY,
            ) -> tuple[Legs | None, bool]:
    """Inverse kinematics: pose (any representation) → (leg angles, reachable).

    The leg angles are None when a leg has no real solution (or the pose is not finite);
    ``reachable`` is True when every leg is within ``theta_min..theta_max`` (±
    :data:`LIMIT_TOL`). The branch is the one that gives θ ≤ π/2 for level poses.
    """
    delta, phi, r = pose
    if not (math.isfinite(delta) and math.isfinite(phi) and math.isfinite(r)):
        return None, False
    half = phi / 2.0
    sh = math.sin(half)
    nx, ny, nz = sh * math.cos(delta), sh * math.sin(delta), math.cos(half)
    d, a, rad = r / 2.0, geometry.half_leg, geometry.base_radius
    asin, atan2, sqrt = math.asin, math.atan2, math.sqrt
    # unrolled over the legs: the same arithmetic as one loop, without its frames
    (u0x, u0y), (u1x, u1y), (u2x, u2y) = geometry.leg_units
    c = nx * u0x + ny * u0y
    s = (d - rad * c) / (a * sqrt(c * c + nz * nz))
    if s > 1.0 + 1e-9 or s < -1.0 - 1e-9:
        return None, False
    t0 = asin(-1.0 if s < -1.0 else 1.0 if s > 1.0 else s) - atan2(c, nz)
    c = nx * u1x + ny * u1y
    s = (d - rad * c) / (a * sqrt(c * c + nz * nz))
    if s > 1.0 + 1e-9 or s < -1.0 - 1e-9:
        return None, False
    t1 = asin(-1.0 if s < -1.0 else 1.0 if s > 1.0 else s) - atan2(c, nz)
    c = nx * u2x + ny * u2y
    s = (d - rad * c) / (a * sqrt(c * c + nz * nz))
    if s > 1.0 + 1e-9 or s < -1.0 - 1e-9:
        return None, False
    t2 = asin(-1.0 if s < -1.0 else 1.0 if s > 1.0 else s) - atan2(c, nz)
    lo, hi = geometry.theta_min - LIMIT_TOL, geometry.theta_max + LIMIT_TOL
    return (t0, t1, t2), lo <= t0 <= hi and lo <= t1 <= hi and lo <= t2 <= hi


def reachable(pose: Triple, geometry: TileGeometry = DEFAULT_GEOMETRY) -> bool:
    """True when the pose has a leg solution within the leg limits."""
    return inverse(pose, geometry)[1]


#: Corner order in the plate frame: (sx, sy) = (−,−), (+,−), (−,+), (+,+). Index bit 0 is
#: sx, bit 1 is sy.
CORNER_SIGNS = ((-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0))
#: Edges as corner pairs: south (y−), east (x+), north (y+), west (x−).
EDGES = ((0, 1), (1, 3), (2, 3), (0, 2))


def corners(pose: Triple, edge: float = 150.0, height: float = 0.0,
            offset: tuple[float, float] = (0.0, 0.0)) -> list[Vec]:
    """Plate corners (mm, base frame): (±edge/2, ±edge/2, height) in the plate frame, in
    :data:`CORNER_SIGNS` order; with ``offset`` (dx, dy) in mm, moved by it as
    :func:`shifted` does (same arithmetic)."""
    delta, phi, r = pose
    cd, sd, c, s = math.cos(delta), math.sin(delta), math.cos(phi), math.sin(phi)
    v, h = 1.0 - c, edge / 2.0
    sh, ch = math.sin(phi / 2.0), math.cos(phi / 2.0)
    # plate x axis, plate y axis (columns of the rotation about k = (−sin δ, cos δ, 0)),
    # each times edge/2, and the centre raised by the plate height along the normal; the
    # rotation is symmetric, so the x axis's y equals the y axis's x (the same product)
    ax, ay, az = (c + sd * sd * v) * h, -sd * cd * v * h, -cd * s * h
    by, bz = (c + cd * cd * v) * h, -sd * s * h
    q = r * sh + height * s
    cx, cy, cz = q * cd, q * sd, r * ch + height * c
    ox, oy = offset
    # x ± a ± b + o evaluates left to right: the partial sums x ± a are shared by two
    # corners each, and x ± a ± b equals x + (±1)·a + (±1)·b exactly
    mx, px, my, py, mz, pz = cx - ax, cx + ax, cy - ay, cy + ay, cz - az, cz + az
    return [(mx - ay + ox, my - by + oy, mz - bz),
            (px - ay + ox, py - by + oy, pz - bz),
            (mx + ay + ox, my + by + oy, mz + bz),
            (px + ay + ox, py + by + oy, pz + bz)]


def shifted(pts: list[Vec], offset: tuple[float, float]) -> list[Vec]:
    """Corners moved by a base offset (dx, dy) in mm."""
    ox, oy = offset
    return [(x + ox, y + oy, z) for x, y, z in pts]


def alpha(pose_a: Triple, pose_b: Triple, offset: tuple[float, float], edge: float = 150.0,
          height: float = 0.0) -> float:
    """α in mm: the longest side of the material strip between two tiles.

    ``offset`` is the base of b minus the base of a as (dx, dy) in mm (any direction in the
    plane). Of all pairings of an edge of a with an edge of b, the facing edges are the
    pair whose corner-to-corner matching is shortest (smallest sum of the two matched
    corner distances); α is the larger of those two distances. Two level tiles at equal
    height give α = D − edge. Constraint for the material: L ≥ α.
    """
    return alpha_facing(corners(pose_a, edge, height), corners(pose_b, edge, height, offset),
                        facing_plan(offset))


def _dist(p: Vec, q: Vec) -> float:
    """Distance (mm) of two points: √(dx² + dy² + dz²), summed left to right (not
    ``math.dist``, whose compensated sum the compiled kernels would have to copy to give
    the same bits)."""
    dx, dy, dz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def _flat_matchings() -> tuple[tuple[int, int], ...]:
    out = []
    for a0, a1 in EDGES:
        for e0, e1 in EDGES:
            for b0, b1 in ((e0, e1), (e1, e0)):
                out.append((a0 * 4 + b0, a1 * 4 + b1))
    return tuple(out)


#: Every edge matching, in search order, as (i, j) into the 4 × 4 corner distances of
#: plate a against plate b (row-major): corner i // 4 of a with i % 4 of b, same for j.
MATCHINGS = _flat_matchings()


def alpha_corners(ca: list[Vec], cb: list[Vec]) -> float:
    """α (mm) from two plates' corners in one frame, over every edge matching (the first
    shortest in :data:`MATCHINGS` order wins a tie)."""
    dist = _dist
    d = [dist(p, q) for p in ca for q in cb]
    best_sum, bi, bj = math.inf, 0, 0
    for i, j in MATCHINGS:
        s = d[i] + d[j]
        if s < best_sum:
            best_sum, bi, bj = s, i, j
    return max(d[bi], d[bj])


class FacingPlan(NamedTuple):
    """Which corners of two tiles linked along a grid axis face each other (indices into
    :data:`CORNER_SIGNS` order). See :func:`facing_plan`."""

    axis: int  #: 0 for a link along x, 1 along y
    sign: float  #: +1 when b lies towards +axis
    front: tuple[int, int]  #: a's corners facing b
    back: tuple[int, int]  #: a's other corners
    straight_first: bool  #: front[0]–back[0] comes before front[0]–back[1] in MATCHINGS


def facing_plan(offset: tuple[float, float]) -> FacingPlan | None:
    """For a base offset (mm) along a grid axis, which corners face each other; else None.

    b's corners facing a are a's back ones (the plates are the same square).
    """
    dx, dy = offset
    if dy == 0.0 and dx != 0.0:
        axis, sign = 0, (1.0 if dx > 0 else -1.0)
    elif dx == 0.0 and dy != 0.0:
        axis, sign = 1, (1.0 if dy > 0 else -1.0)
    else:
        return None
    bit = 1 << axis
    front = [i for i in range(4) if bool(i & bit) == (sign > 0)]
    back = [i for i in range(4) if i not in front]
    (a0, a1), (b0, b1) = front, back
    order = [tuple(sorted(m)) for m in MATCHINGS]
    straight = order.index(tuple(sorted((a0 * 4 + b0, a1 * 4 + b1))))
    crossed = order.index(tuple(sorted((a0 * 4 + b1, a1 * 4 + b0))))
    return FacingPlan(axis, sign, (a0, a1), (b0, b1), straight < crossed)


def alpha_facing(ca: list[Vec], cb: list[Vec], plan: FacingPlan | None) -> float:
    """:func:`alpha_corners`, exactly, by the facing edges when they provably win.

    Every other edge pairing matches at least one corner that does not face the other
    tile; projected on the link axis, such a pair is at least ``lo_back`` apart and any
    pair at least ``lo_any``. When the best facing matching is shorter than
    ``lo_back + lo_any`` it is the shortest of all, so its α is the answer; otherwise
    (close or steeply tilted tiles) the full search decides. Half the time of the full
    search, which every tile runs a dozen times a tick.
    """
    if plan is None:
        return alpha_corners(ca, cb)
    axis, sign, (a0, a1), (an0, an1), straight_first = plan
    # b's facing corners are a's back ones, b's back corners a's facing ones
    pa0, pa1, qb0, qb1 = ca[a0], ca[a1], cb[an0], cb[an1]
    dist = _dist
    d00, d11, d01, d10 = dist(pa0, qb0), dist(pa1, qb1), dist(pa0, qb1), dist(pa1, qb0)
    s1, s2 = d00 + d11, d01 + d10
    # conditional expressions, not min/max: a dozen builtin calls cost more than the rest
    x, y = sign * pa0[axis], sign * pa1[axis]
    front_a = x if x > y else y
    x, y = sign * ca[an0][axis], sign * ca[an1][axis]
    back_a = x if x > y else y
    x, y = sign * qb0[axis], sign * qb1[axis]
    front_b = x if x < y else y
    x, y = sign * cb[a0][axis], sign * cb[a1][axis]
    back_b = x if x < y else y
    near_a = front_a if front_a > back_a else back_a
    near_b = front_b if front_b < back_b else back_b
    lo_any = near_b - near_a if near_b > near_a else 0.0
    x, y = back_b - near_a, near_b - back_a
    lo_back = x if x < y else y
    if (s1 if s1 < s2 else s2) < lo_back + lo_any:
        if s1 < s2 or (s1 == s2 and straight_first):
            return d00 if d00 >= d11 else d11
        return d01 if d01 >= d10 else d10
    return alpha_corners(ca, cb)


#: The Python definitions of the functions :mod:`tilenode.core._kernels` compiles, by name
#: (kept when the compiled ones replace them: the tests hold the two to the same bits)
PYTHON = {"corners": corners, "alpha_corners": alpha_corners, "alpha_facing": alpha_facing,
          "forward": forward, "inverse": inverse}


# the compiled twins of PYTHON when they were built (the same results to the bit)
_kernels = kernels("tilenode.core._kernels")
if _kernels is not None:
    _kernels._load(MATCHINGS, LIMIT_TOL, LEVEL_EPS)
    globals().update({name: getattr(_kernels, name) for name in PYTHON})
#: True when the per-tick functions of this module are the compiled ones
COMPILED = _kernels is not None
