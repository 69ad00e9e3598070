"""The attention modes across processes, on the default scene, with a decision node that
cannot see the scene (tests/support/attention.yaml remaps its /env/scene away): mode
``saliency`` is the learning pass, then mode ``search`` looks for what it learned, and
``cambio search`` reports the outcome.

Where each fixation landed is checked here, from the environment's own depth and
object-identity images (a left-eye frame taken with the eye on the fixated point: the surface
at that pixel, at that depth)."""

from __future__ import annotations

import collections
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from cambio import messages as m
from cambio.camera import project, to_optical
from cambio.cli.search import start, wait_result
from cambio.decision.attention import MIN_RADIUS_M, sight_error
from cambio.messages import topics
from cambio.runtime import GraphClient, KeepAll
from tests.support.graph import REPO_ROOT, graph_env, launched

pytestmark = pytest.mark.processes

LAUNCH = REPO_ROOT / "tests" / "support" / "attention.yaml"
ON_TARGET_DEG = 0.5
MIN_VISIBLE_PX = 30
"""An object counts as in view when at least this many pixels of the eye image show it."""
SEARCH_BUDGET = 6
INHIBITION_DEG, INHIBITION_MAX_M, HALF_LIFE_S = 10.0, 0.5, 20.0
"""The decision node's defaults, which the revisit check mirrors."""


class Watch:
    """What the test sees of the graph: fixations (each with the surface it landed on),
    recognitions and left-eye depth frames."""

    def __init__(self, client: GraphClient):
        self.client = client
        self.fixations: list[m.GazeState] = []
        self.landed: dict[int, str] = {}  # index in fixations -> surface name
        self.eye: dict[int, np.ndarray] = {}  # index -> the left eye's centre there (m)
        self.recognitions: list[m.Recognition] = []
        self.depth: collections.deque[m.Depth] = collections.deque(maxlen=30)
        self.scene: m.Scene | None = None
        self._seen: set[int] = set()
        client.subscribe(topics.GAZE_STATE, m.GazeState, self._state, queue=KeepAll())
        client.subscribe(topics.RECOGNITION, m.Recognition, self.recognitions.append,
                         queue=KeepAll())
        client.subscribe(topics.depth_topic("left"), m.Depth, self._depth, queue=KeepAll())
        client.subscribe(topics.SCENE, m.Scene, self._scene)

    def _state(self, msg: m.GazeState) -> None:
        if (msg.phase == m.Phase.FIXATED and msg.target is not None
                and msg.request_id not in self._seen):
            self._seen.add(msg.request_id)  # the first fixated state of each request
            self.fixations.append(msg)

    def _scene(self, msg: m.Scene) -> None:
        self.scene = msg

    def _depth(self, frame: m.Depth) -> None:
        self.depth.append(frame)
        for i, state in enumerate(self.fixations):
            if i not in self.landed:
                name = self.surface(state, frame)
                if name is not None:
                    self.landed[i] = name
                    self.eye[i] = frame.camera.pose_matrix()[:3, 3]
                elif frame.header.stamp > state.header.stamp + 5.0:
                    self.landed[i] = "?"  # no frame with the eye on it

    def spin_until(self, done, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise AssertionError(f"{what}: not within {timeout:g} s")
            self.client.spin_for(0.05)

    def surface(self, state: m.GazeState, frame: m.Depth) -> str | None:
        """The name of the surface at a fixation's target in a left-eye frame taken after it
        with the eye on the target: the object at the target's pixel, where the depth there
        is the target's (``"?"`` for another surface); None for a frame that is not such."""
        if frame.header.stamp < state.header.stamp or np.degrees(
                sight_error(frame.camera, state.target)) > ON_TARGET_DEG:
            return None
        u, v = project(np.asarray(state.target), frame.camera)
        z = to_optical(np.asarray(state.target), frame.camera)[2]
        if not abs(float(frame.depth[int(v), int(u)]) - z) < 0.02 + 0.01 * z:
            return "?"
        return self.scene.by_id().get(int(frame.ids[int(v), int(u)]), "background")

    def landed_on(self, i: int) -> str:
        """The surface fixation ``i`` landed on (waiting for the frame that shows it)."""
        self.spin_until(lambda: i in self.landed, 10.0, f"a left-eye frame on fixation {i}")
        return self.landed[i]

    def visible(self) -> set[str]:
        """The objects (not planes) in view in the latest left-eye frame."""
        frame = self.depth[-1]
        ids, counts = np.unique(frame.ids, return_counts=True)
        things = {o.id: o.name for o in self.scene.objects if o.shape != "plane"}
        return {things[int(i)] for i, c in zip(ids, counts, strict=True)
                if int(i) in things and c >= MIN_VISIBLE_PX}


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    memory = tmp_path_factory.mktemp("attention") / "memory.json"
    with launched(LAUNCH, {"memory_file": memory}, timeout=30) as g, \
            GraphClient(master=g.master) as client:
        watch = Watch(client)
        watch.spin_until(lambda: watch.scene is not None and len(watch.depth) > 0, 60,
                         "the environment's first frames")
        client.wait_for(topics.SALIENCY, timeout=30, msg_type=m.Saliency)
        yield g, client, watch, memory


def objects(watch: Watch) -> set[str]:
    return {o.name for o in watch.scene.objects if o.shape != "plane"}


def test_saliency_fixates_the_objects_in_view_without_revisits_and_learns_them(graph) -> None:
    g, client, watch, memory = graph
    subscribes = client.graph_nodes()["decision"]["subscribes"]
    assert "/env/scene" not in subscribes and "/hidden/scene" in subscribes
    visible = watch.visible()
    assert len(visible) >= 6, visible  # the default scene's table top, shelf and bob
    n = len(visible)
    start_at = len(watch.fixations)
    assert client.node_request("decision", {"op": "set_param", "name": "mode",
                                            "value": "saliency"}) == {"value": "saliency"}
    watch.spin_until(lambda: len(watch.fixations) >= start_at + n and len(
        watch.recognitions) >= n, 90, f"{n} fixations and their recognitions")
    assert client.node_request("decision", {"op": "set_param", "name": "mode",
                                            "value": "idle"}) == {"value": "idle"}
    first = watch.fixations[start_at:start_at + n]
    landed = [watch.landed_on(i) for i in range(start_at, start_at + n)]
    names = {o.name: o for o in watch.scene.objects}
    # every one on a surface of the scene (never the background, never off the surface) ...
    assert all(name in names for name in landed), landed
    # ... and together on at least three quarters of the objects that were in view
    covered = visible & set(landed)
    assert len(covered) >= 0.75 * n, (landed, visible)
    # no revisit while inhibited: each fixation outside the inhibited places of those before
    # (a place's radius subtends 10° from the eye, within 0.05 … 0.5 m; 0.8 of it here, as
    # the eye's centre moved a little between the choice and the frame seen here)
    for j, later in enumerate(first):
        for i, earlier in enumerate(first[:j]):
            age = later.header.stamp - earlier.header.stamp
            distance = np.linalg.norm(np.asarray(earlier.target) - watch.eye[start_at + i])
            radius = min(INHIBITION_MAX_M, max(MIN_RADIUS_M, distance * np.tan(np.radians(
                INHIBITION_DEG))))
            gap = np.linalg.norm(np.asarray(later.target) - np.asarray(earlier.target))
            assert age >= HALF_LIFE_S or gap >= 0.8 * radius, (landed, i, j, gap, radius)
    # each fixation recognized or learned, under the name perception gave the surface there
    learned = {r.label for r in watch.recognitions if r.learned}
    assert learned and learned <= set(names) and memory.exists()


def test_search_finds_each_learned_object_and_gives_up_on_an_unlearned_label(graph) -> None:
    g, client, watch, memory = graph
    learned = sorted({r.label for r in watch.recognitions if r.learned} & objects(watch))
    assert learned
    fixated_now = watch.landed_on(len(watch.fixations) - 1)
    client.node_request("decision", {"op": "set_param", "name": "search_budget",
                                     "value": SEARCH_BUDGET})
    wanted = [label for label in learned if label != fixated_now]
    for label in wanted[:-1]:
        since = start(client, "decision", label, None)
        result = wait_result(client, label, since, timeout=60)
        assert result is not None and result.status == "found", f"{label}: {result}\n" + \
            "\n".join(line for line in g.output().splitlines() if "decision:" in line)
        assert 1 <= result.fixations <= SEARCH_BUDGET
        here = len(watch.fixations) - 1
        assert np.allclose(watch.fixations[here].target, result.point)
        assert watch.landed_on(here) == label, (label, result)
    last = wanted[-1]  # and the last one by the command line
    out = subprocess.run([sys.executable, "-m", "cambio.cli.main", "search", last],
                         env=graph_env(g.master), capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, out.stdout + out.stderr
    said = re.match(rf"found {last!r} at \[(.+)\] m on {last!r} after \d+ fixations? ",
                    out.stdout)
    assert said, out.stdout
    point = np.array([float(v) for v in said.group(1).split(",")])
    watch.spin_until(lambda: any(np.allclose(f.target, point, atol=1e-3)
                                 for f in watch.fixations), 5, "the fixation the search found")
    here = max(i for i, f in enumerate(watch.fixations) if np.allclose(f.target, point,
                                                                       atol=1e-3))
    assert watch.landed_on(here) == last
    out = subprocess.run([sys.executable, "-m", "cambio.cli.main", "search", "unicorn",
                          "--budget", "2", "--timeout", "60"], env=graph_env(g.master),
                         capture_output=True, text=True, timeout=90)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "'unicorn' not found" in out.stdout and "never learned" in out.stdout
