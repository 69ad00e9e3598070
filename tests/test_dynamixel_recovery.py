"""Servos through faults and crashes: a servo silent during the safe state gets its torque off
when it answers again; corrupted replies are named as such; a control process killed mid-move
and respawned takes the servos over where they are, without letting go or jumping, and never
commands past a limit."""

from __future__ import annotations

import logging
import math
import os
import signal
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from cambio import messages as m
from cambio.control import HardwareError
from cambio.hardware.dynamixel.backend import DynamixelBackend
from cambio.hardware.dynamixel.control_table import TICKS_PER_REV
from cambio.hardware.dynamixel.emulator import EmulatorProcess
from cambio.kinematics import HeadDescription
from cambio.messages import topics
from cambio.runtime import GraphClient
from tests.support.dynamixel import emulated_config
from tests.support.graph import launched

pytestmark = pytest.mark.processes

HEAD = HeadDescription()
IDS = (1, 2, 3, 4, 5)
LOGGER = "test.dynamixel.recovery"
TICK_RAD = 2 * math.pi / TICKS_PER_REV
HOLD_TOLERANCE_TICKS = 12  # about 1°: the goals a respawned control holds vs its first one
TARGET = [1.0, 0.6, 0.3]  # neck and eyes both move
CORRUPT_FOREVER = 10**9


@pytest.fixture
def emulator():
    with EmulatorProcess(ids=IDS) as emu:
        yield emu


def backend(port: str) -> DynamixelBackend:
    return DynamixelBackend(HEAD, emulated_config(), port=port, log=logging.getLogger(LOGGER))


def cycles(be: DynamixelBackend, q, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        be.write_goals(q)
        be.read_state()
        time.sleep(0.005)


def assert_goals_within_limits(emu: EmulatorProcess) -> None:
    for dxl_id in IDS:
        info, snap = emu.info(dxl_id), emu.snapshot(dxl_id)
        assert info["limit_violations"] == 0, (dxl_id, info)
        assert snap["min_position_limit"] <= info["goal_min"] <= info["goal_max"] \
            <= snap["max_position_limit"], (dxl_id, info, snap)


def test_a_servo_silent_when_torque_went_off_gets_it_off_when_it_answers_again(emulator, caplog):
    caplog.set_level(logging.WARNING, LOGGER)
    with backend(emulator.port) as be:
        cycles(be, np.radians([5.0, 3.0, 0.0, 2.0, -2.0]), 0.1)
        emulator.set_fault(2, silent=True)
        deadline = time.monotonic() + 10
        while be.health().ok and time.monotonic() < deadline:
            be.write_goals(np.zeros(5))
            be.read_state()
        assert not be.health().ok
        assert [emulator.snapshot(i)["torque_enable"] for i in IDS] == [0, 1, 0, 0, 0]
        cycles(be, np.zeros(5), 0.5)  # still silent: still on, and the loop is not stalled
        assert emulator.snapshot(2)["torque_enable"] == 1
        emulator.set_fault(2, silent=False)
        deadline = time.monotonic() + 5
        while emulator.snapshot(2)["torque_enable"] and time.monotonic() < deadline:
            be.read_state()
            time.sleep(0.01)
        assert emulator.torque_off_everywhere()
        assert not be.health().ok  # it stays in the safe state
        before = emulator.info(2)["goal_count"]
        cycles(be, np.ones(5) * 0.1, 0.1)
        assert emulator.info(2)["goal_count"] == before  # and goals stay ignored
    assert "joint neck_tilt (ID 2, xm430-w350) answers again: torque off confirmed" in caplog.text


def test_corrupted_replies_at_start_up_are_named_as_corruption_not_a_missing_servo(emulator):
    emulator.set_fault(4, corrupt_replies=CORRUPT_FOREVER)
    with pytest.raises(HardwareError) as err:
        backend(emulator.port).open()
    text = str(err.value)
    assert "joint left_eye_pan (ID 4" in text and "bad CRC" in text, text
    assert "no status packet" not in text and "check the ID" not in text, text
    assert emulator.counters()["corrupted"] > 0
    with EmulatorProcess(ids=(1, 2, 3, 5)) as missing, pytest.raises(
            HardwareError, match=r"ID 4.*no status packet: check the ID") as err:
        backend(missing.port).open()
    assert "bad CRC" not in str(err.value)


def test_corrupted_replies_in_operation_are_named_as_corruption(emulator):
    with backend(emulator.port) as be:
        cycles(be, np.zeros(5), 0.1)
        emulator.set_fault(3, corrupt_replies=CORRUPT_FOREVER)
        deadline = time.monotonic() + 10
        while be.health().ok and time.monotonic() < deadline:
            be.write_goals(np.zeros(5))
            be.read_state()
        message = be.health().message
        assert "corrupted replies (bad CRC): joint eye_tilt (ID 3, xm430-w350)" in message
        assert "not answering" not in message
        assert emulator.torque_off_everywhere()


def test_a_new_backend_on_servos_left_running_takes_them_over_without_letting_go(emulator):
    q = np.radians([40.0, -15.0, 10.0, 12.0, -12.0])
    first = backend(emulator.port)
    first.open()
    first.write_goals(q)
    time.sleep(0.05)  # mid-move; then the process "dies" without closing
    first._close()
    history = {i: len(emulator.info(i)["torque_history"]) for i in IDS}
    since = time.monotonic()
    before = {i: emulator.snapshot(i)["present_position"] for i in IDS}
    with backend(emulator.port) as second:
        assert second.health().ok
        for dxl_id in IDS:
            assert 0 not in emulator.info(dxl_id)["torque_history"][history[dxl_id]:]
            log = emulator.goal_log(dxl_id, since)
            assert_a_place_it_passed(dxl_id, log[0][1], before[dxl_id], log[0][2], log[:4])
    assert_goals_within_limits(emulator)


def assert_a_place_it_passed(dxl_id: int, goal: int, start: float, end: float,
                             log: list) -> None:
    """The takeover's first goal (ticks) is where the servo was at some instant of the
    takeover: between its position as the takeover began (``start``) and when that goal was
    written (``end``), give or take a tick of rounding. The servo moves straight toward its old
    goal meanwhile, so however long a loaded machine makes the takeover, a goal that is not
    read from the servo (its old goal, the centre, zero) falls outside."""
    low, high = min(start, end) - 1, max(start, end) + 1
    assert low <= goal <= high, (
        f"ID {dxl_id}: the first goal {goal} is not a position the servo passed during the "
        f"takeover ({start:.1f} → {end:.1f} ticks); the log's first goals (time, goal, where): "
        f"{log}")


LAUNCH = textwrap.dedent("""
    arguments:
      - {name: port}
      - {name: dynamixel_config}
    nodes:
      - name: control
        type: control
        respawn: {delay_s: 0.5, max_retries: 3}
        parameters: {backend: dynamixel, port: $(arg port), dynamixel_config: $(arg dynamixel_config)}
""")


def _final(client: GraphClient, request_id: int, timeout: float = 30.0) -> m.GazeState:
    return client.wait_for(topics.GAZE_STATE, lambda s: s.request_id == request_id and s.phase in
                           {"fixated", "unreachable", "invalid", "fault"}
                           and (s.phase != "fixated" or s.event == "motion_done"),
                           timeout=timeout, msg_type=m.GazeState)


def test_control_killed_mid_move_and_respawned_takes_over_without_a_jump(tmp_path: Path):
    launch = tmp_path / "respawning_control.yaml"
    launch.write_text(LAUNCH)
    with EmulatorProcess(ids=IDS) as emu:
        with launched(launch, {"port": emu.port, "dynamixel_config": emulated_config()}) as graph:
            (first,) = graph.wait_for_output(r"^\[launch\] started control \(pid (\d+)\)$")
            with GraphClient(master=graph.master) as client:
                client.wait_for_subscribers(topics.GAZE_TARGET, timeout=30)
                states: list[m.GazeState] = []
                client.subscribe(topics.GAZE_STATE, m.GazeState, states.append)
                client.publish(topics.GAZE_TARGET, m.GazeTarget(point=TARGET, request_id=1))
                deadline = time.monotonic() + 20
                while not emu.snapshot(1)["moving"]:
                    assert time.monotonic() < deadline, "the neck never started moving"
                    time.sleep(0.005)
                history = {i: len(emu.info(i)["torque_history"]) for i in IDS}
                killed_wall = time.time()
                os.kill(int(first.group(1)), signal.SIGKILL)
                at_kill = {i: emu.snapshot(i)["present_position"] for i in IDS}
                graph.wait_for_output(r"^\[launch\] started control \(pid (\d+)\)$", count=2,
                                      timeout=30)
                # the goals from here on are the new process's: the killed one's last goal, in
                # the pty when it died, can reach the emulator after the kill (twice a goal 2
                # ticks ahead of the servo: the old stream's, read as the takeover's first)
                respawn_seen = time.monotonic()
                respawned_at = time.time()
                # the respawned node is up once it answers for its state again
                client.wait_for(topics.GAZE_STATE, lambda s: s.header.stamp > respawned_at,
                                timeout=30, msg_type=m.GazeState)
                client.spin_for(0.5)
                held_until = time.monotonic()
                # killed mid-move, by control's own account (the servo's moving flag is not
                # it: between two goals of the stream the servo may have caught up and stopped)
                ended = [s for s in states if s.request_id == 1
                         and s.event == "motion_done" and s.header.stamp < killed_wall]
                assert not ended, "killed too late: the move had ended"
                for dxl_id in IDS:
                    log = emu.goal_log(dxl_id, respawn_seen)
                    assert log, f"ID {dxl_id}: the respawned control commanded nothing"
                    _, first_goal, where = log[0]
                    assert_a_place_it_passed(dxl_id, first_goal, at_kill[dxl_id], where,
                                             log[:4])
                    goals = np.array([g for t, g, _ in log if t <= held_until])
                    assert np.abs(goals - first_goal).max() <= HOLD_TOLERANCE_TICKS, dxl_id
                    assert 0 not in emu.info(dxl_id)["torque_history"][history[dxl_id]:]
                # and it carries on: a new target is fixated from there
                client.publish(topics.GAZE_TARGET, m.GazeTarget(point=[1.0, -0.3, -0.1],
                                                                request_id=2))
                assert _final(client, 2).phase == "fixated"
            assert "respawning control" in graph.output()
        assert emu.torque_off_everywhere()  # the graph's orderly end lets go
        assert_goals_within_limits(emu)
