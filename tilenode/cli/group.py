"""``tilenode group``: several tile agents in one process, sharing one Zenoh session.

Each agent is still its own asyncio task with its own state, links, liveliness
tokens and α checks, on the same keys as a separate process. Links between two
agents of the group go in memory, with the same semantics as over Zenoh
(:mod:`tilenode.runtime.group`); observers on Zenoh still get them while they
subscribe. For simulated arrays larger than a machine can run as separate processes
(each costs ~50 MB and a few % of a core for Zenoh and asyncio alone). Real tiles keep
one process each.

    tilenode group --grid 10x10 --tiles 1-25 --connect tcp/127.0.0.1:7447 --arm
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from typing import TYPE_CHECKING

from tilenode.cli.agent import add_agent_options
from tilenode.cli.common import (
    CliError,
    add_array_args,
    array_from_args,
    quiet_gc,
    run_async,
    run_cli,
    setup_logging,
)
from tilenode.runtime.zconfig import add_zenoh_args, options_from_args

if TYPE_CHECKING:
    from tilenode.core.arrayspec import ArraySpec
    from tilenode.runtime.agent import AgentConfig


def parse_ids(text: str) -> list[int]:
    """``"1-5,9"`` → [1, 2, 3, 4, 5, 9]."""
    out: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            out.extend(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise CliError(f"--tiles={text!r} is not a list of ids such as 1-25,30") from None
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tilenode group", description=__doc__.splitlines()[0])
    p.add_argument("--tiles", required=True, help="tile ids of the --grid to run, e.g. 1-25")
    add_agent_options(p)
    p.add_argument("--test-die", action="append", default=[], metavar="ID:AFTER",
                   help="fault injection (tests only): tile ID stops AFTER s after its first "
                        "active tick, as if killed (no ramp; its tokens vanish); the rest "
                        "of the group carries on (ignored by a group without tile ID)")
    add_array_args(p)
    add_zenoh_args(p)
    p.set_defaults(func=_run)
    return p


def _deaths(specs: list[str], ids: list[int], array_ids: set[int]) -> dict[int, float]:
    """``["3:2.5"]`` → {3: 2.5} (tile id → s after its first active tick) for the tiles of
    this group (every group of a spawned array gets the same flags)."""
    out: dict[int, float] = {}
    for spec in specs:
        tid, _, at = spec.partition(":")
        try:
            t, when = int(tid), float(at)
        except ValueError:
            raise CliError(f"--test-die={spec!r}: use ID:AFTER (a tile id, s)") \
                from None
        if t not in array_ids or not 0 <= when <= 86400:
            raise CliError(f"--test-die={spec!r}: the tile must be in the array and "
                           "0 <= AFTER <= 86400 s")
        if t in ids:
            out[t] = when
    return out


def agent_configs(args: argparse.Namespace, array: ArraySpec) -> list[AgentConfig]:
    """The configurations of the group's agents (``--tiles`` of ``array``): a tile with a
    link to another process on its border phase, the rest in clusters between
    (:func:`~tilenode.node.config.group_phases`), unless ``--tick-phase`` is given; with
    ``--links-over-zenoh`` spread by id."""
    import dataclasses

    from tilenode.cli.agent import make_config
    from tilenode.node.config import group_phases

    ids = parse_ids(args.tiles)
    unknown = [i for i in ids if i not in array.tiles]
    if unknown:
        raise CliError(f"--tiles: ids {unknown} are not in the array (1..{max(array.tiles)})")
    deaths = _deaths(args.test_die, ids, set(array.tiles))
    phases = group_phases(array, ids) if args.tick_phase is None and \
        not args.links_over_zenoh else {}
    configs = []
    for i in ids:
        c = make_config(args, i, array.tiles[i], array, alone=False)
        if i in phases:
            c = dataclasses.replace(c, tick_phase=phases[i])
        if i in deaths:
            c = dataclasses.replace(c, faults=dataclasses.replace(c.faults, die_at=deaths[i]))
        configs.append(c)
    return configs


def _run(args: argparse.Namespace) -> int:
    import time

    from tilenode.analysis import kinematics
    from tilenode.hardware.backends.sim import SimBackend
    from tilenode.runtime.agent import Agent
    from tilenode.runtime.hostlinks import allowed
    from tilenode.runtime.loop import run_agents

    setup_logging(args.log_level)
    array = array_from_args(args)
    if not array.tiles:
        raise CliError("tilenode group needs --grid (or an --array file listing tiles)")
    opts = options_from_args(args)
    configs = agent_configs(args, array)
    theta0, _ = kinematics.inverse(list(configs[0].control.rest))
    agents = [Agent(c, SimBackend(theta0=theta0, clock=time.monotonic)) for c in configs]

    async def main(stop: asyncio.Event) -> int:
        return await run_agents(agents, opts, stop, local_links=not args.links_over_zenoh,
                                host_links=allowed(opts, args.links_over_zenoh))

    quiet_gc()
    return run_async(main)


def main(argv: list[str] | None = None) -> int:
    return run_cli(build_parser(), sys.argv[1:] if argv is None else argv)
