"""The decision node: where to look next.

Modes (parameter ``mode``):

- ``idle``: asks for nothing; the head looks where users send it (``cambio look``).
- ``scan``: looks at each object of the scene in turn (names from ``/env/scene``, in order,
  leaving out planes: floors and walls are not things to look at), forever.
- ``sequence``: looks at the objects named in ``sequence`` in turn, forever.

After a request, the node waits for its answer on ``/gaze/state`` (fixated, unreachable,
no_surface, invalid or fault), then dwells ``dwell_s`` seconds before the next; a request that gets no
answer within ``timeout_s`` is abandoned and the sequence goes on.

Subscribes ``/env/scene`` (Scene), ``/gaze/state`` (GazeState); publishes
``/attention/request`` (AttentionRequest of kind ``object``).
"""

from __future__ import annotations

import random
import time

from cambio import messages as m
from cambio.messages import topics
from cambio.runtime import KeepAll, Latest, Node, Param

FINAL_PHASES = frozenset({"fixated", "unreachable", "no_surface", "invalid", "fault"})


class DecisionNode(Node):
    PARAMS = (
        Param("mode", str, "scan", "what to look at", choices=("idle", "scan", "sequence")),
        Param("sequence", list, [], "object names for mode sequence"),
        Param("dwell_s", float, 1.5, "seconds to keep looking after a fixation", min=0.0),
        Param("timeout_s", float, 5.0, "seconds to wait for a request's answer", min=0.1),
        Param("rate_hz", float, 20.0, "decision rate (Hz)", min=0.1),
    )

    def on_start(self) -> None:
        self.scene_objects: list[str] = []
        self.index = -1
        self.current = ""
        # request ids are shared with other requesters (cambio look): start somewhere random
        self.request_id = random.randrange(1 << 30)
        self.waiting_since: float | None = None
        self.next_at = time.monotonic() + 1.0  # let the graph come up
        self.subscribe(topics.SCENE, m.Scene, self.on_scene, queue=Latest(1))
        self.subscribe(topics.GAZE_STATE, m.GazeState, self.on_state, queue=KeepAll())
        self.advertise(topics.ATTENTION_REQUEST, m.AttentionRequest)
        self.timer(self.params["rate_hz"], self.tick)

    def on_scene(self, msg: m.Scene) -> None:
        self.scene_objects = [o.name for o in msg.objects if o.shape != "plane"]

    def on_state(self, msg: m.GazeState) -> None:
        if self.waiting_since is None or msg.request_id != self.request_id:
            return
        if msg.phase in FINAL_PHASES:
            self.log.info("%s: %s%s", self.current, msg.phase, f" ({msg.reason})" if msg.reason
                          else "")
            self.waiting_since = None
            self.next_at = time.monotonic() + self.params["dwell_s"]

    def targets(self) -> list[str]:
        mode = self.params["mode"]
        if mode == "scan":
            return self.scene_objects
        if mode == "sequence":
            return [str(name) for name in self.params["sequence"]]
        return []

    def tick(self) -> None:
        now = time.monotonic()
        if self.waiting_since is not None:
            if now - self.waiting_since < self.params["timeout_s"]:
                return
            self.log.warning("%s: no answer within %.1f s, moving on", self.current,
                             self.params["timeout_s"])
            self.waiting_since = None
        targets = self.targets()
        if now < self.next_at or not targets:
            return
        self.index = (self.index + 1) % len(targets)
        self.current = targets[self.index]
        self.request_id += 1
        self.publish(topics.ATTENTION_REQUEST, m.AttentionRequest(
            kind="object", object=self.current, request_id=self.request_id))
        self.waiting_since = now
