"""The camera node run in the test process, its sources replaced by the test's own (a stand-in
for ``cambio.cameras.sources.open_source``), against a registry of its own and the footage's
calibration: what the in-process camera tests share."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from cambio import messages as m
from cambio.messages import topics
from cambio.runtime import GraphClient, Registry
from cambio.scenario.graph import free_endpoint

from . import footage


@contextlib.contextmanager
def camera_node(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, open_source: Callable,
                **params: object) -> Iterator[tuple[object, str]]:
    """A started camera node whose sources ``open_source(spec, *args)`` makes, with the
    footage's calibration and ``params``; yields the node and its registry's endpoint."""
    from cambio.nodes import camera as camera_nodes

    monkeypatch.setattr(camera_nodes, "open_source", open_source)
    calibration = tmp_path / "stereo.yaml"
    footage.calibration().save(calibration)
    master = free_endpoint()
    registry = Registry(master)
    registry.start()
    node = camera_nodes.CameraNode("camera", master=master, params={
        "left": "0", "right": "1", "calibration": str(calibration), **params})
    try:
        node.start()
        yield node, master
    finally:
        node.close()
        registry.stop()


def spin_with_joints(node, client: GraphClient, done: Callable[[], bool],
                     timeout_s: float) -> None:
    """Spin ``node`` and ``client`` (which publishes zero joint states meanwhile) until
    ``done()`` or ``timeout_s`` has passed."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not done():
        client.publish(topics.JOINT_STATES, m.JointState(
            header=m.Header(stamp=time.time()), name=list(m.JOINT_NAMES),
            position=[0.0] * 5, velocity=[0.0] * 5))
        node.spin_once(0.005)
        client.spin_once(0.005)
