"""Motor model of one tile: three geared DC legs under a cascaded PID.

Pure and clock-free: the caller advances it with :meth:`MotorModel.step`.
The same model drives the simulated backend and the firmware emulator.

Per leg, like the tile firmware: an outer position loop (PI) produces a
velocity setpoint clamped to ``max_speed``; an inner velocity loop (PI)
produces an acceleration clamped to ``max_accel``; the leg integrates it and
stops at the mechanical limits. A hold command targets zero velocity, and
the :attr:`watchdog` (s) ramps the legs to a stop when no setpoint arrives.

With zero integral gains (the defaults) one unsaturated substep of one leg is linear in
e = (theta - target, speed): e' = A e. A call that cannot reach any clamp (proved with a
bound on the whole free trajectory, see :class:`LinearPD`) jumps n substeps at once as
A^n e; anything near a clamp, and every hold or watchdog stop, runs substep by substep.

Not modelled: backlash, encoder quantisation, load torque, motor saturation
beyond the acceleration clamp.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tilenode.core.compiled import kernels
from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.core.kinematics import Legs
from tilenode.hardware.motor_config import MotorConfig
from tilenode.hardware.motor_linear import ABS_SLACK, REL_SLACK, linear_pd
from tilenode.hardware.motor_substep import pd_substeps, substeps_of

# the compiled free PD run (tilenode/hardware/_motor_kernels.pyx) when it was built
_kernels = kernels("tilenode.hardware._motor_kernels")

__all__ = ["MotorConfig", "MotorModel"]

Array = NDArray[np.float64]


def _three(value: ArrayLike, what: str) -> list[float]:
    """``value`` as three plain floats; ValueError unless it has shape (3,)."""
    a = np.asarray(value, float)
    if a.shape != (3,):
        raise ValueError(f"motor model: {what} must have shape (3,), not {a.shape}")
    return a.tolist()


def _readonly(v: list[float]) -> Array:
    a = np.array(v)
    a.flags.writeable = False  # a snapshot: writing into it would not reach the model
    return a


class MotorModel:
    """Three legs; state ``theta`` (rad) and ``speed`` (rad/s).

    The state is kept in plain floats (numpy's per-call cost on three elements is most of
    a step): :attr:`theta`, :attr:`speed` and :attr:`target` are read-only array
    snapshots of shape (3,); assigning :attr:`theta` or :attr:`speed` sets the state.
    """

    def __init__(
        self,
        theta0: ArrayLike | None = None,
        config: MotorConfig | None = None,
        geometry: TileGeometry = DEFAULT_GEOMETRY,
    ) -> None:
        self.config = config or MotorConfig()
        self.geometry = geometry
        start = np.full(3, geometry.theta_min) if theta0 is None else np.asarray(theta0, float)
        self._th = _three(np.clip(start, geometry.theta_min, geometry.theta_max), "theta0")
        self._sp = [0.0, 0.0, 0.0]
        self._tg = list(self._th)
        self.holding = True
        self._pos_i = [0.0, 0.0, 0.0]
        self._vel_i = [0.0, 0.0, 0.0]
        self._since_setpoint = 0.0
        self._stopping = True
        #: zero integral gains take a PD shortcut, equal to the full cascade to the bit
        #: (a test compares the two with this off)
        self.fast_path = True
        #: a PD step with no stop in it jumps clamp-free legs as A^n e (within rounding of
        #: the substep loop); off: every substep runs, to the bit as the full cascade
        self.linear_path = True
        #: leg steps resolved by an A^n jump, and plain substeps run on the linear path
        self.linear_jumps = 0
        self.loop_substeps = 0
        #: leg steps of a stop resolved in closed form
        self.stop_jumps = 0
        self._linear = linear_pd(self.config) if self._is_pd() else None

    def _is_pd(self) -> bool:
        return self.config.pos_ki == 0.0 and self.config.vel_ki == 0.0

    @property
    def theta(self) -> Array:
        """Leg angles (rad), shape (3,)."""
        return _readonly(self._th)

    @theta.setter
    def theta(self, value: ArrayLike) -> None:
        self._th = _three(value, "theta")

    @property
    def speed(self) -> Array:
        """Leg speeds (rad/s), shape (3,)."""
        return _readonly(self._sp)

    @speed.setter
    def speed(self, value: ArrayLike) -> None:
        self._sp = _three(value, "speed")

    @property
    def target(self) -> Array:
        """Leg-angle setpoint (rad), shape (3,), within the leg limits."""
        return _readonly(self._tg)

    def legs(self) -> tuple[list[float], list[float]]:
        """Copies of the leg angles (rad) and speeds (rad/s) as plain floats."""
        return list(self._th), list(self._sp)

    def snapshot(self) -> tuple[Legs, Legs, bool]:
        """The leg angles (rad) and speeds (rad/s) as plain floats, and
        :attr:`watchdog_tripped`."""
        th, sp = self._th, self._sp
        return (th[0], th[1], th[2]), (sp[0], sp[1], sp[2]), self.watchdog_tripped

    def set_target_legs(self, theta: Sequence[float]) -> None:
        """:meth:`set_target` of three plain floats (rad), e.g. a backend's checked command;
        they are copied."""
        a, b, c = theta
        self._aim([float(a), float(b), float(c)])

    def _aim(self, legs: list[float]) -> None:
        """The setpoint ``legs`` (rad, a new list), clamped; the watchdog restarts."""
        self._tg = self.geometry.clamp_legs(legs)
        self.holding = False
        self._since_setpoint = 0.0

    def set_target(self, theta: ArrayLike) -> None:
        """New leg-angle setpoint (rad, shape (3,)), clamped to the leg limits; resets
        the watchdog."""
        self._aim(_three(theta, "target"))

    def hold(self) -> None:
        """Ramp to zero speed (within max_accel) and stay there."""
        self.holding = True

    @property
    def watchdog_tripped(self) -> bool:
        return self._since_setpoint > self.config.watchdog

    def step(self, dt: float) -> None:
        """Advance the model by ``dt`` seconds in inner-loop substeps."""
        if self.linear_path and self.fast_path and self._linear is not None:
            if self.holding or self._since_setpoint > self.config.watchdog:
                self._step_stopped(dt)  # the whole call is a stop
                return
            if self._step_free(dt):
                return
        self._step_loop(dt)

    def _step_stopped(self, dt: float) -> None:
        """:meth:`step` of PD legs that stop throughout ``dt``: an unclamped stop substep
        is sp' = r·sp with r = 1 − vel_kp·h, so n of them sum in closed form (the speed
        only shrinks: once below the clamps it stays below them); a leg at a clamp or whose
        angle would pass a limit runs substep by substep."""
        cfg, g = self.config, self.geometry
        sub, vkp = cfg.substep, cfg.vel_kp
        vmax, amax, lo, hi = cfg.max_speed, cfg.max_accel, g.theta_min, g.theta_max
        lim = (cfg.pos_kp, vkp, vmax, amax, lo, hi)
        n, part, since = substeps_of(dt, sub, self._since_setpoint)
        self._since_setpoint, self._stopping = since, True
        if part > sub * (1.0 - 1e-12):  # a full substep short by rounding (< 1e-15 s)
            n, part = n + 1, 0.0
        r = 1.0 - vkp * sub
        rn = r ** n
        gain = sub * r * (1.0 - rn) / (1.0 - r) if 0.0 < r < 1.0 else 0.0
        th_out, sp_out = [], []
        for th, sp in zip(self._th, self._sp, strict=True):
            if sp == 0.0 and lo <= th <= hi:
                th_out.append(th)
                sp_out.append(sp)
                continue
            todo = n
            if n and gain and vkp * abs(sp) <= amax and abs(sp) <= vmax:
                th_n = th + gain * sp
                if lo <= th_n <= hi:  # monotone in between: the speed keeps its sign
                    th, sp, todo = th_n, sp * rn, 0
                    self.stop_jumps += 1
            self.loop_substeps += todo + (1 if part else 0)
            th, sp = pd_substeps(th, sp, th, todo, sub, True, lim)
            if part:
                th, sp = pd_substeps(th, sp, th, 1, part, True, lim)
            th_out.append(th)
            sp_out.append(sp)
        self._th, self._sp = th_out, sp_out

    def _step_free(self, dt: float) -> bool:
        """:meth:`step` when no stop falls into ``dt``; False (and nothing done) if one
        does. The substep lengths and the watchdog clock add up exactly as in the loop."""
        cfg = self.config
        sub = cfg.substep
        n, part, since = substeps_of(dt, sub, self._since_setpoint)
        if since > cfg.watchdog:
            return False
        if n or part:
            self._since_setpoint, self._stopping = since, False
            if part > sub * (1.0 - 1e-12):  # a full substep short by rounding (< 1e-15 s)
                n, part = n + 1, 0.0
            self._step_linear(n, part)
        return True

    def _step_loop(self, dt: float) -> None:
        """:meth:`step` substep by substep over a precomputed schedule."""
        # plain floats, one leg at a time over a precomputed substep schedule: for three
        # legs numpy's per-call cost is most of the time, and so is re-deciding per leg
        cfg = self.config
        schedule: list[tuple[float, bool, bool]] = []  # (h, stop, reset integrators)
        remaining, since, stopping = dt, self._since_setpoint, self._stopping
        while remaining > 1e-12:
            h = min(cfg.substep, remaining)
            remaining -= h
            since += h
            stop = self.holding or since > cfg.watchdog
            # entering a stop: the integrators belong to the old setpoint
            schedule.append((h, stop, stop and not stopping))
            stopping = stop
        self._since_setpoint, self._stopping = since, stopping
        if self._is_pd() and self.fast_path:
            self._step_pd(schedule)
        else:
            self._step_pi(schedule)

    def _step_pi(self, schedule: list[tuple[float, bool, bool]]) -> None:
        cfg, g = self.config, self.geometry
        vmax, amax, lo, hi = cfg.max_speed, cfg.max_accel, g.theta_min, g.theta_max
        pkp, pki, vkp, vki = cfg.pos_kp, cfg.pos_ki, cfg.vel_kp, cfg.vel_ki
        th_out, sp_out, pi_out, vi_out = [], [], [], []
        for th, sp, tg, pi, vi in zip(self._th, self._sp, self._tg, self._pos_i,
                                      self._vel_i, strict=True):
            for h, stop, reset in schedule:
                if reset:
                    pi = vi = 0.0
                if stop:
                    v_set = 0.0
                else:
                    err = tg - th
                    pi += err * h
                    v_set = pkp * err + pki * pi
                    v_set = vmax if v_set > vmax else -vmax if v_set < -vmax else v_set
                verr = v_set - sp
                # conditional integration (anti-windup): integrate only while not saturated
                trial = vi + verr * h
                if abs(vkp * verr + vki * trial) < amax:
                    vi = trial
                acc = vkp * verr + vki * vi
                acc = amax if acc > amax else -amax if acc < -amax else acc
                sp += acc * h
                sp = vmax if sp > vmax else -vmax if sp < -vmax else sp
                th += sp * h
                if th < lo:
                    th, sp = lo, 0.0
                elif th > hi:
                    th, sp = hi, 0.0
            th_out.append(th)
            sp_out.append(sp)
            pi_out.append(pi)
            vi_out.append(vi)
        self._th, self._sp = th_out, sp_out
        self._pos_i, self._vel_i = pi_out, vi_out

    def _step_pd(self, schedule: list[tuple[float, bool, bool]]) -> None:
        """:meth:`step` for integral gains of zero (the defaults): the same theta and speed
        to the bit, without the integrator arithmetic (the integrators are then unused),
        and a leg that is stopped, holding and within its limits is left as it is."""
        cfg, g = self.config, self.geometry
        vmax, amax, lo, hi = cfg.max_speed, cfg.max_accel, g.theta_min, g.theta_max
        pkp, vkp = cfg.pos_kp, cfg.vel_kp
        lim = (pkp, vkp, vmax, amax, lo, hi)
        runs: list[list] = []  # the schedule as runs of equal (h, stop): [h, stop, count]
        for h, stop, _ in schedule:
            if runs and runs[-1][0] == h and runs[-1][1] == stop:
                runs[-1][2] += 1
            else:
                runs.append([h, stop, 1])
        th_out, sp_out = [], []
        for th, sp, tg in zip(self._th, self._sp, self._tg, strict=True):
            for h, stop, count in runs:
                th, sp = pd_substeps(th, sp, tg, count, h, stop, lim)
            th_out.append(th)
            sp_out.append(sp)
        self._th, self._sp = th_out, sp_out

    #: on the linear path a leg that is not yet clamp-free retries the bound after this
    #: many plain substeps (the check costs about one substep)
    RECHECK = 8

    def _step_linear(self, n: int, part: float) -> None:
        """PD legs over ``n`` full substeps and a ``part`` (s) one, no stop: each leg jumps
        as A^n e as soon as :class:`LinearPD` proves its free run clamp-free, else runs
        plain substeps; the partial substep is always a plain one."""
        cfg, g, lin = self.config, self.geometry, self._linear
        assert lin is not None
        vmax, amax, lo, hi = cfg.max_speed, cfg.max_accel, g.theta_min, g.theta_max
        pkp, vkp, sub, recheck = cfg.pos_kp, cfg.vel_kp, cfg.substep, self.RECHECK
        lim = (pkp, vkp, vmax, amax, lo, hi)
        if _kernels is not None:
            self._th, self._sp, jumps, loops = _kernels.step_linear(
                self._th, self._sp, self._tg, n, part, sub, lim, lin, recheck, REL_SLACK,
                ABS_SLACK)
            self.linear_jumps += jumps
            self.loop_substeps += loops
            return
        w00, w01, w10, w11 = lin.w
        r2c, s_th, facets, powers = lin.r2_const, lin.s_theta, lin.facets, lin.powers
        th_out, sp_out = [], []
        jumps = loops = 0
        for th, sp, tg in zip(self._th, self._sp, self._tg):  # noqa: B905 - three legs; strict=True costs a third of the arithmetic
            if sp == 0.0 and th == tg:  # at rest on its target: every term below is zero
                th_out.append(th)
                sp_out.append(sp)
                continue
            if n:  # the bound on a clamp-free run (a lone partial substep needs none)
                room = (tg - lo if tg - lo < hi - tg else hi - tg) * (1.0 - REL_SLACK) - \
                    ABS_SLACK
                r2th = (room / s_th) ** 2 if room > 0.0 else -1.0
                r2 = r2c if r2c < r2th else r2th
            k = 0
            while k < n:
                u = th - tg
                z0, z1 = w00 * u + w01 * sp, w10 * u + w11 * sp
                z2 = z0 * z0 + z1 * z1
                if z2 <= r2 or (facets and z2 <= r2th and lin.admits_at(u, sp, z2)):
                    p00, p01, p10, p11 = powers.get(n - k) or lin.power(n - k)
                    th, sp = tg + (p00 * u + p01 * sp), p10 * u + p11 * sp
                    jumps += 1
                    break
                todo = min(recheck, n - k)
                k += todo
                loops += todo
                th, sp = pd_substeps(th, sp, tg, todo, sub, False, lim)
            if part:  # pd_substeps(th, sp, tg, 1, part, False, lim), without the call
                loops += 1
                v_set = pkp * (tg - th)
                v_set = vmax if v_set > vmax else -vmax if v_set < -vmax else v_set
                acc = vkp * (v_set - sp)
                acc = amax if acc > amax else -amax if acc < -amax else acc
                sp += acc * part
                sp = vmax if sp > vmax else -vmax if sp < -vmax else sp
                th += sp * part
                if th < lo:
                    th, sp = lo, 0.0
                elif th > hi:
                    th, sp = hi, 0.0
            th_out.append(th)
            sp_out.append(sp)
        self.linear_jumps += jumps
        self.loop_substeps += loops
        self._th, self._sp = th_out, sp_out
