"""The node runtime: nodes as OS processes exchanging typed messages over ZeroMQ."""

from .client import GraphClient
from .node import KeepAll, Latest, Node, QueuePolicy, master_endpoint
from .params import NodeTypeError, Param, ParamError, resolve_node_class, resolve_params
from .registry import Registry

__all__ = [
    "GraphClient", "KeepAll", "Latest", "Node", "NodeTypeError", "Param", "ParamError",
    "QueuePolicy", "Registry", "master_endpoint", "resolve_node_class", "resolve_params",
]
