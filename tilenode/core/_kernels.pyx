# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""Compiled twins of the per-tick functions of :mod:`tilenode.core.kinematics`.

:func:`corners`, :func:`alpha_facing`, :func:`alpha_corners`, :func:`forward` and
:func:`inverse` are the same arithmetic as their Python originals, in the same order, on
C doubles and the C library's ``sin``, ``cos``, ``sqrt``, ``asin``, ``acos`` and
``atan2`` (the functions Python's ``math`` calls), built without fused multiply-adds:
the results are the same to the bit (``tests/test_kernels.py``), so a tile computes the
same motion whether this module was built or not. :mod:`tilenode.core.kinematics` takes
them when this module imports; ``_kernels.pxd`` shares the corners and α in C with the
node's kernels (``tilenode/node/_node_kernels.pyx``). Angles in rad, lengths in mm.
"""

from libc.math cimport acos, asin, atan2, cos, isfinite, isinf, sin, sqrt

from tilenode.core.geometry import DEFAULT_GEOMETRY

cdef double NAN = float("nan")
cdef double PI = 3.141592653589793

# kinematics' own constants and tables, given by _load (NaN and zeros until then)
cdef double LIMIT_TOL = NAN
cdef double LEVEL_EPS = NAN
# every edge matching of two plates, as (i, j) into the 4 × 4 corner distances
# (kinematics.MATCHINGS, in its order)
cdef int MATCH_I[32]
cdef int MATCH_J[32]


def _load(matchings, double limit_tol, double level_eps):
    """Take kinematics.MATCHINGS, LIMIT_TOL and LEVEL_EPS (called once, by kinematics: the
    values are written in one place)."""
    global LIMIT_TOL, LEVEL_EPS
    cdef int k = 0
    if len(matchings) != 32:
        raise ValueError(f"{len(matchings)} matchings, expected 32")
    for i, j in matchings:
        MATCH_I[k] = i
        MATCH_J[k] = j
        k += 1
    LIMIT_TOL, LEVEL_EPS = limit_tol, level_eps


cdef inline double _dist(double ax, double ay, double az, double bx, double by, double bz) noexcept:
    cdef double dx = ax - bx, dy = ay - by, dz = az - bz
    return sqrt(dx * dx + dy * dy + dz * dz)


cdef int _corners(double delta, double phi, double r, double edge, double height,
                  double ox, double oy, double* out) except -1:
    """corners() into out[12] (x, y, z of each corner in CORNER_SIGNS order; see the
    .pxd)."""
    if isinf(delta) or isinf(phi):
        raise ValueError("math domain error")  # as math.cos and math.sin
    cdef double cd = cos(delta), sd = sin(delta), c = cos(phi), s = sin(phi)
    cdef double v = 1.0 - c, h = edge / 2.0
    cdef double sh = sin(phi / 2.0), ch = cos(phi / 2.0)
    cdef double ax = (c + sd * sd * v) * h, ay = -sd * cd * v * h
    cdef double az = -cd * s * h
    cdef double by = (c + cd * cd * v) * h, bz = -sd * s * h
    cdef double q = r * sh + height * s
    cdef double cx = q * cd, cy = q * sd, cz = r * ch + height * c
    cdef double mx = cx - ax, px = cx + ax, my = cy - ay, py = cy + ay
    cdef double mz = cz - az, pz = cz + az
    out[0], out[1], out[2] = mx - ay + ox, my - by + oy, mz - bz
    out[3], out[4], out[5] = px - ay + ox, py - by + oy, pz - bz
    out[6], out[7], out[8] = mx + ay + ox, my + by + oy, mz + bz
    out[9], out[10], out[11] = px + ay + ox, py + by + oy, pz + bz
    return 0


def corners(pose, double edge=150.0, double height=0.0, offset=(0.0, 0.0)):
    """kinematics.corners: the four plate corners (mm, base frame) of ``pose``."""
    cdef double delta, phi, r, ox, oy
    cdef double c[12]
    delta, phi, r = pose
    ox, oy = offset
    _corners(delta, phi, r, edge, height, ox, oy, c)
    return [(c[0], c[1], c[2]), (c[3], c[4], c[5]), (c[6], c[7], c[8]), (c[9], c[10], c[11])]


cdef int _unpack4(list pts, double[12] out) except -1:
    cdef int k
    cdef double x, y, z
    if len(pts) != 4:
        raise ValueError(f"{len(pts)} corners, expected 4")
    for k in range(4):
        x, y, z = pts[k]
        out[3 * k] = x
        out[3 * k + 1] = y
        out[3 * k + 2] = z
    return 0


cdef double _alpha_corners(double* a, double* b) noexcept:
    cdef double d[16]
    cdef int i, j, k, bi = 0, bj = 0
    cdef double s, best = float("inf")
    for i in range(4):
        for j in range(4):
            d[4 * i + j] = _dist(a[3 * i], a[3 * i + 1], a[3 * i + 2],
                                 b[3 * j], b[3 * j + 1], b[3 * j + 2])
    for k in range(32):
        i, j = MATCH_I[k], MATCH_J[k]
        s = d[i] + d[j]
        if s < best:
            best, bi, bj = s, i, j
    return d[bi] if d[bi] >= d[bj] else d[bj]


def alpha_corners(list ca, list cb):
    """kinematics.alpha_corners: α (mm) over every edge matching."""
    cdef double a[12]
    cdef double b[12]
    _unpack4(ca, a)
    _unpack4(cb, b)
    return _alpha_corners(a, b)


cdef int _plan(object plan, Plan* out) except -1:
    if plan is None:
        out.facing = False
        return 0
    out.facing = True
    out.axis, out.sign, (out.a0, out.a1), (out.an0, out.an1), out.straight_first = plan
    return 0


cdef double _facing(double* a, double* b, Plan* p) noexcept:
    if not p.facing:
        return _alpha_corners(a, b)
    cdef int axis = p.axis
    cdef double sign = p.sign
    # b's facing corners are a's back ones, b's back corners a's facing ones
    cdef double* pa0 = &a[3 * p.a0]
    cdef double* pa1 = &a[3 * p.a1]
    cdef double* qb0 = &b[3 * p.an0]
    cdef double* qb1 = &b[3 * p.an1]
    cdef double d00 = _dist(pa0[0], pa0[1], pa0[2], qb0[0], qb0[1], qb0[2])
    cdef double d11 = _dist(pa1[0], pa1[1], pa1[2], qb1[0], qb1[1], qb1[2])
    cdef double d01 = _dist(pa0[0], pa0[1], pa0[2], qb1[0], qb1[1], qb1[2])
    cdef double d10 = _dist(pa1[0], pa1[1], pa1[2], qb0[0], qb0[1], qb0[2])
    cdef double s1 = d00 + d11, s2 = d01 + d10
    cdef double x, y, front_a, back_a, front_b, back_b, near_a, near_b, lo_any, lo_back
    x, y = sign * pa0[axis], sign * pa1[axis]
    front_a = x if x > y else y
    x, y = sign * a[3 * p.an0 + axis], sign * a[3 * p.an1 + axis]
    back_a = x if x > y else y
    x, y = sign * qb0[axis], sign * qb1[axis]
    front_b = x if x < y else y
    x, y = sign * b[3 * p.a0 + axis], sign * b[3 * p.a1 + axis]
    back_b = x if x < y else y
    near_a = front_a if front_a > back_a else back_a
    near_b = front_b if front_b < back_b else back_b
    lo_any = near_b - near_a if near_b > near_a else 0.0
    x, y = back_b - near_a, near_b - back_a
    lo_back = x if x < y else y
    if (s1 if s1 < s2 else s2) < lo_back + lo_any:
        if s1 < s2 or (s1 == s2 and p.straight_first):
            return d00 if d00 >= d11 else d11
        return d01 if d01 >= d10 else d10
    return _alpha_corners(a, b)


def alpha_facing(list ca, list cb, plan):
    """kinematics.alpha_facing: α (mm) by the facing edges when they provably win."""
    cdef double a[12]
    cdef double b[12]
    cdef Plan p
    _unpack4(ca, a)
    _unpack4(cb, b)
    _plan(plan, &p)
    return _facing(a, b, &p)


def forward(theta, geometry=DEFAULT_GEOMETRY):
    """kinematics.forward: leg angles (rad) → canonical pose; NaN if a leg is unknown."""
    cdef double t0, t1, t2
    t0, t1, t2 = theta
    if not (isfinite(t0) and isfinite(t1) and isfinite(t2)):
        return (NAN, NAN, NAN)
    cdef double a = geometry.half_leg, rad = geometry.base_radius
    cdef double u0x, u0y, u1x, u1y, u2x, u2y
    (u0x, u0y), (u1x, u1y), (u2x, u2y) = geometry.leg_units
    cdef double rho = rad + a * cos(t0)
    cdef double x0 = rho * u0x, y0 = rho * u0y, z0 = a * sin(t0)
    rho = rad + a * cos(t1)
    cdef double x1 = rho * u1x, y1 = rho * u1y, z1 = a * sin(t1)
    rho = rad + a * cos(t2)
    cdef double x2 = rho * u2x, y2 = rho * u2y, z2 = a * sin(t2)
    cdef double ex = x1 - x0, ey = y1 - y0, ez = z1 - z0
    cdef double fx = x2 - x0, fy = y2 - y0, fz = z2 - z0
    cdef double nx = ey * fz - ez * fy
    cdef double ny = ez * fx - ex * fz
    cdef double nz = ex * fy - ey * fx
    cdef double norm = sqrt(nx * nx + ny * ny + nz * nz)
    if nz < 0:
        norm = -norm
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    cdef double r = 2.0 * (nx * x0 + ny * y0 + nz * z0)
    cdef double c = nz if nz < 1.0 else 1.0
    cdef double phi = 2.0 * acos(c if c > -1.0 else -1.0)
    cdef double delta
    if phi > 0.0 and sqrt(nx * nx + ny * ny) > LEVEL_EPS:
        delta = atan2(ny, nx)
        if delta <= -PI:
            delta = PI
    else:
        delta = 0.0
    return (delta, phi, r)


cdef inline double _leg(double nx, double ny, double nz, double ux, double uy, double d,
                        double a, double rad, bint* ok):
    cdef double c = nx * ux + ny * uy
    cdef double s = (d - rad * c) / (a * sqrt(c * c + nz * nz))
    if s > 1.0 + 1e-9 or s < -1.0 - 1e-9:
        ok[0] = False
        return 0.0
    return asin(-1.0 if s < -1.0 else 1.0 if s > 1.0 else s) - atan2(c, nz)


def inverse(pose, geometry=DEFAULT_GEOMETRY):
    """kinematics.inverse: pose → (leg angles or None, reachable)."""
    cdef double delta, phi, r
    delta, phi, r = pose
    if not (isfinite(delta) and isfinite(phi) and isfinite(r)):
        return None, False
    cdef double half = phi / 2.0
    cdef double sh = sin(half)
    cdef double nx = sh * cos(delta), ny = sh * sin(delta), nz = cos(half)
    cdef double d = r / 2.0, a = geometry.half_leg, rad = geometry.base_radius
    cdef double u0x, u0y, u1x, u1y, u2x, u2y
    (u0x, u0y), (u1x, u1y), (u2x, u2y) = geometry.leg_units
    cdef bint ok = True
    cdef double t0 = _leg(nx, ny, nz, u0x, u0y, d, a, rad, &ok)
    if not ok:
        return None, False
    cdef double t1 = _leg(nx, ny, nz, u1x, u1y, d, a, rad, &ok)
    if not ok:
        return None, False
    cdef double t2 = _leg(nx, ny, nz, u2x, u2y, d, a, rad, &ok)
    if not ok:
        return None, False
    cdef double lo = geometry.theta_min - LIMIT_TOL, hi = geometry.theta_max + LIMIT_TOL
    return (t0, t1, t2), lo <= t0 <= hi and lo <= t1 <= hi and lo <= t2 <= hi
