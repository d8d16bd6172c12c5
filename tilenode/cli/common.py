"""Helpers shared by every command line: error reporting and common flags."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Awaitable, Callable
from typing import TYPE_CHECKING

from tilenode.errors import TileError

if TYPE_CHECKING:  # imported where used: a command's start-up loads only what it runs
    import asyncio

    from tilenode.core.arrayspec import ArraySpec


class CliError(TileError):
    """A user mistake on the command line; printed as one line, exit status 2."""


def run_cli(parser: argparse.ArgumentParser, argv: list[str]) -> int:
    """Parse ``argv`` and run ``args.func(args)``; user mistakes exit 2 with one line.

    A missing optional dependency is a user mistake too: one line naming the extra that
    installs it (:mod:`tilenode.extras`), never a traceback.
    """
    args, extra = parser.parse_known_args(argv)
    if extra:  # said by the subcommand they were given to, with its usage, not the top level
        _chosen(parser, args).error(f"unrecognized arguments: {' '.join(extra)}")
    prog = getattr(args, "prog", None) or parser.prog  # a subcommand's own name, if it set one
    try:
        return int(args.func(args) or 0)
    except (TileError, ValueError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    except ImportError as e:
        from tilenode.extras import hint

        missing = hint(e)
        if missing is None:
            raise
        print(f"{prog}: error: {missing}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def _chosen(parser: argparse.ArgumentParser, args: argparse.Namespace,
            ) -> argparse.ArgumentParser:
    """The (sub)parser of the command ``args`` chose: ``sim record`` for ``sim record ...``."""
    while True:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or getattr(args, subs[0].dest, None) not in subs[0].choices:
            return parser
        parser = subs[0].choices[getattr(args, subs[0].dest)]


def angle(text: str) -> float:
    """Parse an angle in rad; accepts expressions of ``pi`` such as ``5pi/36`` or ``pi/2``."""
    s = text.strip().replace("π", "pi")
    try:
        return float(s)
    except ValueError:
        pass
    import re

    m = re.fullmatch(r"(-?[\d.]*)\*?pi(?:/([\d.]+))?", s)
    if not m:
        raise argparse.ArgumentTypeError(f"{text!r} is not an angle (rad, e.g. 0.35 or 5pi/36)")
    num = float(m.group(1)) if m.group(1) not in ("", "-") else (-1.0 if m.group(1) == "-" else 1.0)
    den = float(m.group(2)) if m.group(2) else 1.0
    return num * math.pi / den


def add_array_args(parser: argparse.ArgumentParser) -> None:
    """Geometry flags shared by ``tilenode`` and ``coordinator``."""
    g = parser.add_argument_group("array geometry (mm)")
    g.add_argument("--spacing", type=float, default=None, metavar="MM",
                   help="tile spacing D in mm (default 240)")
    g.add_argument("--material", type=float, default=None, metavar="MM",
                   help="material length L in mm (default 100)")
    g.add_argument("--tolerance", type=float, default=None, metavar="MM",
                   help="allowed α excess over L in mm (default 0)")
    g.add_argument("--grid", default=None, metavar="ROWSxCOLS",
                   help="rows x columns of the array, e.g. 2x5")
    g.add_argument("--array", default=None, metavar="FILE.toml", help="per-link geometry file")


def array_from_args(args: argparse.Namespace) -> ArraySpec:
    """Build the frozen ArraySpec from ``add_array_args`` flags."""
    from tilenode.core import arrayspec

    if args.array:
        if args.spacing is not None or args.material is not None:
            raise CliError("--array cannot be combined with --spacing/--material")
        spec = arrayspec.load(args.array)
        if args.grid:
            import dataclasses

            spec = dataclasses.replace(spec, tiles={**arrayspec.grid_tiles(
                *arrayspec.parse_grid(args.grid)), **spec.tiles})
        return spec
    return arrayspec.uniform(
        240.0 if args.spacing is None else args.spacing,
        100.0 if args.material is None else args.material,
        args.grid, 0.0 if args.tolerance is None else args.tolerance)


#: Accepted by every ``--log-level``.
LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL")


def add_log_level(parser: argparse.ArgumentParser, default: str) -> None:
    """``--log-level`` (the same choices in every command that logs)."""
    parser.add_argument("--log-level", default=default, type=str.upper, choices=LOG_LEVELS,
                        help=f"logging level (default {default})")


def setup_logging(level: str = "INFO") -> None:
    import logging

    logging.basicConfig(level=getattr(logging, level.upper(), logging.INFO),
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    # Zenoh callback exceptions are only visible through this logger
    logging.getLogger("zenoh.handlers").setLevel(logging.WARNING)


def run_async(main_coro_factory: Callable[[asyncio.Event], Awaitable[int | None]],
              stop_signals: bool = True) -> int:
    """Run ``main_coro_factory(stop_event)`` with SIGINT/SIGTERM setting the event."""
    import asyncio
    import signal

    async def runner() -> int:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        if stop_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.add_signal_handler(sig, stop.set)
        return int(await main_coro_factory(stop) or 0)

    return asyncio.run(runner())


def quiet_gc() -> None:
    """Make the cyclic garbage collector cheap for a control loop.

    Everything imported and built at start-up (numpy, Zenoh, the kinematics tables) is
    moved out of the collector's view, so a full collection does not walk it in the middle
    of a tick; a tick's own garbage is freed by reference counting.
    """
    import gc

    gc.collect()
    gc.freeze()
