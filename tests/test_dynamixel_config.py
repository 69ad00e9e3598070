"""Dynamixel head configuration: validation messages, limits in ticks, conversions."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

from cambio.hardware.dynamixel import config as cfg
from cambio.hardware.dynamixel import control_table as ct
from cambio.hardware.dynamixel.backend import default_config_path
from cambio.kinematics import HeadDescription

with open(default_config_path()) as _fh:
    DEFAULT = yaml.safe_load(_fh)


def variant(**joint_changes) -> dict:
    data = copy.deepcopy(DEFAULT)
    for joint, changes in joint_changes.items():
        data["joints"][joint].update(changes)
    return data


def test_the_packaged_default_loads_with_ids_1_to_5():
    config = cfg.load(default_config_path())
    assert config.ids == [1, 2, 3, 4, 5] and config.baud_rate == 1_000_000
    assert [j.joint for j in config.joints] == ["neck_pan", "neck_tilt", "eye_tilt",
                                                "left_eye_pan", "right_eye_pan"]


@pytest.mark.parametrize("data, message", [
    ({**DEFAULT, "baud": 1}, "unknown key 'baud'"),
    ({**DEFAULT, "baud_rate": 4_500_000}, "refuses 4.5 Mbps"),
    ({**DEFAULT, "retries": -1}, "retries: must be >= 0, got -1"),
    ({**DEFAULT, "error_window_s": 0}, "error_window_s: must be > 0 s"),
    ({**DEFAULT, "reply_timeout_s": 0}, r"reply_timeout_s: must be in \[0.001, 10(.0)?\] s"),
    ({**DEFAULT, "reply_timeout_s": "slow"}, "reply_timeout_s: expected a finite number s"),
    ({k: v for k, v in DEFAULT.items() if k != "joints"}, "joints: must map"),
    (variant(eye_tilt={"id": 1}), "joints neck_pan and eye_tilt share ID 1"),
    (variant(eye_tilt={"id": 300}), r"joints.eye_tilt.id: must be in \[0, 252\]"),
    (variant(neck_pan={"model": "mx28"}), "joints.neck_pan.model: unknown DYNAMIXEL model 'mx28'"),
    (variant(neck_pan={"direction": 2}), "joints.neck_pan.direction: must be 1 or -1"),
    (variant(neck_pan={"zero_offset_deg": 180}), "zero_offset \\(ticks\\) or zero_offset_deg"),
    (variant(neck_pan={"zero_offset": 5000}), "zero offset 5000 ticks is outside"),
    (variant(neck_pan={"lower_deg": 10, "upper_deg": -10}), "need lower_deg < upper_deg"),
    (variant(neck_pan={"speed": 3}), "joints.neck_pan.speed: unknown key 'speed'"),
    (variant(neck_pan={"profile_velocity_deg_s": -5}), "joints.neck_pan.profile_velocity_deg_s: must be > 0"),
])
def test_bad_configs_are_refused_naming_the_key(data, message):
    with pytest.raises(cfg.ConfigError, match=message):
        cfg.from_dict(data, source="head.yaml")


def test_the_wait_for_a_reply_is_the_sdks_unless_set():
    assert cfg.from_dict(DEFAULT).reply_timeout_s is None
    assert cfg.from_dict({**DEFAULT, "reply_timeout_s": 0.25}).reply_timeout_s == 0.25


def test_a_missing_joint_is_named():
    data = copy.deepcopy(DEFAULT)
    del data["joints"]["eye_tilt"]
    with pytest.raises(cfg.ConfigError, match=r"joints \['eye_tilt'\] have no servo"):
        cfg.from_dict(data)


def test_unreadable_or_invalid_files_are_reported(tmp_path):
    with pytest.raises(cfg.ConfigError, match="missing.yaml: cannot read the Dynamixel config"):
        cfg.load(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("joints: [unclosed")
    with pytest.raises(cfg.ConfigError, match=r"not valid YAML: .* \(line 1, column 18\)$"):
        cfg.load(bad)
    bad.write_bytes(b"\xfe\n")
    with pytest.raises(cfg.ConfigError, match=r"bad.yaml: not UTF-8 text"):
        cfg.load(bad)


def test_limits_that_do_not_fit_the_servo_range_are_refused():
    config = cfg.from_dict(variant(neck_pan={"zero_offset": 100}), source="head.yaml")
    with pytest.raises(cfg.ConfigError, match=r"joint neck_pan \(ID 1.*outside the servo's"):
        cfg.resolve(config, HeadDescription())


def test_ticks_follow_zero_direction_and_stay_inside_the_position_limits():
    data = variant(neck_pan={"direction": -1, "zero_offset_deg": 170.0})
    del data["joints"]["neck_pan"]["zero_offset"]
    limits = cfg.resolve(cfg.from_dict(data), HeadDescription())
    zero = 170.0 / 360 * 4096
    assert limits.zero[0] == pytest.approx(zero)
    assert (limits.min_ticks[0], limits.max_ticks[0]) == (math.ceil(zero - 120 / 360 * 4096),
                                                         math.floor(zero + 120 / 360 * 4096))
    q = np.radians([10.0, 0, 0, 0, 0])
    assert limits.to_ticks(q)[0] == round(zero - 10 / 360 * 4096)
    np.testing.assert_allclose(limits.to_rad(limits.to_ticks(q)), q, atol=ct.RAD_PER_TICK)
    wild = np.radians([400.0, -400.0, 90.0, 90.0, -90.0])
    ticks = limits.to_ticks(wild)
    assert np.all(ticks >= limits.min_ticks) and np.all(ticks <= limits.max_ticks)


def test_head_limits_and_maxima_fill_what_the_config_leaves_out():
    data = copy.deepcopy(DEFAULT)
    data["joints"]["eye_tilt"] = {"id": 3}
    limits = cfg.resolve(cfg.from_dict(data), HeadDescription())
    assert limits.max_ticks[2] == math.floor(2048 + 10 / 360 * 4096)  # the head's ±10°
    assert limits.profile_velocity[2] == 200  # 700 deg/s capped at the Velocity Limit
    assert limits.profile_acceleration[2] == ct.acceleration_to_units(math.radians(40000))


def test_signed_conversions():
    assert ct.to_signed(0xFFFFFFFF, 4) == -1 and ct.to_signed(0x7FFF, 2) == 32767
    assert ct.to_signed(0x8000, 2) == -32768 and ct.to_unsigned(-2, 2) == 0xFFFE
    assert ct.velocity_to_units(2 * math.pi * 0.229 / 60 * 10) == 10


@pytest.mark.parametrize("size", [1, 2, 4])
def test_signed_conversions_of_arrays_match_twos_complement(size):
    bits = 8 * size
    raw = np.array([0, 1, (1 << (bits - 1)) - 1, 1 << (bits - 1), (1 << bits) - 1,
                    1 << bits, (1 << bits) + 5], dtype=np.int64)
    expected = [(v % (1 << bits)) - (1 << bits) * ((v % (1 << bits)) >= (1 << (bits - 1)))
                for v in raw.tolist()]
    assert ct.to_signed(raw, size).tolist() == expected
    assert [ct.to_signed(v, size) for v in raw.tolist()] == expected
    assert ct.to_unsigned(ct.to_signed(raw, size), size).tolist() == (raw % (1 << bits)).tolist()


def test_every_problem_is_reported_at_once_with_its_key_path():
    data = variant(neck_pan={"id": 300, "speed": 3}, eye_tilt={"direction": 0})
    data["retries"] = -1
    data["baud"] = 1
    with pytest.raises(cfg.ConfigError) as err:
        cfg.from_dict(data, source="head.yaml")
    assert [(p.file, p.key) for p in err.value.problems] == [
        ("head.yaml", "baud"), ("head.yaml", "retries"), ("head.yaml", "joints.neck_pan.speed"),
        ("head.yaml", "joints.neck_pan.id"), ("head.yaml", "joints.eye_tilt.direction")]
    assert str(err.value).splitlines()[3] == ("head.yaml: joints.neck_pan.id: must be in "
                                              "[0, 252], got 300")
