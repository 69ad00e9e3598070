"""The default graph, and a meeting of agents, split over two hosts with CURVE on: two network
namespaces joined by a veth pair stand for the head's computer (control, decision, the registry;
the agents of a group) and the workstation (renderer, perception; the agents' eye renderer). Each namespace has only its loopback and its end of the pair, with
addresses of this test's own, so the graph's traffic stays between the two."""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

from cambio.runtime import security
from tests.support.graph import REPO_ROOT, graph_processes, interrupt, still_alive

pytestmark = pytest.mark.processes

HEAD_NODES = {"control", "decision"}
WORKSTATION_NODES = {"environment", "perception"}
PORT = 11411
EYE_ERROR_RAD = 0.002  # each eye within about 0.1° of its target at "fixated"


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)


@pytest.fixture
def hosts() -> Iterator[dict[str, str]]:
    """Two namespaces ``head`` and ``workstation``: name and address of each."""
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (ip netns add)")
    if shutil.which("ip") is None:
        pytest.skip("no `ip` command (install iproute2: scripts/setup.sh does)")
    tag = os.getpid() % 100_000
    subnet = f"10.200.{tag % 250}"
    names = {"head": f"cbh{tag}", "workstation": f"cbw{tag}"}
    addresses = {"head": f"{subnet}.1", "workstation": f"{subnet}.2"}
    created: list[str] = []
    try:
        for ns in names.values():
            made = _ip("netns", "add", ns)
            if made.returncode != 0:
                pytest.skip(f"cannot create a network namespace here: {made.stderr.strip()}")
            created.append(ns)
        steps = [("link", "add", f"vh{tag}", "type", "veth", "peer", "name", f"vw{tag}"),
                 ("link", "set", f"vh{tag}", "netns", names["head"]),
                 ("link", "set", f"vw{tag}", "netns", names["workstation"])]
        for role, dev in (("head", f"vh{tag}"), ("workstation", f"vw{tag}")):
            ns = names[role]
            steps += [("-n", ns, "addr", "add", f"{addresses[role]}/24", "dev", dev),
                      ("-n", ns, "link", "set", dev, "up"), ("-n", ns, "link", "set", "lo", "up")]
        for step in steps:
            done = _ip(*step)
            assert done.returncode == 0, f"ip {' '.join(step)}: {done.stderr}"
        yield {f"{role}_ns": ns for role, ns in names.items()} | addresses
    finally:
        for ns in created:
            _ip("netns", "del", ns)  # removes the veth pair with it


@pytest.fixture
def keys(tmp_path: Path) -> dict[str, Path]:
    """The head's and the workstation's key pairs, each admitting the other; an intruder's."""
    head = security.generate(tmp_path / "head")
    work = security.generate(tmp_path / "workstation")
    security.allow(head.directory, work.directory / "id.key", "workstation")
    security.allow(work.directory, head.directory / "id.key", "head")
    shutil.copyfile(head.directory / "id.key", work.directory / security.MASTER_KEY)
    intruder = security.generate(tmp_path / "intruder")
    shutil.copyfile(head.directory / "id.key", intruder.directory / security.MASTER_KEY)
    return {"head": head.directory, "workstation": work.directory,
            "intruder": intruder.directory}


def _in(ns: str, args: list[str], keys_dir: Path | None, address: str | None) -> list[str]:
    cmd = ["ip", "netns", "exec", ns, sys.executable, "-m", "cambio.cli.main"]
    if keys_dir is not None:
        cmd += ["--keys", str(keys_dir)]
    if address is not None:
        cmd += ["--address", address]
    return cmd + args


def _env(master: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("CAMBIO_")}
    path = os.pathsep.join(p for p in (str(REPO_ROOT), os.environ.get("PYTHONPATH")) if p)
    return {**env, "CAMBIO_MASTER": master, "PYTHONPATH": path, "PYTHONUNBUFFERED": "1"}


@contextlib.contextmanager
def _part(cmd: list[str], master: str, log: Path) -> Iterator[subprocess.Popen]:
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, cwd=REPO_ROOT, env=_env(master), stdin=subprocess.DEVNULL,
                                stdout=out, stderr=subprocess.STDOUT)
    try:
        yield proc
    finally:
        interrupt(proc, 30)


def _cli(ns: str, args: list[str], master: str, keys_dir: Path | None,
         address: str | None = None, timeout: float = 90) -> subprocess.CompletedProcess:
    """A CLI verb in namespace ``ns``; ``address`` where others must reach its publisher."""
    return subprocess.run(_in(ns, args, keys_dir, address), cwd=REPO_ROOT, env=_env(master),
                          capture_output=True, text=True, timeout=timeout)


def _wait_for_graph(ns: str, master: str, keys_dir: Path, parts: list[subprocess.Popen],
                    logs: list[Path], nodes: set[str] = HEAD_NODES | WORKSTATION_NODES) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        listed = _cli(ns, ["node", "list"], master, keys_dir)
        names = {line.split()[0] for line in listed.stdout.splitlines() if line.strip()}
        if names >= nodes:
            return
        if any(p.poll() is not None for p in parts):
            break
        time.sleep(1.0)
    raise AssertionError("the split graph did not come up:\n" +
                         "\n".join(f"--- {log.name}\n{log.read_text()}" for log in logs))


def _scene_object(name: str) -> dict:
    scene = yaml.safe_load((REPO_ROOT / "launch" / "scenes" / "default.yaml").read_text())
    return next(o for o in scene["objects"] if o["name"] == name)


def _direction_error_deg(a: list[float], b: list[float]) -> float:
    """Angle between two points as seen from the neck pivot (the world origin)."""
    u, v = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.acos(min(1.0, float(u @ v / np.linalg.norm(u) / np.linalg.norm(v)))))


def test_a_graph_split_over_two_hosts_fixates_with_curve_and_keeps_outsiders_out(
        hosts: dict[str, str], keys: dict[str, Path], tmp_path: Path) -> None:
    master = f"tcp://{hosts['head']}:{PORT}"
    head_ns, work_ns = hosts["head_ns"], hosts["workstation_ns"]
    common = ["decision_mode:=idle", "rate_hz:=10", "control_rate_hz:=50", "--master", master]
    head_cmd = _in(head_ns, ["launch", "default", "--host", "head", *common], keys["head"],
                   hosts["head"])
    work_cmd = _in(work_ns, ["launch", "default", "--host", "workstation", "--join", *common],
                   keys["workstation"], hosts["workstation"])
    logs = [tmp_path / "head.log", tmp_path / "workstation.log"]
    with _part(head_cmd, master, logs[0]) as head, _part(work_cmd, master, logs[1]) as work:
        _wait_for_graph(work_ns, master, keys["workstation"], [head, work], logs)

        # an object: the scene comes from the workstation's renderer, the answer from control
        ball = _scene_object("red_ball")
        look = _cli(work_ns, ["look", "--object", "red_ball", "--json", "--timeout", "60"],
                    master, keys["workstation"], hosts["workstation"])
        assert look.returncode == 0, look.stdout + look.stderr
        state = json.loads(look.stdout)
        assert state["phase"] == "fixated"
        assert max(state["eye_error"].values()) < EYE_ERROR_RAD
        gap = np.linalg.norm(np.asarray(state["fixation"]) - ball["position"])
        assert gap < ball["radius"] + 0.05, (state, ball)
        # a world point, asked from the head's side of the link
        point = [1.2, -0.25, 0.05]
        look = _cli(head_ns, ["look", "--world", *map(str, point), "--json", "--timeout", "60"],
                    master, keys["head"], hosts["head"])
        assert look.returncode == 0, look.stdout + look.stderr
        state = json.loads(look.stdout)
        assert state["phase"] == "fixated"
        assert _direction_error_deg(state["fixation"], point) < 0.5

        rate = _cli(work_ns, ["param", "get", "control", "rate_hz"], master, keys["workstation"])
        assert rate.returncode == 0, rate.stderr
        for who, outsider in (("unlisted key", keys["intruder"]), ("no key", None)):
            says = "allow-list" if outsider else "requires CURVE keys"
            for args in (["topic", "pub", "/gaze/target", "{point: [1.0, 0.5, 0.5]}",
                          "--type", "cambio/GazeTarget", "--wait", "3"],
                         ["topic", "echo", "/gaze/state", "-n", "1", "--timeout", "5"],
                         ["param", "set", "control", "rate_hz", "50"]):
                out = _cli(work_ns, args, master, outsider)
                assert out.returncode != 0 and says in out.stderr, (who, args, out.stderr)
            raw = subprocess.run(
                ["ip", "netns", "exec", work_ns, sys.executable, "-m", "tests.support.intruder",
                 master, "control", str(keys["workstation"]), str(outsider or "")],
                cwd=REPO_ROOT, env=_env(master), capture_output=True, text=True, timeout=60)
            assert raw.returncode == 0, raw.stderr
            assert json.loads(raw.stdout.splitlines()[-1]) == {
                "register_answered": False, "set_param_answered": False, "received": 0}, who
        after = _cli(work_ns, ["param", "get", "control", "rate_hz"], master, keys["workstation"])
        assert after.stdout == rate.stdout
        listed = _cli(work_ns, ["node", "list"], master, keys["workstation"])
        assert "intruder" not in listed.stdout
        assert head.poll() is None and work.poll() is None
    for log in logs:
        text = log.read_text()
        assert "graph ended" in text, text
    assert not still_alive(graph_processes(master))


def test_a_group_of_agents_split_over_two_hosts_attends_to_each_speaker(
        hosts: dict[str, str], keys: dict[str, Path], tmp_path: Path) -> None:
    """`cambio launch meeting agents:=true` with CURVE, on the meeting with two participants:
    the workstation renders the scene and every agent's eyes (the environment, eyes_0); the
    head's host runs the two avatars' agents (their perception, decision and control) and the
    main agent's control and decision. After each `cambio speak NAME` every other agent
    fixates NAME's face."""
    master = f"tcp://{hosts['head']}:{PORT}"
    head_ns, work_ns = hosts["head_ns"], hosts["workstation_ns"]
    scene = REPO_ROOT / "tests" / "support" / "meeting_of_three.yaml"
    common = ["agents:=true", f"scene:={scene}", "viewer:=false", "rate_hz:=10",
              "control_rate_hz:=50", "--master", master]
    head_cmd = _in(head_ns, ["launch", "meeting", "--host", "head", *common], keys["head"],
                   hosts["head"])
    work_cmd = _in(work_ns, ["launch", "meeting", "--host", "workstation", "--join", *common],
                   keys["workstation"], hosts["workstation"])
    logs = [tmp_path / "head.log", tmp_path / "workstation.log"]
    agents = {f"{a}/{n}" for a in ("bob", "carol")
              for n in ("perception", "decision", "control")}
    with _part(head_cmd, master, logs[0]) as head, _part(work_cmd, master, logs[1]) as work:
        _wait_for_graph(work_ns, master, keys["workstation"], [head, work], logs,
                        HEAD_NODES | WORKSTATION_NODES | agents | {"eyes_0", "floor"})
        listed = _cli(work_ns, ["node", "list"], master, keys["workstation"]).stdout
        pids = {line.split()[0]: int(re.search(r"pid=(\d+)", line).group(1))
                for line in listed.splitlines() if "pid=" in line}
        where = {name: _ip("netns", "identify", str(pid)).stdout.strip()
                 for name, pid in pids.items()}
        assert {where[n] for n in agents | HEAD_NODES} == {head_ns}, where
        assert {where[n] for n in WORKSTATION_NODES | {"eyes_0"}} == {work_ns}, where
        for speaker in ("bob", "agent"):
            said = _cli(work_ns, ["speak", speaker, "--timeout", "30"], master,
                        keys["workstation"], hosts["workstation"])
            assert said.returncode == 0, said.stdout + said.stderr
            watch = subprocess.run(
                ["ip", "netns", "exec", work_ns, sys.executable, "-m",
                 "tests.support.group_watch", speaker, "60"], cwd=REPO_ROOT,
                env={**_env(master), security.KEYS_ENV: str(keys["workstation"]),
                     security.ADDRESS_ENV: hosts["workstation"]},
                capture_output=True, text=True, timeout=120)
            assert watch.returncode == 0, (speaker, watch.stdout, watch.stderr[-2000:])
            assert len(json.loads(watch.stdout.splitlines()[-1])) == 2
        assert head.poll() is None and work.poll() is None
    assert not still_alive(graph_processes(master))
