"""Run a :class:`~cambio.launcher.description.LaunchDescription` as a graph of processes.

The executor serves the graph registry in-process, starts every node as its own OS process
(in a session of its own, so that only the launcher decides which signals it gets), forwards
each node's output line by line with a ``[name]`` prefix, and supervises:

- a node with a ``respawn`` policy is restarted ``delay_s`` after it exits, at most
  ``max_retries`` times in a row (a node that ran for ``STABLE_S`` before it exited starts
  its count again: retries bound a crash loop, not a long life);
- a node that exits with status 2 (:data:`~cambio.configuration.CONFIG_ERROR_STATUS`: its
  configuration cannot work) is not respawned, since it would fail the same way: the
  launcher names it and the reason (the :func:`~cambio.configuration.exit_report` line the
  node wrote last on stderr), and shuts the graph down; with ``on_config_error: continue`` in the launch file the graph carries on without
  it, and the registry lists it as not running, with the reason (``cambio node list``);
- a node that ends for good with a non-zero exit status marks the graph as failed;
- when a ``required`` node ends for good, the whole graph is shut down (and has failed);
- SIGINT or SIGTERM to the launcher shuts the graph down in order: SIGINT to every node (SIGTERM
  to one that has not registered yet, still starting), then
  SIGKILL to whatever is left after ``kill_timeout_s`` (a second Ctrl-C kills at once).

Whenever a node process ends, whatever it left in its process group is killed too, so no
process outlives the launcher. :meth:`Executor.run` returns 0 when the graph ended in order
(Ctrl-C, or every node finished with status 0) and 1 when it failed. The launcher's own lines
(``[launch] started counter (pid 1234)``) go to its stderr.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import json
import os
import selectors
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import IO, Any, TextIO

import zmq

from cambio.configuration import CONFIG_ERROR_STATUS, read_exit_report
from cambio.runtime.operations import Register, request
from cambio.runtime.transport import RequestTimeout

from .description import LaunchDescription, LaunchError, NodeDescription

DEFAULT_KILL_TIMEOUT_S = 5.0
MAX_LINE = 65536
SAFETY_POLL_S = 0.25
STABLE_S = 10.0

CommandBuilder = Callable[[NodeDescription], list[str]]
RegistryFactory = Callable[[str], Any]


def node_command(node: NodeDescription) -> list[str]:
    """The command line that runs ``node`` (``python -m cambio run ...``)."""
    return [sys.executable, "-m", "cambio", "run", "--type", node.type, "--name", node.name,
            "--namespace", node.namespace, "--params", json.dumps(dict(node.parameters)),
            "--remap", json.dumps(dict(node.remap)),
            *(["--nice", str(node.nice)] if node.nice else []),
            *(["--batch-s", repr(node.batch_s)] if node.batch_s else [])]


def start_registry(endpoint: str) -> Any:
    """Serve the graph registry on ``endpoint`` in a background thread; has ``stop()``."""
    from cambio.runtime.registry import Registry

    registry = Registry(endpoint)
    registry.start()
    return registry


NODE_ENV_DEFAULTS = {
    "MALLOC_ARENA_MAX": "2",
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENCV_FOR_THREADS_NUM": "1",
    "LP_NUM_THREADS": "0",
}
"""Each node's environment unless the launcher's own sets the variable. MALLOC_ARENA_MAX:
buffers ZeroMQ's I/O thread allocates and the node's thread frees otherwise stay in
per-thread glibc arenas (RSS that rises with every burst of messages). The thread counts:
a graph's parallelism is its processes; a node's numpy and OpenCV calls take milliseconds,
which a pool of worker threads per process does not shorten but costs a third more CPU
(perception's saliency message: 140–214 ms of CPU per map against 93 single-threaded, in
about the same wall time; ``benchmarks/saliency.py --threads``, docs/benchmarks.md).
LP_NUM_THREADS: Mesa's llvmpipe rasterizes in the calling thread; its worker threads do not
shorten a 256×256 render, and under load the renderer waits for them to be scheduled (the
eyes of a meeting of 8 agents: 12.4 Hz single-threaded against 10.8 Hz with two workers,
``benchmarks/agents.py --agents 8``, docs/agents.md)."""


@dataclasses.dataclass
class _Child:
    """One node's process slot: the current process (if any) and its respawn bookkeeping."""

    node: NodeDescription
    popen: subprocess.Popen | None = None
    retries: int = 0
    respawn_at: float | None = None
    exit_reason: str | None = None
    """Why the current process cannot work as configured, from its exit report."""
    started_at: float = 0.0
    partial: dict[str, bytearray] = dataclasses.field(
        default_factory=lambda: {"out": bytearray(), "err": bytearray()})


class Executor:
    """Runs one launch description until it ends; see the module docstring.

    ``command`` and ``registry`` are the seams tests use: the command line for a node, and
    the factory of the registry (None: none is started).
    """

    def __init__(self, description: LaunchDescription, master: str, *,
                 kill_timeout_s: float = DEFAULT_KILL_TIMEOUT_S,
                 command: CommandBuilder = node_command,
                 registry: RegistryFactory | None = start_registry,
                 out: TextIO | None = None, err: TextIO | None = None,
                 env: dict[str, str] | None = None):
        self.description = description
        self.master = master
        self.kill_timeout_s = kill_timeout_s
        self._command = command
        self._registry_factory = registry
        self._registry: Any = None
        self._out = out or sys.stdout
        self._err = err or sys.stderr
        self._env = {**NODE_ENV_DEFAULTS, **(os.environ if env is None else env),
                     "CAMBIO_MASTER": master, "PYTHONUNBUFFERED": "1"}
        self._children = [_Child(node) for node in description.nodes]
        self._requests: collections.deque[int] = collections.deque()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._wake_r, selectors.EVENT_READ, None)
        self._failed = False
        self._stopping = False
        self._kill_at: float | None = None

    # ------------------------------------------------------------------ public
    def run(self) -> int:
        """Start the registry and every node, supervise until the graph ends; exit status."""
        try:
            with self._signals(), self._registry_running():
                for child in self._children:
                    self._spawn(child)
                while not self._finished():
                    self._step()
        finally:
            self._close()
        self._say("graph failed" if self._failed else "graph ended")
        return 1 if self._failed else 0

    def request_shutdown(self) -> None:
        """Shut the graph down as on Ctrl-C; safe to call from any thread."""
        self._requests.append(signal.SIGINT)
        with contextlib.suppress(BlockingIOError):
            self._wake_w.send(b"\0")

    # ------------------------------------------------------------------ loop
    def _step(self) -> None:
        for key, _ in self._selector.select(self._timeout()):
            if key.data is None:
                with contextlib.suppress(BlockingIOError):
                    self._wake_r.recv(4096)
            else:
                self._read(*key.data)
        while self._requests:
            self._on_request(self._requests.popleft())
        self._reap()
        now = time.monotonic()
        for child in self._children:
            if child.respawn_at is not None and now >= child.respawn_at:
                child.respawn_at = None
                self._spawn(child)
        if self._kill_at is not None and now >= self._kill_at:
            self._kill_all(f"did not stop within {self.kill_timeout_s:g} s")

    def _timeout(self) -> float:
        due = [c.respawn_at for c in self._children if c.respawn_at is not None]
        if self._kill_at is not None:
            due.append(self._kill_at)
        return max(0.0, min([*due, time.monotonic() + SAFETY_POLL_S]) - time.monotonic())

    def _finished(self) -> bool:
        return all(c.popen is None and c.respawn_at is None for c in self._children)

    def _on_request(self, signum: int) -> None:
        if signum == signal.SIGCHLD:
            return  # _reap runs on every step
        if self._stopping:
            self._kill_all(f"second {signal.Signals(signum).name}")
        else:
            self._shutdown(f"{signal.Signals(signum).name} received")

    # ------------------------------------------------------------------ processes
    def _spawn(self, child: _Child) -> None:
        node = child.node
        try:
            popen = subprocess.Popen(self._command(node), stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     env=self._env, start_new_session=True)
        except OSError as exc:
            self._say(f"cannot start {node.full_name}: {exc}")
            self._ended_for_good(child, 1)
            return
        child.popen, child.exit_reason = popen, None
        child.started_at = time.monotonic()
        for stream, pipe in _pipes(popen).items():
            os.set_blocking(pipe.fileno(), False)
            self._selector.register(pipe, selectors.EVENT_READ, (child, stream))
        self._say(f"started {node.full_name} (pid {popen.pid})")

    def _reap(self) -> None:
        for child in self._children:
            if child.popen is not None and child.popen.poll() is not None:
                self._exited(child)

    def _exited(self, child: _Child) -> None:
        popen = child.popen
        assert popen is not None
        for stream, pipe in _pipes(popen).items():
            self._read(child, stream)
            self._flush_partial(child, stream)
            self._selector.unregister(pipe)
            pipe.close()
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(popen.pid, signal.SIGKILL)  # anything the node left in its group
        child.popen = None
        code = popen.returncode
        name = child.node.full_name
        self._say(f"{name} {_describe_exit(code)}")
        respawn = child.node.respawn
        if self._stopping:
            return
        if code == CONFIG_ERROR_STATUS:
            self._config_error(child)
            return
        if time.monotonic() - child.started_at >= STABLE_S:
            child.retries = 0
        if respawn and (respawn.max_retries is None or child.retries < respawn.max_retries):
            child.retries += 1
            limit = "" if respawn.max_retries is None else f"/{respawn.max_retries}"
            self._say(f"respawning {name} in {respawn.delay_s:g} s (retry {child.retries}{limit})")
            child.respawn_at = time.monotonic() + respawn.delay_s
        else:
            if respawn:
                self._say(f"{name} has used its {respawn.max_retries} retries")
            self._ended_for_good(child, code)

    def _config_error(self, child: _Child) -> None:
        """A node that exited with :data:`CONFIG_ERROR_STATUS`: never respawned."""
        name, why = child.node.full_name, child.exit_reason or "it gave no reason"
        self._say(f"{name} has a configuration error, not respawned: {why}")
        self._failed = True
        if child.node.required or child.node.on_config_error == "shutdown":
            self._shutdown(f"configuration error in {name}")
            return
        self._say(f"carrying on without {name} (on_config_error: continue)")
        self._list_not_running(child, f"not running: configuration error: {why}")

    def _list_not_running(self, child: _Child, state: str) -> None:
        """Keep a node that ended in the registry's table, marked with ``state`` (no pid, no
        sockets: nodes skip it, ``cambio node list`` shows it)."""
        if self._registry is None:
            return
        entry: dict[str, Any] = {"name": child.node.full_name, "type": child.node.type, "pid": None,
                 "state": state, "publishes": {}, "subscribes": {}}
        ctx = zmq.Context()
        try:
            request(ctx, self.master, Register(entry))
        except (RequestTimeout, zmq.ZMQError) as exc:
            self._say(f"cannot list {child.node.full_name} as not running: {exc}")
        finally:
            ctx.destroy(linger=0)

    def _ended_for_good(self, child: _Child, code: int) -> None:
        if child.node.required:
            self._failed = True
            self._shutdown(f"required node {child.node.full_name} ended")
        elif code != 0:
            self._failed = True

    def _shutdown(self, reason: str) -> None:
        self._say(f"shutting down: {reason}")
        self._stopping = True
        self._kill_at = time.monotonic() + self.kill_timeout_s
        registered = set(getattr(self._registry, "nodes", None) or ())
        for child in self._children:
            child.respawn_at = None
            if child.popen is not None:
                _signal_group(child.popen, self._stop_signal(child, registered))

    def _stop_signal(self, child: _Child, registered: set[str]) -> int:
        """SIGINT, the orderly shutdown, for a node that is up. A node that has not yet
        registered may still be inside Python's own start-up, where SIGINT prints a traceback;
        it has opened nothing yet, so SIGTERM ends it quietly (or, once its handlers are in,
        in order like SIGINT)."""
        if self._registry is not None and child.node.full_name not in registered:
            return signal.SIGTERM
        return signal.SIGINT

    def _kill_all(self, reason: str) -> None:
        self._kill_at = None
        for child in self._children:
            if child.popen is not None and child.popen.poll() is None:
                self._say(f"killing {child.node.full_name} (pid {child.popen.pid}): {reason}")
                _signal_group(child.popen, signal.SIGKILL)

    # ------------------------------------------------------------------ output
    def _read(self, child: _Child, stream: str) -> None:
        if child.popen is None:
            return
        pipe = _pipes(child.popen)[stream]
        buf = child.partial[stream]
        while True:
            try:
                chunk = os.read(pipe.fileno(), 65536)
            except BlockingIOError:
                break
            if not chunk:
                break
            buf += chunk
        *lines, rest = bytes(buf).split(b"\n")
        if len(rest) > MAX_LINE:
            lines.append(rest)
            rest = b""
        buf[:] = rest
        for line in lines:
            self._emit(child, stream, line)

    def _flush_partial(self, child: _Child, stream: str) -> None:
        buf = child.partial[stream]
        if buf:
            self._emit(child, stream, bytes(buf))
            buf.clear()

    def _emit(self, child: _Child, stream: str, line: bytes) -> None:
        target = self._out if stream == "out" else self._err
        text = line.decode("utf-8", errors="replace").rstrip("\r")
        reason = read_exit_report(text) if stream == "err" else None
        if reason is not None:  # for the launcher: the node has logged its reason already
            child.exit_reason = reason
            return
        target.write(f"[{child.node.full_name}] {text}\n")
        target.flush()

    def _say(self, text: str) -> None:
        self._err.write(f"[launch] {text}\n")
        self._err.flush()

    # ------------------------------------------------------------------ setup and teardown
    @contextlib.contextmanager
    def _registry_running(self) -> Iterator[None]:
        if self._registry_factory is None:
            yield
            return
        try:
            registry = self._registry_factory(self.master)
        except OSError as exc:
            raise LaunchError(str(exc)) from None
        self._say(f"registry at {self.master}")
        self._registry = registry
        try:
            yield
        finally:
            registry.stop()

    @contextlib.contextmanager
    def _signals(self) -> Iterator[None]:
        """Route SIGINT, SIGTERM and SIGCHLD into the loop (main thread only: elsewhere, use
        :meth:`request_shutdown`; exits are then noticed within ``SAFETY_POLL_S``)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        signums = (signal.SIGINT, signal.SIGTERM, signal.SIGCHLD)
        previous = {s: signal.signal(s, self._on_signal) for s in signums}
        previous_fd = signal.set_wakeup_fd(self._wake_w.fileno(), warn_on_full_buffer=False)
        try:
            yield
        finally:
            signal.set_wakeup_fd(previous_fd)
            for s, handler in previous.items():
                signal.signal(s, handler)

    def _on_signal(self, signum: int, frame: Any) -> None:
        self._requests.append(signum)

    def _close(self) -> None:
        """Leave nothing behind, even when the loop itself failed."""
        self._stopping = True
        for child in self._children:
            if child.popen is not None:
                _signal_group(child.popen, signal.SIGKILL)
                child.popen.wait()
                self._exited(child)
        self._selector.close()
        self._wake_r.close()
        self._wake_w.close()


def _signal_group(popen: subprocess.Popen, signum: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(popen.pid, signum)


def _describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


def _pipes(popen: subprocess.Popen) -> dict[str, IO[bytes]]:
    """A node process's ``out`` and ``err`` pipes (every node is started with both piped)."""
    assert popen.stdout is not None and popen.stderr is not None
    return {"out": popen.stdout, "err": popen.stderr}
