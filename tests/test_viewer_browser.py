"""The viewer in a real headless Chromium against a live graph: the page loads and updates, a
click on an object in the overview fixates that object's surface, a click on background says
no surface, bad input is an error on the page that changes nothing, and the live parameters
change the nodes'."""

from __future__ import annotations

import collections
import math
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

from cambio import messages as m
from cambio.kinematics import HeadDescription, eye_errors
from cambio.messages import topics
from cambio.runtime import GraphClient
from tests.support.browser import ARTIFACTS, browser_turn, chromium, open_viewer
from tests.support.control_harness import fixation_direction_error_deg
from tests.support.graph import REPO_ROOT, launched

pytestmark = pytest.mark.processes

CAP_S = 120.0
VIEWER_AT_GRAPH_PRIORITY = REPO_ROOT / "tests" / "support" / "viewer_at_graph_priority.yaml"
"""The longest a wait for the page may take: a cap that ends a test which would hang, several
times what a request takes on a loaded 2-core machine (click-to-fixated p99 2.9 s,
docs/benchmarks.md), since one saturated far beyond that took over 30 s."""
HEAD = HeadDescription()
BALL = {"center": np.array([1.2, 0.25, -0.1]), "radius": 0.1}
SCENE = textwrap.dedent(f"""\
    # two objects and another agent in the open: the overview sees background around them
    objects:
      - {{name: ball, shape: sphere, radius: {BALL["radius"]}, position: {BALL["center"].tolist()},
         color: [0.9, 0.15, 0.1]}}
      - {{name: crate, shape: box, size: [0.2, 0.2, 0.2], position: [1.4, -0.35, -0.1],
         color: [0.2, 0.6, 0.3]}}
    avatars:
      - {{name: bob, position: [2.6, 0.6, 0.0], orientation_deg: [0, 0, 200]}}
    overview: {{position: [-1.0, -1.0, 0.8], look_at: [1.2, 0.0, -0.1], fov_deg: 60,
               width: 512, height: 384}}
    light: {{direction: [-0.4, 0.3, 1.0], ambient: 0.35}}
    background: [0.1, 0.1, 0.12]
    """)


class Live:
    def __init__(self, graph, client: GraphClient, page, url: str):
        self.graph, self.client, self.page, self.url = graph, client, page, url


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    scene = tmp_path_factory.mktemp("scene") / "open.yaml"
    scene.write_text(SCENE)
    args = {"scene": scene, "recognize": "true"}
    # the viewer and the browser at the graph's priority: these tests are of the page, and at
    # the default lower one, on a saturated machine, the page answered no query within 30 s
    # and the viewer took no click within 120 s (the graph's cost of browsers at that
    # priority: tests/test_viewer_load.py, benchmarks/viewer.py)
    with browser_turn(), launched(VIEWER_AT_GRAPH_PRIORITY, args, timeout=30) as graph, \
            GraphClient(master=graph.master) as client, chromium(nice=0) as browser:
        url = graph.wait_for_output(r"viewer at (http://\S+)", timeout=30)[0].group(1)
        client.wait_for(topics.GAZE_STATE, timeout=30, msg_type=m.GazeState)
        client.inbox[topics.JOINT_STATES] = collections.deque(maxlen=100)  # the newest only
        client.subscribe(topics.JOINT_STATES, m.JointState)
        yield Live(graph, client, open_viewer(browser, url), url)


def overview_pixel(info: m.CameraInfo, world: np.ndarray) -> tuple[float, float]:
    """Pinhole projection of a world point (m) into the camera (pixels), worked out here."""
    pose = np.asarray(info.pose, float).reshape(4, 4)
    x, y, z = pose[:3, :3].T @ (world - pose[:3, 3])
    assert z > 0
    return info.fx * x / z + info.cx, info.fy * y / z + info.cy


def assert_eyes_on(client: GraphClient, state: m.GazeState, target: np.ndarray) -> None:
    """Both eyes on ``target`` (m, world), from the joints the head rests at once ``state``
    said fixated. "fixated" leaves each eye 0.1° of error, which moves the axes' crossing by
    centimetres along the line of sight at a metre: judged by angles, not distances."""
    client.spin_for(0.3)
    joints = np.asarray(client.inbox[topics.JOINT_STATES][-1].position)
    assert max(eye_errors(HEAD, joints, target).values()) < math.radians(0.2), joints
    assert fixation_direction_error_deg(HEAD, joints, state.fixation, target) < 0.3


def click_camera(page, camera: str, u: float, v: float, size: tuple[int, int]) -> None:
    """Click the page's view of ``camera`` at image pixel (u, v) of an image of ``size``, once
    the page is connected and shows that camera's image. A page that lost its connection
    meanwhile (a loaded machine misses the server's pings, and the page reconnects) refuses
    the click with its "not connected" error, and the click is made again, as a user would."""
    for _ in range(5):
        page.wait_for_function(
            """cam => document.querySelector('#connection').dataset.state === 'open'
                      && Number(document.querySelector(`img[data-camera="${cam}"]`)
                                .dataset.width) > 0""", arg=camera, timeout=CAP_S * 1000)
        errors = page.evaluate("() => window.cambioViewer.errorCount")
        view = page.locator(f'img[data-camera="{camera}"]')
        box = view.bounding_box()
        # a click relative to the view, which Playwright scrolls into the viewport first (a
        # click at page coordinates outside the viewport reaches nothing)
        view.click(position={"x": box["width"] * u / size[0], "y": box["height"] * v / size[1]})
        if page.evaluate("() => window.cambioViewer.errorCount") == errors:
            return
        error = page.locator("#errors li").first.inner_text()
        assert "not connected" in error, error  # any other error is the page's answer
    raise AssertionError("the page lost its connection at each of 5 clicks")


def newest_outcome(page, previous: str | None, timeout_s: float = CAP_S) -> dict:
    """The page's newest request once it has a final phase (it must be a new one); on a
    timeout, the failure says what the page showed: its connection, its requests, its errors."""
    try:
        page.wait_for_function(
            """prev => { const li = document.querySelector('#requests li');
                         return li && li.dataset.requestId !== prev && li.dataset.final === 'true'; }""",
            arg=previous or "", timeout=timeout_s * 1000)
    except PlaywrightTimeoutError:
        shown = page.evaluate("""() => ({
            connection: document.querySelector('#connection').textContent,
            requests: [...document.querySelectorAll('#requests li')].map(li =>
                `${li.dataset.requestId} ${li.dataset.phase} final=${li.dataset.final}: ${li.innerText}`),
            errors: [...document.querySelectorAll('#errors li')].map(li => li.innerText),
            lastClickAt: window.cambioViewer.lastClickAt, now: performance.now()})""")
        raise AssertionError(f"no new final outcome after request {previous} within "
                             f"{timeout_s:g} s; the page showed {shown}") from None
    li = page.locator("#requests li").first
    return {"request_id": int(li.get_attribute("data-request-id")),
            "phase": li.get_attribute("data-phase"), "text": li.inner_text()}


def first_request_id(page) -> str | None:
    li = page.locator("#requests li")
    return li.first.get_attribute("data-request-id") if li.count() else None


def new_error(page, action) -> str:
    """The text of the error the page shows after ``action()``."""
    seen = page.evaluate("() => window.cambioViewer.errorCount")
    action()
    page.wait_for_function("n => window.cambioViewer.errorCount > n", arg=seen, timeout=10_000)
    return page.locator("#errors li").first.inner_text()


def eye_pixels(page, camera: str) -> np.ndarray:
    """The pixels the page draws for ``camera`` (read back from the browser's canvas)."""
    data = page.evaluate("""async camera => {
        const img = document.querySelector(`img[data-camera="${camera}"]`);
        while (!(img.complete && img.naturalWidth)) await new Promise(r => setTimeout(r, 10));
        const c = document.createElement('canvas');
        c.width = img.dataset.width; c.height = img.dataset.height;
        const ctx = c.getContext('2d'); ctx.drawImage(img, 0, 0);
        return Array.from(ctx.getImageData(0, 0, c.width, c.height).data); }""", camera)
    return np.asarray(data, np.uint8)


def changed_screenshot(page, selector: str, before: bytes, timeout_s: float = 30.0) -> None:
    """Wait until a screenshot of ``selector`` differs from ``before`` (the page drew anew);
    fails after ``timeout_s`` s naming the element."""
    deadline = time.monotonic() + timeout_s
    while page.locator(selector).screenshot() == before:
        assert time.monotonic() < deadline, f"{selector} drew nothing new in {timeout_s:g} s"
        page.wait_for_timeout(50)


def changed_pixels(page, camera: str, before: np.ndarray, mean_change: float,
                   timeout_s: float = 30.0) -> None:
    """Wait until the page's pixels of ``camera`` differ from ``before`` by more than
    ``mean_change`` (of 255) on average; fails after ``timeout_s`` s with the last change."""
    deadline = time.monotonic() + timeout_s
    while (change := np.abs(eye_pixels(page, camera).astype(int)
                            - before.astype(int)).mean()) <= mean_change:
        assert time.monotonic() < deadline, (f"the page's {camera} view changed by {change:.2f} "
                                             f"on average in {timeout_s:g} s, not {mean_change}")
        page.wait_for_timeout(100)


def test_the_page_loads_with_every_view_and_the_graph(live: Live) -> None:
    page = live.page
    for selector in ('img[data-camera="left"]', 'img[data-camera="right"]',
                     'img[data-camera="overview"]', "#depth-left", "#depth-right"):
        # each view is sized by its first frame, which may come after the cameras' (the depths)
        page.wait_for_function("s => document.querySelector(s)?.dataset.width", arg=selector,
                               timeout=CAP_S * 1000)
        assert int(page.locator(selector).get_attribute("data-width")) > 0, selector
    page.wait_for_function("() => (window.cambioViewer.frames.fovea || 0) > 0", timeout=20_000)
    page.wait_for_function("() => (window.cambioViewer.frames.saliency || 0) > 0",
                           timeout=20_000)
    assert int(page.locator("#saliency").get_attribute("data-width")) == 256  # 64 cells × 4
    sizes = [[int(page.locator(f'img[data-camera="{c}"]').get_attribute(f"data-{k}"))
              for k in ("width", "height")] for c in ("left", "overview")]
    assert sizes == [[256, 256], [512, 384]]
    page.wait_for_function("() => document.querySelectorAll('#nodes tbody tr').length >= 5",
                           timeout=10_000)
    names = page.locator("#nodes tbody tr td:first-child").all_inner_texts()
    assert {"environment", "perception", "control", "decision", "viewer"} <= set(names)
    assert page.locator("#gaze tbody").get_attribute("data-phase")
    options = page.locator("#object option").all_inner_texts()
    assert options == ["ball", "crate", "bob"]


def test_a_click_on_an_object_fixates_its_surface_and_the_eyes_update(live: Live) -> None:
    page, client = live.page, live.client
    info = client.wait_for(topics.image_topic("overview"), timeout=10, msg_type=m.Image).camera
    u, v = overview_pixel(info, BALL["center"])
    before = eye_pixels(page, "left")
    shot_before = page.locator('img[data-camera="left"]').screenshot()
    previous = first_request_id(page)
    client.inbox.get(topics.GAZE_STATE, []).clear()
    click_camera(page, "overview", u, v, (info.width, info.height))
    page.wait_for_function("prev => { const li = document.querySelector('#requests li');"
                           " return li && li.dataset.requestId !== prev; }",
                           arg=previous or "", timeout=10_000)
    changed_screenshot(page, 'img[data-camera="left"]', shot_before)  # drawn while it moves
    outcome = newest_outcome(page, previous)
    assert outcome["phase"] == "fixated", outcome
    state = client.wait_for(topics.GAZE_STATE, lambda s: s.request_id == outcome["request_id"]
                            and s.phase == "fixated", timeout=10, msg_type=m.GazeState)
    assert state.object == "ball"
    # the click's ray passes through the ball's centre: it meets the surface a radius short of it
    camera = np.asarray(info.pose, float).reshape(4, 4)[:3, 3]
    toward = (BALL["center"] - camera) / np.linalg.norm(BALL["center"] - camera)
    surface = BALL["center"] - BALL["radius"] * toward
    target = np.asarray(state.target)
    assert abs(np.linalg.norm(target - BALL["center"]) - BALL["radius"]) < 0.003, target
    assert np.linalg.norm(target - surface) < 0.01, (target, surface)
    # (the click is resolved at a pixel's centre, up to 4 mm across the ray at the ball)
    assert_eyes_on(client, state, target)
    assert "on ball" in outcome["text"]
    # the page draws the eye's new view: its pixels differ from those before, on average
    changed_pixels(page, "left", before, 2.0)
    # the ball is now in the middle of the left eye's view: the page marks the fixation there
    page.wait_for_function("() => { const m = window.cambioViewer.marks.left;"
                           " return m && m.fixation && Math.hypot(m.fixation[0] - 128,"
                           " m.fixation[1] - 128) < 3; }", timeout=10_000)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "viewer.png"))


def test_a_click_on_background_reports_no_surface(live: Live) -> None:
    page, client = live.page, live.client
    depth = client.wait_for(topics.depth_topic("overview"), timeout=10, msg_type=m.Depth)
    background = np.argwhere(~np.isfinite(depth.depth))
    assert len(background)
    rows, cols = background[:, 0], background[:, 1]
    pick = background[np.argmin(np.abs(rows - 20) + np.abs(cols - depth.depth.shape[1] // 2))]
    previous = first_request_id(page)
    click_camera(page, "overview", pick[1] + 0.5, pick[0] + 0.5,
                 (depth.camera.width, depth.camera.height))
    outcome = newest_outcome(page, previous)
    assert outcome["phase"] == "no_surface", outcome
    assert "no surface" in outcome["text"]


BAD_INPUT = [
    ("{not json", "not JSON"),
    ('{"op": "look", "camera": "left", "pixel": [256, 10]}', "outside the left image"),
    ('{"op": "look", "camera": "overview", "pixel": [-0.5, 10]}', "outside the overview image"),
    ('{"op": "look", "camera": "left", "pixel": [1e308, 1e308]}', "outside any image"),
    ('{"op": "look", "camera": "back", "pixel": [1, 1]}', "camera must be one of"),
    ('{"op": "look", "camera": "left", "pixel": [1]}', "needs 2 numbers"),
    ('{"op": "look", "object": "unicorn"}', "no object 'unicorn' in the scene"),
    ('{"op": "look", "world": [1, "a", 0]}', "needs 3 numbers"),
    ('{"op": "look", "world": [1, 0, 0], "object": "ball"}', "exactly one of"),
    ('{"op": "fly"}', "unknown op 'fly'"),
    ('[1, 2]', "expected a JSON object"),
    ('{"op": "set_param", "name": "backend", "value": "x"}', "no live parameter 'backend'"),
    ('{"op": "set_param", "name": "policy", "value": "lazy"}', "policy"),
]


def test_bad_input_from_the_page_is_a_visible_error_and_changes_nothing(live: Live) -> None:
    page, client = live.page, live.client
    client.subscribe(topics.ATTENTION_REQUEST, m.AttentionRequest)
    requests = client.inbox[topics.ATTENTION_REQUEST]
    client.spin_for(0.5)
    requests.clear()
    policy_before = client.node_request("control", {"op": "get_param", "name": "policy"})
    listed = page.locator("#requests li").count()
    for text, expected in BAD_INPUT:
        shown = new_error(page, lambda t=text: page.evaluate(
            "text => window.cambioViewer.socket.send(text)", t))
        assert expected in shown, (text, shown)
    # the world-point entry refuses what is not a number before anything is sent
    page.fill("#world-x", "1"), page.fill("#world-y", "north"), page.fill("#world-z", "0")
    assert "three numbers" in new_error(page, lambda: page.click("#world-form button"))
    client.spin_for(1.0)
    assert list(requests) == []
    assert page.locator("#requests li").count() == listed
    assert client.node_request("control", {"op": "get_param", "name": "policy"}) == policy_before


def test_live_parameters_and_looks_by_name_and_world_point(live: Live) -> None:
    page, client = live.page, live.client
    page.wait_for_selector("#param-policy option", state="attached", timeout=10_000)
    assert page.locator("#param-policy option").all_inner_texts() == ["thesis", "thesis_literal", "human"]
    assert page.locator("#param-decision_mode").input_value() == "idle"
    page.select_option("#param-policy", "human")
    deadline = time.monotonic() + 10
    while client.node_request("control", {"op": "get_param", "name": "policy"})["value"] != "human":
        assert time.monotonic() < deadline, "the policy did not reach control"
        client.spin_for(0.1)
    page.select_option("#param-policy", "thesis")
    previous = first_request_id(page)
    page.select_option("#object", "crate")
    page.click("#object-form button")
    outcome = newest_outcome(page, previous)
    assert outcome["phase"] == "fixated" and "object 'crate'" in outcome["text"]
    page.select_option("#object", "bob")
    page.click("#object-form button")
    outcome = newest_outcome(page, str(outcome["request_id"]))
    assert outcome["phase"] == "fixated" and "on bob" in outcome["text"]
    previous = str(outcome["request_id"])
    for axis, value in zip("xyz", (1.0, 0.0, math.inf), strict=True):
        page.fill(f"#world-{axis}", str(value))
    assert "three numbers" in new_error(page, lambda: page.click("#world-form button"))
    page.fill("#world-z", "0.1")
    page.click("#world-form button")
    outcome = newest_outcome(page, previous)
    assert outcome["phase"] == "fixated" and "world [1, 0, 0.1]" in outcome["text"]
    state = client.wait_for(topics.GAZE_STATE, lambda s: s.request_id == outcome["request_id"]
                            and s.phase == "fixated", timeout=10, msg_type=m.GazeState)
    assert state.target == [1.0, 0.0, 0.1]
    assert_eyes_on(client, state, np.array(state.target))


def test_a_taken_port_stops_the_viewer_with_a_line_naming_it() -> None:
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with launched("viewer", {"port": port}) as graph:
            graph.wait_for_output(rf"the viewer's port {port} on 127.0.0.1 is in use", timeout=30)
            graph.wait_for_output(r"viewer.* exited.*2|status 2", timeout=10)
    assert "Traceback" not in graph.output()


def test_viewer_false_leaves_it_out(tmp_path: Path) -> None:
    from cambio.launcher import load_launch

    for name in ("default", "meeting", "dynamixel"):
        assert "viewer" in {n.name for n in load_launch(name).nodes}, name
        assert "viewer" not in {n.name for n in load_launch(name, {"viewer": "false"}).nodes}
    node = [n for n in load_launch("meeting", {"viewer_port": "9123", "viewer_host": "0.0.0.0"}
                                   ).nodes if n.name == "viewer"][0]
    assert (node.parameters["port"], node.parameters["host"]) == (9123, "0.0.0.0")


def test_a_request_overtaken_by_a_newer_one_is_shown_preempted(live: Live) -> None:
    page = live.page
    # Both sent at once, so the overtaking is a fact of the test, not of how fast the head is:
    # the first (far up left, a long neck move) cannot have ended when the second comes.
    page.evaluate("""() => { const s = window.cambioViewer.socket;
                           s.send(JSON.stringify({op: 'look', world: [1.0, 2.0, 1.0]}));
                           s.send(JSON.stringify({op: 'look', world: [1.0, -0.3, 0.0]})); }""")
    phases = page.wait_for_function(
        """() => { const phase = text => { const li = Array.from(
                       document.querySelectorAll('#requests li')).find(
                       li => li.innerText.includes(text));
                     return li && li.dataset.final === 'true' ? li.dataset.phase : null; };
                   const newer = phase('world [1, -0.3, 0]'), older = phase('world [1, 2, 1]');
                   return newer && older ? [newer, older] : null; }""",
        timeout=CAP_S * 1000).json_value()
    assert phases == ["fixated", "preempted"]


def test_a_point_the_head_cannot_fixate_is_shown_with_the_reason(live: Live) -> None:
    page, client = live.page, live.client
    previous = first_request_id(page)
    for axis, value in zip("xyz", (-2.0, 0.0, 0.1), strict=True):  # behind the head
        page.fill(f"#world-{axis}", str(value))
    page.click("#world-form button")
    outcome = newest_outcome(page, previous)
    state = client.wait_for(topics.GAZE_STATE, lambda s: s.request_id == outcome["request_id"]
                            and s.phase == outcome["phase"], timeout=10, msg_type=m.GazeState)
    assert outcome["phase"] in ("unreachable", "invalid"), outcome
    assert state.reason and f"({state.reason})" in outcome["text"]
