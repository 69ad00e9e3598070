"""The graph's request protocol as typed operations: one dataclass per ``op``.

Requests travel as msgpack maps ``{"op": NAME, field: value, ...}`` (:func:`to_wire`); a
server turns a received map back into its operation with :func:`parse_registry` or
:func:`parse_control`, which check the op and every field's type and raise
:class:`OperationError` naming what was wrong. Replies stay maps (``{"error": ...}`` on
failure). Two servers speak it:

- the registry (:class:`Register`, :class:`Heartbeat`, :class:`Unregister`,
  :class:`ListNodes`; see :mod:`cambio.runtime.registry` for what each does);
- every node's control socket (:class:`ListParams`, :class:`GetParam`, :class:`SetParam`,
  :class:`Info`): ``cambio param``, ``cambio node info``, the viewer.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, ClassVar, cast

import zmq

from . import transport


class OperationError(ValueError):
    """A request map that is no operation the server knows, or whose fields are wrong."""


@dataclasses.dataclass(frozen=True)
class Register:
    """Add ``node`` (a registry entry, checked by the registry) to the graph, or update the
    entry of the same process."""

    OP: ClassVar[str] = "register"
    node: Any


@dataclasses.dataclass(frozen=True)
class Heartbeat:
    """Node ``name`` of process ``pid`` is alive; ``retain``: state to keep across a crash;
    ``callback_errors``: how many times its callbacks have raised (None: never)."""

    OP: ClassVar[str] = "heartbeat"
    name: str
    pid: int
    retain: dict[str, Any] | None = None
    callback_errors: int | None = None


@dataclasses.dataclass(frozen=True)
class Unregister:
    """Remove node ``name`` if process ``pid`` holds it (None: whoever holds it)."""

    OP: ClassVar[str] = "unregister"
    name: str
    pid: int | None = None


@dataclasses.dataclass(frozen=True)
class ListNodes:
    """The registry's table and its events endpoint."""

    OP: ClassVar[str] = "list"


@dataclasses.dataclass(frozen=True)
class ListParams:
    """A node's parameters: value, type, doc and whether each can change live."""

    OP: ClassVar[str] = "list_params"


@dataclasses.dataclass(frozen=True)
class GetParam:
    OP: ClassVar[str] = "get_param"
    name: str


@dataclasses.dataclass(frozen=True)
class SetParam:
    """Set parameter ``name`` to ``value`` (coerced to its type; the node may refuse it)."""

    OP: ClassVar[str] = "set_param"
    name: str
    value: Any


@dataclasses.dataclass(frozen=True)
class Info:
    """A node's name, type, pid, topics and per-topic statistics, and what the node adds
    (:meth:`cambio.runtime.Node.info`)."""

    OP: ClassVar[str] = "info"


RegistryOperation = Register | Heartbeat | Unregister | ListNodes
ControlOperation = ListParams | GetParam | SetParam | Info
Operation = RegistryOperation | ControlOperation
REGISTRY_OPERATIONS: dict[str, type[RegistryOperation]] = {
    c.OP: c for c in (Register, Heartbeat, Unregister, ListNodes)}
CONTROL_OPERATIONS: dict[str, type[ControlOperation]] = {
    c.OP: c for c in (ListParams, GetParam, SetParam, Info)}


def to_wire(op: Operation) -> dict[str, Any]:
    """The request map of ``op``; optional fields left at None are left out."""
    wire: dict[str, Any] = {"op": op.OP}
    for field in dataclasses.fields(op):
        value = getattr(op, field.name)
        if value is not None or field.default is dataclasses.MISSING:
            wire[field.name] = value
    return wire


def parse_registry(request: object) -> RegistryOperation:
    """The registry operation ``request`` (a received map) asks for; OperationError if none."""
    return cast(RegistryOperation, _parse(request, REGISTRY_OPERATIONS))


def parse_control(request: object) -> ControlOperation:
    """The node control operation ``request`` asks for; OperationError if none."""
    return cast(ControlOperation, _parse(request, CONTROL_OPERATIONS))


def request(ctx: zmq.Context, endpoint: str, op: Operation, timeout_s: float = 2.0,
            server_key: bytes | str | None = None) -> dict[str, Any]:
    """Send ``op`` to ``endpoint`` and return the reply map (:func:`transport.request`)."""
    return transport.request(ctx, endpoint, to_wire(op), timeout_s, server_key=server_key)


def _parse(request: object, accepted: dict[str, type[RegistryOperation]]
           | dict[str, type[ControlOperation]]) -> Operation:
    if not isinstance(request, dict):
        raise OperationError(f"expected a map with an 'op', got {type(request).__name__}")
    name = request.get("op")
    cls = accepted.get(name) if isinstance(name, str) else None
    if cls is None:
        raise OperationError(f"unknown op {str(name)[:80]!r} (known: {', '.join(accepted)})")
    hints = _hints(cls)
    values = {}
    for field in dataclasses.fields(cls):
        if field.name not in request:
            if field.default is dataclasses.MISSING:
                raise OperationError(f"{name}: missing field {field.name!r}")
            continue
        value = request[field.name]
        if not _accepts(hints[field.name], value):
            raise OperationError(f"{name}: field {field.name!r}: expected "
                                 f"{_type_name(hints[field.name])}, got {type(value).__name__}")
        values[field.name] = value
    return cast(Operation, cls(**values))


_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    """The resolved field annotations of an operation type, resolved once: resolving them
    costs tens of microseconds, and the registry parses every heartbeat of every node."""
    hints = _HINTS.get(cls)
    if hints is None:
        hints = _HINTS[cls] = typing.get_type_hints(cls)
    return hints


def _accepts(hint: Any, value: object) -> bool:
    if hint is Any:
        return True
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        return any(_accepts(arg, value) for arg in typing.get_args(hint))
    if hint is type(None):
        return value is None
    cls = typing.get_origin(hint) or hint
    if cls is int and isinstance(value, bool):
        return False
    return isinstance(value, cls)


def _type_name(hint: Any) -> str:
    return str(hint).replace("typing.", "") if not isinstance(hint, type) else hint.__name__
