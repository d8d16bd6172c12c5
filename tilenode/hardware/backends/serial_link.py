"""The I/O thread behind :class:`tilenode.hardware.backends.serial.SerialBackend`.

:class:`SerialLink` owns the port: it opens it, runs the HELLO handshake,
reads STATE frames into a lock-protected snapshot, sends the latest queued
setpoint, and on any I/O error or silence closes the port and reconnects
with a jittered exponential backoff. Nothing here touches asyncio; the
backend bridges with :func:`asyncio.wrap_future` and polling.
"""

from __future__ import annotations

import contextlib
import logging
import math
import random
import threading
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

import serial

from tilenode.core.kinematics import NAN3
from tilenode.hardware.backends.base import LegState
from tilenode.hardware.backends.serial_util import LinkLost, backoff_delay, fault_of
from tilenode.hardware.serialproto import (
    FWD_REPLY,
    Ack,
    Config,
    Decoder,
    Forward,
    FrameError,
    GetState,
    Hello,
    Hold,
    Identify,
    Message,
    Nack,
    SeqTracker,
    State,
    encode,
    fault_names,
    open_forward,
)

log = logging.getLogger(__name__)


class SerialLink(threading.Thread):
    """Connect, handshake, stream, reconnect. All times in s from ``clock``."""

    def __init__(
        self,
        opener: Callable[[], serial.Serial],
        clock: Callable[[], float],
        tile_id: int | None = None,
        state_timeout: float = 0.3,
        link_timeout: float = 1.0,
        backoff_min: float = 0.05,
        backoff_max: float = 2.0,
        seed: int | None = None,
    ) -> None:
        super().__init__(name="serial-link", daemon=True)
        self.opener, self.clock, self.tile_id = opener, clock, tile_id
        self.state_timeout, self.link_timeout = state_timeout, link_timeout
        self.backoff_min, self.backoff_max = backoff_min, backoff_max
        self.rng = random.Random(seed)
        self.lock = threading.Lock()
        self.stop_event = threading.Event()
        self.tracker = SeqTracker()
        self.identity: Identify | None = None
        self.theta, self.speed = NAN3, NAN3
        self.connected = False
        self.link_fault: str | None = "unplugged"
        self.board_faults = 0
        self.mode = 0
        self.last_state: State | None = None
        self.counters: dict[str, int] = dict.fromkeys(
            ("tx_frames", "rx_frames", "crc_errors", "framing_errors", "bad_frames", "timeouts",
             "reconnects", "nacks", "io_errors", "board_rx_errors", "board_seq_gaps"), 0)
        self._pending: Message | None = None
        self._requests: deque[tuple[Message, Future[Any]]] = deque()
        self._acks: dict[int, Future[Any]] = {}
        self._forwards: dict[int, Future[Any]] = {}
        self._ser: serial.Serial | None = None
        self._seq = 0
        self._decoder = Decoder()
        self._err_base: dict[str, int] = {}
        self._sessions = 0
        self.last_error = ""

    # --- called from the event loop ----------------------------------------
    def put(self, msg: Message) -> None:
        """Queue ``msg`` (SET_LEGS or HOLD) as the only pending command; latest wins."""
        with self.lock:
            if self.connected:
                self._pending = msg
        self._wake()

    def request(self, msg: Message) -> Future[Any]:
        """Send ``msg`` and get a future resolved by its ACK/NACK (CONFIG) or its
        FORWARD reply (inner frame)."""
        fut: Future[Any] = Future()
        with self.lock:
            if not self.connected:
                fut.set_exception(ConnectionError("serial link not connected"))
                return fut
            self._requests.append((msg, fut))
        self._wake()
        return fut

    def stop(self) -> None:
        """Ask the thread to send HOLD, close the port and end (join it afterwards)."""
        self.stop_event.set()
        self._wake()

    def _wake(self) -> None:
        with self.lock:
            ser = self._ser
            if ser is not None and ser.is_open and hasattr(ser, "cancel_read"):
                with contextlib.suppress(OSError):
                    ser.cancel_read()

    def snapshot(self) -> LegState:
        """The latest state (theta NaN before the first STATE); never blocks for long."""
        with self.lock:
            faults = ((self.link_fault,) if self.link_fault else ()) + fault_names(
                self.board_faults)
            counters = dict(self.counters)
            counters.update(self._decoder_counts())
            counters.update(self.tracker.counters())
            th, sp = self.theta, self.speed
            return LegState((float(th[0]), float(th[1]), float(th[2])),
                            (float(sp[0]), float(sp[1]), float(sp[2])),
                            self.connected, faults, counters)

    def _decoder_counts(self) -> dict[str, int]:
        e = dict(self._err_base)
        for k, v in self._decoder.errors.items():
            e[k] = e.get(k, 0) + v
        return {"crc_errors": e.get("crc", 0), "bad_frames": sum(e.values()),
                "framing_errors": e.get("cobs", 0) + e.get("short", 0) + e.get("oversize", 0)}

    # --- the thread ----------------------------------------------------------
    def run(self) -> None:
        attempt = 0
        while not self.stop_event.is_set():
            sessions = self._sessions
            self._attempt()
            attempt = 0 if self._sessions > sessions else attempt + 1
            if not self.stop_event.is_set():
                self.stop_event.wait(backoff_delay(attempt, self.rng.random(),
                                                   self.backoff_min, self.backoff_max))
        self._down(None, None)

    def _attempt(self) -> None:
        try:
            ser = self.opener()
        except Exception as e:  # not found, permission, busy, ambiguous auto
            self._down(fault_of(e), e)
            return
        with self.lock:
            self._ser = ser
        try:
            self._session(ser)
        except LinkLost as e:
            self._down(e.fault, e)
        except (serial.SerialException, OSError) as e:
            self._down(fault_of(e), e)
        finally:
            with self.lock:
                self._ser = None
            with contextlib.suppress(Exception):  # a dead port may fail to close
                ser.close()

    def _down(self, fault: str | None, exc: BaseException | None) -> None:
        if exc is not None and f"{fault}: {exc}" != self.last_error:
            self.last_error = f"{fault}: {exc}"  # log each distinct failure once
            log.warning("serial link down: %s", self.last_error)
        with self.lock:
            if fault in ("io_error", "unplugged") and self.connected:
                self.counters["io_errors"] += 1
            self.connected = False
            self.link_fault = fault or "closed"
            self._pending = None
            pending = list(self._requests) + [(None, f) for f in self._acks.values()]
            pending += [(None, f) for f in self._forwards.values()]
            self._requests.clear()
            self._acks.clear()
            self._forwards.clear()
        for _, fut in pending:
            if not fut.done():
                fut.set_exception(ConnectionError(f"serial link lost ({fault})"))

    def _send(self, ser: serial.Serial, msg: Message) -> int:
        seq = self._seq
        self._seq = (seq + 1) % 65536
        ser.write(encode(msg, seq))
        self.counters["tx_frames"] += 1
        return seq

    def _session(self, ser: serial.Serial) -> None:
        ser.reset_input_buffer()
        with self.lock:
            for k, v in self._decoder.errors.items():
                self._err_base[k] = self._err_base.get(k, 0) + v
            self._decoder = Decoder()
        start = self.clock()
        last_hello = -math.inf
        self.identity = None
        handshake = True
        last_rx = last_state = start
        while not self.stop_event.is_set():
            now = self.clock()
            if handshake:
                if now - start > self.link_timeout:
                    with self.lock:
                        self.counters["timeouts"] += 1
                    raise LinkLost("timeout", "no IDENTIFY/STATE after HELLO")
                if now - last_hello > 0.1:
                    self._send(ser, Hello() if self.identity is None else GetState())
                    last_hello = now
            data = ser.read(ser.in_waiting or 1)
            now = self.clock()
            if data:
                last_rx = now
                for frame in self._decoder.feed(data):
                    got_state = self._handle(frame)
                    if got_state:
                        last_state = now
                        if handshake and self.identity is not None:
                            handshake = False
                            self._connected()
            if handshake:
                continue
            self._flush(ser)
            rate = self.identity.state_rate_hz if self.identity else 0
            if rate == 0 and now - last_hello > 0.02:  # board reports on request only: poll
                self._send(ser, GetState())
                last_hello = now
            stale = max(self.state_timeout, 3.0 / rate) if rate else self.state_timeout
            if now - last_state > stale:
                with self.lock:
                    if self.link_fault != "timeout":
                        self.counters["timeouts"] += 1
                        self.link_fault = "timeout"
                if now - last_rx > max(self.link_timeout, 2 * stale):
                    raise LinkLost("timeout", f"silent for {now - last_rx:.2f} s")
                if now - last_hello > stale:
                    self._send(ser, GetState())
                    last_hello = now
        if not handshake:
            self._send(ser, Hold())  # closing the backend stops the legs at once

    def _connected(self) -> None:
        with self.lock:
            self._sessions += 1
            if self._sessions > 1:
                self.counters["reconnects"] += 1
            self.connected = True
            self.link_fault = None
            self._pending = None  # never resend a setpoint from before the link came up

    def _flush(self, ser: serial.Serial) -> None:
        with self.lock:
            msg, self._pending = self._pending, None
            reqs = list(self._requests)
            self._requests.clear()
        if msg is not None:
            self._send(ser, msg)
        for m, fut in reqs:
            seq = self._send(ser, m)
            with self.lock:
                if isinstance(m, Forward):  # replies are tagged with the inner seq's low byte
                    self._forwards[m.inner[2] if len(m.inner) > 2 else 0] = fut
                else:
                    self._acks[seq] = fut

    def _handle(self, frame: Any) -> bool:
        msg = frame.msg
        with self.lock:
            self.counters["rx_frames"] += 1
        if isinstance(msg, Identify):
            if self.tile_id is not None and msg.tile_id != self.tile_id:
                raise LinkLost("wrong_tile", f"tile {msg.tile_id}, expected {self.tile_id}")
            self.tracker.reset()
            self.tracker.observe(frame.seq)
            self.identity = msg
            return False
        fresh = self.tracker.observe(frame.seq).fresh
        if isinstance(msg, State):
            if not fresh or self.identity is None:
                return False
            with self.lock:
                self.theta, self.speed = msg.theta, msg.speed
                self.mode, self.board_faults, self.last_state = msg.mode, msg.faults, msg
                if self.link_fault == "timeout":
                    self.link_fault = None
                self.counters["board_rx_errors"] = msg.rx_errors
                self.counters["board_seq_gaps"] = msg.rx_gaps
            return True
        if isinstance(msg, Ack | Nack):
            with self.lock:
                if isinstance(msg, Nack):
                    self.counters["nacks"] += 1
                fut = self._acks.pop(msg.ref_seq, None) if msg.ref_type == Config.TYPE else None
            if fut is not None and not fut.done():
                fut.set_result(msg)
        elif isinstance(msg, Forward) and msg.flags & FWD_REPLY:
            with self.lock:
                fut = self._forwards.pop(msg.hops, None)
            if fut is not None and not fut.done():
                try:
                    fut.set_result((msg.target, open_forward(msg).msg))
                except FrameError as e:
                    fut.set_exception(e)
        return False
