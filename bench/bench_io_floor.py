"""The I/O floor of one tile: what an agent's messages alone cost, without any control work.

Two client processes connected to a router process on loopback each, at ``--rate`` Hz,
put ``--puts`` messages of ``--size`` bytes (express, DROP, like a tile's state and link
puts) and read the other's with ``try_recv`` once per tick (like the agent's link ports).
Prints each client's CPU as % of one core, next to a process that only ticks.

    python bench/bench_io_floor.py [--rate 100] [--puts 4] [--size 300] [--seconds 10]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

from sim.spawn import free_port

_CHILD = r"""
import json, sys, time
import zenoh
role, ep, rate, puts, size, seconds, me = sys.argv[1:8]
rate, puts, size, seconds, me = float(rate), int(puts), int(size), float(seconds), int(me)
c = zenoh.Config()
c.insert_json5("scouting/multicast/enabled", "false")
if role == "router":
    c.insert_json5("mode", '"router"')
    c.insert_json5("listen/endpoints", json.dumps([ep]))
    with zenoh.open(c):
        time.sleep(seconds + 5)
    sys.exit(0)
c.insert_json5("mode", '"client"')
c.insert_json5("connect/endpoints", json.dumps([ep]))
with zenoh.open(c) as s:
    drop = zenoh.CongestionControl.DROP
    pubs = [s.declare_publisher(f"floor/{me}/{i}", congestion_control=drop, express=True)
            for i in range(puts)]
    subs = [s.declare_subscriber(f"floor/{1 - me}/{i}", zenoh.handlers.RingChannel(16))
            for i in range(puts)] if role == "client" else []
    payload, got = b"x" * size, 0
    time.sleep(1.0)
    c0, w0 = time.process_time(), time.monotonic()
    nxt = w0
    while nxt < w0 + seconds:
        nxt += 1.0 / rate
        time.sleep(max(0.0, nxt - time.monotonic()))
        for sub in subs:
            while (x := sub.try_recv()) is not None:
                x.payload.to_bytes()
                got += 1
        for p in pubs:
            p.put(payload)
    cpu = (time.process_time() - c0) / (time.monotonic() - w0)
    print(json.dumps({"cpu": 100 * cpu, "received": got}))
"""


def run(rate: float, puts: int, size: int, seconds: float) -> dict:
    """CPU (% of one core) of two message-exchanging clients and of a tick-only process."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    args = [str(rate), str(puts), str(size), str(seconds)]
    router = subprocess.Popen([sys.executable, "-c", _CHILD, "router", ep, *args, "0"])
    try:
        time.sleep(1.0)
        kids = [subprocess.Popen([sys.executable, "-c", _CHILD, role, ep, *args, str(me)],
                                 stdout=subprocess.PIPE, text=True)
                for role, me in (("client", 0), ("client", 1))]
        idle = subprocess.Popen([sys.executable, "-c", _CHILD, "idle", ep, str(rate), "0", "0",
                                 str(seconds), "2"], stdout=subprocess.PIPE, text=True)
        out = [json.loads(k.communicate(timeout=seconds + 60)[0]) for k in kids]
        base = json.loads(idle.communicate(timeout=seconds + 60)[0])
    finally:
        router.terminate()
        router.wait(10)
    return {"clients": out, "tick_only": base}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--puts", type=int, default=4)
    ap.add_argument("--size", type=int, default=300)
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    r = run(a.rate, a.puts, a.size, a.seconds)
    print(f"settings: {a.rate:g} Hz, {a.puts} puts of {a.size} B and {a.puts} receives per "
          f"tick per client, via a router on loopback, {a.seconds:g} s")
    for i, c in enumerate(r["clients"]):
        print(f"client {i}: CPU {c['cpu']:5.2f} % of one core, received {c['received']}")
    print(f"a session that only ticks: CPU {r['tick_only']['cpu']:5.2f} %")


if __name__ == "__main__":
    main()
