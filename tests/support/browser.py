"""A real headless Chromium (Debian's ``chromium``, installed by ``scripts/setup.sh --test``)
driven by Playwright, for the viewer's tests and benchmark. Nothing is downloaded.

The browser runs at a low CPU priority, in a session of its own whose scheduling group is
lowered too (as :func:`cambio.runtime.priority.lower_priority` does for a node): on a machine
with few cores its decoding and painting would otherwise take the graph's CPU, which a browser
on another machine, as a user's often is, does not; what the tests measure is the viewer's own
cost. Playwright drives it over the DevTools protocol."""

from __future__ import annotations

import base64
import contextlib
import fcntl
import functools
import json
import os
import re
import signal
import socket
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

CHROMIUM = os.environ.get("CAMBIO_CHROMIUM", "/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
"""Where the browser tests keep their screenshots (ignored by git)."""
DEVTOOLS_RE = re.compile(r"DevTools listening on (ws://\S+)")


BROWSER_NICE = 10
"""How much lower the browser's CPU priority is than the graph's: low enough not to take the
graph's CPU on a small machine, high enough that the browser still gets some when it is busy."""


@contextlib.contextmanager
def browser_turn() -> Iterator[None]:
    """Hold the machine's one turn for a browser module (its graph and browser): the modules
    that open the viewer in a browser run one after another, whichever workers they are on.
    Side by side they want more than 2 cores between them, and each then burns its graph's CPU
    longer: in two fresh-clone runs of the same tests the three modules took 100 s and 231 s
    of CPU, and two side by side once took 200 s where each alone took 35 s. Only when a module
    runs depends on this, never what it checks."""
    with open(Path(tempfile.gettempdir()) / "cambio-browser-tests.lock", "w") as turn:
        fcntl.flock(turn, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(turn, fcntl.LOCK_UN)


def _lower_priority(nice: int) -> None:
    os.nice(nice)
    with contextlib.suppress(OSError):
        Path("/proc/self/autogroup").write_text(f"{nice}\n")


def _devtools_endpoint(process: subprocess.Popen, timeout_s: float) -> str:
    assert process.stderr is not None
    deadline = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if not line and process.poll() is not None:
            break
        seen.append(line)
        found = DEVTOOLS_RE.search(line)
        if found:
            return found.group(1)
    raise RuntimeError(f"{CHROMIUM} did not start its DevTools endpoint:\n{''.join(seen)}")


@contextlib.contextmanager
def chromium(timeout_s: float = 60.0, nice: int = BROWSER_NICE) -> Iterator[object]:
    """A started headless browser (a Playwright ``Browser``) at CPU priority ``nice`` below
    the graph's; fails, saying how to install it, when Debian's chromium is missing."""
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        raise RuntimeError(f"no browser at {CHROMIUM}: run `bash scripts/setup.sh --test` "
                           "(installs Debian's chromium) or set CAMBIO_CHROMIUM")
    with tempfile.TemporaryDirectory() as profile:
        process = subprocess.Popen(
            [CHROMIUM, "--headless", "--no-sandbox", "--remote-debugging-port=0",
             "--no-first-run", "--no-default-browser-check", f"--user-data-dir={profile}",
             # every page draws as if in front, as Playwright's own launch has it
             "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
             "--disable-backgrounding-occluded-windows", "--disable-ipc-flooding-protection",
             "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            text=True, start_new_session=True, preexec_fn=lambda: _lower_priority(nice))
        try:
            endpoint = _devtools_endpoint(process, timeout_s)
            # keep reading its log, or a full pipe would stop the browser
            threading.Thread(target=process.stderr.read, daemon=True).start()
            with sync_playwright() as p:
                browser = p.chromium.connect_over_cdp(endpoint, timeout=timeout_s * 1000)
                try:
                    yield browser
                finally:
                    browser.close()
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait(10)


def open_viewer(browser: object, url: str, width: int = 1400, height: int = 1000) -> object:
    """A page on the viewer at ``url``, once its first frames of every camera are drawn."""
    return open_viewers(browser, url, 1, width, height)[0]


def open_viewers(browser: object, url: str, count: int, width: int = 1400,
                 height: int = 1000) -> list:
    """``count`` pages on the viewer at ``url``, loading side by side, once each has drawn its
    first frames of every camera."""
    pages = [browser.new_page(viewport={"width": width, "height": height}) for _ in range(count)]
    for page in pages:
        page.on("websocket", functools.partial(_keep_hello, page))
        page.goto(url, timeout=120_000, wait_until="commit")
    for page in pages:
        page.wait_for_load_state("load", timeout=120_000)
        page.wait_for_function("() => ['left', 'right', 'overview'].every("
                               "c => (window.cambioViewer?.frames[c] || 0) > 0)",
                               timeout=120_000)
    return pages


_HELLOS: dict[int, tuple[float, dict]] = {}  # id(page) -> its first hello and when it came


def _keep_hello(page: object, ws: object) -> None:
    def frame(payload: str | bytes) -> None:
        if isinstance(payload, str) and id(page) not in _HELLOS:
            msg = json.loads(payload)
            if msg.get("type") == "hello":
                _HELLOS[id(page)] = (time.time(), msg)
    ws.on("framereceived", frame)


def first_hello(page: object) -> tuple[float, dict]:
    """The first ``hello`` a page opened by :func:`open_viewers` received (what the viewer node
    sends a new browser: the plots' history) and when (s, the machine's clock)."""
    return _HELLOS[id(page)]


def stalled_socket(port: int) -> socket.socket:
    """A WebSocket client that completes its handshake and then never reads."""
    sock = socket.create_connection(("127.0.0.1", port))
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                  "Sec-WebSocket-Version: 13\r\n\r\n").encode())
    return sock
