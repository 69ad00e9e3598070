"""The navigation node in real processes: a scenario file with a body start and walk targets,
and ``cambio walk`` against the same graph (arrival checked on /body/odometry, refusals, exit
codes)."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from cambio import messages as m
from cambio.cli.main import main
from cambio.messages import topics
from cambio.runtime import GraphClient, KeepAll
from cambio.runtime.waits import wait_until_navigation_ready, wait_until_ready
from cambio.scenario import Observer, launch_assignments, load_scenario, run_target
from tests.support.graph import REPO_ROOT, launched
from tests.support.walking import box_distance

pytestmark = pytest.mark.processes

TABLE = ((1.1, 0.0), (0.45, 0.7))  # the default scene's table top: centre, half sizes (m)


def body_graph(tmp_path: Path) -> Path:
    """The environment (small eye images at 10 Hz, and so the body camera's; no overview),
    control and navigation."""
    path = tmp_path / "body.yaml"
    path.write_text(textwrap.dedent(f"""
        arguments:
          - {{name: body_start, default: "[0.0, 0.0, 0.0]"}}
          - {{name: scene, default: ""}}
        include:
          - file: {REPO_ROOT / 'launch' / 'environment.yaml'}
            arguments: {{scene: $(arg scene), rate_hz: 10.0, overview_rate_hz: 0, width: 64,
                        height: 64}}
          - file: {REPO_ROOT / 'launch' / 'control.yaml'}
          - file: {REPO_ROOT / 'launch' / 'navigation.yaml'}
            arguments: {{body_start: $(arg body_start), max_speed: 1.4}}
    """))
    return path


CRATE = {"name": "crate", "shape": "box", "size": [0.4, 0.6, 1.4], "position": [1.2, -1.3, -0.5],
         "color": [0.8, 0.5, 0.2], "mapped": False}
"""On the straight way of the second target, and not on the map: seen by the body camera."""
SCENARIO = {
    "body": {"start": [0.2, -1.2, 0]},
    "timeout_s": 40,
    "targets": [
        {"world": [1.0, -0.9, 0.1], "expect": "fixated", "timeout_s": 10},
        {"walk_to": [2.4, -1.4], "yaw_deg": 150, "expect": "arrived"},
        {"walk_to_object": "table", "distance": 0.4, "expect": "arrived"},
        {"walk_to": [0.0, 2.9], "expect": "no_path"},
    ]}


class Track(Observer):
    """Every odometry message, besides the latest."""

    def __init__(self, client: GraphClient):
        self.samples: list[tuple[float, ...]] = []
        super().__init__(client, odometry_queue=KeepAll())

    def _on_odometry(self, msg: m.BodyOdometry) -> None:
        self.samples.append((msg.header.stamp, msg.x, msg.y, msg.vx, msg.vy, msg.yaw_rate))
        super()._on_odometry(msg)


def test_scenario_walks_and_cambio_walk_through_the_real_graph(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """One graph: a scenario file's targets (a gaze target, a walk round an unmapped crate, a
    walk up to the table and an unreachable goal) through the runner, then `cambio walk` and
    its exit codes."""
    scene = yaml.safe_load((REPO_ROOT / "launch" / "scenes" / "default.yaml").read_text())
    scene["objects"].append(CRATE)
    path = tmp_path / "walks.yaml"
    path.write_text(yaml.safe_dump({**SCENARIO, "scene": scene}))
    scenario = load_scenario(path)
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene))
    launch = body_graph(tmp_path)
    assignments = launch_assignments(scenario, str(launch), str(tmp_path / "scene.yaml"))
    assert "body_start:=[0.2, -1.2, 0.0]" in assignments
    with launched(launch, dict(a.split(":=", 1) for a in assignments)) as graph:
        with GraphClient(master=graph.master) as client:
            seen = Track(client)
            wait_until_ready(client, True, 60)
            wait_until_navigation_ready(client, 60)
            client.spin_for(0.2)
            results = [run_target(client, seen, scenario.head, t, True).to_json()
                       for t in scenario.targets]
        check_scenario_results(results)
        check_track(np.array(seen.samples))

        capsys.readouterr()
        assert main(["walk", "--to", "2.3", "-0.6", "--yaw-deg", "60", "--json", "--master",
                     graph.master]) == 0
        state = json.loads(capsys.readouterr().out)
        assert state["phase"] == "arrived" and state["goal"] == [2.3, -0.6]
        with GraphClient(master=graph.master) as c:
            odo = c.wait_for(topics.BODY_ODOMETRY, timeout=5, msg_type=m.BodyOdometry)
        assert math.hypot(odo.x - 2.3, odo.y + 0.6) <= 0.05
        assert abs(math.remainder(odo.yaw - math.radians(60), 2 * math.pi)) <= math.radians(5)
        assert (odo.vx, odo.vy, odo.yaw_rate) == (0.0, 0.0, 0.0)  # standing
        assert state["body"] == pytest.approx([odo.x, odo.y, odo.yaw], abs=1e-9)

        assert main(["walk", "--to", "1.1", "0.0", "--master", graph.master]) == 1
        assert capsys.readouterr().out.startswith(
            "walk to [1.1, 0]: no_path: goal (1.10, 0.00) is inside 'table'")
    assert main(["walk", "--object", "bob", "--master", graph.master, "--timeout",
                 "1"]) == 3  # the graph is gone: no registry answers within --timeout


def check_track(samples: np.ndarray) -> None:
    """Every odometry message of the walks: clear of the crate and the table, within the
    speeds, and no faster change of speed than the accelerations allow (1 m/s², 4 rad/s²)."""
    t, xy, speed = samples[:, 0], samples[:, 1:3], np.hypot(samples[:, 3], samples[:, 4])
    turn = samples[:, 5]
    assert len(t) > 500 and np.all(np.diff(t) > 0)
    assert np.min(box_distance(xy, (1.2, -1.3), (0.2, 0.3))) >= 0.25  # never touched
    assert np.min(box_distance(xy, *TABLE)) >= 0.25
    assert np.max(speed) <= 1.4 + 1e-9 and np.max(np.abs(turn)) <= 1.5 + 1e-9
    assert np.max(speed) > 0.5  # it did walk
    slack = 0.06  # a period is at most 0.05 s of simulated time, stamped a little later
    assert np.all(np.abs(np.diff(speed)) <= 1.0 * np.diff(t) + slack * 1.0)
    assert np.all(np.abs(np.diff(turn)) <= 4.0 * np.diff(t) + slack * 4.0)


def check_scenario_results(results: list[dict]) -> None:
    assert [r["status"] for r in results] == ["fixated", "arrived", "arrived", "no_path"], \
        [r["reason"] for r in results]
    assert all(len(r["body"]) == 3 for r in results)  # every result carries the body
    x, y, yaw = results[0]["body"]  # the start pose
    assert math.hypot(x - 0.2, y + 1.2) < 1e-6 and abs(yaw) < 1e-6
    x, y, yaw = results[1]["body"]
    assert math.hypot(x - 2.4, y + 1.4) <= 0.05
    assert abs(math.remainder(yaw - math.radians(150), 2 * math.pi)) <= math.radians(5)
    x, y, yaw = results[2]["body"]  # 0.4 m from the table's edge, facing its centre
    assert abs(float(box_distance(np.array([x, y]), *TABLE)) - 0.4) <= 0.05
    bearing = math.atan2(TABLE[0][1] - y, TABLE[0][0] - x)
    assert abs(math.remainder(bearing - yaw, 2 * math.pi)) <= math.radians(5)
    assert "'left_wall'" in results[3]["reason"]
    assert results[3]["body"] == results[2]["body"]


def test_walk_usage_errors(capsys: pytest.CaptureFixture[str]) -> None:
    for argv, words in ((["--to", "nan", "0"], "finite"), (["--to", "1e9", "0"], "limit"),
                        (["--object", "bob", "--yaw-deg", "10"], "--yaw-deg goes with --to"),
                        (["--to", "1", "1", "--distance", "1"], "--distance goes with"),
                        (["--object", "bob", "--distance", "-1"], "--distance needs"),
                        (["--to", "1", "1", "--timeout", "0"], "--timeout needs")):
        with pytest.raises(SystemExit) as exc:
            main(["walk", *argv])
        assert exc.value.code == 2
        assert words in capsys.readouterr().err
