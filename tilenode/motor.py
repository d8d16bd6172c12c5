"""Motor model of one tile: three geared DC legs under a cascaded PID.

Pure and clock-free: the caller advances it with :meth:`MotorModel.step`.
The same model drives the simulated backend and the firmware emulator.

Per leg, like the tile firmware: an outer position loop (PI) produces a
velocity setpoint clamped to ``max_speed``; an inner velocity loop (PI)
produces an acceleration clamped to ``max_accel``; the leg integrates it and
stops at the mechanical limits. A hold command targets zero velocity, and
the :attr:`watchdog` (s) ramps the legs to a stop when no setpoint arrives.

Not modelled: backlash, encoder quantisation, load torque, motor saturation
beyond the acceleration clamp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tilenode.geometry import DEFAULT_GEOMETRY, TileGeometry

Array = NDArray[np.float64]


@dataclass(frozen=True)
class MotorConfig:
    """Gains and limits of the leg controllers (rad, s).

    Defaults: position loop kp 30 1/s, ki 0; velocity loop kp 80 1/s, ki 0 (the model has
    no load torque to reject, and an I term only adds overshoot and a slow tail);
    max_speed 3 rad/s, max_accel 60 rad/s², inner rate 1 kHz, watchdog 0.1 s.
    """

    pos_kp: float = 30.0
    pos_ki: float = 0.0
    vel_kp: float = 80.0
    vel_ki: float = 0.0
    max_speed: float = 3.0
    max_accel: float = 60.0
    substep: float = 0.001
    watchdog: float = 0.1


class MotorModel:
    """Three legs; state ``theta`` (rad) and ``speed`` (rad/s)."""

    def __init__(
        self,
        theta0: ArrayLike | None = None,
        config: MotorConfig | None = None,
        geometry: TileGeometry = DEFAULT_GEOMETRY,
    ) -> None:
        self.config = config or MotorConfig()
        self.geometry = geometry
        start = np.full(3, geometry.theta_min) if theta0 is None else np.asarray(theta0, float)
        self.theta: Array = np.clip(start, geometry.theta_min, geometry.theta_max).copy()
        self.speed: Array = np.zeros(3)
        self.target: Array = self.theta.copy()
        self.holding = True
        self._pos_i = np.zeros(3)
        self._vel_i = np.zeros(3)
        self._since_setpoint = 0.0
        self._stopping = True

    def set_target(self, theta: ArrayLike) -> None:
        """New leg-angle setpoint (rad), clamped to the leg limits; resets the watchdog."""
        g = self.geometry
        self.target = np.clip(np.asarray(theta, float), g.theta_min, g.theta_max)
        self.holding = False
        self._since_setpoint = 0.0

    def hold(self) -> None:
        """Ramp to zero speed (within max_accel) and stay there."""
        self.holding = True

    @property
    def watchdog_tripped(self) -> bool:
        return self._since_setpoint > self.config.watchdog

    def step(self, dt: float) -> None:
        """Advance the model by ``dt`` seconds in inner-loop substeps."""
        cfg = self.config
        g = self.geometry
        remaining = dt
        while remaining > 1e-12:
            h = min(cfg.substep, remaining)
            remaining -= h
            self._since_setpoint += h
            if self.holding or self.watchdog_tripped:
                v_set = np.zeros(3)
                if self._pos_i.any() or not self._stopping:
                    # entering a stop: the integrators belong to the old setpoint
                    self._pos_i[:] = 0.0
                    self._vel_i[:] = 0.0
                    self._stopping = True
            else:
                self._stopping = False
                err = self.target - self.theta
                self._pos_i += err * h
                v_set = np.clip(cfg.pos_kp * err + cfg.pos_ki * self._pos_i,
                                -cfg.max_speed, cfg.max_speed)
            verr = v_set - self.speed
            # conditional integration (anti-windup): integrate only while not saturated
            trial = self._vel_i + verr * h
            raw = cfg.vel_kp * verr + cfg.vel_ki * trial
            self._vel_i = np.where(np.abs(raw) < cfg.max_accel, trial, self._vel_i)
            acc = np.clip(cfg.vel_kp * verr + cfg.vel_ki * self._vel_i,
                          -cfg.max_accel, cfg.max_accel)
            self.speed = np.clip(self.speed + acc * h, -cfg.max_speed, cfg.max_speed)
            self.theta = self.theta + self.speed * h
            low = self.theta < g.theta_min
            high = self.theta > g.theta_max
            if low.any() or high.any():
                self.theta = np.clip(self.theta, g.theta_min, g.theta_max)
                self.speed = np.where(low | high, 0.0, self.speed)
