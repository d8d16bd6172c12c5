"""What /proc says of processes and of the machine: CPU seconds, memory, threads.

Linux only; the benchmarks read these before and after a window and take differences.
"""

from __future__ import annotations

import os

TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int, tid: int | None = None) -> float:
    """CPU s (user + system) of process ``pid``, or of its thread ``tid``."""
    path = f"/proc/{pid}/stat" if tid is None else f"/proc/{pid}/task/{tid}/stat"
    with open(path) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def thread_counts(pid: int) -> dict[str, tuple[float, int]]:
    """Per thread of ``pid``, summed by name: (CPU s, voluntary context switches, i.e. times
    it went to sleep and was woken). The main thread is ``loop`` (the agents' tick loop)."""
    out: dict[str, tuple[float, int]] = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            cpu_s = cpu_seconds(pid, int(tid))
            with open(f"/proc/{pid}/task/{tid}/status") as f:
                wakes = next(int(line.split()[1]) for line in f
                             if line.startswith("voluntary_ctxt_switches"))
            with open(f"/proc/{pid}/task/{tid}/comm") as f:
                name = "loop" if int(tid) == pid else f.read().strip()
        except (OSError, StopIteration):
            continue  # a thread that ended meanwhile
        cpu, n = out.get(name, (0.0, 0))
        out[name] = (cpu + cpu_s, n + wakes)
    return out


def thread_split(before: dict[int, dict], after: dict[int, dict], tile_ticks: float,
                 ) -> dict[str, tuple[float, float]]:
    """µs of CPU and wake-ups per tile-tick of each thread name over all tile processes,
    threads that used no CPU left out."""
    sums: dict[str, list[float]] = {}
    for pid, now in after.items():
        for name, (cpu, wakes) in now.items():
            cpu0, wakes0 = before.get(pid, {}).get(name, (0.0, 0))
            acc = sums.setdefault(name, [0.0, 0.0])
            acc[0] += cpu - cpu0
            acc[1] += wakes - wakes0
    n = max(1.0, tile_ticks)
    return {name: (1e6 * cpu / n, wakes / n) for name, (cpu, wakes) in
            sorted(sums.items(), key=lambda kv: -kv[1][0]) if cpu > 0}


def machine_cpu() -> tuple[float, float]:
    """(busy, total) jiffies of the whole machine from /proc/stat."""
    with open("/proc/stat") as f:
        vals = [int(x) for x in f.readline().split()[1:]]
    idle = vals[3] + vals[4]
    return sum(vals) - idle, sum(vals)
