"""The tiles' motors in the world: leg setpoints in, plate servo targets and measured legs
out (pure numpy, no MuJoCo).

Each tile's legs follow its setpoints through :class:`tilenode.hardware.motor.MotorModel`
(the cascaded PID with speed and acceleration limits the ``sim`` backend uses, and its
watchdog: no setpoint for 0.1 s ramps the legs to a stop). Forward kinematics of the motor
angles gives the plate's target; the world's plate servo follows it unless the material
holds it back. The legs a tile reads are those of where its plate *is* (inverse kinematics
of the measured plate pose), so a stalled plate reads as stalled.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tilenode.analysis import kinematics as kin
from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.hardware.motor import MotorConfig, MotorModel

Array = NDArray[np.float64]

#: The level rest pose (δ, φ, r) tiles start in (rad, rad, mm): ControlConfig's default.
REST = (0.0, 0.0, 70.0)


class TileDrives:
    """The motors of tiles ``ids`` (rows in that order)."""

    def __init__(self, ids: list[int], geometry: TileGeometry = DEFAULT_GEOMETRY,
                 motor: MotorConfig | None = None, rest: tuple[float, float, float] = REST,
                 ) -> None:
        self.ids = list(ids)
        self.geometry = geometry
        theta0, ok = kin.inverse(np.array(rest), geometry)
        if not bool(ok):
            raise ValueError(f"rest pose {rest} is outside the tile workspace")
        self.motors = [MotorModel(theta0, motor, geometry) for _ in self.ids]
        self._row = {tid: k for k, tid in enumerate(self.ids)}
        self.commanded = [False] * len(self.ids)
        self.commands = 0
        self._quiet = [0.0] * len(self.ids)  # s since the tile's last message

    def row(self, tile_id: int) -> int | None:
        """The row of tile ``tile_id``, or None for a tile the world does not have."""
        return self._row.get(tile_id)

    def command(self, tile_id: int, theta: list[float]) -> bool:
        """New leg setpoints (rad) for a tile; False for an unknown tile."""
        k = self._row.get(tile_id)
        if k is None:
            return False
        self.motors[k].set_target(theta)
        self.commanded[k] = True
        self.commands += 1
        self._quiet[k] = 0.0
        return True

    def hold(self, tile_id: int) -> bool:
        """Ramp a tile's legs to a stop; False for an unknown tile."""
        k = self._row.get(tile_id)
        if k is None:
            return False
        self.motors[k].hold()
        self._quiet[k] = 0.0
        return True

    def step(self, dt: float) -> Array:
        """Advance every motor by ``dt`` s; returns the plate target poses (n, 3)."""
        for k, m in enumerate(self.motors):
            m.step(dt)
            self._quiet[k] += dt
        return self.target_poses()

    def target_poses(self) -> Array:
        """Poses (n, 3) the motors' leg angles put the plates at."""
        return kin.forward(self.theta(), self.geometry)

    def theta(self) -> Array:
        """Motor leg angles (n, 3) rad."""
        return np.array([m.theta for m in self.motors])

    def speed(self) -> Array:
        """Motor leg speeds (n, 3) rad/s."""
        return np.array([m.speed for m in self.motors])

    def measured(self, plate_poses: Array) -> Array:
        """Leg angles (n, 3) rad of plates at ``plate_poses``: inverse kinematics, or the
        motor's angles where the measured pose has no solution within the leg limits."""
        theta, ok = kin.inverse(plate_poses, self.geometry)
        return np.where(ok[:, None], theta, self.theta())

    def status(self) -> dict[str, str]:
        """Tile id → ``ok`` (following setpoints), ``hold`` (told to hold, still heard),
        ``watchdog`` (silent for the watchdog time: its motors stopped) or ``idle`` (never
        commanded)."""
        out = {}
        for k, (tid, m) in enumerate(zip(self.ids, self.motors, strict=True)):
            if not self.commanded[k]:
                out[str(tid)] = "idle"
            elif self._quiet[k] > m.config.watchdog:
                out[str(tid)] = "watchdog"
            else:
                out[str(tid)] = "hold" if m.holding else "ok"
        return out

    def faults(self, row: int) -> list[str]:
        """Active faults of the tile in ``row`` (as the ``sim`` backend reports them)."""
        return ["watchdog"] if self.motors[row].watchdog_tripped else []
