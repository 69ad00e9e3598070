"""Wait, inside a graph's network, until every agent of a group but SPEAKER fixates SPEAKER's
face: ``python -m tests.support.group_watch SPEAKER TIMEOUT_S`` (the graph from
``$CAMBIO_MASTER``, keys from ``$CAMBIO_KEYS``).

Every agent's last gaze state must be fixated, name SPEAKER as its object, and put its fixation
within 0.15 m of SPEAKER's face as the latest ``/env/scene`` gives it (the avatars at their
joints; the main agent is the avatar with id SELF_ID, its gaze on ``/gaze/state``). Prints a
JSON line ``{listener: metres from the face}`` and exits 0, or prints what it saw and exits 1.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from cambio import messages as m
from cambio.messages import topics
from cambio.render.scene_message import avatars
from cambio.runtime import GraphClient

FACE_TOL_M = 0.15


def main() -> int:
    speaker, timeout = sys.argv[1], float(sys.argv[2])
    latest: dict[str, m.GazeState] = {}
    with GraphClient() as c:
        c.subscribe(topics.SCENE, m.Scene)
        scene = c.wait_for(topics.SCENE, timeout=30, msg_type=m.Scene)
        main_agent = next(o.name for o in scene.objects if o.id == m.SELF_ID)
        names = [o.name for o in scene.objects if o.shape == "avatar"]
        for name in names:
            topic = topics.GAZE_STATE if name == main_agent else topics.agent_topic(
                name, topics.GAZE_STATE)
            c.subscribe(topic, m.GazeState, lambda s, name=name: latest.__setitem__(name, s))
        deadline = time.monotonic() + timeout
        off: dict[str, float] = {}
        while time.monotonic() < deadline:
            c.spin_for(0.2)
            box = c.inbox[c.topic(topics.SCENE)]
            if box:
                scene = box[-1]
                box.clear()
            byname = {av.name: av for av in avatars(scene)}
            face = byname[speaker].face_point(byname[speaker].joints)
            off = {n: float(np.linalg.norm(np.array(s.fixation) - face))
                   for n, s in latest.items() if n != speaker and s.phase == m.Phase.FIXATED
                   and s.object == speaker and s.fixation is not None}
            if len(off) == len(names) - 1 and max(off.values()) < FACE_TOL_M:
                print(json.dumps(off))
                return 0
    print(json.dumps({"on the speaker": off, "last": {n: [s.phase, s.object]
                                                      for n, s in latest.items()}}))
    return 1


if __name__ == "__main__":
    sys.exit(main())
