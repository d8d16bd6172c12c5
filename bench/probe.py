"""Benchmark-only CPU-time probes for one tile process (single agent or group).

:func:`install` wraps, with ``time.thread_time_ns`` (CPU time of the calling thread):

* ``Agent.step`` — the whole tick of one agent as the loop runs it,
* ``TileNode.tick`` — the pure node, inside the step,
* the node's ``encode`` and ``decode`` (every message built and read by the node, the
  state message's too),
* ``Agent._send`` (the puts and queries) and the simulated backend's read/command/hold.

and writes cumulative totals to ``DIR/<pid>.json`` every :data:`PERIOD` s (from the loop's
thread, inside a step), with the process's CPU time (all threads: Zenoh's included) and
the loop thread's own. A reader takes the difference of two snapshots. The split of one
agent tick:

* control = tick − encode − decode (supervision, control law, building the messages),
* codec = encode + decode,
* transport = step − tick − backend (draining the inbox and link ports, and ``puts``:
  the puts and queries) plus every thread but the loop's (Zenoh's I/O and routing
  threads),
* loop = the loop thread's CPU outside the steps (asyncio, sleeping, waking).

Each probe costs two ``thread_time_ns`` calls; their measured cost is subtracted
(``pair_ns``: one pair, calibrated at install).
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

PERIOD = 0.5  # s between snapshots

_tt = time.thread_time_ns
_acc: dict[str, int] = {}


def _calibrate() -> int:
    n = 20000
    t0 = _tt()
    for _ in range(n):
        _tt()
        _tt()
    return (_tt() - t0) // n


def _timed(name: str, fn: Any, *, fresh: bool = True) -> Any:
    """``fn`` with its CPU time and calls added to the probe ``name`` (``fresh``: a new
    probe; otherwise into the totals of an existing one)."""
    acc = _acc
    if fresh:
        acc[name + "_ns"] = acc[name + "_n"] = 0

    def wrapper(*args: Any, **kw: Any) -> Any:
        t0 = _tt()
        try:
            return fn(*args, **kw)
        finally:
            acc[name + "_ns"] += _tt() - t0
            acc[name + "_n"] += 1
    wrapper.__wrapped__ = fn  # type: ignore[attr-defined]
    return wrapper


def install(directory: str) -> bool:
    """Wrap the probed functions; False when this code has none of them (then only the
    process totals are known)."""
    try:
        from tilenode.hardware.backends import sim
        from tilenode.node import node
        from tilenode.runtime import agent
    except ImportError:
        return False
    pair = _calibrate()
    node.encode = _timed("encode", node.encode)
    node.decode = _timed("decode", node.decode)
    try:  # the state message is built in its own module: its encode is the node's too
        from tilenode.node import statemsg
    except ImportError:
        pass
    else:
        statemsg.encode = _timed("encode", statemsg.encode, fresh=False)
    node.TileNode.tick = _timed("tick", node.TileNode.tick)
    agent.Agent._send = _timed("send", agent.Agent._send)
    for m in ("read", "command", "hold"):
        setattr(sim.SimBackend, m, _timed("backend_" + m, getattr(sim.SimBackend, m)))
    step = _timed("step", agent.Agent.step)
    path = os.path.join(directory, f"{os.getpid()}.json")
    nxt = [time.monotonic()]
    acc = _acc

    def step_and_dump(self: Any, *args: Any, **kw: Any) -> Any:
        out = step(self, *args, **kw)
        now = time.monotonic()
        if now >= nxt[0]:
            nxt[0] = now + PERIOD
            snap = dict(acc, pair_ns=pair, loop_thread_ns=_tt(),
                        process_ns=time.process_time_ns(), wall=now)
            tmp = path + ".tmp"
            with open(tmp, "w") as f:
                json.dump(snap, f)
            os.replace(tmp, path)
        return out
    agent.Agent.step = step_and_dump
    return True


def read(directory: str) -> dict[int, dict[str, float]]:
    """pid → the latest snapshot of every probed process in ``directory``."""
    out = {}
    for name in os.listdir(directory):
        if name.endswith(".json"):
            try:
                with open(os.path.join(directory, name)) as f:
                    out[int(name[:-5])] = json.load(f)
            except (OSError, ValueError):
                continue
    return out


def split(before: dict[int, dict[str, float]], after: dict[int, dict[str, float]]
          ) -> dict[str, float] | None:
    """CPU-µs per agent tick between two :func:`read` snapshots, summed over processes:
    control, codec (encode + decode), backend, transport, loop, total; None without probes."""
    tot: dict[str, float] = {}
    for pid, b in after.items():
        a = before.get(pid)
        if a is None:
            continue
        d = {k: b[k] - a[k] for k in b if isinstance(b[k], (int, float)) and k in a}
        pair = b["pair_ns"]

        def net(name: str, d: dict[str, float] = d, pair: float = pair) -> float:
            return d.get(name + "_ns", 0.0) - pair * d.get(name + "_n", 0.0)

        backend = sum(net("backend_" + m) for m in ("read", "command", "hold"))
        codec = net("encode") + net("decode")
        tick = net("tick")
        step = net("step")
        probes = pair * sum(d.get(k, 0) for k in d if k.endswith("_n"))
        loop_thread = d["loop_thread_ns"] - probes
        others = d["process_ns"] - d["loop_thread_ns"]
        part = {"ticks": d.get("step_n", 0), "control": tick - codec, "codec": codec,
                "backend": backend, "transport_loop": step - tick - backend,
                "puts": net("send"),
                "zenoh_threads": others, "loop": loop_thread - step,
                "total": d["process_ns"] - probes,
                "encodes": d.get("encode_n", 0), "decodes": d.get("decode_n", 0)}
        for k, v in part.items():
            tot[k] = tot.get(k, 0.0) + v
    n = tot.get("ticks", 0)
    if not n:
        return None
    us = {k: v / n / 1e3 for k, v in tot.items() if k not in ("ticks", "encodes", "decodes")}
    us["transport"] = us["transport_loop"] + us["zenoh_threads"]
    us["encodes_per_tick"] = tot["encodes"] / n
    us["decodes_per_tick"] = tot["decodes"] / n
    us["ticks"] = n
    return us
