"""Watching a running array with a world: object poses, the world's status, the steering
status and array time, beside the tile states of :class:`sim.monitor.Monitor`.

Used by ``sim spawn --world``, the benchmarks (``bench/bench_world.py``,
``bench/world_agreement.py``, ``bench/world_steer.py``) and the process tests.
"""

from __future__ import annotations

import collections
import contextlib
import json
import threading
import time
from collections.abc import Callable
from typing import Any

from sim.monitor import Monitor
from sim.spawn import ArrayProcesses, SpawnConfig
from tilenode.errors import ParamError
from tilenode.runtime.bridge import direct
from tilenode.wire.keys import Keys
from tilenode.wire.messages import Clock, ObjectPose, SteerStatus, WorldStatus, decode


class WorldWatch:
    """Collects ``dms/object/*/pose`` (all of them), ``dms/object/*/steer``,
    ``dms/world/status`` and ``dms/clock`` on an open Zenoh session."""

    def __init__(self, session: Any, prefix: str = "dms", history: int = 100_000) -> None:
        self.session = session
        self.keys = k = Keys(prefix)
        self.lock = threading.Lock()
        self.poses: dict[str, collections.deque[ObjectPose]] = collections.defaultdict(
            lambda: collections.deque(maxlen=history))
        self.steer: dict[str, SteerStatus] = {}
        self.steer_log: list[SteerStatus] = []
        self.status: WorldStatus | None = None
        self.statuses: list[WorldStatus] = []
        self._offset: float | None = None
        self._subs = [session.declare_subscriber(key, direct(cb)) for key, cb in (
            (k.all_object_poses, self._on_pose), (f"{k.prefix}/object/*/steer", self._on_steer),
            (k.world_status, self._on_status), (k.clock, self._on_clock))]

    def close(self) -> None:
        for s in self._subs:
            with contextlib.suppress(Exception):  # a session already closed
                s.undeclare()
        self._subs = []

    def _decode(self, cls: Any, sample: Any) -> Any:
        try:
            return decode(cls, sample.payload.to_bytes())
        except ParamError:
            return None

    def _on_pose(self, sample: Any) -> None:
        p = self._decode(ObjectPose, sample)
        if p is not None:
            with self.lock:
                self.poses[p.name].append(p)

    def _on_steer(self, sample: Any) -> None:
        s = self._decode(SteerStatus, sample)
        if s is not None:
            with self.lock:
                prev = self.steer.get(s.name)
                self.steer[s.name] = s
                if prev is None or (prev.mode, prev.reason, prev.goal) != \
                        (s.mode, s.reason, s.goal):
                    self.steer_log.append(s)

    def _on_status(self, sample: Any) -> None:
        s = self._decode(WorldStatus, sample)
        if s is not None:
            with self.lock:
                self.status = s
                self.statuses.append(s)

    def _on_clock(self, sample: Any) -> None:
        c = self._decode(Clock, sample)
        if c is not None:
            raw = c.t - time.monotonic()
            with self.lock:  # the least delayed message is the best estimate
                self._offset = raw if self._offset is None else max(self._offset, raw)

    def array_time(self) -> float | None:
        """Array time now (s), from the clock messages (None before the first)."""
        with self.lock:
            return None if self._offset is None else time.monotonic() + self._offset

    def latest(self, name: str) -> ObjectPose | None:
        with self.lock:
            q = self.poses.get(name)
            return q[-1] if q else None

    def path(self, name: str) -> list[ObjectPose]:
        with self.lock:
            return list(self.poses.get(name, ()))

    def wait_for(self, pred: Callable[[WorldWatch], bool], timeout: float,
                 poll: float = 0.05) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred(self):
                return True
            time.sleep(poll)
        return False


class LiveArray:
    """A spawned array (:class:`~sim.spawn.ArrayProcesses`) with a :class:`Monitor` and a
    :class:`WorldWatch` on it (``history``: tile states the monitor keeps per tile); a
    context manager that stops everything on exit."""

    def __init__(self, config: SpawnConfig, history: int = 0) -> None:
        self.procs = ArrayProcesses(config)
        self.history = history  # tile states kept per tile (Monitor.history)
        self.config = config
        self.monitor: Monitor | None = None
        self.watch: WorldWatch | None = None

    def __enter__(self) -> LiveArray:
        self.procs.start()
        try:
            self.monitor = Monitor(self.procs.endpoint, self.config.prefix,
                                   history=self.history).__enter__()
            self.watch = WorldWatch(self.monitor.session, self.config.prefix)
        except BaseException:
            self.procs.stop()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> dict[str, int | None]:
        if self.watch is not None:
            self.watch.close()
            self.watch = None
        if self.monitor is not None:
            self.monitor.__exit__(None, None, None)
            self.monitor = None
        return self.procs.stop()

    def all_active(self) -> bool:
        assert self.monitor is not None
        st = self.monitor.snapshot()
        return len(st) == len(self.procs.tiles) and all(s.mode == "active" for s in st.values())

    def put_json(self, key: str, payload: dict[str, Any]) -> None:
        assert self.monitor is not None
        self.monitor.put(key, json.dumps(payload).encode())

    def set_pattern(self, update: dict[str, Any]) -> None:
        """A plain put on ``dms/pattern/set`` (the coordinator validates it)."""
        assert self.monitor is not None
        self.put_json(self.monitor.keys.pattern_set, update)
