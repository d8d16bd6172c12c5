"""``sim plot``: commanded vs measured φ and r per tile, α per link against L, and (when
the recording has steered objects) each object's distance to its goal."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sim.tooling.recording import Recorded, patterns, tile_states
from tilenode.errors import ParamError
from tilenode.wire.messages import TileState


def series(messages: Sequence[Recorded], prefix: str) -> dict[str, dict[str, Any]]:
    """Tile id → arrays: ``time`` (s since start), ``cmd``/``meas`` (n, 3), ``alpha``/``material``
    per direction (n,) with NaN where missing."""
    t0 = messages[0].log_time if messages else 0
    raw: dict[str, list[tuple[float, TileState]]] = {}
    for tid, m, st in tile_states(messages, prefix):
        raw.setdefault(tid, []).append(((m.log_time - t0) / 1e9, st))
    out: dict[str, dict[str, Any]] = {}
    for tid, rows in raw.items():
        dirs = sorted({d for _, s in rows for d in s.alpha})
        per = {"alpha": {d: np.array([s.alpha.get(d, np.nan) for _, s in rows]) for d in dirs},
               "material": {d: np.array([s.material.get(d, np.nan) for _, s in rows])
                            for d in dirs}}
        out[tid] = {"time": np.array([t for t, _ in rows]),
                    "cmd": np.array([s.cmd or _UNKNOWN for _, s in rows], dtype=float),
                    "meas": np.array([s.meas for _, s in rows], dtype=float),
                    "index": rows[-1][1].index, **per}
    return out


_UNKNOWN = [np.nan, np.nan, np.nan]


def _signed_phi(p: np.ndarray) -> np.ndarray:
    """Signed tilt along the first δ seen: φ·sign(cos(δ − δ_ref)), so a tilt swinging
    through level plots as a sine rather than a rectified one."""
    phi = p[:, 1].copy()
    ok = np.isfinite(phi) & (np.abs(phi) > 1e-6)
    if not ok.any():
        return phi
    ref = p[ok, 0][0]
    sign = np.where(np.cos(p[:, 0] - ref) < 0, -1.0, 1.0)
    return phi * sign


def pattern_changes(messages: Sequence[Recorded], prefix: str) -> list[tuple[float, Any]]:
    """(time s since start, version) where the pattern version changes (the coordinator
    republishes the active pattern periodically; repeats are not changes)."""
    if not messages:
        return []
    t0 = messages[0].log_time
    out: list[tuple[float, Any]] = []
    for m, pat in patterns(messages, prefix):
        if not out or out[-1][1] != pat.version:
            out.append(((m.log_time - t0) / 1e9, pat.version))
    return out


def figure(messages: Sequence[Recorded], prefix: str) -> tuple[Any, dict[str, int]]:
    """The experiment figure; returns ``(figure, counts)`` with tiles and links drawn."""
    import matplotlib.pyplot as plt

    from sim.tooling.objects import goal_distance

    data = series(messages, prefix)
    if not data:
        raise ParamError("file", "recording", f"a recording with {prefix}/tile/<id>/state")
    distances = goal_distance(messages, prefix)
    rows = 4 if distances else 3
    fig, axes = plt.subplots(rows, 1, figsize=(12, 8.5 + 2.5 * (rows - 3)), sharex=True,
                             dpi=110)
    by_index = {tuple(d["index"]): tid for tid, d in data.items() if d["index"]}
    colours = plt.get_cmap("tab10" if len(data) <= 10 else "tab20")
    links = 0
    ids = sorted(data, key=lambda s: (0, int(s)) if s.lstrip("-").isdigit() else (1, s))
    for k, tid in enumerate(ids):
        d, c = data[tid], colours(k % colours.N)
        label = f"tile {tid}" + (f" {tuple(d['index'])}" if d["index"] else "")
        axes[0].plot(d["time"], _signed_phi(d["cmd"]), "--", color=c, lw=1.0)
        axes[0].plot(d["time"], _signed_phi(d["meas"]), "-", color=c, lw=1.4, label=label)
        axes[1].plot(d["time"], d["cmd"][:, 2], "--", color=c, lw=1.0)
        axes[1].plot(d["time"], d["meas"][:, 2], "-", color=c, lw=1.4)
        for direction, a in d["alpha"].items():
            if direction not in ("E", "N") and len(d["alpha"]) > 1:
                continue  # each link once: from its west / south tile
            step = {"E": (1, 0), "N": (0, 1), "W": (-1, 0), "S": (0, -1)}[direction]
            other = by_index.get((d["index"][0] + step[0], d["index"][1] + step[1]),
                                 "?") if d["index"] else "?"
            axes[2].plot(d["time"], a, "-", color=c, lw=1.2, label=f"{tid}–{other} ({direction})")
            mat = d["material"].get(direction)
            if mat is not None and np.isfinite(mat).any():
                axes[2].plot(d["time"], mat, ":", color=c, lw=1.0)
            links += 1
    axes[0].set_ylabel("φ (rad, signed)\n— meas  -- cmd")
    axes[1].set_ylabel("r (mm)\n— meas  -- cmd")
    axes[2].set_ylabel("α per link (mm)\n— α  ··· L")
    if distances:
        for name, (t, dist) in sorted(distances.items()):
            axes[3].plot(t, dist, "-", lw=1.4, label=name)
        axes[3].axhline(40.0, color="#2e7d32", ls=":", lw=1.0, label="40 mm")
        axes[3].set_ylabel("distance to goal (mm)")
        axes[3].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                       title="object", title_fontsize=7)
    axes[-1].set_xlabel("time since start of recording (s)")
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="tile (i, j)",
                   title_fontsize=7)
    if links:
        axes[2].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="link",
                       title_fontsize=7, ncol=1 + links // 14)
    changes = pattern_changes(messages, prefix)
    for ax in axes:
        ax.grid(alpha=0.3)
        for at, _v in changes:
            ax.axvline(at, color="#616161", ls="-.", lw=0.8)
    for at, v in changes:
        axes[0].annotate(f"pattern v{v}", (at, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(3, -10), textcoords="offset points", fontsize=7, color="#424242")
    fig.tight_layout()
    return fig, {"tiles": len(ids), "links": links, "objects": len(distances)}


def save(messages: Sequence[Recorded], prefix: str, out: str | Path) -> dict[str, int]:
    """Write the figure to ``out`` (png/svg/pdf)."""
    import matplotlib.pyplot as plt

    if Path(out).suffix.lower() not in (".png", ".svg", ".pdf"):
        raise ParamError("out", str(out), "a .png, .svg or .pdf file")
    fig, counts = figure(messages, prefix)
    try:
        fig.savefig(out)
    finally:
        plt.close(fig)
    return counts
