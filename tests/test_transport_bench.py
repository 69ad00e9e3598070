"""What a user of ``benchmarks/transport.py`` relies on besides its figures: bad ``--sizes`` are
refused before anything runs, and ``--peers`` on a machine without the optional peers (or with
one whose daemon cannot start) names what is missing and how to install it, still measures the
other modes, and exits with status 3; ``--warm`` times every message of the path it names, with
shared memory on and off. The peers' absence is made real: modules of their names
that fail to import, first on the path, and a ``dora`` command that cannot start its daemon.
No figure is checked (benchmarks/, docs/benchmarks.md)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.graph import REPO_ROOT

pytestmark = pytest.mark.processes

SCRIPT = REPO_ROOT / "benchmarks" / "transport.py"
PEERS_MISSING = 3  # transport.PEERS_MISSING, as docs/benchmarks.md documents it


def bench(*args: str, env: dict[str, str] | None = None,
          timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], cwd=REPO_ROOT,
                          env={**os.environ, **(env or {})}, capture_output=True, text=True,
                          timeout=timeout)


def shadow(folder: Path, **modules: str) -> dict[str, str]:
    """An environment whose Python finds these modules (name: source) before any installed."""
    folder.mkdir(exist_ok=True)
    for name, source in modules.items():
        (folder / f"{name}.py").write_text(source)
    return {"PYTHONPATH": os.pathsep.join(p for p in (str(folder), os.environ.get("PYTHONPATH"))
                                          if p)}


def not_installed(name: str) -> str:
    why = f"no module named {name!r} (shadowed by the test)"
    return f"raise ImportError({why!r})\n"


@pytest.mark.parametrize(("sizes", "why"), [
    (["100"], "--sizes: each between 1024 and 67108864 bytes"),
    (["1024", "67108865"], "--sizes: each between 1024 and 67108864 bytes"),
    (["1e6"], "argument --sizes: invalid int value: '1e6'"),
])
def test_bad_sizes_are_refused_before_anything_runs(sizes: list[str], why: str) -> None:
    out = bench("--sizes", *sizes, "--peers", timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert why in out.stderr
    assert out.stdout == ""


def test_peers_not_installed_are_named_with_the_install_command_and_the_rest_runs(
        tmp_path: Path) -> None:
    env = shadow(tmp_path / "site", zenoh=not_installed("zenoh"), dora=not_installed("dora"))
    out = bench("--peers", "--count", "3", "--rounds", "1", env=env)
    assert out.returncode == PEERS_MISSING, out.stdout + out.stderr
    install = f"install the extra in the checkout: `{sys.executable} -m pip install -e '.[peers]'`"
    assert f"zenoh: not measured, not installed: eclipse-zenoh; {install}" in out.stderr, \
        out.stderr
    # dora-rs-cli (the `dora` command) is named too where it is not on PATH nor in the venv
    assert re.search(r"^dora: not measured, not installed: dora-rs(, dora-rs-cli \(the `dora` "
                     rf"command\))?; {re.escape(install)}$", out.stderr, re.MULTILINE), out.stderr
    # raw pyzmq and cambio were measured all the same, for both payloads (in whatever unit a
    # slow moment of the machine needs: 5.7 ms in one fresh-clone run)
    assert re.search(r"^64 B\s+\d+(\.\d+)? (µs|ms|s) / ", out.stdout, re.MULTILINE), out.stdout
    assert re.search(r"^stereo frame \(917,504 B\)\s+\d", out.stdout, re.MULTILINE), out.stdout
    assert "no peer measured" in out.stdout


def test_a_peer_whose_daemon_cannot_start_is_named_and_the_rest_runs(tmp_path: Path) -> None:
    env = shadow(tmp_path / "site", zenoh=not_installed("zenoh"),
                 dora='"""dora-rs\'s module, present: only its daemon cannot start."""\n')
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    dora = bin_dir / "dora"
    dora.write_text("#!/bin/sh\necho 'error: failed to start the dora daemon: "
                    "address already in use' >&2\nexit 1\n")
    dora.chmod(0o755)
    env["PATH"] = os.pathsep.join([str(bin_dir), os.environ.get("PATH", "")])
    out = bench("--peers", "--count", "3", "--rounds", "1", env=env)
    assert out.returncode == PEERS_MISSING, out.stdout + out.stderr
    assert "zenoh: not measured, not installed: eclipse-zenoh" in out.stderr
    assert ("dora: not measured, it failed: `dora run` exited with status 1: error: failed to "
            "start the dora daemon: address already in use") in out.stderr, out.stderr
    assert "dora: not measured, not installed" not in out.stderr
    assert re.search(r"^stereo frame \(917,504 B\)\s+\d", out.stdout, re.MULTILINE), out.stdout
    assert "no peer measured" in out.stdout


def test_warm_times_each_stage_of_the_path_with_shared_memory_on_and_off() -> None:
    out = bench("--warm", "--count", "50", "--rounds", "2", timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    stages = ("encode", "send", "drain to callback", r"getsockopt\(EVENTS\)",
              r"getsockopt\(RCVMORE\)")
    line = r"^turn (\d), shared memory (on |off): " + "  ".join(
        rf"{stage} (\d+\.\d)" for stage in stages) + "$"
    turns = re.findall(line, out.stdout, re.MULTILINE)
    # every message reached the callback (the benchmark raises otherwise), in every turn
    assert [(t[0], t[1].strip()) for t in turns] == [
        ("1", "on"), ("1", "off"), ("2", "on"), ("2", "off")], out.stdout
    assert all(float(v) > 0 for t in turns for v in t[2:]), out.stdout


def test_the_documented_commands_use_real_options() -> None:
    options = set(re.findall(r"--[a-z][a-z-]*", bench("--help", timeout=60).stdout))
    documented = [line for line in (REPO_ROOT / "docs" / "benchmarks.md").read_text()
                  .splitlines() if "benchmarks/transport.py" in line]
    named = {o for line in documented for o in re.findall(r"(?<![\w-])--[a-z][a-z-]*", line)}
    assert {"--peers", "--sizes", "--fanout"} <= named
    assert named <= options, named - options
