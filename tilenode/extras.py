"""Optional dependencies: which extra installs each one, and a one-line error when missing.

The core install (``pip install -e .``) is what a tile host and ``sim demo`` need.
Physics, plotting, recording, Foxglove, the camera tracker and progress bars are
extras; every command imports them inside the function that needs them, so a host
without them never loads them. :func:`require` turns a missing one into :class:`MissingExtra`, which
the command lines print as one line naming the extra to install.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from tilenode.errors import TileError

#: Top-level module → (distribution, extra that installs it).
EXTRAS: dict[str, tuple[str, str]] = {
    "mujoco": ("mujoco", "objects"),
    "matplotlib": ("matplotlib", "plots"),
    "mcap": ("mcap", "record"),
    "foxglove": ("foxglove-sdk", "foxglove"),
    "tqdm": ("tqdm", "progress"),
    "cv2": ("opencv-python-headless", "tracker"),
}


class MissingExtra(TileError, ImportError):
    """An optional dependency is not installed; the message names the extra."""

    def __init__(self, modules: list[str]) -> None:
        self.modules = modules
        extras = sorted({EXTRAS[m][1] for m in modules if m in EXTRAS})
        dists = [EXTRAS[m][0] if m in EXTRAS else m for m in modules]
        names = " and ".join(dists)
        verb = "is" if len(dists) == 1 else "are"
        super().__init__(f"{names} {verb} not installed: pip install -e \".[{','.join(extras)}]\"")


def hint(exc: BaseException) -> MissingExtra | None:
    """The :class:`MissingExtra` for an ImportError of an optional module, else None."""
    if isinstance(exc, MissingExtra):
        return exc
    name = getattr(exc, "name", None) or ""
    root = name.split(".")[0]
    return MissingExtra([root]) if isinstance(exc, ImportError) and root in EXTRAS else None


def require(*modules: str) -> list[ModuleType]:
    """Import ``modules`` (top-level names in :data:`EXTRAS`), or raise MissingExtra.

    Every missing module is named at once, so a command that needs two extras says so
    in one message (``mcap and matplotlib are not installed: pip install -e
    ".[plots,record]"``).
    """
    found: list[ModuleType] = []
    missing: list[str] = []
    for m in modules:
        try:
            found.append(importlib.import_module(m))
        except ImportError:
            missing.append(m)
    if missing:
        raise MissingExtra(missing)
    return found


def available(module: str) -> bool:
    """True when ``module`` imports (for features that are shown only when installed)."""
    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True
