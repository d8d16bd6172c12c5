"""The array's geometry: which tiles exist, where, and the material on each link.

Built once (from ``--grid/--spacing/--material`` flags or an ``--array FILE.toml``)
and passed down frozen. A tile only ever uses its own links; the coordinator
uses all of them to validate patterns.

TOML format (lengths mm)::

    [array]
    spacing = 240.0      # default D between neighbouring bases
    material = 100.0     # default L of every link
    tolerance = 0.0      # allowed α excess over L
    grid = "2x5"         # rows x columns: j in 0..rows-1, i in 0..cols-1

    [[tile]]             # optional: explicit tiles instead of (or besides) grid
    id = 11
    index = [5, 0]

    [[link]]             # optional per-link overrides; a and b are grid indices
    a = [0, 0]
    b = [1, 0]
    spacing = 250.0
    material = 110.0

Tile ids default to ``1 + i + j·cols`` for grid tiles.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tilenode.analysis.planner import Link, check_material, check_spacing
from tilenode.core.patterns import phase_index
from tilenode.errors import ParamError
from tilenode.wire.keys import DIRECTIONS

Index = tuple[int, int]


@dataclass(frozen=True)
class LinkSpec:
    """One side of a tile: the neighbour's index, base offset (mm) and material L (mm)."""

    direction: str
    neighbour: Index
    offset: tuple[float, float]
    material: float


@dataclass(frozen=True)
class ArraySpec:
    """Tiles (id → index) and per-link spacing/material overrides."""

    spacing: float = 240.0
    material: float = 100.0
    tolerance: float = 0.0
    tiles: dict[int, Index] = field(default_factory=dict)
    overrides: dict[tuple[Index, Index], tuple[float, float]] = field(default_factory=dict)

    def link_values(self, a: Index, b: Index) -> tuple[float, float]:
        """(spacing, material) in mm of the link between grid indices a and b."""
        key = (a, b) if (a, b) in self.overrides else (b, a)
        return self.overrides.get(key, (self.spacing, self.material))

    def links_of(self, index: Index, known_only: bool = False) -> dict[str, LinkSpec]:
        """The tile's links by direction. With ``known_only``, only to tiles in the spec."""
        return self._links_of(index, set(self.tiles.values()), known_only)

    def _links_of(self, index: Index, present: set[Index], known_only: bool
                  ) -> dict[str, LinkSpec]:
        out: dict[str, LinkSpec] = {}
        for d, (di, dj) in DIRECTIONS.items():
            nb = (index[0] + di, index[1] + dj)
            if (known_only or present) and nb not in present:
                continue
            spacing, material = self.link_values(index, nb)
            out[d] = LinkSpec(d, nb, (di * spacing, dj * spacing), material)
        return out

    def links(self, delta: float) -> list[Link]:
        """Every link of the array (each once) as analysis links for travel direction Δ."""
        present = set(self.tiles.values())
        ends: list[tuple[Index, Index, LinkSpec, str]] = []
        for a in sorted(present):
            mine = self._links_of(a, present, True)
            ends += [(a, mine[d].neighbour, mine[d], d) for d in ("E", "N") if d in mine]
        if not ends:
            return []
        ks = phase_index(np.array([(a, b) for a, b, _, _ in ends], float), delta)
        return [Link(float(ka), float(kb), spec.offset, spec.material, f"{list(a)}{d}")
                for (a, _, spec, d), (ka, kb) in zip(ends, np.atleast_2d(ks), strict=True)]

    def id_of(self, index: Index) -> int | None:
        for tid, idx in self.tiles.items():
            if idx == index:
                return tid
        return None


def parse_grid(text: str) -> tuple[int, int]:
    """``"RxC"`` → (rows, cols), e.g. ``"2x5"`` → (2, 5)."""
    try:
        rows, cols = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise ParamError("grid", text, "ROWSxCOLS, e.g. 2x5") from None
    if not (1 <= rows <= 100 and 1 <= cols <= 100):
        raise ParamError("grid", text, "1..100 rows and columns")
    return rows, cols


def grid_tiles(rows: int, cols: int) -> dict[int, Index]:
    """Tile ids 1 + i + j·cols for a rows × cols grid."""
    return {1 + i + j * cols: (i, j) for j in range(rows) for i in range(cols)}


def parse_index(text: str) -> Index:
    """``"I,J"`` → (i, j)."""
    try:
        i, j = (int(p) for p in text.split(","))
    except ValueError:
        raise ParamError("index", text, "two integers I,J, e.g. 0,1") from None
    if abs(i) > 10_000 or abs(j) > 10_000:
        raise ParamError("index", text, "|I|, |J| <= 10000")
    return i, j


def uniform(spacing: float, material: float, grid: str | None = None,
            tolerance: float = 0.0) -> ArraySpec:
    """A uniform array; with ``grid`` the tiles are known too."""
    check_spacing(spacing)
    check_material(material)
    _check_tolerance(tolerance)
    tiles = grid_tiles(*parse_grid(grid)) if grid else {}
    return ArraySpec(float(spacing), float(material), float(tolerance), tiles)


def load(path: str) -> ArraySpec:
    """Read an array TOML file (format in the module docstring)."""
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except OSError as e:
        raise ParamError("array", path, "a readable TOML file", str(e)) from e
    except tomllib.TOMLDecodeError as e:
        raise ParamError("array", path, "valid TOML", str(e)) from e
    return from_dict(data)


def from_dict(data: dict[str, Any]) -> ArraySpec:
    top = data.get("array", {})
    unknown = set(top) - {"spacing", "material", "tolerance", "grid"}
    if unknown:
        raise ParamError("array." + sorted(unknown)[0], "?", "spacing material tolerance grid")
    spacing = check_spacing(top.get("spacing", 240.0))
    material = check_material(top.get("material", 100.0))
    tolerance = _check_tolerance(top.get("tolerance", 0.0))
    tiles = grid_tiles(*parse_grid(top["grid"])) if "grid" in top else {}
    for t in data.get("tile", []):
        tid, idx = t.get("id"), t.get("index")
        if not isinstance(tid, int) or not (isinstance(idx, list) and len(idx) == 2):
            raise ParamError("tile", t, "id = INT and index = [I, J]")
        tiles[tid] = (int(idx[0]), int(idx[1]))
    if len(set(tiles.values())) != len(tiles):
        raise ParamError("tile", "duplicate index", "one tile per grid index")
    overrides = {}
    for ln in data.get("link", []):
        a, b = ln.get("a"), ln.get("b")
        if not (isinstance(a, list) and isinstance(b, list) and len(a) == len(b) == 2):
            raise ParamError("link", ln, "a = [I, J] and b = [I, J]")
        a, b = (int(a[0]), int(a[1])), (int(b[0]), int(b[1]))
        if abs(a[0] - b[0]) + abs(a[1] - b[1]) != 1:
            raise ParamError("link", ln, "a and b must be grid neighbours")
        overrides[(a, b)] = (check_spacing(ln.get("spacing", spacing)),
                             check_material(ln.get("material", material)))
    return ArraySpec(spacing, material, tolerance, tiles, overrides)


def _check_tolerance(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
        math.isfinite(value) and 0 <= value <= 50
    ):
        raise ParamError("tolerance", value, "0 <= tolerance <= 50 mm")
    return float(value)
