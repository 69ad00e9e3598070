"""Topic names of the graph contract (README, "The graph"). A change here is a versioned
interface change."""

EYES = ("left", "right")
"""The head's two eyes, each with its camera (left first, as in every per-eye pair)."""
OVERVIEW = "overview"
"""The environment's fixed camera that sees the whole scene (the viewer's main picture)."""
CAMERAS = (*EYES, OVERVIEW)
"""The environment's colour cameras: the eyes' and the fixed overview camera."""
BODY_CAMERA = "body"
"""The environment's depth-only camera on the agent's body (level, along the body's +x): its
depth images on ``depth_topic(BODY_CAMERA)``, for obstacle avoidance."""


def image_topic(camera: str) -> str:
    return f"/env/{camera}/image"


def depth_topic(camera: str) -> str:
    return f"/env/{camera}/depth"


def avatar_joint_states(avatar: str) -> str:
    """Joint states (JointState) of another agent's head in the environment's scene."""
    return f"/avatars/{avatar}/joint_states"


def agent_topic(agent: str, topic: str) -> str:
    """Agent ``agent``'s ``topic`` in a group (``agent_topic("bob", GAZE_STATE)`` →
    ``/bob/gaze/state``): the main agent's topics under ``/<agent>``; ``""`` is the main
    agent itself, in the root namespace."""
    return f"/{agent}{topic}" if agent else topic


GRAPH_WIDE_PREFIX = "//"
"""A topic named ``//x/y`` (as a node names it, or as a remap's target) is the graph-wide
``/x/y`` whatever the node's namespace: the one scene every agent of a group sees
(``//env/scene``), another agent's topics (``//bob/gaze/state``)."""


def graph_wide(topic: str) -> str:
    """The name that reaches graph-wide ``topic`` (``/env/scene`` → ``//env/scene``) from a
    node in any namespace."""
    return "/" + topic


JOINT_STATES = "/head/joint_states"
ATTENTION_REQUEST = "/attention/request"
GAZE_TARGET = "/gaze/target"
GAZE_STATE = "/gaze/state"
FOVEA = "/perception/fovea"
FEATURES = "/perception/features"
RECOGNITION = "/decision/recognition"
SALIENCY = "/perception/saliency"
"""Saliency maps (Saliency) of the cameras perception is asked to map."""
SEARCH = "/decision/search"
"""The outcome of each search (SearchResult), decision mode ``search``."""
SCENE = "/env/scene"
BODY_ODOMETRY = "/body/odometry"
NAVIGATION_GOAL = "/navigation/goal"
NAVIGATION_STATE = "/navigation/state"
CAMERA_STATE = "/camera/state"
"""The camera node's health (CameraState): streaming, or a fault with its reason."""
SPEAKER = "/meeting/speaker"
"""Who speaks in the meeting (Speaker), latched: republished every second."""
LOG = "/log"
"""Every node's log records (Log), INFO and above."""
