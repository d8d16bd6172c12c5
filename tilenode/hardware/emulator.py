"""Firmware emulator: a model of one tile's board speaking serial protocol v1.

Pure with an injected time: :meth:`TileFirmware.receive` takes the bytes that
arrived on a port (``"host"`` for USB, or a :class:`Direction` for a
neighbour link) and :meth:`TileFirmware.poll` returns the frames to send,
both given the current time ``now`` (s, monotonic). Legs are the same
:class:`tilenode.hardware.motor.MotorModel` as the simulated backend, so the board
watchdog is the model's: no valid SET_LEGS for ``watchdog`` s ramps the legs
to a stop. :class:`TileNetwork` links several tiles by their N/E/S/W ports
and pumps FORWARD envelopes between them. The real-time pty runner and the
fault injection live in :mod:`tilenode.hardware.emulator_pty`.

Not modelled: UART latency and bandwidth between tiles (delivery is
instant), board reboots, encoder noise, anything the motor model leaves out.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np
from numpy.typing import ArrayLike

from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.hardware.motor import MotorConfig, MotorModel
from tilenode.hardware.serialproto import (
    FWD_BY_ID,
    FWD_REPLY,
    PROTOCOL_VERSION,
    Ack,
    Calibrate,
    Config,
    Decoder,
    Direction,
    Fault,
    Forward,
    FrameError,
    GetState,
    Hello,
    Hold,
    Identify,
    Message,
    Mode,
    Nack,
    NackCode,
    Ping,
    Pong,
    SeqTracker,
    SetLegs,
    State,
    Stop,
    decode_raw,
    encode,
    encode_raw,
    seq_newer,
)

Port = str | Direction
HOST = "host"
FIRMWARE_VERSION = (1, 0, 0)
MAX_DEPTH = 8  # two bits per hop in Forward.path (u16)
#: What a frame forwarded by a neighbour may ask: information, or a safer tile. Anything
#: that moves a leg, re-opens a session (HELLO clears a STOP) or changes gains or
#: calibration is NACKed FORBIDDEN (docs/serial-protocol.md, FORWARD).
FROM_NEIGHBOUR = (Hold, Stop, GetState, Ping)


class TileFirmware:
    """One emulated tile board. ``now`` (s) comes from the caller's clock."""

    def __init__(
        self,
        tile_id: int,
        motor: MotorConfig | None = None,
        geometry: TileGeometry = DEFAULT_GEOMETRY,
        theta0: ArrayLike | None = None,
        state_rate_hz: float = 100.0,
        now: float | None = None,
    ) -> None:
        self.tile_id = tile_id
        self.geometry = geometry
        self.model = MotorModel(theta0, motor, geometry)
        self.state_rate_hz = state_rate_hz
        self.mode = Mode.IDLE
        self.limit = False
        self.links: set[Direction] = set()
        self.route_to: dict[int, Direction] = {}
        self.decoders: dict[Port, Decoder] = {HOST: Decoder()}
        self.trackers = {HOST: SeqTracker(), "fwd": SeqTracker()}
        self.last_applied: dict[str, int | None] = {HOST: None, "fwd": None}
        self.tx_seq = 0
        self.dropped_forwards = 0
        self.calibration: Calibrate | None = None
        self._t0 = self._t = self._next_state = now if now is not None else math.nan
        self._out: deque[tuple[Port, bytes]] = deque()

    # --- time -------------------------------------------------------------
    def advance(self, now: float) -> None:
        """Step the motor model up to ``now`` (s); gaps over 50 ms are cut to 50 ms."""
        if math.isnan(self._t):
            self._t0 = self._t = self._next_state = now
        dt = now - self._t
        if dt > 0:
            self.model.step(min(dt, 0.05))
            self._t = now
        if self.mode is Mode.TRACKING and self.model.watchdog_tripped:
            self.mode = Mode.WATCHDOG

    def uptime_ms(self) -> int:
        return int((self._t - self._t0) * 1000) & 0xFFFFFFFF

    # --- I/O edges ----------------------------------------------------------
    def receive(self, port: Port, data: bytes, now: float) -> None:
        """Bytes that arrived on ``port`` at time ``now``."""
        self.advance(now)
        dec = self.decoders.setdefault(port, Decoder())
        for frame in dec.feed(data):
            if port == HOST and not isinstance(frame.msg, Forward):
                self.trackers[HOST].observe(frame.seq)
                for reply in self.execute(frame.msg, frame.seq, HOST):
                    self._send(HOST, reply)
            elif isinstance(frame.msg, Forward):
                if port == HOST:
                    self.trackers[HOST].observe(frame.seq)
                self._forward(port, frame.seq, frame.msg)

    def poll(self, now: float) -> list[tuple[Port, bytes]]:
        """Advance to ``now`` and return the (port, wire bytes) to send, periodic STATE included."""
        self.advance(now)
        if self.state_rate_hz > 0 and now >= self._next_state:
            self._send(HOST, self.state())
            period = 1.0 / self.state_rate_hz
            self._next_state = max(self._next_state + period, now - period)
        out = list(self._out)
        self._out.clear()
        return out

    def _send(self, port: Port, msg: Message) -> None:
        self._out.append((port, encode(msg, self._seq())))

    def _seq(self) -> int:
        s = self.tx_seq
        self.tx_seq = (s + 1) % 65536
        return s

    # --- messages ---------------------------------------------------------
    def identify(self) -> Identify:
        cfg, g = self.model.config, self.geometry
        mask = sum(1 << d for d in self.links)
        return Identify(self.tile_id, *FIRMWARE_VERSION, PROTOCOL_VERSION, g.theta_min,
                        g.theta_max, cfg.max_speed, cfg.max_accel,
                        round(cfg.watchdog * 1000), round(self.state_rate_hz), mask)

    def state(self) -> State:
        m = self.model
        bits = (Fault.WATCHDOG if m.watchdog_tripped and not m.holding else 0)
        bits |= Fault.STOPPED if self.mode is Mode.STOPPED else 0
        bits |= Fault.LIMIT if self.limit else 0
        host = self.trackers[HOST]
        rx_errors = sum(d.bad_frames for d in self.decoders.values())
        th, sp = m.legs()
        return State((th[0], th[1], th[2]), (sp[0], sp[1], sp[2]), int(self.mode), int(bits),
                     self.last_applied[HOST] or 0, rx_errors & 0xFFFF, host.gaps & 0xFFFF,
                     self.uptime_ms())

    def execute(self, msg: Message, seq: int, src: str) -> list[Message]:
        """Apply a host message (direct or forwarded); returns the replies."""
        match msg:
            case Hello():
                self.trackers[src].reset()
                self.trackers[src].observe(seq)
                self.last_applied[src] = seq  # older setpoints belong to a past session
                self.model.hold()
                self.mode, self.limit = Mode.IDLE, False
                return [self.identify()]
            case SetLegs(theta=theta):
                return self._set_legs(theta, seq, src)
            case Hold():
                if self.mode is not Mode.STOPPED:
                    self.mode = Mode.HOLD
                self.model.hold()
                return [Ack(msg.TYPE, seq)]
            case Stop():
                self.mode = Mode.STOPPED
                self.model.hold()
                return [Ack(msg.TYPE, seq)]
            case Config():
                return [self._configure(msg, seq)]
            case Calibrate():
                return [self._calibrate(msg, seq)]
            case GetState():
                return [self.state()]
            case Ping(token=token):
                return [Pong(token, self.uptime_ms())]
        return [Nack(msg.TYPE, seq, NackCode.UNKNOWN_TYPE)]

    def _set_legs(self, theta: tuple[float, ...], seq: int, src: str) -> list[Message]:
        if self.mode is Mode.STOPPED:
            return [Nack(SetLegs.TYPE, seq, NackCode.STOPPED)]
        if not all(math.isfinite(t) for t in theta):
            return [Nack(SetLegs.TYPE, seq, NackCode.OUT_OF_RANGE)]
        last = self.last_applied[src]
        if last is not None and not seq_newer(seq, last):
            return [Nack(SetLegs.TYPE, seq, NackCode.STALE_SEQ)]
        g = self.geometry
        target = np.clip(np.asarray(theta, float), g.theta_min, g.theta_max)
        self.limit = bool(np.any(target != np.asarray(theta, float)))
        self.model.set_target(target)
        self.last_applied[src] = seq
        self.mode = Mode.TRACKING
        return []

    def _configure(self, c: Config, seq: int) -> Message:
        gains = (c.pos_kp, c.pos_ki, c.vel_kp, c.vel_ki)
        ok = (all(math.isfinite(x) and 0 <= x <= 1e4 for x in gains)
              and 0 < c.max_speed <= 50 and 0 < c.max_accel <= 5000
              and 10 <= c.watchdog_ms <= 10000 and c.state_rate_hz <= 1000)
        if not ok:
            return Nack(c.TYPE, seq, NackCode.OUT_OF_RANGE)
        self.model.config = dataclasses.replace(
            self.model.config, pos_kp=c.pos_kp, pos_ki=c.pos_ki, vel_kp=c.vel_kp,
            vel_ki=c.vel_ki, max_speed=c.max_speed, max_accel=c.max_accel,
            watchdog=c.watchdog_ms / 1000)
        self.state_rate_hz = float(c.state_rate_hz)
        return Ack(c.TYPE, seq)

    def _calibrate(self, c: Calibrate, seq: int) -> Message:
        # no encoders in this model: the values are checked and kept, the legs hold
        if self.mode is Mode.STOPPED:
            return Nack(c.TYPE, seq, NackCode.STOPPED)
        if c.action not in (0, 1) or not all(math.isfinite(k) and 1 <= abs(k) <= 1e6
                                             for k in c.counts_per_rad):
            return Nack(c.TYPE, seq, NackCode.OUT_OF_RANGE)
        self.calibration = c
        self.model.hold()
        self.mode = Mode.HOLD
        return Ack(c.TYPE, seq)

    # --- forwarding ---------------------------------------------------------
    def _forward(self, port: Port, seq: int, f: Forward) -> None:
        if f.flags & FWD_REPLY:
            self._send_up(f, f.depth, f.path)
            return
        path, depth = f.path, f.depth
        if port != HOST:
            path, depth = (path << 2 | int(port)) & 0xFFFF, depth + 1
        by_id = bool(f.flags & FWD_BY_ID)
        if (f.target == self.tile_id) if by_id else f.hops == 0:
            try:
                inner = decode_raw(f.inner)
            except FrameError:
                self.dropped_forwards += 1
                return
            if isinstance(inner.msg, Forward):
                replies: list[Message] = [Nack(Forward.TYPE, seq, NackCode.NESTED_FORWARD)]
            elif depth > 0 and not isinstance(inner.msg, FROM_NEIGHBOUR):
                # it crossed a neighbour link: a neighbour may only make this tile safer
                replies = [Nack(inner.msg.TYPE, inner.seq, NackCode.FORBIDDEN)]
            else:
                self.trackers["fwd"].observe(inner.seq)
                replies = self.execute(inner.msg, inner.seq, "fwd")
            # exactly one reply per forwarded request, so the host can match them
            for r in replies or [Ack(inner.msg.TYPE, inner.seq)]:
                self._reply_up(r, depth, path, f)
            return
        out = self.route_to.get(f.target) if by_id else (
            Direction(f.target) if f.target < 4 else None)
        if f.hops == 0 or depth >= MAX_DEPTH:
            self._reply_up(Nack(Forward.TYPE, seq, NackCode.TTL_EXPIRED), depth, path, f)
        elif out is None or out not in self.links:
            self._reply_up(Nack(Forward.TYPE, seq, NackCode.NO_ROUTE), depth, path, f)
        else:
            self._send(out, dataclasses.replace(f, hops=f.hops - 1, depth=depth, path=path))

    def _reply_up(self, msg: Message, depth: int, path: int, req: Forward) -> None:
        # A reply's hops field carries the low byte of the request's inner seq (a tag).
        tag = req.inner[2] if len(req.inner) > 2 else 0
        inner = encode_raw(msg, self._seq())
        self._send_up(Forward(FWD_REPLY, self.tile_id, tag, depth, path, inner), depth, path)

    def _send_up(self, f: Forward, depth: int, path: int) -> None:
        if depth == 0:
            self._send(HOST, f)
        else:
            back = dataclasses.replace(f, depth=depth - 1, path=path >> 2)
            self._send(Direction(path & 3), back)


class TileNetwork:
    """Tiles linked by their N/E/S/W ports; :meth:`poll` pumps frames between them."""

    def __init__(self) -> None:
        self.tiles: dict[int, TileFirmware] = {}
        self.links: dict[tuple[int, Direction], int] = {}

    def add(self, tile: TileFirmware) -> TileFirmware:
        self.tiles[tile.tile_id] = tile
        return tile

    def link(self, a: int, side: Direction, b: int) -> None:
        """Link tile ``a``'s ``side`` port to tile ``b``'s opposite port."""
        self.links[(a, side)] = b
        self.links[(b, side.opposite)] = a
        self.tiles[a].links.add(side)
        self.tiles[b].links.add(side.opposite)
        self._routes()

    def _routes(self) -> None:
        # Shortest-path next hops, as a board would learn from neighbour discovery.
        for src, tile in self.tiles.items():
            first: dict[int, Direction] = {}
            frontier: list[tuple[int, Direction | None]] = [(src, None)]
            seen = {src}
            while frontier:
                nxt: list[tuple[int, Direction | None]] = []
                for node, d0 in frontier:
                    for (a, d), b in self.links.items():
                        if a == node and b not in seen:
                            seen.add(b)
                            first[b] = d0 if d0 is not None else d
                            nxt.append((b, first[b]))
                frontier = nxt
            tile.route_to = first

    def poll(self, now: float) -> list[tuple[int, bytes]]:
        """Advance every tile to ``now``; returns (tile id, bytes) bound for hosts."""
        to_host: list[tuple[int, bytes]] = []
        for _ in range(2 * MAX_DEPTH + 2):
            moved = False
            for tid, tile in self.tiles.items():
                for port, data in tile.poll(now):
                    if port == HOST:
                        to_host.append((tid, data))
                    elif isinstance(port, Direction) and (
                            peer := self.links.get((tid, port))) is not None:
                        self.tiles[peer].receive(port.opposite, data, now)
                        moved = True
            if not moved:
                break
        return to_host
