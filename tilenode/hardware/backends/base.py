"""The one backend interface every tile actuator implements.

The agent (:mod:`tilenode.runtime.agent`) is given a backend; it does the kinematics
and safety checks itself and talks to the backend in leg angles only:

* :meth:`Backend.command` sends leg-angle setpoints (rad). The public method
  clamps them to the leg limits and refuses non-finite values before any
  backend sees them, so no backend can command a leg beyond its limits.
* :meth:`Backend.read` returns the latest :class:`LegState` without blocking.
* :meth:`Backend.hold` ramps the motors to a stop and keeps them there.

Leg angles cross this interface as plain floats (:data:`~tilenode.core.kinematics.Legs`,
three Python floats): the node computes in floats, and a numpy array made and unmade
every tick costs more than the arithmetic on it.

Backends implement the private hooks ``_open``, ``_close``, ``_command``,
``_hold`` and ``_read``. Backends are registered by name in
:mod:`tilenode.hardware.backends` and imported lazily.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.core.kinematics import Legs
from tilenode.errors import ParamError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LegState:
    """Measured state of the three legs.

    Attributes:
        theta: measured leg angles (rad), three Python floats (NaN: not measured).
        speed: measured leg speeds (rad/s), three Python floats.
        connected: False while the device is unreachable.
        faults: active fault names (e.g. ``"unplugged"``, ``"watchdog"``).
        counters: diagnostic counters (e.g. ``crc_errors``, ``seq_gaps``, ``timeouts``).
    """

    theta: Legs
    speed: Legs
    connected: bool = True
    faults: tuple[str, ...] = ()
    counters: dict[str, int] = field(default_factory=dict)

    @classmethod
    def of(cls, theta: Legs, speed: Legs, connected: bool = True,
           faults: tuple[str, ...] = ()) -> LegState:
        """``LegState(theta, speed, connected, faults)`` with fresh empty counters, equal
        to it, for the per-tick read: the frozen ``__init__`` sets each field through
        ``object.__setattr__``, which costs more than the rest of a simulated read."""
        state = object.__new__(cls)
        d = state.__dict__
        d["theta"] = theta
        d["speed"] = speed
        d["connected"] = connected
        d["faults"] = faults
        d["counters"] = {}
        return state


class Backend(abc.ABC):
    """Actuators of one tile. Leg angles in rad."""

    name = "abstract"

    def __init__(self, geometry: TileGeometry = DEFAULT_GEOMETRY) -> None:
        self.geometry = geometry

    async def open(self) -> None:
        """Connect to the device (or start the model)."""
        await self._open()

    async def close(self) -> None:
        """Stop and release the device. Safe to call twice."""
        await self._close()

    def command(self, theta: ArrayLike) -> Legs:
        """Send leg-angle setpoints (rad, three numbers); returns what was sent after
        clamping, as plain floats. Non-finite angles raise :class:`ParamError` and send
        nothing."""
        if (type(theta) is tuple or type(theta) is list) and len(theta) == 3:
            a, b, c = theta
            # only exact floats: anything else takes numpy's conversion below
            if type(a) is float and type(b) is float and type(c) is float:
                return self._command_floats(a, b, c)
        th = np.asarray(theta, dtype=float)
        if th.shape != (3,):
            raise ParamError("theta", th.tolist(), "three finite leg angles in rad")
        a, b, c = th.tolist()
        return self._command_floats(a, b, c)

    def _command_floats(self, a: float, b: float, c: float) -> Legs:
        """:meth:`command` of three plain floats (rad): refused unless finite, clamped."""
        # plain floats: numpy's isfinite costs more than the rest of the command
        if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
            raise ParamError("theta", [a, b, c], "three finite leg angles in rad")
        x, y, z = self.geometry.clamp_legs([a, b, c])
        legs = (x, y, z)
        self._command(legs)
        return legs

    def hold(self) -> None:
        """Ramp the motors to a stop and hold."""
        self._hold()

    def read(self) -> LegState:
        """Latest measured state; never blocks."""
        return self._read()

    def advance(self, dt: float) -> None:  # noqa: B027 - optional hook
        """Advance simulated time by ``dt`` s (simulated backends only; no-op otherwise)."""

    @abc.abstractmethod
    async def _open(self) -> None: ...

    @abc.abstractmethod
    async def _close(self) -> None: ...

    @abc.abstractmethod
    def _command(self, theta: Legs) -> None:
        """Send a checked, clamped setpoint (rad, plain floats)."""

    @abc.abstractmethod
    def _hold(self) -> None: ...

    @abc.abstractmethod
    def _read(self) -> LegState: ...
