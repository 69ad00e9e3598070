"""The one wire format of cambio, shared by every socket.

A message on a PUB/SUB link is one ZeroMQ multipart message::

    frame 0   topic            UTF-8 bytes, e.g. b"/env/left/image" (SUB prefix-filters on it;
                               a trailing b"\\0" terminator keeps "/a" from matching "/ab")
    frame 1   body             msgpack map: {"type": SCHEMA, "fields": {...}}
    frame 2+  array payloads   one raw frame per numpy array, C order, sent with copy=False

Inside ``fields`` a numpy array is replaced by ``{"__ndarray__": i, "dtype": "<f4",
"shape": [H, W]}`` where ``i`` is the index of its payload frame (0 for frame 2). The
header (stamp, seq, frame_id, version) is the ``header`` entry of ``fields``.

Decoding checks, in order: frame count, msgpack validity, known type, schema version, every
field's type, each array's byte length against dtype × shape. Each failure raises a subclass of
:class:`~cambio.messages.base.MessageError` naming the topic and field.
"""

from __future__ import annotations

import math
from typing import Any

import msgpack
import numpy as np

from .base import (
    DecodeContext,
    FieldTypeError,
    Message,
    MessageError,
    SchemaVersionError,
    Struct,
    TruncatedMessageError,
    message_type,
    plan,
)

_ND = "__ndarray__"
MAX_ARRAY_DIMS = 8
_DTYPES: dict[str, np.dtype] = {}


def topic_frame(topic: str) -> bytes:
    """The frame 0 bytes for ``topic`` (also the SUB filter for exactly that topic)."""
    return topic.encode() + b"\0"


def topic_of(frame: bytes) -> str:
    return bytes(frame).rstrip(b"\0").decode(errors="replace")


def encode(topic: str, msg: Message) -> list[Any]:
    """Frames for ``msg`` on ``topic``; array frames are the arrays' own buffers (no copy).

    Every field is checked against its annotation on the way (the same checks as decoding), so
    a bad message raises :class:`FieldTypeError` here rather than in every receiver.
    """
    arrays: list[np.ndarray] = []
    fields = _pack_struct(msg, arrays, DecodeContext(topic), "")
    body = msgpack.packb({"type": msg.SCHEMA, "fields": fields}, use_bin_type=True,
                         default=_pack_default)
    return [topic_frame(topic), body, *arrays]


def _pack_struct(obj: Struct, arrays: list[np.ndarray], ctx: DecodeContext,
                 path: str) -> dict[str, Any]:
    out = {}
    for f in plan(type(obj)):
        where = f"{path}.{f.name}" if path else f.name
        value = f.check(getattr(obj, f.name), ctx, where)
        if value is None or f.kind == "plain":
            out[f.name] = value
        elif f.kind == "array":
            out[f.name] = _array_ref(value, arrays)
        elif f.kind == "struct":
            out[f.name] = _pack_struct(value, arrays, ctx, where)
        else:
            out[f.name] = _pack_deep(value, arrays, ctx, where)
    return out


def _pack_deep(value: Any, arrays: list[np.ndarray], ctx: DecodeContext, path: str) -> Any:
    if isinstance(value, np.ndarray):
        return _array_ref(value, arrays)
    if isinstance(value, Struct):
        return _pack_struct(value, arrays, ctx, path)
    if isinstance(value, dict):
        return {k: _pack_deep(v, arrays, ctx, f"{path}.{k}") for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_pack_deep(v, arrays, ctx, f"{path}[{i}]") for i, v in enumerate(value)]
    return value


def _array_ref(value: np.ndarray, arrays: list[np.ndarray]) -> dict[str, Any]:
    arr = value if value.flags.c_contiguous else np.ascontiguousarray(value)
    arrays.append(arr)
    return {_ND: len(arrays) - 1, "dtype": arr.dtype.str, "shape": arr.shape}


def _pack_default(value: Any) -> Any:
    """numpy scalars inside plain fields (e.g. a list of np.float64) pack as Python numbers."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot send a {type(value).__name__} in a message field")


def decode(frames: list[Any], expected: type[Message] | None = None,
           topic: str | None = None) -> tuple[str, Message]:
    """Topic and message from received frames (``bytes``, ``memoryview`` or ``zmq.Frame``).

    Arrays are read-only views on the received buffers (no copy). With ``expected``, a message
    of another type is rejected. ``topic``, when the caller already knows it from frame 0,
    saves decoding that frame again.
    """
    if topic is None:
        topic = topic_of(_buf(frames[0])) if frames else ""
    if len(frames) < 2:
        raise TruncatedMessageError(f"expected at least 2 frames, got {len(frames)}",
                                    topic=topic)
    try:
        body = msgpack.unpackb(_buf(frames[1]), raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types for bad input
        raise MessageError(f"body is not valid msgpack ({type(exc).__name__})", topic=topic) from None
    if not isinstance(body, dict) or not isinstance(body.get("type"), str) or not isinstance(
            body.get("fields"), dict):
        raise MessageError("body is not a {type, fields} map", topic=topic)
    cls = message_type(body["type"]) if expected is None else expected
    if expected is not None and body["type"] != expected.SCHEMA:
        raise FieldTypeError(f"expected message type {expected.SCHEMA}, got {body['type']!r}",
                             topic=topic, field="type")
    fields = body["fields"]
    header = fields.get("header")
    version = header.get("version") if isinstance(header, dict) else None
    if version != cls.VERSION:
        raise SchemaVersionError(f"{cls.SCHEMA} schema version {version!r} is not the supported "
                                 f"version {cls.VERSION}", topic=topic, field="header.version")
    payloads = frames[2:]
    used: set[int] = set()
    ctx = DecodeContext(topic, lambda ref, path: _array(ref, payloads, used, topic, path))
    msg = cls.from_fields(fields, ctx=ctx)
    if len(used) != len(payloads):
        raise TruncatedMessageError(f"{len(payloads) - len(used)} array frame(s) not referenced",
                                    topic=topic)
    return topic, msg  # type: ignore[return-value]


def _buf(frame: Any) -> memoryview:
    if hasattr(frame, "buffer"):
        return frame.buffer
    return memoryview(frame)


def _array(ref: dict, payloads: list[Any], used: set[int], topic: str, path: str) -> np.ndarray:
    index, dtype, shape = ref.get(_ND), ref.get("dtype"), ref.get("shape")
    if not isinstance(index, int) or not isinstance(dtype, str) or not isinstance(shape, list):
        raise FieldTypeError("malformed array reference", topic=topic, field=path)
    if not (0 <= index < len(payloads)):
        raise TruncatedMessageError(f"array frame {index} missing ({len(payloads)} sent)",
                                    topic=topic, field=path)
    if index in used:
        raise FieldTypeError(f"array frame {index} referenced twice", topic=topic, field=path)
    dt = _DTYPES.get(dtype)
    if dt is None:
        try:
            dt = np.dtype(dtype)
        except TypeError:
            raise FieldTypeError(f"unknown dtype {dtype!r}", topic=topic, field=path) from None
        if len(_DTYPES) < 64:
            _DTYPES[dtype] = dt
    if dt.hasobject or len(shape) > MAX_ARRAY_DIMS or not all(
            isinstance(n, int) and n >= 0 for n in shape):
        raise FieldTypeError(f"bad array dtype/shape {dtype} {shape}", topic=topic, field=path)
    buf = _buf(payloads[index])
    expected = dt.itemsize * math.prod(shape)
    if buf.nbytes != expected:
        raise TruncatedMessageError(f"array frame holds {buf.nbytes} bytes, {dtype}×{shape} needs "
                                    f"{expected}", topic=topic, field=path)
    used.add(index)
    return np.frombuffer(buf, dtype=dt).reshape(shape)
