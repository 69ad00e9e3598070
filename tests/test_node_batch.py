"""A node's ``batch_s``: it lets messages gather for that long and handles them in one pass,
so a node fed many small messages wakes up a few times a second; its timers still fire when
due. The node, a registry and a client run in this process, the node spun by the test."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

from cambio import messages as m
from cambio.configuration import ConfigurationError
from cambio.runtime import GraphClient, KeepAll, Node, Registry, Sub
from tests.support.graph import free_tcp_endpoint

BATCH_S = 0.3


class Gathering(Node):
    TYPE = "gathering"
    PUBLISHES = ()
    SUBSCRIBES = (Sub("/counts", m.Count, KeepAll(), handler="on_count"),)

    def __init__(self, name: str, **options: Any) -> None:
        super().__init__(name, **options)
        self.passes: list[list[int]] = []  # the counts each pass of the loop delivered

    def on_count(self, msg: m.Count) -> None:
        self.passes[-1].append(msg.value)

    def spin(self, timeout_s: float) -> float:
        """One loop pass; when it looked at its sockets (monotonic s)."""
        self.passes.append([])
        self.spin_once(timeout_s)
        return self._pass_at


@pytest.fixture
def graph() -> Iterator[tuple[Gathering, GraphClient]]:
    master = free_tcp_endpoint()
    registry = Registry(master)
    registry.start()
    node = Gathering("gathering", master=master, batch_s=BATCH_S)
    client = GraphClient(master=master)
    try:
        node.start()
        client.start()
        deadline = time.monotonic() + 10
        while not client.has_subscribers("/counts"):
            assert time.monotonic() < deadline, "the node never subscribed to /counts"
            node.spin(0.02)
            client.spin_once(0.02)
        yield node, client
    finally:
        client.close()
        node.close()
        registry.stop()


def test_what_arrives_during_the_batch_is_handled_in_one_pass_after_it(graph) -> None:
    node, client = graph
    looked = [node.spin(0.0)]  # the batch window starts there
    first = len(node.passes)  # the passes after it
    for i in range(1, 21):
        client.publish("/counts", m.Count(value=i))
    deadline = time.monotonic() + 10
    while sum(len(p) for p in node.passes[first:]) < 20:
        assert time.monotonic() < deadline, f"delivered {node.passes}"
        looked.append(node.spin(2.0))
    # however busy the machine, no pass looks at the sockets sooner than BATCH_S after the last
    gaps = [b - a for a, b in zip(looked, looked[1:], strict=False)]
    assert min(gaps) >= BATCH_S - 1e-6, gaps  # (a rounding of the clock)
    delivered = [v for p in node.passes[first:] for v in p]
    assert delivered == list(range(1, 21))  # every one, in order


def test_a_timer_due_within_the_batch_fires_on_time() -> None:
    master = free_tcp_endpoint()
    registry = Registry(master)
    registry.start()
    node = Node("ticking", master=master, batch_s=1.0)
    ticks: list[float] = []
    try:
        node.start()
        node.timer(20.0, lambda: ticks.append(time.monotonic()))
        node.spin_once(0.0)
        start = time.monotonic()
        while not ticks:
            node.spin_once(2.0)
        # the tick came when due (50 ms), not at the end of the one-second batch window
        assert ticks[0] - start < 0.9
    finally:
        node.close()
        registry.stop()


@pytest.mark.parametrize("batch_s", [-0.01, 1.5])
def test_a_batch_out_of_range_is_refused_naming_it(batch_s: float) -> None:
    with pytest.raises(ConfigurationError, match="batch_s: expected seconds from 0 to 1"):
        Node("n", master=free_tcp_endpoint(), batch_s=batch_s)
