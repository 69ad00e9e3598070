"""Every participant an agent: `cambio launch meeting agents:=true` in real processes, on the
meeting scene with two participants (tests/support/meeting_of_three.yaml). Each avatar (bob,
carol) runs its own perception, decision and control under its namespace, sees the others
through its own rendered eyes, and all three agents (the main one too) attend socially. After `cambio speak NAME` every other agent ends fixated on NAME's face: its
``GazeState.object`` names NAME, and the test checks on the scene's geometry (the avatars at
the joints /env/scene gives, the main agent among them) that its eyes point at that face. The
viewer with a group: tests/test_agents_viewer.py."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from cambio import messages as m
from cambio.messages import topics
from cambio.render.scene_message import avatars
from cambio.runtime import GraphClient
from cambio.runtime.operations import GetParam, Info
from tests.support.geometry import eyes_off_deg
from tests.support.graph import LIGHT_RATES, REPO_ROOT, LaunchedGraph, cambio_speak, launched

pytestmark = pytest.mark.processes

AGENTS = ("agent", "bob", "carol")
"""The main agent (root namespace, named ``agent``) and the scene's two avatars."""
SCENE = REPO_ROOT / "tests" / "support" / "meeting_of_three.yaml"
NODES = {"environment", "perception", "control", "decision", "floor", "eyes_0", "eyes_1",
         *(f"{a}/{n}" for a in AGENTS[1:] for n in ("perception", "decision", "control"))}
LOOK_TOL_DEG = 1.0
"""Both eyes' axes this close to the speaker's face point (deg)."""
FACE_TOL_M = 0.15
"""A fixation this close to the speaker's face point is on his head (m)."""


@pytest.fixture(scope="module")
def graph() -> Iterator[LaunchedGraph]:
    args = {"scene": SCENE, "agents": "true", **LIGHT_RATES, "rate_hz": 10, "renderers": 2}
    with launched("meeting", args) as graph:
        graph.wait_for_nodes(NODES, timeout=60)
        yield graph




def gaze_topic(agent: str) -> str:
    return topics.agent_topic("" if agent == "agent" else agent, topics.GAZE_STATE)


def all_look_at(c: GraphClient, speaker: str, timeout: float) -> dict[str, float]:
    """Wait until every agent but ``speaker`` has fixated ``speaker`` (its last gaze state:
    fixated, object ``speaker``, the fixation within :data:`FACE_TOL_M` of his face) and a
    scene shows each one's eyes on his face; each listener's eye error then (deg)."""
    listeners = [a for a in AGENTS if a != speaker]
    deadline = time.monotonic() + timeout
    last: dict[str, m.GazeState] = {}
    off: dict[str, float] = {}
    while True:
        assert time.monotonic() < deadline, (
            f"not every agent looks at {speaker}: eyes off his face by {off} deg; last gaze "
            f"states {[(a, s.phase, s.object) for a, s in last.items()]}")
        scene = c.wait_for(topics.SCENE, timeout=10, msg_type=m.Scene)
        for a in listeners:
            inbox = c.inbox[c.topic(gaze_topic(a))]
            if inbox:
                last[a] = inbox[-1]
                inbox.clear()
        byname = {av.name: av for av in avatars(scene)}
        face = byname[speaker].face_point(byname[speaker].joints)
        off = {a: eyes_off_deg(byname[a], face) for a in listeners}
        fixated = all(a in last and last[a].phase == m.Phase.FIXATED
                      and last[a].object == speaker
                      and np.linalg.norm(np.array(last[a].fixation) - face) < FACE_TOL_M
                      for a in listeners)
        if fixated and max(off.values()) < LOOK_TOL_DEG:
            return off


def test_after_each_speaker_every_other_agent_fixates_his_face(graph) -> None:
    with GraphClient(master=graph.master) as c:
        c.subscribe(topics.SCENE, m.Scene)
        for a in AGENTS:
            c.subscribe(gaze_topic(a), m.GazeState)
        for speaker in ("bob", "carol", "agent"):
            done = cambio_speak(graph, speaker)
            assert done.returncode == 0 and done.stdout.strip() == f"speaker: {speaker}", \
                done.stdout + done.stderr
            off = all_look_at(c, speaker, timeout=40)
            assert set(off) == set(AGENTS) - {speaker}


def test_each_agent_sees_through_its_own_eyes(graph) -> None:
    """bob's eyes are rendered from his seat: his cameras sit at his face, his own head is
    not in his images, and the main agent (named in /env/scene) is."""
    with GraphClient(master=graph.master) as c:
        c.subscribe(topics.SCENE, m.Scene)
        c.subscribe("/bob/env/left/depth", m.Depth)
        scene = c.wait_for(topics.SCENE, timeout=10, msg_type=m.Scene)
        depth = c.wait_for("/bob/env/left/depth", timeout=10, msg_type=m.Depth)
    byname = {o.name: o for o in scene.objects}
    eye = depth.camera.pose_matrix()[:3, 3]
    assert np.linalg.norm(eye - np.array(byname["bob"].position)) < 0.06  # half the eyes' gap
    assert byname["agent"].id == m.SELF_ID and byname["agent"].shape == "avatar"
    seen = set(np.unique(depth.ids).tolist())
    assert byname["bob"].id not in seen
    assert byname["table"].id in seen


def test_two_renderers_share_the_agents_eyes(graph) -> None:
    """renderers:=2: eyes_0 and eyes_1 each publish the eyes of its share of the agents, and
    every agent's perception receives its own."""
    eye_topics = {a: {topics.agent_topic(a, t(e)) for e in topics.EYES
                      for t in (topics.image_topic, topics.depth_topic)} for a in AGENTS[1:]}
    with GraphClient(master=graph.master) as c:
        c.spin_for(2.0)  # a few frames of each
        published = {n: set(c.node_request(n, Info())["publishes"]) for n in ("eyes_0", "eyes_1")}
        received = {a: c.node_request(f"{a}/perception", Info())["stats"] for a in AGENTS[1:]}
    shares = {n: {a for a, tops in eye_topics.items() if tops <= topics_} for n, topics_ in
              published.items()}
    assert shares["eyes_0"] and shares["eyes_1"] and not shares["eyes_0"] & shares["eyes_1"]
    assert shares["eyes_0"] | shares["eyes_1"] == set(AGENTS[1:])
    for a in AGENTS[1:]:
        assert received[a][f"/{a}/env/left/image"]["received"] > 0, received[a]


def test_the_agents_nodes_run_below_the_renderers_priority(graph) -> None:
    """The one environment renders every agent's eyes: the agents' own nodes yield to it."""
    with GraphClient(master=graph.master) as c:
        nodes = c.graph_nodes()

    def scheduling(node: str) -> tuple[int, int]:
        """(nice, policy) of the node's process (/proc/PID/stat fields 19 and 41)."""
        stat = Path(f"/proc/{nodes[node]['pid']}/stat").read_text()
        fields = stat.rsplit(")", 1)[1].split()
        return int(fields[16]), int(fields[38])

    assert scheduling("environment") == (0, os.SCHED_OTHER)
    assert {scheduling(f"{a}/{n}") for a in AGENTS[1:] for n in ("perception", "decision",
                                                                 "control")} == {
        (5, os.SCHED_BATCH)}


def test_the_agents_perception_and_decision_batch_what_they_receive(graph) -> None:
    """launch/agent.yaml's batch_s reaches each agent's node, the meeting's reaches the main
    agent's decision (one tick of its 20 Hz); the others answer at once."""
    with GraphClient(master=graph.master) as c:
        batch = {n: c.node_request(n, Info())["batch_s"]
                 for n in ("perception", "decision", "control",
                           *(f"{a}/{k}" for a in AGENTS[1:]
                             for k in ("perception", "decision", "control")))}
    assert batch == {"perception": 0.0, "decision": 0.05, "control": 0.0,
                     **{f"{a}/{k}": v for a in AGENTS[1:]
                        for k, v in (("perception", 0.03), ("decision", 0.1), ("control", 0.0))}}


def test_every_agent_looks_with_its_own_eyes_and_none_reads_the_overview(graph) -> None:
    """Participants are found in an agent's own eyes' images only, so no perception follows
    the overview camera (nobody asked for one of its pixels): the environment renders none
    for them."""
    overview = {topics.image_topic("overview"), topics.depth_topic("overview")}
    with GraphClient(master=graph.master) as c:
        nodes = c.graph_nodes()
        cameras = {n: c.node_request(n, GetParam(name="object_cameras"))["value"]
                   for n in ("perception", *(f"{a}/perception" for a in AGENTS[1:]))}
    assert set(map(tuple, cameras.values())) == {("left", "right")}, cameras
    assert not any(overview & set(nodes[n]["subscribes"]) for n in cameras)


def test_a_killed_agent_node_respawns_and_its_agent_carries_on(graph) -> None:
    done = cambio_speak(graph, "carol")
    assert done.returncode == 0, done.stdout + done.stderr
    with GraphClient(master=graph.master) as c:
        pid = c.graph_nodes()["bob/control"]["pid"]
        os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 30
        while c.graph_nodes().get("bob/control", {}).get("pid") in (pid, None):
            assert time.monotonic() < deadline, "bob/control was not respawned"
            c.spin_for(0.2)
        c.subscribe(topics.SCENE, m.Scene)
        for a in AGENTS:
            c.subscribe(gaze_topic(a), m.GazeState)
        all_look_at(c, "carol", timeout=40)
