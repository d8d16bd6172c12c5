# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""Compiled twin of the simulated motors' free PD run
(:meth:`tilenode.hardware.motor.MotorModel._step_linear` and
:func:`tilenode.hardware.motor_substep.pd_substeps`).

The same arithmetic in the same order on C doubles (``pow`` as Python's ``**``), so the
legs move to the same bits with or without it (``tests/test_kernels.py``). Angles in rad,
speeds in rad/s, times in s.
"""

from libc.math cimport pow


cdef inline void _substeps(double* th, double* sp, double tg, long n, double h,
                           double pkp, double vkp, double vmax, double amax, double lo,
                           double hi) noexcept:
    """pd_substeps(th, sp, tg, n, h, False, lim), in place."""
    cdef long i
    cdef double v_set, acc, t = th[0], s = sp[0]
    for i in range(n):
        v_set = pkp * (tg - t)
        v_set = vmax if v_set > vmax else -vmax if v_set < -vmax else v_set
        acc = vkp * (v_set - s)
        acc = amax if acc > amax else -amax if acc < -amax else acc
        s += acc * h
        s = vmax if s > vmax else -vmax if s < -vmax else s
        t += s * h
        if t < lo:
            t, s = lo, 0.0
        elif t > hi:
            t, s = hi, 0.0
    th[0], sp[0] = t, s


cdef enum:
    MAX_FACETS = 64  # facets of a LinearPD's admissible polygon, at most


cdef bint _admits_at(double[][4] screen, int n, double u, double s, double z2) noexcept:
    """LinearPD.admits_at over its screen."""
    cdef int f
    cdef double v
    for f in range(n):
        if z2 < screen[f][3]:
            return True  # this facet and every later one pass
        v = screen[f][0] * u + screen[f][1] * s
        if not -screen[f][2] <= v <= screen[f][2]:
            return False
    return True


cdef int _load_screen(tuple rows, double[][4] screen) except -1:
    """LinearPD.screen into ``screen``; the number of facets."""
    cdef int n = 0
    if len(rows) > MAX_FACETS:
        raise ValueError(f"{len(rows)} facets, at most {MAX_FACETS}")
    for row in rows:
        screen[n][0], screen[n][1], screen[n][2], screen[n][3] = row
        n += 1
    return n


def step_linear(list ths, list sps, list tgs, long n, double part, double sub, tuple lim,
                lin, long recheck, double rel_slack, double abs_slack):
    """MotorModel._step_linear over the legs ``ths``/``sps``/``tgs`` (``n`` substeps of
    ``sub`` s and a ``part`` s one; ``lim`` as pd_substeps's, ``lin`` the LinearPD): the
    new angles and speeds, how many legs jumped and how many plain substeps ran."""
    cdef double pkp, vkp, vmax, amax, lo, hi
    pkp, vkp, vmax, amax, lo, hi = lim
    cdef double w00, w01, w10, w11
    w00, w01, w10, w11 = lin.w
    cdef double r2c = lin.r2_const, s_th = lin.s_theta
    cdef bint facets = bool(lin.facets)
    # LinearPD.screen in C, (c0, c1, limit, z2_free) per facet by z2_free ascending:
    # read when a leg first needs it (most steps are decided by the ellipse alone)
    cdef double screen[MAX_FACETS][4]
    cdef int n_screen = -1
    cdef dict powers = lin.powers
    cdef list th_out = [], sp_out = []
    cdef long jumps = 0, loops = 0, k, todo, i
    cdef double th, sp, tg, room, r2th = -1.0, r2 = 0.0, u, z0, z1, z2
    cdef double p00, p01, p10, p11
    if len(ths) != len(sps) or len(ths) != len(tgs):
        raise ValueError("legs, speeds and targets differ in number")
    for i in range(len(ths)):
        th, sp, tg = ths[i], sps[i], tgs[i]
        if sp == 0.0 and th == tg:  # at rest on its target: every term below is zero
            th_out.append(th)
            sp_out.append(sp)
            continue
        if n:  # the bound on a clamp-free run (a lone partial substep needs none)
            room = (tg - lo if tg - lo < hi - tg else hi - tg) * (1.0 - rel_slack) - \
                abs_slack
            r2th = pow(room / s_th, 2.0) if room > 0.0 else -1.0
            r2 = r2c if r2c < r2th else r2th
        k = 0
        while k < n:
            u = th - tg
            z0, z1 = w00 * u + w01 * sp, w10 * u + w11 * sp
            z2 = z0 * z0 + z1 * z1
            if z2 > r2 and facets and z2 <= r2th and n_screen < 0:
                n_screen = _load_screen(lin.screen, screen)
            if z2 <= r2 or (facets and z2 <= r2th and _admits_at(screen, n_screen, u, sp, z2)):
                p = powers.get(n - k) or lin.power(n - k)
                p00, p01, p10, p11 = p
                th, sp = tg + (p00 * u + p01 * sp), p10 * u + p11 * sp
                jumps += 1
                break
            todo = recheck if recheck < n - k else n - k
            k += todo
            loops += todo
            _substeps(&th, &sp, tg, todo, sub, pkp, vkp, vmax, amax, lo, hi)
        if part:  # the partial substep: a plain one
            loops += 1
            _substeps(&th, &sp, tg, 1, part, pkp, vkp, vmax, amax, lo, hi)
        th_out.append(th)
        sp_out.append(sp)
    return th_out, sp_out, jumps, loops

