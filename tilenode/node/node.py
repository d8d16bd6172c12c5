"""The sans-I/O tile node: one tile's whole tick as a pure object.

:meth:`TileNode.tick` takes the local monotonic time (s), the measured legs and the
messages received since the last tick, and returns what to do: the leg command (or hold),
the messages to put and the queries to ask. Inside: decoding, supervision (mode, arming,
health, the neighbour table — :mod:`~tilenode.node.supervisor`, :mod:`~tilenode.node.arming`,
:mod:`~tilenode.node.neighbours`), the clock estimate (:mod:`~tilenode.node.clocksync`), the
control law (:mod:`~tilenode.node.control`) and the state message
(:mod:`~tilenode.node.statemsg`). No transport, no asyncio, no clock: the
agent process (:mod:`tilenode.runtime.agent`) is a short loop around it. Its configuration and
output types are in :mod:`~tilenode.node.config`.
"""

from __future__ import annotations

import math

from tilenode.core.arrayspec import LinkSpec
from tilenode.core.kinematics import NAN3, ZERO3, Pose, floats3, forward
from tilenode.errors import ParamError
from tilenode.hardware.backends.base import LegState
from tilenode.node.arming import ARMED, REFUSED, ArmRequest
from tilenode.node.clocksync import ClockSync
from tilenode.node.config import NodeConfig, TickOutput
from tilenode.node.control import ACTIVE, FAULT, HOLD, Controller, TickResult
from tilenode.node.neighbours import NeighbourTable
from tilenode.node.statemsg import StateSchedule, state_message
from tilenode.runtime.transport import Message
from tilenode.wire.keys import OPPOSITE, Keys
from tilenode.wire.messages import (
    Clock,
    Command,
    Forward,
    LinkShare,
    PatternMessage,
    SyncReply,
    SyncRequest,
    decode,
    encode,
)

#: the commands a tile accepts when forwarded by a neighbour: only those that make it safer
FROM_NEIGHBOURS = ("hold", "disarm")
#: s between timestamped clock exchanges with the coordinator
SYNC_PERIOD = 0.5
#: s a tile that stopped commanding still shares its last command (its legs settle between
#: the measured pose and it, and the neighbours check both)
SETTLE = 0.15


class TileNode:
    """One tile's supervision and control, tick by tick."""

    def __init__(self, config: NodeConfig) -> None:
        self.config = config
        self.keys = k = Keys(config.prefix)
        self.links: dict[str, LinkSpec] = config.array.links_of(config.index)
        self.expected = set(config.array.links_of(config.index, known_only=True)) if \
            config.array.tiles else set()
        self.controller = Controller(self.links, config.control, config.geometry, config.index)
        self.sync = ClockSync(config.clock)
        self.neighbours = NeighbourTable(list(self.links), config.neighbour_timeout)
        #: counters published in the state (the runtime may add its own)
        self.stats: dict[str, int] = {"ticks": 0, "overruns": 0, "bad_messages": 0}
        self.lateness = 0.0
        self.last_error = ""
        idx = config.index
        # input keys → handler kind
        self._facing = {k.facing(idx, d): d for d in self.links}
        self._alive = {k.link_alive(s.neighbour): d for d, s in self.links.items()}
        self._cmd_key = k.tile_cmd(config.tile_id)
        self.link_keys = {d: k.link(idx, d) for d in self.links}
        self.state_key = k.tile_state(config.tile_id)
        self._hb = 0
        self._auto_armed = False
        self._pattern_epoch: object = None
        self._clock_lost = False
        self._clock_quiet_from = float("-inf")  # clock silence counts from here (local s)
        self._last_now: float | None = None
        self._next_sync = 0.0
        self._overruns = 0
        self._asked_pattern = False
        self._legs = LegState(NAN3, ZERO3, False, ())
        #: the operator's latest arm request and its answer (in every state)
        self.arming = ArmRequest(config.arm_wait)
        self._last_cmd: tuple[Pose | None, float] | None = None  # (pose, local s)
        #: the grid index [i, j] as the messages carry it
        self.grid_index = list(idx)
        #: mm, the material length L of each link direction
        self.material = {d: spec.material for d, spec in self.links.items()}
        rate = config.state_rate
        self._states = StateSchedule(1.0 / rate if 0 < rate < config.control.rate_hz else 0.0,
                                     config.phase)
        self._dt = 1.0 / config.control.rate_hz  # s, the control period
        # s of own stall beyond which silence proves nothing (clock, neighbours)
        self._clock_starved = 0.5 * self.sync.config.timeout
        self._neighbour_starved = 0.5 * config.neighbour_timeout

    # ----- what the runtime declares ------------------------------------------
    @property
    def subscriptions(self) -> list[str]:
        """Keys delivered through the inbox (clock, pattern, arm, this tile's commands)."""
        k = self.keys
        return [k.clock, k.pattern, k.arm, self._cmd_key]

    @property
    def polled(self) -> list[str]:
        """High-rate keys read once a tick: the neighbours' ports facing this tile."""
        return list(self._facing)

    @property
    def watched(self) -> list[str]:
        """Liveliness keys of the neighbours."""
        return list(self._alive)

    @property
    def tokens(self) -> list[str]:
        """Liveliness tokens this tile declares."""
        return [self.keys.tile_alive(self.config.tile_id), self.keys.link_alive(self.config.index)]

    @property
    def publishes(self) -> list[str]:
        """Keys this tile puts on (its link ports and its state)."""
        return [*self.link_keys.values(), self.state_key]

    # ----- the tick -----------------------------------------------------
    def tick(self, now: float, legs: LegState, messages: list[Message], *,
             lateness: float = 0.0, missed: bool = False) -> TickOutput:
        """One tick at local monotonic ``now`` (s), ``lateness`` s after its deadline;
        ``missed``: the loop overran (a whole period late)."""
        puts: list[tuple[str, bytes]] = []
        queries: list[tuple[str, bytes | None]] = []
        self.lateness = lateness
        self._legs = legs
        dt = self._dt
        if not self._asked_pattern:
            self._asked_pattern = True
            queries.append((self.keys.pattern, None))
        if now >= self._next_sync:
            # the next exchange on a grid spread by tile (as the ticks are): tiles sharing a
            # process or a router must not all ask the coordinator at once
            phase = self.config.phase
            self._next_sync = (math.floor(now / SYNC_PERIOD - phase) + 1 + phase) * SYNC_PERIOD
            queries.append((self.keys.clock_sync, encode(SyncRequest(now))))
        if missed:
            self.stats["overruns"] += 1
            self._overruns += 1
            if self._overruns >= self.config.overrun_limit:
                self.controller.enter_hold(f"{self._overruns} control-loop overruns in a row")
        else:
            self._overruns = 0
        for msg in messages:
            self._handle(msg, now, puts)
        offset = self.sync.advance(now)
        t = None if offset is None else now + offset
        theta = floats3(legs.theta)
        meas = forward(theta, self.config.geometry)
        self._check_health(now, dt, legs)
        if t is None:
            if self._state_due(now - lateness):
                puts.append((self.state_key, self._state(now, None, legs, None, meas)))
            return TickOutput(None, False, puts, queries)
        c = self.controller
        if self.arming.pending:
            self._retry_arm(now, t)
        if self.config.auto_arm and not self._auto_armed and self.can_arm(now)[0]:
            self._auto_armed = True
            c.arm(t, theta, from_start=True)
        # the legs had the real time since the last tick to move (bounded: a long stall
        # does not license a big step)
        dt_eff = dt if self._last_now is None else min(max(now - self._last_now, 0.25 * dt),
                                                       3 * dt)
        self._last_now = now
        # the table holds only this tile's link directions (heard through its ports), and
        # the controller reads it within the tick
        res = c.tick(t, dt_eff, theta, self.neighbours, meas)
        self.stats["ticks"] += 1
        if res.theta is not None:
            self._last_cmd = (res.cmd, now)
        elif self._last_cmd is not None and now - self._last_cmd[1] > SETTLE:
            self._last_cmd = None
        self._share(t + dt, res.next_pose, meas, None if self._last_cmd is None else
                    self._last_cmd[0], puts)
        if self._state_due(now - lateness):
            puts.append((self.state_key, self._state(now, t, legs, res, meas)))
        return TickOutput(res.theta, res.theta is None, puts, queries)

    def begin_shutdown(self) -> bool:
        """Start the ramp to the level rest pose; False if there is nothing to ramp (the
        tile was never commanded)."""
        c = self.controller
        if c.mode not in (ACTIVE, HOLD) and c.theta_cmd is None:
            return False
        c.enter_hold("shutting down", rest=True)
        return True

    def final_state(self, now: float, legs: LegState, reason: str = "stopped") -> bytes:
        """The last state message (after the device was told to hold)."""
        self.controller.sup.note(reason)
        return self._state(now, self.sync.array_time(now), legs, None,
                           forward(floats3(legs.theta), self.config.geometry))

    # ----- supervision --------------------------------------------------
    def can_arm(self, now: float) -> tuple[bool, str]:
        """Whether an arm would be accepted now, and why not."""
        nb = self.neighbours
        missing = nb.missing(self.expected)
        if missing:
            return False, "waiting for neighbour " + ",".join(missing)
        # a neighbour that just started may still stall while it warms up: wait for a
        # steady heartbeat before moving next to it
        unsteady = nb.unsteady(self.expected, now)
        if unsteady:
            return False, "waiting for a steady heartbeat from " + ",".join(unsteady)
        if self.controller.current is None:
            return False, "no pattern yet"
        if not self.sync.settled(now):
            return False, "clock estimate still settling"
        return True, ""

    def _check_health(self, now: float, dt: float, leg: LegState) -> None:
        c = self.controller
        if not leg.connected:
            if c.mode != FAULT:
                c.enter_fault("backend: " + ",".join(leg.faults or ("disconnected",)),
                              device=True)
            return
        c.sup.device_back()  # the device is back: it moves again only after a re-arm
        # how long this process was stalled before this tick: late to its deadline, or a
        # long gap since the last tick (a stall inside the previous tick)
        starved = self.lateness if self._last_now is None else max(
            self.lateness, now - self._last_now - dt)
        if starved > self._clock_starved:
            # silence during our own stall proves nothing (the coordinator's messages may
            # still be in the transport's queues): give it a whole timeout from now
            self._clock_quiet_from = now
        stale = self.sync.stale(now, self._clock_quiet_from)
        if not stale:
            self._clock_lost = False
        elif not self._clock_lost and c.mode in (ACTIVE, HOLD):
            # once per loss, also from hold: the issue is where the tile ends up
            self._clock_lost = True
            c.enter_hold("coordinator clock lost", rest=True)
            return
        if c.mode != ACTIVE:
            return
        if starved > self._neighbour_starved:
            return  # we were starved ourselves: silence now says nothing about the neighbours
        lost = self.neighbours.lost(self.expected, now)
        if lost is not None:
            c.enter_hold(f"neighbour {lost} lost")

    # ----- messages -----------------------------------------------------
    def _handle(self, msg: Message, now: float, puts: list[tuple[str, bytes]]) -> None:
        k = self.keys
        try:
            d = self._facing.get(msg.key)
            if d is not None:  # the neighbour links: nearly every message, so first
                share = decode(LinkShare, msg.payload)
                meas = share.meas
                if share.fwd is not None:
                    self._on_forward(d, share.fwd, msg.received, puts)
                if meas is None:
                    # a forwarded command travels alone (no poses; LinkShare needs them
                    # otherwise): it says nothing about the neighbour's pose
                    return
                nxt = share.next
                if nxt is None:
                    nxt = meas
                cmd = share.cmd
                self.neighbours.heard(d, (nxt[0], nxt[1], nxt[2]), (meas[0], meas[1], meas[2]),
                                      share.mode or "", msg.received,
                                      None if cmd is None else (cmd[0], cmd[1], cmd[2]), share.t)
                return
            d = self._alive.get(msg.key)
            if d is not None:
                self.neighbours.token(d, msg.kind == "put")
                return
            if msg.key == k.clock:
                self._on_clock(decode(Clock, msg.payload), msg.received)
            elif msg.key == k.clock_sync:
                r = decode(SyncReply, msg.payload)
                if r.t1 is not None and r.epoch in (None, self.sync.epoch):
                    self.sync.observe_exchange(r.t1, r.t, msg.received)
            elif msg.key == k.pattern:
                p = decode(PatternMessage, msg.payload)
                v = p.to_versioned()
                if p.epoch is not None and p.epoch != self._pattern_epoch:
                    if self._pattern_epoch is not None:
                        self.controller.reset_patterns()
                    self._pattern_epoch = p.epoch
                self.controller.offer_pattern(v)
            elif msg.key in (k.arm, self._cmd_key):
                self._on_command(decode(Command, msg.payload), now, puts)
        except ParamError as e:
            self.stats["bad_messages"] += 1
            self.last_error = f"{msg.key}: {e}"

    def _on_clock(self, clock: Clock, received: float) -> None:
        epoch = clock.epoch
        restarted = epoch is not None and self.sync.epoch is not None and epoch != self.sync.epoch
        ok = self.sync.observe(clock.t, received, epoch)
        c = self.controller
        if restarted:
            # a new coordinator restarted array time: the patterns of the old epoch (and
            # their apply_at) mean nothing on the new time base, whatever arrives first
            if self._pattern_epoch != epoch:
                c.reset_patterns()
                self._pattern_epoch = None
            if c.mode == ACTIVE:
                c.enter_hold("coordinator restarted")
        elif not ok and c.mode == ACTIVE:
            c.enter_hold("array time jumped")

    def _on_command(self, cmd: Command, now: float, puts: list[tuple[str, bytes]],
                    via: str | None = None) -> None:
        """Carry out a command; ``via`` is the link direction it was forwarded from (None:
        from the operator's keys)."""
        op = cmd.action
        c = self.controller
        if via is not None and op not in FROM_NEIGHBOURS:
            # a neighbour may only make the array safer: whatever enables motion comes only
            # from the keys the ACL reserves for the operator (one bad tile must not be
            # able to start its neighbours moving)
            self.last_error = f"{op} refused: forwarded from neighbour {via} (a neighbour " \
                f"may only {' or '.join(FROM_NEIGHBOURS)})"
            return
        if op == "arm":
            self.arming.request(cmd.id, now)
            self._retry_arm(now, self.sync.array_time(now))
        elif op == "disarm":
            c.disarm()
            self.arming.disarmed(cmd.id)
        elif op == "hold":
            c.enter_hold((cmd.reason or "hold requested")[:200])
            self._cancel_arm("a hold came before the tile was ready")
        elif op == "forward":
            self._forward(cmd.forward(), puts)

    def _retry_arm(self, now: float, t: float | None) -> None:
        """Carry out the pending arm request if the tile is ready; refuse it once its wait
        is over (:class:`~tilenode.node.arming.ArmRequest`)."""
        ok, why = self.can_arm(now)
        why = why or "no clock yet"
        got = self.arming.update(now, ok and t is not None, why)
        if got == ARMED:
            assert t is not None
            self.controller.arm(t, floats3(self._legs.theta))
        elif got == REFUSED:
            self.last_error = f"arm refused: {why}"

    def _cancel_arm(self, why: str) -> None:
        if self.arming.cancel(why):
            self.last_error = f"arm refused: {why}"

    def _forward(self, fwd: Forward, puts: list[tuple[str, bytes]]) -> None:
        """Pass a command along a direction, delivered at each tile on the way while
        hops > 0."""
        if fwd.dir not in self.links:
            raise ParamError("dir", fwd.dir, "one of this tile's links: " +
                             ",".join(sorted(self.links)))
        if fwd.hops > 1:
            nxt = Forward(dir=fwd.dir, hops=fwd.hops - 1, cmd=fwd.cmd)
            puts.append((self.link_keys[fwd.dir], encode(LinkShare(fwd=nxt))))

    def _on_forward(self, d: str, fwd: Forward, received: float,
                    puts: list[tuple[str, bytes]]) -> None:
        """A command forwarded by the neighbour in direction ``d``: carried out (if a
        neighbour may send it) and passed on the other way."""
        self._on_command(fwd.cmd, received, puts, via=d)
        out = OPPOSITE[d]
        if fwd.cmd.action in FROM_NEIGHBOURS and fwd.hops > 0 and out in self.link_keys:
            self._forward(Forward(dir=out, hops=fwd.hops, cmd=fwd.cmd), puts)

    # ----- outbound -----------------------------------------------------
    def _state_due(self, deadline: float) -> bool:
        """Whether this tick (due at local ``deadline`` s) sends the state
        (:class:`~tilenode.node.statemsg.StateSchedule`)."""
        sup, cur = self.controller.sup, self.controller.versions.current
        return self._states.due(deadline, (sup.mode, sup.reason, cur.version if cur else 0,
                                           self.last_error, self.arming.answer))

    def _share(self, t_next: float, next_pose: Pose, meas: Pose, cmd: Pose | None,
               puts: list[tuple[str, bytes]]) -> None:
        isfinite = math.isfinite
        if not (isfinite(meas[0]) and isfinite(meas[1]) and isfinite(meas[2]) and
                isfinite(next_pose[0]) and isfinite(next_pose[1]) and isfinite(next_pose[2])):
            return  # pose unknown (device not read yet): neighbours must not rely on us
        self._hb += 1
        payload = encode(LinkShare(
            id=self.config.tile_id, index=self.grid_index, t=t_next, next=list(next_pose),
            meas=list(meas), cmd=None if cmd is None else list(cmd),
            mode=self.controller.mode, hb=self._hb))
        for key in self.link_keys.values():
            puts.append((key, payload))

    def _state(self, now: float, t: float | None, leg: LegState, res: TickResult | None,
               meas: Pose) -> bytes:
        return state_message(self, now, t, leg, res, meas)
