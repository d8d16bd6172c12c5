"""The one way the pure modules take their compiled twins (see docs/architecture.md, "The
compiled kernels"): a kernel module when it was built and ``TILENODE_PURE`` is not set."""

from __future__ import annotations

import importlib
import os
from types import ModuleType


def kernels(name: str) -> ModuleType | None:
    """The compiled module ``name`` (e.g. ``"tilenode.core._kernels"``), or None when it
    was not built (no compiler at install) or ``TILENODE_PURE`` is set to anything but
    ``0`` (then the Python definitions run)."""
    if os.environ.get("TILENODE_PURE", "") not in ("", "0"):
        return None
    try:
        return importlib.import_module(name)
    except ImportError:
        return None
