"""World backend: one tile's plate in the physics world (``sim world``), over the transport.

:meth:`command` puts the leg setpoints on ``<prefix>/world/tile/<id>/cmd``, :meth:`hold` a
hold; :meth:`read` returns the legs the world last published on
``<prefix>/world/tile/<id>/legs`` (measured from where the plate is, so a plate held back
by taut material reads as held back). Semantics as the ``sim`` backend's: the world's
motor model has the same PID, limits and watchdog, and reports ``watchdog`` the same way.
When the world is silent for ``timeout`` s (not started, stopped, or stalled), :meth:`read`
reports ``connected=False`` with the fault ``world lost`` (``no world`` before it was ever
heard), and the agent goes to fault as it would for an unplugged board.

The transport is a Zenoh session of its own (opened in :meth:`open`, with the agent's
endpoints and prefix), or one given by the caller (tests: a
:class:`~tilenode.runtime.memory.MemoryTransport`). :meth:`open` waits up to ``wait`` s for
the world's first message, so a tile started just before the world does not start in fault.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable
from typing import Any

from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.core.kinematics import NAN3, ZERO3, Legs
from tilenode.errors import ParamError
from tilenode.hardware.backends.base import Backend, LegState
from tilenode.runtime.transport import Message, Publisher, Transport
from tilenode.wire.keys import Keys
from tilenode.wire.messages import WorldCommand, WorldLegs, decode, encode

log = logging.getLogger(__name__)


class WorldBackend(Backend):
    """A tile whose plate is in the world process. Leg angles rad, times s."""

    name = "world"

    def __init__(
        self,
        geometry: TileGeometry = DEFAULT_GEOMETRY,
        tile_id: int = 1,
        zenoh: Any = None,  # tilenode.runtime.zconfig.ZenohOptions
        transport: Transport | None = None,
        prefix: str | None = None,
        timeout: float = 1.0,
        wait: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(geometry)
        if not isinstance(tile_id, int) or isinstance(tile_id, bool) or not \
                0 <= tile_id < 2**31:
            raise ParamError("tile_id", tile_id, "0 <= tile_id < 2^31")
        for name, v in (("timeout", timeout), ("wait", wait)):
            if not (math.isfinite(v) and 0 <= v <= 600):
                raise ParamError(name, v, "0 <= value <= 600 s")
        if zenoh is None and transport is None:
            raise ParamError("transport", None, "zenoh options or a transport")
        self.tile_id = tile_id
        self.timeout, self.wait = timeout, wait
        self.clock = clock
        self._zenoh = zenoh
        self._transport = transport
        self._own_session: Any = None
        pre = prefix if prefix is not None else (zenoh.prefix if zenoh is not None else "dms")
        keys = Keys(pre)
        self.cmd_key, self.legs_key = keys.world_cmd(tile_id), keys.world_legs(tile_id)
        self._pub: Publisher | None = None
        self._latest: tuple[bytes, float] | None = None  # (payload, arrival), set atomically
        self._decoded: tuple[float, LegState] | None = None
        self.counters = {"world_msgs": 0, "world_bad": 0, "world_lost": 0}
        self._was_connected = False

    # ----- lifecycle ----------------------------------------------------
    async def _open(self) -> None:
        if self._transport is None:
            from tilenode.runtime.zenoh_transport import ZenohTransport
            from tilenode.runtime.zsession import open_session

            self._own_session = await open_session(self._zenoh)
            self._transport = ZenohTransport(self._own_session, self.clock)
        self.connect()
        end = self.clock() + self.wait
        while self._latest is None and self.clock() < end:
            await asyncio.sleep(0.02)
        if self._latest is None:
            log.warning("tile %d: no world on %s after %.1f s", self.tile_id, self.legs_key,
                        self.wait)

    async def _close(self) -> None:
        if self._pub is not None:
            self._put(WorldCommand(hold=True))
        if self._own_session is not None:
            from tilenode.runtime.zsession import close_session

            assert self._transport is not None
            self._transport.close()
            await close_session(self._own_session)
            self._own_session = None
            self._transport = None
        self._pub = None

    def connect(self) -> None:
        """Subscribe to the legs and declare the command publisher on the transport (what
        :meth:`open` does before it waits for the world; a caller that steps the world
        itself, such as :class:`sim.world.virtual.VirtualWorld`, uses this instead)."""
        if self._transport is None:
            raise ParamError("transport", None, "an open transport (call open())")
        self._transport.subscribe(self.legs_key, self._on_legs)
        self._pub = self._transport.publisher(self.cmd_key)

    # ----- I/O ----------------------------------------------------------
    def _on_legs(self, msg: Message) -> None:
        # on the transport's thread: keep the bytes, decode when the agent reads
        self._latest = (msg.payload, msg.received)
        self.counters["world_msgs"] += 1

    def _put(self, cmd: WorldCommand) -> None:
        if self._pub is not None:
            self._pub.put(encode(cmd))

    def _command(self, theta: Legs) -> None:
        self._put(WorldCommand(theta=list(theta)))

    def _hold(self) -> None:
        self._put(WorldCommand(hold=True))

    def _read(self) -> LegState:
        latest = self._latest
        now = self.clock()
        if latest is None:
            return LegState(NAN3, ZERO3, False, ("no world",), dict(self.counters))
        payload, received = latest
        if self._decoded is None or self._decoded[0] != received:
            try:
                legs = decode(WorldLegs, payload)
            except ParamError as e:
                self.counters["world_bad"] += 1
                log.debug("tile %d: bad legs message: %s", self.tile_id, e)
                legs = None
            if legs is not None:
                th, sp = legs.theta, legs.speed  # lists on the wire: the interface's tuples
                self._decoded = (received, LegState(
                    (th[0], th[1], th[2]), (sp[0], sp[1], sp[2]), True, tuple(legs.faults), {}))
        if self._decoded is None:
            return LegState(NAN3, ZERO3, False, ("no world",), dict(self.counters))
        state = self._decoded[1]
        if now - received > self.timeout:
            if self._was_connected:
                self.counters["world_lost"] += 1
            self._was_connected = False
            return LegState(state.theta, ZERO3, False, ("world lost",),
                            dict(self.counters))
        self._was_connected = True
        return LegState(state.theta, state.speed, True, state.faults,
                        dict(self.counters))
