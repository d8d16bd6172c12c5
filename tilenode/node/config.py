"""The tile node's configuration, built once and passed down, and what one tick returns."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import NamedTuple

from tilenode.core.arrayspec import ArraySpec, Index
from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.node.clocksync import ClockConfig
from tilenode.node.control import ControlConfig, Legs

#: golden-ratio steps spread tiles' tick phases over the period by id
_GOLDEN = 0.6180339887498949
#: most tiles of a group that share a phase: a border phase (of one checkerboard colour)
#: or a phase of the tiles inside (a cluster's ticks run back to back in one wake-up, so
#: its last tile is up to CLUSTER − 1 ticks late)
CLUSTER = 8


def checkerboard_phase(index: Index) -> float:
    """The tick phase (fraction of the period) of a tile by the colour of its grid index
    on a checkerboard: 0 where i + j is even, 1/2 where it is odd.

    A tile's four neighbours are all of the other colour, so they tick together, half a
    period from it: their link messages reach it together (each hop, Zenoh's threads and
    the router's, handles them as one batch) and half a period old every tick. The
    default of ``tilenode agent``, one tile a process.
    """
    return 0.5 * ((index[0] + index[1]) % 2)


def border_phases(array: ArraySpec, hosted: Iterable[int]) -> dict[int, float]:
    """Tick phases (fractions of the period) for the tiles of one process (``hosted``: tile
    ids of ``array``) that have a link to a tile of another process: tile id → phase.

    Such a border tile puts a link message through Zenoh every tick. A put made alone
    wakes Zenoh's send thread, the router's and the receiver's once per message; puts made
    one after another share those wake-ups (see :mod:`tilenode.runtime.loop`). So border
    tiles tick together: on their :func:`checkerboard_phase` (the tiles facing them across
    the border, of the other colour, then tick together half a period away), in clusters
    of at most :data:`CLUSTER` by id, each further cluster of a colour moved along
    its half of the period by golden-ratio steps (a cluster's ticks run back to back, so
    a bigger one would make its last tile late). Tiles inside the process are not in the
    result (:func:`group_phases` places them).
    """
    here = {tid: array.tiles[tid] for tid in hosted}
    indices = set(here.values())
    border = sorted(tid for tid, idx in here.items()
                    if any(ln.neighbour not in indices
                           for ln in array.links_of(idx, known_only=True).values()))
    out: dict[int, float] = {}
    rank = [0, 0]
    for tid in border:
        colour = (here[tid][0] + here[tid][1]) % 2
        k, rank[colour] = rank[colour] // CLUSTER, rank[colour] + 1
        out[tid] = 0.5 * colour + 0.5 * ((k * _GOLDEN) % 1.0)
    return out


def group_phases(array: ArraySpec, hosted: Iterable[int]) -> dict[int, float]:
    """Tick phases (fractions of the period) for every tile of one process (``hosted``: tile
    ids of ``array``): tile id → phase.

    The border tiles as :func:`border_phases` places them; the tiles inside in clusters of
    at most :data:`CLUSTER` by id (neighbouring rows of a grid), each cluster at the
    middle of the widest gap the clusters placed before it left on the period. A process
    wakes once a cluster, and a cluster's ticks run back to back: fewer wake-ups, each
    with its caches warm from the tick before (100 tiles in two processes: 164–169
    against 174–176 µs of CPU a tile-tick, measured interleaved), for at most
    ``CLUSTER − 1`` ticks of lateness.
    """
    ids = sorted(hosted)
    out = border_phases(array, ids)
    taken = sorted(set(out.values()))
    inside = [tid for tid in ids if tid not in out]
    for start in range(0, len(inside), CLUSTER):
        phase = _widest_gap(taken)
        for tid in inside[start:start + CLUSTER]:
            out[tid] = phase
        taken = sorted([*taken, phase])
    return out


def _widest_gap(taken: list[float]) -> float:
    """The middle of the widest gap between the sorted phases ``taken`` on the circle of
    the period (the first such gap; 0 when nothing is taken)."""
    if not taken:
        return 0.0
    best, at = -1.0, 0.0
    for i, p in enumerate(taken):
        q = taken[i + 1] if i + 1 < len(taken) else taken[0] + 1.0
        if q - p > best:
            best, at = q - p, p + 0.5 * (q - p)
    return at % 1.0


@dataclass(frozen=True)
class NodeConfig:
    """Everything one tile node needs, built once (by the CLI or a test).

    Times in s; ``tick_phase`` places this tile's ticks at array time
    (n + tick_phase)·period (None spreads tiles over the period by id, so the tiles of
    one host do not all wake at once).
    """

    tile_id: int
    index: Index
    array: ArraySpec
    control: ControlConfig = field(default_factory=ControlConfig)
    clock: ClockConfig = field(default_factory=ClockConfig)
    geometry: TileGeometry = DEFAULT_GEOMETRY
    auto_arm: bool = False
    neighbour_timeout: float = 0.12  # s without a link message → neighbour lost
    overrun_limit: int = 5  # consecutive overruns (ticks a whole period late) → hold
    tick_phase: float | None = None
    prefix: str = "dms"
    backend: str = "sim"
    #: s an arm request that came before the tile was ready is kept (then refused)
    arm_wait: float = 5.0
    #: Hz of state messages (0, or at least the tick rate: every tick); a state also goes
    #: out at once when the mode, reason, pattern version, error or arm answer changes
    state_rate: float = 0.0

    @property
    def phase(self) -> float:
        """Where in the period (fraction in [0, 1)) this tile's ticks fall."""
        if self.tick_phase is not None:
            return self.tick_phase
        return (self.tile_id * _GOLDEN) % 1.0


class TickOutput(NamedTuple):
    """What the loop does after a tick: command ``theta`` (rad), or ``hold`` the legs
    (neither: leave the device alone), then put each of ``puts`` and ask each of
    ``queries`` (key, payload)."""

    theta: Legs | None
    hold: bool
    puts: list[tuple[str, bytes]]
    queries: list[tuple[str, bytes | None]]
