"""What a node publishes and subscribes, declared as data on its class.

A node class lists its publications in ``PUBLISHES`` and its subscriptions in ``SUBSCRIBES``
(topic names as the node writes them, before remaps and namespaces). ``Node.start`` advertises
every declared publication with a fixed topic; every ``subscribe``, ``advertise`` and
``publish`` is checked against the declarations, so they cannot drift from what the node does.
A subscription that names its ``handler`` (a method of the node) is subscribed by the runtime
itself at start, with the declared type and queue policy; one without a handler is subscribed
by the node (``self.subscribe``), for topics it takes up only sometimes.
A topic may be a pattern (``/avatars/*/joint_states``: topics chosen at run time, e.g. from
the scene) or :data:`ANY` with ``when`` saying how the node chooses them (the recorder, the
player and the Foxglove bridge). A class that declares neither (``None``) is unchecked.
``cambio graph`` reads the declarations to draw a launch file's graph without starting it.
"""

from __future__ import annotations

import dataclasses
import fnmatch
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

from cambio.messages import Message
from cambio.messages.topics import GRAPH_WIDE_PREFIX

D = TypeVar("D", "Pub", "Sub")

ANY = "*"
"""A topic pattern matching every topic: the node picks its topics at run time."""


@dataclasses.dataclass(frozen=True)
class Latest:
    """Keep only the newest ``n`` messages (``Latest(1)`` for images and other sensor data)."""

    n: int = 1


@dataclasses.dataclass(frozen=True)
class KeepAll:
    """Deliver every message, in order (bounded only by ZeroMQ's high-water mark)."""


QueuePolicy = Latest | KeepAll


class WiringError(Exception):
    """A node published or subscribed something its class does not declare."""


@dataclasses.dataclass(frozen=True)
class Pub:
    """A declared publication: ``topic`` (a name or an ``fnmatch`` pattern) of ``msg_type``
    (None: any type, for ``ANY``); ``when`` says when the node uses it or, for a pattern, how
    it picks the topics ("": always)."""

    topic: str
    msg_type: type[Message] | None
    when: str = ""

    @property
    def fixed(self) -> bool:
        """True when the topic is one name (advertised at start), not a pattern."""
        return not any(c in self.topic for c in "*?[")


@dataclasses.dataclass(frozen=True)
class Sub:
    """A declared subscription: ``topic`` (name or pattern), ``msg_type`` (None: any
    registered type), the queue policy; ``when`` as for :class:`Pub`.

    ``handler``: the name of the node's method that takes each decoded message, called as
    ``handler(*handler_args, msg)``; the runtime subscribes it at start, and the node may not
    subscribe the topic by hand as well. "" (no handler): the node subscribes by hand, when
    it chooses. Only a fixed topic can name a handler: a pattern's topics are chosen at run
    time and subscribed by hand."""

    topic: str
    msg_type: type[Message] | None
    queue: QueuePolicy = KeepAll()
    when: str = ""
    handler: str = ""
    handler_args: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        if self.handler and not self.handler.isidentifier():
            raise WiringError(f"Sub({self.topic}): handler must be a method name, got "
                              f"{self.handler!r}")
        if self.handler and not self.fixed:
            raise WiringError(f"Sub({self.topic}): a pattern names no handler (its topics are "
                              f"chosen at run time: subscribe each by hand)")
        if self.handler_args and not self.handler:
            raise WiringError(f"Sub({self.topic}): handler_args without a handler")

    @property
    def fixed(self) -> bool:
        return not any(c in self.topic for c in "*?[")


def handled(node_class: type) -> list[Sub]:
    """The declared subscriptions of ``node_class`` that the runtime subscribes (a handler)."""
    return [d for d in getattr(node_class, "SUBSCRIBES", None) or () if d.handler]


def check_hand_subscription(node_class: type, topic: str) -> None:
    """Raise WiringError when the runtime subscribes ``topic`` for ``node_class`` already (its
    declaration names a handler): a second subscription would deliver every message twice."""
    for d in handled(node_class):
        if d.topic == topic:
            raise WiringError(f"{node_class.__name__} subscribes to {topic} by hand, but its "
                              f"SUBSCRIBES names the handler {d.handler!r}: the runtime "
                              f"subscribes it at start (drop the subscribe call, or the "
                              f"handler)")


def resolve_topic(name: str, remap: Mapping[str, str], namespace: str) -> str:
    """The graph-wide name of a node's topic ``name``: remapped, then under ``namespace``,
    unless the (remapped) name is graph-wide (:data:`GRAPH_WIDE_PREFIX`)."""
    name = remap.get(name, name)
    if name.startswith(GRAPH_WIDE_PREFIX):
        return name[1:]
    return f"{namespace}{name}" if namespace else name


def normal_namespace(namespace: str) -> str:
    """``ns/sub`` or ``/ns/sub/`` → ``/ns/sub``; empty stays empty."""
    return "/" + namespace.strip("/") if namespace.strip("/") else ""


def matching(declared: Iterable[D], topic: str) -> list[D]:
    """The declarations whose topic (or pattern) covers ``topic``."""
    return [d for d in declared if d.topic == topic or fnmatch.fnmatchcase(topic, d.topic)]


def check_publication(node_class: type, topic: str, msg_type: type[Message] | str) -> None:
    """Raise WiringError unless ``node_class.PUBLISHES`` declares ``topic`` of ``msg_type``
    (a class or its schema name)."""
    declared = getattr(node_class, "PUBLISHES", None)
    if declared is None:
        return
    schema = msg_type if isinstance(msg_type, str) else msg_type.SCHEMA
    for d in matching(declared, topic):
        if d.msg_type is None or schema == d.msg_type.SCHEMA:
            return
    raise WiringError(f"{node_class.__name__} publishes {topic} ({schema}) but its PUBLISHES "
                      f"does not declare it: {_listing(declared)}")


def check_subscription(node_class: type, topic: str, msg_type: type[Message] | None,
                       queue: QueuePolicy) -> None:
    """Raise WiringError unless ``node_class.SUBSCRIBES`` declares ``topic`` with this type
    and queue policy."""
    declared = getattr(node_class, "SUBSCRIBES", None)
    if declared is None:
        return
    for d in matching(declared, topic):
        if d.msg_type is msg_type and d.queue == queue:
            return
    what = msg_type.SCHEMA if msg_type else "any type"
    raise WiringError(f"{node_class.__name__} subscribes to {topic} ({what}, {queue}) but its "
                      f"SUBSCRIBES does not declare it: {_listing(declared)}")


def _listing(declared: Iterable[Pub | Sub]) -> str:
    names = [f"{d.topic} ({d.msg_type.SCHEMA if d.msg_type else 'any'})" for d in declared]
    return ", ".join(names) or "nothing"
