"""The typed scenario results and the JSON they write (DESIGN §10), without starting a graph."""

from __future__ import annotations

import dataclasses
import json

import pytest

from cambio.scenario import RunResult, TargetResult

JOINTS = {"neck_pan": 0.1, "neck_tilt": -0.05, "eye_tilt": 0.02, "left_eye_pan": -0.03,
          "right_eye_pan": 0.04}
FIELDS = ["target", "request_id", "status", "reason", "target_world", "joints", "eye_error_deg",
          "center_offset_px", "settle_time_s", "moved", "body"]


def _fixated(**changes) -> TargetResult:
    base = TargetResult(
        target={"world": [1.0, 0.2, 0.1]}, request_id=17, status="fixated", reason="",
        target_world=[1.0, 0.2, 0.1], joints=JOINTS,
        eye_error_deg={"left": 0.01, "right": 0.02},
        center_offset_px={"left": 0.5, "right": None}, settle_time_s=0.4321,
        moved=["neck_pan", "left_eye_pan"], body=[0.5, -1.0, 1.25])
    return dataclasses.replace(base, **changes)


def test_a_result_writes_every_field_under_its_name_in_order() -> None:
    out = _fixated().to_json()
    assert list(out) == FIELDS
    assert out == {"target": {"world": [1.0, 0.2, 0.1]}, "request_id": 17,
                   "status": "fixated", "reason": "", "target_world": [1.0, 0.2, 0.1],
                   "joints": JOINTS, "eye_error_deg": {"left": 0.01, "right": 0.02},
                   "center_offset_px": {"left": 0.5, "right": None}, "settle_time_s": 0.4321,
                   "moved": ["neck_pan", "left_eye_pan"], "body": [0.5, -1.0, 1.25]}


def test_a_result_without_a_point_writes_nulls() -> None:
    r = TargetResult(target={"object": "cup"}, request_id=18, status="timeout",
                     reason="no final /gaze/state within 5 s", target_world=None, joints=JOINTS)
    text = json.dumps(r.to_json())
    assert json.loads(text) == {
        "target": {"object": "cup"}, "request_id": 18, "status": "timeout",
        "reason": "no final /gaze/state within 5 s", "target_world": None, "joints": JOINTS,
        "eye_error_deg": None, "center_offset_px": None, "settle_time_s": None, "moved": [],
        "body": None}
    assert '"target_world": null' in text and '"moved": []' in text


@pytest.mark.parametrize(("status", "expect", "as_expected"), [
    ("fixated", "fixated", True), ("unreachable", "fixated", False),
    ("timeout", "timeout", True), ("invalid", "no_surface", False)])
def test_an_expectation_adds_expect_and_as_expected_last(
        status: str, expect: str, as_expected: bool) -> None:
    r = _fixated(status=status, expect=expect)
    out = r.to_json()
    assert list(out) == [*FIELDS, "expect", "as_expected"]
    assert out["expect"] == expect and out["as_expected"] is as_expected
    assert r.as_expected is as_expected


def test_without_an_expectation_neither_key_is_written() -> None:
    r = _fixated()
    assert r.as_expected is None
    assert "expect" not in r.to_json() and "as_expected" not in r.to_json()
    with pytest.raises(KeyError):
        r["as_expected"]


def test_a_result_reads_like_its_json() -> None:
    r = _fixated(expect="fixated")
    for key, value in r.to_json().items():
        assert r[key] == value


def test_a_run_writes_scenario_launch_and_results_and_names_the_unexpected() -> None:
    results = [_fixated(expect="fixated"), _fixated(status="fault", expect="fixated"),
               _fixated(), _fixated(status="timeout", expect="unreachable")]
    run = RunResult("s.yaml", "default", results)
    out = run.to_json()
    assert list(out) == ["scenario", "launch", "results"]
    assert out["scenario"] == "s.yaml" and out["launch"] == "default"
    assert out["results"] == [r.to_json() for r in results]
    assert run.failed == [2, 4]
    assert json.loads(json.dumps(out)) == out


def test_an_aborted_run_says_why_after_the_results_it_had() -> None:
    run = RunResult("s.yaml", "control", [_fixated()], aborted="OverflowError: math range error")
    out = run.to_json()
    assert list(out) == ["scenario", "launch", "results", "aborted"]
    assert out["aborted"] == "OverflowError: math range error"
    assert run.failed == []
    assert RunResult("s.yaml", "control", []).failed == []
