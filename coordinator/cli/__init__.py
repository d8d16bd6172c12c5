"""``coordinator``: run the coordinator, or a subcommand (set, get, arm, disarm, status,
provision, goal)."""

from __future__ import annotations

import importlib
import os
import sys

#: Subcommands dispatched by their first argument; anything else runs the coordinator.
SUBCOMMANDS = {
    "set": "coordinator.cli.client",
    "get": "coordinator.cli.client",
    "arm": "coordinator.cli.client",
    "disarm": "coordinator.cli.client",
    "status": "coordinator.cli.status",
    "provision": "coordinator.cli.provision",
    "goal": "coordinator.cli.goal",
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    # numpy's BLAS would spread a validation over every core, and the tiles on this host
    # need them; one thread unless the user says otherwise (read when numpy is imported)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if argv and argv[0] in SUBCOMMANDS:
        return int(importlib.import_module(SUBCOMMANDS[argv[0]]).main(argv))
    return int(importlib.import_module("coordinator.cli.run").main(argv))


if __name__ == "__main__":
    sys.exit(main())
