"""``tilenode --id N --index I,J --backend sim|serial|world ...``: run one tile agent."""

from __future__ import annotations

import argparse
import asyncio
import sys
from typing import TYPE_CHECKING, Any

from tilenode.cli.common import (
    CliError,
    add_array_args,
    add_log_level,
    array_from_args,
    quiet_gc,
    run_async,
    run_cli,
    setup_logging,
)
from tilenode.hardware.backends.serial_util import add_serial_arguments
from tilenode.runtime.zconfig import add_zenoh_args, options_from_args

if TYPE_CHECKING:  # imported where used: a tile's start-up loads only what it runs
    from tilenode.core.arrayspec import ArraySpec
    from tilenode.hardware.backends.base import Backend
    from tilenode.runtime.agent import AgentConfig, FaultInjection

#: Hz of state messages unless --state-rate says otherwise
DEFAULT_STATE_RATE = 20.0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tilenode", description="Run one tile agent.")
    p.add_argument("--id", type=int, required=True, help="tile id (unique in the array)")
    p.add_argument("--index", required=True, help="grid index I,J (i east, j north)")
    p.add_argument("--backend", default="sim", choices=("sim", "serial", "world"),
                   help="sim: a kinematic motor model; serial: a tile board; world: a plate "
                        "in a running `sim world` (same endpoints and prefix)")
    add_agent_options(p)
    add_serial_arguments(p)
    add_array_args(p)
    add_zenoh_args(p)
    p.set_defaults(func=_run)
    return p


def add_agent_options(p: argparse.ArgumentParser) -> None:
    """Control, timeout and test options shared by ``tilenode`` and ``tilenode group``."""
    p.add_argument("--rate", type=float, default=100.0, help="control tick rate in Hz")
    p.add_argument("--arm", action="store_true", help="arm by itself once ready")
    p.add_argument("--neighbour-timeout", type=float, default=0.12,
                   help="s without a heartbeat before a neighbour is declared lost")
    p.add_argument("--overrun-limit", type=int, default=5,
                   help="consecutive control-loop overruns (a skipped deadline, or a tick a "
                        "whole period late) that put the tile in hold")
    p.add_argument("--tick-phase", type=float, default=None, metavar="F",
                   help="ticks at array time (n + F)/rate, F in [0, 1) (default for one "
                        "tile a process: 0 or 0.5 by the checkerboard colour of its index, "
                        "so its four neighbours tick together and their link messages "
                        "travel together; in a group: spread by tile id)")
    p.add_argument("--state-rate", type=float, default=DEFAULT_STATE_RATE, metavar="HZ",
                   help="state messages per second (default %(default)g: enough to watch; "
                        "0 or the tick rate: every tick); link messages go every tick, and a "
                        "state goes at once on a change of mode, reason, version or error")
    p.add_argument("--links-over-zenoh", action="store_true",
                   help="send every link message through Zenoh, also to tiles in this "
                        "process or on this host (default: in memory within a process, as "
                        "datagrams between the ports on one host; always through Zenoh with "
                        "a --zenoh-config file)")
    p.add_argument("--clock-timeout", type=float, default=0.3,
                   help="s without a clock message before the coordinator is declared lost")
    add_log_level(p, "WARNING")
    t = p.add_argument_group("fault injection (tests only)")
    t.add_argument("--test-stall", default=None, metavar="AT:SECONDS[:COUNT[:EVERY]]",
                   help="block the control loop for SECONDS, COUNT times, from AT s")
    t.add_argument("--test-clock-offset", type=float, default=0.0, metavar="S",
                   help="add S seconds to this agent's monotonic clock")
    t.add_argument("--test-clock-drift", type=float, default=0.0, metavar="PPM",
                   help="make this agent's clock run fast by PPM parts per million")


def make_config(args: argparse.Namespace, tile_id: int | None = None,
                index: tuple[int, int] | None = None, array: ArraySpec | None = None, *,
                alone: bool = True) -> AgentConfig:
    """AgentConfig from ``add_agent_options`` flags (id/index/array from args unless given).

    Without ``--tick-phase`` a tile ``alone`` in its process ticks on the checkerboard
    phase of its index (:func:`~tilenode.node.config.checkerboard_phase`); the tiles of a
    group keep the spread by id here (`tilenode group` then places them in clusters,
    :func:`~tilenode.node.config.group_phases`)."""
    from tilenode.core.arrayspec import parse_index
    from tilenode.node.clocksync import ClockConfig
    from tilenode.node.control import ControlConfig
    from tilenode.runtime.agent import AgentConfig

    tile_id = args.id if tile_id is None else tile_id
    if not 1.0 <= args.rate <= 1000.0:
        raise CliError(f"--rate={args.rate} is not allowed: 1 <= rate <= 1000 Hz")
    if not 0 <= tile_id < 2**31:
        raise CliError(f"--id={tile_id} is not allowed: 0 <= id < 2^31")
    if not 1 <= args.overrun_limit <= 10_000:
        raise CliError(f"--overrun-limit={args.overrun_limit} is not allowed: 1..10000")
    if args.tick_phase is not None and not 0.0 <= args.tick_phase < 1.0:
        raise CliError(f"--tick-phase={args.tick_phase} is not allowed: 0 <= F < 1")
    if not 0.0 <= args.state_rate <= 1000.0:
        raise CliError(f"--state-rate={args.state_rate} is not allowed: 0 <= rate <= 1000 Hz "
                       "(0: every tick)")
    for name in ("neighbour_timeout", "clock_timeout"):
        v = getattr(args, name)
        if not 0.01 <= v <= 60:
            raise CliError(f"--{name.replace('_', '-')}={v} is not allowed: 0.01..60 s")
    array = array_from_args(args) if array is None else array
    index = parse_index(args.index) if index is None else index
    phase = args.tick_phase
    if phase is None and alone:
        from tilenode.node.config import checkerboard_phase

        phase = checkerboard_phase(index)
    return AgentConfig(
        faults=_faults(args), tile_id=tile_id,
        index=index, array=array,
        zenoh=options_from_args(args),
        # the tolerance the coordinator validated with: a tile that allowed less would
        # refuse, at run time, patterns the coordinator accepted
        control=ControlConfig(rate_hz=args.rate, tolerance=array.tolerance),
        clock=ClockConfig(timeout=args.clock_timeout), auto_arm=args.arm,
        neighbour_timeout=args.neighbour_timeout, overrun_limit=args.overrun_limit,
        tick_phase=phase, state_rate=args.state_rate,
    )


def _faults(args: argparse.Namespace) -> FaultInjection:
    from tilenode.runtime.agent import FaultInjection

    stall: dict[str, Any] = {}
    if args.test_stall:
        try:
            parts = [float(x) for x in args.test_stall.split(":")]
        except ValueError:
            raise CliError(f"--test-stall={args.test_stall!r}: use AT:SECONDS[:COUNT[:EVERY]]") \
                from None
        if not 1 < len(parts) <= 4 or not all(0 <= x <= 3600 for x in parts):
            raise CliError(f"--test-stall={args.test_stall!r}: AT:SECONDS[:COUNT[:EVERY]]")
        keys = ("stall_at", "stall", "stall_count", "stall_every")
        stall = dict(zip(keys, parts, strict=False))
        stall["stall_count"] = int(stall.get("stall_count", 1))
    if abs(args.test_clock_offset) > 1e6 or abs(args.test_clock_drift) > 1e5:
        raise CliError("--test-clock-offset must be within ±1e6 s, --test-clock-drift ±1e5 ppm")
    return FaultInjection(clock_offset=args.test_clock_offset,
                          clock_drift=args.test_clock_drift, **stall)


def make_backend(args: argparse.Namespace, config: AgentConfig) -> Backend:
    import time

    from tilenode.analysis import kinematics
    from tilenode.hardware import backends

    if args.backend == "sim":
        theta0, _ = kinematics.inverse(list(config.control.rest), config.geometry)
        return backends.create("sim", geometry=config.geometry, theta0=theta0,
                               clock=time.monotonic)
    if args.backend == "world":
        return backends.create("world", geometry=config.geometry, tile_id=config.tile_id,
                               zenoh=config.zenoh)
    from tilenode.hardware.backends.serial_util import serial_options

    return backends.create("serial", geometry=config.geometry, tile_id=args.id,
                           **serial_options(args))


def _run(args: argparse.Namespace) -> int:
    setup_logging(args.log_level)
    config = make_config(args)
    backend = make_backend(args, config)

    async def main(stop: asyncio.Event) -> int:
        from tilenode.runtime.agent import Agent
        from tilenode.runtime.hostlinks import allowed
        from tilenode.runtime.loop import run_agents

        return await run_agents([Agent(config, backend)], config.zenoh, stop,
                                host_links=allowed(config.zenoh, args.links_over_zenoh))

    quiet_gc()
    return run_async(main)


def main(argv: list[str] | None = None) -> int:
    return run_cli(build_parser(), sys.argv[1:] if argv is None else argv)
