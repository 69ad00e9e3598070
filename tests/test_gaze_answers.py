"""Every request gets an answer: a superseded one is ``preempted``, a target whose source went
silent is held with ``fault`` (and resumed), a target that breaks the geometry is answered and
the next one is fixated; a look sent to a graph still starting waits for it; a scenario that
stops keeps the results it had."""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cambio import messages as m
from cambio.cli import scenario
from cambio.cli.look import describe
from cambio.kinematics import HeadDescription, eye_errors
from cambio.messages import topics
from cambio.runtime import GraphClient, Registry
from tests.support.graph import LIGHT_RATES, REPO_ROOT, free_tcp_endpoint, graph_env, launched

pytestmark = pytest.mark.processes

HEAD = HeadDescription()
FAR = [1.0, 0.6, 0.3]  # neck and eyes


def _final(c: GraphClient, rid: int, timeout: float = 15.0) -> m.GazeState:
    return c.wait_for(topics.GAZE_STATE, lambda s: s.request_id == rid and s.phase in
                      {"fixated", "unreachable", "invalid", "fault", "preempted", "no_surface"}
                      and (s.phase != "fixated" or s.event == "motion_done"), timeout=timeout)


def _joints_now(c: GraphClient) -> np.ndarray:
    """The joints of the first /head/joint_states received from now on (rad)."""
    if topics.JOINT_STATES in c.inbox:
        c.inbox[topics.JOINT_STATES].clear()
    return np.array(c.wait_for(topics.JOINT_STATES, timeout=5, msg_type=m.JointState).position)


def _fixated_on(c: GraphClient, state: m.GazeState, target: list[float]) -> None:
    assert state.phase == "fixated", state
    errors = eye_errors(HEAD, _joints_now(c), np.array(target))
    assert max(errors.values()) < math.radians(0.2)


def test_a_superseded_request_is_answered_preempted_naming_the_newer_one() -> None:
    with launched("control") as graph, GraphClient(master=graph.master) as c:
        c.subscribe(topics.GAZE_STATE, m.GazeState)
        c.wait_for_subscribers(topics.GAZE_TARGET, timeout=20)
        assert c.node_request("control", {"op": "set_param", "name": "neck_base_s",
                                          "value": 2.0}).get("value") == 2.0
        c.publish(topics.GAZE_TARGET, m.GazeTarget(point=FAR, request_id=101))
        c.wait_for(topics.GAZE_STATE, lambda s: s.request_id == 101 and s.phase == "fixating",
                   timeout=10)
        second = [1.0, -0.2, 0.1]
        c.publish(topics.GAZE_TARGET, m.GazeTarget(point=second, request_id=102))
        old = _final(c, 101)
        assert old.phase == "preempted" and old.reason == "preempted by request 102"
        assert describe(old, 0.5) == "preempted by request 102"
        _fixated_on(c, _final(c, 102), second)
        c.publish(topics.GAZE_TARGET, m.GazeTarget(point=FAR, request_id=103))
        _fixated_on(c, _final(c, 103), FAR)  # a finished request is not preempted after
        c.spin_for(0.3)
        assert not any(s.phase == "preempted" and s.request_id == 102
                       for s in c.inbox[topics.GAZE_STATE])


def _spawn(master: str, log: Path, node_type: str, name: str, *assignments: str
           ) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cambio.launcher.run", "--type", node_type,
                             "--name", name, *assignments], env=graph_env(master),
                            cwd=REPO_ROOT, stdout=log.open("w"), stderr=subprocess.STDOUT)


def test_a_silent_target_source_holds_the_movement_with_fault_then_it_resumes(
        tmp_path: Path) -> None:
    master = free_tcp_endpoint()
    registry = Registry(master)
    registry.start()
    procs = []
    try:
        procs.append(_spawn(master, tmp_path / "control.log", "control", "control",
                            "source_timeout_s:=1.0", "neck_base_s:=4.0"))
        with GraphClient(master=master) as c:
            c.subscribe(topics.GAZE_STATE, m.GazeState)
            c.wait_for(topics.GAZE_STATE, timeout=30)
            source = _spawn(master, tmp_path / "source.log", "tests.support.nodes:TargetSource",
                            "perception", f"point:={FAR}", "request_id:=201", "after_s:=0.5")
            procs.append(source)
            c.wait_for(topics.GAZE_STATE, lambda s: s.request_id == 201 and s.phase ==
                       "fixating", timeout=30)
            c.spin_for(1.5)  # a quarter of the way: the neck is moving
            os.kill(source.pid, signal.SIGSTOP)
            try:
                held = c.wait_for(topics.GAZE_STATE, lambda s: s.request_id == 201 and
                                  s.phase == "fault", timeout=5)
                assert "target source perception silent for" in held.reason
                assert "holding position" in held.reason
                c.spin_for(0.5)  # the motors reach the last command
                a = _joints_now(c)
                c.spin_for(1.0)
                b = _joints_now(c)
                assert np.abs(a - b).max() < math.radians(0.05)  # held, not moving
                assert np.abs(a).max() > math.radians(1)  # it had started moving
            finally:
                os.kill(source.pid, signal.SIGCONT)
            # the source is back: the same request resumes and ends fixated
            done = c.wait_for(topics.GAZE_STATE, lambda s: s.request_id == 201 and s.phase ==
                              "fixated" and s.event == "motion_done", timeout=30)
            _fixated_on(c, done, FAR)
    finally:
        for p in procs:
            p.terminate()
            p.wait(10)
        registry.stop()


def test_a_target_of_huge_numbers_is_answered_and_the_loop_goes_on() -> None:
    with launched("control") as graph, GraphClient(master=graph.master) as c:
        c.subscribe(topics.GAZE_STATE, m.GazeState)
        c.wait_for_subscribers(topics.GAZE_TARGET, timeout=20)
        for rid, point in ((301, [1e200, 0.0, 0.0]), (302, [1e200, 1e200, -1e200]),
                           (303, [1.0, 1e300, 0.0])):
            c.publish(topics.GAZE_TARGET, m.GazeTarget(point=point, request_id=rid))
            state = _final(c, rid, timeout=5)
            assert state.phase == "invalid", state
            assert "beyond the 10000 m limit on world coordinates" in state.reason
        c.publish(topics.GAZE_TARGET, m.GazeTarget(point=FAR, request_id=304))
        _fixated_on(c, _final(c, 304), FAR)
        out = graph.output()
    assert "Traceback" not in out


def test_cambio_look_sent_to_a_graph_still_starting_waits_for_it() -> None:
    with launched("default", {"decision_mode": "idle", **LIGHT_RATES}) as graph:
        look = subprocess.run([sys.executable, "-m", "cambio.cli.main", "look", "--object",
                               "red_ball", "--timeout", "30"], env=graph_env(graph.master),
                              cwd=REPO_ROOT, text=True, capture_output=True, timeout=120)
    assert look.returncode == 0, look.stdout + look.stderr
    assert look.stdout.startswith("object 'red_ball': fixated on 'red_ball' at")


def test_a_scenario_that_stops_part_way_keeps_the_results_it_had(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("targets:\n  - world: [1.0, 0.2, 0.1]\n  - world: [1.0, -0.2, 0.1]\n"
                    "  - world: [1.0, 0.0, 0.3]\n")
    real = scenario.run_target
    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise OverflowError("math range error")  # anything, mid-run
        return real(*args, **kwargs)

    monkeypatch.setattr(scenario, "run_target", failing)
    out = tmp_path / "out.json"
    args = argparse.Namespace(file=str(path), json=str(out), launch="control", direct=True,
                              start_timeout=60.0, verbose=False)
    t0 = time.monotonic()
    assert scenario.run(args) == 1
    written = json.loads(out.read_text())
    assert [r["status"] for r in written["results"]] == ["fixated"]
    assert written["aborted"] == "OverflowError: math range error"
    assert time.monotonic() - t0 < 90


def test_a_control_period_that_raises_is_answered_with_fault_and_the_next_one_goes_on(
        ) -> None:
    """The control node's tick, in this process: a period whose step raises publishes fault
    for the request being served, abandons the movement, and the next period runs."""
    from nodes.control import ControlNode

    node = ControlNode("control")
    sent: list[tuple[str, m.Message]] = []
    node.publish = lambda topic, msg: sent.append((topic, msg))  # type: ignore[method-assign]
    node._set_up()
    try:
        node.loop.set_target(FAR, 401)
        real_step = node.loop.step
        node.loop.step = lambda *_: (_ for _ in ()).throw(OverflowError("math range error"))
        node.tick()
        states = [msg for topic, msg in sent if topic == topics.GAZE_STATE]
        assert [(s.phase, s.request_id) for s in states] == [("fault", 401)]
        assert states[0].reason.startswith("control period failed (OverflowError: math range")
        node.loop.step = real_step
        sent.clear()
        node.tick()
        after = [msg for topic, msg in sent if topic == topics.GAZE_STATE]
        assert after and after[-1].phase == "fault" and after[-1].request_id == 401
        assert any(topic == topics.JOINT_STATES for topic, _ in sent)  # the loop goes on
    finally:
        node.on_shutdown()
        node._ctx.term()


def test_perception_answers_a_request_it_was_still_serving_preempted(tmp_path: Path) -> None:
    """Perception alone, without frames: a pixel request waits for a depth image; a newer one
    supersedes it, and the waiting one is answered preempted."""
    master = free_tcp_endpoint()
    registry = Registry(master)
    registry.start()
    proc = _spawn(master, tmp_path / "perception.log", "perception", "perception",
                  "request_wait_s:=5")
    try:
        with GraphClient(master=master) as c:
            c.subscribe(topics.GAZE_STATE, m.GazeState)
            c.wait_for_subscribers(topics.ATTENTION_REQUEST, timeout=30)
            for rid in (501, 502):
                c.publish(topics.ATTENTION_REQUEST, m.AttentionRequest(
                    kind="pixel", camera="left", pixel=[128.0, 128.0], request_id=rid))
                c.spin_for(0.3)
            old = _final(c, 501, timeout=5)
            assert old.phase == "preempted" and old.reason == "preempted by request 502"
            new = _final(c, 502, timeout=10)
            assert new.phase == "invalid" and "no depth image" in new.reason, new
    finally:
        proc.terminate()
        proc.wait(10)
        registry.stop()
