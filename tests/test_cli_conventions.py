"""One command-line convention across ``tilenode``, ``coordinator`` and ``sim``.

Common flags mean the same everywhere, recordings are positional, errors are one line,
``coordinator status`` redraws in place on a terminal and prints once when piped.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import os
import pty
import select
import signal
import struct
import subprocess
import sys
import termios
import time
import uuid
from pathlib import Path

import pytest
from tooling_support import client, grid, router, write_synthetic, zargs

from coordinator.cli import main as coordinator_main
from coordinator.cli.client import build_parser as coordinator_client_parser
from coordinator.cli.run import build_parser as coordinator_parser
from coordinator.cli.status import _parser as status_parser
from sim.cli import build_parser as sim_parser
from sim.cli import main as sim_main
from tilenode.cli.agent import build_parser as tilenode_parser
from tilenode.cli.group import build_parser as group_parser
from tilenode.wire import codec
from tilenode.wire.keys import Keys

ROOT = Path(__file__).resolve().parents[1]
KEYS = Keys("cv" + uuid.uuid4().hex[:8])


def _parsers() -> dict[str, argparse.ArgumentParser]:
    """Every parser of the three commands by its prog ("sim plot", "coordinator set", …)."""
    out = {"tilenode": tilenode_parser(), "tilenode group": group_parser(),
           "coordinator": coordinator_parser(), "coordinator status": status_parser()}
    from tilenode.cli.emulate import build_parser as emulate_parser

    out["tilenode emulate"] = emulate_parser()
    for top in (sim_parser(), coordinator_client_parser()):
        for action in top._actions:
            if isinstance(action, argparse._SubParsersAction):
                out.update({p.prog: p for p in action.choices.values()})
    return out


def _options(p: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {s: a for a in p._actions for s in a.option_strings}


def test_common_flags_mean_the_same_in_every_command():
    """Same dest, type, default, repeatability and metavar for each shared flag."""
    seen: dict[str, dict[str, tuple]] = {}
    for prog, p in _parsers().items():
        for flag, a in _options(p).items():
            if flag in ("--connect", "--listen", "--mode", "--zenoh-config", "--prefix",
                        "--grid", "--spacing", "--material", "--array", "--tolerance",
                        "--json", "--out"):
                seen.setdefault(flag, {})[prog] = (a.dest, type(a).__name__, a.metavar)
    assert len(seen["--connect"]) >= 12 and len(seen["--grid"]) >= 4
    for flag, progs in seen.items():
        if flag != "--json":
            assert len({v[:2] for v in progs.values()}) == 1, (flag, progs)
    # --json alone always means one JSON document on stdout (sim trials also takes a file)
    for prog, p in _parsers().items():
        a = _options(p).get("--json")
        if a is not None:
            assert a.dest == "json" and a.nargs in (0, "?"), prog
    for flag in ("--connect", "--listen"):
        assert {v[2] for v in seen[flag].values()} == {"ENDPOINT"}, seen[flag]
    assert {v[2] for v in seen["--zenoh-config"].values()} == {"FILE"}
    assert {v[2] for v in seen["--array"].values()} == {"FILE.toml"}
    for flag in ("--spacing", "--material"):  # sim trials takes a range of them
        assert {v[2] for p, v in seen[flag].items() if p != "sim trials"} == {"MM"}
    assert {v[2] for v in seen["--grid"].values()} == {"ROWSxCOLS"}


def test_every_spacing_and_material_flag_has_a_unit_and_every_out_a_file():
    for prog, p in _parsers().items():
        for flag, a in _options(p).items():
            if flag in ("--spacing", "--material"):
                assert "mm" in (a.help or ""), (prog, flag, a.help)
            if flag == "--out":
                assert (a.metavar or "").startswith("FILE"), (prog, a.metavar)


def test_zenoh_flags_on_every_command_that_opens_a_session():
    zflags = {"--connect", "--listen", "--mode", "--zenoh-config", "--prefix"}
    local = {"sim workspace", "sim alpha-map", "sim lmin", "sim plan", "sim trial",
             "sim trials", "sim cycle", "sim sensitivity", "sim export", "sim plot",
             "sim spawn", "sim demo", "sim router", "tilenode emulate"}
    for prog, p in _parsers().items():
        if prog not in local:
            assert zflags <= set(_options(p)), (prog, zflags - set(_options(p)))


@pytest.mark.parametrize("cmd", ["plot", "view", "replay", "export"])
def test_recordings_are_the_positional_argument(cmd):
    p = _parsers()[f"sim {cmd}"]
    pos = [a for a in p._actions if not a.option_strings and a.dest != "help"]
    assert [a.metavar for a in pos] == ["FILE.mcap"]


def test_sim_view_takes_the_recording_positionally_or_with_from(tmp_path, capsys):
    path = tmp_path / "run.mcap"
    write_synthetic(str(path), grid(3, 2), 0.5)
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert sim_main(["view", str(path), "--out", str(a)]) == 0
    assert sim_main(["view", "--from", str(path), "--out", str(b)]) == 0
    err = capsys.readouterr().err
    assert a.stat().st_size > 10_000 and b.stat().st_size > 10_000
    assert err.count("6 tiles") == 2, err
    assert sim_main(["view", str(path), "--from", str(tmp_path / "other.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sim view: error: from=") and err.count("\n") == 1


def test_errors_are_one_line_with_the_command_name(capsys):
    cases = [
        (sim_main, ["plot", "/nonexistent.mcap"], "sim plot: error: file="),
        (sim_main, ["lmin", "--spacing", "-5"], "sim lmin: error: "),
        (sim_main, ["lmin", "--phi-max", "0.1"], "sim lmin: error: spacing=None is not allowed"
         ": --spacing D with D > plate edge (mm) (it is required unless --sweep varies it)"),
        (sim_main, ["spawn", "--grid", "0x0", "--duration", "1"], "sim spawn: error: "),
        (coordinator_main, ["status", "--once", "--interval", "0"],
         "coordinator status: error: interval=0.0"),
        (coordinator_main, ["set", "novalue"], "coordinator set: error: 'novalue' is not"),
        (coordinator_main, ["set", '{"f_s": }'],
         """coordinator set: error: '{"f_s": }' is not a JSON object: Expecting value"""),
        (coordinator_main, ["set", "[0.5]"], "coordinator set: error: '[0.5]' is not KEY=VALUE"),
        (coordinator_main, ["--clock-rate", "0"], "coordinator: error: --clock-rate=0.0"),
    ]
    for main, argv, start in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith(start) and err.count("\n") == 1, (argv, err)


def test_an_unknown_flag_is_named_by_the_subcommand_it_was_given_to(capsys):
    for main, argv, prog in [(sim_main, ["record", "--bogus", "x.mcap"], "sim record"),
                             (sim_main, ["hz", "dms/**", "--bogus"], "sim hz"),
                             (coordinator_main, ["set", "f_s=1", "--bogus"], "coordinator set")]:
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert err.startswith(f"usage: {prog} "), err
        assert err.endswith(f"{prog}: error: unrecognized arguments: --bogus\n"), err


def test_set_takes_assignments_and_json_objects_alike():
    from coordinator.cli.client import parse_assignments

    assert parse_assignments(["f_s=0.5", "preset=B", "p_s=pi/2"]) == \
        {"f_s": 0.5, "preset": "B", "p_s": pytest.approx(1.5707963267948966)}
    # what a plain put on dms/pattern/set carries, as one argument; later items win
    assert parse_assignments(['{"f_s": 0.5, "phi_max": 0.1}', "phi_max=0.08"]) == \
        {"f_s": 0.5, "phi_max": 0.08}


def test_tilenode_errors_are_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "tilenode", "--id", "1", "--index", "0,0",
                        "--rate", "5000"], capture_output=True, text=True, timeout=60,
                       cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2
    assert r.stderr == "tilenode: error: --rate=5000.0 is not allowed: 1 <= rate <= 1000 Hz\n"


@contextlib.contextmanager
def _tiles_up(n: int):
    """A router with ``n`` tile tokens and states and a coordinator token: yields the port."""
    with router() as (port, _r), client(port) as s:
        lv = s.liveliness()
        tokens = [lv.declare_token(KEYS.tile_alive(i)) for i in range(1, n + 1)]
        tokens.append(lv.declare_token(KEYS.coordinator_alive))
        for i in range(1, n + 1):
            s.put(KEYS.tile_state(i), codec.encode({"id": i, "index": [i - 1, 0],
                                                    "mode": "active", "version": 1,
                                                    "margin": 5.0, "faults": []}))
        try:
            yield port, s
        finally:
            for t in tokens:
                t.undeclare()


def test_status_prints_once_when_not_a_terminal(capsys):
    with _tiles_up(2) as (port, _s):
        capsys.readouterr()
        t0 = time.monotonic()
        # no --once: stdout is captured (not a terminal), so one table and exit
        assert coordinator_main(["status", "--timeout", "1", "--prefix", KEYS.prefix,
                                 *zargs(port)]) == 0
        assert time.monotonic() - t0 < 5
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[:3] == ["id", "index", "mode"]
    assert out.count("index") == 1 and "\x1b" not in out
    assert lines[-1].startswith("2 tiles up, coordinator up")


def _read(fd: int, seconds: float, until: bytes = b"", times: int = 0) -> bytes:
    out = b""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if until and out.count(until) >= times:
            break
        r, _, _ = select.select([fd], [], [], 0.1)
        if r:
            try:
                chunk = os.read(fd, 65536)
            except OSError:  # EIO: the child closed the terminal
                break
            if not chunk:
                break
            out += chunk
    return out


def test_status_redraws_one_table_in_place_on_a_terminal():
    with _tiles_up(3) as (port, _s):
        master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
        proc = subprocess.Popen(
            [sys.executable, "-m", "coordinator", "status", "--interval", "0.2",
             "--prefix", KEYS.prefix, *zargs(port)],
            stdin=slave, stdout=slave, stderr=slave, cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT), "TERM": "xterm-256color"})
        os.close(slave)
        try:
            out = _read(master, 30, b"3 tiles up", 4)
            proc.send_signal(signal.SIGINT)
            out += _read(master, 10)
            rc = proc.wait(10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(5)
            os.close(master)
    text = out.decode(errors="replace")
    frames = text.count("3 tiles up, coordinator up")
    assert rc == 0 and frames >= 4, text[-2000:]
    assert "\x1b[2J" not in text  # never clears the screen and scrolls a new table
    # each redraw moves the cursor back up over the previous table (header, 3 rows,
    # summary) and overwrites it
    assert text.count("\x1b[1A") >= (frames - 1) * 4, text[-2000:]


def test_sim_trials_json_alone_prints_the_grid_on_stdout(capsys):
    pytest.importorskip("mujoco")
    assert sim_main(["trials", "--patterns", "B", "--spacing", "300", "--material", "100",
                     "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)  # nothing but the JSON document
    assert [(c["spacing"], c["material"], c["status"]) for c in doc["cells"]] == \
        [(300.0, 100.0, "inv")]


def test_a_spawned_array_listens_where_the_tools_connect_by_default():
    """``sim spawn`` takes 7447 (the tools' default endpoint) when it is free, so
    ``coordinator goal`` and the others reach it without ``--connect``; else a free port."""
    import socket

    from sim.spawn import DEFAULT_PORT, default_port

    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("127.0.0.1", DEFAULT_PORT))
            free = True
        except OSError:
            free = False
    if free:
        assert default_port() == DEFAULT_PORT == 7447
    with socket.socket() as held:
        held.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            held.bind(("127.0.0.1", DEFAULT_PORT))
            held.listen()
        except OSError:
            pass  # someone else listens there: just as taken
        port = default_port()
        assert port != DEFAULT_PORT and 1024 < port < 65536
