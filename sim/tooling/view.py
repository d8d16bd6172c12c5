"""``sim view``: the array in 3D, live from Zenoh or from a recording.

Still images (.png/.svg/.pdf) show the latest state of every tile;
animations (.gif via Pillow, .mp4 via ffmpeg) one frame per 1/fps s.
Without ``--out`` a window opens and refreshes live (needs a display).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from sim.tooling import scene
from sim.tooling.progress import progress
from sim.tooling.render import check_out, draw, new_figure
from tilenode.errors import ParamError
from tilenode.wire.messages import TileState, decode

States = dict[str, TileState]
_NON_INTERACTIVE = {"agg", "pdf", "ps", "svg", "cairo", "pgf", "template"}


def figure_of(states: States, spacing: float, material: float | None,
              title: str = "", objects: Sequence[Any] = ()) -> tuple[Any, dict[str, int]]:
    """A new figure drawing ``states`` (and ``objects``); returns ``(figure, counts)``."""
    fig, ax = new_figure()
    tiles, strips = scene.build(states, spacing, material)
    counts = draw(ax, tiles, strips, title, objects)
    return fig, counts


def save_still(states: States, out: str | Path, spacing: float, material: float | None,
               title: str = "", objects: Sequence[Any] = ()) -> dict[str, int]:
    """Write one frame to ``out``; returns what was drawn."""
    import matplotlib.pyplot as plt

    check_out(out)
    if not states:
        raise ParamError("source", "no tile states", "at least one tile state message")
    fig, counts = figure_of(states, spacing, material, title, objects)
    try:
        fig.savefig(out, bbox_inches="tight", pad_inches=0.15)
    finally:
        plt.close(fig)
    return counts


def save_animation(frames: Sequence[tuple[float, States]], out: str | Path, fps: float,
                   spacing: float, material: float | None,
                   objects_at: Callable[[float], Sequence[Any]] | None = None) -> int:
    """Write an animation of ``frames`` to ``out`` (.gif or .mp4); returns the frame count.
    ``objects_at(t)`` gives the objects to draw at frame time ``t`` (s)."""
    import matplotlib.pyplot as plt
    from matplotlib import animation

    kind = check_out(out)
    if kind not in ("gif", "mp4"):
        raise ParamError("out", str(out), "a .gif or .mp4 file for an animation")
    if not frames:
        raise ParamError("source", "no tile states", "at least one tile state message")
    fig, ax = new_figure((8.0, 5.0))
    # a fractional rate works (matplotlib's stubs say int)
    writer = (animation.PillowWriter(fps=fps) if kind == "gif"  # type: ignore[arg-type]
              else animation.FFMpegWriter(fps=fps))  # type: ignore[arg-type]
    try:
        with writer.saving(fig, str(out), dpi=90):
            for t, states in progress(frames, total=len(frames), desc="view"):
                tiles, strips = scene.build(states, spacing, material)
                draw(ax, tiles, strips, f"t = {t:6.2f} s",
                     objects_at(t) if objects_at is not None else ())
                writer.grab_frame()
    finally:
        plt.close(fig)
    return len(frames)


class LiveStates:
    """Latest state per tile from a Zenoh subscriber (callback thread → lock-guarded dict)."""

    def __init__(self, session: Any, key: str, prefix: str) -> None:
        from sim.tooling.schemas import tile_id_of

        self._lock = threading.Lock()
        self._states: States = {}
        self._tile_id = lambda k: tile_id_of(k, prefix)
        self._sub = session.declare_subscriber(key, self._on_sample)
        self.object_frames: list[Any] = []

    def _on_sample(self, sample: Any) -> None:
        tid = self._tile_id(str(sample.key_expr))
        try:
            value = decode(TileState, sample.payload.to_bytes())
        except ParamError:
            return
        if tid is not None:
            with self._lock:
                self._states[tid] = value

    def snapshot(self) -> States:
        with self._lock:
            return dict(self._states)

    def close(self) -> None:
        self._sub.undeclare()


def sample_live(live: LiveStates, duration: float, fps: float | None,
                clock: Callable[[], float] = time.monotonic,
                sleep: Callable[[float], None] = time.sleep,
                objects: Any = None) -> list[tuple[float, States]]:
    """Snapshots every 1/fps s for ``duration`` s (fps None: one snapshot at the end).
    With ``objects`` (a :class:`sim.tooling.objects.LiveObjects`), its snapshots at the
    same instants are kept in :attr:`LiveStates.object_frames`."""
    start = clock()
    live.object_frames = []
    if fps is None:
        sleep(duration)
        if objects is not None:
            live.object_frames.append(objects.snapshot())
        return [(clock() - start, live.snapshot())]
    out = []
    n = max(1, int(duration * fps))
    for k in range(n):
        delay = start + k / fps - clock()
        if delay > 0:
            sleep(delay)
        out.append((k / fps, live.snapshot()))
        if objects is not None:
            live.object_frames.append(objects.snapshot())
    keep = [i for i, f in enumerate(out) if f[1]]
    if objects is not None:
        live.object_frames = [live.object_frames[i] for i in keep]
    return [out[i] for i in keep]


def show_window(get_states: Callable[[], States], spacing: float, material: float | None,
                interval_s: float = 0.2,
                get_objects: Callable[[], Sequence[Any]] | None = None) -> None:
    """A live window redrawn every ``interval_s`` until it is closed."""
    import matplotlib
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    if matplotlib.get_backend().lower() in _NON_INTERACTIVE:
        raise ParamError("out", "none", "--out FILE.png|.gif|.mp4",
                         f"no display (matplotlib backend {matplotlib.get_backend()})")
    fig, ax = new_figure()

    def update(_: int) -> list[Any]:
        tiles, strips = scene.build(get_states(), spacing, material)
        draw(ax, tiles, strips, time.strftime("live %H:%M:%S"),
             get_objects() if get_objects is not None else ())
        return []

    anim = FuncAnimation(fig, update, interval=interval_s * 1000, cache_frame_data=False)
    plt.show()
    del anim
