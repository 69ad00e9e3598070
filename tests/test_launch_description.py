"""Launch files as data: every kind of mistake is rejected before anything starts, with the
file, the key path and what was expected; arguments, includes and namespaces resolve."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cambio.cli.main import main
from cambio.launcher import LaunchError, load_launch

COUNTER = "{name: counter, type: demo_counter}"


def write(directory: Path, name: str, text: str) -> Path:
    path = directory / name
    path.write_text(textwrap.dedent(text))
    return path


def problems(path: Path, overrides: dict | None = None) -> list[tuple[str, str, str]]:
    with pytest.raises(LaunchError) as info:
        load_launch(path, overrides)
    return [(Path(p.file).name, p.key, p.message) for p in info.value.problems]


def only_problem(path: Path, overrides: dict | None = None) -> tuple[str, str, str]:
    found = problems(path, overrides)
    assert len(found) == 1, found
    return found[0]


def test_packaged_demo_resolves_with_overrides() -> None:
    desc = load_launch("demo", {"rate_hz": "25", "text": "hi"})
    by_name = {n.full_name: n for n in desc.nodes}
    assert set(by_name) == {"counter", "camera", "listener"}
    assert by_name["counter"].parameters == {"rate_hz": 25.0, "text": "hi"}
    assert by_name["camera"].parameters["rate_hz"] == 25.0
    assert by_name["counter"].respawn is not None and by_name["listener"].required


@pytest.mark.parametrize("where,text,key", [
    ("top", f"nodes: [{COUNTER}]\nnodez: []\n", "nodez"),
    ("node", "nodes:\n  - {name: a, type: demo_counter, paramters: {}}\n", "nodes[0].paramters"),
    ("respawn", "nodes:\n  - {name: a, type: demo_counter, respawn: {delay: 1}}\n",
     "nodes[0].respawn.delay"),
    ("argument", "arguments: [{name: x, default: 1, help: y}]\n", "arguments[0].help"),
    ("include", "include: [{file: demo, args: {}}]\n", "include[0].args"),
])
def test_unknown_key_is_named_with_its_path(tmp_path: Path, where: str, text: str,
                                            key: str) -> None:
    file, found_key, message = only_problem(write(tmp_path, "f.yaml", text))
    assert (file, found_key) == ("f.yaml", key)
    assert "unknown key" in message and "expected one of" in message


def test_suggests_the_key_meant(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", "nodes:\n  - {name: a, type: demo_counter, paramters: {}}\n")
    assert "did you mean 'parameters'" in only_problem(path)[2]


def test_missing_and_unknown_node_types(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", """\
        nodes:
          - {name: a}
          - {name: b, type: no_such_type}
          - {name: c, type: "tests.support.nodes:NoSuchClass"}
          - {name: d, type: "collections:OrderedDict"}
        """)
    found = problems(path)
    assert [(k, m) for _, k, m in found][0] == ("nodes[0]", "missing key 'type'")
    assert [k for _, k, _ in found[1:]] == ["nodes[1].type", "nodes[2].type", "nodes[3].type"]
    assert "unknown node type 'no_such_type'" in found[1][2]
    assert "no class 'NoSuchClass'" in found[2][2]
    assert "not a cambio.runtime.Node" in found[3][2]


def test_parameters_unknown_to_the_node_or_of_a_bad_value(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", """\
        nodes:
          - {name: a, type: demo_counter, parameters: {rate: 5}}
          - {name: b, type: demo_counter, parameters: {rate_hz: fast}}
          - {name: c, type: demo_counter, parameters: {rate_hz: 0}}
          - {name: d, type: "tests.support.nodes:Exiter", parameters: {code: 1.5}}
        """)
    found = {k: m for _, k, m in problems(path)}
    assert set(found) == {"nodes[0].parameters.rate", "nodes[1].parameters.rate_hz",
                          "nodes[2].parameters.rate_hz", "nodes[3].parameters.code"}
    assert "unknown parameter 'rate'" in found["nodes[0].parameters.rate"]
    assert "expected a number, got 'fast'" in found["nodes[1].parameters.rate_hz"]
    assert "outside" in found["nodes[2].parameters.rate_hz"]
    assert "expected an int" in found["nodes[3].parameters.code"]


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf", "1" + "0" * 400])
def test_non_finite_numbers_are_refused(tmp_path: Path, value: str) -> None:
    path = write(tmp_path, "f.yaml", f"nodes:\n  - {{name: a, type: demo_counter, "
                 f"parameters: {{rate_hz: {value}}}}}\n")
    _, key, message = only_problem(path)
    assert key == "nodes[0].parameters.rate_hz" and "expected a finite number" in message


@pytest.mark.parametrize("respawn,key,expected", [
    ("{delay_s: -1}", "nodes[0].respawn.delay_s", "number of seconds in [0, 3600]"),
    ("{delay_s: soon}", "nodes[0].respawn.delay_s", "number of seconds in [0, 3600]"),
    ("{max_retries: 1.5}", "nodes[0].respawn.max_retries", "integer >= 0"),
    ("3", "nodes[0].respawn", "expected a mapping"),
])
def test_bad_respawn_policy(tmp_path: Path, respawn: str, key: str, expected: str) -> None:
    path = write(tmp_path, "f.yaml", f"nodes:\n  - {{name: a, type: demo_counter, respawn: {respawn}}}\n")
    _, found_key, message = only_problem(path)
    assert found_key == key and expected in message


@pytest.mark.parametrize("value", ["restart", "[continue]", "true", "2"])
def test_bad_on_config_error(tmp_path: Path, value: str) -> None:
    path = write(tmp_path, "f.yaml",
                 f"nodes:\n  - {{name: a, type: demo_counter, on_config_error: {value}}}\n")
    _, key, message = only_problem(path)
    assert key == "nodes[0].on_config_error"
    assert message.startswith("expected one of shutdown, continue, got ")


def test_on_config_error_default_and_given(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", """\
        nodes:
          - {name: a, type: demo_counter}
          - {name: b, type: demo_counter, on_config_error: continue}
        """)
    a, b = load_launch(path).nodes
    assert (a.on_config_error, b.on_config_error) == ("shutdown", "continue")


def test_bad_shapes_name_their_key(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", """\
        nodes:
          - {name: "bad name", type: demo_counter}
          - {name: b, type: demo_counter, required: maybe}
          - {name: c, type: demo_counter, remap: {count: /x}}
          - {name: d, type: demo_counter, namespace: "a b"}
        include: {file: demo}
        """)
    found = {k for _, k, _ in problems(path)}
    assert found == {"nodes[0].name", "nodes[1].required", "nodes[2].remap.count",
                     "nodes[3].namespace", "include"}


def test_not_yaml_and_duplicate_keys_give_the_line(tmp_path: Path) -> None:
    dup = write(tmp_path, "dup.yaml", "nodes:\n  - name: a\n    type: demo_counter\n    name: b\n")
    assert only_problem(dup)[:2] == ("dup.yaml", "line 4")
    assert "given twice" in only_problem(dup)[2]
    broken = write(tmp_path, "broken.yaml", "nodes: [\n")
    assert only_problem(broken)[0] == "broken.yaml" and "not valid YAML" in only_problem(broken)[2]
    (tmp_path / "latin1.yaml").write_bytes("nodes: []  # café\n".encode("latin-1"))
    assert only_problem(tmp_path / "latin1.yaml")[2].startswith("not UTF-8 text (byte 0xe9")
    assert "expected a mapping" in only_problem(write(tmp_path, "list.yaml", "- a\n"))[2]


def test_duplicate_node_names_also_across_includes(tmp_path: Path) -> None:
    write(tmp_path, "child.yaml", f"nodes: [{COUNTER}]\n")
    path = write(tmp_path, "main.yaml", f"nodes: [{COUNTER}, {COUNTER}]\ninclude: [{{file: child.yaml}}]\n")
    found = problems(path)
    assert [(f, k) for f, k, _ in found] == [("main.yaml", "nodes[1].name"),
                                             ("child.yaml", "nodes[0].name")]
    assert all("duplicate node name 'counter'" in m for _, _, m in found)


def test_arguments_unknown_or_missing_on_the_command_line(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", """\
        arguments:
          - {name: rate, default: 5}
          - {name: robot, description: "no default"}
        nodes:
          - {name: $(arg robot), type: demo_counter, parameters: {rate_hz: $(arg rate)}}
        """)
    assert load_launch(path, {"robot": "r2"}).nodes[0].name == "r2"
    assert only_problem(path)[1:] == ("arguments[1]", "argument 'robot' has no default: "
                                      "give it on the command line as robot:=VALUE")
    file, key, message = only_problem(path, {"robot": "r2", "rat": "1"})
    assert (file, key) == ("f.yaml", "arguments")
    assert "no argument 'rat'" in message and "did you mean 'rate'" in message


def test_argument_values_reach_parameters_whole_or_interpolated(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", """\
        arguments:
          - {name: rate, default: 5}
          - {name: word, default: tock}
        nodes:
          - name: counter
            type: demo_counter
            parameters: {rate_hz: $(arg rate), text: "say $(arg word) at $(arg rate) Hz"}
            respawn: {delay_s: $(arg rate)}
        """)
    default = load_launch(path).nodes[0]
    assert default.parameters == {"rate_hz": 5.0, "text": "say tock at 5 Hz"}
    assert default.respawn is not None and default.respawn.delay_s == 5.0
    given = load_launch(path, {"rate": "2.5", "word": "tick"}).nodes[0]
    assert given.parameters == {"rate_hz": 2.5, "text": "say tick at 2.5 Hz"}
    found = {k: m for _, k, m in problems(path, {"rate": "fast"})}
    assert set(found) == {"nodes[0].parameters.rate_hz", "nodes[0].respawn.delay_s"}
    assert all("'fast'" in m and "comes from $(arg rate)" in m for m in found.values())


def test_command_line_values_in_a_list_are_read_as_yaml_scalars() -> None:
    """`cambio launch demo side:=128`: the array shape is [128, 128, 3], not ['128', '128', 3]."""
    camera = {n.full_name: n for n in load_launch("demo", {"side": "128"}).nodes}["camera"]
    assert camera.parameters["shape"] == [128, 128, 3]


def test_bad_substitutions(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", """\
        nodes:
          - {name: a, type: demo_counter, parameters: {text: $(arg nope)}}
          - {name: b, type: demo_counter, parameters: {text: "$(env HOME)"}}
          - {name: c, type: demo_counter, parameters: {text: "x $(arg nope"}}
        """)
    found = {k: m for _, k, m in problems(path)}
    assert "no such argument" in found["nodes[0].parameters.text"]
    assert "unknown substitution $(env HOME)" in found["nodes[1].parameters.text"]
    assert "unterminated" in found["nodes[2].parameters.text"]


def test_include_with_arguments_and_namespaces(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    write(tmp_path, "sub/robot.yaml", """\
        arguments: [{name: rate}]
        namespace: head
        nodes:
          - {name: counter, type: demo_counter, parameters: {rate_hz: $(arg rate)}}
          - {name: eye, type: demo_listener, namespace: left, remap: {/demo/count: /ticks}}
        """)
    path = write(tmp_path, "main.yaml", """\
        arguments: [{name: r, default: 7}]
        nodes: [{name: counter, type: demo_counter}]
        include:
          - {file: sub/robot.yaml, namespace: one, arguments: {rate: $(arg r)}}
          - {file: sub/robot.yaml, namespace: two, arguments: {rate: 3}}
          - {file: demo, namespace: demo}
        """)
    nodes = {n.full_name: n for n in load_launch(path).nodes}
    assert list(nodes)[:5] == ["counter", "one/head/counter", "one/head/left/eye",
                               "two/head/counter", "two/head/left/eye"]
    assert {"demo/counter", "demo/camera", "demo/listener"} <= set(nodes)
    assert nodes["one/head/counter"].parameters == {"rate_hz": 7.0}
    assert nodes["two/head/counter"].parameters == {"rate_hz": 3.0}
    eye = nodes["one/head/left/eye"]
    assert (eye.name, eye.namespace, eye.remap) == ("eye", "/one/head/left", {"/demo/count": "/ticks"})


def test_include_errors_name_the_including_file(tmp_path: Path) -> None:
    write(tmp_path, "child.yaml", "arguments: [{name: a}]\nnodes: []\n")
    path = write(tmp_path, "main.yaml", """\
        include:
          - {file: child.yaml}
          - {file: child.yaml, arguments: {a: 1, b: 2}}
          - {file: missing.yaml}
        """)
    found = [(f, k) for f, k, _ in problems(path)]
    assert found == [("main.yaml", "include[0].arguments"), ("main.yaml", "include[1].arguments.b"),
                     ("main.yaml", "include[2].file")]


def test_for_each_includes_a_file_once_per_value_and_avatars_names_a_scenes_avatars(
        tmp_path: Path) -> None:
    write(tmp_path, "one.yaml", """\
        arguments: [{name: name}, {name: rate, default: 2}]
        namespace: $(arg name)
        nodes: [{name: counter, type: demo_counter, parameters: {rate_hz: $(arg rate)},
                 remap: {/demo/count: //demo/count}}]
        """)
    path = write(tmp_path, "main.yaml", """\
        arguments: [{name: names, default: [a, b]}, {name: scene, default: meeting},
                    {name: alone, default: false}]
        include:
          - {file: one.yaml, for_each: {name: $(arg names)}, arguments: {rate: 5}}
          - {file: one.yaml, for_each: {name: $(avatars scene)}, unless: $(arg alone)}
        """)
    nodes = {n.full_name: n for n in load_launch(path).nodes}
    assert list(nodes) == ["a/counter", "b/counter", "alice/counter", "bob/counter",
                           "carol/counter"]
    assert nodes["a/counter"].parameters == {"rate_hz": 5.0}
    assert nodes["bob/counter"].parameters == {"rate_hz": 2.0}
    assert nodes["bob/counter"].remap == {"/demo/count": "//demo/count"}
    assert list({n.full_name for n in load_launch(path, {"alone": "true",
                                                         "names": "[x]"}).nodes}) == ["x/counter"]
    default = load_launch(path, {"alone": "true", "names": "[]", "scene": ""}).nodes
    assert default == ()  # the default scene has no avatars: nothing for each
    write(tmp_path, "numbered.yaml", """\
        arguments: [{name: index}]
        nodes: [{name: counter_$(arg index), type: demo_counter}]
        """)
    counted = write(tmp_path, "counted.yaml", """\
        arguments: [{name: n, default: 3}]
        include: [{file: numbered.yaml, for_each: {index: $(range n)}}]
        """)
    assert [n.full_name for n in load_launch(counted).nodes] == ["counter_0", "counter_1",
                                                                 "counter_2"]
    [(_, key, message)] = problems(counted, {"n": "two"})
    assert key == "include[0].for_each.index" and "$(range n): expected a count" in message


def test_for_each_unless_and_avatars_name_what_is_wrong(tmp_path: Path) -> None:
    write(tmp_path, "one.yaml", "arguments: [{name: name}]\nnodes: []\n")
    path = write(tmp_path, "main.yaml", """\
        arguments: [{name: scene, default: nowhere.yaml}]
        include:
          - {file: one.yaml, for_each: {name: 3}}
          - {file: one.yaml, for_each: {name: [a], other: [b]}}
          - {file: one.yaml, for_each: {name: $(avatars scene)}}
          - {file: one.yaml, for_each: {name: $(avatars nothing)}}
          - {file: one.yaml, unless: maybe}
        """)
    found: dict[str, str] = {}
    for _, key, message in problems(path):
        found[key] = found.get(key, "") + message + "\n"
    assert "expected a list of values, got int 3" in found["include[0].for_each.name"]
    assert "expected one argument and its values" in found["include[1].for_each"]
    assert "$(avatars scene)" in found["include[2].for_each.name"]
    assert "nowhere.yaml" in found["include[2].for_each.name"]
    assert "$(avatars nothing): no such argument" in found["include[3].for_each.name"]
    assert "expected true or false, got 'maybe'" in found["include[4].unless"]


@pytest.mark.parametrize(("key", "value", "option", "bad", "expected"), [
    ("nice", 5, "--nice", ("-1", "20", "soon", "1.5"), "expected an integer from 0 to 19"),
    ("batch_s", 0.05, "--batch-s", ("-0.1", "1.5", "soon", "true"),
     "expected seconds from 0 to 1"),
])
def test_how_a_node_runs_reaches_its_command_line_and_a_bad_value_is_named(
        tmp_path: Path, key: str, value: float, option: str, bad: tuple[str, ...],
        expected: str) -> None:
    """``nice`` and ``batch_s``: the launcher passes them to ``cambio run``, only when set."""
    from cambio.launcher.executor import node_command

    path = write(tmp_path, "main.yaml", f"""\
        nodes:
          - {{name: set, type: demo_counter, {key}: {value}}}
          - {{name: plain, type: demo_counter}}
        """)
    given, plain = load_launch(path).nodes
    assert getattr(given, key) == value and not getattr(plain, key)
    assert node_command(given)[-2:] == [option, str(value)]
    assert option not in node_command(plain)
    for text in bad:
        bad_path = write(tmp_path, "bad.yaml", f"nodes: [{{name: x, type: demo_counter, "
                                               f"{key}: {text}}}]\n")
        [(_, where, message)] = problems(bad_path)
        assert where == f"nodes[0].{key}" and expected in message


def test_a_graph_wide_remap_leaves_the_namespace() -> None:
    from cambio.runtime.wiring import resolve_topic

    assert resolve_topic("/env/scene", {"/env/scene": "//env/scene"}, "/bob") == "/env/scene"
    assert resolve_topic("//alice/gaze/state", {}, "/bob") == "/alice/gaze/state"
    assert resolve_topic("/gaze/state", {}, "/bob") == "/bob/gaze/state"
    assert resolve_topic("//gaze/state", {}, "") == "/gaze/state"


def test_include_cycle(tmp_path: Path) -> None:
    write(tmp_path, "a.yaml", "include: [{file: b.yaml}]\n")
    write(tmp_path, "b.yaml", "include: [{file: a.yaml}]\n")
    file, key, message = only_problem(tmp_path / "a.yaml")
    assert (file, key) == ("b.yaml", "include[0].file")
    assert "include cycle" in message and "a.yaml -> " in message


def test_cli_show_and_rejection(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["launch", "demo", "rate_hz:=3", "--show"]) == 0
    shown = capsys.readouterr().out
    assert "name: counter" in shown and "rate_hz: 3.0" in shown
    assert main(["launch", "demo", "--show", "rate_hz:=4", "--kill-timeout", "1", "text:=hi"]) == 0
    shown = capsys.readouterr().out
    assert "rate_hz: 4.0" in shown and "text: hi" in shown
    with pytest.raises(SystemExit):
        main(["launch", "demo", "--show", "rate_hz"])
    assert "unrecognized arguments: rate_hz" in capsys.readouterr().err
    for timeout in ("-1", "nan", "soon"):
        with pytest.raises(SystemExit):
            main(["launch", "demo", "--kill-timeout", timeout])
        assert f"--kill-timeout: expected seconds >= 0, got '{timeout}'" in capsys.readouterr().err
    bad = write(tmp_path, "bad.yaml", f"nodes: [{COUNTER}, {{name: x, type: demo_counter, "
                "respawn: {delay_s: -2}}]\n")
    assert main(["launch", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml: nodes[1].respawn.delay_s: expected a number of seconds in [0, 3600]" in err
    assert "started" not in err
    assert main(["launch", "no_such_launch_file"]) == 2
    assert "no launch file 'no_such_launch_file'" in capsys.readouterr().err


@pytest.mark.processes  # runs `cambio launch --show` in another directory
def test_a_node_type_from_the_current_directory(tmp_path: Path) -> None:
    """`cambio launch` (the console script) imports ``module:Class`` types found where it runs."""
    (tmp_path / "my_nodes.py").write_text("from cambio.nodes.demo import CounterTalker as Ticker\n")
    write(tmp_path, "mine.yaml", "nodes: [{name: t, type: 'my_nodes:Ticker'}]\n")
    script = Path(sys.executable).with_name("cambio")
    out = subprocess.run([str(script), "launch", "mine.yaml", "--show"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "type: my_nodes:Ticker" in out.stdout


@pytest.mark.parametrize("given, expected", [
    ({}, ["counter", "listener", "inc/counter"]),
    ({"extra": "true"}, ["counter", "listener", "inc/counter"]),
    ({"extra": "false"}, ["counter"]),
])
def test_if_leaves_a_node_or_an_include_out(tmp_path: Path, given: dict,
                                            expected: list[str]) -> None:
    write(tmp_path, "child.yaml", "nodes: [{name: counter, type: demo_counter}]\n")
    path = write(tmp_path, "main.yaml", """\
        arguments: [{name: extra, default: true}]
        nodes:
          - {name: counter, type: demo_counter}
          - {name: listener, type: demo_listener, if: $(arg extra)}
        include: [{file: child.yaml, namespace: inc, if: $(arg extra)}]
        """)
    assert [n.full_name for n in load_launch(path, given).nodes] == expected


@pytest.mark.parametrize("value", ["maybe", "1", "[true]", "''"])
def test_if_that_is_not_a_boolean_is_an_error(tmp_path: Path, value: str) -> None:
    path = write(tmp_path, "main.yaml", f"""\
        arguments: [{{name: extra, default: true}}]
        nodes: [{{name: listener, type: demo_listener, if: $(arg extra)}}]
        include: [{{file: demo, if: {value}}}]
        """)
    found = problems(path, {"extra": value})
    assert [(f, k) for f, k, _ in found] == [("main.yaml", "nodes[0].if"),
                                             ("main.yaml", "include[0].if")]
    assert all("expected true or false" in message for _, _, message in found)


@pytest.mark.parametrize("given, expected", [
    ({}, ["counter"]),
    ({"log": "run.mcap"}, ["counter", "recorder", "inc/counter"]),
    ({"log": ""}, ["counter"]),
])
def test_if_set_keeps_an_entry_only_when_its_value_is_not_empty(
        tmp_path: Path, given: dict, expected: list[str]) -> None:
    write(tmp_path, "child.yaml", "nodes: [{name: counter, type: demo_counter}]\n")
    path = write(tmp_path, "main.yaml", """\
        arguments: [{name: log, default: ""}]
        nodes:
          - {name: counter, type: demo_counter}
          - {name: recorder, type: demo_listener, if_set: $(arg log)}
        include: [{file: child.yaml, namespace: inc, if_set: $(arg log)}]
        """)
    assert [n.full_name for n in load_launch(path, given).nodes] == expected


def test_the_default_graph_records_only_when_given_a_file() -> None:
    plain = [n.name for n in load_launch("default", {}).nodes]
    recording = [n.name for n in load_launch("default", {"record": "run.mcap"}).nodes]
    assert "recorder" not in plain and "recorder" in recording


@pytest.mark.parametrize("launch", ["default", "dynamixel", "meeting"])
def test_control_rate_is_set_from_the_launch_apart_from_the_render_rate(launch: str) -> None:
    nodes = {n.name: n for n in load_launch(launch, {"control_rate_hz": "500",
                                                     "rate_hz": "20"}).nodes}
    assert nodes["control"].parameters["rate_hz"] == 500.0
    assert nodes["environment"].parameters["rate_hz"] == 20.0
    defaults = {n.name: n for n in load_launch(launch, {}).nodes}
    assert defaults["control"].parameters["rate_hz"] == 100.0
    assert defaults["environment"].parameters["rate_hz"] == 30.0


@pytest.mark.parametrize("given, profile", [({}, "lossless"), ({"record_profile": "full"}, "full"),
                                            ({"record_profile": "small"}, "small")])
def test_the_default_graphs_recording_profile_is_a_launch_argument(given, profile) -> None:
    (recorder,) = [n for n in load_launch("default", {"record": "run.mcap", **given}).nodes
                   if n.name == "recorder"]
    assert recorder.parameters["profile"] == profile
