"""``sim spawn`` and ``sim demo``: run a simulated array of tile processes."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import TYPE_CHECKING, Any

from tilenode.errors import ParamError

if TYPE_CHECKING:  # imported where used
    import asyncio

    from sim.spawn import SpawnConfig

#: The initial pattern of an array with a world: level tiles (the steering moves them).
LEVEL = {"preset": "B", "phi_max": 0.0, "h_max": 0.0}


def register(sub: argparse._SubParsersAction) -> None:
    sp = sub.add_parser("spawn", help="start a coordinator and a grid of simulated tiles")
    _common(sp)
    sp.add_argument("--duration", type=float, default=None, metavar="S",
                    help="s to run (default: until Ctrl-C)")
    sp.set_defaults(func=_spawn)
    dp = sub.add_parser("demo", help="2x5 array running pattern A, a change part-way, summary")
    _common(dp, grid="2x5")
    dp.add_argument("--duration", type=float, default=16.0, metavar="S",
                    help="s to run (default 16)")
    dp.add_argument("--change", default='{"preset": "B"}',
                    help="JSON update put on <prefix>/pattern/set half-way")
    dp.set_defaults(func=_demo)
    rp = sub.add_parser("router", help="run a plain Zenoh router (e.g. one per host)")
    rp.add_argument("--listen", action="append", required=True, metavar="ENDPOINT",
                    help="endpoint to listen on (repeatable)")
    rp.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                    help="another router to connect to (repeatable)")
    rp.add_argument("--zenoh-config", default=None, metavar="FILE",
                    help="a Zenoh JSON5 config file (e.g. docs/topologies/router-per-host/"
                         "router-tile-host.json5); --listen/--connect add to it")
    rp.set_defaults(func=_router)


def _router(args: argparse.Namespace) -> int:
    """Serve as a Zenoh router until SIGINT/SIGTERM."""
    from tilenode.cli.common import run_async
    from tilenode.runtime.zconfig import ZenohOptions
    from tilenode.runtime.zsession import close_session, open_session

    opts = ZenohOptions(mode="router", connect=tuple(args.connect), listen=tuple(args.listen),
                        config_file=args.zenoh_config)

    async def main(stop: asyncio.Event) -> int:
        session = await open_session(opts, stop)
        print(f"router listening on {', '.join(args.listen)}", flush=True)
        await stop.wait()
        await close_session(session)
        return 0

    return run_async(main)


def _common(p: argparse.ArgumentParser, grid: str = "2x5") -> None:
    p.add_argument("--grid", default=grid, metavar="ROWSxCOLS",
                   help="rows x columns of the array (default %(default)s)")
    p.add_argument("--pattern", default=None,
                   help="initial preset or JSON update (default A; with --world, level tiles: "
                        "the steering moves them)")
    p.add_argument("--spacing", type=float, default=240.0, metavar="MM",
                   help="tile spacing D in mm (default 240)")
    p.add_argument("--material", type=float, default=100.0, metavar="MM",
                   help="material length L in mm (default 100)")
    p.add_argument("--rate", type=float, default=100.0, help="tile tick rate in Hz")
    p.add_argument("--port", type=int, default=0,
                   help="coordinator port (default 7447, the tools' default, if it is free; "
                        "else a free one, printed at the start)")
    p.add_argument("--prefix", default="dms", help="key prefix (default dms)")
    p.add_argument("--no-arm", action="store_true", help="do not arm the tiles at start")
    p.add_argument("--json", action="store_true", help="print the final summary as JSON")
    p.add_argument("--agents-per-process", type=int, default=1, metavar="N",
                   help="host N simulated agents per process (default 1: one process each)")
    p.add_argument("--heartbeat-timeout", type=float, default=0.5,
                   help="s of neighbour silence before a simulated tile holds, and of "
                        "coordinator-clock silence if longer than the 0.3 s default (default "
                        "0.5: a busy desktop can stall a process longer than the 0.12 s used "
                        "for real tiles)")
    p.add_argument("--state-rate", type=float, default=20.0, metavar="HZ",
                   help="tile state messages per second (default %(default)g; 0 or the "
                        "tick rate: every tick, e.g. for a recording of every tick)")
    p.add_argument("--record", metavar="FILE.mcap",
                   help="record every <prefix>/** message of the run into an MCAP file")
    p.add_argument("--tolerance", type=float, default=None, metavar="MM",
                   help="allowed α excess over L in mm, for coordinator and tiles (default 0; "
                        "with --world, what the steering's patterns need with the paper's "
                        "slack allowance, e.g. 29 mm at D=240, L=100)")
    w = p.add_argument_group("physics world")
    w.add_argument("--world", action="append", default=None, metavar="OBJECT@I,J[:YAW]",
                   help="run a MuJoCo world (sim world) with this object (repeatable); the "
                        "tiles then use --backend world and sim steer steers the objects")
    w.add_argument("--world-timestep", type=float, default=None, metavar="S",
                   help="the world's physics timestep in s (default: sim world's)")
    w.add_argument("--no-steer", action="store_true",
                   help="with --world: do not start sim steer")


def _config(args: argparse.Namespace) -> SpawnConfig:
    from sim.spawn import SpawnConfig, default_port
    from tilenode.core import arrayspec

    if args.tolerance is None:
        args.tolerance = 0.0
        if args.world:
            from sim.cli.steer import world_tolerance

            args.tolerance = world_tolerance(args.spacing, args.material)
    arrayspec.uniform(args.spacing, args.material, args.grid, args.tolerance)  # validates
    if args.duration is not None and not 0 < args.duration <= 86400:
        raise ParamError("duration", args.duration, "0 < duration <= 86400 s")
    if not 1 <= args.agents_per_process <= 1000:
        raise ParamError("agents-per-process", args.agents_per_process, "1..1000")
    if not 0.0 <= args.state_rate <= 1000.0:
        raise ParamError("state-rate", args.state_rate, "0..1000 Hz (0: every tick)")
    if not 0.02 <= args.heartbeat_timeout <= 60:
        raise ParamError("heartbeat-timeout", args.heartbeat_timeout, "0.02..60 s")
    world = None
    world_args: tuple[str, ...] = ()
    if args.world:
        from sim.world.layout import make_layout

        make_layout(args.grid, args.spacing, args.material, args.world)  # validates
        if args.agents_per_process != 1:
            raise ParamError("agents-per-process", args.agents_per_process,
                             "1 with --world (each tile drives its plate itself)")
        world = tuple(args.world)
        if args.world_timestep is not None:
            world_args = ("--timestep", str(args.world_timestep))
    return SpawnConfig(grid=args.grid, pattern=args.pattern, spacing=args.spacing,
                       material=args.material, rate=args.rate,
                       port=args.port or default_port(),
                       prefix=args.prefix, arm=not args.no_arm,
                       # simulated tiles on a shared desktop: stalls are the desktop's, not a
                       # frozen tile's (real tiles keep 0.12 s and 5 overruns)
                       tile_args=("--neighbour-timeout", str(args.heartbeat_timeout),
                                  "--clock-timeout", str(max(0.3, args.heartbeat_timeout)),
                                  "--overrun-limit", "50"),
                       agents_per_process=args.agents_per_process, state_rate=args.state_rate,
                       tolerance=args.tolerance, world=world, world_args=world_args,
                       steer=not args.no_steer)


def _run(args: argparse.Namespace, change: dict[str, Any] | None) -> int:
    from sim.monitor import Monitor, status_table
    from sim.spawn import ArrayProcesses
    from tilenode.core.patterns import PRESETS

    if args.pattern is None:
        args.pattern = json.dumps(LEVEL) if args.world else "A"
    if args.pattern not in PRESETS and not args.pattern.lstrip().startswith("{"):
        raise ParamError("pattern", args.pattern, "one of " + ", ".join(PRESETS) +
                         " or a JSON update")
    cfg = _config(args)
    if args.record and not args.record.lower().endswith(".mcap"):
        raise ParamError("record", args.record, "a path ending in .mcap")
    if args.record:
        from tilenode.extras import require

        require("mcap")
    tty = sys.stdout.isatty()
    procs = ArrayProcesses(cfg)
    print(f"spawning coordinator on {procs.endpoint} and {len(procs.tiles)} tiles "
          f"({cfg.grid}, pattern {cfg.pattern}, D={cfg.spacing:g} mm, L={cfg.material:g} mm"
          f"{f', tolerance {cfg.tolerance:g} mm' if cfg.tolerance else ''})"
          + (f", world with {', '.join(cfg.world)}" if cfg.world else ""), flush=True)
    worst: dict[int, float] = {}
    start = time.monotonic()
    changed = False
    try:
        with procs, _recording(args.record, procs.endpoint, cfg.prefix), \
                Monitor(procs.endpoint, cfg.prefix) as mon:
            last_print = 0.0
            while args.duration is None or time.monotonic() - start < args.duration:
                time.sleep(0.1)
                states = mon.snapshot()
                for tid, st in states.items():
                    if st.margin is not None:
                        worst[tid] = min(worst.get(tid, float("inf")), st.margin)
                elapsed = time.monotonic() - start
                if change and not changed and args.duration and elapsed > args.duration / 2:
                    mon.put(mon.keys.pattern_set, json.dumps(change).encode())
                    print(f"[{elapsed:5.1f} s] put {json.dumps(change)} on "
                          f"{mon.keys.pattern_set}", flush=True)
                    changed = True
                if elapsed - last_print >= (0.5 if tty else 2.0):
                    last_print = elapsed
                    table = status_table(states)
                    print(("\x1b[H\x1b[2J" if tty else "") + f"[{elapsed:5.1f} s]\n{table}",
                          flush=True)
                if any(not a for a in procs.alive().values()):
                    print("a tile process exited unexpectedly", file=sys.stderr)
                    break
                if procs.world is not None and procs.world.poll() is not None:
                    print("the world process exited: " + procs.log("world")[-500:],
                          file=sys.stderr)
                    break
            final = mon.snapshot()
            errors = list(mon.errors)
    except KeyboardInterrupt:
        final, errors = {}, []
    codes = procs.stop()
    summary = {
        "tiles": {tid: {"mode": st.mode, "version": st.version,
                        "worst_margin_mm": worst.get(tid), "ticks": st.counters.get("ticks")}
                  for tid, st in sorted(final.items())},
        "versions": sorted({st.version for st in final.values()}),
        "errors": [e.message for e in errors],
        "exit_codes": codes,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print("\nsummary:")
        print(f"  tiles reporting: {len(final)} of {len(procs.tiles)}; versions in force: "
              f"{summary['versions']}")
        margins = [m for m in worst.values() if m is not None]
        if margins:
            tol = cfg.tolerance
            print(f"  worst material margin L − α over the run: {min(margins):.2f} mm "
                  f"({'no violation' if min(margins) >= -tol else 'VIOLATION'}"
                  f"{f' of the {tol:g} mm tolerance' if tol else ''})")
        for e in summary["errors"]:
            print(f"  rejected update: {e}")
        print(f"  exit codes: {codes}")
    clean = all(c == 0 for c in codes.values())
    return 0 if clean and len(final) == len(procs.tiles) else 1


def _recording(path: str | None, endpoint: str, prefix: str) -> Any:
    """A :class:`sim.tooling.recorder.BackgroundRecorder` on ``endpoint``, or a no-op."""
    import contextlib

    if not path:
        return contextlib.nullcontext()
    from sim.tooling.recorder import BackgroundRecorder
    from tilenode.runtime.zconfig import ZenohOptions

    return BackgroundRecorder(ZenohOptions(connect=(endpoint,), prefix=prefix), path)


def _spawn(args: argparse.Namespace) -> int:
    return _run(args, None)


def _demo(args: argparse.Namespace) -> int:
    try:
        change = json.loads(args.change)
    except json.JSONDecodeError as e:
        raise ParamError("change", args.change, "a JSON object", str(e)) from e
    return _run(args, change)
