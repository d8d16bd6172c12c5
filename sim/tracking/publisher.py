"""Publish tracked poses on ``dms/object/<name>/pose``, stamped with array time.

Array time comes from the coordinator's ``dms/clock`` (the tiles' estimator,
:class:`~tilenode.node.clocksync.ClockSync`); before one is heard the publisher stamps its
own time since start. An object that goes missing is logged once (with why), and again
when it is found; nothing is published for it meanwhile.
"""

from __future__ import annotations

import logging

import numpy as np
from numpy.typing import NDArray

from sim.tracking.tracker import Observation, Tracker
from tilenode.errors import ParamError
from tilenode.node.clocksync import ClockSync
from tilenode.runtime.transport import Inbox, Publisher, Transport
from tilenode.wire.keys import Keys
from tilenode.wire.messages import Clock, decode, encode

log = logging.getLogger(__name__)


class TrackPublisher:
    """Runs ``tracker`` on each frame and puts the poses on ``transport``."""

    def __init__(self, tracker: Tracker, transport: Transport, prefix: str = "dms",
                 start: float = 0.0) -> None:
        self.tracker = tracker
        self.keys = Keys(prefix)
        self.sync = ClockSync()
        self.inbox = Inbox()
        self._start = start
        self._seen: dict[str, bool] = {}
        self.published = 0
        transport.subscribe(self.keys.clock, self.inbox.push)
        self._pubs: dict[str, Publisher] = {
            o.name: transport.publisher(self.keys.object_pose(o.name))
            for o in tracker.objects}

    def array_time(self, now: float) -> float:
        """Array time (s) at local ``now`` (s)."""
        for msg in self.inbox.drain():
            try:
                c = decode(Clock, msg.payload)
            except ParamError as e:
                log.debug("bad clock message: %s", e)
                continue
            self.sync.observe(c.t, msg.received, c.epoch)
        offset = self.sync.advance(now)
        return now - self._start if offset is None else now + offset

    def step(self, frame: NDArray[np.uint8], now: float) -> Observation:
        """Track one frame captured at local time ``now`` (s) and publish what was found."""
        obs = self.tracker.observe(frame, self.array_time(now))
        for pose in obs.poses:
            self._pubs[pose.name].put(encode(pose))
            self.published += 1
            if self._seen.get(pose.name) is False:
                log.warning("%s: found again at (%.1f, %.1f) mm", pose.name, *pose.pos[:2])
            self._seen[pose.name] = True
        for name, why in obs.missing.items():
            if self._seen.get(name, True):
                log.warning("%s: not in the frame, nothing published: %s", name, why)
            self._seen[name] = False
        return obs
