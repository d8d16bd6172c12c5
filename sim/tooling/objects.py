"""Objects in ``sim view`` and ``sim plot``: their poses and trails, live or recorded.

An object is whatever publishes ``<prefix>/object/<name>/pose`` (the world, or a camera
tracker). :class:`ObjectView` is one object to draw: where it is, its axis (the body y
axis: a cylinder's), and the trail of its recent positions. Distance to goal comes from
the steering's ``<prefix>/object/<name>/steer`` status (its goal in mm).
"""

from __future__ import annotations

import collections
import math
import re
import threading
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.tooling.recording import Recorded
from tilenode.errors import ParamError
from tilenode.wire.messages import ObjectPose, SteerStatus, decode, read_as

Array = NDArray[np.float64]
#: s of trail drawn behind an object.
TRAIL_S = 20.0


@dataclass(frozen=True)
class ObjectView:
    """One object to draw (mm, array frame)."""

    name: str
    pos: Array  # (3,)
    axis: Array  # (3,) unit vector of its body y axis
    trail: Array  # (n, 3) positions, oldest first
    goal: tuple[float, float] | None = None


def body_y(quat: Sequence[float]) -> Array:
    """The body y axis of orientation ``quat`` (w, x, y, z) in the array frame."""
    w, x, y, z = quat
    return np.array([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)])


def _name(key: str, prefix: str, what: str) -> str | None:
    m = re.fullmatch(re.escape(prefix) + r"/object/([^/]+)/" + what, key)
    return m.group(1) if m else None


def object_poses(messages: Iterable[Recorded], prefix: str
                 ) -> Iterator[tuple[str, Recorded, ObjectPose]]:
    """(name, message, pose) of every recorded object pose."""
    for m in messages:
        if not m.raw and _name(m.key, prefix, "pose") is not None:
            p = read_as(ObjectPose, m.value)
            if p is not None:
                yield p.name, m, p


def steer_statuses(messages: Iterable[Recorded], prefix: str
                   ) -> Iterator[tuple[str, Recorded, SteerStatus]]:
    """(name, message, status) of every recorded steering status."""
    for m in messages:
        if not m.raw and _name(m.key, prefix, "steer") is not None:
            s = read_as(SteerStatus, m.value)
            if s is not None:
                yield s.name, m, s


def views(poses: dict[str, list[ObjectPose]], goals: dict[str, tuple[float, float] | None],
          trail_s: float = TRAIL_S) -> list[ObjectView]:
    """The views of the latest pose of each object, with ``trail_s`` s of trail."""
    out = []
    for name, ps in sorted(poses.items()):
        if not ps:
            continue
        last = ps[-1]
        trail = np.array([p.pos for p in ps if last.t - p.t <= trail_s], float)
        out.append(ObjectView(name, np.array(last.pos, float), body_y(last.quat), trail,
                              goals.get(name)))
    return out


def recorded_views(messages: Sequence[Recorded], prefix: str, until_ns: int | None = None,
                   trail_s: float = TRAIL_S) -> list[ObjectView]:
    """The objects as they were at log time ``until_ns`` (default: the end)."""
    poses: dict[str, list[ObjectPose]] = {}
    for name, m, p in object_poses(messages, prefix):
        if until_ns is not None and m.log_time > until_ns:
            break
        poses.setdefault(name, []).append(p)
    goals: dict[str, tuple[float, float] | None] = {}
    for name, m, s in steer_statuses(messages, prefix):
        if until_ns is not None and m.log_time > until_ns:
            break
        goals[name] = tuple(s.goal) if s.goal else None  # type: ignore[assignment]
    return views(poses, goals, trail_s)


class LiveObjects:
    """Object poses and goals from a Zenoh session (callback thread → lock-guarded)."""

    def __init__(self, session: Any, prefix: str, trail_s: float = TRAIL_S) -> None:
        self._lock = threading.Lock()
        self._poses: dict[str, collections.deque[ObjectPose]] = collections.defaultdict(
            lambda: collections.deque(maxlen=4000))
        self._goals: dict[str, tuple[float, float] | None] = {}
        self.trail_s = trail_s
        self._subs = [session.declare_subscriber(f"{prefix}/object/*/pose", self._on_pose),
                      session.declare_subscriber(f"{prefix}/object/*/steer", self._on_steer)]

    def _on_pose(self, sample: Any) -> None:
        try:
            p = decode(ObjectPose, sample.payload.to_bytes())
        except ParamError:
            return
        with self._lock:
            self._poses[p.name].append(p)

    def _on_steer(self, sample: Any) -> None:
        try:
            s = decode(SteerStatus, sample.payload.to_bytes())
        except ParamError:
            return
        with self._lock:
            self._goals[s.name] = tuple(s.goal) if s.goal else None  # type: ignore[assignment]

    def snapshot(self) -> list[ObjectView]:
        with self._lock:
            poses = {k: list(v) for k, v in self._poses.items()}
            goals = dict(self._goals)
        return views(poses, goals, self.trail_s)

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


def draw_objects(ax: Any, objects: Sequence[ObjectView]) -> int:
    """Draw each object (a marker, its axis, its name), its trail and its goal; returns
    the number of objects drawn. Artists carry ``gid`` ``object:<name>``, ``trail:<name>``
    and ``goal:<name>``."""
    for k, o in enumerate(objects):
        colour = _COLOURS[k % len(_COLOURS)]
        if len(o.trail) > 1:
            (line,) = ax.plot(o.trail[:, 0], o.trail[:, 1], o.trail[:, 2], color=colour,
                              lw=1.2, alpha=0.8)
            line.set_gid(f"trail:{o.name}")
        half = 40.0 * o.axis
        seg = np.stack([o.pos - half, o.pos + half])
        (axis_line,) = ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=colour, lw=3.0)
        axis_line.set_gid(f"object:{o.name}")
        ax.scatter(*o.pos, color=colour, s=40, depthshade=False, zorder=1001)
        ax.text(o.pos[0], o.pos[1], o.pos[2] + 30.0, o.name, color=colour, fontsize=7,
                ha="center", zorder=1002)
        if o.goal is not None:
            t = np.linspace(0, 2 * math.pi, 40)
            ring = ax.plot(o.goal[0] + 40 * np.cos(t), o.goal[1] + 40 * np.sin(t),
                           np.full_like(t, o.pos[2]), color=colour, ls="--", lw=1.0)[0]
            ring.set_gid(f"goal:{o.name}")
    return len(objects)


_COLOURS = ("#d81b60", "#8e24aa", "#00897b", "#f4511e")


def goal_distance(messages: Sequence[Recorded], prefix: str
                  ) -> dict[str, tuple[Array, Array]]:
    """Object name → (time s since the recording's start, distance mm in the plane to the
    goal the steering had at that time); only where it had one."""
    if not messages:
        return {}
    t0 = messages[0].log_time
    events: list[tuple[int, int, str, Any]] = []
    for name, m, p in object_poses(messages, prefix):
        events.append((m.log_time, 1, name, p))
    for name, m, s in steer_statuses(messages, prefix):
        events.append((m.log_time, 0, name, s))
    events.sort(key=lambda e: (e[0], e[1]))
    goal: dict[str, tuple[float, float] | None] = {}
    out: dict[str, tuple[list[float], list[float]]] = {}
    for when, kind, name, v in events:
        if kind == 0:
            goal[name] = tuple(v.goal) if v.goal else None
            continue
        g = goal.get(name)
        if g is not None:
            ts, ds = out.setdefault(name, ([], []))
            ts.append((when - t0) / 1e9)
            ds.append(math.hypot(v.pos[0] - g[0], v.pos[1] - g[1]))
    return {k: (np.array(t), np.array(d)) for k, (t, d) in out.items()}
