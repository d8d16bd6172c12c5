"""``coordinator goal NAME I,J`` (or ``--pos X,Y``, ``--stop``): where to bring an object.

A put of ``{"tile": [i, j]}`` (or ``{"pos": [x, y]}``, ``{"stop": true}``) with a request
id on ``dms/object/<name>/goal``, as any Zenoh client may do; then it waits for the
steering controller (``sim steer``) to answer on ``dms/object/<name>/steer`` with that id
and prints what it is doing (exit 1 when nothing answered, or the goal is unreachable).
"""

from __future__ import annotations

import argparse
import asyncio
import secrets
import sys
from typing import Any

from coordinator.cli.client import run_zenoh
from tilenode.cli.common import CliError, run_cli
from tilenode.runtime.zconfig import add_zenoh_args, options_from_args


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="coordinator goal", description=__doc__.splitlines()[0])
    p.add_argument("goal_word", choices=("goal",), help=argparse.SUPPRESS)
    p.add_argument("name", help="the object (the <name> of dms/object/<name>/pose)")
    p.add_argument("tile", nargs="?", default=None, metavar="I,J", help="goal tile")
    p.add_argument("--pos", default=None, metavar="X,Y", help="goal position in mm instead")
    p.add_argument("--stop", action="store_true", help="cancel the goal (the array levels)")
    p.add_argument("--timeout", type=float, default=3.0, metavar="S",
                   help="s to wait for the steering's answer (default 3)")
    add_zenoh_args(p)
    p.set_defaults(func=_run, prog="coordinator goal")
    return p


def goal_payload(args: argparse.Namespace) -> dict[str, Any]:
    """The goal map from the arguments (CliError for a bad one)."""
    given = sum(x is not None and x is not False for x in (args.tile, args.pos, args.stop))
    if given != 1:
        raise CliError("give one of I,J, --pos X,Y or --stop")
    if "/" in args.name or "*" in args.name or not args.name:
        raise CliError(f"{args.name!r} is not an object name (no '/' or '*')")
    if args.stop:
        return {"stop": True}
    text, key = (args.tile, "tile") if args.tile is not None else (args.pos, "pos")
    try:
        a, b = (p.strip() for p in text.split(","))
        value: list[Any] = [int(a), int(b)] if key == "tile" else [float(a), float(b)]
    except ValueError:
        raise CliError(f"{text!r} is not {'I,J (integers)' if key == 'tile' else 'X,Y (mm)'}"
                       ) from None
    return {key: value}


async def _goal(args: argparse.Namespace, payload: dict[str, Any]) -> int:
    import json

    from tilenode.runtime.bridge import AsyncInbox
    from tilenode.runtime.zenoh_transport import ZenohTransport
    from tilenode.runtime.zsession import close_session, open_session, put_command
    from tilenode.wire.keys import Keys
    from tilenode.wire.messages import SteerStatus, decode

    opts = options_from_args(args)
    keys = Keys(opts.prefix)
    rid = secrets.token_hex(4)
    session = await open_session(opts, attempts=1)
    assert session is not None  # without a stop event it raises instead
    inbox = AsyncInbox(asyncio.get_running_loop())
    transport = ZenohTransport(session)
    try:
        transport.subscribe(keys.object_steer(args.name), inbox.push)
        put_command(session, keys.object_goal(args.name),
                    json.dumps({**payload, "id": rid}).encode())
        end = asyncio.get_running_loop().time() + args.timeout
        while (left := end - asyncio.get_running_loop().time()) > 0:
            msg = await inbox.get(timeout=left)
            if msg is None:
                break
            try:
                st = decode(SteerStatus, msg.payload)
            except ValueError:
                continue
            if st.id != rid:
                continue
            dist = "" if st.distance is None else f", {st.distance:.0f} mm from the goal"
            print(f"{args.name}: {st.mode}{dist}" + (f" ({st.reason})" if st.reason else ""))
            return 1 if st.mode == "unreachable" else 0
    finally:
        transport.close()
        await close_session(session)
    print(f"goal put on {keys.object_goal(args.name)}; no steering answered within "
          f"{args.timeout} s (is sim steer running?)", file=sys.stderr)
    return 1


def _run(args: argparse.Namespace) -> int:
    if not 0 < args.timeout <= 600:
        raise CliError(f"--timeout={args.timeout} is not allowed: 0 < timeout <= 600 s")
    payload = goal_payload(args)
    return run_zenoh(_goal(args, payload))


def main(argv: list[str] | None = None) -> int:
    return run_cli(build_parser(), sys.argv[1:] if argv is None else argv)
