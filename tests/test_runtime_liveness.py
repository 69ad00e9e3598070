"""What a node learns from the registry is checked, names are not taken over, and liveness
tells a paused process from a lost registry (heartbeats, stale state)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest
import zmq

from cambio.runtime import GraphClient, Registry
from cambio.runtime.registry import STALE_S, EntryChecks, entry_error, valid_entries
from cambio.runtime.transport import EventSubscriber, request
from tests.support.graph import HandGraph, free_tcp_endpoint

pytestmark = pytest.mark.processes

GOOD = {"name": "cam", "pid": os.getpid(), "type": "t", "pub": "tcp://127.0.0.1:5555",
        "control": "tcp://127.0.0.1:5556", "publishes": {"/a/b": "cambio/Count"},
        "subscribes": {}}

BAD_ENTRIES = [
    ({**GOOD, "name": ""}, "name"),
    ({**GOOD, "name": "a b"}, "name"),
    ({**GOOD, "name": 7}, "name"),
    ({**GOOD, "name": "x" * 300}, "name"),
    ({**GOOD, "pid": -1}, "pid"),
    ({**GOOD, "pid": "12"}, "pid"),
    ({**GOOD, "pid": True}, "pid"),
    ({**GOOD, "type": None}, "type"),
    ({**GOOD, "pub": "garbage"}, "pub"),
    ({**GOOD, "pub": "tcp://127.0.0.1:0"}, "pub"),
    ({**GOOD, "pub": "tcp://127.0.0.1:99999"}, "pub"),
    ({**GOOD, "pub": "tcp://*:5555"}, "pub"),
    ({**GOOD, "pub": None}, "pub"),
    ({**GOOD, "pub": ["tcp://127.0.0.1:5555"]}, "pub"),
    ({**GOOD, "control": 5}, "control"),
    ({**GOOD, "publishes": ["/a"]}, "publishes"),
    ({**GOOD, "publishes": {"no-slash": "x"}}, "publishes"),
    ({**GOOD, "publishes": {"/a": 3}}, "publishes"),
    ({**GOOD, "subscribes": None}, "subscribes"),
    ({**GOOD, "subscribes": {f"/t{i}": "x" for i in range(1001)}}, "subscribes"),
    ("not a map", "map"),
]


@pytest.mark.parametrize("entry,field", BAD_ENTRIES)
def test_every_bad_registry_entry_is_refused_naming_its_field(entry: object, field: str) -> None:
    assert entry_error(GOOD) is None
    problem = entry_error(entry)
    assert problem is not None and field in problem


@pytest.fixture
def registry() -> Iterator[Registry]:
    reg = Registry(free_tcp_endpoint())
    reg.start()
    yield reg
    reg.stop()


def test_the_registry_refuses_a_bad_entry_with_the_reason(registry: Registry) -> None:
    ctx = zmq.Context()
    try:
        for entry, field in BAD_ENTRIES:
            reply = request(ctx, registry.endpoint, {"op": "register", "node": entry})
            assert field in reply["error"], reply
        assert registry.nodes == {}
        table = request(ctx, registry.endpoint, {"op": "list"})["nodes"]
        assert table == {}
    finally:
        ctx.term()


def test_a_bad_table_entry_is_ignored_by_the_reader() -> None:
    good, bad = valid_entries({"cam": GOOD, "evil": {**GOOD, "name": "evil", "pub": 3},
                               "liar": {**GOOD, "name": "other"}})
    assert list(good) == ["cam"]
    assert set(bad) == {"evil", "liar"}


def test_a_node_reading_table_after_table_gets_the_same_verdicts_as_a_fresh_check() -> None:
    """A node keeps the verdict of an entry unchanged but for its heartbeat age; an entry that
    changes in any other way, for better or worse, is checked again."""
    checks = EntryChecks()
    evil = {**GOOD, "name": "evil", "pub": 3}
    tables = [
        {"cam": {**GOOD, "heartbeat_age_s": 0.1}, "evil": evil, 7: [1]},
        {"cam": {**GOOD, "heartbeat_age_s": 0.6}, "evil": {**evil, "heartbeat_age_s": 0.2}},
        {"cam": {**GOOD, "pub": "tcp://no port"}, "evil": {**evil, "pub": GOOD["pub"]}},
        {"cam": {**GOOD, "name": "liar"}},
        {"cam": GOOD},
        ["not", "a", "table"],
        {"cam": GOOD},
    ]
    for table in tables:
        assert checks.split(table) == valid_entries(table)
    assert list(checks.split({"cam": GOOD})[0]) == ["cam"]


def test_a_node_survives_a_bad_entry_in_the_table_and_keeps_talking() -> None:
    """A registry that hands out an unusable entry (as a buggy or hostile one would, past its
    own checks) does not take the nodes that read it down."""
    graph = HandGraph()
    try:
        counter = graph.run("demo_counter", "counter", "rate_hz:=20")
        with GraphClient(master=graph.master) as c:
            c.wait_for("/demo/count", timeout=15)
            graph.registry.nodes["evil"] = {**GOOD, "name": "evil", "pub": "tcp://no port"}
            graph.registry.nodes["worse"] = {"name": "worse", "pub": ["x"]}
            early = lines_until(counter, ["ignoring the registry entry of 'evil'",
                                          "ignoring the registry entry of 'worse'"])
            first = c.wait_for("/demo/count", timeout=5).value
            later = c.wait_for("/demo/count", lambda m: m.value > first + 5, timeout=10).value
            assert later > first
            assert "evil" not in c.graph_nodes() and "counter" in c.graph_nodes()
        assert counter.poll() is None
        del graph.registry.nodes["evil"], graph.registry.nodes["worse"]
    finally:
        graph.close()
    out = early + counter.stdout.read()
    assert "ignoring the registry entry of 'evil': pub:" in out
    assert "ignoring the registry entry of 'worse'" in out
    assert out.count("ignoring the registry entry of 'evil'") == 1  # logged once, not per table


def lines_until(proc: subprocess.Popen, needles: list[str], timeout: float = 30.0) -> str:
    """What ``proc`` wrote (text stdout) up to the line where every needle has appeared:
    the test waits for the node to have read what it is given, however slow the machine."""
    seen: list[str] = []
    missing = list(needles)

    def read() -> None:
        for line in proc.stdout:
            seen.append(line)
            missing[:] = [n for n in missing if n not in line]
            if not missing:
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout)
    assert not reader.is_alive(), f"after {timeout} s still no {missing} in:\n{''.join(seen)}"
    return "".join(seen)


def tables_after(registry: Registry, count: int, timeout: float = 30.0) -> None:
    """Wait until ``registry`` has published ``count`` graph tables from now on (it refreshes,
    dropping the entries of dead processes, before each periodic one)."""
    ctx = zmq.Context()
    sub = EventSubscriber(ctx)
    try:
        sub.connect(registry.events_endpoint)
        got, deadline = 0, time.monotonic() + timeout
        while got < count:
            assert time.monotonic() < deadline, f"{got} of {count} tables in {timeout} s"
            if sub.socket.poll(100) and sub.read_table() is not None:
                got += 1
    finally:
        sub.close()
        ctx.term()


def test_a_second_node_with_a_live_nodes_name_is_refused_and_the_first_stays(
        graph: HandGraph) -> None:
    first = graph.run("demo_counter", "counter", "rate_hz:=20")
    with GraphClient(master=graph.master) as c:
        c.wait_for("/demo/count", timeout=15)
        second = graph.run("demo_counter", "counter", "rate_hz:=20")
        assert second.wait(15) == 1
        assert "a node named 'counter' is already running" in second.stdout.read()
        tables_after(graph.registry, 2)  # a refresh, which drops entries of dead pids, ran
        entry = c.graph_nodes()["counter"]
        assert entry["pid"] == first.pid
        c.wait_for("/demo/count", timeout=5)
    assert first.poll() is None


def test_unregister_by_another_process_leaves_the_entry(registry: Registry) -> None:
    ctx = zmq.Context()
    try:
        assert request(ctx, registry.endpoint, {"op": "register", "node": GOOD})["ok"]
        request(ctx, registry.endpoint, {"op": "unregister", "name": "cam", "pid": 1})
        assert "cam" in registry.nodes
        request(ctx, registry.endpoint, {"op": "unregister", "name": "cam",
                                         "pid": os.getpid()})
        assert "cam" not in registry.nodes
    finally:
        ctx.term()


def test_retained_state_comes_back_to_the_next_process_of_that_name(registry: Registry) -> None:
    ctx = zmq.Context()
    try:
        request(ctx, registry.endpoint, {"op": "register", "node": GOOD})
        reply = request(ctx, registry.endpoint, {"op": "heartbeat", "name": "cam",
                                                 "pid": os.getpid(), "retain": {"q": [1.5]}})
        assert reply == {"ok": True}
        registry.nodes.pop("cam")  # the process died
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
        try:
            reply = request(ctx, registry.endpoint, {"op": "register",
                                                     "node": {**GOOD, "pid": child.pid}})
            assert reply["retained"] == {"q": [1.5]}
        finally:
            child.kill()
            child.wait()
        too_big = {"blob": "x" * 5000}
        request(ctx, registry.endpoint, {"op": "heartbeat", "name": "cam", "pid": child.pid,
                                         "retain": too_big})
        assert registry.retained["cam"] == {"q": [1.5]}
        unknown = request(ctx, registry.endpoint, {"op": "heartbeat", "name": "nobody",
                                                   "pid": 1})
        assert unknown["unknown"] is True
    finally:
        ctx.term()


def _entry(c: GraphClient, name: str) -> dict:
    return c.graph_nodes()[name]


def test_a_stopped_node_is_reported_stale_then_recovers_and_carries_on(graph: HandGraph) -> None:
    """SIGSTOP for longer than the orphan timeout (10 s), then SIGCONT: the node is stale while
    stopped, up again after, and still publishing: a pause is not a death."""
    counter = graph.run("demo_counter", "counter", "rate_hz:=20")
    with GraphClient(master=graph.master) as c:
        c.wait_for("/demo/count", timeout=15)
        assert _entry(c, "counter")["state"] == "up"
        os.kill(counter.pid, signal.SIGSTOP)
        stopped = time.monotonic()
        try:
            # judged on the ages the registry reports with each state, not on when a loaded
            # machine lets it answer: up while heard from within STALE_S, stale only past it
            deadline = stopped + STALE_S + 30.0  # a cap
            while (entry := _entry(c, "counter"))["state"] != "stale":
                assert entry["heartbeat_age_s"] <= STALE_S, entry
                assert time.monotonic() < deadline, "never reported stale"
                time.sleep(0.1)
            # past STALE_S; the age is given to the millisecond, so 2.0004 s reads 2.0
            assert entry["heartbeat_age_s"] >= STALE_S, entry
            c.spin_for(max(0.0, 12.0 - (time.monotonic() - stopped)))
        finally:
            os.kill(counter.pid, signal.SIGCONT)
        deadline = time.monotonic() + 30.0  # caps, not figures
        while _entry(c, "counter")["state"] != "up":
            assert time.monotonic() < deadline, "never up again"
            time.sleep(0.1)
        c.inbox.get("/demo/count", []).clear()
        c.wait_for("/demo/count", timeout=30)
        c.spin_for(2.0)
        assert counter.poll() is None
        c.wait_for("/demo/count", timeout=30)


@pytest.fixture
def graph() -> Iterator[HandGraph]:
    g = HandGraph()
    yield g
    g.close()
