"""Per-head configuration of the Dynamixel backend, loaded from YAML and validated.

Example (angles in degrees only in keys ending in ``_deg``; everything else SI or servo ticks)::

    port: /dev/ttyUSB0
    baud_rate: 1000000
    retries: 2                    # extra tries per bus transaction
    reply_timeout_s: 0.1          # optional: the longest wait for a reply (default: the SDK's)
    error_budget: 5               # faults tolerated within error_window_s, then the safe state
    error_window_s: 10.0
    hardware_error_period_s: 0.1  # how often Hardware Error Status is polled
    reboot_timeout_s: 2.0
    joints:
      neck_pan: {id: 1, model: xm430-w350, direction: 1, zero_offset: 2048,
                 lower_deg: -120, upper_deg: 120,
                 profile_velocity_deg_s: 240, profile_acceleration_deg_s2: 1500}
      ...

Per joint: ``id`` (0..252), ``model`` (``xm430-w350``/``xm430``, ``xl430-w250``/``xl430``),
``direction`` (+1 or -1: sign from joint angle to servo ticks), the tick at joint angle 0 as
``zero_offset`` (ticks) or ``zero_offset_deg`` (servo angle, 0..360), optional limits
``lower_deg``/``upper_deg`` (default: the head description's) and optional
``profile_velocity_deg_s``/``profile_acceleration_deg_s2`` (default: the head's maxima).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cambio.configuration import Checker, ConfigurationError
from cambio.kinematics import JOINT_NAMES, HeadDescription
from cambio.yamlfile import read_yaml

from . import control_table as ct

SDK_BAUD_RATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)

_TOP_KEYS = {"port", "baud_rate", "retries", "reply_timeout_s", "error_budget", "error_window_s",
             "hardware_error_period_s", "reboot_timeout_s", "joints"}
_JOINT_KEYS = {"id", "model", "direction", "zero_offset", "zero_offset_deg", "lower_deg",
               "upper_deg", "profile_velocity_deg_s", "profile_acceleration_deg_s2"}


class ConfigError(ConfigurationError):
    """A Dynamixel head configuration that cannot be used (names the file and key)."""


@dataclasses.dataclass(frozen=True)
class JointServo:
    """One joint's servo. Angles in rad, speeds in rad/s, accelerations in rad/s², ticks raw.

    ``lower``/``upper`` and the profiles are None when the head description supplies them.
    """

    joint: str
    id: int
    model: ct.Model
    direction: int
    zero_ticks: float
    lower: float | None = None
    upper: float | None = None
    profile_velocity: float | None = None
    profile_acceleration: float | None = None

    def label(self) -> str:
        return f"joint {self.joint} (ID {self.id}, {self.model.name})"


@dataclasses.dataclass(frozen=True)
class DynamixelConfig:
    port: str
    baud_rate: int = 1_000_000
    retries: int = 2
    reply_timeout_s: float | None = None  # None: dynamixel-sdk's own (about 34 ms)
    error_budget: int = 5
    error_window_s: float = 10.0
    hardware_error_period_s: float = 0.1
    reboot_timeout_s: float = 2.0
    joints: tuple[JointServo, ...] = ()
    source: str = "dynamixel config"

    @property
    def ids(self) -> list[int]:
        return [j.id for j in self.joints]

    def with_port(self, port: str | None) -> DynamixelConfig:
        return self if not port else dataclasses.replace(self, port=port)


@dataclasses.dataclass(frozen=True)
class ServoLimits:
    """Resolved per-joint numbers, in JOINT_NAMES order (arrays of length 5)."""

    zero: np.ndarray        # tick at joint angle 0
    direction: np.ndarray   # ±1
    min_ticks: np.ndarray   # Min Position Limit written to each servo
    max_ticks: np.ndarray   # Max Position Limit
    profile_velocity: np.ndarray      # Profile Velocity register values
    profile_acceleration: np.ndarray  # Profile Acceleration register values

    def to_ticks(self, q: np.ndarray) -> np.ndarray:
        """Joint angles (rad) -> integer goal ticks, clipped to the servo position limits."""
        raw = np.rint(self.zero + self.direction * np.asarray(q, float) / ct.RAD_PER_TICK)
        return np.clip(raw, self.min_ticks, self.max_ticks).astype(np.int64)

    def to_rad(self, ticks: np.ndarray) -> np.ndarray:
        return (np.asarray(ticks, float) - self.zero) * self.direction * ct.RAD_PER_TICK


def resolve(config: DynamixelConfig, head: HeadDescription) -> ServoLimits:
    """Servo limits and profiles for ``head``: the config's limits, else the head's.

    Raises ConfigError when a joint's range does not fit the servo's 0..4095 ticks.
    """
    zero, direction, lo, hi, vel, acc = [], [], [], [], [], []
    for servo in config.joints:
        limits = head.limits[servo.joint]
        lower = limits.lower if servo.lower is None else servo.lower
        upper = limits.upper if servo.upper is None else servo.upper
        ends = sorted(servo.zero_ticks + servo.direction * a / ct.RAD_PER_TICK
                      for a in (lower, upper))
        t_lo, t_hi = math.ceil(ends[0] - 1e-9), math.floor(ends[1] + 1e-9)
        if t_lo < 0 or t_hi > ct.TICKS_PER_REV - 1 or t_lo >= t_hi:
            raise ConfigError(
                f"{config.source}: {servo.label()}: limits [{math.degrees(lower):.1f}°, "
                f"{math.degrees(upper):.1f}°] around zero_offset {servo.zero_ticks:g} map to "
                f"ticks [{t_lo}, {t_hi}], outside the servo's 0..{ct.TICKS_PER_REV - 1}")
        zero.append(servo.zero_ticks)
        direction.append(servo.direction)
        lo.append(t_lo)
        hi.append(t_hi)
        v = limits.max_velocity if servo.profile_velocity is None else servo.profile_velocity
        a = (limits.max_acceleration if servo.profile_acceleration is None
             else servo.profile_acceleration)
        vel.append(min(ct.velocity_to_units(v), servo.model.item("velocity_limit").default))
        acc.append(min(ct.acceleration_to_units(a), 32767))
    arr = np.array
    return ServoLimits(arr(zero, float), arr(direction, float), arr(lo), arr(hi),
                       arr(vel), arr(acc))


def reachable_head(config: DynamixelConfig, head: HeadDescription,
                   log: logging.Logger) -> HeadDescription:
    """``head`` with each joint's maximum velocity cut to what its servo can reach (the
    model's Velocity Limit), with a warning per joint so cut: a head faster than its servos
    (a human head's 900°/s eyes on 275°/s servos) is slowed, and the controller plans for the
    speeds the servos really have."""
    limits = dict(head.limits)
    for servo in config.joints:
        wanted = head.limits[servo.joint]
        reachable = servo.model.item("velocity_limit").default * ct.VELOCITY_UNIT_RAD_S
        if wanted.max_velocity > reachable + 1e-9:
            log.warning("%s: %s: the head asks for %.0f°/s, beyond what the servo can reach "
                        "(%.0f°/s, its Velocity Limit): the joint's moves are slowed to "
                        "%.0f°/s", config.source, servo.label(),
                        math.degrees(wanted.max_velocity), math.degrees(reachable),
                        math.degrees(reachable))
            limits[servo.joint] = dataclasses.replace(wanted, max_velocity=reachable)
    return dataclasses.replace(head, limits=limits)


def load(path: str | Path) -> DynamixelConfig:
    data = read_yaml(path, ConfigError, "the Dynamixel config")
    return from_dict(data if data is not None else {}, source=str(path))


def from_dict(data: Any, source: str = "dynamixel config") -> DynamixelConfig:
    """Validate a mapping (a YAML file's content); raises ConfigError listing every problem,
    each with its key path."""
    check = Checker(source)
    if not isinstance(data, Mapping):
        check.report("", "expected a mapping at the top level")
        check.raise_problems(ConfigError)
    check.unknown_keys("", data, sorted(_TOP_KEYS))
    port = check.text("port", data.get("port", ""))
    baud = check.integer("baud_rate", data.get("baud_rate", 1_000_000))
    if baud is not None and baud not in SDK_BAUD_RATES:
        check.report("baud_rate", f"{baud} is not one dynamixel-sdk can set (supported: "
                     f"{list(SDK_BAUD_RATES)}; the SDK refuses 4.5 Mbps)")
    retries = check.integer("retries", data.get("retries", 2), lo=0)
    reply_timeout = (None if data.get("reply_timeout_s") is None else
                     check.number("reply_timeout_s", data["reply_timeout_s"], lo=0.001, hi=10.0,
                                  unit="s"))
    error_budget = check.integer("error_budget", data.get("error_budget", 5), lo=0)
    window, poll, reboot = (check.number(key, data.get(key, default), positive=True, unit="s")
                            for key, default in (("error_window_s", 10.0),
                                                 ("hardware_error_period_s", 0.1),
                                                 ("reboot_timeout_s", 2.0)))
    joints = _joints(check, data.get("joints"))
    check.raise_problems(ConfigError)
    assert port is not None and baud is not None and retries is not None
    assert error_budget is not None and window and poll and reboot  # else raised above
    return DynamixelConfig(port=port, baud_rate=baud, retries=retries,
                           reply_timeout_s=reply_timeout,
                           error_budget=error_budget, error_window_s=window,
                           hardware_error_period_s=poll, reboot_timeout_s=reboot,
                           joints=joints, source=source)


def _joints(check: Checker, data: Any) -> tuple[JointServo, ...]:
    if not isinstance(data, Mapping):
        check.report("joints", f"must map each of {list(JOINT_NAMES)} to its servo, got "
                     f"{data!r}")
        return ()
    check.unknown_keys("joints", data, JOINT_NAMES, what="joint")
    missing = [n for n in JOINT_NAMES if n not in data]
    if missing:
        check.report("joints", f"joints {missing} have no servo (all five are needed)")
    servos = [_joint(check, name, data[name]) for name in JOINT_NAMES if name in data]
    seen: dict[int, str] = {}
    for s in servos:
        if s is None:
            continue
        if s.id in seen:
            check.report(f"joints.{s.joint}.id", f"joints {seen[s.id]} and {s.joint} share "
                         f"ID {s.id}")
        seen[s.id] = s.joint
    return tuple(s for s in servos if s is not None)


def _joint(check: Checker, name: str, spec: Any) -> JointServo | None:
    where = f"joints.{name}"
    if not isinstance(spec, Mapping):
        check.report(where, f"expected a mapping with at least 'id', got {spec!r}")
        return None
    before = len(check.problems)
    check.unknown_keys(where, spec, sorted(_JOINT_KEYS))
    dxl_id = None
    if "id" not in spec:
        check.report(where, "missing 'id'")
    else:
        dxl_id = check.integer(f"{where}.id", spec["id"], lo=0, hi=252)
    model = None
    try:
        model = ct.model(str(spec.get("model", "xm430-w350")))
    except ValueError as exc:
        check.report(f"{where}.model", str(exc))
    direction = check.integer(f"{where}.direction", spec.get("direction", 1))
    if direction is not None and direction not in (1, -1):
        check.report(f"{where}.direction", f"must be 1 or -1, got {direction}")
    zero = _zero_ticks(check, where, spec)
    lower, upper = (_opt_rad(check, spec, k, where) for k in ("lower_deg", "upper_deg"))
    if lower is not None and upper is not None and not lower < upper:
        check.report(where, "need lower_deg < upper_deg")
    velocity = _opt_rad(check, spec, "profile_velocity_deg_s", where, positive=True)
    acceleration = _opt_rad(check, spec, "profile_acceleration_deg_s2", where, positive=True)
    if len(check.problems) > before or dxl_id is None or model is None or direction is None \
            or zero is None:
        return None
    return JointServo(name, dxl_id, model, direction, zero, lower, upper, velocity,
                      acceleration)


def _zero_ticks(check: Checker, where: str, spec: Mapping) -> float | None:
    """The tick at joint angle 0, from ``zero_offset`` (ticks) or ``zero_offset_deg``."""
    if "zero_offset" in spec and "zero_offset_deg" in spec:
        check.report(where, "give zero_offset (ticks) or zero_offset_deg, not both")
        return None
    if "zero_offset_deg" in spec:
        deg = check.number(f"{where}.zero_offset_deg", spec["zero_offset_deg"])
        zero = None if deg is None else deg / 360.0 * ct.TICKS_PER_REV
    else:
        ticks = check.integer(f"{where}.zero_offset", spec.get("zero_offset", ct.CENTER_TICK))
        zero = None if ticks is None else float(ticks)
    if zero is not None and not 0 <= zero <= ct.TICKS_PER_REV - 1:
        check.report(where, f"zero offset {zero:g} ticks is outside 0..4095")
        return None
    return zero


def _opt_rad(check: Checker, data: Mapping, key: str, where: str,
             positive: bool = False) -> float | None:
    if key not in data:
        return None
    value = check.number(f"{where}.{key}", data[key], positive=positive)
    return None if value is None else math.radians(value)
