"""Closed-loop object steering (pure): from tracked poses to pattern updates.

One pattern drives the whole array, so one object is steered at a time (the one whose
goal came last). From each pose the controller chooses

* the direction: for a sliding object along a grid axis (±x or ±y), the one with the
  larger remaining error, kept until that error is within ``axis_tol`` (axis-aligned
  moves cross the material between two tiles; corners between four tiles are avoided);
  for a rolling object along its rolling line (below), which may be a diagonal: a
  cylinder long enough to bridge a corner is carried over it;
* the pattern: the rolling pattern B for an object that rolls (a cylinder; it moves only
  across its axis, which the pose's orientation gives, snapped to a grid axis or a
  diagonal: a goal off that rolling line is reported unreachable before anything moves;
  along a diagonal B's P_s is scaled by 1/√2), the sliding 6-state cycle (the paper's
  Table III row for the array, e.g. ``S100_240``) for the others;
* on the goal tile, a centring tilt: every tile tilted slightly towards the goal and,
  for a sliding object, shaken up and down (the paper's remedy for a stuck object:
  vibration), so the object creeps to the centre;
* level tiles (φ_max = h_max = 0) once it is within ``hold_radius`` of the goal, kept
  while it stays within ``leave_radius``: the object rests on a level plate.

The intents and the pattern updates that carry them out are in
:mod:`sim.world.steer_patterns`, a rolling object's last tile in :mod:`sim.world.steer_roll`.
Every change is a plain update for ``dms/pattern/set``: the coordinator validates it like
any user's (tolerance, L_min on every link), and its rejection comes back as a pattern
error, which the controller reports. It never pushes on when it should not: a tile near
the object that is not active (killed, in hold or fault), or no progress for
``stuck_time`` s, makes the object ``stuck``: the array levels (tiles in hold stay in
hold) until the tiles can move it again or a new goal comes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from sim.world.steer_config import SteerConfig
from sim.world.steer_patterns import (
    LEVEL,
    ROLL,
    SLIDE,
    START_LEAD,
    Intent,
    intent_update,
)
from sim.world.steer_roll import (
    CATCH,
    CREEP,
    STOP,
    axis_errors,
    creep_tilt,
    heading_name,
    path_step,
    phase_index,
    pit_intent,
    roll_axis,
    roll_delta,
    roll_heading,
)
from tilenode.core.patterns import TWO_PI
from tilenode.wire.objects import ObjectGoal, ObjectPose, SteerStatus

__all__ = ["LEVEL", "ROLL", "SLIDE", "START_LEAD", "Intent", "Plan", "SteerConfig",
           "Steering", "roll_axis", "roll_heading"]

#: Headings of the centring tilt are rounded to this (rad), so it is re-planned only when
#: the direction to the goal really turns.
NUDGE_STEP = math.radians(15)
#: A centring tilt is kept while the way to the target turns by less than this (rad).
NUDGE_KEEP = math.radians(35)


@dataclass
class Plan:
    """What the controller wants the array to do: ``update`` for the coordinator (None:
    leave the pattern as it is) and the status to publish."""

    update: dict[str, Any] | None
    status: SteerStatus


@dataclass
class Steering:
    """The steering state of one object; ``motion`` is how it moves (roll or slide)."""

    config: SteerConfig
    name: str
    motion: str = SLIDE
    goal: tuple[float, float] | None = None
    goal_id: str | int | None = None
    mode: str = "idle"
    reason: str = ""
    since: float | None = None
    axis: str | None = None
    sent: Intent | None = None
    last_change: float = -math.inf
    best: float = math.inf
    best_at: float = 0.0
    rejected: str = ""
    unreachable: str = ""
    pit: tuple[float, float] | None = None  # a rolling object's last tile: (Δ rad, its k)
    line: float | None = None  # a rolling object's line (rad, [0, π)), kept per goal
    slow_since: float | None = None  # since when it has been slower than settle_speed
    tiles: dict[tuple[int, int], tuple[str, float]] = field(default_factory=dict)

    # ----- inputs -------------------------------------------------------
    def set_goal(self, goal: ObjectGoal, now: float) -> str:
        """Take a goal; returns "" or why it cannot be reached (also kept in
        :attr:`unreachable` until the next goal)."""
        self.unreachable = self._set_goal(goal, now)
        return self.unreachable

    def _set_goal(self, goal: ObjectGoal, now: float) -> str:
        c = self.config
        self.goal_id = goal.id
        self.rejected = ""
        if goal.stop or (goal.tile is None and goal.pos is None):
            self.goal, self.axis = None, None
            return ""
        if goal.tile is not None:
            i, j = goal.tile
            if not (0 <= i < c.cols and 0 <= j < c.rows):
                self.goal = None
                return f"tile {i},{j} is not on the {c.rows}x{c.cols} array"
            target = c.centre((i, j))
        else:
            assert goal.pos is not None
            target = (float(goal.pos[0]), float(goal.pos[1]))
            if not c.contains(*target):
                self.goal = None
                return f"({target[0]:g}, {target[1]:g}) mm is off the array"
        self.goal, self.axis, self.pit, self.line = target, None, None, None
        self.best, self.best_at = math.inf, now
        self.mode = "moving"
        self.since = now
        return ""

    def tile_state(self, index: tuple[int, int], mode: str, now: float) -> None:
        """A tile's latest mode (from its state), heard at ``now``."""
        self.tiles[index] = (mode, now)

    def pattern_rejected(self, message: str) -> None:
        """The coordinator refused the last update."""
        self.rejected = message

    # ----- the decision -------------------------------------------------
    def update(self, pose: ObjectPose, now: float) -> Plan:
        """The plan for the pose ``pose`` observed at local time ``now`` (s)."""
        c = self.config
        x, y = pose.pos[0], pose.pos[1]
        if self.unreachable:
            return self._plan(pose, None, "unreachable", self.unreachable, now, None)
        if self.goal is None:
            idle: Intent | None = ("level",) if self.sent not in (None, ("level",)) else None
            return self._plan(pose, idle, "idle", "no goal", now, None)
        gx, gy = self.goal
        ex, ey = gx - x, gy - y
        dist = math.hypot(ex, ey)
        slow = math.hypot(pose.vel[0], pose.vel[1]) <= c.settle_speed
        self.slow_since = (self.slow_since or now) if slow else None
        blocked = self.config.blocked(self.tiles, pose.pos[0], pose.pos[1], now)
        if blocked:  # the tiles that still move level: nothing pushes on
            return self._plan(pose, ("level",), "stuck", blocked, now, dist)
        # a rolling object is held only once it is slow: it may roll through the goal
        calm = self.slow_since is not None and now - self.slow_since >= c.calm_time / 4
        if (dist <= c.hold_radius and (calm or self.motion != ROLL)) or \
                (self.mode == "holding" and dist <= c.leave_radius):
            self.axis = None
            self.best, self.best_at = dist, now
            return self._plan(pose, self._stop_intent(pose), "holding",
                              f"within {c.hold_radius:g} mm", now, dist)
        if dist < self.best - c.stuck_progress:
            self.best, self.best_at = dist, now
        elif now - self.best_at > c.stuck_time:
            return self._plan(pose, ("level",), "stuck", f"no {c.stuck_progress:g} mm closer in "
                              f"{c.stuck_time:g} s", now, dist)
        if self.motion == ROLL:
            heading = self._heading(pose)
            ahead, along = axis_errors(ex, ey, heading)
            along = abs(along)
            if along > c.axis_tol:
                # a rolling object moves only across its axis, and no pattern turns it: a
                # goal off its rolling line is said so before anything moves
                self.axis = None
                name = heading_name(heading)
                off = {"x": "away along y", "y": "away along x"}.get(name, "off that line")
                return self._plan(pose, ("level",), "unreachable",
                                  f"it rolls only along {name}; the goal is {along:.0f} mm "
                                  f"{off}", now, dist)
            parked = self._park(pose, now, dist)
            if parked is not None:
                return parked
        elif abs(ex) <= c.centre_zone and abs(ey) <= c.centre_zone:
            # on the goal tile, off its centre: creep there down a slight, shaken tilt
            self.axis = None
            return self._centre(pose, self.goal, now, dist, f"{dist:.0f} mm from the goal")
        if self.motion == ROLL:  # its goal is on its rolling line (checked above)
            self.axis = heading_name(heading)
            delta = roll_delta(heading, ahead)
            way = f"along {'+' if ahead > 0 else '-'}{self.axis}" if self.axis in ("x", "y") \
                else f"along {self.axis}, Δ = {math.degrees(delta):.0f}°"
        else:
            if (self.axis == "x" and abs(ex) <= c.axis_tol) or \
                    (self.axis == "y" and abs(ey) <= c.axis_tol):
                self.axis = None
            if self.axis is None:
                self.axis = "x" if abs(ex) >= abs(ey) - 1.0 else "y"  # x first on a tie
            if self.axis == "x":
                delta = 0.0 if ex > 0 else math.pi
            else:
                delta = math.pi / 2 if ey > 0 else -math.pi / 2
            way = f"along {'+' if (ex if self.axis == 'x' else ey) > 0 else '-'}{self.axis}"
        want = (self.motion, delta)
        if self.motion != ROLL:  # along a cylinder's axis its place is no matter
            # a move in another direction (a turn, a redirect) starts afresh
            lateral = self._recentre(pose, now, dist, starting=self.sent != want)
            if lateral is not None:
                return lateral
        return self._plan(pose, want, "moving", self.rejected or way, now, dist)

    def _heading(self, pose: ObjectPose) -> float:
        """The line (rad) a rolling object rolls along: snapped from its orientation,
        then kept while it stays near (:func:`~sim.world.steer_roll.roll_heading`)."""
        self.line = roll_heading(pose.quat, self.line)
        return self.line

    def _stop_intent(self, pose: ObjectPose) -> Intent:
        """Where the array rests while it holds: level, or a rolling object's pit, level."""
        if self.motion != ROLL or self.goal is None:
            return ("level",)
        d, kg = self._pit(pose)
        return pit_intent(d, kg, STOP, 0.0)

    def _pit(self, pose: ObjectPose) -> tuple[float, float]:
        """The pit of a rolling object's goal (Δ along the way it rolls there, k of the goal
        tile), chosen once per goal."""
        if self.pit is None:
            assert self.goal is not None
            c = self.config
            heading = self._heading(pose)
            er = axis_errors(self.goal[0] - pose.pos[0], self.goal[1] - pose.pos[1],
                             heading)[0]
            d = roll_delta(heading, er)
            gi = min(max(round(self.goal[0] / c.spacing), 0), c.cols - 1)
            gj = min(max(round(self.goal[1] / c.spacing), 0), c.rows - 1)
            self.pit = (d, phase_index((gi, gj), d))
        return self.pit

    def _park(self, pose: ObjectPose, now: float, dist: float) -> Plan | None:
        """A rolling object on its last stretch (from the gap before the goal tile along the
        way it rolls, along a diagonal once over the goal plate; the error along its axis
        within ``axis_tol``): catch it in the goal tile's pit, then creep it to the centre
        (steer_roll). None: not there yet."""
        c = self.config
        assert self.goal is not None
        ex, ey = self.goal[0] - pose.pos[0], self.goal[1] - pose.pos[1]
        heading = self._heading(pose)
        er, ea = axis_errors(ex, ey, heading)
        step = path_step(heading)
        if abs(ea) > c.axis_tol or abs(er) > (c.catch_range if step == 1.0 else
                                              c.catch_range_diagonal):
            return None
        self.axis = None
        d, kg = self._pit(pose)
        ahead = ex * math.cos(d) + ey * math.sin(d)  # the goal's distance along Δ (mm)
        speed = math.hypot(pose.vel[0], pose.vel[1])
        caught = self.sent is not None and self.sent[0] == "pit" and self.sent[3] == CATCH
        calm = self.slow_since is not None and now - self.slow_since >= c.calm_time
        # the catch leaves it in the corner at the goal plate's near edge (≈ 75 mm out);
        # along a diagonal it may roll back as far as the corner between four tiles before
        # the goal plate (D/√2 out), its ends on the two plates beside the path
        near = abs(er) <= (c.edge / 2 if step == 1.0 else c.spacing * step / 2) + 15.0
        if not near or speed > 2.5 * c.catch_speed or (caught and (not calm or
                                                                 speed > c.catch_speed)):
            # arriving (or rolling fast): every tile tilted up the way it came, so it stops
            # against the goal tile's rising plate (kept until it is calm: each change of
            # the pit's shape would pump it); never the other way, which at an edge of the
            # array would roll it off
            return self._plan(pose, pit_intent(d, kg, CATCH, -c.catch_tilt), "centring",
                              f"catching it on the goal tile, {dist:.0f} mm away", now, dist)
        if dist <= c.hold_radius:
            # within the hold, only not calm yet: let it settle in the level pit (a creep
            # or a shaken slide now would only move it on)
            return self._plan(pose, pit_intent(d, kg, STOP, 0.0), "centring",
                              f"{dist:.0f} mm from the goal, settling", now, dist)
        if abs(er) <= c.hold_radius / 2 and abs(ea) > c.hold_radius / 2:
            # across its axis it is there; along it only a slide brings it closer
            return self._centre(pose, self.goal, now, dist, f"{dist:.0f} mm from the goal, "
                                "along its axis", slide=True)
        was = self.sent[4] if self.sent is not None and self.sent[0] == "pit" else 0.0
        toward = creep_tilt(ahead, c.nudge_roll)
        if speed > c.settle_speed:
            if was * toward > 0:  # it rolls to the centre: level (it stops within ~3 mm
                # per mm/s)
                return self._plan(pose, pit_intent(d, kg, STOP, 0.0), "centring",
                                  f"{dist:.0f} mm from the goal, settling", now, dist)
            toward = was  # still walled on its near side: keep the tilt, let it settle
        # the plate turns from the catch to the creep in steps of creep_step a replan:
        # turned at once it releases the object from the corner with ~130 mm/s
        tilt = was + max(-c.creep_step, min(c.creep_step, toward - was))
        return self._plan(pose, pit_intent(d, kg, CREEP, round(tilt, 4)), "centring",
                          f"{dist:.0f} mm from the goal, plate {tilt:+.3f} rad", now, dist)

    def _recentre(self, pose: ObjectPose, now: float, dist: float, starting: bool,
                  ) -> Plan | None:
        """Centre the object on the tile it is on when it is off the line it is to travel
        along (by more than ``lateral_tol`` before a move, twice that during one): a move
        along a row or column drifts it sideways, and at the array's edge that throws it
        off."""
        c = self.config
        x, y = pose.pos[0], pose.pos[1]
        i = min(max(round(x / c.spacing), 0), c.cols - 1)
        j = min(max(round(y / c.spacing), 0), c.rows - 1)
        cx, cy = c.centre((i, j))
        if abs(x - cx) > c.centre_zone or abs(y - cy) > c.centre_zone:
            return None  # in a gap: nothing to centre on
        lateral = (y - cy) if self.axis == "x" else (x - cx)
        if abs(lateral) <= c.lateral_tol * (1 if starting or self.mode == "centring" else 2):
            return None
        return self._centre(pose, (cx, cy), now, dist,
                            f"centring on tile ({i},{j}) before moving along {self.axis}")

    def _centre(self, pose: ObjectPose, target: tuple[float, float], now: float, dist: float,
                reason: str, slide: bool | None = None) -> Plan:
        """Settle (level) while it still moves fast, then creep towards ``target``; a
        rolling object is rolled there unless ``slide`` (then along its axis, shaken)."""
        c = self.config
        ex, ey = target[0] - pose.pos[0], target[1] - pose.pos[1]
        speed = math.hypot(pose.vel[0], pose.vel[1])
        slide = self.motion != ROLL if slide is None else slide
        creeping = self.sent is not None and self.sent[0] == "nudge"
        if speed > c.settle_speed * (2 if creeping else 1):
            # it arrives with the momentum of the move, or the creep turned into a slide:
            # stop pushing, let it settle
            return self._plan(pose, self._stop_intent(pose), "centring", reason + ", settling",
                              now, dist)
        if slide and self.motion == ROLL:  # exactly along its axis: no tilt to roll it
            across = self._heading(pose)
            heading = math.remainder(across + math.copysign(math.pi / 2, axis_errors(
                ex, ey, across)[1]), TWO_PI)
        else:
            heading = math.atan2(ey, ex)
            if creeping and self.sent is not None and \
                    abs(math.remainder(heading - self.sent[1], TWO_PI)) < NUDGE_KEEP:
                heading = self.sent[1]  # nearly the same way: keep the tilt (changes blend)
            else:
                heading = math.remainder(round(heading / NUDGE_STEP) * NUDGE_STEP, TWO_PI)
        return self._plan(pose, ("nudge", heading, slide), "centring", reason, now, dist)

    def pattern_update(self, intent: Intent, pose: ObjectPose) -> dict[str, Any] | None:
        """The ``dms/pattern/set`` update that starts ``intent`` now, or None when it must
        wait for its moment (:func:`~sim.world.steer_patterns.intent_update`)."""
        return intent_update(intent, pose, self.config)

    def _plan(self, pose: ObjectPose, want: Intent | None, mode: str, reason: str,
              now: float, dist: float | None) -> Plan:
        if mode != self.mode:
            self.mode, self.since = mode, now
        update = None
        # stopping (level) is never held back by the re-planning interval
        stop = want == ("level",) or (want is not None and want[0] == "pit" and
                                      want[3] in (CATCH, STOP))
        if want is not None and want != self.sent and (
                stop or now - self.last_change >= self.config.replan):
            update = self.pattern_update(want, pose)
            if update is None:
                reason += " (waiting for the cycle to start)"
                if dist is not None:
                    # a deliberate wait (up to a cycle, 60 s for the 6-state one, while the
                    # last pattern may still carry it away after a redirect): progress is
                    # measured from where the move starts
                    self.best, self.best_at = dist, now
            else:
                self.sent, self.last_change = want, now
        self.reason = reason
        delta = self.sent[1] if self.sent and self.sent[0] != "level" else None
        status = SteerStatus(name=self.name, t=pose.t, mode=mode,  # type: ignore[arg-type]
                             goal=list(self.goal) if self.goal else None, distance=dist,
                             delta=delta, reason=reason, id=self.goal_id, since=self.since)
        return Plan(update, status)

