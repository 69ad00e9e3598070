"""Odometry where it enters a node (cambio.kinematics.body.BodyTracker): bad messages are
refused with the reason and change nothing; the pose is extrapolated at constant velocity,
never past the staleness bound; no odometry = the body at the origin."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from cambio import messages as m
from cambio.kinematics import body_pose
from cambio.kinematics.body import (
    AT_ORIGIN,
    MAX_EXTRAPOLATION_S,
    MAX_PLAUSIBLE_SPEED_M_S,
    BodyTracker,
)

NOW = 1.7e9


def odom(stamp: float = NOW, frame: str = "world", **fields) -> m.BodyOdometry:
    return m.BodyOdometry(header=m.Header(stamp=stamp, frame_id=frame), **fields)


def test_no_odometry_is_the_body_at_the_origin() -> None:
    tracker = BodyTracker()
    assert tracker.at(NOW) == AT_ORIGIN
    np.testing.assert_array_equal(tracker.at(NOW).base, np.eye(4))


@pytest.mark.parametrize(("msg", "reason"), [
    (odom(frame="base"), "must be in the 'world' frame"),
    (odom(stamp=0.0), "expected a positive time"),
    (odom(stamp=math.nan), "expected a positive time"),
    (odom(stamp=NOW + 5.0), "5.000 s ahead of this node's clock"),
    (odom(vx=MAX_PLAUSIBLE_SPEED_M_S, vy=1.0), "m/s beyond"),
    (odom(yaw_rate=-20.0), "yaw_rate -20 rad/s beyond"),
])
def test_a_bad_message_is_refused_with_the_reason_and_changes_nothing(msg, reason) -> None:
    tracker = BodyTracker()
    assert tracker.update(odom(x=1.0), NOW) is None
    problem = tracker.update(msg, NOW)
    assert problem is not None and reason in problem
    assert tracker.at(NOW).x == 1.0


def test_an_older_message_than_the_one_taken_is_refused_and_logged_once(caplog) -> None:
    tracker = BodyTracker()
    log = logging.getLogger("test.body")
    assert tracker.take(odom(x=2.0), NOW, log)
    with caplog.at_level(logging.WARNING, logger="test.body"):
        assert not tracker.take(odom(stamp=NOW - 0.5, x=9.0), NOW, log)
        assert not tracker.take(odom(stamp=NOW - 0.4, x=9.0), NOW + 0.1, log)
    assert tracker.refused == 2 and tracker.at(NOW).x == 2.0
    assert len(caplog.records) == 1 and "0.500 s older" in caplog.records[0].getMessage()


@pytest.mark.parametrize("yaw", [0.0, 2.5, -3.1])
def test_the_pose_is_extrapolated_at_its_velocity_up_to_the_bound_then_held(yaw) -> None:
    tracker = BodyTracker()
    tracker.update(odom(x=-3.0, y=4.0, yaw=yaw, vx=1.2, vy=-0.5, yaw_rate=0.8), NOW)
    for dt in (0.0, 0.05, MAX_EXTRAPOLATION_S - 1e-3):
        b = tracker.at(NOW + dt)
        assert (b.x, b.y) == pytest.approx((-3.0 + 1.2 * dt, 4.0 - 0.5 * dt), abs=1e-6)
        assert math.remainder(b.yaw - (yaw + 0.8 * dt), math.tau) == pytest.approx(0.0, abs=1e-6)
        assert (b.vx, b.vy, b.yaw_rate) == (1.2, -0.5, 0.8)
        assert not tracker.stale(NOW + dt)
    stale = tracker.at(NOW + 10.0)  # stale: where the bound took it, still
    assert tracker.stale(NOW + 10.0)
    assert (stale.x, stale.y) == pytest.approx((-3.0 + 1.2 * MAX_EXTRAPOLATION_S,
                                                 4.0 - 0.5 * MAX_EXTRAPOLATION_S))
    assert (stale.vx, stale.vy, stale.yaw_rate) == (0.0, 0.0, 0.0)
    assert tracker.at(NOW - 1.0).x == -3.0  # a time before the stamp: the latest pose
    np.testing.assert_allclose(tracker.at(NOW).base, body_pose(-3.0, 4.0, yaw), atol=1e-15)


def test_the_extrapolation_bound_is_checked() -> None:
    with pytest.raises(ValueError, match="max_extrapolation_s"):
        BodyTracker(-1.0)
    assert BodyTracker(0.0).at(NOW) == AT_ORIGIN


def test_a_listener_takes_each_message_at_its_clock() -> None:
    tracker = BodyTracker()
    on_odometry = tracker.listener(lambda: NOW, logging.getLogger("test.body"))
    on_odometry(odom(x=1.5))
    on_odometry(odom(stamp=NOW + 30.0, x=9.0))  # ahead of the listener's clock: refused
    assert tracker.at(NOW).x == 1.5 and tracker.refused == 1
