"""Head kinematics shared by the environment (forward) and control (inverse) nodes."""

from .head import (
    EYES,
    JOINT_NAMES,
    HeadDescription,
    JointLimits,
    eye_poses,
    joint_vector,
    neck_pose,
    optical_pose,
    rot_x,
    rot_y,
    rot_z,
    tilt_pose,
    trans,
)

__all__ = [
    "EYES", "JOINT_NAMES", "HeadDescription", "JointLimits", "eye_poses", "joint_vector",
    "neck_pose", "optical_pose", "rot_x", "rot_y", "rot_z", "tilt_pose", "trans",
]
