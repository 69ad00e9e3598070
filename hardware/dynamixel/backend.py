"""The ``dynamixel`` backend: five X-series servos on one Protocol 2.0 bus via dynamixel-sdk.

Start-up pings every configured ID and checks its model number, then sets Return Delay Time
0, Drive Mode 0, Operating Mode (position), Min/Max Position Limit (the joint limits) where
they differ (EEPROM: with torque off), the profiles, puts Goal Position at the present position
and enables torque (bounded retries, verified by reading back). Servos already configured (a
control process restarted after a crash) keep their torque: they are taken over where they
are, without being let go. Each control cycle is one GroupSyncWrite of Goal
Position and one GroupSyncRead of Present Current/Load, Velocity and Position. Hardware Error
Status is polled on a slower period, because a sync read drops each servo's error byte.

Faults: a failed transaction is retried (``retries``); a servo with a hardware error is
logged with the decoded bits, the others are held where they are, the faulty one is rebooted
and its RAM settings and torque restored. Every fault is charged to an error budget
(``error_budget`` faults within ``error_window_s``); past it, or when a recovery fails, the
backend goes to its safe state: torque off everywhere, goals ignored, :meth:`health` not ok; a
servo that did not confirm its torque off (silent then) gets it again whenever it answers.
A reply that arrives corrupted (bad CRC) is reported as such, not as a missing servo.
Torque is turned off by :meth:`close`, and by an ``atexit`` hook should the process end
without closing.

This module is the policy (start-up, the cycle, the fault budget and the safe state); the
transactions, their retries and result codes are :class:`~.link.Link`'s.
"""

from __future__ import annotations

import atexit
import collections
import importlib.resources
import logging
import os
import time
from pathlib import Path

import dynamixel_sdk as sdk
import numpy as np

from cambio.control.backend import Backend, BackendHealth, HardwareError, JointReading
from cambio.kinematics import JOINT_NAMES, HeadDescription

from . import config as cfg
from . import control_table as ct
from . import protocol as p
from .link import COMM_OK, PORT_ERRORS, Link

_SETTLE_S = 0.05  # after a write whose reply we do not wait for
SAFE_READ_PERIOD_S = 0.2  # in the safe state, how often the joints are still read


def default_config_path() -> str:
    """The packaged default head configuration (``launch/heads/dynamixel_head.yaml``)."""
    return str(importlib.resources.files("cambio.launch") / "heads" / "dynamixel_head.yaml")


class DynamixelBackend(Backend):
    """Five servos on one bus. ``config_path`` '' means the packaged default head config;
    ``port`` overrides the config's port (e.g. an emulator's pty path)."""

    def __init__(self, head: HeadDescription, config_path: str = "", port: str | None = None,
                 log: logging.Logger | None = None):
        super().__init__(head, log)
        self.config = cfg.load(config_path or default_config_path()).with_port(port)
        self.head = cfg.reachable_head(self.config, head, self.log)
        if not self.config.port:
            raise cfg.ConfigError(f"{self.config.source}: no serial port (set 'port' or pass "
                                  "port:=/dev/ttyUSB0)")
        self.limits = cfg.resolve(self.config, self.head)
        self._servos = self.config.joints  # JOINT_NAMES order
        self.stats: collections.Counter[str] = collections.Counter()
        self._link = Link(self.config.port, self.config.baud_rate, self.config.retries,
                          self.stats, self.log, on_alert=self._poll_errors_soon,
                          reply_timeout_s=self.config.reply_timeout_s)
        self._write_group: sdk.GroupSyncWrite | None = None
        self._read_group: sdk.GroupSyncRead | None = None
        self._error_group: sdk.GroupSyncRead | None = None
        self._health = BackendHealth()
        self._faults: collections.deque[float] = collections.deque()
        self._next_error_poll = 0.0
        self._warned_ignoring = False
        self._torque_unconfirmed: list[cfg.JointServo] = []  # silent when torque went off
        n = len(JOINT_NAMES)
        self._last = JointReading(np.zeros(n), np.zeros(n), 0.0)
        self.load = np.zeros(n)  # Present Current (A) for XM430, Present Load (fraction) XL430

    @property
    def _port(self) -> sdk.PortHandler | None:
        """The SDK's port while open, else None."""
        return self._link.port

    # ---- Backend interface ----
    def health(self) -> BackendHealth:
        return self._health

    def _open(self) -> None:
        self._link.open()
        try:
            _check_latency_timer(self.config.port, self.log)
            self._start_up()
        except BaseException:
            self._close()
            raise
        atexit.register(self._torque_off_at_exit)

    def _close(self) -> None:
        atexit.unregister(self._torque_off_at_exit)
        self._link.close()

    def _set_torque(self, enabled: bool) -> None:
        if self._port is None:
            return
        if not enabled:
            self._torque_off_all()
            return
        if not self._health.ok:
            raise HardwareError(f"torque stays off: backend is in its safe state "
                                f"({self._health.message})")
        for servo in self._servos:
            self._enable_torque(servo)

    def _write_goals(self, positions: np.ndarray) -> None:
        if not self._health.ok or self._port is None:
            if not self._warned_ignoring:
                self.log.warning("ignoring goals: %s", self._health.message or "port closed")
                self._warned_ignoring = True
            return
        try:
            self._send_goal_ticks(self.limits.to_ticks(positions))
        except PORT_ERRORS as exc:
            self._port_lost(exc)

    def _read_state(self) -> JointReading:
        try:
            return self._read_state_unguarded()
        except PORT_ERRORS as exc:
            self._port_lost(exc)
            return self._last

    def _port_lost(self, exc: BaseException) -> None:
        """The adapter went away (unplugged, emulator stopped): nothing more can be sent."""
        if self._health.ok:
            reason = f"serial port {self.config.port} lost: {exc}"
            self._health = BackendHealth(ok=False, message=reason)
            self.log.error("safe state: %s; torque cannot be turned off from here", reason)
        self._link.drop()

    def _poll_errors_soon(self) -> None:
        """A status packet carried the alert bit: read Hardware Error Status next cycle."""
        self._next_error_poll = 0.0

    def _read_state_unguarded(self) -> JointReading:
        if self._port is None:
            return self._last
        now = time.monotonic()
        if not self._health.ok:
            # safe state: keep reporting where the joints are, without retries and
            # SAFE_READ_PERIOD_S after the last try ended, so a dead bus (each try a timeout)
            # cannot stall the caller
            if now >= self._next_error_poll:
                self._link.recover_port()
                self._retry_torque_off()
                if self._link.sync_read_once(self._read_group):
                    self._decode_block()
                self._next_error_poll = time.monotonic() + SAFE_READ_PERIOD_S
            return self._last
        if now >= self._next_error_poll:
            self._next_error_poll = now + self.config.hardware_error_period_s
            self._poll_hardware_errors()
        self._read_block()
        return self._last

    # ---- start-up ----
    def _start_up(self) -> None:
        for servo in self._servos:
            self._check_model(servo)
        for servo in self._servos:
            self._ensure_status_replies(servo)
            errors = self._link.read(servo, "hardware_error_status")
            if errors:
                self.log.warning("%s: hardware error at start-up (%s); rebooting it",
                                 servo.label(), ", ".join(p.describe_hardware_error(errors)))
                self._reboot(servo)
            self._configure(servo)
        for servo in self._servos:
            self._enable_torque(servo)
        self._write_group = self._link.sync_write_group(ct.GOAL_POSITION, 4, self._servos)
        self._read_group = self._link.sync_read_group(ct.STATE_BLOCK_ADDRESS,
                                                      ct.STATE_BLOCK_SIZE, self._servos)
        self._error_group = self._link.sync_read_group(ct.HARDWARE_ERROR_STATUS, 1,
                                                       self._servos)
        if not self._read_block():
            raise HardwareError(f"{self.config.port}: first sync read of the servo states failed")
        self.log.info("dynamixel backend up on %s at %d bps: %s", self.config.port,
                      self.config.baud_rate, ", ".join(s.label() for s in self._servos))

    def _check_model(self, servo: cfg.JointServo) -> None:
        number = self._link.ping(servo)
        if number != servo.model.number:
            raise HardwareError(
                f"{servo.label()}: ID {servo.id} on {self.config.port} is a "
                f"{ct.model_name(number)} (model number {number}), the config expects "
                f"{servo.model.name} (model number {servo.model.number})")
        layout = (("present_position", ct.PRESENT_POSITION), ("present_velocity",
                  ct.PRESENT_VELOCITY), ("goal_position", ct.GOAL_POSITION),
                  ("hardware_error_status", ct.HARDWARE_ERROR_STATUS))
        for name, address in layout:
            if servo.model.item(name).address != address:
                raise HardwareError(f"{servo.label()}: {name} is not at address {address}")

    def _ensure_status_replies(self, servo: cfg.JointServo) -> None:
        """Status Return Level 2 (reply to everything). A servo at level 0 answers no READ and
        at level 1 no WRITE, so the fix is sent without waiting for a reply, then let settle."""
        level = self._link.read_once(servo, "status_return_level")
        if level == 2:
            return
        self.log.warning("%s: Status Return Level %s, setting 2", servo.label(),
                         level if level is not None else "unknown (no reply to READ)")
        try:
            self._link.send(servo.id, servo.model.item("status_return_level").address, 2)
        except HardwareError as exc:
            raise HardwareError(f"{servo.label()}: cannot send Status Return Level: "
                                f"{exc}") from exc
        self._link.drain(_SETTLE_S)  # a servo that was at level 2 after all answers the write

    def _configure(self, servo: cfg.JointServo) -> None:
        """EEPROM items (only where they differ, to spare the flash; torque off only then) and
        RAM profiles."""
        k = self._servos.index(servo)
        wanted = {
            "return_delay_time": 0,
            "drive_mode": 0,
            "operating_mode": ct.POSITION_MODE,
            "min_position_limit": int(self.limits.min_ticks[k]),
            "max_position_limit": int(self.limits.max_ticks[k]),
        }
        current = {name: self._link.read(servo, name) for name in wanted}
        changes = {name: value for name, value in wanted.items() if current[name] != value}
        if changes:
            self._link.write(servo, "torque_enable", 0)  # EEPROM accepts writes only with torque off
        for name, value in changes.items():
            self.log.info("%s: %s %d -> %d", servo.label(), name, current[name], value)
            self._link.write(servo, name, value)
        self._restore_ram(servo)

    def _restore_ram(self, servo: cfg.JointServo) -> None:
        """RAM settings lost on reboot: profiles, and Goal Position at the present position."""
        k = self._servos.index(servo)
        self._link.write(servo, "profile_acceleration", int(self.limits.profile_acceleration[k]))
        self._link.write(servo, "profile_velocity", int(self.limits.profile_velocity[k]))
        present = self._link.read(servo, "present_position")
        goal = int(np.clip(present, self.limits.min_ticks[k], self.limits.max_ticks[k]))
        self._link.write(servo, "goal_position", goal)

    def _enable_torque(self, servo: cfg.JointServo) -> None:
        for _ in range(self.config.retries + 1):
            self._link.write(servo, "torque_enable", 1)
            if self._link.read(servo, "torque_enable") == 1:
                return
            time.sleep(0.01)
        raise HardwareError(f"{servo.label()}: torque does not stay enabled "
                            f"(Hardware Error Status {self._link.read(servo, 'hardware_error_status')})")

    # ---- each cycle ----
    def _send_goal_ticks(self, ticks: np.ndarray) -> None:
        if not self._link.write_goals(self._write_group, self._servos, list(ticks)):
            self._fault("sync write of goal positions keeps failing")

    def _read_block(self) -> bool:
        if not self._link.sync_read(self._read_group, "state"):
            self._diagnose("sync read of present position/velocity/current")
            return False
        self._decode_block()
        return True

    def _decode_block(self) -> None:
        group = _opened(self._read_group)
        ids = [s.id for s in self._servos]
        pos = np.array([group.getData(i, ct.PRESENT_POSITION, 4) for i in ids], dtype=np.int64)
        vel = np.array([group.getData(i, ct.PRESENT_VELOCITY, 4) for i in ids], dtype=np.int64)
        load = np.array([group.getData(i, ct.PRESENT_LOAD, 2) for i in ids], dtype=np.int64)
        pos, vel, load = ct.to_signed(pos, 4), ct.to_signed(vel, 4), ct.to_signed(load, 2)
        self._last = JointReading(self.limits.to_rad(pos),
                                  vel * self.limits.direction * ct.VELOCITY_UNIT_RAD_S,
                                  time.time())
        self.load = np.array([v * (ct.CURRENT_UNIT_A if s.model.load_unit == "current_A"
                                   else 1e-3) for v, s in zip(load, self._servos, strict=True)])

    def _poll_hardware_errors(self) -> None:
        group = _opened(self._error_group)
        if not self._link.sync_read(group, "hardware_error"):
            self._diagnose("sync read of Hardware Error Status")
            return
        for servo in self._servos:
            bits = group.getData(servo.id, ct.HARDWARE_ERROR_STATUS, 1)
            if bits and self._health.ok:
                self._recover(servo, bits)

    # ---- faults ----
    def _recover(self, servo: cfg.JointServo, bits: int) -> None:
        names = ", ".join(p.describe_hardware_error(bits))
        self.log.error("%s: hardware error: %s", servo.label(), names)
        if not self._fault(f"{servo.label()}: {names}"):
            return
        self._hold_others(servo)
        try:
            self._reboot(servo)
            self._restore_ram(servo)
            self._enable_torque(servo)
        except HardwareError as exc:
            self._safe_state(f"{servo.label()}: recovery after {names} failed: {exc}")
            return
        self.stats["recoveries"] += 1
        self.log.warning("%s: rebooted and restored after %s", servo.label(), names)

    def _hold_others(self, faulty: cfg.JointServo) -> None:
        """Goals of the healthy servos at their last measured position while one recovers."""
        ticks = self.limits.to_ticks(self._last.position)
        held = [(s, t) for s, t in zip(self._servos, ticks, strict=True) if s is not faulty]
        for servo, tick in held:
            try:
                self._link.write(servo, "goal_position", int(tick))
            except HardwareError as exc:
                self.log.warning("could not hold %s: %s", servo.label(), exc)

    def _reboot(self, servo: cfg.JointServo) -> None:
        self._link.reboot(servo)
        deadline = time.monotonic() + self.config.reboot_timeout_s
        while time.monotonic() < deadline:
            time.sleep(0.01)
            if self._link.ping_once(servo.id) == COMM_OK:
                self._ensure_status_replies(servo)
                return
        raise HardwareError(f"{servo.label()}: no answer within {self.config.reboot_timeout_s} s "
                            "of a reboot")

    def _diagnose(self, what: str) -> None:
        """After a failed group read: name the servos that do not answer and those whose
        replies arrive corrupted, charge the budget."""
        silent, corrupt = [], []
        for servo in self._servos:
            result = self._link.ping_once(servo.id)
            if result == sdk.COMM_RX_CORRUPT:
                corrupt.append(servo.label())
            elif result != COMM_OK:
                silent.append(servo.label())
        found = [f"not answering: {', '.join(silent)}"] if silent else []
        found += [f"corrupted replies (bad CRC): {', '.join(corrupt)}"] if corrupt else []
        reason = (f"{what} failed; {'; '.join(found)}" if found
                  else f"{what} failed after {self.config.retries + 1} tries")
        self.log.error("%s", reason)
        self._fault(reason)

    def _fault(self, reason: str) -> bool:
        """Charge one fault; returns False when that exhausts the budget (safe state)."""
        now = time.monotonic()
        self._faults.append(now)
        while self._faults and now - self._faults[0] > self.config.error_window_s:
            self._faults.popleft()
        self.stats["faults"] += 1
        if len(self._faults) > self.config.error_budget:
            self._safe_state(f"error budget exhausted ({len(self._faults)} faults in "
                             f"{self.config.error_window_s:g} s); last: {reason}")
            return False
        return True

    def _safe_state(self, reason: str) -> None:
        if not self._health.ok:
            return
        self._health = BackendHealth(ok=False, message=reason)
        self.log.error("safe state, torque off: %s", reason)
        self._torque_off_all()

    def _torque_off_all(self) -> None:
        """Broadcast Torque Enable 0, then confirm servo by servo (logging, never raising)."""
        try:
            try:
                self._link.send(p.BROADCAST_ID, ct.TORQUE_ENABLE, 0)
            except HardwareError as exc:
                self.log.error("broadcast torque off failed: %s", exc)
            self._torque_unconfirmed = []
            for servo in self._servos:
                try:
                    self._link.write(servo, "torque_enable", 0)
                except HardwareError as exc:
                    self._torque_unconfirmed.append(servo)
                    self.log.error("torque off not confirmed (retried whenever it answers): %s",
                                   exc)
        except PORT_ERRORS as exc:
            self.log.error("torque off failed, the port is gone: %s", exc)

    def _retry_torque_off(self) -> None:
        """In the safe state: one try per servo that missed the torque off (no retries, so a
        servo still silent costs one timeout per period)."""
        for servo in list(self._torque_unconfirmed):
            address = servo.model.item("torque_enable").address
            if self._link.write_once(servo.id, address, 0):
                self._torque_unconfirmed.remove(servo)
                self.log.warning("%s answers again: torque off confirmed", servo.label())

    def _torque_off_at_exit(self) -> None:
        try:
            self.close()
        except Exception:  # at interpreter exit there is no one left to tell
            self.log.exception("torque off at exit failed")


def _check_latency_timer(path: str, log: logging.Logger) -> None:
    """Warn when an FTDI adapter (U2D2, USB2Dynamixel) still has the 16 ms latency timer."""
    name = os.path.basename(os.path.realpath(path))
    timer = Path(f"/sys/bus/usb-serial/devices/{name}/latency_timer")
    try:
        value = int(timer.read_text().strip())
    except (OSError, ValueError):
        return
    if value > 1:
        log.warning("%s: USB latency timer is %d ms, which caps the bus at a few cycles per "
                    "%d ms; set it to 1 ms: echo 1 | sudo tee %s", path, value, value, timer)


def _opened(group: sdk.GroupSyncRead | None) -> sdk.GroupSyncRead:
    """A sync-read group of the open bus (they are made when the backend opens)."""
    if group is None:
        raise HardwareError("the servo bus is not open")
    return group
