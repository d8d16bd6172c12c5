"""``sim``: spawn simulated arrays, analyse workspaces and patterns, simulate objects.

Each subcommand lives in its own module exposing ``register(subparsers)``;
the module sets ``func`` (``(args) -> int``) on its parser. Modules are
imported when the CLI starts; heavy libraries are imported inside ``func``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from tilenode.cli.common import run_cli

#: Subcommand modules, in help order.
SUBCOMMANDS = [
    "sim.cli.runtime",
    "sim.cli.analysis",
    "sim.cli.objects",
    "sim.cli.world",
    "sim.cli.steer",
    "sim.cli.track",
    "sim.cli.recording",
    "sim.cli.view",
    "sim.cli.topics",
    "sim.cli.foxglove",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:
                raise
            continue  # a subcommand module not present in this build
        module.register(sub)
    for sp in sub.choices.values():  # errors name the subcommand: "sim plot: error: ..."
        sp.set_defaults(prog=sp.prog)
    return parser


def main(argv: list[str] | None = None) -> int:
    return run_cli(build_parser(), sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    sys.exit(main())
