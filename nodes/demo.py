"""The demo graph's nodes (``launch/demo.yaml``): tiny, but they exercise the whole runtime.

- ``demo_counter`` publishes ``/demo/count`` (Count) at ``rate_hz``.
- ``demo_array`` publishes ``/demo/array`` (Array, a ``shape`` uint8 image) at ``rate_hz``.
- ``demo_listener`` subscribes to both (the array latest-only) and to ``/demo/say``; it logs
  what it is told and publishes ``/demo/heard`` (Count: how many counts it has received, with
  the last text said and the last array's checksum).
"""

from __future__ import annotations

import numpy as np

from cambio.messages import Array, Count
from cambio.runtime import KeepAll, Latest, Node, Param


class CounterTalker(Node):
    PARAMS = (
        Param("rate_hz", float, 10.0, "publish rate (Hz)", min=0.001),
        Param("text", str, "tick", "text sent with each count"),
    )

    def on_start(self) -> None:
        self.count = 0
        self.advertise("/demo/count", Count)
        self.timer(self.params["rate_hz"], self.tick)

    def tick(self) -> None:
        self.count += 1
        self.publish("/demo/count", Count(value=self.count, text=self.params["text"]))


class ArrayTalker(Node):
    PARAMS = (
        Param("rate_hz", float, 10.0, "publish rate (Hz)", min=0.001),
        Param("shape", list, [256, 256, 3], "array shape (uint8)"),
    )

    def on_start(self) -> None:
        shape = tuple(int(n) for n in self.params["shape"])
        self.frame = np.arange(int(np.prod(shape)), dtype=np.uint32).astype(np.uint8).reshape(shape)
        self.index = 0
        self.advertise("/demo/array", Array)
        self.timer(self.params["rate_hz"], self.tick)

    def tick(self) -> None:
        self.index += 1
        self.frame.flat[0] = self.index % 256
        self.publish("/demo/array", Array(data=self.frame))


class Listener(Node):
    PARAMS = (Param("report_hz", float, 5.0, "rate of /demo/heard (Hz)", min=0.001),)

    def on_start(self) -> None:
        self.heard = 0
        self.said = ""
        self.checksum = 0
        self.subscribe("/demo/count", Count, self.on_count, queue=KeepAll())
        self.subscribe("/demo/array", Array, self.on_array, queue=Latest(1))
        self.subscribe("/demo/say", Count, self.on_say, queue=KeepAll())
        self.advertise("/demo/heard", Count)
        self.timer(self.params["report_hz"], self.report)

    def on_count(self, msg: Count) -> None:
        self.heard += 1

    def on_array(self, msg: Array) -> None:
        self.checksum = int(msg.data.sum(dtype=np.uint64))

    def on_say(self, msg: Count) -> None:
        self.said = msg.text
        self.log.info("told %r (%d)", msg.text, msg.value)

    def report(self) -> None:
        self.publish("/demo/heard", Count(value=self.heard, text=f"{self.said}|{self.checksum}"))
