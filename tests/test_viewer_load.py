"""Browsers never back up the graph: with two pages reading, one paused and a raw socket that
never reads, the control ticks and the eye renders go on without a stop, the reading pages
keep getting frames, and the paused page, once resumed, draws again.

How much the browsers slow the graph by sharing its cores (the eye renders are CPU-bound),
and how much the viewer's memory grows meanwhile, are figures of the machine:
``benchmarks/viewer.py`` measures them side by side (docs/benchmarks.md). What bounds the
viewer's memory per browser (one frame per view, whatever the browser reads) is a property
of its server, tested in tests/test_viewer_server.py."""

from __future__ import annotations

import time

import pytest

from cambio import messages as m
from cambio.messages import topics
from cambio.runtime import GraphClient
from tests.support.browser import browser_turn, chromium, open_viewers, stalled_socket
from tests.support.graph import REPO_ROOT, launched
from tests.support.stamps import check_never_stopped

pytestmark = pytest.mark.processes


LAUNCH = REPO_ROOT / "tests" / "support" / "viewer_at_graph_priority.yaml"
WINDOW_S = 4.0
"""How long the graph is watched with the paused page and the stalled socket (s)."""


def stamps(client: GraphClient, topic: str) -> list[float]:
    return [msg.header.stamp for msg in client.inbox[topic]]


def frames_drawn(page) -> int:
    return page.evaluate("() => Object.values(window.cambioViewer.frames).reduce((a, b) => a + b)")


def test_slow_paused_and_several_browsers_never_hold_up_the_graph() -> None:
    watched = (topics.image_topic("left"), topics.JOINT_STATES)
    # the viewer and the browser at the graph's priority: what is checked must hold however
    # the CPU is shared (the default priorities' cost on the graph: benchmarks/viewer.py)
    with browser_turn(), launched(LAUNCH, timeout=30) as graph, \
            GraphClient(master=graph.master) as client, chromium(nice=0) as browser:
        match = graph.wait_for_output(r"viewer at http://127\.0\.0\.1:(\d+)/", timeout=30)[0]
        port = int(match.group(1))
        for topic in watched:
            client.subscribe(topic, m.Image if topic != topics.JOINT_STATES else m.JointState)
            client.wait_for(topic, timeout=30)

        url = f"http://127.0.0.1:{port}/"
        *readers, paused = open_viewers(browser, url, 3)
        cdp = paused.context.new_cdp_session(paused)
        cdp.send("Debugger.enable")
        cdp.send("Debugger.pause")
        stalled = stalled_socket(port)
        try:
            client.spin_for(2.0)
            drawn = [frames_drawn(p) for p in readers]
            for topic in watched:
                client.inbox[topic].clear()
            start = time.time()
            client.spin_for(WINDOW_S)
            end = time.time()
            client.spin_for(0.5)  # what was stamped in the window and is still on its way
            drawn_after = [frames_drawn(p) for p in readers]
        finally:
            stalled.close()
            cdp.send("Debugger.resume")
        resumed = frames_drawn(paused)
        deadline = time.monotonic() + 30
        while frames_drawn(paused) == resumed and time.monotonic() < deadline:
            client.spin_for(0.1)
        resumed_after = frames_drawn(paused)
    # the graph never waits on a browser: its control ticks and eye renders went on. Held up
    # by the paused page, it would publish nothing for as long as the page stays paused (the
    # whole window): no gap reaches half of it, however busy the machine.
    for topic in watched:
        check_never_stopped(stamps(client, topic), start, end, topic, WINDOW_S / 2)
    # each reading page kept drawing new frames beside the stalled and the paused one (how
    # many a second depends on the CPU the browser gets: docs/benchmarks.md)
    for before, after in zip(drawn, drawn_after, strict=True):
        assert after > before, (drawn, drawn_after)
    # the paused page was kept, not dropped, and got new frames once it read again
    assert resumed_after > resumed, (resumed, resumed_after)
    assert "Traceback" not in graph.output()
