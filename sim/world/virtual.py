"""The whole loop on a virtual clock: coordinator, tile agents with world backends, the
world and the steering, in one process over an in-memory transport.

The same code as ``sim spawn --world`` (the :class:`~coordinator.node.CoordinatorNode`,
:class:`~tilenode.runtime.agent.Agent` around each :class:`~tilenode.node.TileNode`,
:class:`~tilenode.hardware.backends.world.WorldBackend`, :class:`~sim.world.service.World`,
:class:`~sim.world.steer_service.SteerService`), stepped in lock-step every 10 ms of
virtual time: runs as fast as the physics allows, whatever the machine's load, and the
same seed gives the same run. Every message goes through the hub's deferred delivery (a
put is seen at the next step), as over a network.

Not modelled: network delay and loss, Zenoh's threads, process start-up, tick phases.
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Callable
from typing import Any

import numpy as np

from coordinator.book import PatternBook
from coordinator.node import CoordinatorNode, CoordinatorSettings
from sim.virtual import HubCoordinator
from sim.world.layout import WorldLayout
from sim.world.service import World, WorldConfig
from sim.world.steer import SteerConfig
from sim.world.steer_service import SteerService
from tilenode.core.arrayspec import ArraySpec
from tilenode.hardware.backends.world import WorldBackend
from tilenode.node.control import ControlConfig
from tilenode.runtime.agent import Agent, AgentConfig
from tilenode.runtime.memory import MemoryHub, MemoryTransport
from tilenode.runtime.transport import Message
from tilenode.wire.keys import Keys
from tilenode.wire.messages import ObjectPose, SteerStatus, decode

DT = 0.01  # s: the tiles' tick and the world's


class VirtualWorld:
    """``layout``'s array, its world and (with ``steer``) the steering, on a virtual clock.

    ``seed`` shifts each object's start by up to ±``jitter`` mm in x and y (0: none);
    ``motions`` overrides how the steering moves an object (name → "roll" or "slide");
    ``tolerance`` is the array's α tolerance (mm); ``initial`` the coordinator's first
    pattern update. Tiles arm at start.
    """

    def __init__(self, layout: WorldLayout, *, tolerance: float = 0.0,
                 initial: dict[str, Any] | None = None, steer: SteerConfig | None = None,
                 seed: int | None = None, jitter: float = 5.0, timestep: float = 0.0025,
                 neighbour_timeout: float = 0.12, start: float = 100.0,
                 motions: dict[str, str] | None = None) -> None:
        self.now = start
        self.keys = k = Keys("dms")
        if seed is not None and jitter > 0:
            rng = np.random.default_rng(seed)
            layout = dataclasses.replace(layout, objects=tuple(
                dataclasses.replace(p, offset=tuple(rng.uniform(-jitter, jitter, 2)))
                for p in layout.objects))
        self.layout = layout
        self.hub = MemoryHub(lambda: self.now, deferred=True)
        array = ArraySpec(layout.spacing, layout.material, tolerance, layout.tiles)
        self.array = array
        settings = CoordinatorSettings(20.0, initial or {"preset": "B", "phi_max": 0.0,
                                                         "h_max": 0.0}, k.prefix)
        self.coordinator = CoordinatorNode(settings, PatternBook(array), self.now,
                                           epoch=random.Random(seed).getrandbits(31))
        self._coord = HubCoordinator(self.coordinator, self.hub.transport("coordinator"))
        self._coord.put(self.coordinator.begin(self.now))
        clock: Callable[[], float] = lambda: self.now  # noqa: E731
        self.world = World(WorldConfig(layout=layout, timestep=timestep), clock)
        self._world_t = self.hub.transport("world")
        self.world.attach(self._world_t)
        self.world.handle([])
        control = ControlConfig(tolerance=tolerance)
        self.agents: dict[int, Agent] = {}
        self.backends: dict[int, WorldBackend] = {}
        self._transports: dict[Any, MemoryTransport] = {}
        for tid, index in sorted(layout.tiles.items()):
            bt = self.hub.transport(("backend", tid))
            backend = WorldBackend(tile_id=tid, transport=bt, clock=clock, wait=0.0)
            backend.connect()
            cfg = AgentConfig(tile_id=tid, index=index, array=array, control=control,
                              auto_arm=True, neighbour_timeout=neighbour_timeout)
            agent = Agent(cfg, backend, clock=clock)
            at = self.hub.transport(tid)
            agent.attach(at)
            self.agents[tid], self.backends[tid] = agent, backend
            self._transports[tid], self._transports[("backend", tid)] = at, bt
        self.steer: SteerService | None = None
        if steer is not None:
            self.steer = SteerService(steer, k.prefix, motions, clock=clock)
            self._steer_t = self.hub.transport("steer")
            self.steer.attach(self._steer_t)
        self._observer = self.hub.transport("observer")
        self.poses: dict[str, list[ObjectPose]] = {}
        self.steer_log: list[SteerStatus] = []
        self._observer.subscribe(k.all_object_poses, self._on_pose)
        self._observer.subscribe(f"{k.prefix}/object/*/steer", self._on_steer)
        self._external = self.hub.transport("external")
        self._ticks = 0

    def _on_pose(self, msg: Message) -> None:
        p = decode(ObjectPose, msg.payload)
        self.poses.setdefault(p.name, []).append(p)

    def _on_steer(self, msg: Message) -> None:
        s = decode(SteerStatus, msg.payload)
        log = self.steer_log
        if not log or (log[-1].mode, log[-1].reason) != (s.mode, s.reason):
            log.append(s)

    def put(self, key: str, payload: bytes) -> None:
        """An external put (a user), seen at the next step."""
        self._external.put(key, payload)

    def observe(self, key_expr: str, sink: Callable[[Message], None]) -> None:
        """Receive every message on ``key_expr`` (at the end of each step)."""
        self._observer.subscribe(key_expr, sink)

    def kill_tile(self, tid: int) -> None:
        """The tile's agent dies (SIGKILL): its tokens vanish, nothing commands its plate."""
        self.agents.pop(tid)
        self._transports.pop(tid).close()

    def modes(self) -> dict[int, str]:
        return {tid: a.node.controller.mode for tid, a in self.agents.items()}

    def latest(self, name: str) -> ObjectPose | None:
        q = self.poses.get(name)
        return q[-1] if q else None

    @property
    def array_time(self) -> float:
        return self.coordinator.array_time(self.now)

    def tick(self) -> None:
        """10 ms: coordinator, world, tiles (read, tick, command), steering."""
        self.now += DT
        self._ticks += 1
        self._coord.step(self.now)
        self._world_t.flush()
        self.world.handle(self.world.inbox.drain())
        self.world.catch_up(self.now)
        for tid, agent in self.agents.items():
            self._transports[("backend", tid)].flush()
            self._transports[tid].flush()
            agent.step(self.now)
        if self.steer is not None and self._ticks % 10 == 0:
            self._steer_t.flush()
            self.steer.step(self.now)
        self._observer.flush(same_instant=True)

    def run(self, seconds: float, each: Callable[[VirtualWorld], bool | None] | None = None,
            ) -> float:
        """Run ``seconds`` s of virtual time; stops early when ``each(self)`` returns True.
        Returns the virtual time run (s)."""
        start = self.now
        for _ in range(round(seconds / DT)):
            self.tick()
            if each is not None and each(self):
                break
        return self.now - start
