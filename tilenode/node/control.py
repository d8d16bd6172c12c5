"""The tile's control law for one tick. Pure: no I/O, no clocks (time is passed in).
Plain floats throughout: poses (δ, φ, r) and leg angles are tuples of three floats.

:meth:`Controller.tick` takes the array time, the measured legs and what the neighbours
last shared, and returns what to command (or that the backend must hold) and why. Every
command is one step from the last command, planned then filtered:

1. Target from the pattern in force (blended across version changes, ramped from the last
   command after arming); an unreachable target is never commanded (the legs brake).
2. The nominal step (:mod:`~tilenode.node.tracking`): onto the target when ``max_speed``
   and ``max_accel`` allow it, else catching up with it smoothly; in hold, braking to a
   stop at ``max_accel``; on the ramp to rest, a trapezoid from the current speed.
3. The α guard (:mod:`~tilenode.node.guard`) keeps the largest fraction of that step that
   keeps α ≤ L + tolerance on every link, slowing down smoothly near the limit; if only a
   harder stop than ``max_accel`` does, α wins and the tick says so (``over_accel``).

The tile shares the step it plans for the next tick (its next pose) and its current
command: a neighbour checks against both ends of the step this tile may take. The mode
lives in :class:`~tilenode.node.supervisor.Supervisor`, changed only through its methods.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from tilenode.core.arrayspec import LinkSpec
from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.core.kinematics import ZERO3, Legs, Pose, floats3, forward, inverse
from tilenode.core.patterns import Versioned
from tilenode.node import tracking
from tilenode.node.guard import AlphaGuard, Verdict
from tilenode.node.neighbours import Neighbour
from tilenode.node.supervisor import (
    ACTIVE,
    FAULT,
    HOLD,
    INACTIVE,
    MODES,
    STARTING,
    Supervisor,
)
from tilenode.node.versions import PatternVersions
from tilenode.wire.base import Mode


def _at_bound() -> float:
    """A braking step is at the acceleration bound: any smaller fraction exceeds it."""
    return 1.0

__all__ = ["ACTIVE", "FAULT", "HOLD", "INACTIVE", "MODES", "STARTING", "ControlConfig",
           "Controller", "Neighbour", "TickResult"]


@dataclass(frozen=True)
class ControlConfig:
    """Control parameters (s, rad, rad/s, rad/s², mm).

    ``max_speed``/``max_accel`` bound commanded leg motion (below the motor model's own
    limits); ``ramp_speed``/``ramp_accel`` the ramp to rest; ``blend`` is the duration of
    a pattern version change; ``rest`` the level rest pose (δ, φ, r). Near the material
    limit (within ``barrier_zone`` mm of it, or farther when approaching it fast) a tile
    moves towards it only as fast as it can still stop before it decelerating its legs at
    ``barrier_accel`` (below ``max_accel``: the rest of the bound absorbs the neighbours'
    motion).
    """

    rate_hz: float = 100.0
    tolerance: float = 0.0
    max_speed: float = 2.5
    max_accel: float = 40.0
    ramp_speed: float = 0.6
    ramp_accel: float = 3.0
    blend: float = 1.0
    rest: tuple[float, float, float] = (0.0, 0.0, 70.0)
    barrier_accel: float = 20.0
    barrier_zone: float = 1.0


@dataclass
class TickResult:
    """What to do this tick.

    ``applied`` is the fraction of the step towards the pattern's pose (in hold: towards
    the ramp's next pose) commanded this tick: 1.0 following exactly, 0.0 standing still.
    """

    mode: Mode
    cmd: Pose | None  # commanded pose (δ, φ, r); None → hold
    theta: Legs | None  # leg angles to command (rad); None → backend.hold()
    next_pose: Pose  # pose shared with neighbours for the next tick
    alpha: dict[str, float] = field(default_factory=dict)
    reason: str = ""
    version: int = 0
    applied: float = 1.0


class Controller:
    """Per-tile control state across ticks."""

    def __init__(
        self,
        links: Mapping[str, LinkSpec],
        config: ControlConfig | None = None,
        geometry: TileGeometry = DEFAULT_GEOMETRY,
        index: tuple[int, int] = (0, 0),
        supervisor: Supervisor | None = None,
    ) -> None:
        self.links = links
        self.config = cfg = config or ControlConfig()
        self.geometry = geometry
        self.index = index
        self.sup = supervisor or Supervisor()
        self.versions = PatternVersions(index, cfg.blend)
        self.guard = AlphaGuard(links, geometry, self._forward, cfg.tolerance,
                                cfg.barrier_accel, cfg.barrier_zone)
        self.theta_cmd: Legs | None = None
        self.cmd: Pose | None = None
        #: commanded leg speeds of the last tick (rad/s)
        self.speed: Legs = ZERO3
        #: this tick: the fraction of the step commanded (see :class:`TickResult`)
        self.applied = 1.0
        #: this tick: only a harder stop than max_accel kept α within the limit
        self.over_accel = False
        #: this tick's command: "follow" (the pattern), "brake" (to a stop), "rest" (the
        #: ramp to rest), or "" (none: the backend holds)
        self.step_kind = ""
        self._braking = False  # decelerating to a stop (hold or disarm while moving)
        self._target_prev: Legs | None = None  # the last tick's target (rad)
        self._target_speed: Legs | None = None  # and its velocity (rad/s)
        self._peeked: tuple[Pose, Legs | None] | None = None  # IK of the shared next target
        self._arm_from: tuple[float, Legs] | None = None
        self._arm_duration = 0.0
        rest_theta, ok = inverse(cfg.rest, geometry)
        self._rest_theta: Legs | None = rest_theta if ok else None

    def _forward(self, theta: Legs) -> Pose:
        return forward(theta, self.geometry)

    # ----- views --------------------------------------------------------
    @property
    def mode(self) -> Mode:
        return self.sup.mode

    @property
    def reason(self) -> str:
        return self.sup.reason

    @property
    def resting(self) -> bool:
        """True while ramping to the rest pose."""
        return self.sup.resting

    @property
    def braking(self) -> bool:
        """True while a tile that stopped following its pattern decelerates to a stop."""
        return self._braking

    @property
    def current(self) -> Versioned | None:
        return self.versions.current

    @property
    def previous(self) -> Versioned | None:
        return self.versions.previous

    @property
    def k(self) -> float:
        """Phase index under the pattern in force (depends on its Δ)."""
        return self.versions.k()

    # ----- inputs -------------------------------------------------------
    def reset_patterns(self) -> None:
        """Forget every pattern (a new coordinator epoch restarted array time and versions)."""
        self.versions.reset()
        if self.sup.mode == ACTIVE:
            self.enter_hold("coordinator restarted")

    def offer_pattern(self, v: Versioned) -> bool:
        """A pattern message arrived; returns True if it is new."""
        return self.versions.offer(v)

    def arm(self, t: float, theta_meas: Legs, from_start: bool = False) -> None:
        """Start (or resume) following the pattern, ramping from the measured legs.

        A tile that is already active ignores it; one still being commanded (braking or
        ramping to rest) ramps on from its current setpoint and speed, not from the
        measured legs that lag it."""
        if self.sup.mode == ACTIVE and self.sup.armed:
            return
        self._start_ramp(t, self.theta_cmd if self.theta_cmd is not None else theta_meas)
        self._braking = False
        self.sup.arm(from_start)

    def disarm(self, reason: str = "disarmed") -> None:
        """Stop following the pattern (the legs brake to a stop, then hold)."""
        moving = self.sup.mode == ACTIVE
        self.sup.disarm(reason)
        if moving:
            self._brake_from_here()

    def enter_hold(self, reason: str, rest: bool = False) -> None:
        """Stop following the pattern: brake to a stop within ``max_accel`` from the speed
        the legs are commanded at, then hold; with ``rest`` ramp to the rest pose from that
        speed instead."""
        if self.sup.hold(reason, rest) and not rest:
            self._brake_from_here()

    def enter_fault(self, reason: str, device: bool = False) -> None:
        self.sup.fault(reason, device)
        self._braking = False

    def _brake_from_here(self) -> None:
        self._braking = self.theta_cmd is not None and any(v != 0.0 for v in self.speed)

    def _start_ramp(self, t: float, theta_meas: Legs) -> None:
        if self.theta_cmd is None:
            self.speed = ZERO3
        self.theta_cmd = floats3(theta_meas)
        self.cmd = self._forward(self.theta_cmd)
        self._arm_from = (t, self.theta_cmd)
        self._arm_duration = 0.0  # computed on the first tick from the distance
        self._target_prev = self._target_speed = None

    # ----- the tick -----------------------------------------------------
    def pattern_pose(self, t: float) -> Pose | None:
        """Target pose at array time t from the versions in force (blended)."""
        return self.versions.pose(t)

    def pattern_pose_peek(self, t: float) -> Pose | None:
        """Target at a future time, as :meth:`pattern_pose` will give it, without
        consuming pending versions."""
        return self.versions.peek(t)

    def tick(self, t: float, dt: float, theta_meas: Legs, neighbours: Mapping[str, Neighbour],
             meas_pose: Pose | None = None) -> TickResult:
        """One control step at array time ``t`` (s) with period ``dt`` (s).

        ``meas_pose`` is forward(theta_meas) if the caller has it already.
        """
        versions = self.versions
        target = versions.pose(t)
        cur = versions.current
        version = cur.version if cur else 0
        theta_meas = floats3(theta_meas)
        if meas_pose is None:
            meas_pose = self._forward(theta_meas)
        sup = self.sup
        self.applied, self.over_accel, self.step_kind = 1.0, False, ""
        if target is not None:
            sup.pattern_known()
        if sup.mode == HOLD and sup.resting:
            self._braking = False
            return self._stop_step(t, dt, theta_meas, neighbours, version, rest=True)
        if self._braking and sup.mode in (HOLD, INACTIVE):
            return self._stop_step(t, dt, theta_meas, neighbours, version, rest=False)
        self._braking = False
        if sup.mode != ACTIVE or target is None:
            self.theta_cmd, self.cmd, self.speed = None, None, ZERO3
            self._peeked = None
            return TickResult(sup.mode, None, None, meas_pose,
                              self.guard.measured(meas_pose, neighbours), sup.reason, version)
        if self.theta_cmd is None:
            self._start_ramp(t, theta_meas)
        theta_c = self.theta_cmd
        assert theta_c is not None  # set by _start_ramp
        cfg = self.config
        self.step_kind = "follow"
        self.guard.begin(neighbours, t, dt)
        goal = self._ik(target)
        if goal is None:  # never command an unreachable pose: brake where we are
            self._target_prev = self._target_speed = None
            nom = tracking.brake(theta_c, self.speed, dt, cfg.max_accel)
            v = self._step(theta_c, nom, None, _at_bound, dt)
            self.applied = 0.0
            why = v.why or "target outside the workspace: braking"
            sup.note(why)
            return self._result(ACTIVE, v, version, t, dt, why, tracking_next=False)
        theta_t = self._arm_ramp(t, goal, commit=True)
        nom, exact = tracking.follow(theta_c, self.speed, theta_t, self._target_prev,
                                     self._target_speed, dt, cfg.max_speed, cfg.max_accel)
        pose_nom = target if exact and theta_t is goal else None
        speed = self.speed
        v = self._step(theta_c, nom, pose_nom, lambda: tracking.accel_floor(
            theta_c, speed, nom, dt, cfg.max_accel), dt)
        tp = self._target_prev
        self._target_speed = None if tp is None else (
            (theta_t[0] - tp[0]) / dt, (theta_t[1] - tp[1]) / dt, (theta_t[2] - tp[2]) / dt)
        self._target_prev = theta_t
        following = exact and v.s == 1.0 and theta_t is goal
        self.applied = 1.0 if following else tracking.fraction(theta_c, v.theta, goal)
        why = v.why
        if not why and not following:
            why = "arming: ramping to the pattern" if self._arm_from is not None else \
                "catching up with the pattern (leg speed or acceleration bound)"
        sup.note(why)
        return self._result(ACTIVE, v, version, t, dt, why, tracking_next=True)

    # ----- steps --------------------------------------------------------
    def _step(self, theta_c: Legs, nom: Legs, pose_nom: Pose | None,
              s_lo: Callable[[], float], dt: float) -> Verdict:
        """Clamp the nominal step to the leg limits, filter it, make it the command (every
        fraction of a step between poses within the limits is within them)."""
        lo, hi = self.geometry.theta_min, self.geometry.theta_max
        if not (lo <= nom[0] <= hi and lo <= nom[1] <= hi and lo <= nom[2] <= hi):
            nom, pose_nom = floats3(self.geometry.clamp_legs(list(nom))), None
        assert self.cmd is not None
        v = self.guard.filter(theta_c, self.cmd, nom, pose_nom, s_lo, dt, self.speed)
        th = v.theta
        self.speed = ((th[0] - theta_c[0]) / dt, (th[1] - theta_c[1]) / dt,
                      (th[2] - theta_c[2]) / dt)
        self.theta_cmd, self.cmd = th, v.pose
        self.over_accel = v.over_accel
        return v

    def _result(self, mode: Mode, v: Verdict, version: int, t: float, dt: float, why: str,
                tracking_next: bool) -> TickResult:
        return TickResult(mode, v.pose, v.theta, self._plan_next(t, dt, tracking_next), v.alphas,
                          why, version, self.applied)

    def _plan_next(self, t: float, dt: float, following: bool) -> Pose:
        """The pose this tile plans to command next tick (shared with the neighbours): the
        nominal step from the command just made, before any α filtering."""
        th, sp, cfg = self.theta_cmd, self.speed, self.config
        assert th is not None and self.cmd is not None
        if not following:
            if self.sup.resting and self._rest_theta is not None:
                return self._forward(tracking.to_rest(th, sp, self._rest_theta, cfg.ramp_speed,
                                                      cfg.ramp_accel, cfg.max_accel, dt))
            if not any(sp):
                return self.cmd
            return self._forward(tracking.brake(th, sp, dt, cfg.max_accel))
        nxt = self.versions.peek(t + dt)
        goal = None if nxt is None else self._ik(nxt, keep=True)
        if nxt is None or goal is None:
            return self._forward(tracking.brake(th, sp, dt, cfg.max_accel))
        theta_t = self._arm_ramp(t + dt, goal, commit=False)
        nom, exact = tracking.follow(th, sp, theta_t, self._target_prev,
                                     self._target_speed, dt, cfg.max_speed, cfg.max_accel)
        return nxt if exact and theta_t is goal else self._forward(nom)

    def _stop_step(self, t: float, dt: float, theta_meas: Legs,
                   neighbours: Mapping[str, Neighbour], version: int, rest: bool,
                   ) -> TickResult:
        """Hold or disarm while moving: brake to a stop at max_accel; or the ramp to rest
        (from the legs' commanded speed); α permitting."""
        cfg = self.config
        if self.theta_cmd is None:  # never commanded: ramp from the measured legs
            self.theta_cmd, self.cmd, self.speed = theta_meas, self._forward(theta_meas), ZERO3
        theta_c, speed = self.theta_cmd, self.speed
        self.step_kind = "rest" if rest else "brake"
        self.guard.begin(neighbours, t, dt)
        rest_theta = self._rest_theta or theta_c
        if rest:
            nom = tracking.to_rest(theta_c, speed, rest_theta, cfg.ramp_speed, cfg.ramp_accel,
                                   cfg.max_accel, dt)
            v = self._step(theta_c, nom, None, lambda: tracking.accel_floor(
                theta_c, speed, nom, dt, cfg.max_accel), dt)
            if all(abs(a - b) < 1e-4 for a, b in zip(v.theta, rest_theta, strict=True)) and \
                    all(abs(x) < 1e-6 for x in self.speed):
                self.sup.at_rest()
        else:
            v = self._step(theta_c, tracking.brake(theta_c, speed, dt, cfg.max_accel), None,
                           _at_bound, dt)
            self._braking = any(self.speed)
        self.applied = v.s
        return self._result(self.sup.mode, v, version, t, dt, v.why, tracking_next=False)

    # ----- helpers ------------------------------------------------------
    def _ik(self, pose: Pose, keep: bool = False) -> Legs | None:
        """Leg angles of a reachable pose, else None. The pose shared as next is solved a
        tick ahead (``keep``); the next tick reuses that solution for the same pose."""
        p = self._peeked
        if p is not None and p[0] == pose:
            theta = p[1]
        else:
            th, ok = inverse(pose, self.geometry)
            theta = th if ok else None
        self._peeked = (pose, theta) if keep else None
        return theta

    def _arm_ramp(self, t: float, theta_t: Legs, commit: bool) -> Legs:
        """The target during the arm ramp (``theta_t`` itself once it is over, and then
        with ``commit`` the ramp ends)."""
        if self._arm_from is None:
            return theta_t
        t0, th0 = self._arm_from
        if self._arm_duration == 0.0:
            dist = max(abs(a - b) for a, b in zip(theta_t, th0, strict=True))
            self._arm_duration = max(0.5, 1.5 * dist / self.config.ramp_speed)
        out = tracking.ramp(t - t0, self._arm_duration, th0, theta_t)
        if out is theta_t and commit:
            self._arm_from = None
        return out
