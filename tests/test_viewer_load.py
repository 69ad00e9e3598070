"""Browsers never back up the graph: with two pages reading, one paused and a raw socket that
never reads, the control rate holds, the eye renders go on, the reading pages keep getting
frames and the viewer's memory stays bounded."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from cambio import messages as m
from cambio.messages import topics
from cambio.runtime import GraphClient
from tests.support.browser import chromium, open_viewer, stalled_socket
from tests.support.graph import launched

pytestmark = pytest.mark.processes


def rates(client: GraphClient, seconds: float) -> dict[str, float]:
    """Messages a second on the left eye's image and the joint states, counted by their stamps
    within ``seconds`` from now (so a backlog read late is not counted)."""
    watched = (topics.image_topic("left"), topics.JOINT_STATES)
    client.spin_for(0.5)
    for topic in watched:
        client.inbox[topic].clear()
    start = time.time()
    client.spin_for(seconds)
    end = time.time()
    client.spin_for(0.5)
    return {t: sum(start <= s.header.stamp < end for s in client.inbox[t]) / seconds
            for t in watched}


def rss_bytes(pid: int) -> int:
    return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def frames_drawn(page) -> int:
    return page.evaluate("() => Object.values(window.cambioViewer.frames).reduce((a, b) => a + b)")


def test_slow_paused_and_several_browsers_do_not_slow_the_graph() -> None:
    args = {"decision_mode": "idle", "viewer": "true", "viewer_port": 0, "recognize": "false"}
    with launched("default", args, timeout=30) as graph, \
            GraphClient(master=graph.master) as client, chromium() as browser:
        match = graph.wait_for_output(r"viewer at http://127\.0\.0\.1:(\d+)/", timeout=30)[0]
        port = int(match.group(1))
        viewer_pid = graph.pids()["viewer"][-1]
        client.subscribe(topics.image_topic("left"), m.Image)
        client.subscribe(topics.JOINT_STATES, m.JointState)
        client.wait_for(topics.JOINT_STATES, timeout=30)
        client.wait_for(topics.image_topic("left"), timeout=30)
        client.spin_for(2.0)
        baseline = rates(client, 4.0)

        url = f"http://127.0.0.1:{port}/"
        readers = [open_viewer(browser, url) for _ in range(2)]
        paused = open_viewer(browser, url)
        cdp = paused.context.new_cdp_session(paused)
        cdp.send("Debugger.enable")
        cdp.send("Debugger.pause")
        stalled = stalled_socket(port)
        try:
            client.spin_for(2.0)
            drawn = [frames_drawn(p) for p in readers]
            memory = rss_bytes(viewer_pid)
            loaded = rates(client, 4.0)
            memory_growth = rss_bytes(viewer_pid) - memory
            drawn_after = [frames_drawn(p) for p in readers]
        finally:
            stalled.close()
            cdp.send("Debugger.resume")
    # the control loop is timer-driven and light: browsers must not slow it. The eye renders
    # are CPU-bound (Mesa on the CPU), and the browsers' own drawing shares the machine's
    # cores with them, so they may slow by that share; held-up sockets would stop them.
    assert loaded[topics.JOINT_STATES] >= 0.85 * baseline[topics.JOINT_STATES], (baseline, loaded)
    left = topics.image_topic("left")
    assert loaded[left] >= 0.6 * baseline[left], (baseline, loaded)
    assert baseline[topics.JOINT_STATES] > 80 and baseline[topics.image_topic("left")] > 20
    # each reading page kept drawing new frames beside the stalled and the paused one (how
    # many a second depends on the CPU the browser gets: docs/benchmarks.md)
    for before, after in zip(drawn, drawn_after, strict=True):
        assert after > before, (drawn, drawn_after)
    assert memory_growth < 30 * 2**20, f"the viewer grew by {memory_growth / 2**20:.1f} MiB"
    assert "Traceback" not in graph.output()
