"""Nominal leg steps within the speed and acceleration bounds. Pure, plain floats.

Leg angles in rad, speeds in rad/s, accelerations in rad/s², times in s. Each function
takes the last command ``theta`` and its speed ``speed`` (the commanded velocity of the
last tick) and returns the next command; the α guard (:mod:`~tilenode.node.guard`) may
then take only part of that step.

* :func:`follow` lands on the target (the pattern) when the bounds allow it, and otherwise
  catches up with it: the target's own velocity plus a correction that closes the lag as
  fast as half the acceleration bound can without overshooting, so a tile that was held
  back returns to its pattern smoothly;
* :func:`brake` decelerates every leg to a stop at the acceleration bound;
* :func:`to_rest` is the ramp to rest: trapezoidal at its own speed and acceleration, from
  whatever speed the legs have (motion it does not allow is braked at the bound);
* :func:`accel_floor` is the smallest fraction of a step the acceleration bound allows,
  :func:`fraction` how much of one step another covers, :func:`ramp` the arm ramp.
"""

from __future__ import annotations

import math

from tilenode.core.compiled import kernels
from tilenode.core.kinematics import Legs
from tilenode.core.ramps import smoothstep

#: share of the acceleration bound the catch-up may use (the rest is the pattern's own)
CATCH_UP = 0.5


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _lands(d: float, dtarget: float, v: float, w_prev: float, dt: float, step: float,
           dv: float, dc: float) -> bool:
    """Whether a leg may step ``d`` onto its target (which moved ``dtarget``, at ``w_prev``
    rad/s the tick before) at speed ``v``: within the bounds, changing the speed relative
    to the target by at most dc, and landing with at most dc of it left (what the next tick
    then takes away)."""
    if not -step <= d <= step:
        return False
    vd, w = d / dt, dtarget / dt
    acc = vd - v
    return -dv <= acc <= dv and -dc <= acc - w + w_prev <= dc and -dc <= vd - w <= dc


def follow(theta: Legs, speed: Legs, target: Legs, target_prev: Legs | None,
           target_speed: Legs | None, dt: float, v_max: float, a_max: float,
           ) -> tuple[Legs, bool]:
    """The next command towards ``target``; True when it is ``target`` itself.

    ``target_prev`` is the last tick's target and ``target_speed`` the target's velocity
    then (None after arming: the target is taken as still). The target's own acceleration
    passes through up to ``a_max``; closing a lag changes the speed relative to the target
    by at most ``CATCH_UP``·``a_max`` a tick (slowing down towards it by up to twice that),
    also when it lands on the target.
    """
    dv, step, dc = a_max * dt, v_max * dt, CATCH_UP * a_max * dt
    tp = target_prev if target_prev is not None else theta
    ws = target_speed if target_speed is not None else (0.0, 0.0, 0.0)
    if _lands(target[0] - theta[0], target[0] - tp[0], speed[0], ws[0], dt, step, dv, dc) \
            and _lands(target[1] - theta[1], target[1] - tp[1], speed[1], ws[1], dt, step,
                       dv, dc) \
            and _lands(target[2] - theta[2], target[2] - tp[2], speed[2], ws[2], dt, step,
                       dv, dc):
        return target, True
    q = CATCH_UP * a_max * dt
    change = []
    for i in range(3):
        th, v = theta[i], speed[i]
        w, e = (target[i] - tp[i]) / dt, tp[i] - th
        # close the lag e at the speed from which slowing by q a tick still stops on it,
        # changing that speed by at most q a tick
        u = math.copysign(min(abs(e) / dt, stop_speed(abs(e), CATCH_UP * a_max, dt)), e)
        rel = v - ws[i]
        # the speed relative to the target changes by q a tick; by up to 2q when slowing
        # down towards the target (the last tick of a landing may need more)
        landing = rel * e > 0.0
        u = _clip(u, rel - (2.0 * q if landing and rel > 0.0 else q),
                  rel + (2.0 * q if landing and rel < 0.0 else q))
        change.append(w + u - v)
    # one factor for every leg's change of speed: the legs stay in step with each other
    # (the pose keeps the pattern's shape) when one of them reaches the bound
    k = 1.0
    for c in change:
        if abs(c) > dv:
            k = min(k, dv / abs(c))
    out = [th + _clip(v + k * c, -v_max, v_max) * dt
           for th, v, c in zip(theta, speed, change, strict=True)]
    return (out[0], out[1], out[2]), False


def brake(theta: Legs, speed: Legs, dt: float, a_max: float) -> Legs:
    """Decelerate each leg towards zero speed by at most ``a_max``."""
    dv = a_max * dt
    return tuple(th + (v - _clip(v, -dv, dv)) * dt  # type: ignore[return-value]
                 for th, v in zip(theta, speed, strict=True))


def stop_speed(e: float, a: float, dt: float) -> float:
    """The speed (rad/s) from which slowing by ``a``·dt a tick stops within ``e`` rad: k
    ticks from k·a·dt cover a·dt²·k(k+1)/2."""
    q = a * dt
    return q * (math.sqrt(0.25 + 2.0 * e / (q * dt)) - 0.5)


def to_rest(theta: Legs, speed: Legs, target: Legs, v_max: float, a_ramp: float,
            a_brake: float, dt: float) -> Legs:
    """One step of the ramp to ``target``: speed ≤ ``v_max`` and speed-ups ≤ ``a_ramp``
    as a trapezoid, from the legs' current speed. Motion the ramp does not allow — faster
    than ``v_max``, away from the target, or too fast to stop on it at ``a_ramp`` — is
    braked at up to ``a_brake`` (just as hard as it needs)."""
    out = []
    for th, v, tg in zip(theta, speed, target, strict=True):
        err = tg - th
        e = abs(err)
        if v * err > 0.0:  # moving towards the target
            room = 2.0 * e - abs(v) * dt
            need = v * v / room if room > 0.0 else math.inf  # steady braking to stop on it
            if need > a_ramp:
                v_new = v - math.copysign(min(need, a_brake) * dt, v)
                if room <= 0.0 or v_new * v <= 0.0 or abs(v_new) * dt > e:
                    v_new = err / dt  # within a tick of it: land on it
                out.append(th + v_new * dt)
                continue
        mag = min(v_max, stop_speed(e, a_ramp, dt), e / dt)
        want = math.copysign(mag, err) if err else 0.0
        if v * err < 0.0 or abs(v) > v_max:
            dv = a_brake * dt
            v_new = v + _clip(want - v, -dv, dv)
            if v_new * v < 0.0:  # past zero the ramp's own acceleration applies
                v_new = math.copysign(min(abs(v_new), a_ramp * dt), v_new)
        else:
            dv = a_ramp * dt
            v_new = v + _clip(want - v, -dv, dv)
        out.append(th + v_new * dt)
    return (out[0], out[1], out[2])


def accel_floor(theta: Legs, speed: Legs, theta_nom: Legs, dt: float, a_max: float) -> float:
    """Smallest s ∈ [0, 1] such that the step s·(theta_nom − theta) changes no leg's speed
    by more than ``a_max``·dt (the step itself, s = 1, is assumed to)."""
    dv = a_max * dt
    lo = 0.0
    for th, v, tn in zip(theta, speed, theta_nom, strict=True):
        vn = (tn - th) / dt
        if vn > 0.0:
            lo = max(lo, (v - dv) / vn)
        elif vn < 0.0:
            lo = max(lo, (v + dv) / vn)
        elif abs(v) > dv:
            return 1.0  # this leg stops either way: no smaller step keeps within the bound
    return min(lo, 1.0)


def fraction(theta_c: Legs, theta_new: Legs, goal: Legs) -> float:
    """How much of the step theta_c → goal the step theta_c → theta_new covers, in [0, 1]
    (the projection onto it)."""
    g = [b - a for a, b in zip(theta_c, goal, strict=True)]
    n = g[0] * g[0] + g[1] * g[1] + g[2] * g[2]
    if n < 1e-24:
        return 1.0
    d = sum((b - a) * x for a, b, x in zip(theta_c, theta_new, g, strict=True))
    return min(1.0, max(0.0, d / n))


def ramp(elapsed: float, duration: float, start: Legs, target: Legs) -> Legs:
    """A smoothstep in leg space from ``start`` to ``target`` over ``duration`` s, at
    ``elapsed`` s (``target`` itself once it is over): zero speed where it starts."""
    w = elapsed / duration
    if w >= 1.0:
        return target
    s = smoothstep(w)
    return (start[0] + s * (target[0] - start[0]), start[1] + s * (target[1] - start[1]),
            start[2] + s * (target[2] - start[2]))


#: The Python definitions of the functions ``tilenode/node/_node_kernels.pyx`` compiles
#: (the tests hold the two to the same bits)
PYTHON = {"follow": follow}
_kernels = kernels("tilenode.node._node_kernels")
if _kernels is not None:
    _kernels._load(CATCH_UP)
    follow = _kernels.follow
