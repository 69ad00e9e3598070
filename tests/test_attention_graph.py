"""The attention modes across processes, on the default scene, with a decision node that
cannot see the scene (tests/support/attention.yaml remaps its /env/scene away): mode
``saliency`` is the learning pass, then mode ``search`` looks for what it learned, and
``cambio search`` reports the outcome.

Where each fixation landed is computed here from the scene's own geometry (the default
scene's file, the avatar at the joints /env/scene gave at that moment): the surface the
fixated point lies on. A search that ends ``found`` on another surface than the one sought
fails with both distances; the waits are caps, several times what the graph needs."""

from __future__ import annotations

import collections
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from cambio import messages as m
from cambio.cli.search import start, wait_result
from cambio.decision.attention import MIN_RADIUS_M
from cambio.messages import topics
from cambio.render import load_scene
from cambio.render.scene_message import avatars
from cambio.runtime import GraphClient, KeepAll
from tests.support.geometry import distances
from tests.support.graph import REPO_ROOT, graph_env, launched

pytestmark = pytest.mark.processes

LAUNCH = REPO_ROOT / "tests" / "support" / "attention.yaml"
SCENE = load_scene("")
"""The default scene, which the environment of tests/support/attention.yaml renders."""
MIN_VISIBLE_PX = 30
"""An object counts as in view when at least this many pixels of the eye image show it."""
SEARCH_BUDGET = 6
SEARCH_TIMEOUT_S = 120.0
"""How long a search may take at most (`cambio search`'s default): a cap, not a figure."""
INHIBITION_DEG, INHIBITION_MAX_M, HALF_LIFE_S = 10.0, 0.5, 20.0
"""The decision node's defaults, which the revisit check mirrors."""
SALIENCY_HALF_LIFE_S = 600.0
"""The inhibition half-life the saliency test sets: longer than its cap on the fixations'
time, so that no place is freed for a revisit however slowly a loaded machine fixates."""


OFF = "off every surface"


def on_surface_m(point: np.ndarray) -> float:
    """How far (m) a fixated point may lie from a surface and count as on it: as the depth
    check of a fixation, 2 cm and 1 % of its distance from the head."""
    return 0.02 + 0.01 * float(np.linalg.norm(point))


class Watch:
    """What the test sees of the graph: fixations (each with /env/scene as it was then, and
    the left eye's centre in the first frame after it), recognitions and left-eye depth
    frames."""

    def __init__(self, client: GraphClient):
        self.client = client
        self.fixations: list[m.GazeState] = []
        self.scenes: list[m.Scene | None] = []  # /env/scene when each fixation came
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
            self.scenes.append(self.scene)

    def _scene(self, msg: m.Scene) -> None:
        self.scene = msg

    def _depth(self, frame: m.Depth) -> None:
        self.depth.append(frame)
        for i, state in enumerate(self.fixations):
            if i not in self.eye and frame.header.stamp >= state.header.stamp:
                self.eye[i] = frame.camera.pose_matrix()[:3, 3]

    def spin_until(self, done, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise AssertionError(f"{what}: not within {timeout:g} s")
            self.client.spin_for(0.05)

    def surface(self, i: int) -> tuple[str, dict[str, float]]:
        """The surface fixation ``i``'s target lies on, from the scene's geometry (the nearest
        one, when within :func:`on_surface_m`; else :data:`OFF`), and the distance (m) from
        the target to every surface of the scene."""
        scene = self.scenes[i]
        joints = None if scene is None else {a.name: a.joints for a in avatars(scene)}
        point = np.asarray(self.fixations[i].target, dtype=float)
        away = {n: float(d[0]) for n, d in distances(SCENE, point, joints).items()}
        nearest = min(away, key=lambda n: away[n])
        return (nearest if away[nearest] <= on_surface_m(point) else OFF), away

    def landed_on(self, i: int) -> str:
        """The name of the surface fixation ``i`` landed on (:data:`OFF`: none)."""
        return self.surface(i)[0]

    def eye_at(self, i: int) -> np.ndarray:
        """The left eye's centre (m, world) in the first frame after fixation ``i``."""
        self.spin_until(lambda: i in self.eye, 10.0, f"a left-eye frame after fixation {i}")
        return self.eye[i]

    def fixation_at(self, point: list[float], atol: float = 1e-8) -> int:
        """The index of the latest fixation of ``point`` (waiting for its state to arrive)."""
        def matching() -> list[int]:
            return [i for i, f in enumerate(self.fixations)
                    if np.allclose(f.target, point, atol=atol)]
        self.spin_until(matching, 10.0, f"the fixation of {point}")
        return matching()[-1]

    def check_found(self, i: int, label: str) -> None:
        """Fixation ``i``, where a search for ``label`` ended found, lies on ``label``'s
        surface; else the failure says where it lies instead."""
        name, away = self.surface(i)
        point = np.round(self.fixations[i].target, 3).tolist()
        assert name == label, (
            f"a wrong find: the search for {label!r} ended found at {point} m, which lies on "
            f"{name!r} ({min(away.values()):.3f} m from it); {label!r}'s surface is "
            f"{away[label]:.3f} m away")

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
        # the decision node wires its subscriptions once it has started: wait until the
        # registry's table lists them (a fresh-clone run read the table before, empty)
        deadline = time.monotonic() + 30.0  # a cap
        while not client.graph_nodes().get("decision", {}).get("subscribes"):
            assert time.monotonic() < deadline, "the decision node listed no subscription"
            client.spin_for(0.2)
        yield g, client, watch, memory


def decision_log(g) -> str:
    """The decision node's log lines so far: each fixation, recognition and search."""
    return "\n".join(line for line in g.output().splitlines() if "decision:" in line)


def objects(watch: Watch) -> set[str]:
    return {o.name for o in watch.scene.objects if o.shape != "plane"}


def set_half_life(client: GraphClient, seconds: float) -> None:
    """Set the decision node's inhibition half-life (``inhibition_s``, s)."""
    reply = client.node_request("decision", {"op": "set_param", "name": "inhibition_s",
                                             "value": seconds})
    assert reply == {"value": seconds}, reply


def test_saliency_fixates_the_objects_in_view_without_revisits_and_learns_them(graph) -> None:
    g, client, watch, memory = graph
    subscribes = client.graph_nodes()["decision"]["subscribes"]
    assert "/env/scene" not in subscribes and "/hidden/scene" in subscribes
    visible = watch.visible()
    assert len(visible) >= 6, visible  # the default scene's table top, shelf and bob
    n = len(visible)
    start_at = len(watch.fixations)
    set_half_life(client, SALIENCY_HALF_LIFE_S)
    try:
        assert client.node_request("decision", {"op": "set_param", "name": "mode",
                                                "value": "saliency"}) == {"value": "saliency"}
        watch.spin_until(lambda: len(watch.fixations) >= start_at + n and len(
            watch.recognitions) >= n, 300, f"{n} fixations and their recognitions")
        assert client.node_request("decision", {"op": "set_param", "name": "mode",
                                                "value": "idle"}) == {"value": "idle"}
    finally:
        set_half_life(client, HALF_LIFE_S)  # the search test runs with the defaults
    first = watch.fixations[start_at:start_at + n]
    landed = [watch.landed_on(i) for i in range(start_at, start_at + n)]
    names = {o.name: o for o in watch.scene.objects}
    # every one on a surface of the scene (never the background, never off the surface) ...
    assert OFF not in landed, [(name, watch.fixations[i].target) for i, name in
                               enumerate(landed, start_at) if name == OFF]
    # ... and together on at least three quarters of the objects that were in view
    covered = visible & set(landed)
    assert len(covered) >= 0.75 * n, (landed, visible)
    # no revisit while inhibited: each fixation outside the inhibited places of those before
    # (a place's radius subtends 10° from the eye, within 0.05 … 0.5 m; 0.8 of it here, as
    # the eye's centre moved a little between the choice and the frame seen here)
    for j, later in enumerate(first):
        for i, earlier in enumerate(first[:j]):
            age = later.header.stamp - earlier.header.stamp
            distance = np.linalg.norm(np.asarray(earlier.target) - watch.eye_at(start_at + i))
            radius = min(INHIBITION_MAX_M, max(MIN_RADIUS_M, distance * np.tan(np.radians(
                INHIBITION_DEG))))
            gap = np.linalg.norm(np.asarray(later.target) - np.asarray(earlier.target))
            assert age >= SALIENCY_HALF_LIFE_S or gap >= 0.8 * radius, (
                landed, i, j, gap, radius)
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
        result = wait_result(client, label, since, timeout=SEARCH_TIMEOUT_S)
        assert result is not None and result.status == "found", \
            f"{label}: {result}\n{decision_log(g)}"
        assert 1 <= result.fixations <= SEARCH_BUDGET
        watch.check_found(watch.fixation_at(result.point), label)
    last = wanted[-1]  # and the last one by the command line
    out = subprocess.run([sys.executable, "-m", "cambio.cli.main", "search", last, "--timeout",
                          str(SEARCH_TIMEOUT_S)], env=graph_env(g.master),
                         capture_output=True, text=True, timeout=SEARCH_TIMEOUT_S + 30)
    assert out.returncode == 0, out.stdout + out.stderr + decision_log(g)
    said = re.match(rf"found {last!r} at \[(.+)\] m on {last!r} after \d+ fixations? ",
                    out.stdout)
    assert said, out.stdout
    point = [float(v) for v in said.group(1).split(",")]
    watch.check_found(watch.fixation_at(point, atol=1e-3), last)
    out = subprocess.run([sys.executable, "-m", "cambio.cli.main", "search", "unicorn",
                          "--budget", "2", "--timeout", "60"], env=graph_env(g.master),
                         capture_output=True, text=True, timeout=90)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "'unicorn' not found" in out.stdout and "never learned" in out.stdout
