"""Commanded-phase skew between tiles, measured with an unskewed observer clock. Pure.

Each tile state carries ``t``, the array time of the tick whose pose it commands; the
observer stamps it with its own monotonic receive time ``rx``. For tile i,
``t − rx = (array time − host time)_i − delay``, where the delay (publish → receipt) is
non-negative. Two estimates of the skew between tiles:

* ``raw``: interpolate each tile's ``t`` over ``rx`` and take, at the same receive instants,
  the spread (max − min over tiles). This is the skew plus the spread of delivery delays.
* ``filtered``: in each window (``window`` s long, sliding by a tenth of it), take per tile
  the largest ``t − rx`` (the least-delayed sample, as the agents' own clock estimate does)
  and the spread of those across tiles. This
  removes most of the delivery jitter and leaves the skew plus the difference of the minimum
  delays (a few hundred µs here).
"""

from __future__ import annotations

import numpy as np


def skew(samples: dict[int, list[tuple[float, float]]], window: float = 1.0,
         step: float = 0.005) -> dict[str, float]:
    """p50/p99/max (s) of both estimates from ``{tile: [(rx, t), ...]}`` (s), and per tile
    the median of its filtered lead over the median tile (ms)."""
    series = {tid: np.array(sorted(v)) for tid, v in samples.items() if len(v) > 2}
    if len(series) < 2:
        raise ValueError("need states from at least two tiles")
    lo = max(s[0, 0] for s in series.values())
    hi = min(s[-1, 0] for s in series.values())
    if hi - lo < 2 * window:
        raise ValueError(f"the tiles overlap for only {hi - lo:.3f} s")
    grid = np.arange(lo, hi, step)
    interp = np.array([np.interp(grid, s[:, 0], s[:, 1]) for s in series.values()])
    raw = interp.max(axis=0) - interp.min(axis=0)
    edges = np.arange(lo, hi - window, window / 10)  # sliding windows
    best = np.array([[np.max(s[(s[:, 0] >= a) & (s[:, 0] < a + window), 1] -
                             s[(s[:, 0] >= a) & (s[:, 0] < a + window), 0])
                      for a in edges] for s in series.values()])
    filt = best.max(axis=0) - best.min(axis=0)
    out = {}
    for name, v in (("raw", raw), ("filtered", filt)):
        out[f"{name}_p50"] = float(np.percentile(v, 50))
        out[f"{name}_p99"] = float(np.percentile(v, 99))
        out[f"{name}_max"] = float(v.max())
    out["seconds"] = float(hi - lo)
    rel = best - np.median(best, axis=0)
    out["per_tile_ms"] = {tid: round(float(np.median(r)) * 1e3, 3)  # type: ignore[assignment]
                          for tid, r in zip(series, rel, strict=True)}
    return out
