"""The meeting on a person's head, in social attention: `cambio launch meeting mode:=social
head:=human policy:=human` in real processes (environment, perception, control, decision,
navigation, the floor node, the viewer). The agent fixates the avatars with eyes that reach
beyond the default head's ±15°; `cambio speak NAME` makes everyone look at NAME, checked on
the geometry of the scene the environment renders (the avatars at the joints /env/scene
gives)."""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Iterator

import numpy as np
import pytest

from cambio import messages as m
from cambio.kinematics import HeadDescription, eye_errors, joint_vector
from cambio.messages import topics
from cambio.render.scene_message import avatars
from cambio.runtime import GraphClient
from tests.support.geometry import eyes_off_deg
from tests.support.graph import LIGHT_RATES, LaunchedGraph, cambio_speak, launched

pytestmark = pytest.mark.processes

HEAD = HeadDescription.load("human")
ARGS = {"head": "human", "policy": "human", "mode": "social", **LIGHT_RATES, "viewer": "true",
        "viewer_port": 0, "timeline": "[[0, agent]]"}
"""The floor's timeline gives the agent the floor at the start."""
NODES = {"environment", "perception", "control", "decision", "navigation", "viewer", "floor"}
AVATARS = {"alice", "bob", "carol"}
LOOK_TOL_DEG = 1.0
"""A participant looks at a face when both her eyes' axes pass this close to it (deg)."""


@pytest.fixture(scope="module")
def graph() -> Iterator[LaunchedGraph]:
    with launched("meeting", ARGS) as graph:
        graph.wait_for_nodes(NODES, timeout=40)
        yield graph




def fixations_on(c: GraphClient, wanted: set[str], count: int, timeout: float
                 ) -> list[tuple[m.GazeState, np.ndarray]]:
    """The next ``count`` fixations of objects in ``wanted``, each with the joints read just
    after it."""
    out = []
    while len(out) < count:
        c.inbox[c.topic(topics.GAZE_STATE)].clear()  # states from now on, not queued ones
        state = c.wait_for(topics.GAZE_STATE,
                           lambda s: s.phase == "fixated" and s.object in wanted,
                           timeout=timeout)
        c.inbox[c.topic(topics.JOINT_STATES)].clear()  # the joints read from now on
        q = joint_vector(c.wait_for(topics.JOINT_STATES, timeout=5).as_dict())
        out.append((state, q))
    return out


def test_the_speaking_agent_fixates_each_avatar_with_a_persons_eye_range(graph) -> None:
    widest = 0.0
    fixated: set[str] = set()
    with GraphClient(master=graph.master) as c:
        c.wait_for(topics.SPEAKER, lambda s: s.name == "agent", timeout=10,
                   msg_type=m.Speaker)  # from the timeline, with no cambio speak
        c.subscribe(topics.JOINT_STATES, m.JointState)
        c.subscribe(topics.GAZE_STATE, m.GazeState)
        while len(fixated) < 2:
            [(state, q)] = fixations_on(c, AVATARS - fixated, 1, timeout=40)
            # the fixation checked on the human head's geometry, from the joints read
            errors = eye_errors(HEAD, q, np.array(state.target))
            assert max(errors.values()) < math.radians(0.5)
            fixated.add(state.object)
            widest = max(widest, abs(q[3]), abs(q[4]))
    lim = HEAD.limits["left_eye_pan"]
    assert widest <= lim.upper + 1e-6
    # the meeting's participants sit far to the sides: a person's eyes take a share beyond
    # the default head's ±15° before the head turns the rest
    assert widest > math.radians(15.0)


def test_when_bob_speaks_the_agent_and_the_others_look_at_his_face(graph) -> None:
    done = cambio_speak(graph, "bob")
    assert done.returncode == 0 and done.stdout.strip() == "speaker: bob", \
        done.stdout + done.stderr
    with GraphClient(master=graph.master) as c:
        c.subscribe(topics.JOINT_STATES, m.JointState)
        c.subscribe(topics.GAZE_STATE, m.GazeState)
        c.subscribe(topics.SCENE, m.Scene)
        [(state, q)] = fixations_on(c, {"bob"}, 1, timeout=40)
        errors = eye_errors(HEAD, q, np.array(state.target))
        assert max(errors.values()) < math.radians(0.5)
        # the target lies on bob's head: within his head's reach of the face point
        scene = c.wait_for(topics.SCENE, timeout=10, msg_type=m.Scene)
        bob = next(av for av in avatars(scene) if av.name == "bob")
        assert np.linalg.norm(np.array(state.target) - bob.face_point(bob.joints)) < 0.15
        # alice and carol turn to bob's face: a scene shows it (they glance away 0.4 s of each 3.4 s)
        looked: dict[str, float] = {}
        deadline = scene.header.stamp + 10.0  # several listening cycles
        while set(looked) != {"alice", "carol"} or max(looked.values()) > LOOK_TOL_DEG:
            scene = c.wait_for(topics.SCENE, timeout=10, msg_type=m.Scene)
            assert scene.header.stamp < deadline, looked
            byname = {av.name: av for av in avatars(scene)}
            face = byname["bob"].face_point(byname["bob"].joints)
            looked = {n: eyes_off_deg(byname[n], face) for n in ("alice", "carol")}


def test_a_speaker_who_is_no_participant_is_refused_and_silence_is_acknowledged(graph) -> None:
    refused = cambio_speak(graph, "zed")
    assert refused.returncode == 1, refused.stdout + refused.stderr
    assert "'zed' is no participant" in refused.stderr
    assert all(name in refused.stderr for name in ("agent", *AVATARS)), refused.stderr
    silent = cambio_speak(graph, "--none")
    assert silent.returncode == 0 and silent.stdout.strip() == "speaker: nobody", \
        silent.stdout + silent.stderr
    with GraphClient(master=graph.master) as c:  # latched: a late reader has it within 1 s
        c.subscribe(topics.SPEAKER, m.Speaker)
        speaker = c.wait_for(topics.SPEAKER, timeout=3, msg_type=m.Speaker)
    assert speaker.name == ""


def test_a_killed_floor_respawns_with_its_speaker(graph) -> None:
    done = cambio_speak(graph, "carol")
    assert done.returncode == 0, done.stdout + done.stderr
    with GraphClient(master=graph.master) as c:
        pid = c.graph_nodes()["floor"]["pid"]
        c.spin_for(1.5)  # a heartbeat carries the speaker to the registry
        os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 30
        while c.graph_nodes().get("floor", {}).get("pid") in (pid, None):
            assert time.monotonic() < deadline, "the floor was not respawned"
            c.spin_for(0.2)
        c.subscribe(topics.SPEAKER, m.Speaker)
        speaker = c.wait_for(topics.SPEAKER, lambda s: s.header.stamp > 0, timeout=10,
                             msg_type=m.Speaker)
    assert speaker.name == "carol"
