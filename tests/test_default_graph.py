"""The main job: the default graph (environment, perception, control, decision) in real
processes, with the sim backend and the default scene."""

from __future__ import annotations

from cambio import messages as m
from cambio.runtime import GraphClient
from tests.support.graph import launched


def test_default_graph_scans_the_scene_and_fixates_each_object() -> None:
    with launched("default", {"rate_hz": 15}) as graph:
        graph.wait_for_nodes({"environment", "perception", "control", "decision"}, timeout=30)
        with GraphClient(master=graph.master) as c:
            scene = c.wait_for("/env/scene", timeout=20, msg_type=m.Scene)
            lookable = {o.name for o in scene.objects if o.shape != "plane"}
            fixated: set[int] = set()
            while len(fixated) < 3:
                state = c.wait_for("/gaze/state", lambda s: s.phase == "fixated", timeout=20)
                fixated.add(state.request_id)
                assert max(state.eye_error.values()) < 0.002  # rad, about 0.1°
        looked_at = {match.group(1) for match in
                     graph.wait_for_output(r"\[decision\].* decision: (\w+): fixated", count=3)}
    assert len(lookable) >= 3
    assert len(looked_at) == 3 and looked_at <= lookable
