"""The navigation node in real processes: a scenario file with a body start and walk targets,
and ``cambio walk`` against the same graph (arrival checked on /body/odometry, refusals, exit
codes)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from cambio import messages as m
from cambio.cli.gaze_request import wait_until_ready
from cambio.cli.main import main
from cambio.cli.walk_request import wait_until_navigation_ready
from cambio.messages import topics
from cambio.runtime import GraphClient
from cambio.scenario import Observer, launch_assignments, load_scenario, run_target
from tests.support.graph import REPO_ROOT, launched
from tests.support.walking import box_distance

pytestmark = pytest.mark.processes

TABLE = ((1.1, 0.0), (0.45, 0.7))  # the default scene's table top: centre, half sizes (m)


def body_graph(tmp_path: Path) -> Path:
    """The environment (slow eye cameras, no overview), control and navigation."""
    path = tmp_path / "body.yaml"
    path.write_text(textwrap.dedent(f"""
        arguments:
          - {{name: body_start, default: "[0.0, 0.0, 0.0]"}}
        include:
          - file: {REPO_ROOT / 'launch' / 'environment.yaml'}
            arguments: {{rate_hz: 2.0, overview_rate_hz: 0, width: 64, height: 64}}
          - file: {REPO_ROOT / 'launch' / 'control.yaml'}
          - file: {REPO_ROOT / 'launch' / 'navigation.yaml'}
            arguments: {{body_start: $(arg body_start), max_speed: 1.4}}
    """))
    return path


def cambio(*args: str, master: str | None = None, timeout: float = 90.0
           ) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if master is not None:
        env["CAMBIO_MASTER"] = master
    return subprocess.run([sys.executable, "-m", "cambio.cli.main", *args], env=env, text=True,
                          capture_output=True, timeout=timeout, cwd=REPO_ROOT)


SCENARIO = {
    "body": {"start": [0.5, -1.0, 90]},
    "timeout_s": 30,
    "targets": [
        {"world": [1.0, 0.2, 0.1], "expect": "fixated", "timeout_s": 10},
        {"walk_to": [-0.6, -1.2], "yaw_deg": -90, "expect": "arrived"},
        {"walk_to_object": "table", "distance": 0.4, "expect": "arrived"},
        {"walk_to": [0.0, 2.9], "expect": "no_path"},
    ]}


def test_scenario_walks_and_cambio_walk_through_the_real_graph(tmp_path: Path) -> None:
    """One graph: a scenario file's targets (a gaze target, two walks and an unreachable
    one) through the runner, then `cambio walk` and its exit codes."""
    path = tmp_path / "walks.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    scenario = load_scenario(path)
    launch = body_graph(tmp_path)
    assignments = launch_assignments(scenario, str(launch), None)
    assert "body_start:=[0.5, -1.0, 90.0]" in assignments
    with launched(launch, dict(a.split(":=", 1) for a in assignments)) as graph:
        with GraphClient(master=graph.master) as client:
            seen = Observer(client)
            wait_until_ready(client, True, 60)
            wait_until_navigation_ready(client, 60)
            client.spin_for(0.2)
            results = [run_target(client, seen, scenario.head, t, True).to_json()
                       for t in scenario.targets]
        check_scenario_results(results)

        ok = cambio("walk", "--to", "0.0", "-1.8", "--yaw-deg", "60", "--json",
                    master=graph.master)
        assert ok.returncode == 0, ok.stdout + ok.stderr
        state = json.loads(ok.stdout)
        assert state["phase"] == "arrived" and state["goal"] == [0.0, -1.8]
        with GraphClient(master=graph.master) as c:
            odo = c.wait_for(topics.BODY_ODOMETRY, timeout=5, msg_type=m.BodyOdometry)
        assert math.hypot(odo.x, odo.y + 1.8) <= 0.05
        assert abs(math.remainder(odo.yaw - math.radians(60), 2 * math.pi)) <= math.radians(5)
        assert (odo.vx, odo.vy, odo.yaw_rate) == (0.0, 0.0, 0.0)  # standing
        assert state["body"] == pytest.approx([odo.x, odo.y, odo.yaw], abs=1e-9)

        inside = cambio("walk", "--to", "1.1", "0.0", master=graph.master)
        assert inside.returncode == 1
        assert inside.stdout.startswith("walk to [1.1, 0]: no_path: goal (1.10, 0.00) is "
                                        "inside 'table'"), inside.stdout
    assert main(["walk", "--object", "bob", "--master", graph.master, "--ready-timeout",
                 "1"]) == 3  # the graph is gone


def check_scenario_results(results: list[dict]) -> None:
    assert [r["status"] for r in results] == ["fixated", "arrived", "arrived", "no_path"], \
        [r["reason"] for r in results]
    assert all(len(r["body"]) == 3 for r in results)  # every result carries the body
    x, y, yaw = results[0]["body"]  # the start pose
    assert math.hypot(x - 0.5, y + 1.0) < 1e-6 and abs(yaw - math.pi / 2) < 1e-6
    x, y, yaw = results[1]["body"]
    assert math.hypot(x + 0.6, y + 1.2) <= 0.05
    assert abs(math.remainder(yaw + math.pi / 2, 2 * math.pi)) <= math.radians(5)
    x, y, yaw = results[2]["body"]  # 0.4 m from the table's edge, facing its centre
    assert abs(float(box_distance(np.array([x, y]), TABLE[0], TABLE[1])) - 0.4) <= 0.05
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
