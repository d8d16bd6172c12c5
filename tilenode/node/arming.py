"""An operator's arm request, from its arrival to its answer. Pure, no clocks inside.

An arm asks a tile to start moving. The tile may not be ready yet (a neighbour missing or
unsteady, no pattern, the clock still settling), so the request waits, for at most
``wait`` s, and is answered in every state message (``arm``):

* ``pending`` (with why the tile is not ready), while it waits;
* ``armed``, once the tile is ready;
* ``refused`` (with why), when its wait is over, or when a hold comes first;
* ``disarmed``, when a disarm comes.

Only the node's own keys for the operator reach :meth:`ArmRequest.request`: a neighbour may
never arm a tile (:data:`tilenode.node.node.FROM_NEIGHBOURS`).
"""

from __future__ import annotations

from typing import Final

from tilenode.wire.messages import ArmAnswer

#: what :meth:`ArmRequest.update` found
ARMED: Final = "armed"
PENDING: Final = "pending"
REFUSED: Final = "refused"


class ArmRequest:
    """The latest arm request of one tile and its answer. ``wait`` is how long (s) a request
    waits for the tile to be ready."""

    __slots__ = ("_pending", "answer", "wait")

    def __init__(self, wait: float) -> None:
        self.wait = wait
        self._pending: tuple[str | int | None, float] | None = None  # (id, until local s)
        #: the answer to the latest request (None: no request yet)
        self.answer: ArmAnswer | None = None

    @property
    def pending(self) -> bool:
        """Whether a request waits for the tile to be ready."""
        return self._pending is not None

    def request(self, rid: str | int | None, now: float) -> None:
        """A request ``rid`` arrived at local ``now`` (s); it replaces any pending one."""
        self._pending = (rid, now + self.wait)

    def update(self, now: float, ready: bool, why: str) -> str:
        """Answer the pending request at local ``now`` (s), given whether the tile is
        ``ready`` (and ``why`` not). Returns :data:`ARMED` (the caller arms the tile now),
        :data:`REFUSED` (its wait is over) or :data:`PENDING`."""
        assert self._pending is not None
        rid, until = self._pending
        if ready:
            self._pending = None
            self.answer = ArmAnswer(id=rid, result=ARMED)
            return ARMED
        if now >= until:
            self._pending = None
            self.answer = ArmAnswer(id=rid, result=REFUSED, reason=why)
            return REFUSED
        a = self.answer
        if a is None or a.id != rid or a.reason != why:  # a new answer only when it changes
            self.answer = ArmAnswer(id=rid, result=PENDING, reason=why)
        return PENDING

    def cancel(self, why: str) -> bool:
        """Refuse the pending request for ``why``; False if none was pending."""
        if self._pending is None:
            return False
        rid, _ = self._pending
        self._pending = None
        self.answer = ArmAnswer(id=rid, result=REFUSED, reason=why)
        return True

    def disarmed(self, rid: str | int | None) -> None:
        """A disarm ``rid`` came: any pending request is dropped."""
        self._pending = None
        self.answer = ArmAnswer(id=rid, result="disarmed")
