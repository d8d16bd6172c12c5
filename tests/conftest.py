"""Shared fixtures. Every test has a timeout (pytest-timeout, see pyproject)."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import time
from pathlib import Path

import pytest


def _children() -> list[int]:
    me = str(os.getpid())
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[1] == me and fields[0] != "Z":
            try:
                cmd = (stat.parent / "cmdline").read_bytes()
            except OSError:
                continue
            if b"resource_tracker" in cmd:  # multiprocessing's shared helper, lives on
                continue
            out.append(int(stat.parent.name))
    return out


@pytest.fixture(autouse=True)
def _no_leftover_processes():
    """Fail a test that leaves a child process running."""
    before = set(_children())
    yield
    end = time.monotonic() + 5.0
    left = set(_children()) - before
    while left and time.monotonic() < end:
        time.sleep(0.05)
        left = set(_children()) - before
    assert not left, f"test left child processes running: {sorted(left)}"
