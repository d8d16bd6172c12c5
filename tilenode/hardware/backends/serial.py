"""Serial backend: one tile's board over USB serial, protocol v1 (docs/serial-protocol.md).

The port is opened by path (``port="/dev/ttyACM0"``) or, with ``port="auto"``,
found among USB serial ports by serial number and/or VID:PID (default: any
Teensy, VID 16C0). All port I/O runs in one thread
(:class:`~tilenode.hardware.backends.serial_link.SerialLink`): :meth:`command` only
replaces the pending setpoint, :meth:`read` only copies the latest snapshot,
so nothing here blocks the event loop.

On unplug or an I/O error :meth:`read` reports ``connected=False`` with fault
``"unplugged"`` or ``"io_error"`` (``"timeout"`` when the tile falls silent);
the thread reconnects with jittered exponential backoff (50 ms doubling,
capped at 2 s). After reconnecting it sends HELLO (the board holds and
forgets old sequence numbers), waits for the first STATE (the measured pose)
and drops any setpoint queued before: the legs hold until the agent sends a
new command, which it ramps from the measured pose.

The board's watchdog stops the legs if no SET_LEGS arrives for its watchdog
time (default 100 ms), so the agent must command faster than that; the
backend never repeats setpoints on its own.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any

from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.core.kinematics import NAN3, Legs
from tilenode.errors import ParamError
from tilenode.hardware.backends.base import Backend, LegState
from tilenode.hardware.backends.serial_link import SerialLink
from tilenode.hardware.backends.serial_util import find_port, parse_vid_pid
from tilenode.hardware.serialproto import (
    FWD_BY_ID,
    Config,
    Direction,
    Forward,
    Hold,
    Identify,
    Message,
    SetLegs,
    encode_raw,
)


class SerialBackend(Backend):
    """A tile board on a serial port. Leg angles rad, speeds rad/s, times s."""

    name = "serial"

    def __init__(
        self,
        geometry: TileGeometry = DEFAULT_GEOMETRY,
        port: str = "auto",
        serial_number: str | None = None,
        vid_pid: str | None = None,
        baudrate: int = 1_000_000,
        tile_id: int | None = None,
        clock: Callable[[], float] = time.monotonic,
        state_timeout: float = 0.3,
        link_timeout: float = 1.0,
        backoff_max: float = 2.0,
    ) -> None:
        super().__init__(geometry)
        if not isinstance(port, str) or not port:
            raise ParamError("port", port, "a device path or 'auto'")
        if vid_pid is not None:
            parse_vid_pid(vid_pid)
        if not isinstance(baudrate, int) or not 300 <= baudrate <= 20_000_000:
            raise ParamError("baudrate", baudrate, "an integer 300..20000000 baud")
        if tile_id is not None and not 0 <= tile_id <= 0xFFFF:
            raise ParamError("tile_id", tile_id, "0 <= tile_id <= 65535")
        for name, v in (("state_timeout", state_timeout), ("link_timeout", link_timeout),
                        ("backoff_max", backoff_max)):
            if not 0 < v <= 60:
                raise ParamError(name, v, "0 < value <= 60 s")
        self.port, self.serial_number, self.vid_pid = port, serial_number, vid_pid
        self.baudrate, self.tile_id, self.clock = baudrate, tile_id, clock
        self._opts = {"state_timeout": state_timeout, "link_timeout": link_timeout,
                      "backoff_max": min(backoff_max, 2.0)}
        self._link: SerialLink | None = None
        self._fwd_lock: asyncio.Lock | None = None
        self._fwd_seq = 0

    def _open_port(self) -> Any:
        import serial
        import serial.tools.list_ports

        path = self.port
        if path == "auto":
            path = find_port(serial.tools.list_ports.comports(), self.serial_number, self.vid_pid)
        ser = serial.Serial(path, self.baudrate, timeout=0.02, write_timeout=0.5,
                            exclusive=True)
        return ser

    @property
    def identity(self) -> Identify | None:
        """The board's IDENTIFY of the current session (None before the first)."""
        return self._link.identity if self._link else None

    @property
    def last_error(self) -> str:
        """The latest link failure, e.g. ``"unplugged: [Errno 2] ...: '/dev/ttyACM0'"``."""
        return self._link.last_error if self._link else ""

    @property
    def board_mode(self) -> int:
        """Last reported :class:`tilenode.hardware.serialproto.Mode` (int)."""
        return self._link.mode if self._link else 0

    async def _open(self) -> None:
        if self._link is None:
            o = self._opts
            self._link = SerialLink(self._open_port, self.clock, self.tile_id,
                                    state_timeout=o["state_timeout"],
                                    link_timeout=o["link_timeout"], backoff_max=o["backoff_max"])
            self._link.start()

    async def _close(self) -> None:
        link, self._link = self._link, None
        if link is not None:
            link.stop()
            async with asyncio.timeout(3.0):
                while link.is_alive():
                    await asyncio.sleep(0.005)
            link.join()

    def _command(self, theta: Legs) -> None:
        if self._link is not None:
            self._link.put(SetLegs(theta))

    def _hold(self) -> None:
        if self._link is not None:
            self._link.put(Hold())

    def _read(self) -> LegState:
        if self._link is None:
            return LegState(NAN3, NAN3, False, ("closed",), {})
        return self._link.snapshot()

    async def wait_connected(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s for the handshake (IDENTIFY and first STATE)."""
        try:
            async with asyncio.timeout(timeout):
                while not (self._link and self._link.connected):
                    await asyncio.sleep(0.005)
        except TimeoutError:
            return False
        return True

    async def configure(self, config: Config, timeout: float = 0.5) -> bool:
        """Send CONFIG; True on ACK, False on NACK. TimeoutError if unanswered."""
        reply = await self._request(config, timeout)
        return reply.__class__.__name__ == "Ack"

    async def forward(self, msg: Message, *, tile_id: int | None = None,
                      direction: Direction | str | None = None, hops: int = 1,
                      timeout: float = 0.5) -> tuple[int, Message]:
        """Send ``msg`` to a neighbour tile through this board's ports.

        By ``tile_id`` (``hops`` = hop budget) or by ``direction`` N/E/S/W
        (``hops`` = number of tiles to cross). Returns (replying tile id, reply).
        One forward is in flight at a time; a lost reply raises TimeoutError.
        """
        if (tile_id is None) == (direction is None):
            raise ParamError("forward", (tile_id, direction), "exactly one of tile_id, direction")
        if not 0 <= hops <= 8:
            raise ParamError("hops", hops, "0 <= hops <= 8")
        if direction is None:
            flags, target = FWD_BY_ID, int(tile_id or 0)
        else:
            try:
                d = Direction[direction.upper()] if isinstance(direction, str) else Direction(
                    direction)
            except (KeyError, ValueError):
                raise ParamError("direction", direction, "one of N, E, S, W") from None
            flags, target = 0, int(d)
        self._fwd_seq = (self._fwd_seq + 1) % 65536
        env = Forward(flags, target, hops, 0, 0, encode_raw(msg, self._fwd_seq))
        if self._fwd_lock is None:
            self._fwd_lock = asyncio.Lock()
        async with self._fwd_lock:
            return await self._request(env, timeout)

    async def _request(self, msg: Message, timeout: float) -> Any:
        if self._link is None:
            raise ConnectionError("serial backend is not open")
        fut = asyncio.wrap_future(self._link.request(msg))
        async with asyncio.timeout(timeout):
            return await fut
