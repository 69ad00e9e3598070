"""A retrying link to the servos on one Protocol 2.0 bus, through the unmodified dynamixel-sdk.

:class:`Link` owns the SDK's port and packet handler and does transactions: reads and writes
of named control-table items (signed where the item is), PING, REBOOT, group sync reads and
writes. Each is retried up to ``retries`` extra times after a timeout, a corrupted reply or a
CRC error reported by the servo; other servo errors are not retried. What still fails raises
:class:`~cambio.control.backend.HardwareError` naming the joint, the port, what happened (the SDK's
result, or the servo's error decoded) and a hint for a corrupted or missing reply. Before every
transaction the SDK's ``is_using`` flag, left set forever by a transaction interrupted by a
signal or an exception, is reset. What to do about a failure (fault budget, safe state) is the
backend's policy, not the link's.
"""

from __future__ import annotations

import contextlib
import logging
import termios
import time
from collections import Counter
from collections.abc import Callable, Sequence

import dynamixel_sdk as sdk
import serial

from cambio.control.backend import HardwareError

from . import config as cfg
from . import control_table as ct
from . import protocol as p

COMM_OK = sdk.COMM_SUCCESS
PORT_ERRORS = (OSError, termios.error, serial.SerialException)  # the adapter itself is gone
_CORRUPT_HINT = (" (corrupted status packet, bad CRC: check the wiring, the bus termination and "
                 "cable length, and for electrical noise)")
_RETRYABLE_STATUS = {p.StatusError.CRC}
_DRAIN_S = 0.002  # after a failed transaction: let late bytes arrive, then drop them


class CheckedPacketHandler(sdk.Protocol2PacketHandler):
    """dynamixel-sdk's Protocol 2.0 handler, except that a (sync) read skips a status packet
    whose data length is not the one asked for. The SDK takes any status packet from the right
    ID, so a late reply to an earlier read (the replies of a retried sync read, coming in after
    the next instruction) would be taken for this read's: Present Current bytes read as
    Hardware Error Status, a spurious alert, a healthy servo rebooted."""

    def readRx(self, port, dxl_id, length):  # noqa: N802 (the SDK's name)
        while True:
            rx, result = self.rxPacket(port, False)
            if result != COMM_OK:
                return [], result, 0
            data_length = rx[5] + (rx[6] << 8) - 4  # LEN counts instruction, error and CRC
            if rx[4] == dxl_id and data_length == length:
                return list(rx[9:9 + length]), result, rx[8]


class PatientPortHandler(sdk.PortHandler):
    """dynamixel-sdk's port, waiting at least ``reply_timeout_s`` for a status packet (None:
    the SDK's own wait, twice its 16 ms latency timer plus 2 ms and the packet's time on the
    wire). A longer wait serves an adapter whose latency timer cannot be lowered, and a bus
    whose other end is a program the OS schedules (the emulator, a network bridge)."""

    def __init__(self, path: str, reply_timeout_s: float | None):
        super().__init__(path)
        self.reply_timeout_ms = None if reply_timeout_s is None else 1000.0 * reply_timeout_s

    def setPacketTimeout(self, packet_length):  # noqa: N802 (the SDK's name)
        super().setPacketTimeout(packet_length)
        if self.reply_timeout_ms is not None:
            self.packet_timeout = max(self.packet_timeout, self.reply_timeout_ms)


class Link:
    """The bus at ``path``, ``baud`` bit/s, waiting ``reply_timeout_s`` for each reply (None:
    the SDK's wait). Counts retries and port recoveries in ``stats``; calls ``on_alert`` when a
    status packet carries the alert bit (a hardware error)."""

    def __init__(self, path: str, baud: int, retries: int, stats: Counter[str],
                 log: logging.Logger, on_alert: Callable[[], None],
                 reply_timeout_s: float | None = None):
        self.path, self.baud, self.retries = path, baud, retries
        self.reply_timeout_s = reply_timeout_s
        self.stats, self.log = stats, log
        self._on_alert = on_alert
        self.ph = CheckedPacketHandler()
        self.port: sdk.PortHandler | None = None

    # ---- the port ----
    def open(self) -> None:
        """Open the port at the baud rate; HardwareError says why not."""
        port = PatientPortHandler(self.path, self.reply_timeout_s)
        try:
            opened = port.openPort()
        except (serial.SerialException, OSError) as exc:
            raise HardwareError(f"cannot open Dynamixel port {self.path}: {exc}") from exc
        if not opened:
            raise HardwareError(f"cannot open Dynamixel port {self.path}")
        self.port = port
        if not port.setBaudRate(self.baud):
            self.close()
            raise HardwareError(f"{self.path}: dynamixel-sdk cannot set {self.baud} bps")

    def close(self) -> None:
        if self.port is not None:
            port, self.port = self.port, None
            if port.is_open:
                port.closePort()

    def drop(self) -> None:
        """Forget a port that went away (unplugged, emulator stopped), closing what is left."""
        port, self.port = self.port, None
        if port is not None:
            with contextlib.suppress(*PORT_ERRORS):
                port.closePort()

    def recover_port(self) -> None:
        """A transaction interrupted (signal, exception) leaves ``is_using`` set forever."""
        if self.port is not None and self.port.is_using:
            self.log.warning("port %s was left busy by an interrupted transaction; resetting",
                             self.path)
            self.port.is_using = False
            self.port.clearPort()
            self.stats["port_recoveries"] += 1

    def drain(self, seconds: float = _DRAIN_S) -> None:
        """Let late bytes arrive for ``seconds``, then drop them."""
        time.sleep(seconds)
        if self.port is not None:
            self.port.clearPort()

    def result_text(self, result: int) -> str:
        return self.ph.getTxRxResult(result)

    # ---- one servo, with retries ----
    def read(self, servo: cfg.JointServo, name: str) -> int:
        """The item's value (signed where the item is)."""
        item = servo.model.item(name)
        fn = {1: self.ph.read1ByteTxRx, 2: self.ph.read2ByteTxRx,
              4: self.ph.read4ByteTxRx}[item.size]
        raw = self._call(servo, f"read {name}", lambda: fn(self.port, servo.id, item.address))
        return ct.to_signed(raw, item.size) if item.signed else raw

    def write(self, servo: cfg.JointServo, name: str, value: int) -> None:
        item = servo.model.item(name)
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx,
              4: self.ph.write4ByteTxRx}[item.size]
        raw = ct.to_unsigned(value, item.size)
        self._call(servo, f"write {name}={value}",
                   lambda: (None, *fn(self.port, servo.id, item.address, raw)))

    def ping(self, servo: cfg.JointServo) -> int:
        """The servo's model number; a missing reply is named with what to check."""
        return self._call(servo, "ping", lambda: self.ph.ping(self.port, servo.id),
                          missing_hint=True)

    def reboot(self, servo: cfg.JointServo) -> None:
        """Send REBOOT (the servo is then unavailable for a moment)."""
        self._call(servo, "reboot", lambda: (None, *self.ph.reboot(self.port, servo.id)))

    def _call(self, servo: cfg.JointServo, what: str, op: Callable[[], tuple],
              missing_hint: bool = False) -> int:
        """Run ``op`` -> (value, result, error) with retries; HardwareError names the joint."""
        message = ""
        for _ in range(self.retries + 1):
            self.recover_port()
            value, result, error = op()
            if result == COMM_OK and error & p.ALERT:
                self._on_alert()
            if result == COMM_OK and not error & 0x7F:
                return value
            if result == COMM_OK:
                message = f"servo reports {p.describe_status_error(error)}"
                if error & 0x7F not in _RETRYABLE_STATUS:
                    break
            else:
                message = self.result_text(result)
            self.stats["retries"] += 1
            self.drain()
        hint = ""
        if result == sdk.COMM_RX_CORRUPT or (result == COMM_OK
                                              and error & 0x7F == p.StatusError.CRC):
            hint = _CORRUPT_HINT
        elif missing_hint and result == sdk.COMM_RX_TIMEOUT:
            hint = (f" (no status packet: check the ID, that the bus runs at "
                    f"{self.baud} bps, power and wiring)")
        raise HardwareError(f"{servo.label()}: {what} failed on {self.path}: {message}{hint}")

    # ---- one try ----
    def ping_once(self, dxl_id: int) -> int:
        """One PING; the SDK's result (COMM_OK, COMM_RX_TIMEOUT, COMM_RX_CORRUPT...)."""
        self.recover_port()
        _, result, _ = self.ph.ping(self.port, dxl_id)
        return result

    def read_once(self, servo: cfg.JointServo, name: str) -> int | None:
        """One READ of a 1-byte item: its value, or None when no status packet came."""
        self.recover_port()
        item = servo.model.item(name)
        value, result, _ = self.ph.read1ByteTxRx(self.port, servo.id, item.address)
        return value if result == COMM_OK else None

    def write_once(self, dxl_id: int, address: int, value: int) -> bool:
        """One 1-byte WRITE; True when the servo confirmed it, else the line is drained."""
        result, error = self.ph.write1ByteTxRx(self.port, dxl_id, address, value)
        if result == COMM_OK and not error & 0x7F:
            return True
        self.drain()
        return False

    def send(self, dxl_id: int, address: int, value: int) -> None:
        """A 1-byte WRITE without waiting for a reply (e.g. broadcast); HardwareError with the
        SDK's result when it could not be sent."""
        self.recover_port()
        result = self.ph.write1ByteTxOnly(self.port, dxl_id, address, value)
        if result != COMM_OK:
            raise HardwareError(self.result_text(result))

    # ---- groups ----
    def sync_write_group(self, address: int, size: int,
                         servos: Sequence[cfg.JointServo]) -> sdk.GroupSyncWrite:
        group = sdk.GroupSyncWrite(self.port, self.ph, address, size)
        for servo in servos:
            _check(group.addParam(servo.id, [0] * size), servo, "sync write")
        return group

    def sync_read_group(self, address: int, size: int,
                        servos: Sequence[cfg.JointServo]) -> sdk.GroupSyncRead:
        group = sdk.GroupSyncRead(self.port, self.ph, address, size)
        for servo in servos:
            _check(group.addParam(servo.id), servo, "sync read")
        return group

    def write_goals(self, group: sdk.GroupSyncWrite, servos: Sequence[cfg.JointServo],
                    ticks: list[int]) -> bool:
        """Sync write of Goal Position (ticks per servo), retried; False when it kept failing."""
        for servo, tick in zip(servos, ticks, strict=True):
            _check(group.changeParam(servo.id, list(int(tick).to_bytes(4, "little"))),
                   servo, "sync write")
        for attempt in range(self.retries + 1):
            self.recover_port()
            result = group.txPacket()
            if result == COMM_OK:
                return True
            self.stats["goal_retries"] += 1
            self.log.warning("sync write of goals failed (try %d): %s", attempt + 1,
                             self.result_text(result))
        return False

    def sync_read(self, group: sdk.GroupSyncRead, what: str) -> bool:
        """Sync read, retried (counted as ``{what}_retries``); False when it kept failing."""
        for attempt in range(self.retries + 1):
            self.recover_port()
            result = group.txRxPacket()
            if result == COMM_OK:
                return True
            self.stats[f"{what}_retries"] += 1
            self.log.warning("sync read of %s failed (try %d): %s", what, attempt + 1,
                             self.result_text(result))
            self.drain()
        return False

    def sync_read_once(self, group: sdk.GroupSyncRead) -> bool:
        """One sync read, no retry (the safe state's, so a dead bus cannot stall the caller)."""
        return group.txRxPacket() == COMM_OK


def _check(ok: bool, servo: cfg.JointServo, group: str) -> None:
    if not ok:  # the SDK refuses a duplicate ID or oversized data
        raise HardwareError(f"{servo.label()}: dynamixel-sdk refused it in the {group} group")
