"""A renderer fed by ``/env/scene`` alone (the eyes nodes of a group) draws what the
environment draws from the scene file: the same pixels, depths and ids."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cambio import messages as m
from cambio.kinematics import JOINT_NAMES, HeadDescription, body_pose
from cambio.messages.wire import decode, encode
from cambio.render import Renderer, load_scene
from cambio.render.scene import AvatarSpec, LightSpec
from cambio.render.scene_message import scene_message, scene_of_message


@pytest.mark.parametrize("name", ["meeting", "default"])
def test_the_message_gives_back_the_scene_the_file_gives(name: str) -> None:
    scene = dataclasses.replace(load_scene(name), light=LightSpec((0.2, -0.5, 1.0), 0.5),
                                background=(0.3, 0.2, 0.1))
    head = HeadDescription()
    agent_joints = {**dict.fromkeys(JOINT_NAMES, 0.0), "neck_pan": 0.3}
    joints = {av.name: {**av.joints, "neck_tilt": -0.1} for av in scene.avatars}
    agent = AvatarSpec(name="agent", base=body_pose(-0.5, 0.1, 0.2), head=head,
                       joints=agent_joints, color=(0.85, 0.68, 0.55), iris_color=(0.35, 0.25, 0.15))
    sent = scene_message(scene, joints, 3, 1, agent)
    sent.stamped(1)
    _, msg = decode(encode("/env/scene", sent), m.Scene)  # as the wire hands it over
    rebuilt, main = scene_of_message(msg)
    assert main is not None and main.name == "agent"
    np.testing.assert_allclose(main.base, agent.base)
    original, fed = Renderer(scene, head), Renderer(rebuilt, main.head)
    try:
        for r in (original, fed):
            r.set_base(agent.base)
            r.set_joints(agent_joints)
            for av, j in joints.items():
                r.set_joints(j, av)
        for av in scene.avatars:  # each avatar's own eyes, the main agent shown
            cam = original.avatar_eye_cameras(av.name)["left"]
            assert fed.avatar_eye_cameras(av.name)["left"].pose == cam.pose
            for a, b in zip(original.render_ids(cam, True, av.name),
                            fed.render_ids(cam, True, av.name), strict=True):
                np.testing.assert_array_equal(a, b)
        cam = original.overview_camera()
        for a, b in zip(original.render_ids(cam, True), fed.render_ids(cam, True), strict=True):
            np.testing.assert_array_equal(a, b)
    finally:
        original.release()
        fed.release()


def test_a_message_without_what_a_renderer_needs_is_refused_naming_it() -> None:
    scene = load_scene("meeting")
    msg = scene_message(scene, {av.name: dict(av.joints) for av in scene.avatars}, 1, 1)
    msg.objects[0].pose = []
    with pytest.raises(ValueError, match="object 'floor' of /env/scene has no pose"):
        scene_of_message(msg)
    msg = scene_message(scene, {av.name: dict(av.joints) for av in scene.avatars}, 1, 1)
    msg.objects[0].id, msg.objects[1].id = msg.objects[1].id, msg.objects[0].id
    with pytest.raises(ValueError, match="ids are not its objects'"):
        scene_of_message(msg)
