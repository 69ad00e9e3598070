"""The node runtime: nodes as OS processes exchanging typed messages over ZeroMQ."""

from .client import GraphClient
from .node import Node, master_endpoint
from .operations import GetParam, Info, ListParams, OperationError, SetParam
from .params import Param, ParamError, resolve_params
from .registry import Registry
from .wiring import ANY, KeepAll, Latest, Pub, QueuePolicy, Sub, WiringError

__all__ = [
    "ANY", "GetParam", "GraphClient", "Info", "KeepAll", "Latest", "ListParams", "Node",
    "OperationError", "Param", "ParamError", "Pub", "QueuePolicy", "Registry", "SetParam",
    "Sub", "WiringError", "master_endpoint", "resolve_params",
]
