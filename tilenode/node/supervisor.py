"""The tile's mode: the one place that changes it. Pure.

Modes (:data:`MODES`):

* ``starting`` — no pattern yet;
* ``inactive`` — a pattern is known, not armed: the legs are held;
* ``active`` — following the pattern (after an arm);
* ``hold`` — stopped following it (a neighbour or the coordinator lost, a hold command,
  overruns, shutting down…), optionally ramping to the level rest pose first; only an
  arm resumes;
* ``fault`` — the device reported a fault; when it comes back the tile goes to ``hold``
  and still needs an arm.

``reason`` says why in words (published in the tile state).
"""

from __future__ import annotations

from typing import Final

from tilenode.wire.base import Mode

STARTING: Final = "starting"
INACTIVE: Final = "inactive"
ACTIVE: Final = "active"
HOLD: Final = "hold"
FAULT: Final = "fault"
MODES: tuple[Mode, ...] = (STARTING, INACTIVE, ACTIVE, HOLD, FAULT)


class Supervisor:
    """Mode, reason and the arming state of one tile."""

    def __init__(self) -> None:
        self.mode: Mode = STARTING
        self.reason = "waiting for clock and pattern"
        self.armed = False
        #: ramping to the rest pose (in hold)
        self.resting = False
        #: the fault came from the device (cleared when it reconnects)
        self.device_fault = False

    def pattern_known(self) -> None:
        """A pattern is in force: a starting tile becomes inactive."""
        if self.mode == STARTING:
            self.mode, self.reason = INACTIVE, "not armed"

    def arm(self, from_start: bool = False) -> bool:
        """Follow the pattern. Returns False if already active and armed (nothing to do).
        ``from_start`` also arms a tile that is still starting (``--arm`` at start-up)."""
        if self.mode == ACTIVE and self.armed:
            return False
        self.armed = True
        self.resting = False
        if self.mode in (INACTIVE, HOLD, FAULT) or (from_start and self.mode == STARTING):
            self.mode, self.reason = ACTIVE, ""
            self.device_fault = False
        return True

    def disarm(self, reason: str = "disarmed") -> None:
        self.armed = False
        if self.mode == ACTIVE:
            self.mode = INACTIVE
        self.reason = reason

    def hold(self, reason: str, rest: bool = False) -> bool:
        """Stop following the pattern; with ``rest`` ramp to the rest pose first. Returns
        True if the mode or the rest ramp changed."""
        if self.mode in (ACTIVE, INACTIVE, STARTING) or (rest and not self.resting):
            self.mode, self.reason = HOLD, reason
            self.armed = False
            self.resting = rest
            return True
        return False

    def fault(self, reason: str, device: bool = False) -> None:
        self.mode, self.reason = FAULT, reason
        self.armed = False
        self.resting = False
        self.device_fault = device

    def device_back(self) -> None:
        """The device reconnected after a device fault: hold until an explicit arm."""
        if self.mode == FAULT and self.device_fault:
            self.mode, self.reason = HOLD, "backend reconnected: re-arm to resume"
            self.device_fault = False

    def at_rest(self) -> None:
        """The ramp to rest has ended."""
        self.resting = False
        if "at rest" not in self.reason:
            self.reason += " (at rest)"

    def note(self, reason: str) -> None:
        """Why an active tile deviates from its pattern this tick ("" when it does not)."""
        self.reason = reason
