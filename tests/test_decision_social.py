"""Social attention on a simulated clock (cambio.decision.social, decision mode social):
listeners look at the speaker, the speaker at its listeners in turn, and in silence mutual
gaze and joint attention never lock two participants onto each other."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from cambio import messages as m
from cambio.decision.core import AvatarJoints
from cambio.decision.social import (
    Look,
    SocialGaze,
    SocialInputs,
    SocialTiming,
    look_of_gaze,
    named,
)
from cambio.kinematics import JOINT_NAMES, HeadDescription, body_pose, eye_axes, tilt_pose
from cambio.messages import topics
from cambio.render.scene_message import scene_message
from tests.test_decision_core import BODY, DT, MEETING, PARTICIPANTS, Sim, requests

TIMING = SocialTiming()
NAMES = ["agent", "alice", "bob", "carol"]


def run_group(names: list[str], speaker_at, seconds: float, timing: SocialTiming = TIMING
              ) -> list[dict[str, Look]]:
    """Every participant's look at each tick of ``seconds``, each seeing the others' looks of
    the tick before; ``speaker_at(t)``: who speaks at t (s)."""
    gazes = {n: SocialGaze(n, timing) for n in names}
    looks: dict[str, Look] = {n: Look() for n in names}
    history = []
    for i in range(round(seconds / DT)):
        t = i * DT
        seen = SocialInputs(speaker_at(t), names, dict(looks), away=(1.0, 0.0, -0.3))
        looks = {n: g.choose(t, seen) for n, g in gazes.items()}
        history.append(looks)
    return history


def share(history: list[dict[str, Look]], who: str, on: str) -> float:
    return sum(h[who].name == on for h in history) / len(history)


def test_listeners_look_at_the_speaker_and_glance_where_the_speaker_looks() -> None:
    history = run_group(NAMES, lambda t: "bob", 60.0)
    for listener in ("agent", "alice", "carol"):
        on_speaker = share(history, listener, "bob")
        faces = sum(bool(h[listener].name) for h in history) / len(history)
        # 3 s on the speaker, 0.4 s glances: 88 % of the time on faces (Vertegaal et al. 2001)
        assert on_speaker / faces == pytest.approx(3.0 / 3.4, abs=0.02), listener
    for before, now in itertools.pairwise(history):  # a glance: where bob looks, or another
        glance = now["alice"]
        if glance.name == "bob":
            continue
        assert glance.name not in ("", "alice"), glance
        if before["bob"].name not in ("alice", ""):
            assert (glance.name, glance.why) == (before["bob"].name, "joint")


def test_the_speaker_looks_at_each_listener_in_turn_for_address_s() -> None:
    history = run_group(NAMES, lambda t: "agent", 3 * TIMING.address_s * 2)
    turns = [name for name, _ in itertools.groupby(h["agent"].name for h in history)]
    assert turns == ["alice", "bob", "carol"] * 2
    for listener in ("alice", "bob", "carol"):
        assert share(history, "agent", listener) == pytest.approx(1 / 3, abs=0.02)


def test_a_new_speaker_is_looked_at_at_once() -> None:
    history = run_group(NAMES, lambda t: "bob" if t < 5.0 else "carol", 6.0)
    i = round(5.0 / DT)
    for listener in ("agent", "alice", "bob"):
        assert history[i][listener].name == "carol", listener
    assert history[i]["carol"].why == "addressing"


def test_in_silence_mutual_gaze_comes_first_then_joint_attention() -> None:
    me = SocialGaze("agent")
    look = me.choose(0.0, SocialInputs("", NAMES, {"alice": Look(name="agent"),
                                                   "bob": Look(point=(1.0, 0.2, -0.3))}))
    assert (look.name, look.why) == ("alice", "mutual")
    other = SocialGaze("carol")
    look = other.choose(0.0, SocialInputs("", NAMES, {"bob": Look(point=(1.0, 0.2, -0.3))}))
    assert look.point == (1.0, 0.2, -0.3) and (look.why, look.following) == ("joint", "bob")


@pytest.mark.parametrize("names", [NAMES[:2], NAMES[:3], NAMES])
def test_in_silence_no_target_holds_longer_than_the_bound_and_nobody_locks(names) -> None:
    history = run_group(names, lambda t: "", 120.0)
    for who in names:
        runs = [(key, len(list(group))) for key, group in
                itertools.groupby(h[who].key() for h in history)]
        longest = max(n for _, n in runs) * DT
        assert longest <= TIMING.max_on_target_s + DT + 1e-6, (who, longest)
        assert len(runs) >= 120.0 / (TIMING.max_on_target_s + TIMING.refractory_s), who
    for a, b in itertools.combinations(names, 2):  # mutual gaze: held at most the bound
        mutual = [h[a].name == b and h[b].name == a for h in history]
        longest = max((len(list(g)) for v, g in itertools.groupby(mutual) if v), default=0)
        assert longest * DT <= TIMING.max_on_target_s + DT + 1e-6, (a, b)


def test_a_target_left_is_taken_again_within_the_refractory_time_only_when_all_are() -> None:
    names = NAMES[:3]
    history = run_group(names, lambda t: "", 60.0)
    for who in names:
        targets = {n for n in names if n != who} | {Look(point=(1.0, 0.0, -0.3)).key()}
        left: dict[str, float] = {}
        previous = history[0][who].key()
        for i, h in enumerate(history[1:], start=1):
            key, now = h[who].key(), i * DT
            if key == previous:
                continue
            left[previous] = now
            if now - left.get(key, -1e9) < TIMING.refractory_s - 1e-9:  # taken back early:
                others = targets - {key, previous}  # only when every other one was left
                assert all(now - left.get(k, -1e9) < TIMING.refractory_s for k in others), (
                    who, key, now, left)
            previous = key


def test_in_silence_a_look_is_held_at_least_the_shortest_look() -> None:
    history = run_group(NAMES, lambda t: "", 60.0)
    for who in NAMES:
        runs = [len(list(group)) for _, group in itertools.groupby(h[who].key() for h in history)]
        assert min(runs[:-1]) * DT >= TIMING.min_on_target_s - 1e-6, (who, runs)


def test_bad_timings_are_refused_naming_the_field() -> None:
    with pytest.raises(ValueError, match="listen_s: expected seconds > 0"):
        SocialTiming(listen_s=0.0)
    with pytest.raises(ValueError, match="glance_s"):
        SocialTiming(glance_s=float("nan"))


def test_an_agents_look_comes_from_its_gaze_state() -> None:
    fixated = m.GazeState(phase="fixated", object="bob", fixation=[2.0, 0.0, 0.1])
    assert look_of_gaze(fixated, NAMES) == Look(name="bob")
    table = m.GazeState(phase="fixated", object="table", fixation=[1.0, 0.0, -0.3])
    assert look_of_gaze(table, NAMES) == Look(point=(1.0, 0.0, -0.3))
    moving = m.GazeState(phase="saccade", target=[1.0, 0.5, 0.0])
    assert look_of_gaze(moving, NAMES) == Look(point=(1.0, 0.5, 0.0))
    assert look_of_gaze(m.GazeState(phase="idle"), NAMES).empty


# --- the decision mode ---------------------------------------------------------------------


def speak(sim: Sim, name: str) -> None:
    sim.core.on_speaker(m.Speaker(name=name, since=sim.now))


def eyes_on(av_name: str, joints: dict[str, float], point: np.ndarray) -> float:
    """The larger angle (deg) between a participant's eye axes and ``point``."""
    av = MEETING.avatar(av_name)
    worst = 0.0
    for centre, axis in eye_axes(av.head, joints, av.base).values():
        to = (point - centre) / np.linalg.norm(point - centre)
        worst = max(worst, float(np.degrees(np.arccos(np.clip(axis @ to, -1.0, 1.0)))))
    return worst


def agent_face_of(sim: Sim) -> np.ndarray:
    """The agent's face as the test computes it: its head at rest on the body at BODY."""
    return tilt_pose(HeadDescription(), dict.fromkeys(JOINT_NAMES, 0.0), body_pose(*BODY))[:3, 3]


def test_social_mode_looks_at_the_speaker_and_turns_the_others_to_him() -> None:
    sim = Sim("social")
    sim.run(2.0)
    speak(sim, "bob")
    out = sim.until(lambda o: isinstance(o, m.AttentionRequest) and o.object == "bob", 0.5)
    [req] = [r for r in requests(out) if r.object == "bob"]
    assert req.kind == "object"
    sim.answer(req)
    sim.run(1.0)  # within the first listen_s nobody glances away
    bob = MEETING.avatar("bob")
    face = bob.face_point(sim.joints["bob"])
    for listener in ("alice", "carol"):
        assert eyes_on(listener, sim.joints[listener], face) < 0.5, listener
    assert sim.core.mode.own.look.name == "bob"


def test_social_mode_speaking_addresses_each_participant_in_turn() -> None:
    sim = Sim("social")
    sim.run(2.0)
    speak(sim, "agent")
    looks, out = [], []
    for _ in range(round(3 * TIMING.address_s / DT) - 1):
        out += sim.tick()
        looks.append(sim.core.mode.own.look.name)
    assert [name for name, _ in itertools.groupby(looks)] == ["alice", "bob", "carol"]
    asked = [r.object for r in requests(out)]
    assert asked[-2:] == ["bob", "carol"] and set(asked) <= {"alice", "bob", "carol"}
    face = sim.core.mode.own  # the listeners turned to the speaking agent
    assert face.me == "agent"
    agent_face = agent_face_of(sim)
    for listener in PARTICIPANTS:
        assert eyes_on(listener, sim.joints[listener], agent_face) < 0.5, listener
    assert {o.avatar for o in out if isinstance(o, AvatarJoints)} <= set(PARTICIPANTS)


def test_social_mode_asks_again_after_a_failed_look_and_not_after_a_fixation() -> None:
    sim = Sim("social")
    sim.run(2.0)
    speak(sim, "bob")
    [req] = [r for r in requests(sim.until(
        lambda o: isinstance(o, m.AttentionRequest) and o.object == "bob", 0.5))
        if r.object == "bob"]
    sim.answer(req, phase="unreachable")
    again = requests(sim.run(sim.params["dwell_s"] + 2 * DT))
    assert [r.object for r in again] == ["bob"]
    sim.answer(again[0])
    assert requests(sim.run(1.0)) == []  # fixated: it keeps looking, nothing new to ask


# --- agents of a group ---------------------------------------------------------------------


def agents_sim(me: str) -> Sim:
    """The social mode of agent ``me`` of a group: the scene has the main agent in it (as
    the environment publishes it with agents), and nobody is moved by this core."""
    sim = Sim("social", agents=True, agent_name=me)
    agent = dataclasses.replace(MEETING.avatars[0], name="agent", base=body_pose(*BODY),
                                joints=dict.fromkeys(JOINT_NAMES, 0.0))
    sim.core.on_scene(scene_message(MEETING, sim.joints, sim.revision, 1, agent))
    seat = MEETING.avatar(me).base  # where the environment seats it: its body's odometry
    sim.core.on_odometry(m.BodyOdometry(header=m.Header(stamp=sim.now), x=seat[0, 3],
                                        y=seat[1, 3], yaw=np.arctan2(seat[1, 0], seat[0, 0])),
                         sim.now)
    return sim


def test_an_agent_of_a_group_moves_nobody_and_reads_the_others_gazes() -> None:
    sim = agents_sim("bob")
    mode = sim.core.mode
    assert sorted(av.name for av in mode.participants) == ["agent", "alice", "carol"]
    assert sim.core.peers() == {"agent": "//gaze/state", "alice": "//alice/gaze/state",
                                "carol": "//carol/gaze/state"}
    assert sim.core.advertises() == []
    out = sim.run(2.0)
    assert not [o for o in out if isinstance(o, AvatarJoints)]
    # mutual gaze: carol fixates bob's face, without naming it (a world request): bob looks back
    bob = MEETING.avatar("bob")
    face = bob.face_point(sim.joints["bob"])
    sim.core.on_peer_gaze("carol", m.GazeState(phase="fixated", fixation=list(face + 0.05)))
    sim.run(TIMING.max_on_target_s + 0.1)
    assert mode.own.look == Look(name="carol", why="mutual")
    # a name that is no other participant (bob's own, a stranger's) is not read
    sim.core.on_peer_gaze("bob", m.GazeState(phase="fixated", object="alice"))
    sim.core.on_peer_gaze("zed", m.GazeState(phase="fixated", object="alice"))
    assert set(mode.seen) == {"carol"}


def test_the_social_mode_reads_no_features_and_a_recognizing_mode_does() -> None:
    """Social attention recognizes nobody: its decision node does not subscribe to features,
    so that perception computes none (a group's agents); meeting mode recognizes faces."""
    social = agents_sim("bob").core
    assert social.mode.recognition() is None
    assert topics.FEATURES not in social.follows()
    assert topics.FEATURES in Sim("meeting").core.follows()


def test_the_listeners_of_a_group_follow_the_speakers_published_gaze() -> None:
    sim = agents_sim("alice")
    speak(sim, "bob")
    sim.run(0.2)
    assert sim.core.mode.own.look == Look(name="bob", why="speaker")
    sim.core.on_peer_gaze("bob", m.GazeState(phase="fixated", object="carol"))
    sim.run(TIMING.listen_s)  # the glance: where the speaker looks
    assert sim.core.mode.own.look == Look(name="carol", why="joint", following="bob")


def test_a_point_near_a_face_is_a_look_at_that_face() -> None:
    faces = {"bob": (2.0, 0.0, 0.1), "carol": (1.0, -1.0, 0.1)}
    assert named(Look(point=(2.05, 0.05, 0.1), why="joint"), faces) == Look(name="bob",
                                                                            why="joint")
    away = Look(point=(1.0, 0.0, -0.3))
    assert named(away, faces) == away
    assert named(Look(name="carol"), faces) == Look(name="carol")
