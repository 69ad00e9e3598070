"""The node: a small single-threaded loop over incoming events.

Events are messages on subscribed topics, timer ticks and control requests (``cambio param``).
Callbacks never run concurrently. The node is the wiring of three parts, each in a module of
its own: :mod:`~cambio.runtime.dispatch` (the subscriptions' queues, their delivery, the
timers), :mod:`~cambio.runtime.membership` (registering, heartbeats, the peers, a registry that
is gone) and :mod:`~cambio.runtime.control` (the answers to control operations, typed in
:mod:`~cambio.runtime.operations`).

The declared subscriptions that name a handler (:class:`~cambio.runtime.wiring.Sub`) are
subscribed by :meth:`Node.start` after ``on_start``; the others the node subscribes by hand.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import logging
import math
import os
import signal
import time
from collections.abc import Callable, Container, Mapping
from typing import Any

import zmq

from cambio.configuration import CONFIG_ERROR_STATUS, ConfigurationError, report_exit
from cambio.messages import MAX_LOG_TEXT, Log, Message
from cambio.messages.topics import LOG
from cambio.messages.wire import topic_frame

from . import control, security, transport
from .dispatch import MALFORMED_LOG_INTERVAL_S, Dispatcher, Subscription
from .membership import Membership
from .params import Param, resolve_params
from .registry import HEARTBEAT_S
from .wiring import (
    KeepAll,
    Pub,
    QueuePolicy,
    Sub,
    WiringError,
    check_hand_subscription,
    check_publication,
    check_subscription,
    handled,
    normal_namespace,
    resolve_topic,
)

MAX_POLL_S = 0.1
MAX_BATCH_S = 1.0
"""The longest a node may let messages gather before it handles them (:attr:`Node.batch_s`)."""

LOG_QUEUE = 200
"""Log records waiting for the node's loop to publish them; past that the oldest are dropped
(a node that logs in a burst cannot grow its memory)."""


class _LogTopicHandler(logging.Handler):
    """Queues the node's log records (INFO and above) for :data:`~cambio.messages.topics.LOG`:
    appends only, from any thread; the node's loop publishes them (its sockets are not
    thread-safe)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.records: collections.deque[tuple[float, str, str]] = collections.deque(
            maxlen=LOG_QUEUE)

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = self.format(record)
        except Exception:  # a record that cannot be formatted is not worth a crash
            text = str(record.msg)
        if len(text) > MAX_LOG_TEXT:
            text = text[:MAX_LOG_TEXT - 1] + "…"
        self.records.append((record.created, record.levelname, text))


@dataclasses.dataclass
class _Sockets:
    """A started node's sockets, one per role, and the poller over them."""

    publisher: transport.Publisher
    subscriber: transport.Subscriber
    control: transport.Replier
    events: transport.EventSubscriber
    heartbeat: transport.HeartbeatSender
    poller: zmq.Poller

    @classmethod
    def open(cls, ctx: zmq.Context, master: str, shared_memory: bool = True) -> _Sockets:
        io = cls(transport.Publisher(ctx, shared_memory=shared_memory),
                 transport.Subscriber(ctx, shared_memory=shared_memory),
                 transport.Replier(ctx), transport.EventSubscriber(ctx),
                 transport.HeartbeatSender(ctx, master), zmq.Poller())
        for sock in (*io.subscriber.sockets, io.events.socket, io.control.socket,
                     io.publisher.socket, io.heartbeat.socket):
            io.poller.register(sock, zmq.POLLIN)
        return io

    def close(self) -> None:
        for closable in (self.publisher, self.subscriber, self.control, self.events,
                         self.heartbeat):
            closable.close()


def master_endpoint(explicit: str | None = None) -> str:
    """The registry endpoint: explicit, else ``$CAMBIO_MASTER``, else the default. Raises
    :class:`~cambio.runtime.transport.EndpointError` when it is not ``tcp://HOST:PORT``."""
    if explicit:
        return transport.check_endpoint(explicit, "--master")
    if os.environ.get("CAMBIO_MASTER"):
        return transport.check_endpoint(os.environ["CAMBIO_MASTER"], "CAMBIO_MASTER")
    return transport.DEFAULT_MASTER


class Node:
    """Base class of every node. Subclasses declare ``PARAMS`` and override the ``on_*`` hooks.

    name: node name (unique in the graph); namespace: prefix of the node name and of every
    topic it uses; remap: topic name → topic name, applied before the namespace.
    """

    PARAMS: tuple[Param, ...] = ()
    TYPE: str = ""
    PUBLISHES: tuple[Pub, ...] | None = None
    """What the node publishes (:mod:`~cambio.runtime.wiring`); None: undeclared, unchecked."""
    SUBSCRIBES: tuple[Sub, ...] | None = None
    """What the node subscribes to; None: undeclared, unchecked."""
    HEARTBEAT_S: float = HEARTBEAT_S
    """Heartbeat period (s); also how often :meth:`retain`'s state reaches the registry."""
    SHARED_MEMORY: bool = True
    """Exchange large arrays with same-host nodes through shared memory
    (:mod:`~cambio.runtime.shm`). A node that must keep every message however far it falls
    behind (the recorder) says False: ZeroMQ's queues then hold its messages whole."""

    def __init__(self, name: str, *, params: Mapping[str, Any] | None = None,
                 namespace: str = "", remap: Mapping[str, str] | None = None,
                 master: str | None = None, node_type: str = "", batch_s: float = 0.0):
        if not 0.0 <= batch_s <= MAX_BATCH_S:
            raise ConfigurationError(f"batch_s: expected seconds from 0 to {MAX_BATCH_S:g}, "
                                     f"got {batch_s!r}")
        self.namespace = normal_namespace(namespace)
        self.name = f"{self.namespace.lstrip('/')}/{name}" if self.namespace else name
        self.node_type = node_type or self.TYPE or type(self).__name__
        self.params: dict[str, Any] = resolve_params(self.PARAMS, params or {})
        self.remap = dict(remap or {})
        self.master = master_endpoint(master)
        self.log = logging.getLogger(self.name)
        self._log_records = _LogTopicHandler()
        self.exit_code = 0
        self.batch_s = batch_s
        """Handle what arrives at most every ``batch_s`` seconds (0: at once). Each pass of
        the loop takes everything that came meanwhile, so a node fed many small messages
        that need no answer within that time (a decision ticking at 10 Hz, reading every
        agent's gaze) wakes up a few times a second instead of once a message. Timers still
        fire when due; control requests wait up to ``batch_s``."""
        self._pass_at = -math.inf  # when the loop last looked at its sockets (monotonic s)
        self._ctx = zmq.Context()
        self._sockets: _Sockets | None = None  # opened by start()
        self._membership = Membership(self._ctx, self.master, self.name, self.log, self._entry,
                                      self.retain, self._callback_error_count, self.HEARTBEAT_S)
        self._dispatcher = Dispatcher(self._call, self._membership.publishers, self.log)
        self._publishes: dict[str, str] = {}
        self._seq: dict[str, int] = collections.defaultdict(int)
        self._shutdown_hooks: list[Callable[[], None]] = []
        self._stop = False
        self._started = False
        self._closed = False
        self._callback_logged: dict[str, float] = {}  # callback -> when it was last logged
        self.callback_errors: collections.Counter[str] = collections.Counter()
        """How many times each callback (by qualified name) raised; ``cambio node info``."""
        self.configuration_error: str | None = None
        """Why the node could not start as configured (set by :meth:`start`), else None."""
        self.retained: dict[str, Any] = {}
        """What this node's previous incarnation retained (:meth:`retain`), given back by the
        registry at start ({} on a first start)."""

    @property
    def graph(self) -> dict[str, dict[str, Any]]:
        """The registry's latest table as this node received it (usable entries only)."""
        return self._membership.graph

    @property
    def zmq_context(self) -> zmq.Context:
        """The ZeroMQ context of this node's sockets (for one-off transport requests)."""
        return self._ctx

    @property
    def _io(self) -> _Sockets:
        if self._sockets is None:
            raise RuntimeError(f"node {self.name!r} is not started (call start() or run())")
        return self._sockets

    # ------------------------------------------------------------------ user API
    def on_start(self) -> None:
        """Called once, after the sockets are up and the node is registered."""

    def on_shutdown(self) -> None:
        """Called once on the way out (SIGINT, SIGTERM, request_shutdown, or an error)."""

    def on_param_changed(self, name: str, value: Any) -> None:
        """Called after ``cambio param set`` changed a parameter (already in ``self.params``).
        Raise ValueError to refuse the value: the old one is restored (and this hook called
        again with it) and the error is the reply."""

    def retain(self) -> dict[str, Any] | None:
        """Small state to keep in the registry across a crash of this node (sent with each
        heartbeat; a respawned node finds it in ``self.retained``). None: nothing."""
        return None

    PUBLISH_LOGS = True
    """Whether the node's log records (INFO and above) go out on ``/log`` as well as to
    stderr (recorded with the run, shown by the viewer)."""

    def topic(self, name: str) -> str:
        """The graph-wide name of ``name`` for this node (remap, then namespace)."""
        return resolve_topic(name, self.remap, self.namespace)

    def publish(self, topic: str, msg: Message) -> None:
        """Publish ``msg`` on ``topic``; fills in the header's seq and (if unset) stamp.
        A message whose fields do not match its type raises FieldTypeError here."""
        full = self.topic(topic)
        if full not in self._publishes:
            self.advertise(topic, type(msg))
        self._seq[full] += 1
        msg.stamped(self._seq[full])
        self._io.publisher.send(full, msg)

    def publish_raw(self, topic: str, schema: str, frames: list[Any]) -> None:
        """Send already-encoded frames (the msgpack body, then the array payloads, as
        :mod:`cambio.messages.wire` lays them out) on ``topic`` unchanged: header, seq and
        stamp are those inside the body. ``schema`` is the message type name it advertises."""
        full = self.topic(topic)
        if self._publishes.get(full) != schema:
            check_publication(type(self), topic, schema)
            self._publishes[full] = schema
            self._changed_wiring()
        self._io.publisher.send_frames([topic_frame(full), *frames])

    def advertise(self, topic: str, msg_type: type[Message]) -> None:
        """Declare a published topic ahead of the first message (shows in ``topic list``).
        Fixed topics in ``PUBLISHES`` are advertised at start; patterns are advertised here."""
        check_publication(type(self), topic, msg_type)
        self._publishes[self.topic(topic)] = msg_type.SCHEMA
        self._changed_wiring()

    def subscribe(self, topic: str, msg_type: type[Message] | None,
                  callback: Callable[[Any], None], queue: QueuePolicy = KeepAll(),
                  raw: bool = False) -> Subscription:
        """Call ``callback(msg)`` for messages on ``topic``; ``msg_type`` None accepts any
        registered type. Messages of another type, or malformed, are dropped and counted.
        With ``raw``, ``callback(frames)`` gets the received frames undecoded (``zmq.Frame``
        objects: topic, body, arrays), valid until the next message of the topic arrives.
        A topic whose declaration names a handler is the runtime's to subscribe: subscribing
        it here raises WiringError."""
        check_hand_subscription(type(self), topic)
        return self._subscribe(topic, msg_type, callback, queue, raw)

    def unsubscribe(self, sub: Subscription) -> None:
        """End a subscription :meth:`subscribe` returned: its callback gets nothing more, not
        even what was queued for it; the socket stops receiving the topic once no
        subscription of this node wants it."""
        if self._dispatcher.remove(sub):
            self._io.subscriber.unsubscribe(sub.topic)
        self._changed_wiring()

    def timer(self, rate_hz: float, callback: Callable[[], None], catch_up: int = 0) -> None:
        """Call ``callback()`` ``rate_hz`` times a second. A tick is never called twice at
        once: by default a tick that comes more than one period late skips those missed;
        ``catch_up`` lets a timer fall up to that many more periods behind and make them up,
        one call per loop pass, as soon as its calls are short again (for work whose rate
        matters more than its evenness, such as rendering a camera)."""
        self._dispatcher.add_timer(rate_hz, callback, time.monotonic(), catch_up)

    def add_shutdown_hook(self, hook: Callable[[], None]) -> None:
        self._shutdown_hooks.append(hook)

    def request_shutdown(self, exit_code: int = 0) -> None:
        self.exit_code = exit_code
        self._stop = True

    def has_subscribers(self, topic: str) -> bool:
        self._io.publisher.read_subscriptions()
        return self._io.publisher.has_subscribers(self.topic(topic))

    def now(self) -> float:
        return time.time()

    def heartbeat_age(self, name: str) -> float | None:
        """Seconds node ``name`` had been silent (no heartbeat) when the registry sent its
        latest table (it sends one at least every second); None when it is not in the graph."""
        return self._membership.heartbeat_age(name)

    def stats(self) -> dict[str, dict[str, int]]:
        """Per subscribed topic (graph-wide name): received, delivered, dropped_by_queue, lost,
        malformed."""
        return self._dispatcher.stats()

    def info(self) -> dict[str, Any]:
        """What this node adds to its answer to an ``info`` request (none by default)."""
        return {}

    def advertised(self) -> dict[str, str]:
        """Published topic (graph-wide name) → message type name."""
        return dict(self._publishes)

    # ------------------------------------------------------------------ lifecycle
    def run(self) -> int:
        """Start, loop until shutdown is requested (or SIGINT/SIGTERM), shut down; exit code."""
        previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            self.start()
            while not self._stop:
                self.spin_once(MAX_POLL_S)
        except ConnectionError as exc:
            self.log.error("%s", exc)
            self.exit_code = self.exit_code or 1
        except Exception:
            self.log.exception("node failed")
            self.exit_code = self.exit_code or 1
        finally:
            self.close()
            for s, handler in previous.items():
                signal.signal(s, handler)
        if self.configuration_error is not None:
            report_exit(self.configuration_error)
        return self.exit_code

    def start(self) -> None:
        """Open sockets, advertise the declared publications, join the graph, run ``on_start``,
        subscribe the declared subscriptions that name a handler, register. A
        :class:`~cambio.configuration.ConfigurationError` from ``on_start`` is one logged line,
        :attr:`configuration_error` and a shutdown with ``CONFIG_ERROR_STATUS``; any other
        exception propagates (a crash)."""
        for pub in self.PUBLISHES or ():
            if pub.fixed and pub.msg_type is not None:
                self._publishes[self.topic(pub.topic)] = pub.msg_type.SCHEMA
        handlers = [(sub, self._handler(sub)) for sub in handled(type(self))]
        self._sockets = _Sockets.open(self._ctx, self.master, self.SHARED_MEMORY)
        self._dispatcher.reader = self._sockets.subscriber.reader
        reply = self._membership.join(
            self._sockets, timeout_s=float(os.environ.get("CAMBIO_MASTER_TIMEOUT", "10")))
        retained = reply.get("retained")
        self.retained = retained if isinstance(retained, dict) else {}
        if self.PUBLISH_LOGS:  # the runtime's own publication: no node declares it
            self._publishes[self.topic(LOG)] = Log.SCHEMA
            self.log.addHandler(self._log_records)
        try:
            self.on_start()
        except ConfigurationError as exc:
            self.configuration_error = f"cannot start: {exc}"
            self.log.error("%s", self.configuration_error)
            self.request_shutdown(CONFIG_ERROR_STATUS)
            return
        # after on_start: a publisher waiting for subscribers must not reach a node starting up
        for sub, handler in handlers:
            self._subscribe(sub.topic, sub.msg_type, handler, sub.queue, raw=False)
        self._started = True
        self._membership.register()

    def close(self) -> None:
        """Run shutdown hooks, unregister, close sockets. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.log.removeHandler(self._log_records)
        for hook in [self.on_shutdown, *self._shutdown_hooks]:
            try:
                hook()
            except Exception:
                self.log.exception("shutdown hook %s failed", getattr(hook, "__name__", hook))
        if self._sockets is not None:
            self._membership.leave()
            self._sockets.close()
        security.term(self._ctx)

    def spin_once(self, timeout_s: float = MAX_POLL_S) -> None:
        """Wait up to ``timeout_s`` for events, then handle everything that is ready (with
        :attr:`batch_s`, not before ``batch_s`` after the previous pass looked)."""
        self._hold_batch()
        timeout_s = self._dispatcher.wait_s(timeout_s, time.monotonic())
        io = self._io
        # rounded up to the poller's whole milliseconds: a timer fires up to 1 ms late rather
        # than the loop spinning through the last fraction of a millisecond before each one
        ready = dict(io.poller.poll(math.ceil(timeout_s * 1000)))
        self._pass_at = time.monotonic()
        if not self._membership.serve(ready, rejoin=self._started):
            self.request_shutdown(1)
        if io.control.socket in ready:
            io.control.serve_pending(self._handle_control)
        if io.publisher.socket in ready:
            io.publisher.read_subscriptions()
        if any(sock in ready for sock in io.subscriber.sockets):
            self._queue_incoming(ready)
        self._dispatch()
        self._dispatcher.run_timers(time.monotonic())
        self._publish_logs()

    # ------------------------------------------------------------------ internals
    def _hold_batch(self) -> None:
        """Sleep out the rest of the batch window, or until the next timer is due, letting
        messages gather in the sockets; no hold while messages wait in the queues."""
        if self.batch_s > 0.0:
            now = time.monotonic()
            rest = self._dispatcher.wait_s(self._pass_at + self.batch_s - now, now)
            if rest > 0.0:
                time.sleep(rest)

    def _subscribe(self, topic: str, msg_type: type[Message] | None,
                   callback: Callable[[Any], None], queue: QueuePolicy,
                   raw: bool) -> Subscription:
        check_subscription(type(self), topic, msg_type, queue)
        full = self.topic(topic)
        if not self._dispatcher.covers(full):
            self._io.subscriber.subscribe(full)
        sub = self._dispatcher.add(full, msg_type, callback, queue, raw)
        self._changed_wiring()
        return sub

    def _handler(self, sub: Sub) -> Callable[[Any], None]:
        """A declared subscription's callback: ``sub.handler(*sub.handler_args, msg)``."""
        method = getattr(self, sub.handler, None)
        if not callable(method):
            raise WiringError(f"{type(self).__name__} declares the handler {sub.handler!r} "
                              f"for {sub.topic} but has no such method")
        if not sub.handler_args:
            return method
        args = sub.handler_args
        def deliver(msg: Any) -> None:
            method(*args, msg)
        deliver.__qualname__ = f"{method.__qualname__}{args!r}"
        return deliver

    def _changed_wiring(self) -> None:
        """Tell the registry what the node publishes and subscribes now (once started)."""
        if self._started:
            self._membership.register()

    def _entry(self) -> dict[str, Any]:
        """This node's registry entry as it is now."""
        io = self._io
        entry = {"name": self.name, "pid": os.getpid(), "type": self.node_type,
                 "pub": io.publisher.endpoint, "control": io.control.endpoint,
                 "publishes": self._publishes, "subscribes": self._dispatcher.schemas()}
        if security.public_key():
            entry["key"] = security.public_key()  # what CURVE clients of its sockets need
        if io.publisher.shm_token:
            entry["shm"] = io.publisher.shm_token  # same-host readers take the shared form
        return entry

    def _queue_incoming(self, ready: Container[zmq.Socket] | None = None) -> None:
        """Move what the subscriber sockets hold (those in ``ready``, a poll's readable
        sockets, where given) into the subscriptions' queues."""
        self._dispatcher.queue(self._io.subscriber.drain(ready))

    def _dispatch(self) -> None:
        """Deliver queued messages (within a loop pass's budget)."""
        self._dispatcher.dispatch()

    def _publish_logs(self) -> None:
        records = self._log_records.records
        while records:
            stamp, level, text = records.popleft()
            msg = Log(level=level, node=self.name, text=text)
            msg.header.stamp = stamp
            with contextlib.suppress(zmq.ZMQError):
                self.publish(LOG, msg)

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.log.info("received %s, shutting down", signal.Signals(signum).name)
        self._stop = True

    def _handle_control(self, request: dict) -> dict:
        return control.answer(self, request)

    def _callback_error_count(self) -> int:
        return sum(self.callback_errors.values())

    def _call(self, callback: Callable[..., None], *args: Any) -> None:
        """Run a callback; an exception is counted (:attr:`callback_errors`), logged at most
        every :data:`MALFORMED_LOG_INTERVAL_S` per callback, never fatal."""
        try:
            callback(*args)
        except Exception:
            key = getattr(callback, "__qualname__", repr(callback))
            self.callback_errors[key] += 1
            now = time.monotonic()
            if now - self._callback_logged.get(key, -1e9) >= MALFORMED_LOG_INTERVAL_S:
                self.log.exception("callback %s raised (%d times)", key,
                                   self.callback_errors[key])
                self._callback_logged[key] = now
