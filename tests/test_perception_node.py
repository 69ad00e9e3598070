"""The perception node in launched graphs (real processes): attention requests become gaze
targets or reasoned refusals, and the fovea and features are published."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from cambio import messages as m
from cambio.camera import project
from cambio.messages import topics
from cambio.runtime import GraphClient
from cambio.vision.features import LAYOUT
from tests.support.graph import launched

BALL = {"name": "ball", "shape": "sphere", "radius": 0.08, "position": [1.0, 0.1, 0.05],
        "color": [0.9, 0.2, 0.1]}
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
    launch = _launch_file(tmp_path, [
        {"name": "environment", "type": "environment", "required": True,
         "parameters": {"scene": str(scene), "rate_hz": 10, "overview_rate_hz": 2}},
        {"name": "perception", "type": "perception", "required": True,
         "parameters": {"features_rate_hz": 2.0}},
    ])
    with launched(launch) as graph, GraphClient(master=graph.master) as client:
        yield client


def test_requests_resolve_to_targets_or_reasons(zbuffer_graph):
    c = zbuffer_graph
    c.subscribe(topics.GAZE_TARGET, m.GazeTarget)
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
    assert hit.source == "zbuffer" and hit.request.kind == "pixel"

    _request(c, 2, kind="pixel", camera="left", pixel=[3.0, 3.0])
    state = refusal(2)
    assert state.phase == "no_surface" and "background" in state.reason

    _request(c, 3, kind="pixel", camera="left", pixel=[300.0, 3.0])
    state = refusal(3)
    assert state.phase == "invalid" and "outside" in state.reason

    _request(c, 4, kind="pixel", camera="nose", pixel=[3.0, 3.0])
    assert "unknown camera 'nose'" in refusal(4).reason

    _request(c, 5, kind="object", object="crate")
    point = np.array(target(5).point)
    assert np.max(np.abs(point - BOX["position"])) == pytest.approx(0.1, abs=2e-3)

    _request(c, 6, kind="object", object="unicorn")
    state = refusal(6)
    assert state.phase == "invalid" and "unknown object 'unicorn'" in state.reason

    _request(c, 7, kind="world", world=[2.0, 0.5, 0.3])
    passed = target(7)
    assert passed.point == [2.0, 0.5, 0.3] and passed.source == "world"


def test_fovea_and_features_are_published(zbuffer_graph):
    c = zbuffer_graph
    fovea = c.wait_for(topics.FOVEA, timeout=20)
    assert fovea.images.shape == (2, 4, 32, 32) and fovea.images.dtype == np.float32
    assert fovea.center == {"left": [128.0, 128.0], "right": [128.0, 128.0]}
    features = c.wait_for(topics.FEATURES, timeout=5)
    assert features.layout == list(LAYOUT) and features.vector.shape == (96,)
    assert np.all(np.isfinite(features.vector))
