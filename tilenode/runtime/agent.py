"""The tile agent: one tile's process edge around the pure :class:`~tilenode.node.TileNode`.

Each tick, on absolute deadlines aligned to array time (default 100 Hz)::

    legs = backend.read()
    out = node.tick(now, legs, inbox.drain() + polled links)
    backend.command(out.theta) or backend.hold()
    transport.put(key, payload) for each of out.puts; transport.query(...) for out.queries

Nothing else happens here: lifecycle (open the backend, declare, run, ramp to rest on
stop, withdraw, close), scheduling and fault injection for tests.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from tilenode.core.arrayspec import ArraySpec, Index
from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.hardware.backends.base import Backend
from tilenode.node.clocksync import ClockConfig
from tilenode.node.config import NodeConfig, TickOutput
from tilenode.node.control import ACTIVE, ControlConfig
from tilenode.node.node import TileNode
from tilenode.node.scheduler import Deadlines
from tilenode.runtime.held import HeldPuts
from tilenode.runtime.transport import Inbox, Publisher, Subscription, Transport
from tilenode.runtime.zconfig import ZenohOptions

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FaultInjection:
    """Test options that make a real agent misbehave (all off by default).

    ``stall``: block the control loop (not the transport's threads) for ``stall`` s,
    ``stall_count`` times ``stall_every`` s apart, from ``stall_at`` s after start.
    ``clock_offset`` (s) and ``clock_drift`` (ppm) skew this agent's monotonic clock,
    as if it ran on another host. ``die_at``: the agent stops ``die_at`` s after its first
    active tick as if its process were killed (no ramp, no last state; its tokens
    vanish), while the other agents of its process carry on.
    """

    stall: float = 0.0
    stall_at: float = 0.0
    stall_count: int = 1
    stall_every: float = 0.5
    clock_offset: float = 0.0
    clock_drift: float = 0.0
    die_at: float | None = None

    def clock(self, base: Callable[[], float]) -> Callable[[], float]:
        if not (self.clock_offset or self.clock_drift):
            return base
        t0 = base()
        scale = 1.0 + self.clock_drift * 1e-6
        return lambda: t0 + (base() - t0) * scale + self.clock_offset


@dataclass(frozen=True)
class AgentConfig:
    """Everything one agent needs, built once by the CLI (or a test): the node's settings
    (:attr:`node`), where to connect, the shutdown ramp (s) and fault injection."""

    tile_id: int
    index: Index
    array: ArraySpec
    zenoh: ZenohOptions = field(default_factory=ZenohOptions)
    control: ControlConfig = field(default_factory=ControlConfig)
    clock: ClockConfig = field(default_factory=ClockConfig)
    geometry: TileGeometry = DEFAULT_GEOMETRY
    auto_arm: bool = False
    neighbour_timeout: float = 0.12  # s without a link message → neighbour lost
    overrun_limit: int = 5  # consecutive overruns (ticks a whole period late) → hold
    #: tick deadlines at array time (n + tick_phase)·period; None spreads tiles by id
    tick_phase: float | None = None
    #: Hz of state messages (0 or ≥ the tick rate: every tick); link messages every tick
    state_rate: float = 0.0
    shutdown_ramp: float = 3.0  # s allowed for the ramp to rest on SIGTERM
    faults: FaultInjection = field(default_factory=lambda: FaultInjection())

    def node(self, backend: str = "sim") -> NodeConfig:
        """The pure node's configuration."""
        return NodeConfig(
            tile_id=self.tile_id, index=self.index, array=self.array, control=self.control,
            clock=self.clock, geometry=self.geometry, auto_arm=self.auto_arm,
            neighbour_timeout=self.neighbour_timeout, overrun_limit=self.overrun_limit,
            tick_phase=self.tick_phase, prefix=self.zenoh.prefix, backend=backend,
            state_rate=self.state_rate)


class Agent:
    """One tile agent on a transport. ``clock`` is the monotonic clock (s), injectable."""

    def __init__(self, config: AgentConfig, backend: Backend,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config
        self.backend = backend
        self.clock = config.faults.clock(clock)
        self.node = TileNode(config.node(backend.name))
        self.inbox = Inbox()
        self._stalls_left = config.faults.stall_count if config.faults.stall > 0 else 0
        self._next_stall = self.clock() + config.faults.stall_at
        self._pubs: dict[str, Publisher] = {}
        self._polled: list[Subscription] = []
        self._transport: Transport | None = None
        #: where this agent's state puts wait to travel with its process's others (set by
        #: the loop of a group; None: put at once)
        self.telemetry: HeldPuts | None = None
        #: where this agent's link puts that leave the process wait until no tick of the
        #: group is due (set by the loop of a group; None: put at once)
        self.outbox: HeldPuts | None = None
        self._leaving: frozenset[str] = frozenset()

    @property
    def tick_phase(self) -> float:
        """Where in the period (fraction in [0, 1)) this tile's ticks fall."""
        return self.node.config.phase

    # ----- lifecycle ----------------------------------------------------
    def attach(self, transport: Transport) -> None:
        """Declare the node's subscriptions, tokens and publishers on ``transport``."""
        self._transport = t = transport
        node, sink = self.node, self.inbox.push
        for key in node.subscriptions:
            t.subscribe(key, sink)
        self._polled = [t.subscribe(key) for key in node.polled]
        for key in node.watched:
            t.watch_alive(key, sink, history=True)
        # not express, links and states alike: an express put writes to the socket on this
        # loop's thread, one write per put; otherwise Zenoh's tx thread sends a tick's puts
        # together (10 tile processes at 100 Hz: 4.9-5.6 instead of 5.6-6.5 % of a core each)
        self._pubs = {key: t.publisher(key) for key in node.publishes}
        self._leaving = frozenset(k for k in node.link_keys.values() if not t.in_process(k))
        for key in node.tokens:
            t.token(key)

    # ----- scheduling (driven by tilenode.runtime.loop) -------------------------
    def begin(self) -> None:
        """Start the tick schedule (after :meth:`attach`)."""
        dt = 1.0 / self.config.control.rate_hz
        self._sched = Deadlines(dt, self.clock(), self.tick_phase)
        self._death = float("inf")
        self._deadline = self._sched.next_deadline(self.clock(), self.node.sync.offset)

    def due_in(self) -> float:
        """s (this agent's clock) until its next tick is due."""
        return self._deadline - self.clock()

    def tick_due(self) -> bool:
        """Run the tick that is due and schedule the next; False if the agent died instead
        (fault injection: then it must be withdrawn without a ramp)."""
        now = self.clock()
        if now >= self._death:
            log.warning("tile %s: dying as injected", self.config.tile_id)
            return False
        self.step(now, lateness=now - self._deadline, missed=self._sched.missed(now))
        die_at = self.config.faults.die_at
        if die_at is not None and self._death == float("inf") and \
                self.node.controller.mode == ACTIVE:
            self._death = now + die_at
        self._deadline = self._sched.next_deadline(self.clock(), self.node.sync.offset)
        return True

    def step(self, now: float, *, lateness: float = 0.0, missed: bool = False) -> TickOutput:
        """One tick at local monotonic ``now``: read, tick the node, write, put."""
        if self._stalls_left and now >= self._next_stall:
            self._stalls_left -= 1
            self._next_stall = now + self.config.faults.stall_every
            self.node.stats["stalls_injected"] = self.node.stats.get("stalls_injected", 0) + 1
            time.sleep(self.config.faults.stall)  # injected fault: block the control loop
        msgs = self.inbox.drain()
        for sub in self._polled:
            msgs.extend(sub.drain())
        out = self.node.tick(now, self.backend.read(), msgs, lateness=lateness, missed=missed)
        if out.theta is not None:
            self.backend.command(out.theta)
        elif out.hold:
            self.backend.hold()
        self._send(out)
        return out

    def _send(self, out: TickOutput) -> None:
        pubs, telemetry, state_key = self._pubs, self.telemetry, self.node.state_key
        outbox, leaving = self.outbox, self._leaving
        for key, payload in out.puts:
            if telemetry is not None and key == state_key:
                telemetry.add(pubs[key].put, payload)
            elif outbox is not None and key in leaving:
                outbox.add(pubs[key].put, payload)
            else:
                pubs[key].put(payload)
        t = self._transport
        if t is not None:
            for key, body in out.queries:
                t.query(key, self.inbox.push, body, timeout=1.0)

    async def shutdown(self) -> None:
        """Ramp to the level rest pose (bounded time), then stop."""
        node = self.node
        if node.begin_shutdown():
            dt = 1.0 / self.config.control.rate_hz
            end = self.clock() + self.config.shutdown_ramp
            while node.controller.resting and self.clock() < end:
                self.step(self.clock())
                await asyncio.sleep(dt)
        self.backend.hold()
        now = self.clock()
        pub = self._pubs.get(node.state_key)
        if pub is not None:
            pub.put(node.final_state(now, self.backend.read()))
