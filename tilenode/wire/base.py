"""The base of every typed wire message and the field types they share (units: s, rad, mm).

:class:`Message` and the aliases below are what :mod:`tilenode.wire.messages` (the tiles'
and the coordinator's messages) and :mod:`tilenode.wire.objects` (the world's and the
objects') build on; both are read through :mod:`tilenode.wire.messages`.
"""

from __future__ import annotations

import sys
from typing import Annotated, Any, Literal, get_args

import msgspec
from msgspec import UNSET, Meta, Struct

#: A finite float (NaN and ±inf are rejected; an int is accepted and becomes a float).
Finite = Annotated[float, Meta(ge=-sys.float_info.max, le=sys.float_info.max)]
_THREE = Meta(min_length=3, max_length=3)
#: A pose ``[delta (rad), phi (rad), r (mm)]`` of any floats (NaN while unknown).
Pose = Annotated[list[float], _THREE]
#: A pose ``[delta (rad), phi (rad), r (mm)]`` of finite floats.
FinitePose = Annotated[list[Finite], _THREE]
#: Three leg values (θ in rad, or speeds in rad/s), one per leg.
Legs = Annotated[list[float], _THREE]
#: A grid index ``[i, j]`` (i along x/east, j along y/north).
GridIndex = Annotated[list[int], Meta(min_length=2, max_length=2)]
#: The control modes of a tile (the same as :data:`tilenode.node.control.MODES`).
Mode = Literal["starting", "inactive", "active", "hold", "fault"]
MODES: tuple[str, ...] = get_args(Mode)
#: Command operations.
Op = Literal["arm", "disarm", "hold", "forward"]
OPS: tuple[str, ...] = get_args(Op)
#: A link direction (port) of a tile.
Direction = Literal["N", "E", "S", "W"]
Version = Annotated[int, Meta(ge=0, le=2**63 - 1)]


def describe(text: str) -> Meta:
    """A field's description (it goes into the JSON Schema)."""
    return Meta(description=text)


class Message(Struct, frozen=True):
    """Base of every message: read access by field name as well as by attribute.

    ``msg["mode"]`` and ``msg.get("k")`` read as on the dict payloads, so code
    written against those keeps working on the typed messages; a field that is
    ``UNSET`` (not sent) reads as missing.
    """

    def __getitem__(self, name: str) -> Any:
        if name in self.__struct_fields__:
            value = getattr(self, name)
            if value is not UNSET:
                return value
        elif name == self.__struct_config__.tag_field:
            return self.__struct_config__.tag
        raise KeyError(name)

    def get(self, name: str, default: Any = None) -> Any:
        """The field ``name``, or ``default`` when the message has none."""
        try:
            return self[name]
        except KeyError:
            return default

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self.get(name, UNSET) is not UNSET

    def keys(self) -> list[str]:
        """Field names as on the wire (the tag first, for a tagged message)."""
        tag = self.__struct_config__.tag_field
        return ([tag] if tag else []) + [f for f in self.__struct_fields__
                                         if getattr(self, f) is not UNSET]

    def items(self) -> list[tuple[str, Any]]:
        """(name, value) pairs as on the wire."""
        return [(k, self[k]) for k in self.keys()]

    def to_dict(self) -> dict[str, Any]:
        """Plain data (dicts, lists, str, numbers, None), as a dict payload would be."""
        return msgspec.to_builtins(self)
