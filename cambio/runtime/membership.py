"""A node's membership of the graph: registering, heartbeats, the peers' table, and noticing
that its registry is gone.

A node sends the registry a heartbeat every ``heartbeat_s`` and reads its events (the table,
on every change and once a second), connecting its subscriber to every usable publisher of
it. A node whose registry has been silent for :data:`ORPHAN_TIMEOUT_S` of the time it was
*running* asks the registry directly before it gives up: a node that was stopped (SIGSTOP) or
not scheduled for a while carries on when it resumes; only a registry that does not answer
ends it. Times are ``time.monotonic()`` seconds.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable
from typing import Any, Protocol

import zmq

from . import security, transport
from .operations import Heartbeat, Register, Unregister, request, to_wire
from .registry import EntryChecks

PAUSE_S = 1.0
"""A gap this long between two passes of the loop means the process was not running."""
ORPHAN_TIMEOUT_S = float(os.environ.get("CAMBIO_ORPHAN_TIMEOUT", "10"))
"""A node whose registry has been silent this long (its launcher is gone) shuts down."""


class MemberSockets(Protocol):
    """The sockets of a node that membership uses."""

    subscriber: transport.Subscriber
    events: transport.EventSubscriber
    heartbeat: transport.HeartbeatSender


class Membership:
    """One node's place in the graph.

    entry: the node's registry entry as it is now (name, pid, type, endpoints, topics);
    retain: the state its heartbeats carry (:meth:`cambio.runtime.node.Node.retain`);
    callback_errors: how many times the node's callbacks have raised so far (its heartbeats
    carry it to the registry's entry).
    """

    def __init__(self, ctx: zmq.Context, master: str, name: str, log: logging.Logger,
                 entry: Callable[[], dict[str, Any]], retain: Callable[[], dict | None],
                 callback_errors: Callable[[], int], heartbeat_s: float):
        self.ctx = ctx
        self.master = master
        self.name = name
        self.log = log
        self.graph: dict[str, dict[str, Any]] = {}
        """The registry's latest table: its usable entries."""
        self._entry = entry
        self._retain = retain
        self._callback_errors = callback_errors
        self._heartbeat_s = heartbeat_s
        self._io: MemberSockets | None = None
        self._refused_peers: dict[str, str] = {}
        self._entry_checks = EntryChecks()
        self._last_event = 0.0  # the registry's latest event
        self._last_spin = 0.0  # the latest loop pass
        self._next_heartbeat = 0.0

    def join(self, io: MemberSockets, timeout_s: float) -> dict[str, Any]:
        """Register (waiting up to ``timeout_s`` for a registry), follow its events and connect
        to the peers; the registry's reply. ConnectionError when none answers or it refuses."""
        self._io = io
        reply = self.register(timeout_s)
        problem = transport.endpoint_problem(reply.get("events"))
        if problem:
            raise ConnectionError(f"the registry at {self.master} gave a bad events endpoint: "
                                  f"{problem}")
        io.events.connect(reply["events"])
        self._last_event = self._last_spin = time.monotonic()
        self._next_heartbeat = 0.0
        self._connect_peers(reply.get("nodes"))
        return reply

    def register(self, timeout_s: float = 2.0) -> dict[str, Any]:
        """Send the node's entry as it is now; the registry's reply."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                reply = request(self.ctx, self.master, Register(self._entry()),
                                timeout_s=min(1.0, timeout_s))
                break
            except transport.RequestTimeout:
                if time.monotonic() >= deadline:
                    raise ConnectionError(
                        f"no graph registry answers at {self.master}: start the graph with "
                        "`cambio launch` (or `cambio master`), or set CAMBIO_MASTER") from None
        if "error" in reply:
            raise ConnectionError(f"registry refused node {self.name!r}: {reply['error']}")
        return reply

    def serve(self, ready: dict[Any, int], rejoin: bool) -> bool:
        """One loop pass's part: the events and heartbeat replies in ``ready`` (the poller's
        answer), the heartbeat when due. ``rejoin``: register again if the registry forgot
        this node. False when the registry is gone (the node should end)."""
        io = self._sockets
        self._account_for_pause()
        alive = True
        if io.events.socket in ready:
            self._read_events()
        elif time.monotonic() - self._last_event > ORPHAN_TIMEOUT_S:
            alive = self._check_registry()
        if io.heartbeat.socket in ready:
            self._read_heartbeat_replies(rejoin)
        if time.monotonic() >= self._next_heartbeat:
            self._send_heartbeat()
        return alive

    def leave(self) -> None:
        """Unregister (best effort: a registry that is gone does not hold the node up)."""
        with contextlib.suppress(transport.RequestTimeout, security.HandshakeRefused):
            request(self.ctx, self.master, Unregister(self.name, os.getpid()), timeout_s=0.5)

    def heartbeat_age(self, name: str) -> float | None:
        """Seconds node ``name`` had been silent (no heartbeat) when the registry sent its
        latest table (it sends one at least every second); None when it is not in the graph."""
        entry = self.graph.get(name)
        age = entry.get("heartbeat_age_s") if entry is not None else None
        return float(age) if isinstance(age, int | float) else None

    def publishers(self, topic: str) -> int:
        """How many nodes of the latest table publish ``topic``."""
        return sum(topic in e["publishes"] for e in self.graph.values())

    @property
    def _sockets(self) -> MemberSockets:
        if self._io is None:
            raise RuntimeError(f"node {self.name!r} has not joined the graph")
        return self._io

    def _account_for_pause(self) -> None:
        """Time this process was stopped or not scheduled does not count as registry silence."""
        now = time.monotonic()
        gap = now - self._last_spin
        self._last_spin = now
        if gap > PAUSE_S:
            self._last_event += gap
            self._next_heartbeat = 0.0
            self.log.info("this process did not run for %.1f s; carrying on", gap)

    def _check_registry(self) -> bool:
        """The registry's events have been silent: ask it directly before giving up."""
        try:
            reply = self.register(timeout_s=2.0)
        except ConnectionError:
            self.log.error("the graph registry at %s has been silent for %.0f s and does not "
                           "answer (launcher gone?): shutting down", self.master,
                           ORPHAN_TIMEOUT_S)
            return False
        self.log.warning("no registry events for %.0f s, but the registry answers: carrying on",
                         ORPHAN_TIMEOUT_S)
        self._last_event = time.monotonic()
        self._connect_peers(reply.get("nodes"))
        return True

    def _send_heartbeat(self) -> None:
        self._next_heartbeat = time.monotonic() + self._heartbeat_s
        try:
            retain = self._retain()
        except Exception:
            self.log.exception("retain() raised")
            retain = None
        errors = self._callback_errors()
        self._sockets.heartbeat.send(to_wire(Heartbeat(self.name, os.getpid(), retain,
                                                       errors or None)))

    def _read_heartbeat_replies(self, rejoin: bool) -> None:
        unknown = any(reply.get("unknown") for reply in self._sockets.heartbeat.read_replies())
        if unknown and rejoin:  # the registry lost this node (restarted?): join again
            self.log.warning("the registry did not know this node: registering again")
            with contextlib.suppress(ConnectionError):
                self._connect_peers(self.register().get("nodes"))

    def _read_events(self) -> None:
        self._last_event = time.monotonic()
        table = self._sockets.events.read_table()
        if table is not None:
            self._connect_peers(table)

    def _connect_peers(self, table: Any) -> None:
        """Connect to every publisher of the graph table whose entry is usable; an entry that
        is not is refused and logged (once per reason), never fatal."""
        good, bad = self._entry_checks.split(table)
        for name, reason in bad.items():
            if self._refused_peers.get(name) != reason:
                self.log.warning("ignoring the registry entry of %r: %s", name, reason)
        self._refused_peers = bad
        self.graph = good
        live = [e for e in good.values() if e.get("pub")]
        self._sockets.subscriber.connect_to({e["pub"] for e in live},
                                            {e["pub"]: e.get("key") for e in live},
                                            {e["pub"]: e.get("shm") for e in live})
