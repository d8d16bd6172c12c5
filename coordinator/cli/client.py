"""``coordinator set KEY=VALUE ...``, ``coordinator get``, ``coordinator arm|disarm``.

Conveniences over the Zenoh keys: any other Zenoh client works the same way
(``set`` is a JSON put on ``dms/pattern/set``; ``get`` a query on
``dms/pattern``; ``arm`` a put of ``{"op": "arm", "id": ...}`` on ``dms/arm``, after
which it waits for each tile's answer in its state: armed, or refused and why; exit 1
when any tile refused or did not answer).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from collections.abc import Coroutine
from typing import Any

from tilenode.cli.common import CliError, run_cli
from tilenode.runtime.bridge import AsyncInbox
from tilenode.runtime.zconfig import add_zenoh_args, options_from_args
from tilenode.runtime.zsession import close_session, open_session, put_command
from tilenode.wire import codec
from tilenode.wire.keys import Keys


def run_zenoh(coro: Coroutine[Any, Any, int]) -> int:
    """``asyncio.run(coro)``; a Zenoh session that cannot be opened is one CLI error."""
    try:
        return asyncio.run(coro)
    except Exception as e:
        if type(e).__name__ == "ZError":
            raise CliError(f"cannot reach Zenoh: {str(e).split(' at ')[0]}") from e
        raise

def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="coordinator", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("set", help="change pattern parameters, e.g. f_s=0.5 or preset=B "
                       "(or a JSON object, '{\"f_s\": 0.5}')")
    s.add_argument("assignments", nargs="+", metavar="KEY=VALUE")
    _timeout(s, "to wait for the answer")
    g = sub.add_parser("get", help="print the active pattern as JSON")
    _timeout(g, "to wait for the coordinator's answer")
    for name in ("arm", "disarm"):
        a = sub.add_parser(name, help=f"{name} every tile (or one with --id); waits for "
                           "each tile's answer")
        a.add_argument("--id", type=int, default=None, help="only this tile")
        a.add_argument("--timeout", type=float, default=8.0, metavar="S",
                       help="s to wait for every tile's answer (a tile keeps an arm it is "
                       "not ready for up to 5 s, then refuses it; default 8)")
    for sp in sub.choices.values():
        add_zenoh_args(sp)
        sp.set_defaults(prog=sp.prog)  # errors name the subcommand
    p.set_defaults(func=_run)
    return p


def _timeout(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--timeout", type=float, default=3.0, metavar="S",
                   help=f"s {what} (default 3)")


def parse_assignments(items: list[str]) -> dict[str, Any]:
    """``["f_s=0.5", "preset=B"]`` → ``{"f_s": 0.5, "preset": "B"}``.

    Values are JSON where they parse, angles such as ``pi/2`` next, else strings. An item
    that is a JSON object (``'{"f_s": 0.5}'``, what a plain put on ``dms/pattern/set``
    carries) adds its fields; later items win.
    """
    out: dict[str, Any] = {}
    for item in items:
        if item.lstrip().startswith("{"):
            try:
                obj = json.loads(item)
            except json.JSONDecodeError as e:
                raise CliError(f"{item!r} is not a JSON object: {e}") from e
            if not isinstance(obj, dict):
                raise CliError(f"{item!r} is not a JSON object of parameters")
            out.update(obj)
            continue
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise CliError(f"{item!r} is not KEY=VALUE (nor a JSON object such as "
                           "'{\"f_s\": 0.5}')")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            from tilenode.cli.common import angle

            try:
                out[key] = angle(value)
            except argparse.ArgumentTypeError:
                out[key] = value
    return out


async def _set(args: argparse.Namespace, session: Any, keys: Keys, update: dict[str, Any]
               ) -> int:
    from tilenode.runtime.zenoh_transport import ZenohTransport

    inbox = AsyncInbox(asyncio.get_running_loop())
    transport = ZenohTransport(session)
    transport.subscribe(keys.pattern, inbox.push)
    transport.subscribe(keys.pattern_error, inbox.push)
    try:
        # the version in force before our put: the periodic republish of the same version
        # (or an error about someone else's older update) is not our answer
        before = await asyncio.to_thread(lambda: [
            r.ok.payload.to_bytes() for r in session.get(keys.pattern, timeout=args.timeout)
            if r.ok is not None])
        known = _version(before[0]) if before else -1
        put_command(session, keys.pattern_set, json.dumps(update).encode())
        async with asyncio.timeout(args.timeout):
            while True:
                msg = await inbox.get(timeout=args.timeout)
                if msg is None:
                    break
                data = codec.decode(msg.payload)
                if not isinstance(data, dict):
                    continue
                if msg.key == keys.pattern_error and data.get("version", known) >= known:
                    print(f"rejected: {data.get('message')}", file=sys.stderr)
                    return 1
                if msg.key == keys.pattern and _version(msg.payload) > known:
                    print(json.dumps(data))
                    return 0
    except TimeoutError:
        pass
    finally:
        transport.close()
    print(f"no answer from the coordinator within {args.timeout} s", file=sys.stderr)
    return 1


FINAL = ("armed", "refused", "disarmed")


async def _arm(args: argparse.Namespace, session: Any, keys: Keys) -> int:
    """Put an arm/disarm request with an id, then wait for every live tile's answer."""
    import secrets

    from tilenode.runtime.zenoh_transport import ZenohTransport
    from tilenode.wire.messages import Command, TileState, decode, encode

    rid = secrets.token_hex(4)
    inbox = AsyncInbox(asyncio.get_running_loop())
    transport = ZenohTransport(session)
    one = args.id is not None
    transport.subscribe(keys.tile_state(args.id) if one else keys.all_states, inbox.push)
    transport.watch_alive(keys.tile_alive(args.id) if one else f"{keys.prefix}/tile/*/alive",
                          inbox.push, history=True)
    up: set[str] = set()
    answers: dict[str, Any] = {}

    def take(msg: Any) -> None:
        tile = msg.key.split("/")[-2]
        if msg.key.endswith("/alive"):
            (up.add if msg.kind == "put" else up.discard)(tile)
            return
        try:
            state = decode(TileState, msg.payload)
        except ValueError:
            return
        if state.arm is not None and state.arm.id == rid:
            answers[tile] = state.arm

    try:
        end = asyncio.get_running_loop().time() + args.timeout
        await asyncio.sleep(0.3)  # the liveliness of the tiles already up
        for m in inbox.drain():
            take(m)
        put_command(session, keys.tile_cmd(args.id) if one else keys.arm,
                    encode(Command(op=args.command, id=rid)))
        while not up or any(a not in answers or answers[a].result not in FINAL for a in up):
            left = end - asyncio.get_running_loop().time()
            if left <= 0:
                break
            msg = await inbox.get(timeout=left)
            if msg is not None:
                take(msg)
    finally:
        transport.close()
    if not up:
        print(f"{args.command}: no tile is up (none answered within {args.timeout} s)",
              file=sys.stderr)
        return 1
    ok = True
    for tile in sorted(up, key=lambda x: (len(x), x)):
        a = answers.get(tile)
        if a is None or a.result not in FINAL:
            ok = False
            why = f" (still pending: {a.reason})" if a is not None else ""
            print(f"tile {tile}: no answer within {args.timeout} s{why}")
        else:
            ok = ok and a.result in ("armed", "disarmed")
            print(f"tile {tile}: {a.result}" + (f": {a.reason}" if a.reason else ""))
    return 0 if ok else 1


def _version(payload: bytes) -> int:
    try:
        v = codec.decode_map(payload).get("version")
    except ValueError:
        return -1
    return v if isinstance(v, int) else -1


async def _get(args: argparse.Namespace, session: Any, keys: Keys) -> int:
    replies = await asyncio.to_thread(
        lambda: [r.ok.payload.to_bytes() for r in session.get(keys.pattern, timeout=args.timeout)
                 if r.ok is not None])
    if not replies:
        print(f"no coordinator answered within {args.timeout} s", file=sys.stderr)
        return 1
    print(json.dumps(codec.decode(replies[0])))
    return 0


def _run(args: argparse.Namespace) -> int:
    opts = options_from_args(args)
    keys = Keys(opts.prefix)
    if not 0 < args.timeout <= 600:
        raise CliError(f"--timeout={args.timeout} is not allowed: 0 < timeout <= 600 s")
    # a mistake in the assignments is reported before connecting
    update = parse_assignments(args.assignments) if args.command == "set" else {}

    async def main() -> int:
        session = await open_session(opts, attempts=1)
        try:
            if args.command == "set":
                return await _set(args, session, keys, update)
            if args.command == "get":
                return await _get(args, session, keys)
            return await _arm(args, session, keys)
        finally:
            await close_session(session)

    return run_zenoh(main())


def main(argv: list[str] | None = None) -> int:
    return run_cli(build_parser(), sys.argv[1:] if argv is None else argv)
