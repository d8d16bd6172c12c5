"""The one way the simulators load MuJoCo.

:func:`load` imports ``mujoco`` and, unless the user set a handler of their own, sends
MuJoCo's warnings to this module's logger (DEBUG) instead of its default, which appends
them to ``MUJOCO_LOG.TXT`` in the working directory: the simulators report an unstable
step themselves (``info["unstable_at"]`` of :mod:`sim.objects.physics`).
"""

from __future__ import annotations

import logging
from types import ModuleType

log = logging.getLogger(__name__)


def _warning(message: str) -> None:
    log.debug("mujoco: %s", message)


def load() -> ModuleType:
    """The ``mujoco`` module, its warnings sent to the log (once per process)."""
    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_warning)
    return mujoco
