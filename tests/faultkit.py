"""Helpers for the multi-process fault tests (real processes, real Zenoh on loopback)."""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np

from sim.monitor import Monitor
from tilenode.analysis.kinematics import tilt_vector
from tilenode.core.patterns import Versioned, phase_index

#: A moving pattern with margin on a D = 240, L = 100 mm array.
MOVING = json.dumps({"preset": "A", "phi_max": 0.08})


def all_active(mon: Monitor, n: int) -> bool:
    return len(mon.latest) >= n and sum(s["mode"] == "active" for s in mon.latest.values()) >= n


def states(mon: Monitor, tid: int) -> list[dict[str, Any]]:
    with mon.lock:
        return [s for _, s in mon.history[tid]]


def first(mon: Monitor, tid: int, after: float, pred) -> dict[str, Any] | None:
    """First state of tile ``tid`` published after monotonic ``after`` matching ``pred``."""
    return next((s for s in states(mon, tid) if s["mono"] >= after and pred(s)), None)


#: What a tile says while it catches up with the pattern after falling behind it (a host
#: stall of 100–300 ms, which these machines have now and then): within its legs' speed
#: bounds, as it must. At most ``CATCH_UP_SHARE`` of a tile's states may say so.
CATCHING_UP = "catching up with the pattern"
CATCH_UP_SHARE = 0.1


def in_phase(mon: Monitor, tid: int, since_t: float,
             excused: tuple[str, ...] = ()) -> tuple[int, float]:
    """(number of active states after array time ``since_t``, worst |cmd − formula|).

    Poses are compared as plate tilt vectors and r, so (δ, −φ, r) equals (δ + π, φ, r).
    A state whose reason starts with one of ``excused``, or with ``CATCHING_UP`` (no more
    than ``CATCH_UP_SHARE`` of them), may deviate (and is left out of the worst error).
    """
    pat = Versioned.from_dict(mon.patterns[-1])
    st = [s for s in states(mon, tid) if s["t"] is not None and s["t"] > since_t
          and s["mode"] == "active" and s["cmd"] is not None
          and s["version"] == pat.version]
    if not st:
        seen = [(s["t"], s["mode"], s["version"], s["reason"]) for s in states(mon, tid)[-5:]]
        raise AssertionError(f"tile {tid}: no active state of v{pat.version} after t={since_t}"
                             f": latest {seen}")
    k = phase_index(tuple(st[-1]["index"]), pat.pattern.delta)
    cmd = np.array([s["cmd"] for s in st])
    expect = pat.pattern.poses(np.array([s["t"] for s in st]), k)
    err = np.maximum(np.abs(tilt_vector(cmd) - tilt_vector(expect)).max(axis=-1),
                     np.abs(cmd[:, 2] - expect[:, 2]))
    late = sum(s["reason"].startswith(CATCHING_UP) for s in st)
    assert late <= CATCH_UP_SHARE * len(st), (tid, f"{late} of {len(st)} states catching up")
    excused = (*excused, CATCHING_UP)
    ok = np.array([not s["reason"].startswith(excused) for s in st])
    bad = [(s["t"], s["reason"]) for s, e, o in zip(st, err, ok, strict=True)
           if e > 1e-6 and o]
    assert not bad, (tid, len(bad), bad[:3])
    return len(st), float(err[ok].max()) if ok.any() else 0.0


def links_seen(mon: Monitor, seconds: float = 1.0) -> dict[str, int]:
    """Link key → messages an observer on Zenoh received in ``seconds`` s, counted once the
    publishers have had 0.5 s to learn that it listens."""
    import zenoh

    sub = mon.session.declare_subscriber(mon.keys.link_all, zenoh.handlers.RingChannel(10000))
    try:
        time.sleep(0.5)
        while sub.try_recv() is not None:
            pass
        time.sleep(seconds)
        seen: dict[str, int] = {}
        while (sample := sub.try_recv()) is not None:
            seen[str(sample.key_expr)] = seen.get(str(sample.key_expr), 0) + 1
        return seen
    finally:
        sub.undeclare()


def wait_quiet(seconds: float) -> None:
    time.sleep(seconds)


def transitions(mon: Monitor, tid: int) -> list[tuple[float, str, int, str]]:
    """(array time, mode, version, reason) at each change of mode or reason (diagnostics)."""
    out: list[tuple[float, str, int, str]] = []
    for s in states(mon, tid):
        key = (s["mode"], s["version"], s["reason"])
        if not out or out[-1][1:] != key:
            out.append((s["t"], *key))
    return out[-8:]
