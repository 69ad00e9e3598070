"""The graph registry (a ROS 1 style master): who is in the graph, what each node publishes
and subscribes, and where its sockets are. It is never on the data path.

Requests (the operations of :mod:`cambio.runtime.operations`, sent as msgpack maps on the
master endpoint, default ``tcp://127.0.0.1:11311``):

- ``Register(node={name, pid, type, pub, control, publishes, subscribes})`` —
  add a node, or update the entry of the same process; the reply holds the whole table, the
  events endpoint and the node's retained state (below). Every field is checked
  (:func:`entry_error`); a bad entry is refused with the reason. A name held by another live
  process is refused too: a second ``cambio run --name X`` does not take over node X.
- ``Heartbeat(name, pid, retain={...}, callback_errors=N)`` — the node is alive, and its
  callbacks have raised ``N`` times (kept in its entry; a negative count is ignored);
  ``retain`` (optional, at most :data:`MAX_RETAINED_BYTES` packed) is kept under the node's name
  even after it dies and handed back when a node of that name registers again (a respawned
  control node finds where the head was). Unknown node: ``{"error": ..., "unknown": True}``.
- ``Unregister(name, pid)`` — only the process that holds the name
  can remove it (``pid`` left out: whoever holds it).
- ``ListNodes()`` — ``{"nodes": {name: entry}, "events": endpoint}``

Every entry given out carries ``heartbeat_age_s`` (seconds since the node last registered or
sent a heartbeat) and ``state``: ``up``, or ``stale`` once that age passes :data:`STALE_S` (a
node stopped, or not scheduled, or hung). A stale node is kept; only a node whose process is
gone is dropped.

Events: a PUB socket sends ``[b"graph", table]`` on every change and once a second, so nodes
connect to new publishers without polling.
"""

from __future__ import annotations

import os
import re
import threading
import time
from typing import Any

import zmq

from . import security
from .operations import Heartbeat, ListNodes, OperationError, Register, Unregister, parse_registry
from .transport import EventPublisher, Replier, endpoint_problem, pack

REFRESH_S = 1.0
HEARTBEAT_S = 0.5
"""How often a node sends its heartbeat (s)."""
STALE_S = float(os.environ.get("CAMBIO_STALE_S", "2.0"))
"""A node silent this long (no heartbeat) is reported ``stale`` (s)."""
MAX_NAME = 200
MAX_TOPICS = 1000
MAX_RETAINED_BYTES = 4096
MAX_ENTRY_BYTES = 256 * 1024
NOT_RUNNING = "not running"
"""How the state of an entry without a process starts (the launcher's, for a node that ended
for good): ``not running: <reason>``."""
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_./\-]*$")
_TOPIC_RE = re.compile(r"^(/[A-Za-z0-9_.\-]+)+$")


def entry_error(entry: object) -> str | None:
    """Why a registry entry cannot be used by the nodes that read it (None when it can):
    ``name`` a node name, ``pid`` a positive int, ``type`` a string, ``pub`` an endpoint,
    ``control`` an endpoint or ``""`` (none), ``publishes`` / ``subscribes`` maps of topic
    names to message type names; other keys are kept as given (within MAX_ENTRY_BYTES)."""
    if not isinstance(entry, dict):
        return f"an entry must be a map, got {type(entry).__name__}"
    if len(pack(entry)) > MAX_ENTRY_BYTES:
        return f"an entry must pack to at most {MAX_ENTRY_BYTES} bytes"
    name = entry.get("name")
    if not isinstance(name, str) or not _NAME_RE.match(name) or len(name) > MAX_NAME:
        return f"name: expected a node name (letters, digits, _ . / -), got {str(name)[:80]!r}"
    pid = entry.get("pid")
    if pid is None:  # a node the launcher lists as not running: no process, no sockets
        state = entry.get("state")
        if not isinstance(state, str) or not state.startswith(NOT_RUNNING):
            return f"an entry without a pid must have a state '{NOT_RUNNING}: ...'"
        if entry.get("pub") or entry.get("control"):
            return "an entry without a pid must have no endpoints"
    elif isinstance(pid, bool) or not isinstance(pid, int) or not 0 < pid < 2**31:
        return f"pid: expected a positive process id, got {pid!r}"
    if not isinstance(entry.get("type"), str) or len(entry["type"]) > MAX_NAME:
        return "type: expected a string"
    for key, optional in (("pub", pid is None), ("control", True)):
        if optional and key not in entry:
            continue
        value = entry.get(key)
        if optional and value == "":
            continue
        problem = endpoint_problem(value)
        if problem:
            return f"{key}: {problem}"
    if "key" in entry and security.valid_key(entry["key"]) is None:
        return f"key: expected a CURVE public key (40 Z85 characters), got {str(entry['key'])[:80]!r}"
    for key in ("publishes", "subscribes"):
        topics = entry.get(key)
        if not isinstance(topics, dict) or len(topics) > MAX_TOPICS:
            return f"{key}: expected a map of at most {MAX_TOPICS} topics to message types"
        for topic, schema in topics.items():
            if not isinstance(topic, str) or not _TOPIC_RE.match(topic) or len(topic) > MAX_NAME:
                return f"{key}: bad topic name {str(topic)[:80]!r}"
            if not isinstance(schema, str) or len(schema) > MAX_NAME:
                return f"{key}[{topic}]: expected a message type name"
    return None


def valid_entries(table: object) -> tuple[dict[str, dict[str, Any]], dict[str, str]]:
    """A table as received from the registry, split into its usable entries and the refused
    ones (name → reason). Every consumer of a table goes through this."""
    if not isinstance(table, dict):
        return {}, {"(table)": f"expected a map, got {type(table).__name__}"}
    good, bad = {}, {}
    for name, entry in table.items():
        problem = _filed_entry_error(name, entry)
        if problem is None:
            good[name] = entry
        else:
            bad[str(name)[:80]] = problem
    return good, bad


class EntryChecks:
    """:func:`valid_entries` for a reader of every table the registry sends (a node: once a
    second and on every change): an entry the same as in the last table but for its
    ``heartbeat_age_s`` keeps its verdict without being checked again. Checking a group's
    table costs a millisecond or more, in every node."""

    def __init__(self) -> None:
        self._last: dict[Any, tuple[dict[str, Any], str | None]] = {}

    def split(self, table: object) -> tuple[dict[str, dict[str, Any]], dict[str, str]]:
        """The same as :func:`valid_entries` (``table``)."""
        if not isinstance(table, dict):
            self._last = {}
            return valid_entries(table)
        good, bad, last = {}, {}, {}
        for name, entry in table.items():
            stable = ({k: v for k, v in entry.items() if k != "heartbeat_age_s"}
                      if isinstance(entry, dict) else None)
            known = self._last.get(name)
            if stable is not None and known is not None and known[0] == stable:
                problem = known[1]
            else:
                problem = _filed_entry_error(name, entry)
            if stable is not None:
                last[name] = (stable, problem)
            if problem is None:
                good[name] = entry
            else:
                bad[str(name)[:80]] = problem
        self._last = last
        return good, bad


def _filed_entry_error(name: object, entry: object) -> str | None:
    """:func:`entry_error`, and whether the entry is filed under its own name."""
    problem = entry_error(entry)
    if problem is None and isinstance(entry, dict) and entry["name"] != name:
        problem = f"entry named {entry['name']!r} filed under {str(name)[:80]!r}"
    return problem


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _check_master_key() -> None:
    k = security.keys()
    if k is not None and not k.serves_master:
        raise security.SecurityError(
            f"{k.directory / security.MASTER_KEY} names another process's key as the registry's; "
            "the host that serves the registry must not have it")


class Registry:
    """Serve the registry on ``endpoint``: in a background thread (:meth:`start`) or in the
    calling thread (:meth:`serve_forever`)."""

    def __init__(self, endpoint: str):
        self.endpoint = endpoint
        self.nodes: dict[str, dict[str, Any]] = {}
        self.seen: dict[str, float] = {}  # name -> monotonic time of its last sign of life
        self.retained: dict[str, dict] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None

    def start(self) -> None:
        """Serve in a daemon thread; raises if the endpoint cannot be bound."""
        self._thread = threading.Thread(target=self._run, name="cambio-registry", daemon=True)
        self._thread.start()
        self._ready.wait(5.0)
        if self._error is not None:
            raise self._error

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)

    def serve_forever(self) -> None:
        self._run()
        if self._error is not None:
            raise self._error

    def _run(self) -> None:
        ctx = zmq.Context()
        try:
            _check_master_key()
            replier = Replier(ctx, self.endpoint)
            # on the registry's interface, so that nodes on other hosts can reach it too
            events = EventPublisher(ctx, self.endpoint.rpartition(":")[0])
            self.events_endpoint = events.endpoint
        except security.SecurityError as exc:
            self._fail_start(ctx, f"cannot serve the registry on {self.endpoint}: {exc}")
            return
        except (zmq.ZMQError, ValueError) as exc:
            self._fail_start(ctx, f"cannot serve the registry on {self.endpoint}: {exc} (is "
                             "another graph running there? set CAMBIO_MASTER or --master)")
            return
        self._ready.set()
        last_refresh = 0.0
        try:
            while not self._stop.is_set():
                changed = False
                if replier.socket.poll(100):
                    before = dict(self.nodes)
                    replier.serve_pending(self._handle)
                    changed = before != self.nodes
                now = time.monotonic()
                if now - last_refresh >= REFRESH_S:
                    changed |= self._drop_dead()
                if changed or now - last_refresh >= REFRESH_S:
                    events.send_table(self.table())
                    last_refresh = now
        finally:
            replier.close()
            events.close()
            security.term(ctx)

    def _fail_start(self, ctx: zmq.Context, message: str) -> None:
        self._error = OSError(message)
        self._ready.set()
        security.term(ctx, destroy=True)  # closes the sockets opened before the failure

    def table(self) -> dict[str, dict[str, Any]]:
        """The entries as given out: each with ``heartbeat_age_s`` and ``state``."""
        now = time.monotonic()
        out = {}
        for name, entry in list(self.nodes.items()):
            if entry.get("pid") is None:  # not running: its own state, no heartbeat
                out[name] = dict(entry)
                continue
            age = now - self.seen.get(name, now)
            out[name] = {**entry, "heartbeat_age_s": round(age, 3),
                         "state": "stale" if age > STALE_S else "up"}
        return out

    def _handle(self, req: dict) -> dict:
        try:
            op = parse_registry(req)
        except OperationError as exc:
            return {"error": str(exc)}
        match op:
            case Register(node=entry):
                return self._register(entry)
            case Heartbeat():
                return self._heartbeat(op)
            case Unregister(name=name, pid=pid):
                if name in self.nodes and (pid is None or self.nodes[name].get("pid") == pid):
                    del self.nodes[name]
                    self.seen.pop(name, None)
                return {"ok": True}
            case ListNodes():
                return {"nodes": self.table(), "events": self.events_endpoint}

    def _register(self, entry: Any) -> dict:
        problem = entry_error(entry)
        if problem is not None:
            return {"error": f"bad registry entry: {problem}"}
        name = entry["name"]
        held = self.nodes.get(name)
        if (held is not None and held["pid"] is not None and held["pid"] != entry["pid"]
                and _alive(held["pid"])):
            return {"error": f"a node named {name!r} is already running (pid {held['pid']}); "
                             "give this one another name"}
        fresh = held is None or held["pid"] != entry["pid"]
        self.nodes[name] = entry
        self.seen[name] = time.monotonic()
        return {"ok": True, "nodes": self.table(), "events": self.events_endpoint,
                "retained": self.retained.get(name, {}) if fresh else {}}

    def _heartbeat(self, beat: Heartbeat) -> dict:
        entry = self.nodes.get(beat.name)
        if entry is None or entry["pid"] != beat.pid:
            return {"error": f"no node {beat.name[:80]!r} of pid {beat.pid!r} is registered",
                    "unknown": True}
        self.seen[beat.name] = time.monotonic()
        if beat.callback_errors is not None and beat.callback_errors >= 0:
            entry["callback_errors"] = beat.callback_errors
        if beat.retain is not None and len(pack(beat.retain)) <= MAX_RETAINED_BYTES:
            self.retained[beat.name] = beat.retain
        return {"ok": True}

    def _drop_dead(self) -> bool:
        dead = [n for n, e in list(self.nodes.items()) if isinstance(e.get("pid"), int)
                and not _alive(e["pid"])]
        for name in dead:
            del self.nodes[name]
            self.seen.pop(name, None)
        return bool(dead)
