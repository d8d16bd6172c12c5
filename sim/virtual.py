"""A virtual bus: N real tile agents and a real coordinator in one process, no Zenoh.

:class:`VirtualBus` runs the same code as a real array — one
:class:`tilenode.runtime.agent.Agent` (around its pure
:class:`~tilenode.node.node.TileNode`) per tile and a
:class:`~coordinator.node.CoordinatorNode` with its real cadence — over an in-memory
transport (:class:`~tilenode.runtime.memory.MemoryHub`, deferred delivery) on a virtual
clock. Each tile has a :class:`RecordingBackend` (a
:class:`~tilenode.hardware.backends.sim.SimBackend` without a clock, advanced by ``dt``
per tick). Liveliness, the tiles' pattern and clock-sync queries, the coordinator's
queryables and roster all go through the transport, as over Zenoh.

Time is virtual (:attr:`VirtualBus.now`, s) and fully deterministic: a message
put at time t is delivered at the first step after t (plus an injected
``delay``), every agent steps at the same instants, in tile-id order.

Not modelled: network delay or loss unless injected (``delay``, ``drop``),
Zenoh's threads and congestion control, inbox overflow, the asyncio
scheduler (deadlines, overruns, lateness stay 0), process start-up time,
different tick phases between tiles, and clock-rate drift between hosts.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from coordinator.book import PatternBook
from coordinator.node import CoordinatorNode, CoordinatorSettings, Put
from tilenode.analysis import kinematics as kin
from tilenode.core.arrayspec import ArraySpec
from tilenode.core.kinematics import Legs
from tilenode.hardware.backends.base import LegState
from tilenode.hardware.backends.sim import SimBackend
from tilenode.hardware.motor import MotorConfig
from tilenode.node.clocksync import ClockConfig
from tilenode.node.control import ControlConfig
from tilenode.node.node import TileNode
from tilenode.runtime.agent import Agent, AgentConfig
from tilenode.runtime.group import GroupTransport, LocalRoutes
from tilenode.runtime.memory import MemoryHub, MemoryTransport
from tilenode.runtime.transport import Handle, Inbox, Message, Publisher, Transport
from tilenode.runtime.zconfig import ZenohOptions
from tilenode.wire import codec
from tilenode.wire.keys import Keys

COORDINATOR = "coordinator"
OBSERVER = "observer"


class RecordingBackend(SimBackend):
    """A clockless sim backend that remembers what the agent did in the last tick.

    ``sent`` is the last setpoint passed to :meth:`command` (rad, before the
    backend's clamp), ``commanded``/``held`` say whether the agent commanded or
    held since :meth:`new_tick`.
    """

    name = "virtual"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.sent: np.ndarray | None = None
        self.commanded = False
        self.held = False
        self.fault: str | None = None

    def new_tick(self) -> None:
        self.commanded = self.held = False

    def inject(self, fault: str | None) -> None:
        """Report the device as disconnected with ``fault`` (e.g. "unplugged"); None clears.
        The motors keep their own state (the motor watchdog stops them)."""
        self.fault = fault

    def _read(self) -> LegState:
        state = super()._read()
        if self.fault is None:
            return state
        return LegState(state.theta, state.speed, False, (self.fault,))

    def command(self, theta: Any) -> Legs:
        self.sent = np.array(theta, float)
        self.commanded = True
        return super().command(theta)

    def hold(self) -> None:
        self.held = True
        super().hold()


class HubCoordinator:
    """A :class:`CoordinatorNode` on a memory hub, stepped by its owner (the virtual bus,
    the virtual world): its puts, its queryables, its inputs."""

    def __init__(self, node: CoordinatorNode, transport: MemoryTransport) -> None:
        self.node, self.transport = node, transport
        k = node.keys
        self.inbox = Inbox()
        self._pubs: dict[str, Publisher] = {key: transport.publisher(key) for key in (
            k.clock, k.pattern, k.pattern_error, k.roster)}
        transport.subscribe(k.pattern_set, self.inbox.push)
        transport.watch_alive(f"{k.prefix}/tile/*/alive", self.inbox.push, history=True)
        transport.serve(k.pattern, node.answer_pattern)
        self._now = 0.0
        transport.serve(k.clock_sync, lambda p: node.answer_sync(p, self._now))
        self.token: Handle = transport.token(k.coordinator_alive)

    def put(self, puts: list[Put]) -> None:
        for p in puts:
            self._pubs[p.key].put(p.payload)

    def step(self, now: float) -> None:
        self._now = now
        self.transport.flush()
        node = self.node
        for msg in self.inbox.drain():
            if msg.key.endswith("/alive"):
                self.put(node.on_alive(msg.key, msg.kind, now))
            else:
                self.put(node.handle_set(msg.payload, now, msg.received))
        self.put(node.poll(now))


class VirtualBus:
    """An in-memory array: tiles ``array.tiles`` (id → index), one coordinator.

    ``rate_hz`` is the control tick rate, ``theta0`` the legs' start angles
    (rad; default the rest pose). ``delay`` (s) is added to every delivery;
    ``drop(key, destination) -> bool`` loses a message (destination: a tile id or
    ``"coordinator"``). ``seed`` fixes the coordinator epochs. ``state_rate`` (Hz) is the
    tiles' state rate (default 0: every tick). ``groups``: tile ids that share a "process"
    (:class:`~tilenode.runtime.group.GroupTransport`: links among them in memory,
    delivered at once, the rest over the bus), as ``tilenode group`` runs them.

    :attr:`nodes` maps tile id → the live tile's :class:`TileNode` (its supervision and
    control state), :attr:`agents` the agents around them.
    """

    def __init__(self, array: ArraySpec, *, control: ControlConfig | None = None,
                 clock: ClockConfig | None = None, motor: MotorConfig | None = None,
                 initial: dict[str, Any] | None = None, lead: float = 0.08,
                 clock_hz: float = 20.0, neighbour_timeout: float = 0.12,
                 auto_arm: bool = False, theta0: Any = None, delay: float = 0.0,
                 drop: Callable[[str, int | str], bool] | None = None, seed: int = 0,
                 coordinator: bool = True, start: float = 100.0,
                 state_rate: float = 0.0, groups: Sequence[Sequence[int]] = ()) -> None:
        self.array = array
        self.control = control or ControlConfig(tolerance=array.tolerance)
        self.clock_config = clock or ClockConfig()
        self.motor = motor
        self.initial = initial if initial is not None else {"preset": "A"}
        self.lead, self.clock_hz = lead, clock_hz
        self.neighbour_timeout, self.auto_arm = neighbour_timeout, auto_arm
        self.state_rate = state_rate
        self._group_of: dict[int, tuple[MemoryHub, LocalRoutes]] = {}
        for ids in groups:
            local = (MemoryHub(lambda: self.now),
                     LocalRoutes([array.tiles[t] for t in ids], "dms"))
            self._group_of.update(dict.fromkeys(ids, local))
        self.dt = 1.0 / self.control.rate_hz
        self.now = start
        self.keys = Keys("dms")
        self.rng = random.Random(seed)
        self.hub = MemoryHub(lambda: self.now, deferred=True, delay=delay,
                             drop=None if drop is None else
                             lambda key, dest: dest != OBSERVER and drop(key, dest))
        geometry = AgentConfig(0, (0, 0), array).geometry
        self.geometry = geometry
        rest_theta, _ = kin.inverse(np.asarray(self.control.rest, float), geometry)
        self.theta0 = rest_theta if theta0 is None else np.asarray(theta0, float)
        self.backends: dict[int, RecordingBackend] = {
            tid: RecordingBackend(geometry, motor, self.theta0) for tid in array.tiles}
        self.agents: dict[int, Agent] = {}
        self.nodes: dict[int, TileNode] = {}
        self._transports: dict[int, MemoryTransport] = {}  # on the bus (flushed each tick)
        self._attached: dict[int, Transport] = {}  # what the agent runs on
        self.states: dict[int, bytes] = {}
        self.errors: list[dict[str, Any]] = []
        self.patterns: list[bytes] = []
        self.coordinator: CoordinatorNode | None = None
        self._coord: HubCoordinator | None = None
        self._observer = self.hub.transport(OBSERVER)
        k = self.keys
        self._observer.subscribe(k.all_states, self._on_state)
        self._observer.subscribe(k.pattern_error,
                                 lambda m: self.errors.append(codec.decode_map(m.payload)))
        self._observer.subscribe(k.pattern, lambda m: self.patterns.append(m.payload))
        self._external = self.hub.transport("external")
        self.by_index = {idx: tid for tid, idx in array.tiles.items()}
        if coordinator:
            self.start_coordinator()
        for tid in sorted(array.tiles):
            self.start_tile(tid)

    def _on_state(self, msg: Message) -> None:
        self.states[int(msg.key.split("/")[-2])] = msg.payload

    def put(self, key: str, payload: bytes) -> None:
        """An external put (operator, fuzzer) on ``key``, seen at the next tick."""
        self._external.put(key, payload)

    def route(self, key: str, payload: bytes, kind: str = "put") -> None:
        """Deliver a raw sample (a put, or a liveliness put/delete) to whoever matches it,
        as a misbehaving participant would; seen at the next tick."""
        if key.endswith("/alive"):
            self.hub.announce(key, kind)
        else:
            self.hub.route(key, payload, kind)

    # ----- tiles --------------------------------------------------------
    def start_tile(self, tid: int) -> TileNode:
        """Start a fresh agent for tile ``tid`` (on its existing backend, legs where they are)."""
        if tid in self.agents:
            raise ValueError(f"tile {tid} is already running")
        config = AgentConfig(tile_id=tid, index=self.array.tiles[tid], array=self.array,
                             zenoh=ZenohOptions(prefix=self.keys.prefix), control=self.control,
                             clock=self.clock_config, geometry=self.geometry,
                             auto_arm=self.auto_arm, neighbour_timeout=self.neighbour_timeout,
                             state_rate=self.state_rate)
        agent = Agent(config, self.backends[tid], clock=lambda: self.now)
        transport = self.hub.transport(tid)
        group = self._group_of.get(tid)
        attached: Transport = transport if group is None else \
            GroupTransport(transport, group[0].transport(tid), group[1])
        agent.attach(attached)
        self.agents[tid] = agent
        self.nodes[tid] = agent.node
        self._transports[tid] = transport
        self._attached[tid] = attached
        return agent.node

    def kill_tile(self, tid: int) -> None:
        """The agent dies at once (SIGKILL): no more steps; its tokens vanish.

        The backend keeps running (the motor watchdog stops it)."""
        self.agents.pop(tid)
        self.nodes.pop(tid)
        self._transports.pop(tid)
        self._attached.pop(tid).close()

    # ----- coordinator --------------------------------------------------
    def start_coordinator(self, initial: dict[str, Any] | None = None,
                          announce: bool = True) -> CoordinatorNode:
        """A new coordinator (new epoch, array time restarting at 0).

        With ``announce=False`` its first pattern message is lost, so tiles see
        the new clock ~1 s before the pattern (the periodic republish)."""
        if self.coordinator is not None:
            raise ValueError("the coordinator is already running")
        settings = CoordinatorSettings(self.clock_hz, initial if initial is not None
                                       else self.initial, self.keys.prefix)
        node = CoordinatorNode(settings, PatternBook(self.array, self.geometry, lead=self.lead),
                               self.now, epoch=self.rng.getrandbits(31))
        self._coord = HubCoordinator(node, self.hub.transport(COORDINATOR))
        begin = node.begin(self.now)
        if announce:
            self._coord.put(begin)
        self.coordinator = node
        return node

    def kill_coordinator(self) -> None:
        """The coordinator dies: no more clock, pattern or error messages; its token and
        queryables vanish."""
        if self._coord is not None:
            self._coord.transport.close()
        self.coordinator, self._coord = None, None

    # ----- time ---------------------------------------------------------
    def tick(self) -> None:
        """Advance virtual time by one control period and step the coordinator and every
        live agent once (the motors of dead tiles keep running)."""
        self.now += self.dt
        if self._coord is not None:
            self._coord.step(self.now)
        for tid, backend in self.backends.items():
            backend.advance(self.dt)
            backend.new_tick()
            agent = self.agents.get(tid)
            if agent is not None:
                self._transports[tid].flush()
                agent.step(self.now)
        self._observer.flush(same_instant=True)

    def stall(self, seconds: float, coordinator_lag: float = 0.0) -> None:
        """The whole host stalls for ``seconds`` (s): no agent or coordinator runs, the motors
        keep moving; afterwards the coordinator's next clock message comes only
        ``coordinator_lag`` s after the tiles' first tick."""
        self.now += seconds
        for backend in self.backends.values():
            backend.advance(seconds)
        if self.coordinator is not None:
            self.coordinator.delay_clock(self.now + self.dt + coordinator_lag)

    def run(self, ticks: int, each: Callable[[VirtualBus], None] | None = None) -> None:
        """``ticks`` ticks, calling ``each(bus)`` after every one."""
        for _ in range(ticks):
            self.tick()
            if each is not None:
                each(self)

    def run_until(self, cond: Callable[[VirtualBus], bool], max_ticks: int,
                  each: Callable[[VirtualBus], None] | None = None) -> bool:
        """Tick until ``cond(bus)`` (True) or ``max_ticks`` ticks passed (False)."""
        for _ in range(max_ticks):
            if cond(self):
                return True
            self.tick()
            if each is not None:
                each(self)
        return cond(self)

    # ----- reading --------------------------------------------------------
    def arm(self, arm: bool = True) -> None:
        """Put ``{"arm": arm}`` on ``dms/arm``."""
        self.put(self.keys.arm, codec.encode({"arm": arm}))

    def state(self, tid: int) -> dict[str, Any] | None:
        """The latest state the tile published (decoded), or None."""
        raw = self.states.get(tid)
        return None if raw is None else codec.decode_map(raw)

    def modes(self) -> dict[int, str]:
        """Mode of every live agent."""
        return {tid: n.controller.mode for tid, n in self.nodes.items()}

    def pose(self, tid: int) -> np.ndarray:
        """Measured pose (δ, φ, r) of tile ``tid`` from its legs (dead tiles too)."""
        return kin.forward(self.backends[tid].model.theta, self.geometry)
