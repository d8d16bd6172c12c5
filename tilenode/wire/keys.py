"""The Zenoh key space (prefix ``dms`` by default). One place builds every key.

==============================  =========================================================
key                             what
==============================  =========================================================
``dms/clock``                   coordinator → all: array time, at a steady rate
``dms/clock/sync``              queryable of the coordinator: timestamped clock exchanges
``dms/pattern``                 the active pattern (put on change; also a queryable)
``dms/pattern/set``             anyone → coordinator: partial update (JSON or msgpack map)
``dms/pattern/error``           coordinator → anyone: a rejected update, with the reason
``dms/tile/<id>/state``         tile → all: its state at its state rate, and on a change
``dms/tile/<id>/cmd``           anyone → one tile, addressed by id
``dms/tile/<id>/alive``         liveliness token of a tile
``dms/coordinator/alive``       liveliness token of the coordinator
``dms/coordinator/roster``      coordinator → all: tiles up (on every change, and once a second)
``dms/link/<i>/<j>/<D>``        tile (i, j)'s port D ∈ {N, E, S, W}: what it tells that neighbour
``dms/link/<i>/<j>/alive``      liveliness token of the tile at (i, j), watched by its neighbours
``dms/arm``                     anyone → all: ``{"arm": true|false}`` (re-arm after hold/fault)
``dms/object/<name>/pose``      world or tracker → all: an object's pose (≥ 30 Hz)
``dms/object/<name>/goal``      anyone → steering: where to bring the object
``dms/object/<name>/steer``     steering → all: what it is doing for the object
``dms/world/tile/<id>/cmd``     a tile's world backend → world: leg setpoints or hold
``dms/world/tile/<id>/legs``    world → that tile's backend: the measured legs
``dms/world/status``            world → all: real-time factor, CPU, tiles
==============================  =========================================================

Grid convention: index (i, j), i along x (east), j along y (north). Port E
of (i, j) faces port W of (i + 1, j); port N of (i, j) faces port S of
(i, j + 1). A tile subscribes to exactly the facing ports of its neighbours.
"""

from __future__ import annotations

from dataclasses import dataclass

from tilenode.wire.base import Direction

#: Direction name → (di, dj) grid step.
DIRECTIONS: dict[str, tuple[int, int]] = {"E": (1, 0), "W": (-1, 0), "N": (0, 1), "S": (0, -1)}
OPPOSITE: dict[str, Direction] = {"E": "W", "W": "E", "N": "S", "S": "N"}


@dataclass(frozen=True)
class Keys:
    """Key builder for one prefix."""

    prefix: str = "dms"

    @property
    def clock(self) -> str:
        return f"{self.prefix}/clock"

    @property
    def clock_sync(self) -> str:
        return f"{self.prefix}/clock/sync"

    @property
    def pattern(self) -> str:
        return f"{self.prefix}/pattern"

    @property
    def pattern_set(self) -> str:
        return f"{self.prefix}/pattern/set"

    @property
    def pattern_error(self) -> str:
        return f"{self.prefix}/pattern/error"

    @property
    def arm(self) -> str:
        return f"{self.prefix}/arm"

    @property
    def roster(self) -> str:
        return f"{self.prefix}/coordinator/roster"

    @property
    def coordinator_alive(self) -> str:
        return f"{self.prefix}/coordinator/alive"

    def tile_state(self, tile_id: int | str) -> str:
        return f"{self.prefix}/tile/{tile_id}/state"

    def tile_cmd(self, tile_id: int | str) -> str:
        return f"{self.prefix}/tile/{tile_id}/cmd"

    def tile_alive(self, tile_id: int | str) -> str:
        return f"{self.prefix}/tile/{tile_id}/alive"

    @property
    def all_states(self) -> str:
        return f"{self.prefix}/tile/*/state"

    @property
    def all_alive(self) -> str:
        return f"{self.prefix}/**/alive"

    def link(self, index: tuple[int, int], direction: str) -> str:
        """Port ``direction`` of tile ``index``: what that tile says to its neighbour there."""
        return f"{self.prefix}/link/{index[0]}/{index[1]}/{direction}"

    @property
    def link_all(self) -> str:
        """Every link port of the array (observers)."""
        return f"{self.prefix}/link/*/*/*"

    def link_alive(self, index: tuple[int, int]) -> str:
        """Liveliness token of the tile at grid index ``index`` (neighbours watch it)."""
        return f"{self.prefix}/link/{index[0]}/{index[1]}/alive"

    def facing(self, index: tuple[int, int], direction: str) -> str:
        """The neighbour's port that faces this tile's port ``direction``."""
        di, dj = DIRECTIONS[direction]
        return self.link((index[0] + di, index[1] + dj), OPPOSITE[direction])

    def object_pose(self, name: str) -> str:
        return f"{self.prefix}/object/{name}/pose"

    def object_goal(self, name: str) -> str:
        return f"{self.prefix}/object/{name}/goal"

    def object_steer(self, name: str) -> str:
        return f"{self.prefix}/object/{name}/steer"

    @property
    def all_object_poses(self) -> str:
        return f"{self.prefix}/object/*/pose"

    def world_cmd(self, tile_id: int | str) -> str:
        return f"{self.prefix}/world/tile/{tile_id}/cmd"

    def world_legs(self, tile_id: int | str) -> str:
        return f"{self.prefix}/world/tile/{tile_id}/legs"

    @property
    def world_status(self) -> str:
        return f"{self.prefix}/world/status"

    @property
    def everything(self) -> str:
        return f"{self.prefix}/**"
