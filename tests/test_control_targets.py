"""Bad targets: the right phase and reason, a log line, and no motion."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from cambio.control import nearest_convergence_distance, validate_target
from tests.control_harness import HEAD, Rig

EYE_X, _, EYE_Z = HEAD.tilt_axis_offset

BAD = [
    ([float("nan"), 0.0, 0.1], "invalid", "non-finite"),
    ([1.0, float("inf"), 0.1], "invalid", "non-finite"),
    ([1.0, 0.0], "invalid", "3 coordinates"),
    ("ahead", "invalid", "not a list of 3 numbers"),
    ([EYE_X, 0.3, EYE_Z], "invalid", "at or behind the eyes' plane"),
    ([-1.0, 0.0, EYE_Z], "invalid", "at or behind the eyes' plane"),
    ([EYE_X + 0.05, 0.0, EYE_Z], "unreachable", "nearer than the eyes can converge"),
    ([0.3, 0.0, 2.5], "unreachable", "beyond reach"),
    ([0.1, -1.0, -2.5], "unreachable", "beyond reach"),
]


@pytest.mark.parametrize(("point", "phase", "reason"), BAD)
def test_bad_target_is_refused_with_its_reason_and_nothing_moves(point, phase, reason,
                                                                  caplog) -> None:
    rig = Rig(initial=[0.1, -0.05, 0.02, -0.03, 0.04])
    start = rig.ticks[-1].position.copy()
    with caplog.at_level(logging.WARNING, logger="cambio.control"):
        rejected = rig.look(point, request_id=7)
    assert rejected is not None and rejected.phase == phase and reason in rejected.reason
    assert any(reason in r.getMessage() and "request 7" in r.getMessage()
               for r in caplog.records)
    for tick in rig.run(0.3):
        assert tick.status.phase == phase and reason in tick.status.reason
        assert tick.status.request_id == 7
        assert np.array_equal(tick.position, start) and np.array_equal(tick.goals, start)


def test_nearest_convergence_distance_separates_too_near_from_reachable() -> None:
    d = nearest_convergence_distance(HEAD)
    assert d == pytest.approx(0.0325 / math.tan(math.radians(15)))
    near = validate_target(HEAD, [EYE_X + 0.9 * d, 0.0, EYE_Z])
    assert getattr(near, "phase", None) == "unreachable"
    assert isinstance(validate_target(HEAD, [EYE_X + 1.05 * d, 0.0, EYE_Z]), np.ndarray)


def test_a_bad_target_during_a_movement_stops_it_where_it_is() -> None:
    rig = Rig()
    rig.look([1.0, 0.6, 0.1])
    rig.run(0.15)  # the neck is turning
    assert rig.look([float("nan"), 0, 0]).phase == "invalid"
    ticks = rig.run(0.5)
    held = ticks[-1].goals
    assert np.array_equal(ticks[0].goals, held)  # no new goal after the refusal
    assert np.allclose(ticks[-1].position, held, atol=1e-6)  # the motors came to rest there
    assert 0 < held[0] < math.radians(30)


def test_after_a_refusal_a_good_target_is_fixated() -> None:
    rig = Rig()
    rig.look([-1.0, 0, 0])
    _, settle = rig.fixate([1.0, 0.1, 0.2], request_id=2)
    assert settle is not None
    assert rig.ticks[-1].status.phase == "fixated" and rig.ticks[-1].status.request_id == 2
    assert rig.ticks[-1].status.reason == ""
