"""Regenerate the Zenoh config files in this directory: ``python docs/topologies/make_configs.py``.

Three topologies x three variants (plain TCP, user/password, TLS). Host names
(``coordinator-host``) and paths (``certs/``, ``credentials/``) are placeholders, resolved
relative to the working directory of the process that opens the file; command-line
``--connect``/``--listen`` flags override the endpoints in a file.
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
PORT, TLS_PORT, PEER_PORT = 7447, 7448, 7449
USERS = "credentials/dms-users.txt"  # lines "user:password"; not committed
LEASE_MS, WAIT_BEFORE_CLOSE_US = 3000, 100_000
TLS_ROUTER = {"root_ca_certificate": "certs/ca.pem", "listen_certificate": "certs/router.pem",
              "listen_private_key": "certs/router-key.pem"}
TLS_CLIENT = {"root_ca_certificate": "certs/ca.pem"}


def base(mode: str, listen: list[str], connect: list[str]) -> dict:
    conf: dict = {"mode": mode, "scouting": {"multicast": {"enabled": False}}}
    if listen:
        conf["listen"] = {"endpoints": listen}
    if connect:
        conf["connect"] = {"endpoints": connect}
    # notice a silent link after a 3 s lease instead of 10 s (announced by a client, it lets
    # its router drop the client's stale session soon after a cut, so it can reconnect)
    conf["transport"] = {"link": {"tx": {"lease": LEASE_MS}}}
    if mode in ("router", "peer"):
        # A reliable (BLOCK) message towards a host that vanished would stall this session's
        # routing for wait_before_close (default 5 s), and with it the whole array; close that
        # link after 100 ms instead (the host's tiles are then lost, the others carry on)
        conf["transport"]["link"]["tx"]["queue"] = {"congestion_control": {
            "block": {"wait_before_close": WAIT_BEFORE_CLOSE_US}}}
    if mode == "peer":  # learn the other peers' listeners from the router and connect to them
        # only the peer with the greater id connects to another peer: when both opened at once
        # with user/password, Zenoh refused the duplicate (Close INVALID, eclipse-zenoh/zenoh
        # #2577) and in 2 of 25 starts under load the two never reached each other
        conf["scouting"]["gossip"] = {
            "enabled": True, "autoconnect": {"peer": ["router", "peer"]},
            "autoconnect_strategy": {"peer": {"to_router": "always", "to_peer": "greater-zid"}}}
    return conf


def variant(conf: dict, kind: str, user: str, server: bool) -> dict:
    """Add user/password (``kind="usrpwd"``) or TLS (``kind="tls"``) to a plain config."""
    conf = json.loads(json.dumps(conf))
    if kind == "usrpwd":
        auth = {"user": user, "password": f"change-me-{user}"}
        if server:
            auth["dictionary_file"] = USERS
        conf.setdefault("transport", {})["auth"] = {"usrpwd": auth}
    elif kind == "tls":
        for section in ("listen", "connect"):
            eps = conf.get(section, {}).get("endpoints", [])
            conf.get(section, {})["endpoints"] = [
                e if e.startswith("tcp/127.0.0.1") else
                e.replace("tcp/", "tls/").replace(f":{PORT}", f":{TLS_PORT}") for e in eps]
        conf.setdefault("transport", {}).setdefault("link", {})["tls"] = dict(
            TLS_ROUTER if server else TLS_CLIENT)
    return conf


#: (topology, role, mode, listen, connect, user, is a listening/authenticating side)
ROLES = [
    ("single-router", "coordinator", "router", [f"tcp/0.0.0.0:{PORT}"], [], "coordinator", True),
    ("single-router", "tile", "client", [], [f"tcp/coordinator-host:{PORT}"], "tile", False),
    ("router-per-host", "router-coordinator-host", "router",
     [f"tcp/127.0.0.1:{PORT}", f"tcp/0.0.0.0:{PORT + 100}"], [], "router", True),
    ("router-per-host", "router-tile-host", "router",
     [f"tcp/127.0.0.1:{PORT}"], [f"tcp/coordinator-host:{PORT + 100}"], "router", True),
    ("router-per-host", "local-client", "client", [], [f"tcp/127.0.0.1:{PORT}"], "tile", False),
    ("peers", "coordinator", "router", [f"tcp/0.0.0.0:{PORT}"], [], "coordinator", True),
    ("peers", "tile", "peer", [f"tcp/0.0.0.0:{PEER_PORT}"], [f"tcp/coordinator-host:{PORT}"],
     "tile", True),
]


def configs() -> dict[str, dict]:
    out = {}
    for topo, role, mode, listen, connect, user, server in ROLES:
        plain = base(mode, listen, connect)
        out[f"{topo}/{role}.json5"] = plain
        out[f"{topo}/{role}-usrpwd.json5"] = variant(plain, "usrpwd", user, server)
        # a local client of its own host's router stays on loopback TCP
        if role != "local-client":
            out[f"{topo}/{role}-tls.json5"] = variant(plain, "tls", user, server)
    # the inter-router link of router-per-host uses the TLS port instead of PORT + 100
    for name in ("router-coordinator-host-tls", "router-tile-host-tls"):
        c = out[f"router-per-host/{name}.json5"]
        for section in ("listen", "connect"):
            if section in c:
                c[section]["endpoints"] = [e.replace(f":{PORT + 100}", f":{TLS_PORT}")
                                           for e in c[section]["endpoints"]]
    return out


def main() -> None:
    for name, conf in configs().items():
        path = HERE / name
        path.parent.mkdir(exist_ok=True)
        head = f"// {name}: generated by docs/topologies/make_configs.py; see README.md\n"
        path.write_text(head + json.dumps(conf, indent=2) + "\n")
        print(path.relative_to(HERE))


if __name__ == "__main__":
    main()
