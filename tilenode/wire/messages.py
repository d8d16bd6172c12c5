"""Typed wire messages: one :mod:`msgspec` Struct per payload of the key space.

The wire is MessagePack maps whose field names are the struct field names
(in declaration order, so a message encodes to the same bytes a hand-built
dict of the same fields does). JSON text is accepted on input exactly as
:func:`tilenode.wire.codec.decode` accepts it. :func:`encode` and
:func:`decode` are the only entry points a process needs; every decoding
problem is a :class:`~tilenode.errors.ParamError` naming the field, the value
and what is allowed (see :mod:`tilenode.wire.convert`).

Units: array time and local monotonic time in s, angles in rad, lengths in
mm, rates in Hz. A pose is ``[delta, phi, r]``: δ the tilt direction (rad),
φ the tilt (rad), r the plate height (mm).

==============================  =====================================
key                             type
==============================  =====================================
``dms/clock``                   :class:`Clock`
``dms/clock/sync``              :class:`SyncRequest` / :class:`SyncReply`
``dms/pattern``                 :data:`PatternMessage`
``dms/pattern/set``             a partial map (see :func:`tilenode.core.patterns.merge`)
``dms/pattern/error``           :class:`PatternError`
``dms/tile/<id>/state``         :class:`TileState`
``dms/tile/<id>/cmd``           :class:`Command`
``dms/coordinator/roster``      :class:`Roster`
``dms/link/<i>/<j>/<D>``        :class:`LinkShare` (its ``fwd``: :class:`Forward`)
``dms/arm``                     :class:`Command` (also the legacy ``{"arm": bool}``)
``dms/object/<name>/pose``      :class:`ObjectPose` (and the world's messages: see
                                :mod:`tilenode.wire.objects`, re-exported here)
==============================  =====================================
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from msgspec import UNSET, Meta, UnsetType

from tilenode.core.patterns import SinePattern, StatesPattern, Versioned
from tilenode.errors import ParamError
from tilenode.wire.base import (
    MODES,
    OPS,
    Direction,
    Finite,
    FinitePose,
    GridIndex,
    Legs,
    Message,
    Mode,
    Op,
    Pose,
    Version,
    describe,
)
from tilenode.wire.convert import (
    convert,
    decode,
    encode,
    encode_json,
    from_recorded,
    json_schema,
    read_as,
)
from tilenode.wire.objects import (
    ObjectGoal,
    ObjectPose,
    Over,
    SteerStatus,
    WorldCommand,
    WorldLegs,
    WorldStatus,
)

__all__ = [
    "MODES",
    "OPS",
    "ArmAnswer",
    "Clock",
    "Command",
    "Direction",
    "FinitePose",
    "Forward",
    "LinkShare",
    "Message",
    "Mode",
    "ObjectGoal",
    "ObjectPose",
    "Op",
    "Over",
    "PatternError",
    "PatternMessage",
    "Pose",
    "Roster",
    "SinePatternMessage",
    "StatesPatternMessage",
    "SteerStatus",
    "SyncReply",
    "SyncRequest",
    "TileState",
    "WorldCommand",
    "WorldLegs",
    "WorldStatus",
    "convert",
    "decode",
    "encode",
    "encode_json",
    "from_recorded",
    "json_schema",
    "pattern_message",
    "read_as",
]

_d = describe


class Clock(Message, frozen=True, kw_only=True):
    """``dms/clock``: the coordinator's array time, at a steady rate."""

    t: Annotated[Finite, _d("array time (s)")]
    seq: Annotated[int, _d("sequence number of this clock message")] = 0
    rate: Annotated[float | None, _d("clock message rate (Hz)")] = None
    epoch: Annotated[int | None, _d("random id of this coordinator run")] = None
    version: Annotated[int, _d("active pattern version (0: none)")] = 0


class SyncRequest(Message, frozen=True):
    """A tile's query on ``dms/clock/sync``."""

    t1: Annotated[float | None, _d("the tile's local monotonic time when it asked (s)")] = None


class SyncReply(Message, frozen=True):
    """The coordinator's reply on ``dms/clock/sync``."""

    t1: Annotated[Finite | None, _d("the request's t1 echoed (s); null if not finite")]
    t: Annotated[Finite, _d("array time when the coordinator replied (s)")]
    epoch: Annotated[int | None, _d("the coordinator run's epoch")] = None


class _PatternBase(Message, frozen=True):
    """What both pattern kinds share (methods only: the fields keep today's order)."""

    def to_versioned(self) -> Versioned:
        """The pattern as :class:`Versioned`, range- and consistency-checked (ParamError)."""
        return Versioned.from_dict(self.to_dict())


_VERSION = _d("pattern version (0..2^63-1)")
_APPLY_AT = _d("array time from which it is in force (s)")
_EPOCH = _d("the coordinator run's epoch")


class SinePatternMessage(_PatternBase, frozen=True, kw_only=True, tag="sine",
                         tag_field="kind"):
    """``dms/pattern`` of kind ``sine`` (parameters as :class:`SinePattern`)."""

    f_s: Annotated[Finite, _d("tilt frequency (Hz)")] = SinePattern.f_s
    f_h: Annotated[Finite, _d("height frequency (Hz)")] = SinePattern.f_h
    p_s: Annotated[Finite, _d("tilt phase step per phase index (rad)")] = SinePattern.p_s
    p_h: Annotated[Finite, _d("height phase step per phase index (rad)")] = SinePattern.p_h
    phi_max: Annotated[Finite, _d("tilt amplitude (rad)")] = SinePattern.phi_max
    h_max: Annotated[Finite, _d("height amplitude (mm)")] = SinePattern.h_max
    r0: Annotated[Finite, _d("mean height (mm)")] = SinePattern.r0
    delta: Annotated[Finite, _d("tilt direction (rad)")] = SinePattern.delta
    ph_s: Annotated[Finite, _d("tilt phase offset (rad)")] = SinePattern.ph_s
    ph_h: Annotated[Finite, _d("height phase offset (rad)")] = SinePattern.ph_h
    version: Annotated[Version, _VERSION]
    apply_at: Annotated[Finite, _APPLY_AT]
    epoch: Annotated[int | None, _EPOCH] = None


class StatesPatternMessage(_PatternBase, frozen=True, kw_only=True, tag="states",
                           tag_field="kind"):
    """``dms/pattern`` of kind ``states`` (parameters as :class:`StatesPattern`)."""

    t_s: Annotated[Finite, _d("time per state (s)")] = StatesPattern.t_s
    phi_f: Annotated[Finite, _d("forward tilt (rad)")] = StatesPattern.phi_f
    phi_b: Annotated[Finite, _d("backward tilt (rad)")] = StatesPattern.phi_b
    r_h: Annotated[Finite, _d("high height (mm)")] = StatesPattern.r_h
    r_l: Annotated[Finite, _d("low height (mm)")] = StatesPattern.r_l
    vib_f: Annotated[Finite, _d("vibration frequency (Hz)")] = StatesPattern.vib_f
    vib_a: Annotated[Finite, _d("vibration amplitude (mm)")] = StatesPattern.vib_a
    delta: Annotated[Finite, _d("tilt direction (rad)")] = StatesPattern.delta
    rate_phi: Annotated[Finite, _d("tilt rate between states (rad/s)")] = StatesPattern.rate_phi
    rate_r: Annotated[Finite, _d("height rate between states (mm/s)")] = StatesPattern.rate_r
    version: Annotated[Version, _VERSION]
    apply_at: Annotated[Finite, _APPLY_AT]
    epoch: Annotated[int | None, _EPOCH] = None


#: ``dms/pattern``: today's ``Versioned.to_dict()`` plus ``epoch``, tagged by ``kind``.
PatternMessage = SinePatternMessage | StatesPatternMessage


def pattern_message(v: Versioned, epoch: int | None = None) -> PatternMessage:
    """The ``dms/pattern`` message of ``v`` for coordinator run ``epoch``."""
    return convert(PatternMessage, {**v.to_dict(), "epoch": epoch})


class PatternError(Message, frozen=True, kw_only=True):
    """``dms/pattern/error``: a rejected update (:meth:`ParamError.to_dict` plus version).

    The fields of an infeasible pattern (``link``, ``lmin``, ``material``, ``best``) are
    sent only for :class:`~tilenode.errors.InfeasibleError`.
    """

    field: Annotated[str, _d("the parameter that was wrong")]
    value: Annotated[Any, _d("its value (plain data; long values shortened)")]
    allowed: Annotated[str, _d("what is allowed")]
    reason: Annotated[str, _d("extra explanation")] = ""
    message: Annotated[str, _d("the whole error as one line")] = ""
    link: Annotated[str | UnsetType, _d("infeasible: the worst link, e.g. (0,0)-(1,0)")] = UNSET
    lmin: Annotated[float | UnsetType | None,
                    _d("infeasible: material length the pattern needs (mm)")] = UNSET
    material: Annotated[float | UnsetType | None,
                        _d("infeasible: material length the link has (mm)")] = UNSET
    best: Annotated[float | UnsetType | None,
                    _d("infeasible: largest feasible value of the field")] = UNSET
    version: Annotated[int, _d("the pattern version still in force")] = 0

    @classmethod
    def from_error(cls, error: ParamError, version: int) -> PatternError:
        """The message for ``error`` while ``version`` stays in force."""
        return cls(**error.to_dict(), version=version)


_POSE = "[delta rad in (-pi, pi], phi rad >= 0, r mm] (canonical)"


ArmResult = Literal["pending", "armed", "refused", "disarmed"]


class ArmAnswer(Message, frozen=True, kw_only=True):
    """A tile's answer to the last arm or disarm request it received."""

    id: Annotated[str | int | None, _d("the request's id (null: a request without one)")]
    result: Annotated[ArmResult, _d("pending (kept until the tile is ready, within a "
                                    "timeout), armed, refused or disarmed")]
    reason: Annotated[str, _d("why it is pending or was refused")] = ""


class TileState(Message, frozen=True, kw_only=True):
    """``dms/tile/<id>/state``: one tile's state, at its state rate and on every change."""

    id: Annotated[int, _d("tile id")]
    index: Annotated[GridIndex, _d("grid index [i, j]")]
    material: Annotated[dict[str, float], _d("material length L per link direction (mm)")]
    backend: Annotated[str, _d("backend name")]
    rate: Annotated[float, _d("tick rate (Hz)")]
    t: Annotated[float | None, _d("array time of this tick (s); null before the clock")]
    mono: Annotated[float, _d("the tile's local monotonic time (s)")]
    version: Annotated[int, _d("pattern version in force (0: none)")]
    mode: Annotated[Mode, _d("control mode")]
    cmd: Annotated[Pose | None, _d(f"commanded pose {_POSE}; null when not commanding")]
    meas: Annotated[Pose, _d(f"measured pose {_POSE}; NaN (null in JSON) while unknown")]
    theta: Annotated[Legs, _d("measured leg angles (rad)")]
    speed: Annotated[Legs, _d("measured leg speeds (rad/s)")]
    theta_cmd: Annotated[Legs | None, _d("commanded leg angles (rad); null when not "
                                         "commanding")] = None
    alpha: Annotated[dict[str, float], _d("link extension α per direction (mm), the worst "
                                          "against the neighbour's shared poses (far below "
                                          "L: a bound, within how far those poses are "
                                          "apart)")]
    margin: Annotated[float | None, _d("min(L − α) over the links (mm); null without links")]
    reason: Annotated[str, _d("why the tile is in its mode, and why it deviates from its "
                              "pattern or ramp (e.g. which link's α limits it)")]
    applied: Annotated[float, _d("fraction of the step towards the pattern's pose (in hold: "
                                 "the ramp's) commanded this tick, 0–1: 1.0 following "
                                 "exactly (also when not commanding), below 1.0 held back "
                                 "by the α guard, the speed or acceleration bound, or "
                                 "the arm ramp")] = 1.0
    error: Annotated[str, _d("the last bad message or refused command")] = ""
    lateness: Annotated[float, _d("how late this tick woke after its deadline (s)")]
    offset: Annotated[float | None, _d("array time − local monotonic time (s); null before "
                                       "the clock")]
    offset_err: Annotated[float | None, _d("uncertainty of offset (s); null when unknown")]
    faults: Annotated[list[str], _d("active backend faults")]
    counters: Annotated[dict[str, int], _d("diagnostic counters (backend and agent)")]
    k: Annotated[float, _d("phase index of this tile in the pattern")]
    arm: Annotated[ArmAnswer | None, _d("answer to the last arm/disarm request")] = None


_DIR = _d("a link direction: N, E, S or W")
_HOPS = _d("tiles still to reach after this one")


class Forward(Message, frozen=True, kw_only=True):
    """``{"op": "forward", "dir", "hops", "cmd"}``: a command passed along a direction,
    delivered at each tile on the way while ``hops`` > 0."""

    op: Literal["forward"] = "forward"
    dir: Annotated[Direction, _DIR]
    hops: Annotated[int, Meta(ge=0), _HOPS] = 1
    cmd: Annotated[Command, _d("the command delivered at each tile")]


class Command(Message, frozen=True, omit_defaults=True):
    """``dms/tile/<id>/cmd`` and ``dms/arm``: ``{"op": ...}`` or the legacy ``{"arm": bool}``."""

    op: Annotated[Op | None, _d("the operation")] = None
    arm: Annotated[bool | None, _d("legacy form: true → arm, false → disarm")] = None
    reason: Annotated[str | None, _d("hold: why (shown in the tile state)")] = None
    dir: Annotated[Direction | None, _DIR] = None
    hops: Annotated[int, Meta(ge=0), _HOPS] = 1
    cmd: Annotated[Command | None, _d("forward: the command delivered along the way")] = None
    id: Annotated[str | int | None, _d("request id: the tiles' answers carry it "
                                       "(TileState.arm)")] = None

    def __post_init__(self) -> None:
        if self.op is None and self.arm is None:
            raise ParamError("op", None, "one of " + ", ".join(OPS) + " (or arm: true|false)")
        if self.op == "forward" and (self.dir is None or self.cmd is None):
            raise ParamError("forward", {"dir": self.dir, "cmd": self.cmd},
                             "a dir (N, E, S or W) and a cmd map")

    @property
    def action(self) -> str:
        """The operation, the legacy form resolved (``arm`` / ``disarm``)."""
        if self.op is not None:
            return self.op
        return "arm" if self.arm else "disarm"

    def forward(self) -> Forward:
        """A ``forward`` command as :class:`Forward` (ParamError for another op)."""
        if self.op != "forward":
            raise ParamError("op", self.op, "forward")
        assert self.dir is not None and self.cmd is not None  # checked in __post_init__
        return Forward(dir=self.dir, hops=self.hops, cmd=self.cmd)


class LinkShare(Message, frozen=True, omit_defaults=True):
    """``dms/link/<i>/<j>/<D>``: what a tile tells a neighbour each tick.

    A forwarded command travels alone: ``{"fwd": {...}}`` with no pose.
    """

    id: Annotated[int | None, _d("sender's tile id")] = None
    index: Annotated[GridIndex | None, _d("sender's grid index [i, j]")] = None
    t: Annotated[Finite | None, _d("array time the next pose is for (s)")] = None
    next: Annotated[FinitePose | None, _d(f"pose the sender plans to command at time t "
                                          f"{_POSE} (it may take less of the step)")] = None
    meas: Annotated[FinitePose | None, _d(f"measured pose now {_POSE}")] = None
    cmd: Annotated[FinitePose | None, _d(f"pose commanded now {_POSE}; absent when the "
                                         "sender does not command its legs")] = None
    mode: Annotated[Mode | None, _d("sender's control mode")] = None
    hb: Annotated[int | None, _d("heartbeat counter")] = None
    fwd: Annotated[Forward | None, _d("a forwarded command")] = None

    def __post_init__(self) -> None:
        if self.meas is None and self.fwd is None:
            raise ParamError("meas", None, "[delta, phi, r] finite numbers (or a fwd command)")

    @property
    def next_pose(self) -> list[float] | None:
        """``next``, or ``meas`` when the sender gave no plan."""
        return self.meas if self.next is None else self.next


class Roster(Message, frozen=True):
    """``dms/coordinator/roster``: the tiles up."""

    up: Annotated[list[str], _d("ids of the tiles up, in numeric order")]
    event: Annotated[str, _d("what changed (e.g. 'tile 3 up'); '' for the periodic put")] = ""
    t: Annotated[float | None, _d("array time (s)")] = None
