"""The viewer's layout in a real headless Chromium against the default graph, at a laptop's and
a desktop's width: nothing overlaps, nothing moves when the first request is listed, the eyes are
the largest views, little of the page is blank, the plots' labels lie off their traces, the
plots have history from before the page opened, and a request made elsewhere (as ``cambio
look`` makes it) is listed once, with the same one point as the gaze panel."""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator

import numpy as np
import pytest

from cambio import messages as m
from cambio.messages import topics
from cambio.requests import new_request_id
from cambio.runtime import GraphClient
from tests.support.browser import ARTIFACTS, browser_turn, chromium, first_hello, open_viewer
from tests.support.graph import REPO_ROOT, launched

pytestmark = pytest.mark.processes

WINDOWS = ((1280, 800), (1920, 1080))
CELLS = ("#view-left", "#view-right", "#state", "#view-overview", "#aux", "#steer", "#joints",
         "#graph")
"""The page's grid cells."""
LEAVES = ("header", ".frame", "figcaption", ".legend", ".plot", "h2", "table", "#recognition",
          "#requests", "#errors", "form", "#params")
"""What a user reads, none of which may overlap another."""
MAX_BLANK = 0.25
"""Most of the page's area below the header that no cell's content covers."""
HISTORY_BEFORE_S = 6.0
"""How long the graph runs before the first page opens."""

BOXES_JS = """selectors => Object.fromEntries(selectors.map(s => [s,
    [...document.querySelectorAll(s)].map(e => { const r = e.getBoundingClientRect();
        return [r.x + scrollX, r.y + scrollY, r.width, r.height]; })]))"""


class Live:
    def __init__(self, graph, client: GraphClient, browser, url: str, started: float):
        self.graph, self.client, self.browser, self.url = graph, client, browser, url
        self.started = started


@pytest.fixture(scope="module")
def live() -> Iterator[Live]:
    # the viewer and the browser at the graph's priority, as a page's tests need (with the
    # browser at its default lower one, one window took 116 s in a fresh-clone run, 16 s in another)
    args = {"recognize": "true"}
    with browser_turn(), launched(REPO_ROOT / "tests" / "support" /
                                  "viewer_at_graph_priority.yaml", args, timeout=60) as graph, \
            GraphClient(master=graph.master) as client, chromium(nice=0) as browser:
        url = graph.wait_for_output(r"viewer at (http://\S+)", timeout=120)[0].group(1)
        client.subscribe(topics.GAZE_STATE, m.GazeState)
        client.wait_for(topics.JOINT_STATES, timeout=120, msg_type=m.JointState)
        yield Live(graph, client, browser, url, time.time())


def boxes(page, selectors) -> dict[str, list[list[float]]]:
    return page.evaluate(BOXES_JS, list(selectors))


def overlap(a, b) -> float:
    """Area (px²) two boxes [x, y, w, h] share."""
    w = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
    h = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
    return max(w, 0.0) * max(h, 0.0)


def covered_fraction(region, rects, cell_px: float = 4.0) -> float:
    """The share of ``region`` [x, y, w, h] that ``rects`` cover, on a grid of ``cell_px``."""
    x0, y0, w, h = region
    grid = np.zeros((int(np.ceil(h / cell_px)), int(np.ceil(w / cell_px))), bool)
    for x, y, rw, rh in rects:
        c0, c1 = int((x - x0) // cell_px), int(np.ceil((x + rw - x0) / cell_px))
        r0, r1 = int((y - y0) // cell_px), int(np.ceil((y + rh - y0) / cell_px))
        grid[max(r0, 0):max(r1, 0), max(c0, 0):max(c1, 0)] = True
    return float(grid.mean())


def ready(page) -> None:
    """Everything a page shows before any request: frames of every view, the graph, the
    parameters, the state, the plots."""
    page.wait_for_function("""() => { const v = window.cambioViewer;
        return ['left', 'right', 'overview', 'left_depth', 'right_depth', 'fovea', 'saliency']
                   .every(c => (v.frames[c] || 0) > 0)
            && document.querySelectorAll('#nodes tbody tr').length >= 6
            && document.querySelectorAll('#params select').length === 3
            && document.querySelector('#gaze tbody').dataset.phase
            && document.querySelectorAll('#joints-legend .item').length === 5
            && v.plots['joints-plot'] && v.plots['error-plot']; }""", timeout=240_000)


def assert_nothing_overlaps(layout: dict, width: int) -> None:
    cells = [(s, b) for s in CELLS for b in layout[s]]
    assert len(cells) == len(CELLS), "a grid cell is missing"
    for (sa, a), (sb, b) in itertools.combinations(cells, 2):
        assert overlap(a, b) < 1.0, f"{sa} and {sb} overlap at {width} px: {a} {b}"
    leaves = [(s, b) for s in LEAVES for b in layout[s] if b[2] > 0 and b[3] > 0]
    for (sa, a), (sb, b) in itertools.combinations(leaves, 2):
        assert overlap(a, b) < 1.0, f"{sa} {a} and {sb} {b} overlap at {width} px"
    for s, b in leaves + cells:
        assert b[0] >= 0 and b[0] + b[2] <= width + 0.5, f"{s} {b} is outside the {width} px page"


def assert_plot_labels_off_the_traces(page) -> None:
    plots = page.evaluate("() => window.cambioViewer.plots")
    for name, p in plots.items():
        area = [p["area"][k] for k in ("x", "y", "w", "h")]
        labels = [[lb[k] for k in ("x", "y", "w", "h")] for lb in p["labels"]]
        texts = [lb["text"] for lb in p["labels"]]
        assert "0 s" in texts and any(t.startswith("−") for t in texts), (name, texts)
        assert sum(t[0].isdigit() or t.startswith("-") for t in texts) >= 3, (name, texts)
        for text, box in zip(texts, labels, strict=True):
            assert overlap(box, area) == 0.0, f"{name}: label {text!r} {box} over the traces {area}"
        for a, b in itertools.combinations(labels, 2):
            assert overlap(a, b) == 0.0, f"{name}: labels {a} and {b} overlap"


def request_from_elsewhere(live: Live, name: str) -> m.GazeState:
    """What ``cambio look --object NAME`` does: publish an attention request, wait for its
    final state."""
    rid = new_request_id()
    live.client.publish(topics.ATTENTION_REQUEST, m.AttentionRequest(
        kind="object", request_id=rid, object=name))
    return live.client.wait_for(topics.GAZE_STATE, lambda s: s.request_id == rid
                                and s.phase in m.FINAL_PHASES, timeout=240, msg_type=m.GazeState)


@pytest.mark.parametrize("width,height", WINDOWS)
def test_the_layout_holds_still_and_nothing_overlaps(live: Live, width: int, height: int) -> None:
    wait = live.started + HISTORY_BEFORE_S - time.time()
    if wait > 0:
        live.client.spin_for(wait)
    page = open_viewer(live.browser, live.url, width, height)
    page.set_default_timeout(240_000)  # a loaded machine is slow, not wrong
    try:
        # history from before the page connected: the node kept it and sent it first (judged
        # on when the page's hello came, not on how long a loaded machine took to open it)
        connected, hello = first_hello(page)
        oldest = hello["joints"][0][0]
        assert oldest < connected - HISTORY_BEFORE_S / 2, (oldest, connected)
        ready(page)
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / f"viewer-{width}-before-request.png"), full_page=True)
        before = boxes(page, CELLS + LEAVES)
        inner = page.evaluate("() => document.documentElement.clientWidth")  # less a scrollbar
        assert inner > width - 20
        assert_nothing_overlaps(before, inner)
        assert page.evaluate("() => document.documentElement.scrollWidth") <= inner
        main = boxes(page, ["main"])["main"][0]
        leaves = [b for s in LEAVES if s != "header" for b in before[s]]
        blank = 1.0 - covered_fraction(main, leaves)
        assert blank <= MAX_BLANK, f"{blank:.0%} of the page at {width} px is blank"
        frames = boxes(page, [".eye .frame", ".overview .frame", ".aux .frame"])
        eye_area = min(b[2] * b[3] for b in frames[".eye .frame"])
        others = [b[2] * b[3] for s in (".overview .frame", ".aux .frame") for b in frames[s]]
        assert eye_area > max(others), (frames, width)
        assert before["#state"][0][1] == pytest.approx(before["#view-left"][0][1])
        assert_plot_labels_off_the_traces(page)

        listed = page.locator("#requests li").count()
        state = request_from_elsewhere(live, "green_box")
        assert state.phase == "fixated"
        item = page.locator(f'#requests li[data-request-id="{state.request_id}"]')
        page.wait_for_function("id => { const li = document.querySelector("
                               "`#requests li[data-request-id=\"${id}\"]`);"
                               " return li && li.dataset.final === 'true'; }",
                               arg=str(state.request_id), timeout=240_000)
        assert page.locator("#requests li").count() == listed + 1  # listed once
        assert item.get_attribute("data-source") == "topic"
        assert item.get_attribute("data-phase") == "fixated"
        page.wait_for_function("id => document.querySelector('#gaze td[data-row=\"request\"]')"
                               ".textContent.startsWith(String(id))", arg=state.request_id,
                               timeout=240_000)
        point = "[" + ", ".join(f"{v:.3f}" for v in state.target) + "] m"
        assert point in item.inner_text()
        assert page.locator('#gaze td[data-row="target"]').inner_text() == point
        time.sleep(1.0)
        after = boxes(page, CELLS + LEAVES)
        page.screenshot(path=str(ARTIFACTS / f"viewer-{width}.png"), full_page=True)
        for selector in CELLS + LEAVES:
            assert len(after[selector]) == len(before[selector]), selector
            for a, b in zip(before[selector], after[selector], strict=True):
                assert np.allclose(a, b, atol=1.0), (
                    f"{selector} moved when the first request was listed at {width} px: "
                    f"{a} -> {b}")
    finally:
        page.close()
