"""What the scenario runner watches on the graph: joint states, eye-camera intrinsics and the
body's odometry."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from cambio import messages as m
from cambio.kinematics import joint_vector
from cambio.kinematics.body import BodyState, BodyTracker
from cambio.messages import topics
from cambio.runtime import GraphClient, Latest


class Observer:
    """The latest joint state, eye-camera intrinsics and body odometry seen on the graph."""

    def __init__(self, client: GraphClient):
        self.joints: m.JointState | None = None
        self.odometry = BodyTracker()
        client.subscribe(topics.BODY_ODOMETRY, m.BodyOdometry,
                         self.odometry.listener(time.time, client.log), queue=Latest(1))
        self.intrinsics: dict[str, m.CameraInfo | None] = {"left": None, "right": None}
        client.subscribe(topics.JOINT_STATES, m.JointState, self._on_joints, queue=Latest(1))
        for eye in self.intrinsics:
            client.subscribe(topics.depth_topic(eye), m.Depth, self._camera(eye), queue=Latest(1))

    def _on_joints(self, msg: m.JointState) -> None:
        self.joints = msg

    def _camera(self, eye: str) -> Callable[[m.Depth], None]:
        def store(msg: m.Depth) -> None:
            self.intrinsics[eye] = msg.camera
        return store

    def position(self) -> np.ndarray:
        """The last joint positions (rad, ``JOINT_NAMES`` order)."""
        if self.joints is None:
            raise RuntimeError("no /head/joint_states received from control")
        return joint_vector(self.joints.as_dict())

    def body(self) -> BodyState:
        """The body when the last joint state was read (the origin without odometry)."""
        return self.odometry.at(self.joints.header.stamp if self.joints else time.time())
