"""``sim export``: one CSV per tile from a recording (pure rows + a file writer).

Columns: ``time`` (s since the recording's first message, receive time),
``t`` (array time s), ``mode``, ``version``, commanded and measured pose
(``cmd_delta``, ``cmd_phi`` rad, ``cmd_r`` mm, ``meas_*``), ``theta1..3``
(rad), ``alpha_<dir>`` and ``material_<dir>`` (mm) per link direction the
tile reported, and ``margin`` (min(L − α), mm; empty when unknown).
``pattern.csv`` lists the pattern changes (time, version, apply_at, kind,
the other parameters as JSON).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from sim.tooling.progress import progress
from sim.tooling.recording import Recorded
from sim.tooling.schemas import tile_id_of
from tilenode.errors import ParamError

DIR_ORDER = ("E", "N", "W", "S")
BASE_COLUMNS = ["time", "t", "mode", "version", "cmd_delta", "cmd_phi", "cmd_r",
                "meas_delta", "meas_phi", "meas_r", "theta1", "theta2", "theta3"]


def _num(v: Any) -> Any:
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else ""


def _triple(v: Any) -> list[Any]:
    seq = v if isinstance(v, list) else []
    return [_num(seq[k]) if k < len(seq) else "" for k in range(3)]


def columns(directions: Iterable[str]) -> list[str]:
    """Column names for a tile with links in ``directions``."""
    dirs = [d for d in DIR_ORDER if d in set(directions)]
    return (BASE_COLUMNS + [f"alpha_{d}" for d in dirs] + [f"material_{d}" for d in dirs]
            + ["margin"])


def row(state: dict[str, Any], time_s: float, directions: Iterable[str]) -> list[Any]:
    """One CSV row of a tile state message."""
    alpha = state.get("alpha") if isinstance(state.get("alpha"), dict) else {}
    material = state.get("material") if isinstance(state.get("material"), dict) else {}
    dirs = [d for d in DIR_ORDER if d in set(directions)]
    return ([round(time_s, 6), _num(state.get("t")), state.get("mode", ""),
             _num(state.get("version"))]
            + _triple(state.get("cmd")) + _triple(state.get("meas")) + _triple(state.get("theta"))
            + [_num(alpha.get(d)) for d in dirs] + [_num(material.get(d)) for d in dirs]
            + [_num(state.get("margin"))])


def tables(messages: list[Recorded], prefix: str) -> dict[str, tuple[list[str], list[list[Any]]]]:
    """Tile id → (columns, rows) for every tile state channel in ``messages``."""
    states: dict[str, list[Recorded]] = {}
    for m in messages:
        tid = tile_id_of(m.key, prefix)
        if tid is not None and isinstance(m.value, dict):
            states.setdefault(tid, []).append(m)
    if not messages:
        return {}
    t0 = messages[0].log_time
    out: dict[str, tuple[list[str], list[list[Any]]]] = {}
    for tid, msgs in states.items():
        dirs: set[str] = set()
        for m in msgs:
            for field in ("alpha", "material"):
                if isinstance(m.value.get(field), dict):
                    dirs.update(k for k in m.value[field] if k in DIR_ORDER)
        rows = [row(m.value, (m.log_time - t0) / 1e9, dirs) for m in msgs]
        out[tid] = (columns(dirs), rows)
    return out


PATTERN_COLUMNS = ["time", "version", "apply_at", "kind", "parameters"]


def pattern_rows(messages: list[Recorded], prefix: str) -> list[list[Any]]:
    """Rows of ``pattern.csv``: each change of ``<prefix>/pattern`` (periodic republishes of
    the same version are left out), parameters as JSON."""
    import json

    if not messages:
        return []
    t0 = messages[0].log_time
    out = []
    for m in messages:
        if m.key == f"{prefix}/pattern" and isinstance(m.value, dict):
            if out and out[-1][1] == _num(m.value.get("version")):
                continue
            params = {k: v for k, v in m.value.items()
                      if k not in ("version", "apply_at", "kind", "previous")}
            out.append([round((m.log_time - t0) / 1e9, 6), _num(m.value.get("version")),
                        _num(m.value.get("apply_at")), m.value.get("kind", ""),
                        json.dumps(params, separators=(",", ":"))])
    return out


def _sort_key(tid: str) -> tuple[int, Any]:
    return (0, int(tid)) if tid.lstrip("-").isdigit() else (1, tid)


def write_csv(messages: list[Recorded], prefix: str, out_dir: str | Path) -> list[Path]:
    """Write ``tile_<id>.csv`` per tile into ``out_dir`` (created); returns the paths."""
    d = Path(out_dir)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ParamError("csv", str(out_dir), "a writable directory", str(e)) from e
    tabs = tables(messages, prefix)
    if not tabs:
        raise ParamError("file", "recording", f"a recording with {prefix}/tile/<id>/state messages",
                         "no tile states found")
    paths = []
    for tid in progress(sorted(tabs, key=_sort_key), total=len(tabs), desc="export"):
        cols, rows = tabs[tid]
        path = d / f"tile_{tid}.csv"
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            w.writerows(rows)
        paths.append(path)
    prow = pattern_rows(messages, prefix)
    if prow:
        path = d / "pattern.csv"
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(PATTERN_COLUMNS)
            w.writerows(prow)
        paths.append(path)
    return paths
