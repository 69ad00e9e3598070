"""What the scenario runner watches on the graph: joint states, eye-camera intrinsics and
the body's odometry."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cambio import messages as m
from cambio.kinematics import joint_vector
from cambio.messages import topics
from cambio.runtime import GraphClient, Latest
from cambio.runtime.wiring import QueuePolicy

LATEST = Latest(1)


class Observer:
    """The latest joint state, eye-camera intrinsics and body odometry seen on the graph.
    ``joints_queue``, ``odometry_queue``: how joint states and odometry wait for the callbacks
    (a subclass that records every one keeps all)."""

    def __init__(self, client: GraphClient, joints_queue: QueuePolicy = LATEST,
                 odometry_queue: QueuePolicy = LATEST):
        self.joints: m.JointState | None = None
        self.odometry: m.BodyOdometry | None = None
        self.intrinsics: dict[str, m.CameraInfo | None] = {"left": None, "right": None}
        client.subscribe(topics.JOINT_STATES, m.JointState, self._on_joints, queue=joints_queue)
        client.subscribe(topics.BODY_ODOMETRY, m.BodyOdometry, self._on_odometry,
                         queue=odometry_queue)
        for eye in self.intrinsics:
            client.subscribe(topics.depth_topic(eye), m.Depth, self._camera(eye), queue=Latest(1))

    def _on_joints(self, msg: m.JointState) -> None:
        self.joints = msg

    def _on_odometry(self, msg: m.BodyOdometry) -> None:
        self.odometry = msg

    def body(self) -> list[float] | None:
        """The body's last pose [x, y, yaw] (m, rad; world frame), None before any odometry."""
        o = self.odometry
        return None if o is None else [o.x, o.y, o.yaw]

    def _camera(self, eye: str) -> Callable[[m.Depth], None]:
        def store(msg: m.Depth) -> None:
            self.intrinsics[eye] = msg.camera
        return store

    def position(self) -> np.ndarray:
        """The last joint positions (rad, ``JOINT_NAMES`` order)."""
        if self.joints is None:
            raise RuntimeError("no /head/joint_states received from control")
        return joint_vector(self.joints.as_dict())
