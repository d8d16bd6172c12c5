# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""Compiled twins of the node's per-tick arithmetic.

* :class:`LinkScan`: the α guard's link scan, :class:`tilenode.node.linkscan.PyLinkScan`,
  with the neighbours' plate corners kept in C arrays;
* :func:`follow`: :func:`tilenode.node.tracking.follow`.

The same arithmetic as the Python originals, in the same order, on C doubles and the C
library's functions, built without fused multiply-adds: the same results to the bit
(``tests/test_kernels.py``). The corners and α are those of ``tilenode/core/_kernels.pyx``
(``cimport``). Angles in rad, lengths in mm, times in s.
"""

cimport cython
from libc.math cimport copysign, cos, fabs, isinf, sqrt

from tilenode.core._kernels cimport Plan, _corners, _facing, _plan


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
        cdef double nd, nf, nr, fa, fa2, fa_2, fb, tilt2, gap, spread, ahead, tt, nbt, x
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

cdef double CATCH_UP = float("nan")  # tracking.CATCH_UP, given by _load


def _load(double catch_up):
    """Take tracking.CATCH_UP (called once, by tracking: the value is written in one
    place)."""
    global CATCH_UP
    CATCH_UP = catch_up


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
