"""The control node in real processes: control + sim backend + a target publisher."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np
import pytest

from cambio import messages as m
from cambio.kinematics import HeadDescription, eye_errors
from cambio.messages import topics
from cambio.runtime import GraphClient, Registry
from cambio.runtime.repeats import Repeats
from nodes.control import gaze_messages
from tests.support.control_harness import fixation_direction_error_deg
from tests.support.graph import HandGraph, free_tcp_endpoint, graph_env, launched

pytestmark = pytest.mark.processes

HEAD = HeadDescription()
FINAL = {"fixated", "unreachable", "invalid", "fault"}


def final_state(client: GraphClient, request_id: int, timeout: float = 10.0) -> m.GazeState:
    """The state that ends ``request_id``: its motion_done, or a refusal."""
    return client.wait_for(
        topics.GAZE_STATE, lambda s: s.request_id == request_id and s.phase in FINAL
        and (s.phase != "fixated" or s.event == "motion_done"), timeout=timeout)


def test_the_graph_reaches_fixation_and_refuses_a_bad_target() -> None:
    with launched("control", {"policy": "thesis", "sim_latency_s": 0.005}) as graph, \
            GraphClient(master=graph.master) as client:
        client.subscribe(topics.GAZE_STATE, m.GazeState)
        client.subscribe(topics.JOINT_STATES, m.JointState)
        client.wait_for_subscribers(topics.GAZE_TARGET, timeout=15)
        target = [1.0, 0.6, 0.3]  # beyond the eyes' reach: neck and eyes
        client.publish(topics.GAZE_TARGET, m.GazeTarget(point=target, request_id=11))
        state = final_state(client, 11)
        assert state.phase == "fixated"
        assert max(state.eye_error.values()) < math.radians(0.2)
        now = client.inbox[topics.JOINT_STATES][-1].position
        assert fixation_direction_error_deg(HEAD, now, state.fixation, target) < 0.3
        client.spin_for(0.1)
        joints = client.inbox[topics.JOINT_STATES][-1]  # the newest
        assert joints.name == ["neck_pan", "neck_tilt", "eye_tilt", "left_eye_pan",
                               "right_eye_pan"]
        errors = eye_errors(HEAD, np.array(joints.position), np.array(target))
        assert max(errors.values()) < math.radians(0.2)
        assert joints.position[0] > math.radians(20)  # the neck turned
        assert {j.eyelid for j in client.inbox[topics.JOINT_STATES]} == {1.0}  # no blinks

        client.publish(topics.GAZE_TARGET, m.GazeTarget(point=[-1.0, 0.0, 0.0], request_id=12))
        refused = final_state(client, 12)
        assert refused.phase == "unreachable" and "behind the head" in refused.reason
        graph.wait_for_output(r"request 12: unreachable", timeout=5)
    assert "backend closed, torque off" in graph.output()


def test_with_idle_gaze_and_blinks_the_head_blinks_and_glances_about_a_fixation() -> None:
    args = {"idle_gaze": True, "blinks": True, "idle_seed": 5}
    with launched("control", args) as graph, GraphClient(master=graph.master) as client:
        client.subscribe(topics.GAZE_STATE, m.GazeState)
        client.subscribe(topics.JOINT_STATES, m.JointState)
        client.wait_for_subscribers(topics.GAZE_TARGET, timeout=15)
        target = np.array([1.5, 0.1, 0.05])
        client.publish(topics.GAZE_TARGET, m.GazeTarget(point=list(target), request_id=3))
        assert final_state(client, 3).phase == "fixated"
        client.inbox[topics.JOINT_STATES].clear()
        # 17 blinks a minute on average: within 20 s the lids shut (this seed's first interval
        # is a few seconds), and the eyes leave the point and come back
        shut = client.wait_for(topics.JOINT_STATES, lambda j: j.eyelid == 0.0, timeout=20)
        assert shut.eyelid == 0.0
        seen = list(client.inbox[topics.JOINT_STATES])
        client.spin_for(3.0)
        seen += list(client.inbox[topics.JOINT_STATES])
        errors = [math.degrees(max(eye_errors(HEAD, np.array(j.position), target).values()))
                  for j in seen]
        assert max(errors) > 0.5 and min(errors) < 0.2
        assert max(errors) < 5.5  # idle saccades stay small
        # both turned off live: the eyes go back onto the point and stay, the lids open
        for name in ("idle_gaze", "blinks"):
            assert client.node_request("control", {"op": "set_param", "name": name,
                                                   "value": False}) == {"value": False}
        client.spin_for(0.5)
        client.inbox[topics.JOINT_STATES].clear()
        client.spin_for(2.0)
        after = list(client.inbox[topics.JOINT_STATES])
        assert after and {j.eyelid for j in after} == {1.0}
        assert np.ptp([j.position for j in after], axis=0).max() < 1e-9
        still = eye_errors(HEAD, np.array(after[-1].position), target)
        assert max(still.values()) < math.radians(0.2)
    assert "backend closed, torque off" in graph.output()


def test_an_unchanged_state_is_repeated_at_its_rate_and_a_change_goes_out_at_once() -> None:
    every_period, at_4_hz = Repeats(0.0), Repeats(4.0)
    assert all(every_period.due("still", t / 64) for t in range(10))
    sent = [t / 64 for t in range(64) if at_4_hz.due("still", t / 64)]
    assert sent == [0.0, 0.25, 0.5, 0.75]
    assert at_4_hz.due("moving", 0.85)  # a new key: at once
    assert at_4_hz.due("still", 0.86)  # and back
    assert not at_4_hz.due("still", 0.87)
    assert at_4_hz.due("still", 0.88, changed=True)  # an event goes out whatever the key


def test_a_still_head_repeats_its_joint_states_at_joint_state_rate_hz() -> None:
    """At 50 Hz with ``joint_state_rate_hz`` 2: a moving head's joints every period, a still
    head's at most twice a second (a slow machine sends fewer, never more)."""
    graph = HandGraph()
    try:
        graph.run("control", "control", "rate_hz:=50", "joint_state_rate_hz:=2")
        with GraphClient(master=graph.master) as client:
            client.subscribe(topics.GAZE_STATE, m.GazeState)
            client.subscribe(topics.JOINT_STATES, m.JointState)
            client.wait_for_subscribers(topics.GAZE_TARGET, timeout=15)
            client.wait_for(topics.JOINT_STATES, timeout=10)
            client.inbox[topics.JOINT_STATES].clear()
            client.publish(topics.GAZE_TARGET, m.GazeTarget(point=[1.0, 0.6, 0.3], request_id=4))
            assert final_state(client, 4).phase == "fixated"
            moving = [j for j in client.inbox[topics.JOINT_STATES] if any(j.velocity)]
            assert len({tuple(j.position) for j in moving}) >= 5  # the movement sampled
            client.spin_for(0.5)
            client.inbox[topics.JOINT_STATES].clear()
            t0 = time.monotonic()
            client.spin_for(3.0)
            still = list(client.inbox[topics.JOINT_STATES])
            elapsed = time.monotonic() - t0
            assert 1 <= len(still) <= 2.0 * elapsed + 1
            assert all(not any(j.velocity) for j in still)
            assert len({tuple(j.position) for j in still}) == 1
    finally:
        graph.close()


def test_gaze_messages_publish_one_state_per_event() -> None:
    from cambio.control import GazeStatus

    status = GazeStatus(phase="fixated", request_id=3, fixation=np.array([1.0, 0, 0.1]),
                        target=np.array([1.0, 0, 0.1]), eye_error={"left": 0.0, "right": 0.0},
                        events=["saccade_done", "motion_done"])
    msgs = gaze_messages(status)
    assert [x.event for x in msgs] == ["saccade_done", "motion_done"]
    assert all(x.request_id == 3 and x.fixation == [1.0, 0.0, 0.1] for x in msgs)
    assert [x.event for x in gaze_messages(GazeStatus(phase="idle"))] == [""]


@pytest.mark.parametrize(("args", "message"), [
    (["head:={tmp}/missing.yaml"], "head description {tmp}/missing.yaml: cannot read"),
    (["head:={tmp}/bad.yaml"], "bad.yaml: baseline: must be > 0 m, got -1.0"),
    (["backend:=dynamixel", "port:={tmp}/no-tty"], "cannot open Dynamixel port {tmp}/no-tty"),
    (["backend:=dynamixel", "dynamixel_config:={tmp}/missing.yaml"],
     "{tmp}/missing.yaml: cannot read the Dynamixel config"),
    (["rate_hz:=0.5"], "parameter 'rate_hz': 0.5 is outside [1.0, 2000.0]"),
    (["rate_hz:=5000"], "parameter 'rate_hz': 5000.0 is outside [1.0, 2000.0]"),
    (["policy:=human", "human.skew_min:=0.7"],
     "parameter human.skew_min must be <= 0.5, got 0.7"),
    (["policy:=human", "human.vor_off_above_deg:=10"],
     "parameter human.vor_off_above_deg must exceed vor_full_below_deg"),
    (["human.saccade_latency_s:=-0.1"],
     "parameter 'human.saccade_latency_s': -0.1 is outside [0.0, None]"),
], ids=["missing-head", "bad-head", "missing-port", "missing-config", "rate-too-low",
        "rate-too-high", "human-skew", "human-vor", "human-latency"])
def test_a_bad_head_or_backend_stops_the_node_with_one_clear_line(tmp_path, args, message):
    (tmp_path / "bad.yaml").write_text("baseline: -1\n")
    master = free_tcp_endpoint()
    registry = Registry(master)
    registry.start()
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "cambio.launcher.run", "--type", "control",
             *(a.format(tmp=tmp_path) for a in args)],
            env=graph_env(master), capture_output=True, text=True, timeout=60)
    finally:
        registry.stop()
    assert proc.returncode == 2, proc.stderr
    assert message.format(tmp=tmp_path) in proc.stderr
    assert "Traceback" not in proc.stderr
