"""Start and stop a simulated array: one coordinator and N ``tilenode`` OS processes.

With ``world`` set, also the physics world (``sim world``, started before the tiles, which
then run ``--backend world``) and the object steering controller (``sim steer``).

Processes are started with ``subprocess`` (never fork: a forked child of a
process with a Zenoh session hangs). Stopping sends SIGTERM (tiles ramp to
rest and exit 0), then SIGKILL after a timeout.
"""

from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from tilenode.core.arrayspec import grid_tiles, parse_grid
from tilenode.runtime.zconfig import DEFAULT_ENDPOINT

#: its own generator: tests seed the global one, and processes must not draw the same ports
_rng = random.Random()


def free_port() -> int:
    """A free TCP port on 127.0.0.1 (for tests and ``sim spawn``) to listen on.

    Chosen below the kernel's ephemeral range where there is room: a port the kernel hands
    out for ``bind(0)`` is one it also gives the local end of outgoing connections, so a
    session connecting elsewhere could take it before it is listened on (seen once in a
    test: "Address already in use").
    """
    low = _ephemeral_low()
    if low > 11000:
        for _ in range(200):
            port = _rng.randrange(10000, low)
            with socket.socket() as s:
                try:
                    s.bind(("127.0.0.1", port))
                except OSError:
                    continue
                return port
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: The port of the endpoint every command connects to by default (7447).
DEFAULT_PORT = int(DEFAULT_ENDPOINT.rsplit(":", 1)[1])


def default_port() -> int:
    """:data:`DEFAULT_PORT` when nothing listens on it, so that ``coordinator``, ``sim view``
    and the other tools reach a spawned array without ``--connect``; else a free port."""
    with socket.socket() as s:
        # as a listener binds: connections of a run that just ended (TIME_WAIT) do not
        # keep the port, a listening socket does
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", DEFAULT_PORT))
        except OSError:
            return free_port()
    return DEFAULT_PORT


def _ephemeral_low() -> int:
    """Lowest port of the kernel's ephemeral range (Linux), or 0 if unknown."""
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return 0


@dataclass(frozen=True)
class SpawnConfig:
    """What to spawn. Lengths mm, rate Hz."""

    grid: str = "2x5"
    pattern: str = "A"
    spacing: float = 240.0
    material: float = 100.0
    rate: float = 100.0
    port: int = 0  # 0: pick a free port
    prefix: str = "dms"
    arm: bool = True
    tile_args: tuple[str, ...] = ()
    coordinator_args: tuple[str, ...] = ()
    log_dir: str | None = None
    router: bool = False  # a separate router process; the coordinator becomes its client
    agents_per_process: int = 1  # > 1: ``tilenode group`` processes of that many agents
    #: Hz of tile states (0: every tick, as tests that look at each tick need); None:
    #: the ``tilenode`` default
    state_rate: float | None = None
    env: dict[str, str] = field(default_factory=dict)
    tolerance: float = 0.0  # allowed α excess over L (mm), for coordinator and tiles alike
    #: objects of a physics world ("cylinder@0,0", ...); None: no world (sim backends)
    world: tuple[str, ...] | None = None
    world_args: tuple[str, ...] = ()
    steer: bool = True  # with a world: run ``sim steer`` for its objects
    steer_args: tuple[str, ...] = ()


class ArrayProcesses:
    """The running processes of one simulated array (a context manager)."""

    def __init__(self, config: SpawnConfig) -> None:
        self.config = config
        self.port = config.port or free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.tiles = grid_tiles(*parse_grid(config.grid))
        self.coordinator: subprocess.Popen[bytes] | None = None
        self.router: subprocess.Popen[bytes] | None = None
        self.agents: dict[int, subprocess.Popen[bytes]] = {}
        self.world: subprocess.Popen[bytes] | None = None
        self.steer: subprocess.Popen[bytes] | None = None
        if config.world is not None and config.agents_per_process > 1:
            raise ValueError("a world needs one process per tile (agents_per_process = 1)")
        self._logdir = Path(config.log_dir or tempfile.mkdtemp(prefix="dms-spawn-"))

    def __enter__(self) -> ArrayProcesses:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def popen(self, name: str, args: list[str]) -> subprocess.Popen[bytes]:
        log = open(self._logdir / f"{name}.log", "wb")  # noqa: SIM115 - owned by the child
        env = {**os.environ, **self.config.env, "PYTHONUNBUFFERED": "1"}
        try:
            return subprocess.Popen([sys.executable, *args], stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, env=env)
        finally:
            log.close()

    def geometry_args(self) -> list[str]:
        c = self.config
        tol = ["--tolerance", str(c.tolerance)] if c.tolerance else []
        return ["--spacing", str(c.spacing), "--material", str(c.material), "--grid", c.grid,
                "--prefix", c.prefix, *tol]

    def start_world(self) -> None:
        """The physics world, a client of the coordinator's router."""
        c = self.config
        objects = [a for o in (c.world or ()) for a in ("--object", o)]
        self.world = self.popen("world", [
            "-m", "sim", "world", "--connect", self.endpoint, "--grid", c.grid,
            "--spacing", str(c.spacing), "--material", str(c.material), "--prefix", c.prefix,
            *objects, *c.world_args])

    def start_steer(self) -> None:
        """The steering controller for the world's objects."""
        c = self.config
        self.steer = self.popen("steer", [
            "-m", "sim", "steer", "--connect", self.endpoint, "--grid", c.grid,
            "--spacing", str(c.spacing), "--material", str(c.material), "--prefix", c.prefix,
            *c.steer_args])

    def start_router(self) -> None:
        self.router = self.popen("router", ["-m", "sim", "router", "--listen", self.endpoint])
        self._wait_listening(10.0, self.router, "router")

    def start_coordinator(self) -> None:
        c = self.config
        where = ["--mode", "client", "--connect", self.endpoint] if c.router else \
            ["--listen", self.endpoint]
        self.coordinator = self.popen("coordinator", [
            "-m", "coordinator", *where, "--pattern", c.pattern,
            *self.geometry_args(), *c.coordinator_args])
        if not c.router:
            self._wait_listening(10.0, self.coordinator, "coordinator")

    def tile_flags(self) -> list[str]:
        """Flags every tile process gets after the geometry: arming, state rate, extras."""
        c = self.config
        return [*(["--arm"] if c.arm else []),
                *(["--state-rate", str(c.state_rate)] if c.state_rate is not None else []),
                *c.tile_args]

    def start_tile(self, tile_id: int) -> subprocess.Popen[bytes]:
        c = self.config
        i, j = self.tiles[tile_id]
        backend = "world" if c.world is not None else "sim"
        args = ["-m", "tilenode", "--id", str(tile_id), "--index", f"{i},{j}", "--backend", backend,
                "--connect", self.endpoint, "--rate", str(c.rate), *self.geometry_args(),
                *self.tile_flags()]
        proc = self.popen(f"tile{tile_id}", args)
        self.agents[tile_id] = proc
        return proc

    def start(self) -> None:
        if self.config.router:
            self.start_router()
        self.start_coordinator()
        if self.config.world is not None:
            self.start_world()
            if self.config.steer:
                self.start_steer()
            self._wait_world(60.0)
        n = self.config.agents_per_process
        if n <= 1:
            for tid in self.tiles:
                self.start_tile(tid)
            return
        ids = sorted(self.tiles)
        for k in range(0, len(ids), n):
            chunk = ids[k:k + n]
            c = self.config
            proc = self.popen(f"group{k // n}", [
                "-m", "tilenode", "group", "--tiles", f"{chunk[0]}-{chunk[-1]}",
                "--connect", self.endpoint, "--rate", str(c.rate), *self.geometry_args(),
                *self.tile_flags()])
            for tid in chunk:
                self.agents[tid] = proc

    def _wait_world(self, timeout: float) -> None:
        """Until the world steps (its first status line), so that the tiles start beside a
        world that already keeps up rather than one still loading and compiling."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.world is not None and self.world.poll() is not None:
                raise RuntimeError("world exited: " + self.log("world")[-2000:])
            if "rtf=" in self.log("world"):
                return
            time.sleep(0.1)
        raise TimeoutError(f"the world did not start stepping within {timeout} s")

    def _wait_listening(self, timeout: float, proc: subprocess.Popen[bytes] | None,
                        name: str) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if proc is not None and proc.poll() is not None:
                raise RuntimeError(f"{name} exited: " + self.log(name)[-2000:])
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.2):
                    return
            except OSError:
                time.sleep(0.05)
        raise TimeoutError(f"coordinator not listening on {self.endpoint} after {timeout} s")

    def log(self, name: str) -> str:
        try:
            return (self._logdir / f"{name}.log").read_text(errors="replace")
        except OSError:
            return ""

    def alive(self) -> dict[int, bool]:
        return {tid: p.poll() is None for tid, p in self.agents.items()}

    def stop_tile(self, tile_id: int, sig: int = signal.SIGTERM,
                  timeout: float = 8.0) -> int | None:
        proc = self.agents.get(tile_id)
        if proc is None:
            return None
        if proc.poll() is None:
            proc.send_signal(sig)
        return _wait(proc, timeout)

    def stop(self, timeout: float = 8.0) -> dict[str, int | None]:
        """SIGTERM every tile, then the coordinator; SIGKILL what does not exit."""
        codes: dict[str, int | None] = {}
        procs = {id(p): p for p in self.agents.values()}  # a group process hosts many tiles
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        end = time.monotonic() + timeout
        for tid, p in self.agents.items():
            codes[f"tile{tid}"] = _wait(p, max(0.1, end - time.monotonic()))
        for name, proc in (("steer", self.steer), ("world", self.world),
                           ("coordinator", self.coordinator), ("router", self.router)):
            if proc is not None:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
                codes[name] = _wait(proc, 5.0)
        return codes


def _wait(proc: subprocess.Popen[bytes], timeout: float) -> int | None:
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)
        return None
