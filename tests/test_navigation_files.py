"""Walking in files, without a graph: scenario files' body start and walk targets, and the
scene file's ``mapped`` key as ``/env/scene`` carries it."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from cambio import messages as m
from cambio.messages.wire import decode, encode
from cambio.render.scene import SceneError, parse_scene
from cambio.render.scene_message import scene_message
from cambio.scenario import ScenarioError, launch_assignments, load_scenario

SCENE = ("scene: {objects: [{name: ball, shape: sphere, radius: 0.1, position: [1, 0, 0]},"
         " {name: crate, shape: box, size: [1, 1, 1], position: [2, 0, 0], mapped: false}]}\n")


def _load(tmp_path: Path, text: str):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return load_scenario(path)


def test_walk_targets_and_the_body_start(tmp_path: Path) -> None:
    s = _load(tmp_path, SCENE + "body: {start: [0.5, -1, 90]}\ntargets:\n"
              "  - {walk_to: [1, 2], yaw_deg: 45, expect: arrived}\n"
              "  - {walk_to_object: crate, distance: 0.3, timeout_s: 9}\n"
              "  - {object: ball}\n")
    assert s.settings["body_start"] == "[0.5, -1.0, 90.0]"
    walk, to_object, look = s.targets
    assert walk.walk.point == (1.0, 2.0) and walk.walk.yaw == pytest.approx(math.pi / 4)
    assert walk.spec is None and walk.expect == "arrived"
    assert to_object.walk.object == "crate" and to_object.walk.distance == 0.3
    assert to_object.timeout_s == 9.0
    assert look.walk is None and look.spec.object == "ball"
    goal = walk.walk.goal(5)
    assert (goal.kind, goal.point, goal.goal_id) == ("point", [1.0, 2.0], 5)
    assert "body_start:=[0.5, -1.0, 90.0]" in launch_assignments(s, "default", None)
    with pytest.raises(ScenarioError, match="'body_start', but launch file control"):
        launch_assignments(s, "control", None)


@pytest.mark.parametrize(("text", "words"), [
    ("body: {start: [0, 0]}\ntargets: [{walk_to: [1, 1]}]", "start needs [x, y, yaw_deg]"),
    ("body: {start: [0, .nan, 0]}\ntargets: [{walk_to: [1, 1]}]", "finite"),
    ("body: {start: [1e9, 0, 0]}\ntargets: [{walk_to: [1, 1]}]", "limit"),
    ("body: {begin: [0, 0, 0]}\ntargets: [{walk_to: [1, 1]}]", "expected {start"),
    ("targets: [{walk_to: [1, 1, 0]}]", "walk_to needs 2 numbers"),
    ("targets: [{walk_to: [1, .inf]}]", "finite"),
    ("targets: [{walk_to: [1, true]}]", "finite"),
    ("targets: [{walk_to: [1, 1], camera: left}]", "unknown key 'camera'"),
    ("targets: [{walk_to: [1, 1], world: [1, 0, 0]}]", "unknown key 'world'"),
    ("targets: [{walk_to: [1, 1], walk_to_object: ball}]", "exactly one of walk_to"),
    ("targets: [{walk_to: [1, 1], distance: 2}]", "unknown key 'distance'"),
    ("targets: [{walk_to_object: ''}]", "non-empty name"),
    ("targets: [{walk_to_object: ball, distance: -1}]", "distance must be >= 0"),
    ("targets: [{walk_to_object: ball, yaw_deg: 3}]", "unknown key 'yaw_deg'"),
    ("targets: [{walk_to: [1, 1], expect: fixated}]", "expect must be one of ['arrived'"),
    ("targets: [{world: [1, 0, 0], expect: arrived}]", "expect must be one of"),
    (SCENE + "targets: [{walk_to_object: unicorn}]", "walk_to_object 'unicorn' is not in"),
])
def test_bad_walks_are_refused_naming_what_is_wrong(tmp_path: Path, text: str, words: str
                                                    ) -> None:
    with pytest.raises(ScenarioError) as exc:
        _load(tmp_path, text + "\n")
    assert words in str(exc.value)


def test_an_unknown_object_may_be_expected_to_end_no_path(tmp_path: Path) -> None:
    s = _load(tmp_path, SCENE + "targets: [{walk_to_object: unicorn, expect: no_path}]\n")
    assert s.targets[0].walk.object == "unicorn"


def test_mapped_false_reaches_the_scene_message_and_the_wire() -> None:
    scene = parse_scene({"objects": [
        {"name": "ball", "shape": "sphere", "radius": 0.1, "position": [1, 0, 0]},
        {"name": "crate", "shape": "box", "size": [1, 1, 1], "position": [2, 0, 0],
         "mapped": False}]})
    msg = scene_message(scene, {}, 1, 1)
    msg.stamped(1)
    _, back = decode(encode("/env/scene", msg), m.Scene)
    assert [o.mapped for o in back.objects] == [True, False]
    with pytest.raises(SceneError, match="field 'mapped' must be true or false"):
        parse_scene({"objects": [{"name": "x", "shape": "sphere", "radius": 1,
                                  "position": [0, 0, 0], "mapped": "no"}]})
