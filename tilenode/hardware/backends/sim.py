"""Kinematic simulated backend: the motor model stepped by an injected clock.

Models the legs' cascaded PID with speed and acceleration limits
(:class:`tilenode.hardware.motor.MotorModel`). Does not model load, backlash or
communication faults.
"""

from __future__ import annotations

from collections.abc import Callable

from numpy.typing import ArrayLike

from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.core.kinematics import Legs
from tilenode.hardware.backends.base import Backend, LegState
from tilenode.hardware.motor import MotorConfig, MotorModel


class SimBackend(Backend):
    """Simulated tile. With ``clock`` (s, monotonic), the model advances to the clock's
    time on every call; without it, time advances only through :meth:`advance`."""

    name = "sim"

    def __init__(
        self,
        geometry: TileGeometry = DEFAULT_GEOMETRY,
        motor: MotorConfig | None = None,
        theta0: ArrayLike | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        super().__init__(geometry)
        self.model = MotorModel(theta0, motor, geometry)
        self._clock = clock
        self._last = clock() if clock else 0.0

    def _sync(self) -> None:
        if self._clock is None:
            return
        now = self._clock()
        dt = now - self._last
        self._last = now
        if dt > 0:
            self.model.step(min(dt, 1.0))

    async def _open(self) -> None:
        self._sync()

    async def _close(self) -> None:
        self.model.hold()

    def _command(self, theta: Legs) -> None:
        self._sync()
        self.model.set_target_legs(theta)

    def _hold(self) -> None:
        self._sync()
        self.model.hold()

    def _read(self) -> LegState:
        self._sync()
        th, sp, tripped = self.model.snapshot()
        return LegState.of(th, sp, True, ("watchdog",) if tripped else ())

    def advance(self, dt: float) -> None:
        self.model.step(dt)
