# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""Compiled twins of the per-tick functions of :mod:`tilenode.core.kinematics`.

Each function here is the same arithmetic as its namesake there, in the same order, on C
doubles and the C library's ``sin``, ``cos``, ``sqrt``, ``asin``, ``acos`` and ``atan2``
(the functions Python's ``math`` calls): the results are the same to the bit
(``tests/test_kernels.py``), so a tile computes the same motion whether this module was
built or not. :mod:`tilenode.core.kinematics` takes these when the module imports.
Units as there: angles in rad, lengths in mm.
"""

cimport cython
from libc.math cimport acos, asin, atan2, copysign, cos, fabs, isfinite, isinf, sin, sqrt

from tilenode.core.geometry import DEFAULT_GEOMETRY

cdef double NAN = float("nan")
cdef double LIMIT_TOL = 1e-7
cdef double LEVEL_EPS = 1e-9
cdef double PI = 3.141592653589793


# every edge matching of two plates, as (i, j) into the 4 × 4 corner distances
# (kinematics.MATCHINGS, in its order)
cdef int MATCH_I[32]
cdef int MATCH_J[32]


def _load_matchings(matchings):
    """Fill the C table of edge matchings from kinematics.MATCHINGS (called once)."""
    cdef int k = 0
    if len(matchings) != 32:
        raise ValueError(f"{len(matchings)} matchings, expected 32")
    for i, j in matchings:
        MATCH_I[k] = i
        MATCH_J[k] = j
        k += 1


cdef inline double _dist(double ax, double ay, double az, double bx, double by, double bz):
    cdef double dx = ax - bx, dy = ay - by, dz = az - bz
    return sqrt(dx * dx + dy * dy + dz * dz)


cdef int _corners(double delta, double phi, double r, double edge, double height,
                  double ox, double oy, double* out) except -1:
    """corners() into out[12] (x, y, z of each corner in CORNER_SIGNS order)."""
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


cdef double _alpha_corners(double* a, double* b):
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


cdef struct Plan:
    bint facing  # False: no facing plan (the link is not along a grid axis)
    int axis, a0, a1, an0, an1
    double sign
    bint straight_first


cdef int _plan(object plan, Plan* out) except -1:
    if plan is None:
        out.facing = False
        return 0
    out.facing = True
    out.axis, out.sign, (out.a0, out.a1), (out.an0, out.an1), out.straight_first = plan
    return 0


cdef double _facing(double* a, double* b, Plan* p):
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
    if sqrt(nx * nx + ny * ny) > LEVEL_EPS:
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


# ----- the guard's link scan ------------------------------------------------------------

cdef enum:
    MAX_LINKS = 8  # links a tile checks, at most
    MAX_OTHERS = 3  # poses of a neighbour besides its next one: commanded, measured, ahead


@cython.auto_pickle(False)
cdef class LinkScan:
    """tilenode.node.linkscan.PyLinkScan, compiled: the same arguments, methods and bits."""

    cdef public list dirs
    cdef public list lims
    cdef dict _index  # direction → slot of its static data
    cdef int _n_static
    cdef Plan _plans[MAX_LINKS]
    cdef double _ox[MAX_LINKS]
    cdef double _oy[MAX_LINKS]
    cdef double _lim[MAX_LINKS]
    cdef double _edge, _height, _lever, _ticks
    cdef object _extrapolate
    # this tick, per link k: its static slot, the corners of the neighbour's next pose,
    # the other poses, whether their corners are known yet and the corners, the spread
    cdef int _n
    cdef int _slot[MAX_LINKS]
    cdef double _cnext[MAX_LINKS][12]
    cdef int _n_others[MAX_LINKS]
    cdef double _other[MAX_LINKS][MAX_OTHERS][3]
    cdef bint _known[MAX_LINKS][MAX_OTHERS]
    cdef double _cother[MAX_LINKS][MAX_OTHERS][12]
    cdef double _spread[MAX_LINKS]

    def __init__(self, static, double edge, double height, double lever, extrapolate,
                 double extrapolate_ticks):
        cdef int k = 0
        if len(static) > MAX_LINKS:
            raise ValueError(f"{len(static)} links, at most {MAX_LINKS}")
        self._index = {}
        for d, (plan, offset, lim) in static.items():
            _plan(plan, &self._plans[k])
            self._ox[k], self._oy[k] = offset
            self._lim[k] = lim
            self._index[d] = k
            k += 1
        self._n_static = k
        self._edge, self._height, self._lever = edge, height, lever
        self._extrapolate, self._ticks = extrapolate, extrapolate_ticks
        self.dirs, self.lims, self._n = [], [], 0

    def begin(self, neighbours, t, double dt):
        """PyLinkScan.begin."""
        cdef int k = 0, j, m, slot
        cdef double e = self._edge, hgt = self._height, lever = self._lever
        cdef double nd, nf, nr, fa, fa2, fa_2, tilt2, gap, spread, ahead, tt, nbt, x
        cdef bint late = dt > 0.0, fresh
        cdef list dirs = [], lims = []
        cdef dict index = self._index
        for d, nb in neighbours.items():
            st = index.get(d)
            if st is None:
                continue
            slot = st
            nxt, cmd, meas = nb.next_pose, nb.cmd, nb.pose
            nd, nf, nr = nxt
            _corners(nd, nf, nr, e, hgt, self._ox[slot], self._oy[slot], self._cnext[k])
            fresh = meas != nxt and meas != cmd
            m = 0
            if cmd is not None and cmd != nxt:
                self._other[k][0][0], self._other[k][0][1], self._other[k][0][2] = cmd
                m = 1
                if fresh:
                    self._other[k][1][0], self._other[k][1][1], self._other[k][1][2] = meas
                    m = 2
            elif fresh:
                self._other[k][0][0], self._other[k][0][1], self._other[k][0][2] = meas
                m = 1
            if late and nb.t is not None and t is not None and cmd is not None:
                tt, nbt = t, nb.t
                if tt - nbt > 0.5 * dt and nb.mode == "active":
                    x = (tt - nbt) / dt
                    ahead = self._ticks if self._ticks < x else x
                    p = self._extrapolate(cmd, nxt, ahead + 1.0)
                    self._other[k][m][0], self._other[k][m][1], self._other[k][m][2] = p
                    m += 1
            spread = 0.0
            if m:
                fa = nf
                fa2, fa_2 = fa * fa, 2.0 * fa
                for j in range(m):
                    x = nd - self._other[k][j][0]
                    if isinf(x):
                        raise ValueError("math domain error")  # as math.cos
                    fb = self._other[k][j][1]
                    tilt2 = fa2 + fb * fb - fa_2 * fb * cos(x)
                    gap = fabs(nr - self._other[k][j][2]) + lever * sqrt(
                        tilt2 if tilt2 > 0.0 else 0.0)
                    if gap > spread or gap != gap:  # a NaN gap sticks: never a false bound
                        spread = gap
                    self._known[k][j] = False
            self._n_others[k] = m
            self._spread[k] = spread
            self._slot[k] = slot
            dirs.append(d)
            lims.append(self._lim[slot])
            k += 1
        self._n, self.dirs, self.lims = k, dirs, lims

    def scan(self, pose, bint exact, double zone):
        """PyLinkScan.scan: (worst α per link (mm), headroom (mm))."""
        cdef double mine[12]
        cdef double pd, pf, pr, a, b, lim, room = float("inf")
        cdef int k, j, slot
        cdef list out = []
        pd, pf, pr = pose
        _corners(pd, pf, pr, self._edge, self._height, 0.0, 0.0, mine)
        for k in range(self._n):
            slot = self._slot[k]
            lim = self._lim[slot]
            a = _facing(mine, self._cnext[k], &self._plans[slot])
            if self._n_others[k] == 0 or (not exact and lim - a - self._spread[k] >= zone):
                a += self._spread[k]
            else:
                for j in range(self._n_others[k]):
                    if not self._known[k][j]:
                        _corners(self._other[k][j][0], self._other[k][j][1],
                                 self._other[k][j][2], self._edge, self._height,
                                 self._ox[slot], self._oy[slot], self._cother[k][j])
                        self._known[k][j] = True
                    b = _facing(mine, self._cother[k][j], &self._plans[slot])
                    if b > a:
                        a = b
            out.append(a)
            if lim - a < room:
                room = lim - a
        return out, room


# ----- the legs' nominal step (tilenode.node.tracking) -----------------------------------

cdef double CATCH_UP = 0.5  # tracking.CATCH_UP


cdef inline double _clip(double x, double lo, double hi):
    return lo if x < lo else hi if x > hi else x


cdef inline bint _lands(double d, double dtarget, double v, double w_prev, double dt,
                        double step, double dv, double dc) except -1:
    if not -step <= d <= step:
        return False
    cdef double vd = d / dt, w = dtarget / dt
    cdef double acc = vd - v
    return -dv <= acc <= dv and -dc <= acc - w + w_prev <= dc and -dc <= vd - w <= dc


cdef inline double _stop_speed(double e, double a, double dt) except? -1.0:
    cdef double q = a * dt
    cdef double x = 0.25 + 2.0 * e / (q * dt)
    if x < 0.0:
        raise ValueError("math domain error")  # as math.sqrt
    return q * (sqrt(x) - 0.5)


def follow(theta, speed, target, target_prev, target_speed, double dt, double v_max,
           double a_max):
    """tracking.follow: the next command towards ``target``; True when it is ``target``."""
    cdef double dv = a_max * dt, step = v_max * dt, dc = CATCH_UP * a_max * dt
    cdef double th[3]
    cdef double sp[3]
    cdef double tg[3]
    cdef double tp[3]
    cdef double ws[3]
    cdef double change[3]
    cdef int i
    th[0], th[1], th[2] = theta[0], theta[1], theta[2]
    sp[0], sp[1], sp[2] = speed[0], speed[1], speed[2]
    tg[0], tg[1], tg[2] = target[0], target[1], target[2]
    if target_prev is not None:
        tp[0], tp[1], tp[2] = target_prev[0], target_prev[1], target_prev[2]
    else:
        tp[0], tp[1], tp[2] = th[0], th[1], th[2]
    if target_speed is not None:
        ws[0], ws[1], ws[2] = target_speed[0], target_speed[1], target_speed[2]
    else:
        ws[0] = ws[1] = ws[2] = 0.0
    if _lands(tg[0] - th[0], tg[0] - tp[0], sp[0], ws[0], dt, step, dv, dc) and \
            _lands(tg[1] - th[1], tg[1] - tp[1], sp[1], ws[1], dt, step, dv, dc) and \
            _lands(tg[2] - th[2], tg[2] - tp[2], sp[2], ws[2], dt, step, dv, dc):
        return target, True
    cdef double q = CATCH_UP * a_max * dt
    cdef double w, e, u, s, rel, lo, hi, k, c
    cdef bint landing
    for i in range(3):
        w, e = (tg[i] - tp[i]) / dt, tp[i] - th[i]
        u = fabs(e) / dt
        s = _stop_speed(fabs(e), CATCH_UP * a_max, dt)
        if s < u:  # min(), NaN as Python's: the first unless the second is smaller
            u = s
        u = copysign(u, e)
        rel = sp[i] - ws[i]
        landing = rel * e > 0.0
        lo = rel - (2.0 * q if landing and rel > 0.0 else q)
        hi = rel + (2.0 * q if landing and rel < 0.0 else q)
        u = _clip(u, lo, hi)
        change[i] = w + u - sp[i]
    k = 1.0
    for i in range(3):
        c = change[i]
        if fabs(c) > dv:
            s = dv / fabs(c)
            if s < k:
                k = s
    return (th[0] + _clip(sp[0] + k * change[0], -v_max, v_max) * dt,
            th[1] + _clip(sp[1] + k * change[1], -v_max, v_max) * dt,
            th[2] + _clip(sp[2] + k * change[2], -v_max, v_max) * dt), False
