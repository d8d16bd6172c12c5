"""What a Zenoh put costs the putting process, alone and in a burst.

A router runs in a child process with one subscriber on the keys; this process opens a
client session, declares ten publishers (DROP, not express, 109-byte payloads as a link
message) and puts on them in three ways:

* ``burst``: ten puts back to back, then a 20 ms sleep (a group's border tiles);
* ``alone after a sleep``: one put every 2 ms, the thread sleeping in between;
* ``alone, thread busy``: one put every 2 ms, the thread computing in between (a group
  process ticking other tiles).

Prints, per put, the putting thread's CPU (``thread_time``) and the whole process's CPU
(its Zenoh threads included; the busy-wait's own CPU subtracted).

Usage: python bench/bench_zenoh_put.py [--puts 3000]
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import time

ROUTER = """
import json, sys, time, zenoh
port = int(sys.argv[1])
conf = lambda d: zenoh.Config.from_json5(json.dumps(d))
off = {"multicast": {"enabled": False}}
r = zenoh.open(conf({"mode": "router", "listen": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
                     "scouting": off}))
s = zenoh.open(conf({"mode": "client", "connect": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
                     "scouting": off}))
sub = s.declare_subscriber("bench/link/**", zenoh.handlers.RingChannel(16))
sys.stdout.write("ready\\n")
sys.stdout.flush()
sys.stdin.read()
s.close()
r.close()
"""


def _busy(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def main() -> None:
    import zenoh

    ap = argparse.ArgumentParser()
    ap.add_argument("--puts", type=int, default=3000)
    args = ap.parse_args()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    router = subprocess.Popen([sys.executable, "-c", ROUTER, str(port)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert router.stdout is not None and router.stdout.readline().strip() == "ready"
        session = zenoh.open(zenoh.Config.from_json5(json.dumps({
            "mode": "client", "connect": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
            "scouting": {"multicast": {"enabled": False}}})))
        try:
            time.sleep(0.5)
            pubs = [session.declare_publisher(f"bench/link/{i}/0/N",
                                              congestion_control=zenoh.CongestionControl.DROP)
                    for i in range(10)]
            payload = b"x" * 109
            print(f"settings: {args.puts} puts of {len(payload)} B on 10 publishers, client "
                  "to a router in another process, loopback")
            for way in ("burst", "alone after a sleep", "alone, thread busy"):
                n = args.puts - args.puts % 10
                thread_ns = 0
                busy = 0.0
                p0 = time.process_time()
                for _ in range(n // 10):
                    for pub in pubs:
                        t0 = time.thread_time_ns()
                        pub.put(payload)
                        thread_ns += time.thread_time_ns() - t0
                        if way == "alone after a sleep":
                            time.sleep(0.002)
                        elif way == "alone, thread busy":
                            b0 = time.thread_time()
                            _busy(0.002)
                            busy += time.thread_time() - b0
                    if way == "burst":
                        time.sleep(0.02)
                proc = time.process_time() - p0 - busy
                print(f"{way:>22}: {thread_ns / n / 1e3:6.1f} µs of the putting thread, "
                      f"{proc / n * 1e6:6.1f} µs of the process per put")
        finally:
            session.close()
    finally:
        if router.stdin is not None:
            router.stdin.close()
        try:
            router.wait(10)
        except subprocess.TimeoutExpired:
            router.kill()


if __name__ == "__main__":
    main()
