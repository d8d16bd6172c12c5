"""The pattern versions a tile knows: the one in force, the one it blends from, and the
ones announced for later. Pure; times are array time (s).

A version is in force from its ``apply_at``; for ``blend`` s after that, the pose is
blended (smoothstep through the tilt vectors) from the previous version's pose, so a live
change never steps the target.
"""

from __future__ import annotations

from tilenode.core.kinematics import Pose
from tilenode.core.patterns import Versioned, phase_index
from tilenode.core.ramps import blend, smoothstep


class PatternVersions:
    """Versions of one tile at grid ``index``; ``blend`` is the change duration (s)."""

    def __init__(self, index: tuple[int, int], blend: float) -> None:
        self.index = index
        self.blend = blend
        self.current: Versioned | None = None
        self.previous: Versioned | None = None
        self.pending: list[Versioned] = []
        self._k_cache: dict[int, float] = {}

    def reset(self) -> None:
        """Forget every version (a new coordinator epoch restarted time and versions)."""
        self.current, self.previous, self.pending = None, None, []
        self._k_cache.clear()

    def offer(self, v: Versioned) -> bool:
        """A pattern message arrived; returns True if its version is new."""
        known = max([p.version for p in self.pending] + [self.current.version if self.current
                                                          else -1])
        if v.version <= known:
            return False
        self.pending.append(v)
        self.pending.sort(key=lambda p: p.apply_at)
        return True

    @property
    def version(self) -> int:
        """The version in force (0 before any)."""
        return self.current.version if self.current else 0

    def k(self, v: Versioned | None = None) -> float:
        """Phase index under ``v`` (default the version in force; it depends on its Δ)."""
        v = v or self.current
        if v is None:
            return 0.0
        k = self._k_cache.get(v.version)
        if k is None:
            k = self._k_cache[v.version] = float(phase_index(self.index,
                                                              float(v.pattern.delta)))
        return k

    def pose(self, t: float) -> Pose | None:
        """Target pose at array time t (blended), taking in the versions whose time came."""
        self.current, self.previous, taken = self._in_force(t)
        del self.pending[:taken]
        if self.current is None:
            return None
        if self.previous is not None and t - self.current.apply_at >= self.blend:
            self.previous = None
        return self._blended(t, self.current, self.previous)

    def peek(self, t: float) -> Pose | None:
        """The target at a future time as :meth:`pose` will give it, without taking in
        pending versions (what the tile shares as its next pose)."""
        if self.current is None:
            return None
        cur, prev, _ = self._in_force(t)
        if cur is None:
            return None
        return self._blended(t, cur, prev)

    def _in_force(self, t: float) -> tuple[Versioned | None, Versioned | None, int]:
        """(current, previous, number of pending versions taken) at array time t: each
        pending version whose apply_at has come replaces the current one, which stays as the
        previous while the blend from it lasts."""
        cur, prev, taken = self.current, self.previous, 0
        for nxt in self.pending:
            if nxt.apply_at > t:
                break
            prev = cur if cur and nxt.apply_at > t - self.blend else None
            cur, taken = nxt, taken + 1
        return cur, prev, taken

    def _blended(self, t: float, current: Versioned, previous: Versioned | None) -> Pose:
        pose = current.pattern.pose(t, self.k(current))
        if previous is None:
            return pose
        w = (t - current.apply_at) / self.blend
        if w >= 1.0:
            return pose
        return blend(previous.pattern.pose(t, self.k(previous)), pose, smoothstep(w))
