"""The viewer with a group of agents (`cambio launch meeting agents:=true`, the meeting of
three), in a real headless Chromium: the overview draws each agent's line of sight, ending on
the speaker's face as the test projects it, and the agent selector shows bob's eyes and sends
the page's looks as bob's requests. The browser's turn is taken before the graph starts, so
that the graph does not run while other pages hold the machine."""

from __future__ import annotations

import collections
import time
from collections.abc import Iterator

import cv2
import numpy as np
import pytest

from cambio import messages as m
from cambio.messages import topics
from cambio.render.scene_message import avatars
from cambio.runtime import GraphClient
from tests.support.browser import ARTIFACTS, browser_turn, chromium, open_viewer
from tests.support.graph import LIGHT_RATES, LaunchedGraph, cambio_speak, launched
from tests.test_agents_graph import AGENTS, NODES, SCENE, all_look_at, gaze_topic

pytestmark = pytest.mark.processes


@pytest.fixture(scope="module")
def graph() -> Iterator[LaunchedGraph]:
    args = {"scene": SCENE, "agents": "true", **LIGHT_RATES, "rate_hz": 10, "viewer": "true",
            "viewer_port": 0, "renderers": 2}
    with browser_turn(), launched("meeting", args) as graph:
        graph.wait_for_nodes(NODES | {"viewer"}, timeout=60)
        yield graph


def eye_pixels(page, camera: str) -> np.ndarray:
    """The pixels the page draws for ``camera`` (RGBA, read back from the browser's canvas)."""
    data = page.evaluate("""async camera => {
        const img = document.querySelector(`img[data-camera="${camera}"]`);
        while (!(img.complete && img.naturalWidth)) await new Promise(r => setTimeout(r, 10));
        const c = document.createElement('canvas');
        c.width = img.naturalWidth; c.height = img.naturalHeight;
        const ctx = c.getContext('2d'); ctx.drawImage(img, 0, 0);
        return Array.from(ctx.getImageData(0, 0, c.width, c.height).data); }""", camera)
    return np.asarray(data, np.uint8)


def overview_pixel(info: m.CameraInfo, world: np.ndarray) -> np.ndarray:
    """Pinhole projection of a world point (m) into the camera (pixels), worked out here."""
    pose = info.pose_matrix()
    x, y, z = pose[:3, :3].T @ (world - pose[:3, 3])
    assert z > 0
    return np.array([info.fx * x / z + info.cx, info.fy * y / z + info.cy])


def test_the_viewer_draws_where_each_agent_looks_and_shows_the_one_selected(graph) -> None:
    url = graph.wait_for_output(r"viewer at (http://\S+)", timeout=30)[0].group(1)
    done = cambio_speak(graph, "carol")
    assert done.returncode == 0, done.stdout + done.stderr
    with GraphClient(master=graph.master) as c, GraphClient(master=graph.master) as record, \
            chromium() as browser:
        record.subscribe(topics.SCENE, m.Scene)  # every scene, read when needed
        c.subscribe(topics.SCENE, m.Scene)
        for a in AGENTS:
            c.subscribe(gaze_topic(a), m.GazeState)
        all_look_at(c, "carol", timeout=40)
        c.subscribe(topics.image_topic("overview"), m.Image)
        overview = c.wait_for(topics.image_topic("overview"), timeout=10, msg_type=m.Image)
        page = open_viewer(browser, url)
        listeners = sorted(set(AGENTS) - {"carol"})
        deadline = time.monotonic() + 60
        while True:  # the lines of the newest marks, once every listener's ends on carol
            stamp, lines = page.evaluate("""() => {
                const svg = document.querySelector('svg.sight');
                return [svg ? svg.dataset.sceneStamp : "",
                        [...document.querySelectorAll('svg.sight g')].map(g => {
                    const l = g.querySelector('line');
                    return [g.dataset.agent, ...['x1', 'y1', 'x2', 'y2'].map(
                        a => +l.getAttribute(a))];
                })]; }""")
            scene = c.wait_for(topics.SCENE, timeout=10, msg_type=m.Scene)
            byname = {av.name: av for av in avatars(scene)}
            face = overview_pixel(overview.camera, byname["carol"].face_point(
                byname["carol"].joints))
            ends = {name: np.array([x2, y2]) for name, _, _, x2, y2 in lines}
            off = {n: float(np.linalg.norm(ends[n] - face)) for n in listeners if n in ends}
            if len(off) == len(listeners) and max(off.values()) < 8.0:
                break
            assert time.monotonic() < deadline, f"lines {lines}; carol's face at {face}"
            page.wait_for_timeout(200)
        # each line starts at that agent's face in the scene the page drew the lines from
        # (it names its stamp: an agent whose eyes fixate may still be turning its head)
        assert stamp, "the page's lines name no scene"
        drawn_from = record.wait_for(topics.SCENE, lambda sc: sc.header.stamp == float(stamp),
                                     timeout=10, msg_type=m.Scene)
        drawn_avatars = {av.name: av for av in avatars(drawn_from)}
        for name in listeners:  # every listener's line, none skipped
            av = drawn_avatars[name]
            start = np.array(next(line[1:3] for line in lines if line[0] == name))
            face = overview_pixel(overview.camera, av.face_point(av.joints))
            assert np.linalg.norm(start - face) < 1.0, (name, start, face)
        # judged as a user sees it: the lines are drawn, yellow, over the overview
        shot = page.locator("#view-overview .frame").screenshot(
            path=str(ARTIFACTS / "agents-overview.png"), timeout=120_000)
        # the agent selector: bob's eyes on the page, and the page's looks are bob's
        assert page.locator("#agent-choice").is_visible()
        assert page.eval_on_selector_all("#agent option", "os => os.map(o => o.value)") == [
            "", "bob", "carol"]
        page.select_option("#agent", "bob")
        recent = {}
        for a in ("", "bob"):  # each eye's last frames: the page may show one a little late
            topic = c.topic(topics.agent_topic(a, topics.image_topic("left")))
            recent[a] = c.inbox[topic] = collections.deque(maxlen=50)
            c.subscribe(topic, m.Image)
        c.subscribe("/bob/attention/request", m.AttentionRequest)
        deadline = time.monotonic() + 120
        diff: dict[str, float] = {}
        while True:  # the page's left eye: one of bob's frames, none of the main agent's
            drawn = eye_pixels(page, "left").reshape(256, 256, 4)[..., :3].astype(int)
            if all(recent.values()):
                diff = {a: min(float(np.abs(drawn - f.image.astype(int)).mean()) for f in box)
                        for a, box in recent.items()}
                if diff["bob"] < 1.0 and diff[""] > 5.0:
                    break
            assert time.monotonic() < deadline, f"the page never showed bob's left eye: {diff}"
            c.spin_for(0.3)
        page.screenshot(path=str(ARTIFACTS / "agents-viewer-bob.png"), timeout=120_000)
        page.select_option("#object", "table")
        page.click("#object-form button")
        asked = c.wait_for("/bob/attention/request", lambda r: r.object == "table",
                           timeout=30, msg_type=m.AttentionRequest)
        assert asked.kind == "object"
    bgr = cv2.imdecode(np.frombuffer(shot, np.uint8), cv2.IMREAD_COLOR).astype(int)
    yellow = (bgr[..., 2] > 200) & (bgr[..., 1] > 170) & (bgr[..., 0] < 90)
    assert yellow.sum() > 100, f"{yellow.sum()} yellow pixels in the overview"
