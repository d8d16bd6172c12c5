"""JSON schemas for the recorded channels, generated from the wire message types.

Each MCAP channel is one Zenoh key; keys of the same kind share a schema
(``dms.TileState`` for every ``<prefix>/tile/<id>/state`` …), made with
:func:`msgspec.json.schema` from :mod:`tilenode.wire.messages`, so a field
added to a message is in the schema too. They describe, they do not reject
extra fields, so a newer runtime's messages still record. A recording is
JSON, where a NaN (a pose while the legs are unknown) is written as null: a
float that may be NaN is therefore "number or null" here.
"""

from __future__ import annotations

import functools
import json
import re
from typing import Any

from tilenode.wire import messages as m

#: Schema name → the message type recorded under it.
TYPES: dict[str, Any] = {
    "dms.TileState": m.TileState,
    "dms.Clock": m.Clock,
    "dms.Pattern": m.PatternMessage,
    "dms.PatternError": m.PatternError,
    "dms.Link": m.LinkShare,
    "dms.TileCmd": m.Command,
    "dms.Arm": m.Command,
    "dms.Roster": m.Roster,
    "dms.ObjectPose": m.ObjectPose,
    "dms.ObjectGoal": m.ObjectGoal,
    "dms.SteerStatus": m.SteerStatus,
    "dms.WorldStatus": m.WorldStatus,
    "dms.WorldLegs": m.WorldLegs,
    "dms.WorldCmd": m.WorldCommand,
}

#: Channels that carry no message type of their own.
_OTHER: dict[str, dict[str, Any]] = {
    "dms.PatternSet": {"title": "partial pattern update (parameter names → values, "
                                "optionally preset and kind)", "type": "object"},
    "dms.Any": {"title": "any decoded payload (JSON value)"},
    "dms.Raw": {"title": "undecodable payload", "type": "object",
                "properties": {"raw_base64": {"type": "string"}}},
}

_RULES: list[tuple[re.Pattern[str], str]] = [
    (re.compile(r"tile/[^/]+/state"), "dms.TileState"),
    (re.compile(r"tile/[^/]+/cmd"), "dms.TileCmd"),
    (re.compile(r"clock"), "dms.Clock"),
    (re.compile(r"pattern"), "dms.Pattern"),
    (re.compile(r"pattern/set"), "dms.PatternSet"),
    (re.compile(r"pattern/error"), "dms.PatternError"),
    (re.compile(r"link/-?\d+/-?\d+/[NESW]"), "dms.Link"),
    (re.compile(r"arm"), "dms.Arm"),
    (re.compile(r"coordinator/roster"), "dms.Roster"),
    (re.compile(r"object/[^/]+/pose"), "dms.ObjectPose"),
    (re.compile(r"object/[^/]+/goal"), "dms.ObjectGoal"),
    (re.compile(r"object/[^/]+/steer"), "dms.SteerStatus"),
    (re.compile(r"world/status"), "dms.WorldStatus"),
    (re.compile(r"world/tile/[^/]+/legs"), "dms.WorldLegs"),
    (re.compile(r"world/tile/[^/]+/cmd"), "dms.WorldCmd"),
]


def _nan_as_null(node: Any) -> Any:
    """A float without bounds may be NaN, which JSON records as null."""
    if isinstance(node, list):
        return [_nan_as_null(x) for x in node]
    if not isinstance(node, dict):
        return node
    out = {k: _nan_as_null(v) for k, v in node.items()}
    if out.get("type") == "number" and "minimum" not in out and "maximum" not in out:
        out["type"] = ["number", "null"]
    return out


def schema(name: str) -> dict[str, Any]:
    """The JSON Schema document for ``name`` (draft 2020-12)."""
    if name in _OTHER:
        return {"$schema": "https://json-schema.org/draft/2020-12/schema", **_OTHER[name]}
    doc = _nan_as_null(m.json_schema(TYPES[name]))
    defs = doc.get("$defs", {})
    ref = doc.get("$ref", "")
    # the message itself at the top (a viewer reads its fields there), its parts in $defs
    root = defs[ref.rsplit("/", 1)[-1]] if ref.startswith("#/$defs/") else \
        {k: v for k, v in doc.items() if k != "$defs"}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **root,
            "$defs": defs}


def names() -> list[str]:
    """Every schema name."""
    return [*TYPES, *_OTHER]


def schema_name(key: str, prefix: str) -> str:
    """Schema name for ``key`` (``dms.Any`` for keys outside the known space)."""
    rest = key[len(prefix) + 1:] if key.startswith(prefix + "/") else None
    if rest is not None:
        for rx, name in _RULES:
            if rx.fullmatch(rest):
                return name
    return "dms.Any"


@functools.cache
def schema_bytes(name: str) -> bytes:
    """:func:`schema` of ``name`` as UTF-8 JSON."""
    return json.dumps(schema(name), separators=(",", ":")).encode()


def tile_id_of(key: str, prefix: str) -> str | None:
    """``"3"`` for ``<prefix>/tile/3/state``, else None."""
    match = re.fullmatch(re.escape(prefix) + r"/tile/([^/]+)/state", key)
    return match.group(1) if match else None
