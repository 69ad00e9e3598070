"""A node's answers to control operations (:mod:`cambio.runtime.operations`): its parameters
listed, read and set live, and its info (``cambio param``, ``cambio node info``, the viewer).
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

from .operations import ControlOperation, GetParam, Info, ListParams, OperationError, SetParam
from .operations import parse_control as parse
from .params import Param, ParamError

if TYPE_CHECKING:
    from .node import Node


def answer(node: Node, request: object) -> dict[str, Any]:
    """The reply map to ``request`` (a received map): the operation's answer, or
    ``{"error": ...}`` naming what was wrong."""
    try:
        op = parse(request)
    except OperationError as exc:
        return {"error": str(exc)}
    return perform(node, op)


def perform(node: Node, op: ControlOperation) -> dict[str, Any]:
    declared = {p.name: p for p in node.PARAMS}
    match op:
        case ListParams():
            return {"params": {n: {"value": node.params[n], "type": p.type.__name__,
                                   "doc": p.doc, "live": p.live} for n, p in declared.items()}}
        case GetParam(name=name) | SetParam(name=name) if name not in declared:
            return {"error": f"node {node.name!r} has no parameter {name!r} "
                             f"(known: {sorted(declared)})"}
        case GetParam(name=name):
            return {"value": node.params[name]}
        case SetParam(name=name, value=value):
            return set_param(node, declared[name], value)
        case Info():
            return {"name": node.name, "type": node.node_type, "pid": os.getpid(),
                    "batch_s": node.batch_s, "publishes": node.advertised(), "subscribes": list(node.stats()),
                    "stats": node.stats(), "callback_errors": dict(node.callback_errors),
                    **node.info()}


def set_param(node: Node, param: Param, value: Any) -> dict[str, Any]:
    """Set a parameter live; a node refuses a value by raising ValueError in
    ``on_param_changed``, and the old value stays."""
    old = node.params[param.name]
    try:
        node.params[param.name] = param.coerce(value)
        node.on_param_changed(param.name, node.params[param.name])
    except Exception as exc:
        node.params[param.name] = old
        if not isinstance(exc, ValueError):
            node.log.exception("on_param_changed(%r) raised", param.name)
        if not isinstance(exc, ParamError):
            node._call(node.on_param_changed, param.name, old)
        return {"error": str(exc)}
    if not param.live:
        return {"value": node.params[param.name],
                "note": f"{param.name} takes effect at the next start of {node.name}"}
    return {"value": node.params[param.name]}
