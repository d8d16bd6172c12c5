"""Helpers shared by every command line: error reporting and common flags."""

from __future__ import annotations

import argparse
import math
import sys

from tilenode.errors import TileError


class CliError(TileError):
    """A user mistake on the command line; printed as one line, exit status 2."""


def run_cli(parser: argparse.ArgumentParser, argv: list[str]) -> int:
    """Parse ``argv`` and run ``args.func(args)``; user mistakes exit 2 with one line."""
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (TileError, ValueError) as e:
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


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
