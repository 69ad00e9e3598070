"""A :class:`~cambio.render.scene.Scene` as published on ``/env/scene`` and back.

The environment publishes its scene (:func:`scene_message`); every other node takes the scene
from that message alone, never from a scene file of its own: :func:`avatars` gives back the
avatars with their poses, head descriptions and current joints, :func:`scene_of_message` the
whole scene, for a renderer of a group's eyes.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from cambio import messages as m
from cambio.kinematics import JOINT_NAMES, HeadDescription, JointLimits

from .scene import AvatarSpec, LightSpec, ObjectSpec, Scene


def scene_message(scene: Scene, avatar_joints: Mapping[str, Mapping[str, float]],
                  revision: int, scene_revision: int, agent: AvatarSpec | None = None
                  ) -> m.Scene:
    """The message of ``scene`` with each avatar at ``avatar_joints[name]`` (rad), and the
    agent itself as the avatar ``agent`` (id :data:`cambio.messages.SELF_ID`; an agent of a
    group, that the others see and name) when given."""
    ids = scene.object_ids()
    objects = [m.SceneObject(name=o.name, shape=o.shape, position=[float(x) for x in o.position],
                             size=list(o.dims), color=list(o.color), id=ids[o.name],
                             pose=_flat(o.pose), mapped=o.mapped) for o in scene.objects]
    for av in scene.avatars:
        joints = {n: float(v) for n, v in avatar_joints[av.name].items()}
        objects.append(m.SceneObject(
            name=av.name, shape="avatar", position=[float(x) for x in av.face_point(joints)],
            color=list(av.color), id=ids[av.name], pose=_flat(av.base), head=head_info(av.head),
            joints=joints, iris_color=list(av.iris_color)))
    if agent is not None:
        objects.append(m.SceneObject(
            name=agent.name, shape="avatar", position=[float(x) for x in
                                                       agent.face_point(agent.joints)],
            color=list(agent.color), id=m.SELF_ID, pose=_flat(agent.base),
            head=head_info(agent.head), joints={n: float(v) for n, v in agent.joints.items()},
            iris_color=list(agent.iris_color)))
    light = [*map(float, scene.light.direction), float(scene.light.ambient)]
    return m.Scene(objects=objects, revision=revision, scene_revision=scene_revision,
                   light=light, background=[float(c) for c in scene.background])


def head_info(head: HeadDescription) -> m.HeadInfo:
    """A head description as a message field."""
    return m.HeadInfo(
        tilt_axis_offset=[float(x) for x in head.tilt_axis_offset],
        eye_y={k: float(v) for k, v in head.eye_y.items()},
        limits={n: [lim.lower, lim.upper, lim.max_velocity, lim.max_acceleration]
                for n, lim in head.limits.items()})


def head_description(info: m.HeadInfo) -> HeadDescription:
    """The head description of a message field; ValueError naming what is wrong."""
    if set(info.limits) != set(JOINT_NAMES) or any(len(v) != 4 for v in info.limits.values()):
        raise ValueError(f"head limits need [lower, upper, max_velocity, max_acceleration] for "
                         f"each of {list(JOINT_NAMES)}, got {info.limits}")
    if len(info.tilt_axis_offset) != 3 or set(info.eye_y) != {"left", "right"}:
        raise ValueError(f"head needs tilt_axis_offset [x, y, z] and eye_y {{left, right}}, got "
                         f"{info.tilt_axis_offset} and {info.eye_y}")
    return HeadDescription(tilt_axis_offset=tuple(info.tilt_axis_offset),
                           eye_y=dict(info.eye_y),
                           limits={n: JointLimits(*v) for n, v in info.limits.items()})


def avatars(msg: m.Scene) -> list[AvatarSpec]:
    """The avatars of a scene message, at their current joints (``joints``); ValueError when
    an avatar lacks its pose or head."""
    out = []
    for obj in msg.objects:
        if obj.shape != "avatar":
            continue
        if len(obj.pose) != 16 or obj.head is None:
            raise ValueError(f"avatar {obj.name!r} of /env/scene has no pose or head description")
        joints = dict.fromkeys(JOINT_NAMES, 0.0)
        joints.update((n, v) for n, v in obj.joints.items() if n in joints)
        color = tuple(obj.color) if len(obj.color) == 3 else (0.85, 0.68, 0.55)
        iris = tuple(obj.iris_color) if len(obj.iris_color) == 3 else (0.15, 0.35, 0.75)
        out.append(AvatarSpec(name=obj.name, base=obj.pose_matrix(),
                              head=head_description(obj.head), joints=joints,
                              color=color, iris_color=iris))
    return out


def scene_of_message(msg: m.Scene) -> tuple[Scene, AvatarSpec | None]:
    """The scene a renderer fed by ``msg`` alone draws (objects in the message's order, so
    their ids are its ids; avatars; light and background), and the agent itself when the
    message has it (the avatar with id :data:`cambio.messages.SELF_ID`, in a group); ValueError
    naming what the message lacks."""
    objects = []
    for obj in msg.objects:
        if obj.shape == "avatar":
            continue
        if len(obj.pose) != 16:
            raise ValueError(f"object {obj.name!r} of /env/scene has no pose")
        objects.append(ObjectSpec(name=obj.name, shape=obj.shape, dims=tuple(obj.size),
                                  pose=obj.pose_matrix(), color=_rgb(obj.color, obj.name),
                                  mapped=obj.mapped))
    ids = {o.name: o.id for o in msg.objects}
    every = avatars(msg)
    agent = next((av for av in every if ids[av.name] == m.SELF_ID), None)
    light = LightSpec(tuple(msg.light[:3]), msg.light[3]) if len(msg.light) == 4 else LightSpec()
    scene = Scene(objects=tuple(objects), avatars=tuple(av for av in every if av is not agent),
                  light=light, background=_rgb(msg.background, "the background")
                  if msg.background else Scene().background)
    expected = scene.object_ids()
    if any(ids[name] != i for name, i in expected.items()):
        raise ValueError("/env/scene's ids are not its objects', then its avatars', in order")
    return scene, agent


def _rgb(color: list[float], what: str) -> tuple[float, float, float]:
    if len(color) != 3:
        raise ValueError(f"{what} of /env/scene has no RGB colour, got {color}")
    return (float(color[0]), float(color[1]), float(color[2]))


def _flat(pose: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(pose, dtype=float).reshape(16)]
