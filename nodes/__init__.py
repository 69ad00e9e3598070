"""The node types of cambio, one per file. Launch files name them by the keys of NODE_TYPES;
a user's own node is named ``package.module:ClassName``; :func:`resolve_node_class` finds the
class for either."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from cambio.configuration import ConfigurationError

if TYPE_CHECKING:
    from cambio.runtime import Node

NODE_TYPES = {
    "demo_counter": "cambio.nodes.demo:CounterTalker",
    "demo_array": "cambio.nodes.demo:ArrayTalker",
    "demo_listener": "cambio.nodes.demo:Listener",
    "environment": "cambio.nodes.environment:EnvironmentNode",
    "eyes": "cambio.nodes.eyes:EyesNode",
    "perception": "cambio.nodes.perception:PerceptionNode",
    "control": "cambio.nodes.control:ControlNode",
    "decision": "cambio.nodes.decision:DecisionNode",
    "floor": "cambio.nodes.floor:FloorNode",
    "navigation": "cambio.nodes.navigation:NavigationNode",
    "recorder": "cambio.nodes.recorder:RecorderNode",
    "player": "cambio.nodes.player:PlayerNode",
    "foxglove": "cambio.nodes.foxglove_bridge:FoxgloveBridgeNode",
    "viewer": "cambio.nodes.viewer:ViewerNode",
    "camera": "cambio.nodes.camera:CameraNode",
}


class NodeTypeError(ConfigurationError):
    """A node type that names no importable node class."""


def resolve_node_class(type_name: str) -> type[Node]:
    """The class for a node type: a key of :data:`NODE_TYPES` or ``"module:Class"`` (imported
    only now, so that reading the table costs no node's imports)."""
    target = NODE_TYPES.get(type_name, type_name)
    if ":" not in target:
        raise NodeTypeError(f"unknown node type {type_name!r} (known: {sorted(NODE_TYPES)}, or "
                            "'package.module:Class')")
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise NodeTypeError(f"node type {type_name!r}: cannot import {module_name} ({exc})") from exc
    cls = getattr(module, attr, None)
    if not isinstance(cls, type):
        raise NodeTypeError(f"node type {type_name!r}: {module_name} has no class {attr!r}")
    return cls
