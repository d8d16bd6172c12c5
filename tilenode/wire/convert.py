"""Encode and decode typed messages; turn msgspec's validation errors into ParamError.

MessagePack out; MessagePack or JSON in, detected and limited exactly as
:func:`tilenode.wire.codec.decode` does (size limit, NaN/Infinity rejected).
Decoders are built once per type and cached.
"""

from __future__ import annotations

import functools
import math
import re
import sys
from typing import Any, TypeVar, overload

import msgspec
import msgspec.inspect as mi

from tilenode.errors import ParamError
from tilenode.wire import codec

T = TypeVar("T")

_ENCODER = msgspec.msgpack.Encoder()
_JSON_ENCODER = msgspec.json.Encoder()
_MSGPACK: dict[Any, msgspec.msgpack.Decoder[Any]] = {}
_JSON: dict[Any, msgspec.json.Decoder[Any]] = {}
#: first bytes of a msgpack map: fixmap, map16, map32
_MAP_HEADS = frozenset(range(0x80, 0x90)) | {0xDE, 0xDF}
_PATH = re.compile(r"^(.*?)(?: - at `\$(.*)`)?$", re.S)
_TOKEN = re.compile(r"\.([A-Za-z_][A-Za-z0-9_]*)|\[(\d+|\.\.\.)\]")


def encode(msg: Any) -> bytes:
    """MessagePack bytes of ``msg`` (a message struct, or plain data)."""
    try:
        return _ENCODER.encode(msg)
    except (OverflowError, TypeError, ValueError) as e:  # e.g. an int beyond 64 bits
        raise ParamError(type(msg).__name__, "not encodable", "msgpack-encodable values",
                         str(e)) from e


def encode_json(msg: Any) -> bytes:
    """JSON bytes of ``msg`` (NaN and ±inf become null), for files people read."""
    return _JSON_ENCODER.encode(msg)


def _decoder(cls: Any) -> msgspec.msgpack.Decoder[Any]:
    dec = _MSGPACK.get(cls)
    if dec is None:
        dec = _MSGPACK[cls] = msgspec.msgpack.Decoder(cls)
        _JSON[cls] = msgspec.json.Decoder(cls)
    return dec


Payload = bytes | bytearray | memoryview


@overload
def decode(cls: type[T], payload: Payload) -> T: ...
@overload
def decode(cls: Any, payload: Payload) -> Any: ...  # a union of message types
def decode(cls: Any, payload: Payload) -> Any:
    """Decode ``payload`` (msgpack map, or JSON object text) into message type ``cls``.

    Raises :class:`ParamError` naming the field, its value and what is allowed.
    """
    if payload and len(payload) <= codec.MAX_PAYLOAD and 0x80 <= payload[0] <= 0x8F:
        # the hot path: a small msgpack map, as every tile sends
        try:
            return (_MSGPACK.get(cls) or _decoder(cls)).decode(payload)
        except msgspec.ValidationError as e:
            raise _param_error(cls, e, lambda: codec.decode(bytes(payload))) from None
        except msgspec.DecodeError:
            pass  # not msgpack after all: the general path says why
    return _decode_general(cls, bytes(payload))


def _decode_general(cls: Any, data: bytes) -> Any:
    if len(data) > codec.MAX_PAYLOAD:
        raise ParamError("payload", f"{len(data)} bytes", f"at most {codec.MAX_PAYLOAD} bytes")
    if not data:
        raise ParamError("payload", "empty", "a JSON object or a msgpack map")
    head = data.lstrip()[:1]
    if head == b"{":
        _decoder(cls)
        dec: Any = _JSON[cls]
    elif data[0] in _MAP_HEADS:
        dec = _decoder(cls)
    else:  # a JSON or msgpack value that is not a map (or no value at all)
        obj = codec.decode(data)  # raises ParamError for what does not decode
        raise ParamError("payload", type(obj).__name__, "a JSON object or msgpack map")
    try:
        return dec.decode(data)
    except msgspec.ValidationError as e:
        raise _param_error(cls, e, lambda: codec.decode(data)) from None
    except msgspec.DecodeError as e:
        codec.decode(data)  # the codec's error for what it rejects (NaN, bad syntax, …)
        raise ParamError("payload", codec.preview(data), "valid JSON or msgpack",
                         str(e)) from None


@overload
def convert(cls: type[T], obj: Any) -> T: ...
@overload
def convert(cls: Any, obj: Any) -> Any: ...  # a union of message types
def convert(cls: Any, obj: Any) -> Any:
    """Build message type ``cls`` from plain data (a dict from a recording, say), validated.

    Raises :class:`ParamError` as :func:`decode` does.
    """
    try:
        return msgspec.convert(obj, cls)
    except msgspec.ValidationError as e:
        raise _param_error(cls, e, lambda: obj) from None


@overload
def from_recorded(cls: type[T], value: Any) -> T: ...
@overload
def from_recorded(cls: Any, value: Any) -> Any: ...  # a union of message types
def from_recorded(cls: Any, value: Any) -> Any:
    """Build message type ``cls`` from a message as a recording stores it, validated.

    Recordings are JSON, where NaN (a pose while the legs are unknown) was written as
    null: a null where ``cls`` has a float that may not be null reads as NaN again.
    Raises :class:`ParamError` as :func:`decode` does.
    """
    return convert(cls, _denull(_info(cls), value))


@overload
def read_as(cls: type[T], value: Any) -> T | None: ...
@overload
def read_as(cls: Any, value: Any) -> Any: ...  # a union of message types
def read_as(cls: Any, value: Any) -> Any:
    """``value`` as message type ``cls``: the message itself, a map (from the wire or a
    recording, see :func:`from_recorded`) converted, or None when it does not fit."""
    if isinstance(value, cls):
        return value
    try:
        return from_recorded(cls, value)
    except ParamError:
        return None


@functools.cache
def _info(cls: Any) -> Any:
    return mi.type_info(cls)


def _denull(info: Any, v: Any) -> Any:
    while isinstance(info, mi.Metadata):
        info = info.type
    if v is None:
        return math.nan if isinstance(info, mi.FloatType) else None
    if isinstance(info, mi.UnionType):
        member = _member(info, v)
        return v if member is None else _denull(member, v)
    if isinstance(v, dict):
        if isinstance(info, mi.StructType):
            fields = {f.encode_name: f.type for f in info.fields}
            return {k: _denull(fields[k], x) if k in fields else x for k, x in v.items()}
        if isinstance(info, mi.DictType):
            return {k: _denull(info.value_type, x) for k, x in v.items()}
    elif isinstance(v, list):
        if isinstance(info, mi.TupleType) and len(v) == len(info.item_types):
            return [_denull(t, x) for t, x in zip(info.item_types, v, strict=True)]
        if isinstance(info, (mi.ListType, mi.VarTupleType)):
            return [_denull(info.item_type, x) for x in v]
    return v


_DICTS = (mi.DictType,)
_ARRAYS = (mi.TupleType, mi.ListType, mi.VarTupleType)


def _member(info: Any, v: Any) -> Any:
    """The member of a union that a container value ``v`` would decode as."""
    for t in info.types:
        base = t.type if isinstance(t, mi.Metadata) else t
        if isinstance(v, dict) and isinstance(base, mi.StructType):
            tag = base.tag_field
            if tag is None or v.get(tag) == base.tag:
                return base
        elif isinstance(base, _DICTS if isinstance(v, dict) else _ARRAYS):
            return base
    return None


def json_schema(cls: Any) -> dict[str, Any]:
    """The JSON Schema of message type ``cls`` (``$defs`` inline)."""
    return msgspec.json.schema(cls)


# ----- errors ---------------------------------------------------------------
def _param_error(cls: Any, e: msgspec.ValidationError, plain: Any) -> ParamError:
    """ParamError for a validation error of ``cls``; ``plain()`` gives the untyped payload."""
    text, path = _PATH.match(str(e)).groups()  # type: ignore[union-attr]
    tokens = [name if name else (int(i) if i.isdigit() else i)
              for name, i in _TOKEN.findall(path or "")]
    prefix = _field(tokens)
    cause = e.__cause__
    if isinstance(cause, ParamError):  # raised by a struct's own check
        field = f"{prefix}.{cause.field}" if prefix else cause.field
        return ParamError(field, cause.value, cause.allowed, cause.reason)
    missing = re.match(r"Object missing required field `(\w+)`", text)
    if missing:
        tokens.append(missing.group(1))
        return ParamError(_field(tokens), "missing", "required: " +
                          _describe(_type_at(cls, tokens)))
    if not tokens and text.startswith("Expected `object`"):
        got = text.rsplit("`", 2)[-2] if text.count("`") >= 4 else "value"
        return ParamError("payload", got, "a JSON object or msgpack map")
    try:
        value = _value_at(plain(), tokens)
    except (ParamError, LookupError, TypeError):
        value = "?"
    return ParamError(prefix or "payload", value, _describe(_type_at(cls, tokens)),
                      text.replace("`", ""))


def _field(tokens: list[Any]) -> str:
    out = ""
    for tok in tokens:
        out += f"[{tok}]" if isinstance(tok, int) or tok == "..." else \
            (f".{tok}" if out else tok)
    return out


def _value_at(obj: Any, tokens: list[Any]) -> Any:
    for tok in tokens:
        if tok == "...":
            return obj
        obj = obj[tok]
    return obj


def _type_at(cls: Any, tokens: list[Any]) -> mi.Type | None:
    info: Any = mi.type_info(cls)
    for tok in tokens:
        info = _child(info, tok)
        if info is None:
            return None
    return info


def _child(info: Any, tok: Any) -> Any:
    if isinstance(info, mi.Metadata):
        return _child(info.type, tok)
    if isinstance(info, mi.UnionType):
        for t in info.types:
            c = _child(t, tok)
            if c is not None:
                return c
        return None
    if isinstance(info, mi.StructType) and isinstance(tok, str):
        return next((f.type for f in info.fields if f.encode_name == tok), None)
    if isinstance(info, mi.TupleType) and isinstance(tok, int):
        return info.item_types[tok] if tok < len(info.item_types) else None
    if isinstance(info, (mi.ListType, mi.VarTupleType, mi.SetType)):
        return info.item_type
    if isinstance(info, mi.DictType):
        return info.key_type if tok == "..." else info.value_type
    return None


def _describe(info: Any) -> str:
    """What a value of type ``info`` may be, in words."""
    if info is None:
        return "see the message type"
    if isinstance(info, mi.Metadata):
        return _describe(info.type)
    if isinstance(info, mi.UnionType):
        parts = [_describe(t) for t in info.types if not isinstance(t, mi.NoneType)]
        none = any(isinstance(t, mi.NoneType) for t in info.types)
        return " or ".join(parts + (["null"] if none else []))
    if isinstance(info, mi.LiteralType):
        return "one of " + ", ".join(str(v) for v in info.values)
    if isinstance(info, mi.FloatType):
        if info.ge == -sys.float_info.max and info.le == sys.float_info.max:
            return "a finite number"
        return "a number" + _bounds(info)
    if isinstance(info, mi.IntType):
        return "an integer" + _bounds(info)
    if isinstance(info, mi.BoolType):
        return "true or false"
    if isinstance(info, mi.StrType):
        return "a string"
    if isinstance(info, mi.TupleType):
        items = {_describe(t) for t in info.item_types}
        what = items.pop() if len(items) == 1 else ", ".join(_describe(t) for t in info.item_types)
        return f"an array of exactly {len(info.item_types)} ({what})"
    if isinstance(info, (mi.ListType, mi.VarTupleType)):
        lo, hi = info.min_length, info.max_length
        size = f"exactly {lo} " if lo is not None and lo == hi else \
            "".join(f"{w} {n} " for w, n in (("at least", lo), ("at most", hi)) if n is not None)
        return f"an array of {size}({_describe(info.item_type)})"
    if isinstance(info, mi.DictType):
        return f"a map of {_describe(info.value_type)}"
    if isinstance(info, mi.StructType):
        return f"a map ({info.cls.__name__})"
    return type(info).__name__.removesuffix("Type").lower()


def _bounds(info: Any) -> str:
    parts = [f"{op} {v}" for op, v in ((">=", info.ge), (">", info.gt), ("<=", info.le),
                                        ("<", info.lt)) if v is not None]
    return (" " + " and ".join(parts)) if parts else ""
