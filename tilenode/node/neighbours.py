"""The neighbour table: what each linked neighbour last shared and whether it is alive.
Pure; times are the tile's local monotonic s.

A neighbour is known from two sources: its link messages (poses, mode, when heard) and
its liveliness token (up or gone). It is *steady* once its link messages have arrived
without a gap longer than the neighbour timeout for :data:`STEADY` s.
"""

from __future__ import annotations

from collections.abc import ItemsView, Iterator, Mapping
from dataclasses import dataclass

from tilenode.core.kinematics import Pose

#: s of uninterrupted link messages from a neighbour before a tile arms next to it
STEADY = 0.3


@dataclass(slots=True)
class Neighbour:
    """What a neighbour last shared: poses (δ, φ, r) (rad, rad, mm) and when (local s).

    ``pose`` is its measured pose, ``cmd`` the pose it commands now (None when it does
    not command, or is an older tile that does not say), ``next_pose`` the pose it plans to
    command next tick, at array time ``t`` (s; None when it did not say).
    """

    next_pose: Pose
    pose: Pose
    mode: str
    heard: float
    alive: bool = True
    steady_since: float = 0.0
    cmd: Pose | None = None
    t: float | None = None


class NeighbourTable(Mapping[str, Neighbour]):
    """Direction → :class:`Neighbour`, for the neighbours heard from (a Mapping), plus
    their liveliness (:meth:`token`)."""

    def __init__(self, directions: list[str], timeout: float) -> None:
        self.directions = directions
        self.timeout = timeout
        self._shared: dict[str, Neighbour] = {}
        self._tokens: dict[str, bool] = {}

    # ----- Mapping ------------------------------------------------------
    def __getitem__(self, d: str) -> Neighbour:
        return self._shared[d]

    def __iter__(self) -> Iterator[str]:
        return iter(self._shared)

    def __len__(self) -> int:
        return len(self._shared)

    # the Mapping mixins go through __getitem__ one key at a time: read the dict itself
    def items(self) -> ItemsView[str, Neighbour]:
        return self._shared.items()

    def get(self, d: str, default: Neighbour | None = None) -> Neighbour | None:  # type: ignore[override]
        return self._shared.get(d, default)

    def __contains__(self, d: object) -> bool:
        return d in self._shared

    # ----- inputs -------------------------------------------------------
    def heard(self, d: str, next_pose: Pose, pose: Pose, mode: str, received: float,
              cmd: Pose | None = None, t: float | None = None) -> None:
        """A link message from the neighbour in direction ``d``."""
        prev = self._shared.get(d)
        steady = received if prev is None or received - prev.heard > self.timeout or \
            not prev.alive else prev.steady_since
        self._shared[d] = Neighbour(next_pose, pose, mode, received, True, steady, cmd, t)
        self._tokens.setdefault(d, True)

    def token(self, d: str, up: bool) -> None:
        """The neighbour's liveliness token appeared (``up``) or vanished."""
        self._tokens[d] = up
        if not up and d in self._shared:
            self._shared[d].alive = False

    # ----- queries ------------------------------------------------------
    def tokens(self) -> dict[str, bool]:
        """Direction → token up, for every neighbour whose token was ever seen."""
        return dict(self._tokens)

    def up(self, d: str) -> bool:
        return self._tokens.get(d, False)

    def missing(self, expected: set[str]) -> list[str]:
        """Expected neighbours whose token is not up, sorted."""
        return sorted(d for d in expected if not self._tokens.get(d))

    def unsteady(self, expected: set[str], now: float) -> list[str]:
        """Neighbours (expected or heard) not yet heard steadily for :data:`STEADY` s."""
        dirs = expected | set(self._shared)
        return sorted(d for d in dirs if now - (self._shared[d].steady_since if d in
                                                 self._shared else now) < STEADY)

    def lost(self, expected: set[str], now: float) -> str | None:
        """The first neighbour lost (token gone, or silent past the timeout), else None.
        A neighbour found silent is marked not alive."""
        for d, nb in self._shared.items():
            if not self._tokens.get(d, True) or now - nb.heard > self.timeout:
                nb.alive = False
                return d
        for d in expected:
            if not self._tokens.get(d):
                return d
        return None
