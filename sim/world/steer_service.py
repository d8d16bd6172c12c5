"""The steering process (``sim steer``): tracked poses and goals in, pattern updates out.

Keys: it reads ``dms/object/*/pose`` (from the world or a camera tracker),
``dms/object/*/goal``, ``dms/tile/*/state`` (which tiles can move) and
``dms/pattern/error``; it puts its pattern changes on ``dms/pattern/set`` as any user would
(JSON) and publishes ``dms/object/<name>/steer`` (5 Hz, and at once on a change). The
decisions are :class:`sim.world.steer.Steering`'s.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections.abc import Callable

from sim.objects.specs import OBJECTS
from sim.world.steer import ROLL, SLIDE, Plan, SteerConfig, Steering
from tilenode.errors import ParamError
from tilenode.runtime.transport import Inbox, Message, Transport
from tilenode.wire.keys import Keys
from tilenode.wire.messages import ObjectGoal, ObjectPose, PatternError, TileState, decode, encode

log = logging.getLogger(__name__)


def default_motion(name: str) -> str:
    """How an object of this instance name moves (``rod2`` is the second ``rod``): a
    preset whose shape is a cylinder rolls, everything else slides."""
    spec = OBJECTS.get(name.rstrip("0123456789"))
    return ROLL if spec is not None and spec.shape == "cylinder" else SLIDE


class SteerService:
    """Steers the objects it hears about; one at a time (the one whose goal came last)."""

    def __init__(self, config: SteerConfig, prefix: str = "dms",
                 motions: dict[str, str] | None = None,
                 clock: Callable[[], float] = time.monotonic, rate: float = 10.0) -> None:
        self.config = config
        self.keys = Keys(prefix)
        self.clock = clock
        self.rate = rate
        self.motions = dict(motions or {})
        self.steering: dict[str, Steering] = {}
        self.active: str | None = None
        self.inbox = Inbox()
        self._states: dict[str, tuple[bytes, float]] = {}  # key → newest state, arrival
        self._poses: dict[str, ObjectPose] = {}
        self._published: dict[str, tuple[float, tuple]] = {}
        self.transport: Transport | None = None
        self.updates: list[dict] = []

    def attach(self, transport: Transport) -> None:
        k = self.keys
        self.transport = transport
        transport.subscribe(k.all_object_poses, self.inbox.push)
        transport.subscribe(f"{k.prefix}/object/*/goal", self.inbox.push)
        transport.subscribe(k.pattern_error, self.inbox.push)
        # states arrive at every tick of every tile: keep the newest per tile, decode later
        transport.subscribe(k.all_states, self._on_state)

    def _on_state(self, msg: Message) -> None:
        self._states[msg.key] = (msg.payload, msg.received)

    def _steering(self, name: str) -> Steering:
        s = self.steering.get(name)
        if s is None:
            s = self.steering[name] = Steering(self.config, name,
                                               self.motions.get(name, default_motion(name)))
        return s

    def step(self, now: float) -> list[Plan]:
        """Handle what arrived and plan for every object; returns the plans made."""
        for msg in self.inbox.drain():
            self._handle(msg, now)
        states = list(self._states.values())
        for payload, heard in states:
            try:
                st = decode(TileState, payload)
            except ParamError:
                continue
            for s in self.steering.values():
                s.tile_state((st.index[0], st.index[1]), st.mode, heard)
        plans = []
        for name, pose in self._poses.items():
            s = self._steering(name)
            plan = s.update(pose, now)
            if self.active is not None and name != self.active:
                plan.update = None  # one pattern for the array: only the active object's
            plans.append(plan)
            if plan.update is not None:
                self._put_pattern(plan.update)
            self._publish(plan, now)
        return plans

    def _handle(self, msg: Message, now: float) -> None:
        parts = msg.key.split("/")
        try:
            if msg.key.endswith("/pose"):
                p = decode(ObjectPose, msg.payload)
                self._poses[p.name] = p
                self._steering(p.name)
            elif msg.key.endswith("/goal"):
                name = parts[-2]
                goal = decode(ObjectGoal, msg.payload)
                why = self._steering(name).set_goal(goal, now)
                if why:
                    log.warning("goal for %s: %s", name, why)
                elif not goal.stop and (goal.tile is not None or goal.pos is not None):
                    self.active = name
                    log.info("goal for %s: %s", name, goal.to_dict())
            elif msg.key == self.keys.pattern_error:
                err = decode(PatternError, msg.payload)
                if self.active is not None:
                    self.steering[self.active].pattern_rejected(err.message)
                log.warning("pattern update rejected: %s", err.message)
        except ParamError as e:
            log.warning("bad message on %s: %s", msg.key, e)

    def _put_pattern(self, update: dict) -> None:
        self.updates.append(update)
        log.info("pattern update: %s", update)
        if self.transport is not None:
            self.transport.put(self.keys.pattern_set, json.dumps(update).encode())

    def _publish(self, plan: Plan, now: float) -> None:
        st = plan.status
        sig = (st.mode, st.reason, tuple(st.goal) if st.goal else None, st.delta, st.id)
        last = self._published.get(st.name)
        if last is not None and last[1] == sig and now - last[0] < 0.2:
            return
        self._published[st.name] = (now, sig)
        if self.transport is not None:
            self.transport.put(self.keys.object_steer(st.name), encode(st), reliable=False)

    async def run(self, stop: asyncio.Event, transport: Transport) -> None:
        """Serve on ``transport`` until ``stop`` is set."""
        self.attach(transport)
        period = 1.0 / self.rate
        while not stop.is_set():
            self.step(self.clock())
            try:
                async with asyncio.timeout(period):
                    await stop.wait()
            except TimeoutError:
                pass
