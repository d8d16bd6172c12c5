"""Typed messages of the physics world and of object tracking and steering.

Re-exported by :mod:`tilenode.wire.messages` (encode and decode them the same way).

==================================  =====================================================
key                                 type
==================================  =====================================================
``dms/object/<name>/pose``          :class:`ObjectPose` (the world, or a camera tracker)
``dms/object/<name>/goal``          :class:`ObjectGoal` (anyone → the steering controller)
``dms/object/<name>/steer``         :class:`SteerStatus` (the steering controller → all)
``dms/world/tile/<id>/cmd``         :class:`WorldCommand` (a tile's world backend → world)
``dms/world/tile/<id>/legs``        :class:`WorldLegs` (world → that tile's backend)
``dms/world/status``                :class:`WorldStatus` (world → all, twice a second)
==================================  =====================================================

Array frame (mm): tile (0, 0)'s base at the origin, x east along i, y north along j, z
up; tile (i, j)'s centre at (i·D, j·D).
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from msgspec import Meta

from tilenode.errors import ParamError
from tilenode.wire.base import Finite, GridIndex, Legs, Message
from tilenode.wire.base import describe as _d

_THREE = Meta(min_length=3, max_length=3)
_TWO = Meta(min_length=2, max_length=2)


#: What an object is over: a tile, the gap between two tiles, the corner between four,
#: or nothing (off the array).
OverKind = Literal["tile", "gap", "corner", "off"]


class Over(Message, frozen=True, kw_only=True):
    """The part of the array under an object (by the tiles' footprints at rest)."""

    kind: Annotated[OverKind, _d("tile, gap, corner or off")]
    tiles: Annotated[list[GridIndex], _d("the tiles around it: 1 (tile), 2 (gap), 4 "
                                         "(corner) or 0 (off)")]


class ObjectPose(Message, frozen=True, kw_only=True):
    """``dms/object/<name>/pose``: where an object is, at ≥ 30 Hz.

    Published by the world (:mod:`sim.world`); a camera tracker publishes the same message,
    so anything that reads it (``sim steer``, ``sim view``, recordings) works with either.
    """

    name: Annotated[str, _d("the object's name (the <name> of the key)")]
    t: Annotated[Finite, _d("array time of the observation (s)")]
    pos: Annotated[list[Finite], _THREE, _d("centre [x, y, z] (mm, array frame)")]
    quat: Annotated[list[Finite], Meta(min_length=4, max_length=4),
                    _d("orientation [w, x, y, z] (unit quaternion, array frame)")]
    vel: Annotated[list[Finite], _THREE, _d("linear velocity [vx, vy, vz] (mm/s)")]
    over: Annotated[Over, _d("the tile or gap it is over")]


class ObjectGoal(Message, frozen=True, kw_only=True, omit_defaults=True):
    """``dms/object/<name>/goal``: where to bring the object: a tile's centre or a
    position; ``{}`` or ``{"stop": true}`` cancels the goal (the array levels)."""

    tile: Annotated[GridIndex | None, _d("grid index [i, j] whose centre is the goal")] = None
    pos: Annotated[Annotated[list[Finite], _TWO] | None,
                   _d("goal [x, y] (mm, array frame)")] = None
    stop: Annotated[bool, _d("cancel the goal")] = False
    id: Annotated[str | int | None, _d("request id, echoed in the steering status")] = None

    def __post_init__(self) -> None:
        if self.tile is not None and self.pos is not None:
            raise ParamError("goal", {"tile": self.tile, "pos": self.pos},
                             "either tile [i, j] or pos [x, y], not both")


class WorldCommand(Message, frozen=True, omit_defaults=True):
    """``dms/world/tile/<id>/cmd``: a tile's leg setpoints, or hold."""

    theta: Annotated[Legs | None, _d("leg-angle setpoints (rad)")] = None
    hold: Annotated[bool, _d("ramp the legs to a stop and hold")] = False

    def __post_init__(self) -> None:
        if self.theta is None and not self.hold:
            raise ParamError("theta", None, "three leg angles in rad, or hold: true")


class WorldLegs(Message, frozen=True, kw_only=True):
    """``dms/world/tile/<id>/legs``: the legs as the world measures them (from where its
    plate is, so a plate held back by taut material reads as held back)."""

    t: Annotated[Finite, _d("array time (s)")]
    theta: Annotated[Legs, _d("measured leg angles (rad)")]
    speed: Annotated[Legs, _d("leg speeds (rad/s)")]
    faults: Annotated[list[str], _d("active faults (watchdog: no setpoint for 0.1 s)")] = \
        msgspec.field(default_factory=list)


class WorldStatus(Message, frozen=True, kw_only=True):
    """``dms/world/status``: how the world keeps up."""

    t: Annotated[Finite, _d("array time of the simulated state (s)")]
    rtf: Annotated[float, _d("simulated s per wall s over the last interval")]
    capacity: Annotated[float, _d("simulated s per CPU s spent stepping (how much faster "
                                  "than real time it could run)")]
    cpu: Annotated[float, _d("CPU used by the world process (fraction of one core)")]
    behind: Annotated[float, _d("how far the simulation is behind array time (s)")]
    skipped: Annotated[float, _d("array time skipped so far because stepping fell behind (s)")]
    timestep: Annotated[float, _d("physics timestep (s)")]
    tiles: Annotated[dict[str, str], _d("tile id → ok, hold, watchdog (silent: its motors "
                                        "stopped) or idle (never commanded)")]
    stretch: Annotated[float, _d("worst strip closure gap (mm)")]
    unstable: Annotated[int, _d("times the simulation went unstable and was reset")] = 0
    rung: Annotated[int, _d("times a ringing strip (closure gap over 1 mm) switched the "
                            "world to quarter steps for 2 s")] = 0


#: Steering states.
SteerMode = Literal["idle", "moving", "centring", "holding", "stuck", "unreachable"]


class SteerStatus(Message, frozen=True, kw_only=True):
    """``dms/object/<name>/steer``: what the steering controller is doing for an object."""

    name: Annotated[str, _d("the object")]
    t: Annotated[float, _d("array time of the last pose used (s)")]
    mode: Annotated[SteerMode, _d("idle (no goal), moving, centring (on the goal tile), "
                                  "holding (at the goal), stuck (not getting closer, or "
                                  "tiles near it cannot move), unreachable")]
    goal: Annotated[Annotated[list[float], _TWO] | None,
                    _d("goal [x, y] (mm); null without one")]
    distance: Annotated[float | None, _d("distance to the goal in the plane (mm)")]
    delta: Annotated[float | None, _d("travel direction Δ in force (rad)")]
    reason: Annotated[str, _d("why, in words")] = ""
    id: Annotated[str | int | None, _d("the goal's request id")] = None
    since: Annotated[float | None, _d("array time the mode began (s)")] = None
