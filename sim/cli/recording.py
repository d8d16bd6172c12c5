"""``sim record``, ``sim replay`` and ``sim export``: runs as MCAP files."""

from __future__ import annotations

import argparse
import asyncio
import math
import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from tilenode.errors import ParamError
from tilenode.extras import require
from tilenode.runtime.zconfig import ZenohOptions, add_zenoh_args, options_from_args

if TYPE_CHECKING:  # imported where used
    import zenoh


def positive(name: str, value: float | None, upper: float = 1e7, unit: str = "s") -> float | None:
    """``value`` if None or 0 < value ≤ upper, else ParamError naming ``name``."""
    if value is not None and not (math.isfinite(value) and 0 < value <= upper):
        raise ParamError(name, value, f"0 < {name} <= {upper:g} {unit}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record every <prefix>/** message into an MCAP file")
    p.add_argument("file", metavar="FILE.mcap")
    p.add_argument("--duration", type=float, metavar="S",
                   help="stop after S seconds (default: until Ctrl-C)")
    add_zenoh_args(p)
    p.set_defaults(func=_record)

    p = sub.add_parser("replay", help="republish a recording at its original timing")
    p.add_argument("file", metavar="FILE.mcap")
    p.add_argument("--speed", type=float, default=1.0, help="time factor (default 1)")
    p.add_argument("--loop", action="store_true", help="replay again and again until Ctrl-C")
    p.add_argument("--only", action="append", metavar="KEYEXPR", default=[],
                   help="replay only keys matching this key expression (repeatable)")
    p.add_argument("--with-inputs", action="store_true",
                   help="also replay command keys (pattern/set, tile/*/cmd, arm); off by default "
                        "so a replay never commands a live array")
    add_zenoh_args(p)
    p.set_defaults(func=_replay)

    p = sub.add_parser("export", help="one CSV per tile from a recording")
    p.add_argument("file", metavar="FILE.mcap")
    p.add_argument("--csv", required=True, metavar="DIR", help="output directory")
    p.add_argument("--prefix", help="key prefix (default: the one stored in the recording)")
    p.set_defaults(func=_export)


def _record(args: argparse.Namespace) -> int:
    require("mcap")
    positive("duration", args.duration)
    opts = options_from_args(args)
    if Path(args.file).suffix.lower() != ".mcap":
        raise ParamError("file", args.file, "a path ending in .mcap")
    return asyncio.run(_record_async(args, opts))


async def _record_async(args: argparse.Namespace, opts: ZenohOptions) -> int:
    from sim.tooling.recorder import record
    from tilenode.runtime.zsession import connect

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    t0 = time.monotonic()
    with connect(opts) as session:
        count, dropped = await record(session, args.file, opts.prefix, args.duration, stop)
    print(f"recorded {count} messages in {time.monotonic() - t0:.1f} s to {args.file}"
          + (f" ({dropped} dropped)" if dropped else ""), file=sys.stderr)
    return 0


def _replay(args: argparse.Namespace) -> int:
    require("mcap")
    from sim.tooling.recording import prefix_of, read_all
    from sim.tooling.replay import Publishers, check_speed, replay, select
    from tilenode.runtime.zsession import connect

    check_speed(args.speed)
    opts = options_from_args(args)
    recorded = read_all(args.file)
    prefix = prefix_of(args.file)
    messages = select(recorded, prefix, args.with_inputs, args.only)
    if not messages:
        raise ParamError("file", args.file, "a recording with messages to replay",
                         f"{len(recorded)} recorded, none selected")
    if len(messages) < len(recorded):
        print(f"replaying {len(messages)} of {len(recorded)} messages "
              "(command keys need --with-inputs)", file=sys.stderr)
    with connect(opts) as session:
        live = _live_tokens(session, prefix)
        if live:
            print(f"warning: {live} live tokens under {prefix}/ (tiles or coordinator); "
                  "replayed messages will mix with theirs", file=sys.stderr)
        pubs = Publishers(session)
        try:
            sent = replay(messages, pubs.put, args.speed, None if args.loop else 1)
        except KeyboardInterrupt:
            sent = -1
        finally:
            pubs.close()
    if sent >= 0:
        print(f"replayed {sent} messages from {args.file}", file=sys.stderr)
    return 0


def _live_tokens(session: zenoh.Session, prefix: str) -> int:
    from tilenode.wire.keys import Keys

    return sum(1 for r in session.liveliness().get(Keys(prefix).all_alive, timeout=0.3)
               if r.ok is not None)


def _export(args: argparse.Namespace) -> int:
    require("mcap")
    from sim.tooling.export import write_csv
    from sim.tooling.recording import prefix_of, read_all

    prefix = args.prefix or prefix_of(args.file)
    paths = write_csv(read_all(args.file), prefix, args.csv)
    print(f"wrote {len(paths)} CSV files to {args.csv}", file=sys.stderr)
    return 0
