"""What nodes declare they publish and subscribe, and the graph ``cambio graph`` draws from it."""

from __future__ import annotations

import fnmatch
import importlib.util
from pathlib import Path

import pytest

from cambio import messages as m
from cambio.cli.main import main
from cambio.launcher.description import load_launch
from cambio.launcher.graph import build_graph, to_dot, to_text
from cambio.nodes import NODE_TYPES, resolve_node_class
from cambio.runtime import ANY, KeepAll, Latest, Node, Pub, Sub, WiringError
from cambio.runtime.wiring import check_publication, check_subscription

ROOT = Path(__file__).resolve().parent.parent

FED_FROM_OUTSIDE = {
    "/demo/say": "told from the command line: cambio topic pub /demo/say '{value: 1}'",
    "/camera/state": "the camera node, in a graph launched with real cameras (cameras:=FILE)",
    "/meeting/speaker": "the floor node of `cambio launch meeting` (cambio speak NAME); in a "
                        "graph without one, decision mode social has nobody speaking",
    "/*/head/joint_states": "the agents of a group (launch meeting agents:=true): each agent's "
                            "control node, under its namespace; none in a graph of one agent",
    "/*/gaze/state": "the agents of a group: each agent's control and perception nodes",
    "/*/camera/state": "an agent of a group has rendered eyes: its perception's subscription "
                       "for real cameras is fed by none",
    "/*/navigation/state": "an agent of a group has no navigation node: only the main agent "
                           "tours (its decision subscribes it in mode tour alone)",
    **{f"/*{topic}": "the viewer's, of the agent of a group its page shows: published by that "
                     "agent's nodes and its eyes' renderer; none in a graph of one agent"
       for topic in ("/env/left/image", "/env/right/image", "/env/left/depth", "/env/right/depth",
                     "/decision/recognition")},
}
"""Topics a packaged graph subscribes to that no node of it publishes, and who feeds them."""

COMPLETE_GRAPHS = (("default", {}), ("default", {"viewer": "false", "decision_mode": "idle"}),
                   ("default", {"record": "run.mcap"}), ("meeting", {}),
                   ("meeting", {"agents": "true"}), ("dynamixel", {}),
                   ("dynamixel", {"cameras": "stereo.yaml"}), ("tour", {}), ("demo", {}))
"""Packaged launch files that are a whole graph (the others are parts that these include)."""


class Declared(Node):
    PUBLISHES = (Pub("/out", m.Count), Pub("/avatars/*/joint_states", m.JointState))
    SUBSCRIBES = (Sub("/in", m.Count, Latest(1)), Sub("/cams/*", m.Image, Latest(1)),
                  Sub("/any_type", None))


@pytest.mark.parametrize("topic,msg_type,queue,why", [
    ("/other", m.Count, Latest(1), "/other"),
    ("/in", m.Count, KeepAll(), "KeepAll"),
    ("/in", m.Count, Latest(2), "Latest(n=2)"),
    ("/in", m.GazeState, Latest(1), "cambio/GazeState"),
    ("/in", None, Latest(1), "any type"),
    ("/cams", m.Image, Latest(1), "/cams"),
    ("/any_type", m.Count, KeepAll(), "cambio/Count"),
])
def test_an_undeclared_subscription_is_refused_naming_it(topic, msg_type, queue, why) -> None:
    node = Declared("declared", master="tcp://127.0.0.1:1")
    try:
        with pytest.raises(WiringError, match="Declared subscribes to") as err:
            node.subscribe(topic, msg_type, lambda msg: None, queue=queue)
        assert why in str(err.value) and "/in (cambio/Count)" in str(err.value)
    finally:
        node._ctx.destroy(linger=0)


def test_declared_subscriptions_and_patterns_are_accepted() -> None:
    check_subscription(Declared, "/in", m.Count, Latest(1))
    check_subscription(Declared, "/cams/left", m.Image, Latest(1))
    check_subscription(Declared, "/any_type", None, KeepAll())
    check_publication(Declared, "/out", m.Count)
    check_publication(Declared, "/avatars/alice/joint_states", "cambio/JointState")


@pytest.mark.parametrize("topic,msg_type", [
    ("/in", m.Count), ("/out", m.GazeState), ("/avatars/alice/joints", m.JointState),
    ("/avatars/alice/joint_states", m.Count)])
def test_an_undeclared_publication_is_refused_naming_it(topic, msg_type) -> None:
    node = Declared("declared", master="tcp://127.0.0.1:1")
    try:
        with pytest.raises(WiringError, match=f"publishes {topic} \\({msg_type.SCHEMA}\\)"):
            node.advertise(topic, msg_type)
        with pytest.raises(WiringError, match=f"publishes {topic}"):
            node.publish_raw(topic, msg_type.SCHEMA, [b""])
    finally:
        node._ctx.destroy(linger=0)


def test_a_node_that_declares_nothing_is_not_checked() -> None:
    check_subscription(Node, "/anything", m.Count, Latest(3))
    check_publication(Node, "/anything", m.Count)


@pytest.mark.parametrize("type_name", sorted(NODE_TYPES))
def test_every_packaged_node_declares_its_wiring(type_name: str) -> None:
    cls = resolve_node_class(type_name)
    assert isinstance(cls.PUBLISHES, tuple) and isinstance(cls.SUBSCRIBES, tuple)
    for d in (*cls.PUBLISHES, *cls.SUBSCRIBES):
        assert d.topic.startswith("/") or d.topic == ANY, d
        assert d.msg_type is not None or d.topic == ANY, d  # only "any topic" is untyped
        assert d.topic != ANY or d.when, d  # and it says how the topics are chosen


@pytest.mark.parametrize("type_name", sorted(NODE_TYPES))
def test_every_declared_handler_of_a_packaged_node_is_one_of_its_methods(type_name: str) -> None:
    cls = resolve_node_class(type_name)
    for d in cls.SUBSCRIBES:
        if d.handler:
            assert callable(getattr(cls, d.handler, None)), f"{type_name}: {d}"


@pytest.mark.parametrize("file,args", COMPLETE_GRAPHS)
def test_every_subscription_of_a_whole_graph_has_a_publisher(file, args) -> None:
    graph = build_graph(load_launch(file, args))
    orphans = {s.topic for s in graph.unpublished()
               if not any(fnmatch.fnmatchcase(s.topic, fed) for fed in FED_FROM_OUTSIDE)}
    assert not orphans, f"{file} {args}: nobody publishes {orphans}"


def test_the_exceptions_are_still_needed() -> None:
    used = {fed for file, args in COMPLETE_GRAPHS
            for s in build_graph(load_launch(file, args)).unpublished()
            for fed in FED_FROM_OUTSIDE if fnmatch.fnmatchcase(s.topic, fed)}
    assert used == set(FED_FROM_OUTSIDE)


def test_a_missing_publisher_is_found(tmp_path: Path) -> None:
    launch = tmp_path / "g.yaml"
    launch.write_text("nodes:\n  - {name: listener, type: demo_listener}\n"
                      "  - {name: counter, type: demo_counter}\n")
    assert sorted(s.topic for s in build_graph(load_launch(launch)).unpublished()) == [
        "/demo/array", "/demo/say"]


def test_remaps_and_namespaces_apply_as_at_run_time(tmp_path: Path) -> None:
    launch = tmp_path / "g.yaml"
    launch.write_text(
        "nodes:\n"
        "  - {name: counter, type: demo_counter, namespace: robot, remap: {/demo/count: /ticks}}\n"
        "  - {name: listener, type: demo_listener, namespace: /robot/, "
        "remap: {/demo/count: /ticks, /demo/heard: /heard}}\n")
    graph = build_graph(load_launch(launch))
    counter, listener = graph.nodes
    assert counter.name == "robot/counter"
    assert [p.topic for p in counter.publishes] == ["/robot/ticks", "/robot/log"]  # + its log
    assert [p.topic for p in listener.publishes] == ["/robot/heard", "/robot/log"]
    assert [s.topic for s in listener.subscribes] == ["/robot/ticks", "/robot/demo/array",
                                                      "/robot/demo/say"]
    assert [p.node for p in graph.publishers("/robot/ticks")] == ["robot/counter"]
    for name, namespace, remap in (("listener", "/robot", {"/demo/count": "/ticks"}),):
        live = Node(name, namespace=namespace, remap=remap, master="tcp://127.0.0.1:1")
        assert live.topic("/demo/count") == "/robot/ticks" == listener.subscribes[0].topic
        live._ctx.destroy(linger=0)
    text = to_text(graph)
    assert "robot/listener (demo_listener, namespace /robot, remap /demo/count -> /ticks" in text
    assert "  /robot/ticks [cambio/Count]\n    from robot/counter\n    to   robot/listener" in text


def test_patterns_join_the_topics_they_cover() -> None:
    graph = build_graph(load_launch("meeting"))
    pattern = "/avatars/*/joint_states"
    assert {p.node for p in graph.publishers(pattern)} == {"decision"}
    assert {s.node for s in graph.subscribers(pattern)} == {"environment"}
    assert {p.node for p in graph.publishers("/avatars/alice/joint_states")} == {"decision"}


def test_dot_has_an_edge_for_every_declaration() -> None:
    graph = build_graph(load_launch("default", {"record": "x.mcap"}))
    dot = to_dot(graph)
    assert dot.startswith("digraph cambio {") and dot.rstrip().endswith("}")
    for p in graph.publications():
        assert f'"n:{p.node}" -> "t:{p.topic}"' in dot
    for s in graph.subscriptions():
        assert f'"t:{s.topic}" -> "n:{s.node}"' in dot
    edges = [line for line in dot.splitlines() if "->" in line]
    assert len(edges) == len(graph.publications()) + len(graph.subscriptions())
    assert '"t:*" -> "n:recorder" [style=dashed]' in dot


def test_cambio_graph_prints_text_and_dot_and_refuses_bad_input(capsys) -> None:
    def cambio(*args: str) -> tuple[int, str, str]:
        status = main(["graph", *args])
        out, err = capsys.readouterr()
        return status, out, err
    status, out, _ = cambio("default")
    assert status == 0
    assert "\n  /gaze/target [cambio/GazeTarget]\n    from perception\n    to   control\n" in out
    status, out, _ = cambio("demo", "--dot")
    assert status == 0 and '"n:counter" -> "t:/demo/count";' in out
    status, _, err = cambio("default", "viewer:=maybe")
    assert status == 2 and "expected true or false, got 'maybe'" in err
    status, _, err = cambio("no_such_graph")
    assert status == 2 and "no launch file 'no_such_graph'" in err


def test_the_readme_graph_table_is_the_generated_one(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("graph_table", ROOT / "scripts/graph_table.py")
    assert spec and spec.loader
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    readme = (ROOT / "README.md").read_text()
    assert script.with_table(readme) == readme, "README.md: run scripts/graph_table.py"
    stale = readme.replace(script.table(), script.table().replace("`control` |", "`ctl` |"))
    assert stale != readme and script.with_table(stale) == readme
