"""The command line's verb table: each verb module registers the verbs the table gives it, and a
command line naming a verb imports that verb's module only (a node process is a ``cambio run``:
it must not pay for the launcher's, the recorder's or the scenario runner's imports)."""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys

import pytest

from cambio.cli.main import COMMANDS, build_parser, named_verb


@pytest.mark.parametrize("module", sorted(COMMANDS))
def test_each_module_registers_the_verbs_the_table_gives_it(module: str) -> None:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="verb")
    importlib.import_module(module).register(sub)
    assert tuple(sub.choices) == COMMANDS[module]


def test_the_verb_is_found_after_the_global_options_and_help_gets_every_verb() -> None:
    assert named_verb(["run", "--type", "control"]) == "run"
    assert named_verb(["--keys", "k", "--address", "10.0.0.2", "--insecure", "topic", "list"]) \
        == "topic"
    assert named_verb(["--keys=k", "bag", "info", "x.mcap"]) == "bag"
    for argv in ([], ["--help"], ["-h", "run"], ["fly"], ["--keys"]):
        assert named_verb(argv) is None, argv
    every = {verb for verbs in COMMANDS.values() for verb in verbs}
    assert set(build_parser()._subparsers._group_actions[0].choices) == every
    assert set(build_parser("topic")._subparsers._group_actions[0].choices) == {
        "master", "node", "topic", "param"}


@pytest.mark.processes
def test_a_node_process_imports_neither_the_launcher_nor_the_recorder_nor_the_scenarios() -> None:
    probe = ("import sys, json\n"
             "from cambio.cli.main import main\n"
             "try:\n    main(['run', '--help'])\nexcept SystemExit:\n    pass\n"
             "print(json.dumps(sorted(m for m in sys.modules if m.startswith('cambio.'))))\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    loaded = set(json.loads(out.splitlines()[-1]))
    assert "cambio.cli.run" in loaded
    heavy = {"cambio.bag.file", "cambio.scenario", "cambio.experiment", "cambio.cli.launch",
             "cambio.cli.bag", "cambio.cli.scenario"}
    assert not heavy & loaded, heavy & loaded
