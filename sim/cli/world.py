"""``sim world``: run the physics world of a 2D array (MuJoCo), driven by tiles over Zenoh."""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from typing import TYPE_CHECKING

from tilenode.cli.common import add_log_level

if TYPE_CHECKING:  # imported where used
    from sim.world.service import World, WorldConfig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("world", help="a MuJoCo world of the whole array that the tiles' "
                       "world backends drive (objects, poses on dms/object/<name>/pose)")
    add_world_args(p)
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="s to run (default: until Ctrl-C)")
    p.add_argument("--json", action="store_true", help="print the last status as JSON at exit")
    add_log_level(p, "WARNING")
    from tilenode.runtime.zconfig import add_zenoh_args

    add_zenoh_args(p)
    p.set_defaults(func=_run)


def add_layout_args(p: argparse.ArgumentParser, material: str | None = "",
                    grid_help: str = "rows x columns") -> None:
    """``--grid`` (default 3x3), ``--spacing`` and, unless ``material`` is None,
    ``--material`` (its help extended by ``material``): the uniform layout flags of the
    world, the steering and the tracker."""
    p.add_argument("--grid", default="3x3", metavar="ROWSxCOLS",
                   help=grid_help + " (default %(default)s)")
    p.add_argument("--spacing", type=float, default=240.0, metavar="MM",
                   help="tile spacing D in mm (default 240)")
    if material is not None:
        p.add_argument("--material", type=float, default=100.0, metavar="MM",
                       help=f"material length L in mm (default 100{material})")


def add_world_args(p: argparse.ArgumentParser) -> None:
    """The layout and physics flags (shared with ``sim spawn --world``)."""
    add_layout_args(p, "; 0: no material")
    p.add_argument("--object", action="append", default=None, metavar="OBJECT@I,J[:YAW]",
                   help="an object on the centre of tile (I, J), yaw in degrees (repeatable; "
                        "objects: cylinder, rod, disk, cube)")
    p.add_argument("--timestep", type=float, default=0.0025, metavar="S",
                   help="physics timestep in s, a whole fraction of 10 ms (default 0.0025)")
    p.add_argument("--segment", type=float, default=25.0, metavar="MM",
                   help="length of a material link in mm (default 25)")


def world_config(args: argparse.Namespace, prefix: str) -> WorldConfig:
    """Validate the layout flags into a :class:`sim.world.service.WorldConfig`."""
    from sim.world.layout import make_layout
    from sim.world.service import WorldConfig

    layout = make_layout(args.grid, args.spacing, args.material, args.object or [])
    return WorldConfig(layout=layout, timestep=args.timestep, segment=args.segment,
                       prefix=prefix)


def _run(args: argparse.Namespace) -> int:
    from tilenode.cli.common import run_async, setup_logging
    from tilenode.errors import ParamError
    from tilenode.extras import require
    from tilenode.runtime.zconfig import options_from_args

    if args.duration is not None and not 0 < args.duration <= 86400:
        raise ParamError("duration", args.duration, "0 < duration <= 86400 s")
    setup_logging(args.log_level)
    opts = options_from_args(args)
    config = world_config(args, opts.prefix)
    require("mujoco")
    final: list = []

    async def main(stop: asyncio.Event) -> int:
        from sim.world.service import World
        from tilenode.runtime.zenoh_transport import ZenohTransport
        from tilenode.runtime.zsession import close_session, open_session

        world = World(config)
        lay = config.layout
        print(f"world: {lay.rows}x{lay.cols} tiles, D={lay.spacing:g} mm, "
              f"L={lay.material:g} mm, objects: "
              f"{', '.join(f'{p.name}@{p.tile[0]},{p.tile[1]}' for p in lay.objects) or 'none'}"
              f"; timestep {config.timestep:g} s, {world.sim.n_links} links per strip",
              flush=True)
        session = await open_session(opts, stop)
        if session is None:
            return 0
        task = asyncio.create_task(world.run(stop, ZenohTransport(session)))
        try:
            await _report(world, stop, args.duration)
        finally:
            stop.set()
            await task
            await close_session(session)
            if world.last_status is not None:
                final.append(world.last_status)
        return 0

    code = run_async(main)
    if args.json and final:
        print(json.dumps(final[-1].to_dict()))
    return code


async def _report(world: World, stop: asyncio.Event, duration: float | None) -> None:
    import time

    start = time.monotonic()
    tty = sys.stdout.isatty()
    while not stop.is_set():
        try:
            async with asyncio.timeout(2.0):
                await stop.wait()
        except TimeoutError:
            pass
        st = world.last_status
        if st is not None:
            ok = sum(1 for v in st.tiles.values() if v == "ok")
            lead = "\r" if tty else ""
            print(f"{lead}t={st.t:8.2f} s  rtf={st.rtf:4.2f}  "
                  f"capacity={st.capacity:4.1f}x  cpu={100 * st.cpu:3.0f} %  "
                  f"behind={1e3 * st.behind:5.1f} ms  skipped={st.skipped:.2f} s  "
                  f"tiles ok {ok}/{len(st.tiles)}", end="" if tty else "\n", flush=True)
        if duration is not None and time.monotonic() - start >= duration:
            break
    if tty:
        print()
