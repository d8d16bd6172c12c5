"""``tilenode --id N --index I,J --backend sim|serial ...``: run one tile agent."""

from __future__ import annotations

import argparse
import sys

from tilenode.cli_util import (
    CliError,
    add_array_args,
    array_from_args,
    run_async,
    run_cli,
    setup_logging,
)
from tilenode.zconfig import add_zenoh_args, options_from_args


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tilenode", description="Run one tile agent.")
    p.add_argument("--id", type=int, required=True, help="tile id (unique in the array)")
    p.add_argument("--index", required=True, help="grid index I,J (i east, j north)")
    p.add_argument("--backend", default="sim", choices=("sim", "serial"))
    p.add_argument("--port", default="auto", help="serial port path, or auto")
    p.add_argument("--serial-number", default=None, help="USB serial number (with --port auto)")
    p.add_argument("--vid-pid", default=None, help="USB VID:PID (with --port auto)")
    p.add_argument("--rate", type=float, default=100.0, help="control tick rate in Hz")
    p.add_argument("--arm", action="store_true", help="arm by itself once ready")
    p.add_argument("--neighbour-timeout", type=float, default=0.12,
                   help="s without a heartbeat before a neighbour is declared lost")
    p.add_argument("--clock-timeout", type=float, default=0.3,
                   help="s without a clock message before the coordinator is declared lost")
    p.add_argument("--log-level", default="WARNING")
    add_array_args(p)
    add_zenoh_args(p)
    p.set_defaults(func=_run)
    return p


def make_config(args: argparse.Namespace):  # -> AgentConfig
    from tilenode.agent import AgentConfig
    from tilenode.arrayspec import parse_index
    from tilenode.clocksync import ClockConfig
    from tilenode.control import ControlConfig

    if not 1.0 <= args.rate <= 1000.0:
        raise CliError(f"--rate={args.rate} is not allowed: 1 <= rate <= 1000 Hz")
    if not 0 <= args.id < 2**31:
        raise CliError(f"--id={args.id} is not allowed: 0 <= id < 2^31")
    for name in ("neighbour_timeout", "clock_timeout"):
        v = getattr(args, name)
        if not 0.01 <= v <= 60:
            raise CliError(f"--{name.replace('_', '-')}={v} is not allowed: 0.01..60 s")
    return AgentConfig(
        tile_id=args.id, index=parse_index(args.index), array=array_from_args(args),
        zenoh=options_from_args(args), control=ControlConfig(rate_hz=args.rate),
        clock=ClockConfig(timeout=args.clock_timeout), auto_arm=args.arm,
        neighbour_timeout=args.neighbour_timeout,
    )


def make_backend(args: argparse.Namespace, config):  # -> Backend
    import time

    from tilenode import backends, kinematics

    if args.backend == "sim":
        theta0, _ = kinematics.inverse(list(config.control.rest), config.geometry)
        return backends.create("sim", geometry=config.geometry, theta0=theta0,
                               clock=time.monotonic)
    return backends.create("serial", geometry=config.geometry, port=args.port,
                           serial_number=args.serial_number, vid_pid=args.vid_pid,
                           tile_id=args.id)


def _run(args: argparse.Namespace) -> int:
    setup_logging(args.log_level)
    config = make_config(args)
    backend = make_backend(args, config)

    async def main(stop):
        from tilenode.agent import Agent

        return await Agent(config, backend).run(stop)

    return run_async(main)


def main(argv: list[str] | None = None) -> int:
    return run_cli(build_parser(), sys.argv[1:] if argv is None else argv)
