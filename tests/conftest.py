"""Shared fixtures. Every test has a timeout (pytest-timeout, see pyproject)."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")
