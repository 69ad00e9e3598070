"""CURVE keys and bind addresses on one host: key files, the loopback rule, a keyed graph that
works through every CLI verb, and processes with an unlisted key or none at all kept out of
registry, publishers and parameter services."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import msgpack
import pytest
import zmq

from cambio.runtime import GraphClient, security, transport
from cambio.runtime.registry import Registry
from tests.support.graph import REPO_ROOT, free_tcp_endpoint, launched

pytestmark = pytest.mark.processes

REFUSAL_WAIT_S = 2.0


def cambio(*args: str, env: dict[str, str] | None = None, timeout: float = 60,
           ) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cambio.cli.main", *args], cwd=REPO_ROOT,
                          env={**os.environ, **(env or {})}, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture
def graph_keys(tmp_path: Path) -> Path:
    return security.generate(tmp_path / "graph").directory


@pytest.fixture
def intruder_keys(tmp_path: Path, graph_keys: Path) -> Path:
    """A well-formed key pair that knows the graph's registry key but is not in its list."""
    directory = security.generate(tmp_path / "intruder").directory
    (directory / security.MASTER_KEY).write_bytes((graph_keys / "id.key").read_bytes())
    return directory


# ---------------------------------------------------------------------------- key files
def test_generate_writes_a_private_pair_that_admits_itself(tmp_path: Path) -> None:
    keys = security.generate(tmp_path / "k")
    secret = tmp_path / "k" / "id.key_secret"
    assert stat.S_IMODE(secret.stat().st_mode) == 0o600
    public, secret_key = zmq.auth.load_certificate(secret)
    assert (keys.public, keys.secret) == (public, secret_key)
    assert zmq.auth.load_certificate(tmp_path / "k" / "allowed" / "id.key")[0] == public
    assert keys.master == public and keys.serves_master
    with pytest.raises(security.SecurityError, match="already holds a key pair"):
        security.generate(tmp_path / "k")
    # the CLI verb writes the same layout
    out = cambio("keys", "generate", str(tmp_path / "cli"))
    assert out.returncode == 0, out.stderr
    assert security.load(tmp_path / "cli").public.decode() in out.stdout


def test_allow_admits_another_hosts_key(tmp_path: Path) -> None:
    head = security.generate(tmp_path / "head")
    work = security.generate(tmp_path / "work")
    out = cambio("keys", "allow", str(head.directory), str(work.directory / "id.key"),
                 "--name", "workstation")
    assert out.returncode == 0, out.stderr
    admitted = zmq.auth.load_certificates(str(head.directory / "allowed"))
    assert set(admitted) == {head.public, work.public}
    other = security.generate(tmp_path / "other")
    with pytest.raises(security.SecurityError, match="already holds another key"):
        security.allow(head.directory, other.directory / "id.key", "workstation")


@pytest.mark.parametrize("damage, message", [
    (lambda d: (d / "id.key_secret").unlink(), "no key pair id.key_secret"),
    (lambda d: (d / "id.key_secret").write_text("secret-key = nonsense\n"), "id.key_secret"),
    (lambda d: [p.unlink() for p in (d / "allowed").glob("*.key")], "no allow-list"),
    (lambda d: (d / "allowed" / "bad.key").write_text("curve\n  public-key = \"short\"\n"),
     "bad.key: public-key: expected a 40-character Z85 key"),
    (lambda d: (d / "master.key").write_text("garbage"), "master.key"),
])
def test_a_damaged_keys_directory_is_refused_naming_the_file(tmp_path: Path, damage,
                                                             message: str) -> None:
    directory = security.generate(tmp_path / "k").directory
    damage(directory)
    with pytest.raises(security.SecurityError, match=message):
        security.load(directory)
    out = cambio("--keys", str(directory), "node", "list")
    assert out.returncode == 2 and message.split(":")[0] in out.stderr, out.stderr


# ---------------------------------------------------------------------------- addresses
def test_listening_beyond_loopback_needs_keys_or_force(monkeypatch, graph_keys: Path) -> None:
    monkeypatch.delenv(security.KEYS_ENV, raising=False)
    monkeypatch.delenv(security.INSECURE_ENV, raising=False)
    for endpoint in ("tcp://127.0.0.1:5000", "tcp://127.3.4.5:*", "tcp://localhost:1"):
        security.check_bind(endpoint)
    for endpoint in ("tcp://10.1.2.3:5000", "tcp://192.168.0.7:*", "tcp://8.8.8.8:1"):
        with pytest.raises(security.SecurityError, match="without keys"):
            security.check_bind(endpoint)
    for endpoint in ("tcp://*:5000", "tcp://0.0.0.0:5000"):
        with pytest.raises(security.SecurityError, match="wildcard"):
            security.check_bind(endpoint)
    monkeypatch.setenv(security.INSECURE_ENV, "1")
    security.check_bind("tcp://10.1.2.3:5000")
    monkeypatch.delenv(security.INSECURE_ENV)
    monkeypatch.setenv(security.KEYS_ENV, str(graph_keys))
    security.check_bind("tcp://10.1.2.3:5000")


def test_the_cli_refuses_a_non_loopback_registry_without_keys_and_a_bad_address() -> None:
    env = {security.KEYS_ENV: "", security.INSECURE_ENV: ""}
    out = cambio("master", "--master", "tcp://10.200.250.1:11311", env=env, timeout=20)
    assert out.returncode == 1 and "without keys" in out.stderr, out.stderr
    for bad, says in (("banana", "expected this host's IPv4 address"), ("0.0.0.0", "wildcard")):
        out = cambio("--address", bad, "node", "list", env=env)
        assert out.returncode == 2 and says in out.stderr, out.stderr


# ---------------------------------------------------------------------------- a keyed graph
def test_every_cli_verb_works_in_a_keyed_graph(monkeypatch, graph_keys: Path,
                                               tmp_path: Path) -> None:
    monkeypatch.setenv(security.KEYS_ENV, str(graph_keys))
    with launched("demo", {"rate_hz": 20, "side": 8}) as graph:
        graph.wait_for_nodes({"counter", "camera", "listener"})
        table = graph.nodes()
        assert all(security.valid_key(e.get("key")) == security.keys().public
                   for e in table.values())
        env = {"CAMBIO_MASTER": graph.master}

        def ok(*args: str) -> str:
            out = cambio(*args, env=env)
            assert out.returncode == 0, f"cambio {' '.join(args)}:\n{out.stdout}{out.stderr}"
            return out.stdout

        assert "counter  type=demo_counter" in ok("node", "list")
        assert "/demo/count" in ok("node", "info", "listener")
        assert "/demo/array" in ok("topic", "list")
        assert "value:" in ok("topic", "echo", "/demo/count", "-n", "1", "--timeout", "20")
        assert "average rate" in ok("topic", "hz", "/demo/count", "--duration", "3")
        assert "rate_hz" in ok("param", "list", "counter")
        assert ok("param", "set", "counter", "text", "keyed").strip() == "keyed"
        assert ok("param", "get", "counter", "text").strip() == "keyed"
        ok("topic", "pub", "/demo/say", "{value: 7, text: over-curve}")
        with GraphClient(master=graph.master) as c:
            heard = c.wait_for("/demo/heard", lambda m: "over-curve" in m.text, timeout=20)
            assert "over-curve" in heard.text
            # `cambio run`: a node started by hand joins the keyed graph
            run = subprocess.Popen([sys.executable, "-m", "cambio.cli.main", "run",
                                    "demo_counter", "--name", "extra", "text:=by-hand"],
                                   cwd=REPO_ROOT, env={**os.environ, **env},
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            try:
                c.wait_for("/demo/count", lambda m: m.text == "by-hand", timeout=30)
            finally:
                run.terminate()
                run.wait(15)
        # `cambio master` with keys serves a registry that keyed clients can use
        master = free_tcp_endpoint()
        served = subprocess.Popen([sys.executable, "-m", "cambio.cli.main", "master", "--master",
                                   master], cwd=REPO_ROOT, env=dict(os.environ),
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            out = None
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                out = cambio("node", "list", env={"CAMBIO_MASTER": master})
                if out.returncode == 0:
                    break
            assert out is not None and out.returncode == 0, out.stderr
        finally:
            served.terminate()
            served.wait(15)


class _KeyedGraph:
    """A registry served in this process with the graph's keys, and one listener node."""

    def __init__(self, keys_dir: Path):
        self.master = free_tcp_endpoint()
        self.registry = Registry(self.master)
        self.registry.start()
        self.listener = subprocess.Popen(
            [sys.executable, "-m", "cambio.cli.main", "run", "demo_listener", "--name",
             "listener", "report_hz:=20"], cwd=REPO_ROOT,
            env={**os.environ, "CAMBIO_MASTER": self.master, security.KEYS_ENV: str(keys_dir)},
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    def close(self) -> None:
        self.listener.terminate()
        self.listener.wait(15)
        self.registry.stop()


def _raw_socket(ctx: zmq.Context, kind: int, curve: tuple[bytes, bytes] | None,
                server_key: bytes) -> zmq.Socket:
    """A socket set up by hand, as an intruder would, bypassing cambio's own configuration."""
    sock = ctx.socket(kind)
    sock.setsockopt(zmq.LINGER, 0)
    if curve is not None:
        sock.curve_publickey, sock.curve_secretkey = curve
        sock.curve_serverkey = server_key
    return sock


def _no_reply(sock: zmq.Socket, request: dict) -> bool:
    sock.send(msgpack.packb(request))
    return not sock.poll(int(REFUSAL_WAIT_S * 1000))


@pytest.mark.parametrize("who", ["unlisted key", "no key"])
def test_an_outsider_can_neither_join_publish_subscribe_nor_set_a_parameter(
        monkeypatch, graph_keys: Path, intruder_keys: Path, who: str) -> None:
    monkeypatch.setenv(security.KEYS_ENV, str(graph_keys))
    graph = _KeyedGraph(graph_keys)
    ctx = zmq.Context()
    try:
        with GraphClient(master=graph.master) as c:
            c.wait_for("/demo/heard", timeout=30)
            table = c.graph_nodes()
            listener = table["listener"]
            server_key = security.valid_key(listener["key"])
            before = c.node_request("listener", {"op": "get_param", "name": "report_hz"})
            curve = None
            if who == "unlisted key":
                intruder = security.load(intruder_keys)
                curve = (intruder.public, intruder.secret)

            # 1. the registry: no answer to a register, and the graph does not list it
            reg = _raw_socket(ctx, zmq.REQ, curve, security.keys().master)
            reg.connect(graph.master)
            assert _no_reply(reg, {"op": "register", "node": {
                "name": "rogue", "pid": os.getpid(), "type": "x", "pub": "tcp://127.0.0.1:9",
                "control": "", "publishes": {"/demo/say": "cambio/Count"}, "subscribes": {}}})
            # 2. a parameter: no answer, and the value is unchanged
            ctl = _raw_socket(ctx, zmq.REQ, curve, server_key)
            ctl.connect(listener["control"])
            assert _no_reply(ctl, {"op": "set_param", "name": "report_hz", "value": 0.5})
            # 3. subscribing straight to the listener's publisher: nothing arrives
            sub = _raw_socket(ctx, zmq.SUB, curve, server_key)
            sub.setsockopt(zmq.SUBSCRIBE, b"")
            sub.connect(listener["pub"])
            heard_by_graph = c.wait_for("/demo/heard", timeout=10)
            assert heard_by_graph is not None
            assert not sub.poll(int(REFUSAL_WAIT_S * 1000)), "an outsider received a message"

            assert "rogue" not in c.graph_nodes()
            assert c.node_request("listener", {"op": "get_param", "name": "report_hz"}) == before

        # 4. through cambio itself: the outsider's CLI is refused with the reason
        env = {"CAMBIO_MASTER": graph.master,
               security.KEYS_ENV: str(intruder_keys) if curve else ""}
        out = cambio("topic", "pub", "/demo/say", "{value: 1, text: rogue}", "--wait", "2",
                     env=env)
        says = "allow-list" if curve else "requires CURVE keys"
        assert out.returncode == 1 and says in out.stderr, out.stderr
        out = cambio("param", "set", "listener", "report_hz", "0.5", env=env)
        assert out.returncode == 1 and says in out.stderr, out.stderr
        monkeypatch.setenv(security.KEYS_ENV, str(intruder_keys) if curve else "")
        outsider = GraphClient(master=graph.master)
        with pytest.raises(security.HandshakeRefused, match=says):
            outsider.start()
        outsider.close()
        monkeypatch.setenv(security.KEYS_ENV, str(graph_keys))
        with GraphClient(master=graph.master) as c:
            heard = c.wait_for("/demo/heard", timeout=10)
            assert "rogue" not in heard.text
    finally:
        ctx.destroy(linger=0)
        graph.close()


def test_a_scenario_runs_its_graph_with_keys(graph_keys: Path, tmp_path: Path) -> None:
    scenario = tmp_path / "scenario.yaml"
    point = [1.0, 0.3, 0.2]
    scenario.write_text(f"backend: sim\ntargets:\n  - {{world: {point}, expect: fixated}}\n")
    out = cambio("--keys", str(graph_keys), "scenario", str(scenario), "--json",
                 str(tmp_path / "out.json"), "--launch", "control", "--direct", timeout=180)
    assert out.returncode == 0, out.stdout + out.stderr
    (result,) = json.loads((tmp_path / "out.json").read_text())["results"]
    assert result["status"] == "fixated" and result["target_world"] == point
    assert max(abs(e) for e in result["eye_error_deg"].values()) < 0.2


def test_with_keys_a_peer_without_a_valid_key_is_not_connected(monkeypatch, graph_keys: Path):
    monkeypatch.setenv(security.KEYS_ENV, str(graph_keys))
    ctx = zmq.Context()
    try:
        sock = ctx.socket(zmq.SUB)
        for bad in (None, "", "short", "x" * 39 + "~", b"\0" * 40, 12345, "é" * 40):
            assert security.valid_key(bad) is None, bad
            assert not security.connect(sock, "tcp://127.0.0.1:9", bad)
        assert security.connect(sock, "tcp://127.0.0.1:9", security.keys().public.decode())
    finally:
        ctx.destroy(linger=0)


def test_keys_generate_works_while_cambio_keys_names_the_directory_to_create(tmp_path: Path):
    target = tmp_path / "fresh"
    out = cambio("keys", "generate", str(target), env={security.KEYS_ENV: str(target)})
    assert out.returncode == 0, out.stderr
    assert security.load(target).serves_master


@pytest.mark.parametrize("curve", [True, False], ids=["unlisted-key", "no-key"])
def test_a_request_refused_before_it_is_sent_ends_within_its_time_limit(
        monkeypatch, graph_keys: Path, intruder_keys: Path, curve: bool) -> None:
    """The refusal can land between connect and send (a loaded machine); the REQ socket then
    has no peer left, and the request must still end, naming the refusal, not block."""
    monkeypatch.setenv(security.KEYS_ENV, str(graph_keys))
    registry = Registry(free_tcp_endpoint())
    registry.start()
    connect = security.connect

    def connect_then_wait_for_the_refusal(sock: zmq.Socket, endpoint: str, key) -> bool:
        connected = connect(sock, endpoint, key)
        time.sleep(REFUSAL_WAIT_S)
        return connected

    ctx = zmq.Context()
    try:
        master_key = security.keys().public
        monkeypatch.setenv(security.KEYS_ENV, str(intruder_keys) if curve else "")
        monkeypatch.setattr(security, "connect", connect_then_wait_for_the_refusal)
        says = "allow-list" if curve else "requires CURVE keys"
        began = time.monotonic()
        with pytest.raises(security.HandshakeRefused, match=says):
            transport.request(ctx, registry.endpoint, {"op": "list"}, timeout_s=1,
                              server_key=master_key)
        assert time.monotonic() - began < REFUSAL_WAIT_S + 1 + 2
    finally:
        ctx.destroy(linger=0)
        registry.stop()
