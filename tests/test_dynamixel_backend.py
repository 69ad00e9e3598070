"""The Dynamixel backend, unmodified dynamixel-sdk, against the emulator in a child process."""

from __future__ import annotations

import logging
import math
import os
import select
import signal
import subprocess
import sys
import textwrap
import threading
import time

import dynamixel_sdk as sdk
import numpy as np
import pytest

from cambio.control import HardwareError
from cambio.hardware.dynamixel import config as cfg
from cambio.hardware.dynamixel import protocol as p
from cambio.hardware.dynamixel.backend import SAFE_READ_PERIOD_S, DynamixelBackend
from cambio.hardware.dynamixel.emulator import EmulatorProcess
from cambio.hardware.dynamixel.link import CheckedPacketHandler, PatientPortHandler
from cambio.kinematics import JOINT_NAMES, HeadDescription
from tests.support.dynamixel import (
    EMULATED_REPLY_TIMEOUT_S,
    config_file,
    emulated_config,
    packaged_config,
)

pytestmark = pytest.mark.processes

HEAD = HeadDescription()
IDS = (1, 2, 3, 4, 5)
LOGGER = "test.dynamixel"


@pytest.fixture
def emulator():
    with EmulatorProcess(ids=IDS) as emu:
        yield emu


def backend(port: str, path: str = "") -> DynamixelBackend:
    """A backend on ``port`` with the configuration at ``path`` (default: the packaged one with
    the emulator's reply wait, tests/support/dynamixel.py)."""
    return DynamixelBackend(HEAD, path or emulated_config(), port=port,
                            log=logging.getLogger(LOGGER))


def count_packets(be: DynamixelBackend, start: int = 0) -> list[int]:
    """A counter (its one element) of the packets ``be`` sends from now, from ``start``."""
    sent, write = [start], be._port.writePort

    def counted(packet):
        sent[0] += 1
        return write(packet)

    be._port.writePort = counted
    return sent


def run_cycles(be: DynamixelBackend, q, seconds: float, rate_hz: float = 200.0) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        be.write_goals(q)
        be.read_state()
        time.sleep(1.0 / rate_hz)


def assert_within_limits(emulator) -> None:
    """No goal outside the position limits ever reached a servo, none was refused."""
    for dxl_id in IDS:
        info, snap = emulator.info(dxl_id), emulator.snapshot(dxl_id)
        assert info["limit_violations"] == 0
        lo, hi = snap["min_position_limit"], snap["max_position_limit"]
        assert lo <= info["goal_min"] <= info["goal_max"] <= hi, (dxl_id, info, lo, hi)


def test_start_up_configures_every_servo_and_enables_torque(emulator):
    with backend(emulator.port) as be:
        assert be.health().ok
        for dxl_id, name in zip(IDS, JOINT_NAMES, strict=True):
            snap = emulator.snapshot(dxl_id)
            limit = math.radians({"neck_pan": 120, "neck_tilt": 45, "eye_tilt": 10}
                                 .get(name, 15))
            assert snap["return_delay_time"] == 0 and snap["operating_mode"] == 3
            assert snap["min_position_limit"] == math.ceil(2048 - limit * 4096 / (2 * math.pi))
            assert snap["max_position_limit"] == math.floor(2048 + limit * 4096 / (2 * math.pi))
            assert snap["profile_velocity"] > 0 and snap["profile_acceleration"] > 0
            assert snap["torque_enable"] == 1
    assert emulator.torque_off_everywhere()


def test_goals_are_reached_and_read_back_in_si_units(emulator):
    q = np.radians([60.0, -40.0, 5.0, -8.0, 8.0])
    with backend(emulator.port) as be:
        run_cycles(be, q, 0.05)
        moving = be.read_state()
        assert moving.velocity[0] > 0.5 and moving.velocity[1] < -0.5  # rad/s, signed
        run_cycles(be, q, 1.0)
        reading = be.read_state()
        np.testing.assert_allclose(reading.position, q, atol=2 * 2 * math.pi / 4096)
        np.testing.assert_allclose(reading.velocity, 0.0, atol=1e-9)
        assert abs(reading.stamp - time.time()) < 1.0


def test_direction_and_zero_offset_map_angles_to_ticks(emulator, tmp_path):
    joints = packaged_config()["joints"]
    joints["neck_pan"].update(direction=-1, zero_offset=1900)
    with backend(emulator.port, config_file(tmp_path, joints=joints)) as be:
        run_cycles(be, np.radians([10.0, 0, 0, 0, 0]), 0.5)
        assert emulator.snapshot(1)["present_position"] == round(1900 - 10 / 360 * 4096)
        assert be.read_state().position[0] == pytest.approx(math.radians(10), abs=0.002)


def test_goals_beyond_the_limits_never_reach_the_servos(emulator):
    with backend(emulator.port) as be:
        run_cycles(be, np.radians([500.0, -90.0, 30.0, -40.0, 40.0]), 1.0)
        reading = be.read_state()
        np.testing.assert_allclose(np.degrees(reading.position), [120, -45, 10, -15, 15],
                                   atol=0.1)
    assert_within_limits(emulator)


def test_a_missing_id_fails_start_up_naming_the_joint_and_id():
    with EmulatorProcess(ids=(1, 2, 3, 5)) as emu:
        with pytest.raises(HardwareError, match=r"joint left_eye_pan \(ID 4.*no status packet"):
            backend(emu.port).open()
        assert emu.torque_off_everywhere()


def test_a_wrong_model_fails_start_up_naming_joint_id_and_models():
    expected = r"joint neck_tilt \(ID 2.*xl430-w250 \(model number 1060\).*expects xm430-w350"
    with EmulatorProcess(ids=IDS, models={2: "xl430"}) as emu, \
            pytest.raises(HardwareError, match=expected):
        backend(emu.port).open()


def test_status_return_level_below_2_is_raised_at_start_up(emulator):
    emulator.poke(2, "status_return_level", 0)
    emulator.poke(4, "status_return_level", 1)
    with backend(emulator.port) as be:
        assert be.health().ok
        assert emulator.snapshot(2)["status_return_level"] == 2
        assert emulator.snapshot(4)["status_return_level"] == 2


def test_a_servo_with_a_latched_error_is_rebooted_at_start_up(emulator):
    emulator.overload(3)
    with backend(emulator.port) as be:
        assert be.health().ok and emulator.snapshot(3)["torque_enable"] == 1
    assert emulator.info(3)["reboots"] == 1


def test_overload_is_logged_others_held_servo_rebooted_and_restored(emulator, caplog):
    q = np.radians([10.0, 5.0, 2.0, -3.0, 3.0])
    caplog.set_level(logging.WARNING, LOGGER)
    with backend(emulator.port) as be:
        run_cycles(be, q, 0.2)
        emulator.overload(3)
        run_cycles(be, q, 0.4)
        assert be.health().ok and be.stats["recoveries"] == 1
        assert emulator.snapshot(3)["torque_enable"] == 1
        assert emulator.snapshot(3)["profile_velocity"] > 0  # RAM settings restored
        assert emulator.info(3)["reboots"] == 1
    assert "joint eye_tilt (ID 3, xm430-w350): hardware error: overload error" in caplog.text
    assert "rebooted and restored" in caplog.text
    assert_within_limits(emulator)


def test_repeated_overloads_exhaust_the_budget_and_reach_the_safe_state(emulator, tmp_path):
    with backend(emulator.port, config_file(tmp_path, error_budget=2)) as be:
        for _ in range(3):
            emulator.overload(5)
            run_cycles(be, np.zeros(5), 0.25)
        health = be.health()
        assert not health.ok and "error budget exhausted" in health.message
        assert "right_eye_pan" in health.message
        assert emulator.torque_off_everywhere()
        before = emulator.info(1)["goal_count"]
        run_cycles(be, np.ones(5) * 0.1, 0.05)  # goals are ignored now
        assert emulator.info(1)["goal_count"] == before


def test_an_id_that_stops_answering_leads_to_the_safe_state_within_the_budget(emulator, caplog):
    caplog.set_level(logging.WARNING, LOGGER)
    with backend(emulator.port) as be:
        run_cycles(be, np.zeros(5), 0.1)
        emulator.set_fault(2, silent=True)
        start = time.monotonic()
        while be.health().ok and time.monotonic() - start < 10:
            be.write_goals(np.zeros(5))
            be.read_state()
        assert not be.health().ok
        # the safe state comes as the window holds one fault more than the budget (on a loaded
        # machine the faults may spread past the window, and the first ones leave it)
        budget = be.config.error_budget
        assert f"error budget exhausted ({budget + 1} faults in" in be.health().message
        assert be.stats["faults"] >= budget + 1
        assert "not answering: joint neck_tilt (ID 2, xm430-w350)" in be.health().message
        assert all(emulator.snapshot(i)["torque_enable"] == 0 for i in (1, 3, 4, 5))
        # the caller's loop is not stalled by the dead bus any more: it is tried (a torque-off
        # write and a read, each a timeout) once per SAFE_READ_PERIOD_S after the last try
        sent = count_packets(be)
        start = time.monotonic()
        for _ in range(20):
            assert be.read_state().position.shape == (5,)
        tries = 1 + (time.monotonic() - start) / SAFE_READ_PERIOD_S
        assert 0 < sent[0] <= 2 * tries, (sent[0], tries)
    assert "not answering: joint neck_tilt (ID 2" in caplog.text


@pytest.mark.parametrize("fault", [
    {"corrupt_replies": 2}, {"drop_replies": 2}, {"garbage_replies": 3}, {"delay_s": 0.01}])
def test_transient_faults_are_retried_without_charging_the_budget(emulator, fault, caplog):
    caplog.set_level(logging.WARNING, LOGGER)
    q = np.radians([5.0, 5.0, 5.0, -5.0, 5.0])
    with backend(emulator.port) as be:
        run_cycles(be, q, 0.1)
        emulator.set_fault(4, **fault)
        run_cycles(be, q, 0.6)
        emulator.set_fault(4, delay_s=0.0)
        run_cycles(be, q, 0.05)
        assert be.health().ok and be.stats["faults"] == 0
        np.testing.assert_allclose(be.read_state().position, q, atol=0.003)
    if "delay_s" not in fault and "garbage_replies" not in fault:
        assert "failed (try 1)" in caplog.text
    assert_within_limits(emulator)


def test_a_reply_within_the_configured_wait_is_taken_though_later_than_the_sdk_would_wait(
        emulator):
    q = np.radians([4.0, -3.0, 2.0, 3.0, -3.0])
    with backend(emulator.port) as be:
        assert be._port.reply_timeout_ms == 1000 * EMULATED_REPLY_TIMEOUT_S
        run_cycles(be, q, 0.2)
        emulator.set_fault(4, delay_s=0.05)  # the SDK alone waits about 34 ms
        run_cycles(be, q, 0.3, rate_hz=20.0)
        emulator.set_fault(4, delay_s=0.0)
        assert be.health().ok and be.stats["faults"] == 0
        np.testing.assert_allclose(be.read_state().position, q, atol=0.003)


def test_the_wait_for_a_reply_is_the_sdks_unless_configured():
    sdk_wait = PatientPortHandler("/dev/null", None)
    sdk_wait.tx_time_per_byte = 0.01  # ms, as at 1 Mbps (never opened: the wait is arithmetic)
    sdk_wait.setPacketTimeout(11)
    assert sdk_wait.packet_timeout == pytest.approx(0.11 + 2 * 16 + 2)
    patient = PatientPortHandler("/dev/null", 0.25)
    patient.tx_time_per_byte = 0.01
    patient.setPacketTimeout(11)
    assert patient.packet_timeout == pytest.approx(250.0)
    patient.setPacketTimeout(100_000)  # a wait the wire itself needs longer stays longer
    assert patient.packet_timeout == pytest.approx(1000 + 34)


def test_replies_slower_than_the_wait_are_faults_then_recovered(emulator):
    with backend(emulator.port) as be:
        written = count_packets(be, emulator.counters().get("packets", 0))  # all served so far
        # later than the three tries' waits: no try takes an earlier one's reply for its own
        emulator.set_fault(4, delay_s=5 * EMULATED_REPLY_TIMEOUT_S)
        be.read_state()
        emulator.set_fault(4, delay_s=0.0)
        # the late replies are out once the emulator has served every packet sent, and the
        # next transmit flushes them (however long a loaded machine takes to get there)
        deadline = time.monotonic() + 30.0
        while emulator.counters().get("packets", 0) < written[0]:
            assert time.monotonic() < deadline, "the emulator never served the packets sent"
            time.sleep(0.01)
        run_cycles(be, np.zeros(5), 0.1)
        assert be.health().ok and 1 <= be.stats["faults"] <= 2  # state (and error poll) read


def test_a_port_left_busy_by_an_interrupted_transaction_is_recovered(emulator):
    with backend(emulator.port) as be:
        be._port.is_using = True  # what an exception between tx and rx leaves behind
        be.read_state()
        assert be.stats["port_recoveries"] == 1 and be.stats["faults"] == 0
        be._port.is_using = True
    assert emulator.torque_off_everywhere()


def test_a_lost_port_is_the_safe_state_not_an_exception(emulator):
    with backend(emulator.port) as be:
        run_cycles(be, np.zeros(5), 0.05)
        emulator.stop()  # as if the adapter were unplugged
        run_cycles(be, np.zeros(5), 0.05)
        health = be.health()
        assert not health.ok and f"serial port {emulator.port} lost" in health.message


def test_torque_is_off_after_an_exception_in_the_control_loop(emulator):
    with pytest.raises(RuntimeError, match="planner bug"), backend(emulator.port) as be:
        be.write_goals(np.zeros(5))
        raise RuntimeError("planner bug")
    assert emulator.torque_off_everywhere()


CHILD = textwrap.dedent("""
    import signal, sys, numpy as np
    from cambio.hardware.dynamixel.backend import SAFE_READ_PERIOD_S, DynamixelBackend
    from cambio.kinematics import HeadDescription

    def stop(signum, frame):
        raise SystemExit(0)   # what the node runtime's handler leads to

    signal.signal(signal.SIGTERM, stop)
    with DynamixelBackend(HeadDescription(), port=sys.argv[1]) as be:
        print("up", flush=True)
        while True:
            be.write_goals(np.radians([30.0, 0, 0, 0, 0]))
            be.read_state()
""")


def test_torque_is_off_after_sigterm_of_the_process_mid_transaction(emulator):
    proc = subprocess.Popen([sys.executable, "-c", CHILD, emulator.port],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "up"
        time.sleep(0.2)
        assert emulator.snapshot(1)["torque_enable"] == 1
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
    assert emulator.torque_off_everywhere()


def test_config_errors_name_the_file_and_key(tmp_path):
    with pytest.raises(cfg.ConfigError, match="no serial port"):
        DynamixelBackend(HEAD, config_file(tmp_path, port=""))
    with pytest.raises(cfg.ConfigError, match="refuses 4.5 Mbps"):
        DynamixelBackend(HEAD, config_file(tmp_path, baud_rate=4_500_000))
    with pytest.raises(HardwareError, match="cannot open Dynamixel port /nonexistent"):
        backend("/nonexistent/ttyUSB9").open()


def test_nothing_is_left_running(emulator):
    with backend(emulator.port):
        pass
    emulator.stop()
    out = subprocess.run(["pgrep", "-f", "cambio.hardware.dynamixel.emulator"],
                         capture_output=True, text=True).stdout.split()
    assert str(os.getpid()) not in out and not [pid for pid in out
                                                 if _parent(pid) == os.getpid()]


def _parent(pid: str) -> int:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return int(fh.read().rsplit(")", 1)[1].split()[1])
    except OSError:
        return -1


def _answer_late(master: int, instruction: bytes, replies: bytes) -> None:
    """Wait for ``instruction`` on the pty, then send ``replies``."""
    seen = b""
    deadline = time.monotonic() + 5.0
    while instruction not in seen and time.monotonic() < deadline:
        if select.select([master], [], [], 0.1)[0]:
            seen += os.read(master, 256)
    os.write(master, replies)


@pytest.mark.parametrize(("handler", "read"), [
    (lambda: sdk.PacketHandler(2.0), 0xC2),  # the SDK takes any status packet from the ID
    (CheckedPacketHandler, 0x00),
], ids=["stock-sdk", "backend"])
def test_a_late_reply_to_an_earlier_read_is_not_taken_for_this_one(handler, read):
    """A sync read retried after a timeout can leave the first try's replies coming in late,
    after the next instruction. Present Current/Velocity/Position bytes must not pass for
    Hardware Error Status (a spurious alert would reboot a healthy servo)."""
    master, slave = os.openpty()
    port = sdk.PortHandler(os.ttyname(slave))
    try:
        assert port.openPort()
        group = sdk.GroupSyncRead(port, handler(), 70, 1)
        group.addParam(1)
        stale = p.encode_status(1, 0, bytes([0xC2, 0, 0, 0, 0, 0, 0, 0, 0, 8]))
        answer = threading.Thread(target=_answer_late, args=(
            master, p.sync_read([1], 70, 1), stale + p.encode_status(1, 0, b"\x00")))
        answer.start()
        assert group.txRxPacket() == sdk.COMM_SUCCESS
        answer.join()
        assert group.getData(1, 70, 1) == read
    finally:
        port.closePort()
        os.close(master)
        os.close(slave)
