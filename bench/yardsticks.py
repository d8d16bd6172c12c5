"""The host's yardsticks, measured beside a benchmark's array: a process that only ticks
(the scheduling floor: how late a tick is with nothing to do) and two tiles in memory
ticking at the same rate (the reference tick: what the same work costs on this host at
this moment). The figures of a run follow the host; these say how fast it was."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent


_SLEEPER = """
import sys, time
rate, n = float(sys.argv[1]), int(sys.argv[2])
dt, out = 1.0 / rate, []
c0 = time.process_time()
nxt = start = time.monotonic()
end = nxt + n * dt
while nxt < end:
    nxt += dt
    time.sleep(max(0.0, nxt - time.monotonic()))
    now = time.monotonic()
    out.append(now - nxt)
    while nxt + dt < now:  # skip missed deadlines, as the agents do
        nxt += dt
# first number: this process's CPU as a fraction of one core over its loop
cpu = (time.process_time() - c0) / (time.monotonic() - start)
print(cpu, " ".join(f"{x:.6f}" for x in out))
"""


def floor_process(rate: float, seconds: float) -> subprocess.Popen:
    """A process that only ticks at ``rate`` Hz and reports its lateness: the machine's own
    scheduling floor (virtual machines stall whole vCPUs now and then), measured alongside."""
    return subprocess.Popen([sys.executable, "-c", _SLEEPER, str(rate), str(int(rate * seconds))],
                            stdout=subprocess.PIPE, text=True)


def floor_lateness(proc: subprocess.Popen) -> tuple[float, np.ndarray]:
    """(CPU as % of one core, lateness of every tick in s) of a :func:`floor_process`."""
    out, _ = proc.communicate(timeout=600)
    vals = [float(x) for x in out.split()]
    return 100 * vals[0], np.array(vals[1:])


_REFERENCE = """
import sys
from bench_idle import tick_cost, warm_bus
rate, n = float(sys.argv[1]), int(sys.argv[2])
bus = warm_bus(2)
print("ready", flush=True)
print(tick_cost(bus, 1.0 / rate, n, paced=True), tick_cost(bus, 0.0, 300))
"""


def reference_process(rate: float, seconds: float) -> subprocess.Popen:
    """Two tiles in memory (``sim.virtual``) ticking at ``rate`` Hz alongside the array: what
    the same tick costs on this host at this moment, after a period asleep and run straight
    (the host's idle penalty, :mod:`bench_idle`, moves from run to run). Always this
    checkout's code, also with ``--code``, so that two codes compared share one yardstick.

    Returns once the process has started and warmed up (about a second of a core, which
    would otherwise fall in the measured window and make the tiles late); its paced ticks
    then run for ``seconds`` s, and the straight ones after them."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(BENCH), str(BENCH.parent)])}
    proc = subprocess.Popen([sys.executable, "-c", _REFERENCE, str(rate), str(int(rate * seconds))],
                            stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None
    proc.stdout.readline()  # "ready" (or "" if it failed: its figures come out as nan)
    return proc


def reference_cost(proc: subprocess.Popen) -> tuple[float, float]:
    """(µs of CPU an agent tick after a period asleep, the same run straight) of a
    :func:`reference_process`."""
    out, _ = proc.communicate(timeout=600)
    try:
        cold, warm = (float(x) for x in out.split())
    except ValueError:  # it failed (its error went to stderr): the figures go on without it
        return float("nan"), float("nan")
    return cold, warm
