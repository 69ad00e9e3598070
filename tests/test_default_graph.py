"""The main job: the default graph (environment, perception, control, decision, navigation) in real
processes, with the sim backend and the default scene."""

from __future__ import annotations

import fnmatch
import subprocess
import sys
from collections.abc import Iterator

import pytest
import yaml

from cambio import messages as m
from cambio.launcher.description import load_launch
from cambio.launcher.graph import build_graph
from cambio.runtime import GraphClient
from tests.support.graph import LIGHT_RATES, LaunchedGraph, graph_env, launched

pytestmark = pytest.mark.processes

ARGS = {**LIGHT_RATES, "viewer": "false"}
NODES = {"environment", "perception", "control", "decision", "navigation"}


@pytest.fixture(scope="module")
def graph() -> Iterator[LaunchedGraph]:
    with launched("default", ARGS) as graph:
        graph.wait_for_nodes(NODES, timeout=30)
        yield graph


def test_default_graph_scans_the_scene_and_fixates_each_object(graph: LaunchedGraph) -> None:
    with GraphClient(master=graph.master) as c:
        scene = c.wait_for("/env/scene", timeout=20, msg_type=m.Scene)
        lookable = {o.name for o in scene.objects if o.shape != "plane"}
        fixated: set[int] = set()
        while len(fixated) < 3:
            state = c.wait_for("/gaze/state", lambda s: s.phase == "fixated", timeout=20)
            fixated.add(state.request_id)
            assert max(state.eye_error.values()) < 0.002  # rad, about 0.1°
    looked_at = {match.group(1) for match in
                 graph.wait_for_output(r"\[decision\].* decision: (\w+): fixated", count=3)}
    assert len(lookable) >= 3
    assert len(looked_at) == 3 and looked_at <= lookable


def test_cambio_graph_matches_what_the_running_nodes_report(graph: LaunchedGraph) -> None:
    """Every topic a running node reports (`cambio node info`) is one its declaration names,
    with the declared type; every topic declared without condition is reported."""
    declared = build_graph(load_launch("default", {k: str(v) for k, v in ARGS.items()}))
    assert {n.name for n in declared.nodes} == NODES
    for node in declared.nodes:
        out = subprocess.run([sys.executable, "-m", "cambio", "node", "info", node.name],
                             env=graph_env(graph.master), capture_output=True, text=True,
                             timeout=30)
        assert out.returncode == 0, out.stderr
        info = yaml.safe_load(out.stdout)
        for kind, running in (("publishes", info["publishes"]),
                              ("subscribes", dict.fromkeys(info["subscribes"], None))):
            ends = node.publishes if kind == "publishes" else node.subscribes
            always = {e.topic for e in ends if not e.when and not e.pattern}
            assert always <= set(running), f"{node.name} {kind}: {always - set(running)} missing"
            for topic, schema in running.items():
                match = [e for e in ends if fnmatch.fnmatchcase(topic, e.topic)]
                assert match, f"{node.name} {kind} {topic}, undeclared"
                assert schema is None or schema in {e.schema for e in match}, (node.name, topic)
