"""The perception node in launched graphs (real processes): attention requests become gaze
targets or reasoned refusals, and the fovea and features are published."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from cambio import messages as m
from cambio.camera import pick, project
from cambio.kinematics import JOINT_NAMES, HeadDescription
from cambio.kinematics.inverse import solve_eyes
from cambio.messages import topics
from cambio.render import load_scene
from cambio.runtime import GraphClient
from cambio.vision.features import LAYOUT
from tests.support.geometry import distances, head_distance
from tests.support.graph import LIGHT_RATES, graph_env, launched

pytestmark = pytest.mark.processes

BALL = {"name": "ball", "shape": "sphere", "radius": 0.08, "position": [1.0, 0.1, 0.05],
        "color": [0.9, 0.2, 0.1]}
LAUNCH = Path(__file__).resolve().parents[1] / "launch"
FOCAL = 128.0 / np.tan(np.radians(30.0))  # eye cameras: 256 pixels over 60°
BASELINE_M = HeadDescription().baseline  # the default head's distance between the eyes (m)
ASIDE = {"name": "aside", "shape": "sphere", "radius": 0.04, "position": [0.55, 0.5, -0.2]}
BOX = {"name": "crate", "shape": "box", "size": [0.2, 0.2, 0.2], "position": [1.6, -0.4, 0.0]}


def _launch_file(tmp_path: Path, nodes: list[dict]) -> Path:
    path = tmp_path / "graph.yaml"
    path.write_text(yaml.safe_dump({"nodes": nodes}))
    return path


def _request(c: GraphClient, request_id: int, **fields) -> None:
    c.publish(topics.ATTENTION_REQUEST, m.AttentionRequest(request_id=request_id, **fields))




@pytest.fixture
def zbuffer_graph(tmp_path: Path):
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump({"objects": [BALL, BOX]}))
    launch = tmp_path / "graph.yaml"
    launch.write_text(yaml.safe_dump({"include": [
        {"file": str(LAUNCH / "environment.yaml"),
         "arguments": {"scene": str(scene), "rate_hz": 10, "overview_rate_hz": 2}},
        {"file": str(LAUNCH / "perception.yaml"), "arguments": {"features_rate_hz": 2.0}},
    ]}))
    with launched(launch) as graph, GraphClient(master=graph.master) as client:
        yield client


def test_requests_resolve_to_targets_or_reasons(zbuffer_graph):
    c = zbuffer_graph
    c.subscribe(topics.GAZE_TARGET, m.GazeTarget)
    sent: list[int] = []  # every request id that reached /gaze/target
    c.subscribe(topics.GAZE_TARGET, m.GazeTarget, lambda x: sent.append(x.request_id))
    c.subscribe(topics.GAZE_STATE, m.GazeState)
    left = c.wait_for(topics.depth_topic("left"), timeout=20)
    c.wait_for(topics.SCENE, timeout=10)
    c.wait_for_subscribers(topics.ATTENTION_REQUEST, timeout=10)
    u, v = project(np.array(BALL["position"]), left.camera)

    def target(request_id: int) -> m.GazeTarget:
        return c.wait_for(topics.GAZE_TARGET, lambda x: x.request_id == request_id, timeout=5)

    def refusal(request_id: int) -> m.GazeState:
        return c.wait_for(topics.GAZE_STATE, lambda x: x.request_id == request_id, timeout=5)

    _request(c, 1, kind="pixel", camera="left", pixel=[float(u), float(v)])
    hit = target(1)
    distance = np.linalg.norm(np.array(hit.point) - BALL["position"])
    assert distance == pytest.approx(BALL["radius"], abs=1e-3)
    assert hit.source == "zbuffer" and hit.request.kind == "pixel" and hit.object == "ball"

    _request(c, 2, kind="pixel", camera="left", pixel=[3.0, 3.0])
    state = refusal(2)
    assert state.phase == "no_surface" and "background" in state.reason

    _request(c, 3, kind="pixel", camera="left", pixel=[300.0, 3.0])
    state = refusal(3)
    assert state.phase == "invalid" and "outside" in state.reason

    _request(c, 4, kind="pixel", camera="nose", pixel=[3.0, 3.0])
    assert "unknown camera 'nose'" in refusal(4).reason

    _request(c, 5, kind="object", object="crate")
    crate = target(5)
    assert crate.object == "crate"
    point = np.array(crate.point)
    assert np.max(np.abs(point - BOX["position"])) == pytest.approx(0.1, abs=2e-3)

    _request(c, 6, kind="object", object="unicorn")
    state = refusal(6)
    assert state.phase == "invalid" and "unknown object 'unicorn'" in state.reason

    _request(c, 7, kind="world", world=[2.0, 0.5, 0.3])
    passed = target(7)
    assert passed.point == [2.0, 0.5, 0.3] and passed.source == "world" and passed.object == ""
    c.spin_for(0.3)
    assert sent == [1, 5, 7]  # a refused request sends nothing to control


@pytest.mark.parametrize("hold_s", [1.5, 0.0])
def test_the_overview_is_followed_only_for_a_request_on_it(tmp_path: Path, hold_s: float):
    """Where object_cameras leaves the overview out (an agent of a group), perception reads
    the overview's frames only from a request on one of its pixels until overview_hold_s
    after it (no hold at all still waits for the request's frame): the request is answered
    from a frame it waited for, on the surface there."""
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump({"objects": [BALL, BOX]}))
    launch = tmp_path / "graph.yaml"
    launch.write_text(yaml.safe_dump({"nodes": [
        {"name": "environment", "type": "environment",
         "parameters": {"scene": str(scene), "rate_hz": 5.0, "overview_rate_hz": 5.0}},
        {"name": "perception", "type": "perception",
         "parameters": {"object_cameras": ["left", "right"], "overview_hold_s": hold_s,
                        "features_rate_hz": 0.0}}]}))
    overview = {topics.image_topic("overview"), topics.depth_topic("overview")}

    def follows_overview(c: GraphClient) -> bool:
        return bool(overview & set(c.graph_nodes()["perception"]["subscribes"]))

    with launched(launch) as graph, GraphClient(master=graph.master) as c:
        graph.wait_for_nodes({"environment", "perception"}, timeout=30)
        c.subscribe(topics.GAZE_TARGET, m.GazeTarget)
        c.wait_for(topics.SCENE, timeout=20)
        c.wait_for_subscribers(topics.ATTENTION_REQUEST, timeout=10)
        assert not follows_overview(c)
        view = c.wait_for(topics.depth_topic("overview"), timeout=20)  # the test's own look
        u, v = project(np.array(BALL["position"]), view.camera)
        _request(c, 1, kind="pixel", camera="overview", pixel=[float(u), float(v)])
        hit = c.wait_for(topics.GAZE_TARGET, lambda x: x.request_id == 1, timeout=10)
        distance = np.linalg.norm(np.array(hit.point) - BALL["position"])
        assert distance == pytest.approx(BALL["radius"], abs=2e-3) and hit.object == "ball"
        deadline = time.monotonic() + 20
        while follows_overview(c):
            assert time.monotonic() < deadline, "perception still follows the overview"
            c.spin_for(0.2)


def test_fovea_and_features_are_published(zbuffer_graph):
    c = zbuffer_graph
    fovea = c.wait_for(topics.FOVEA, timeout=20)
    assert fovea.images.shape == (2, 4, 32, 32) and fovea.images.dtype == np.float32
    assert fovea.center == {"left": [128.0, 128.0], "right": [128.0, 128.0]}
    features = c.wait_for(topics.FEATURES, timeout=5)
    assert features.layout == list(LAYOUT) and features.vector.shape == (len(LAYOUT),)
    assert np.all(np.isfinite(features.vector))


TEXTURED = [1.0, 0.03, 0.12, 0.25, 1]  # a sphere in front of the left eye: centre, radius, seed
PIXEL = [140.5, 120.5]


def _disparity_nodes(with_control: bool) -> list[dict]:
    nodes = [
        {"name": "eyes", "type": "tests.support.textured_eyes:TexturedEyes", "required": True,
         "parameters": {"spheres": [TEXTURED]}},
        {"name": "perception", "type": "perception", "required": True,
         "parameters": {"vergence_source": "disparity", "features_rate_hz": 0.0,
                        "depth_max_age_s": 2.0}},
    ]
    if with_control:
        nodes.append({"name": "control", "type": "control", "required": True})
    return nodes


def _zbuffer_tolerance(point: np.ndarray, depth: m.Depth) -> float:
    """A quarter pixel of disparity at the point's distance, for the default head."""
    distance = np.linalg.norm(point - depth.camera.pose_matrix()[:3, 3])
    return 0.25 * distance**2 / (FOCAL * 0.065)


def test_disparity_mode_steps_until_the_disparity_is_zero(tmp_path: Path):
    """Textured eyes (ray-cast, following the joints) + perception in ``disparity`` mode; the
    test plays an ideal controller: it puts the eyes exactly on each target and reports it
    fixated. Intermediate steps go out with request id 0, the converged target with the
    request's id, on the point the Z-buffer gives for the pixel; the fixation brings the
    features (whose rate is 0)."""
    head = HeadDescription()
    with launched(_launch_file(tmp_path, _disparity_nodes(False))) as graph, \
            GraphClient(master=graph.master) as c:
        for topic, kind in ((topics.GAZE_TARGET, m.GazeTarget), (topics.FEATURES, m.Features)):
            c.subscribe(topic, kind)
        depth = c.wait_for(topics.depth_topic("left"), timeout=30)
        c.wait_for_subscribers(topics.ATTENTION_REQUEST, timeout=10)
        c.wait_for_subscribers(topics.JOINT_STATES, timeout=10)
        _request(c, 11, kind="pixel", camera="left", pixel=PIXEL)
        steps = []
        while len(steps) < 10:
            target = c.wait_for(topics.GAZE_TARGET, timeout=10)
            steps.append(target)
            q = solve_eyes(head, np.array(target.point), 0.0, 0.0).joints(0.0, 0.0)
            c.publish(topics.JOINT_STATES, m.JointState(
                name=list(JOINT_NAMES), position=[float(x) for x in q], velocity=[0.0] * 5))
            c.publish(topics.GAZE_STATE, m.GazeState(phase="fixated", request_id=target.request_id,
                                                     target=target.point, event="motion_done"))
            if target.request_id == 11:
                break
        assert [s.source for s in steps[:-1]] == ["disparity_step"] * (len(steps) - 1)
        assert all(s.request_id == 0 for s in steps[:-1]) and steps[-1].source == "disparity"
        assert 2 <= len(steps) <= 5
        zpoint = pick(*PIXEL, depth.depth, depth.camera)
        assert np.linalg.norm(np.array(steps[-1].point) - zpoint) < _zbuffer_tolerance(zpoint, depth)
        # after each fixation, features of a pair that looks at its target (late pairs wait)
        features = c.wait_for(topics.FEATURES, timeout=10)
        assert features.vector.shape == (len(LAYOUT),)
        assert features.sight_error_deg is not None and features.sight_error_deg < 0.25


def test_disparity_steps_refused_or_never_fixated_end_the_request(tmp_path: Path):
    nodes = _disparity_nodes(False)
    nodes[1]["parameters"]["step_timeout_s"] = 0.5
    with launched(_launch_file(tmp_path, nodes)) as graph, GraphClient(master=graph.master) as c:
        c.subscribe(topics.GAZE_TARGET, m.GazeTarget)
        c.subscribe(topics.GAZE_STATE, m.GazeState)
        c.wait_for(topics.image_topic("left"), timeout=30)
        c.wait_for_subscribers(topics.ATTENTION_REQUEST, timeout=10)

        _request(c, 21, kind="pixel", camera="left", pixel=PIXEL)
        step = c.wait_for(topics.GAZE_TARGET, timeout=10)
        c.publish(topics.GAZE_STATE, m.GazeState(phase="unreachable", request_id=0,
                                                 target=step.point, reason="beyond the neck"))
        state = c.wait_for(topics.GAZE_STATE, lambda x: x.request_id == 21, timeout=5)
        assert state.phase == "unreachable"
        assert "control refused" in state.reason and "beyond the neck" in state.reason

        _request(c, 22, kind="pixel", camera="left", pixel=PIXEL)  # nobody fixates it
        state = c.wait_for(topics.GAZE_STATE, lambda x: x.request_id == 22, timeout=5)
        assert state.phase == "invalid" and "control did not fixate" in state.reason


def test_disparity_mode_with_the_control_node(tmp_path: Path):
    """The same with the real control node (sim backend): the converged target is the
    Z-buffer's point within a quarter pixel of disparity, and control fixates it."""
    with launched(_launch_file(tmp_path, _disparity_nodes(True))) as graph, \
            GraphClient(master=graph.master) as c:
        c.subscribe(topics.GAZE_TARGET, m.GazeTarget)
        c.subscribe(topics.GAZE_STATE, m.GazeState)
        depth = c.wait_for(topics.depth_topic("left"), timeout=30)
        c.wait_for_subscribers(topics.ATTENTION_REQUEST, timeout=10)
        c.wait_for_subscribers(topics.GAZE_TARGET, timeout=10)
        _request(c, 12, kind="pixel", camera="left", pixel=PIXEL)
        final = c.wait_for(topics.GAZE_TARGET, lambda x: x.request_id == 12, timeout=40)
        assert final.source == "disparity"
        zpoint = pick(*PIXEL, depth.depth, depth.camera)
        assert np.linalg.norm(np.array(final.point) - zpoint) < _zbuffer_tolerance(zpoint, depth)
        state = c.wait_for(topics.GAZE_STATE,
                           lambda x: x.request_id == 12 and x.phase == "fixated", timeout=10)
        assert max(state.eye_error.values()) < np.radians(0.2)


def _surface_distance(point: np.ndarray, obj: dict) -> float:
    """Distance (m) from ``point`` to the surface of a test sphere or axis-aligned box."""
    centre = np.asarray(obj["position"], dtype=float)
    if obj["shape"] == "sphere":
        return abs(float(np.linalg.norm(point - centre)) - obj["radius"])
    d = np.abs(point - centre) - np.asarray(obj["size"]) / 2.0
    outside = float(np.linalg.norm(np.maximum(d, 0.0)))
    return outside if outside > 0.0 else float(-d.max())


@pytest.mark.parametrize("source", ["zbuffer", "disparity"])
def test_cambio_look_pixel_and_object_against_the_default_graph(tmp_path: Path, source: str):
    """``cambio look --pixel/--object`` on the whole default graph (environment, perception,
    control, decision idle), for both vergence sources. An object out of every camera's view
    is looked at through its centre first, and the fixation ends on its surface (within the
    picking precision) for the Z-buffer. Disparity on these flat-coloured objects ends either
    fixated on the object's surface, within the stated accuracy (the depth one pixel of
    disparity spans there), or ``no_surface`` with the reason (no texture or no structure to
    match at the fixation): never fixated elsewhere."""
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump({"objects": [BALL, BOX, ASIDE]}))
    args = {"scene": scene, "decision_mode": "idle", "vergence_source": source, **LIGHT_RATES}
    with launched(LAUNCH / "default.yaml", args) as graph:
        def look(*argv: str) -> subprocess.CompletedProcess:
            return subprocess.run([sys.executable, "-m", "cambio.cli.main", "look", *argv,
                                   "--json"], env=graph_env(graph.master),
                                  capture_output=True, text=True, timeout=60)

        def check(result: subprocess.CompletedProcess, obj: dict) -> None:
            state = json.loads(result.stdout)
            if source == "disparity" and result.returncode == 1:
                assert state["phase"] == "no_surface", result.stdout + graph.output()
                assert state["reason"].startswith("disparity vergence, step ")
                return
            assert result.returncode == 0 and state["phase"] == "fixated", \
                result.stdout + result.stderr + graph.output()
            target, fixation = np.array(state["target"]), np.array(state["fixation"])
            eye = np.array([0.0, 0.0, 0.1])  # between the eyes at rest, within centimetres
            allowed = 2e-3 if source == "zbuffer" else \
                np.linalg.norm(target - eye) ** 2 / (FOCAL * 0.065)
            assert _surface_distance(target, obj) < allowed, (state, allowed)
            # the identity image names what the target lies on, whichever source found it
            assert state["object"] == obj["name"], state
            # "fixated" allows each eye 0.1° off the target; how far the axes' crossing point
            # may then lie from it follows from the errors the state reports (d²/b along the
            # line of sight per radian of the two eyes' errors, d across it), not from how
            # long a quiet machine let the eyes settle below the threshold
            errors = list(state["eye_error"].values())
            assert max(errors) <= math.radians(0.1) + 1e-9, state
            d = float(np.linalg.norm(target - eye))
            assert np.linalg.norm(fixation - target) <= \
                d**2 / BASELINE_M * sum(errors) + d * max(errors) + 1e-3, state

        with GraphClient(master=graph.master) as c:
            left = c.wait_for(topics.depth_topic("left"), timeout=30).camera
        u, v = project(np.array(BALL["position"]), left)  # the eyes have not moved yet
        check(look("--pixel", f"{u:.1f}", f"{v:.1f}", "--camera", "left", "--timeout", "20"),
              BALL)
        check(look("--object", "crate", "--timeout", "20"), BOX)
        background = look("--pixel", "3", "3", "--camera", "left")  # above, left of the crate
        assert background.returncode == 1 and json.loads(background.stdout)["phase"] == \
            "no_surface"
        unknown = look("--object", "unicorn")
        assert unknown.returncode == 1 and "unknown object 'unicorn'" in unknown.stdout
        check(look("--object", "aside", "--timeout", "20"), ASIDE)  # out of every view


BOB = {"name": "bob", "position": [1.5, 0.0, 0.0], "orientation_deg": [0, 0, 180]}
TURNED = {"neck_pan": 0.9, "neck_tilt": 0.35}


def test_an_object_request_waits_for_frames_rendered_after_the_avatar_moved(tmp_path: Path):
    """An avatar turns; a request that asks for the world revision that shows it turned
    (``revision`` of the /env/scene showing her new joints) is answered from a frame rendered
    after the turn: the overview, rendered once a second only, is waited for rather than its
    older frame used."""
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump({"avatars": [BOB], "overview": {
        "position": [0.4, -0.9, 0.3], "look_at": [1.5, 0.0, 0.1]}}))
    launch = _launch_file(tmp_path, [
        {"name": "environment", "type": "environment", "required": True,
         "parameters": {"scene": str(scene), "rate_hz": 5.0, "overview_rate_hz": 1.0}},
        {"name": "perception", "type": "perception", "required": True,
         "parameters": {"object_cameras": ["overview"], "depth_max_age_s": 2.0,
                        "request_wait_s": 3.0, "features_rate_hz": 0.0}}])
    bob = load_scene(scene).avatar("bob")
    with launched(launch) as graph, GraphClient(master=graph.master) as c:
        c.subscribe(topics.GAZE_TARGET, m.GazeTarget)
        c.subscribe(topics.GAZE_STATE, m.GazeState)
        first = c.wait_for(topics.SCENE, timeout=30)
        c.wait_for(topics.depth_topic("overview"), timeout=10)
        c.wait_for_subscribers(topics.avatar_joint_states("bob"), timeout=10)
        c.wait_for_subscribers(topics.ATTENTION_REQUEST, timeout=10)
        joints = {**dict.fromkeys(JOINT_NAMES, 0.0), **TURNED}
        c.publish(topics.avatar_joint_states("bob"), m.JointState(
            name=list(joints), position=list(joints.values()), velocity=[0.0] * 5))
        shown = c.wait_for(topics.SCENE, lambda s: s.objects[0].joints == joints, timeout=5)
        assert shown.revision > first.revision and shown.scene_revision == first.scene_revision
        _request(c, 31, kind="object", object="bob", revision=shown.revision)
        target = c.wait_for(topics.GAZE_TARGET, lambda x: x.request_id == 31, timeout=5)
    point = np.array(target.point)
    assert target.object == "bob"
    assert head_distance(bob.head, joints, bob.base, point)[0] < 3e-3
    # the turn moved the head by more than the precision checked above
    assert head_distance(bob.head, dict(bob.joints), bob.base, point)[0] > 0.01


def test_walls_and_floor_of_the_default_scene_are_fixated_on_themselves():
    """The whole default graph: requests for the planes and the table (objects that a bounding
    sphere would confuse with what stands in front of them) end fixated on their own surface,
    and the fixated state names them."""
    scene = load_scene("default")
    names = ["floor", "back_wall", "left_wall", "right_wall", "picture", "table"]
    with launched(LAUNCH / "default.yaml", {"decision_mode": "idle", "recognize": "false",
                                            **LIGHT_RATES}) \
            as graph, GraphClient(master=graph.master) as c:
        c.subscribe(topics.GAZE_STATE, m.GazeState)
        c.wait_for(topics.depth_topic("left"), timeout=30)
        c.wait_for_subscribers(topics.ATTENTION_REQUEST, timeout=10)
        for i, name in enumerate(names, start=41):
            _request(c, i, kind="object", object=name)
            state = c.wait_for(topics.GAZE_STATE, lambda x, r=i: x.request_id == r and x.phase
                               in ("fixated", "unreachable", "invalid", "no_surface"),
                               timeout=60)  # a cap: a fixation takes about a second
            assert state.phase == "fixated", (name, state.reason, graph.output()[-2000:])
            assert state.object == name
            assert distances(scene, np.array(state.target))[name][0] < 2e-3, name
