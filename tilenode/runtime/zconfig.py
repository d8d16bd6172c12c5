"""Zenoh session configuration from command-line flags, shared by every command.

Multicast scouting is off by default: sessions find each other only through
explicit ``--connect``/``--listen`` endpoints (deterministic, works across
hosts without multicast).
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from tilenode.errors import ParamError

if TYPE_CHECKING:  # imported where used
    import zenoh

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"

#: Set on every session opened without a config file. A 3 s lease (Zenoh's default is 10 s):
#: the other side of a link that went silent (a host's network down) gives up on it after
#: 3 s. Announced by a client to its router, it also lets the router drop the client's
#: stale session soon after a cut: with 10 s, tiles whose link to the coordinator's router
#: came back after 3.5 s could reconnect only when the router's 10 s ran out (seen again
#: 6.5 s after the link returned; tests/test_netns_hosts.py, topology (a)).
SESSION_DEFAULTS: dict[str, object] = {
    "transport/link/tx/lease": 3000,  # ms
}

#: Also set on router sessions opened without a config file. A reliable (BLOCK) message
#: routed towards a host that vanished otherwise stalls the router for 5 s (Zenoh's default
#: ``wait_before_close``), and every tile behind it loses the clock; measured in
#: tests/test_netns_hosts.py. With 100 ms the dead link is closed and the others carry on.
ROUTER_DEFAULTS: dict[str, object] = {
    **SESSION_DEFAULTS,
    "transport/link/tx/queue/congestion_control/block/wait_before_close": 100_000,  # µs
}


RUNTIME_DEFAULTS = "(rx: (worker_threads: 1))"
#: Set beside ``ZENOH_RUNTIME`` when :func:`use_runtime_defaults` chose it (not the user),
#: so a router started from such a process (which inherits the variable) can tell.
_DEFAULTED = "DMS_ZENOH_RUNTIME_DEFAULTED"


def use_runtime_defaults(mode: str | None = "client") -> None:
    """Zenoh's thread pools for this process, unless the user set ``ZENOH_RUNTIME``.

    Zenoh reads ``ZENOH_RUNTIME`` once, when its runtime starts (the first session of
    the process). Its receive pool has two worker threads by default, and on these
    machines both woke for every message (~600 wake-ups a second each in a tile). With
    one, 10 tile processes at 100 Hz used 5.9 instead of 6.6–6.9 % of a core each in one
    interleaved pair of runs, 6.6 instead of 6.6–6.8 % in another, the machine 2–4
    points less busy, with no change in lateness.

    Routers (``mode="router"``) keep Zenoh's default pool, also when they inherit this
    default from the process that started them: a router forwards for everyone on its
    receive workers, and with one, a reliable message held up towards a host whose link
    went down stalled all routing (tiles on other hosts lost the clock;
    tests/test_netns_hosts.py failed in 5 of 23 runs with one worker, 0 of 12 with two).
    """
    if mode == "router":
        if os.environ.get(_DEFAULTED) == "1":
            os.environ.pop("ZENOH_RUNTIME", None)
            os.environ.pop(_DEFAULTED, None)
        return
    if "ZENOH_RUNTIME" not in os.environ:
        os.environ["ZENOH_RUNTIME"] = RUNTIME_DEFAULTS
        os.environ[_DEFAULTED] = "1"


@dataclass(frozen=True)
class ZenohOptions:
    """Where and how to open a Zenoh session."""

    mode: str | None = "client"  # None: the config file's mode (or Zenoh's default)
    connect: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    listen: tuple[str, ...] = ()
    config_file: str | None = None
    prefix: str = "dms"
    lease_ms: int | None = None
    extra: dict[str, object] = field(default_factory=dict)

    def to_config(self) -> zenoh.Config:
        import zenoh

        if self.mode is not None and self.mode not in ("client", "peer", "router"):
            raise ParamError("mode", self.mode, "client, peer or router")
        if self.mode is None and not self.config_file:
            raise ParamError("mode", None, "client, peer or router (or a --zenoh-config file)")
        try:
            conf = zenoh.Config.from_file(self.config_file) if self.config_file else \
                zenoh.Config()
        except Exception as e:  # zenoh.ZError: missing file, bad JSON5, unknown key
            raise ParamError("zenoh-config", self.config_file, "a readable Zenoh JSON5 config "
                             "file", str(e).split(" at ")[0]) from e
        if self.mode is not None:
            conf.insert_json5("mode", json.dumps(self.mode))
        if self.connect:
            conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        if self.listen:
            conf.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        if not self.config_file:
            conf.insert_json5("scouting/multicast/enabled", "false")
            defaults = ROUTER_DEFAULTS if self.mode == "router" else SESSION_DEFAULTS
            for key, value in defaults.items():
                conf.insert_json5(key, json.dumps(value))
        if self.lease_ms:
            conf.insert_json5("transport/link/tx/lease", str(int(self.lease_ms)))
        for key, value in self.extra.items():
            conf.insert_json5(key, json.dumps(value))
        try:
            mode = json.loads(conf.get_json("mode"))
        except Exception:  # no mode in the file: Zenoh's default (peer)
            mode = None
        use_runtime_defaults(mode)
        return conf


def add_zenoh_args(parser: argparse.ArgumentParser, default_mode: str = "client",
                   default_connect: str | None = DEFAULT_ENDPOINT) -> None:
    """Add ``--connect --listen --mode --zenoh-config --prefix`` to a parser."""
    g = parser.add_argument_group("zenoh")
    g.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"endpoint to connect to (repeatable; default {default_connect})")
    g.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help="endpoint to listen on (repeatable)")
    g.add_argument("--mode", choices=("client", "peer", "router"), default=None,
                   help=f"session mode (default {default_mode}, or the --zenoh-config file's)")
    g.add_argument("--zenoh-config", metavar="FILE",
                   help="a Zenoh JSON5 config file (e.g. docs/zenoh/operator.json5 with "
                   "user/password); its mode and endpoints apply unless given as flags")
    g.add_argument("--prefix", default="dms", help="key prefix (default dms)")
    parser.set_defaults(_default_connect=default_connect, _default_mode=default_mode)


def options_from_args(args: argparse.Namespace) -> ZenohOptions:
    """Build :class:`ZenohOptions` from parsed ``add_zenoh_args`` flags."""
    file = args.zenoh_config
    connect = args.connect if args.connect is not None else (
        [args._default_connect] if args._default_connect and not args.listen and not file
        else []
    )
    mode = args.mode or (None if file else args._default_mode)
    if not all(isinstance(p, str) and p for p in [args.prefix]) or "*" in args.prefix:
        raise ParamError("prefix", args.prefix, "a key prefix without wildcards")
    return ZenohOptions(
        mode=mode, connect=tuple(connect), listen=tuple(args.listen or ()),
        config_file=args.zenoh_config, prefix=args.prefix.strip("/"),
    )
