"""Cost of one ``MotorModel.step`` call (3 legs), substep loop against the linear path.

    python bench/bench_motor.py [--ticks 500] [--rounds 7] [--dts 0.01,0.02]

Scenarios, each at every tick length dt (s), with a new setpoint every tick as the tile
node sends them:

* tracking: each leg follows 0.6 + 0.1 sin(2 pi f t) rad with f = 0.5, 0.75, 1 Hz (like
  patterns A/B);
* step: every 0.5 s the three legs jump between 0.3 and 0.9 rad (speed-saturated moves).

The old path is the plain substep loop (``MotorModel.linear_path = False``). Old and new
alternate round by round on the same precomputed setpoints (each round times ``--ticks``
calls of ``step`` alone, CPU time by ``thread_time_ns`` around each call); printed: median
µs per call over the rounds, the ratio, the share of leg steps that jumped, the largest
difference of the final state (rad, rad/s), and the settings.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time

import numpy as np

from tilenode.hardware.motor import MotorConfig, MotorModel


def setpoints(scenario: str, dt: float, ticks: int) -> list[list[float]]:
    """Leg setpoints (rad) for ``ticks`` ticks of ``dt`` s."""
    out = []
    for i in range(1, ticks + 1):
        t = i * dt
        if scenario == "tracking":
            out.append([0.6 + 0.1 * math.sin(2 * math.pi * f * t) for f in (0.5, 0.75, 1.0)])
        else:
            up = int(t / 0.5) % 2 == 1
            out.append([0.9, 0.3, 0.9] if up else [0.3, 0.9, 0.3])
    return out


def run(m: MotorModel, targets: list[list[float]], dt: float) -> float:
    """µs per ``step`` call over ``targets`` (one call per setpoint)."""
    clock, total = time.thread_time_ns, 0
    for tg in targets:
        m.set_target(tg)
        t0 = clock()
        m.step(dt)
        total += clock() - t0
    return total / len(targets) / 1000.0


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=500, help="step calls per round")
    ap.add_argument("--rounds", type=int, default=7, help="old/new rounds, interleaved")
    ap.add_argument("--dts", default="0.01,0.02", help="tick lengths (s), comma separated")
    args = ap.parse_args(argv)
    cfg = MotorConfig()
    print(f"host: {platform.machine()}, {os.cpu_count()} CPUs, Python "
          f"{platform.python_version()}; load {os.getloadavg()[0]:.2f}")
    print(f"motor: {cfg}")
    print(f"{args.rounds} interleaved rounds x {args.ticks} calls, median per call")
    print(f"{'scenario':<9} {'dt ms':>6} {'loop µs':>8} {'linear µs':>9} {'ratio':>6} "
          f"{'jumped':>7} {'max diff':>9}")
    for dt in (float(x) for x in args.dts.split(",")):
        for scenario in ("tracking", "step"):
            targets = setpoints(scenario, dt, args.ticks * args.rounds)
            old, new = MotorModel([0.6] * 3, cfg), MotorModel([0.6] * 3, cfg)
            old.linear_path = False
            t_old, t_new = [], []
            for r in range(args.rounds):
                chunk = targets[r * args.ticks:(r + 1) * args.ticks]
                pair = [(old, t_old), (new, t_new)]
                for m, times in pair if r % 2 == 0 else pair[::-1]:
                    times.append(run(m, chunk, dt))
            calls = len(targets) * 3
            diff = max(np.max(np.abs(old.theta - new.theta)),
                       np.max(np.abs(old.speed - new.speed)))
            a, b = statistics.median(t_old), statistics.median(t_new)
            print(f"{scenario:<9} {dt * 1e3:>6.1f} {a:>8.1f} {b:>9.1f} {a / b:>6.1f} "
                  f"{new.linear_jumps / calls:>7.0%} {diff:>9.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
