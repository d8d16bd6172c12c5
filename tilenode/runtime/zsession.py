"""The one way to open a Zenoh session: :func:`connect`.

``zenoh.open`` blocks and fails at once when no router answers. :func:`connect` opens
from :class:`~tilenode.runtime.zconfig.ZenohOptions` (the same flags and config files in
every command), retrying for ``retry_for`` s, and turns a failure into a ParamError that
names the endpoints. Agents must start in any order, so :func:`open_session` (asyncio)
retries with a jittered, capped exponential backoff until it succeeds or ``stop`` is set.
"""

from __future__ import annotations

import asyncio
import logging
import random
import time
from typing import TYPE_CHECKING

from tilenode.errors import ParamError
from tilenode.runtime.zconfig import ZenohOptions

if TYPE_CHECKING:  # imported where used: `import tilenode` works without a session
    import zenoh

log = logging.getLogger(__name__)


def put_command(session: zenoh.Session, key: str, payload: bytes) -> None:
    """Put a command or a parameter update: BLOCK, because Zenoh's default for a put (DROP)
    discards it when a queue on its way is full, and a command must not be lost."""
    import zenoh

    session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)


def connect(options: ZenohOptions, retry_for: float = 0.0) -> zenoh.Session:
    """Open a session now (blocking), retrying every 0.1 s for up to ``retry_for`` s.

    Use it as a context manager so it is always closed. A router or peer that cannot be
    reached is a :class:`~tilenode.errors.ParamError` naming the endpoints.
    """
    import zenoh

    end = time.monotonic() + retry_for
    while True:
        try:
            return zenoh.open(options.to_config())
        except zenoh.ZError as e:
            if time.monotonic() < end:
                time.sleep(0.1)
                continue
            where = ",".join(options.connect) or ",".join(options.listen) or options.mode
            raise ParamError("connect", where, "a reachable Zenoh router or peer",
                             str(e).split(" at /")[0]) from e


async def open_session(opts: ZenohOptions, stop: asyncio.Event | None = None,
                       cap: float = 2.0, attempts: int | None = None,
                       ) -> zenoh.Session | None:
    """Open a session, retrying (0.05 s doubling to ``cap`` s, ±25 % jitter); None when
    ``stop`` was set first."""
    import zenoh

    delay = 0.05
    n = 0
    while True:
        n += 1
        try:
            return await asyncio.to_thread(zenoh.open, opts.to_config())
        except zenoh.ZError as e:
            if attempts is not None and n >= attempts:
                raise
            if n == 1 or n % 10 == 0:
                log.warning("zenoh: %s; retrying", str(e).split(" at ")[0])
        wait = delay * random.uniform(0.75, 1.25)
        delay = min(cap, delay * 2)
        if stop is None:
            await asyncio.sleep(wait)
            continue
        try:
            async with asyncio.timeout(wait):
                await stop.wait()
            return None
        except TimeoutError:
            pass


async def close_session(session: zenoh.Session | None) -> None:
    """Close a session (never raises)."""
    if session is None:
        return
    try:
        await asyncio.to_thread(session.close)
    except Exception as e:  # closing must not mask the real exit path
        log.debug("zenoh close: %s", e)
