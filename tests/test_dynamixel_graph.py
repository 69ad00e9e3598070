"""Graphs in real processes with ``backend:=dynamixel`` on the emulator's pty."""

from __future__ import annotations

import math
import os
import re
import signal

import numpy as np
import pytest

from cambio import messages as m
from cambio.hardware.dynamixel.emulator import EmulatorProcess
from cambio.kinematics import HeadDescription, eye_errors
from cambio.messages import topics
from cambio.runtime import GraphClient
from tests.support.control_harness import fixation_direction_error_deg
from tests.support.dynamixel import emulated_config
from tests.support.graph import launched

pytestmark = pytest.mark.processes

HEAD = HeadDescription()
IDS = (1, 2, 3, 4, 5)
FINAL = {"fixated", "unreachable", "invalid", "fault"}
TARGET = [1.0, 0.6, 0.3]  # beyond the eyes' reach: neck and eyes both move


def final_state(client: GraphClient, request_id: int, timeout: float = 15.0) -> m.GazeState:
    return client.wait_for(
        topics.GAZE_STATE, lambda s: s.request_id == request_id and s.phase in FINAL
        and (s.phase != "fixated" or s.event == "motion_done"), timeout=timeout)


def fixate(graph, request_id: int = 1) -> tuple[m.GazeState, np.ndarray]:
    """Send TARGET straight to control; its final state and the joints after it."""
    with GraphClient(master=graph.master) as client:
        client.subscribe(topics.GAZE_STATE, m.GazeState)
        client.subscribe(topics.JOINT_STATES, m.JointState)
        client.wait_for_subscribers(topics.GAZE_TARGET, timeout=20)
        client.publish(topics.GAZE_TARGET, m.GazeTarget(point=TARGET, request_id=request_id))
        state = final_state(client, request_id)
        client.spin_for(0.1)
        return state, np.array(client.inbox[topics.JOINT_STATES][-1].position)


def control_pid(graph) -> int:
    (match,) = graph.wait_for_output(r"^\[launch\] started control \(pid (\d+)\)$")
    return int(match.group(1))


def on_emulator(emu: EmulatorProcess) -> dict[str, str]:
    """The control launch's arguments for the dynamixel backend on ``emu``'s bus."""
    return {"backend": "dynamixel", "port": emu.port, "dynamixel_config": emulated_config()}


def test_swapping_sim_for_dynamixel_is_one_argument_and_fixates_the_same():
    with launched("control", {"backend": "sim"}) as graph:
        sim_state, sim_joints = fixate(graph)
    with EmulatorProcess(ids=IDS) as emu:
        with launched("control", on_emulator(emu)) as graph:
            state, joints = fixate(graph)
            assert all(emu.snapshot(i)["torque_enable"] == 1 for i in IDS)
        assert "backend closed, torque off" in graph.output()
        assert emu.torque_off_everywhere()
        for dxl_id in IDS:
            info, snap = emu.info(dxl_id), emu.snapshot(dxl_id)
            assert info["limit_violations"] == 0 and info["goal_count"] > 10
            assert snap["min_position_limit"] <= info["goal_min"] <= info["goal_max"] \
                <= snap["max_position_limit"]
    assert sim_state.phase == state.phase == "fixated"
    assert fixation_direction_error_deg(HEAD, joints, state.fixation, TARGET) < 0.3
    assert max(eye_errors(HEAD, joints, np.array(TARGET)).values()) < math.radians(0.2)
    np.testing.assert_allclose(joints, sim_joints, atol=math.radians(0.5))
    assert joints[0] > math.radians(20)  # the neck turned


def test_the_whole_default_graph_on_the_emulator_fixates_scene_objects():
    with EmulatorProcess(ids=IDS) as emu:
        with launched("dynamixel", {"port": emu.port, "rate_hz": 15,
                                            "dynamixel_config": emulated_config()}) as graph:
            graph.wait_for_nodes({"environment", "perception", "control", "decision"},
                                 timeout=30)
            with GraphClient(master=graph.master) as client:
                fixated = set()
                while len(fixated) < 2:
                    state = client.wait_for(topics.GAZE_STATE, lambda s: s.phase == "fixated",
                                            timeout=30, msg_type=m.GazeState)
                    fixated.add(state.request_id)
                    assert max(state.eye_error.values()) < 0.004  # rad
            assert "dynamixel backend up on" in graph.output()
        assert emu.torque_off_everywhere()


def test_sigterm_of_the_control_node_turns_torque_off():
    with EmulatorProcess(ids=IDS) as emu, \
            launched("control", on_emulator(emu)) as graph:
        fixate(graph)
        assert not emu.torque_off_everywhere()
        os.kill(control_pid(graph), signal.SIGTERM)
        graph.wait_for_output(r"\[control\].*backend closed, torque off", timeout=10)
        assert emu.torque_off_everywhere()


def test_an_overload_mid_graph_is_recovered_and_a_dead_servo_is_reported_as_fault():
    with EmulatorProcess(ids=IDS) as emu:
        with launched("control", on_emulator(emu)) as graph, \
                GraphClient(master=graph.master) as client:
            client.subscribe(topics.GAZE_STATE, m.GazeState)
            client.wait_for_subscribers(topics.GAZE_TARGET, timeout=20)
            emu.overload(1)
            graph.wait_for_output(r"neck_pan \(ID 1, xm430-w350\): rebooted and restored",
                                  timeout=10)
            client.publish(topics.GAZE_TARGET, m.GazeTarget(point=TARGET, request_id=2))
            assert final_state(client, 2).phase == "fixated"
            emu.set_fault(5, silent=True)
            fault = client.wait_for(topics.GAZE_STATE, lambda s: s.phase == "fault", timeout=15)
            assert re.search(r"not answering: joint right_eye_pan \(ID 5", fault.reason)
            assert all(emu.snapshot(i)["torque_enable"] == 0 for i in (1, 2, 3, 4))
            assert graph.process.poll() is None  # the graph keeps running
        for dxl_id in IDS:
            assert emu.info(dxl_id)["limit_violations"] == 0


@pytest.mark.parametrize("ids, models, message", [
    ((1, 2, 3, 5), {}, r"joint left_eye_pan \(ID 4, xm430-w350\): ping failed .* no status"),
    (IDS, {3: "xl430"}, r"joint eye_tilt \(ID 3, xm430-w350\): ID 3 on \S+ is a xl430-w250"),
])
def test_start_up_against_the_wrong_bus_fails_naming_joint_and_id(ids, models, message):
    with EmulatorProcess(ids=ids, models=models) as emu, \
            launched("control", on_emulator(emu)) as graph:
        graph.wait_for_output(message, timeout=20)
        assert graph.process.wait(timeout=20) != 0  # a required node failed: graph down
        assert "Traceback" not in graph.output()  # one clear line, not a stack
