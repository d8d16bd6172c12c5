"""Start and stop a simulated array: one coordinator and N ``tilenode`` OS processes.

Processes are started with ``subprocess`` (never fork: a forked child of a
process with a Zenoh session hangs). Stopping sends SIGTERM (tiles ramp to
rest and exit 0), then SIGKILL after a timeout.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from tilenode.arrayspec import grid_tiles, parse_grid


def free_port() -> int:
    """A free TCP port on 127.0.0.1 (for tests and ``sim spawn``)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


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
    env: dict[str, str] = field(default_factory=dict)


class ArrayProcesses:
    """The running processes of one simulated array (a context manager)."""

    def __init__(self, config: SpawnConfig) -> None:
        self.config = config
        self.port = config.port or free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.tiles = grid_tiles(*parse_grid(config.grid))
        self.coordinator: subprocess.Popen[bytes] | None = None
        self.agents: dict[int, subprocess.Popen[bytes]] = {}
        self._logdir = Path(config.log_dir or tempfile.mkdtemp(prefix="dms-spawn-"))

    def __enter__(self) -> ArrayProcesses:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _popen(self, name: str, args: list[str]) -> subprocess.Popen[bytes]:
        log = open(self._logdir / f"{name}.log", "wb")  # noqa: SIM115 - owned by the child
        env = {**os.environ, **self.config.env, "PYTHONUNBUFFERED": "1"}
        try:
            return subprocess.Popen([sys.executable, *args], stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, env=env)
        finally:
            log.close()

    def geometry_args(self) -> list[str]:
        c = self.config
        return ["--spacing", str(c.spacing), "--material", str(c.material), "--grid", c.grid,
                "--prefix", c.prefix]

    def start_coordinator(self) -> None:
        c = self.config
        self.coordinator = self._popen("coordinator", [
            "-m", "coordinator", "--listen", self.endpoint, "--pattern", c.pattern,
            *self.geometry_args(), *c.coordinator_args])
        self._wait_listening(10.0)

    def start_tile(self, tile_id: int) -> subprocess.Popen[bytes]:
        c = self.config
        i, j = self.tiles[tile_id]
        args = ["-m", "tilenode", "--id", str(tile_id), "--index", f"{i},{j}", "--backend", "sim",
                "--connect", self.endpoint, "--rate", str(c.rate), *self.geometry_args(),
                *(["--arm"] if c.arm else []), *c.tile_args]
        proc = self._popen(f"tile{tile_id}", args)
        self.agents[tile_id] = proc
        return proc

    def start(self) -> None:
        self.start_coordinator()
        for tid in self.tiles:
            self.start_tile(tid)

    def _wait_listening(self, timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.coordinator is not None and self.coordinator.poll() is not None:
                raise RuntimeError("coordinator exited: " + self.log("coordinator")[-2000:])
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
        for p in self.agents.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        end = time.monotonic() + timeout
        for tid, p in self.agents.items():
            codes[f"tile{tid}"] = _wait(p, max(0.1, end - time.monotonic()))
        if self.coordinator is not None:
            if self.coordinator.poll() is None:
                self.coordinator.send_signal(signal.SIGTERM)
            codes["coordinator"] = _wait(self.coordinator, 5.0)
        return codes


def _wait(proc: subprocess.Popen[bytes], timeout: float) -> int | None:
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)
        return None
