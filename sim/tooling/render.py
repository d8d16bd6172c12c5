"""Draw an array scene with matplotlib (mplot3d); frames from a recording.

:func:`draw` fills an Axes3D and returns what it drew (counts of plates,
strips, legs), so tests can check the picture without looking at pixels.
Plates carry ``gid="plate"``, strips ``gid="strip:<status>"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sim.tooling.recording import Recorded, tile_states
from sim.tooling.scene import StripView, TileView
from tilenode.errors import ParamError
from tilenode.wire.messages import TileState

STRIP_COLOURS = {"slack": "#43a047", "taut": "#fb8c00", "violated": "#e53935",
                 "unknown": "#9e9e9e"}
MODE_COLOURS = {"active": "#1b5e20", "inactive": "#455a64", "starting": "#1565c0",
                "hold": "#ef6c00", "fault": "#c62828"}


def draw(ax: Any, tiles: Sequence[TileView], strips: Sequence[StripView],
         title: str = "", objects: Sequence[Any] = ()) -> dict[str, int]:
    """Draw tiles, strips and ``objects`` (:class:`sim.tooling.objects.ObjectView`) on a
    3D Axes (cleared first); returns counts by kind."""
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.cla()
    counts = {"plates": 0, "strips": 0, "legs": 0, "bases": 0}
    for s in strips:
        poly = Poly3DCollection([s.quad], facecolors=STRIP_COLOURS[s.status], alpha=0.55,
                                edgecolors=STRIP_COLOURS[s.status], linewidths=0.8)
        poly.set_gid(f"strip:{s.status}")
        ax.add_collection3d(poly)
        counts["strips"] += 1
    for t in tiles:
        ring = np.vstack([t.base, t.base[:1]])
        ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color="#37474f", lw=1.5)
        disk = Poly3DCollection([t.base], facecolors="#b0bec5", edgecolors="#37474f", alpha=0.8)
        disk.set_gid("base")
        ax.add_collection3d(disk)
        counts["bases"] += 1
        for b, j, e in zip(t.base, t.joints, t.tips, strict=True):
            if not np.all(np.isfinite(j)):
                continue
            ax.plot(*np.stack([b, j]).T, color="#263238", lw=2.2, solid_capstyle="round")
            ax.plot(*np.stack([j, e]).T, color="#607d8b", lw=2.2, solid_capstyle="round")
            ax.scatter(*j, color="#263238", s=6, depthshade=False)
            counts["legs"] += 1
        plate = Poly3DCollection([t.plate], facecolors="#90caf9", edgecolors="#0d47a1",
                                 linewidths=1.2, alpha=0.85)
        plate.set_gid("plate")
        ax.add_collection3d(plate)
        counts["plates"] += 1
        top = t.plate[:, 2].max() + 25.0
        colour = MODE_COLOURS.get(t.mode, "#212121")
        ax.text(t.centre[0], t.centre[1], top, f"{t.id} {t.mode}", ha="center", va="bottom",
                fontsize=7, color=colour, zorder=1000,
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": colour, "alpha": 0.85,
                      "lw": 0.6})
    if objects:
        from sim.tooling.objects import draw_objects

        counts["objects"] = draw_objects(ax, objects)
    _frame(ax, tiles)
    present = sorted({s.status for s in strips}, key=list(STRIP_COLOURS).index)
    if present:
        ax.legend(handles=[Patch(color=STRIP_COLOURS[k], label=_LABELS[k]) for k in present],
                  loc="upper left", fontsize=7, framealpha=0.8)
    known = [s.alpha - s.material for s in strips if s.material is not None]
    if known:
        title = f"{title}   worst α − L = {max(known):+.1f} mm".strip()
    if title:
        ax.set_title(title, fontsize=9)
    return counts


_LABELS = {"slack": "slack (α < 0.9 L)", "taut": "taut (0.9 L ≤ α ≤ L)",
           "violated": "violated (α > L)", "unknown": "L unknown"}


def _frame(ax: Any, tiles: Sequence[TileView]) -> None:
    if not tiles:
        ax.set_xlim(-100, 100), ax.set_ylim(-100, 100), ax.set_zlim(0, 150)
        return
    pts = np.vstack([np.vstack([t.plate, t.base]) for t in tiles])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    lo[:2] -= 20
    hi[:2] += 20
    lo[2], hi[2] = 0.0, max(hi[2] + 40.0, 120.0)
    ax.set_xlim(lo[0], hi[0]), ax.set_ylim(lo[1], hi[1]), ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(np.maximum(hi - lo, 1.0)))
    ax.set_xlabel("x (mm)", fontsize=7), ax.set_ylabel("y (mm)", fontsize=7)
    ax.set_zlabel("z (mm)", fontsize=7)
    ax.tick_params(labelsize=6)


def new_figure(size: tuple[float, float] = (10.0, 6.0)) -> tuple[Any, Any]:
    """A figure with one 3D Axes in a pleasant default view."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=size, dpi=110)
    ax = fig.add_subplot(projection="3d")
    ax.view_init(elev=38, azim=-64)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.93)
    return fig, ax


def latest_states(messages: Sequence[Recorded], prefix: str,
                  until_ns: int | None = None) -> dict[str, TileState]:
    """The latest state per tile id (up to log time ``until_ns``)."""
    out: dict[str, TileState] = {}
    for tid, m, st in tile_states(messages, prefix):
        if until_ns is not None and m.log_time > until_ns:
            break
        out[tid] = st
    return out


def frames(messages: Sequence[Recorded], prefix: str, fps: float,
           duration: float | None = None) -> list[tuple[float, dict[str, TileState]]]:
    """Snapshots ``(time s since start, states)`` every 1/fps s over the recording."""
    if not (0 < fps <= 60):
        raise ParamError("fps", fps, "0 < fps <= 60 Hz")
    states = list(tile_states(messages, prefix))
    if not states:
        return []
    t0, t1 = states[0][1].log_time, states[-1][1].log_time
    span = (t1 - t0) / 1e9 if duration is None else min(duration, (t1 - t0) / 1e9)
    n = max(1, int(span * fps) + 1)
    out: list[tuple[float, dict[str, TileState]]] = []
    cur: dict[str, TileState] = {}
    k = 0
    for f in range(n):
        until = t0 + int(f / fps * 1e9)
        while k < len(states) and states[k][1].log_time <= until:
            cur[states[k][0]] = states[k][2]
            k += 1
        out.append((f / fps, dict(cur)))
    return out


def check_out(path: str | Path) -> str:
    """Output kind for ``--out``: png, gif or mp4 (ParamError otherwise)."""
    ext = Path(path).suffix.lower().lstrip(".")
    if ext not in ("png", "gif", "mp4", "svg", "pdf"):
        raise ParamError("out", str(path), "a .png, .svg, .pdf, .gif or .mp4 file")
    if ext == "mp4":
        from matplotlib import animation

        if not animation.writers.is_available("ffmpeg"):
            raise ParamError("out", str(path), "a .gif or .png file on this machine",
                             "mp4 needs ffmpeg on PATH, which was not found")
    return ext
