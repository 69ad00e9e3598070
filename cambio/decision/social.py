"""Social attention (decision mode ``social``): where a participant of a meeting looks, from
who speaks and where the others look. Pure: time passed in (s), looks out.

One :class:`SocialGaze` per participant (the agent's own, and one per participant the
decision node moves). Its rules (docs/decision.md, "Social attention"):

- **Speaking**: each listener in turn, :attr:`SocialTiming.address_s` each (the speaker of
  the thesis' experiment 3, §6.3).
- **Listening**: the speaker for :attr:`SocialTiming.listen_s`, then a glance of
  :attr:`SocialTiming.glance_s` at whom the speaker looks at (joint attention with the
  speaker; another listener when the speaker looks at this one, or at nobody known), and
  back. With the defaults 88 % of the time on faces is on the speaker, as Vertegaal et al.
  2001 measured in four-person conversations (the person looked at is the one listened to
  with p = 88 %).
- **Nobody speaking**: mutual gaze (look back at whoever looks at this participant), else
  joint attention (look at what another looks at), else the next participant in turn, else
  away (:attr:`SocialInputs.away`, the middle of the table). Never longer than
  :attr:`SocialTiming.max_on_target_s` on one target (and at least
  :attr:`SocialTiming.min_on_target_s`, so a followed gaze that moves on is not chased from
  tick to tick), and not back to a target left less than :attr:`SocialTiming.refractory_s` ago
  while another is free: so two participants who follow each other's gaze never lock onto
  each other.

What the others look at comes in as :class:`Look` values: for an agent, from its published
gaze state (:func:`look_of_gaze`), for a participant the decision node moves, from its own
:class:`SocialGaze`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from cambio import messages as m

POINT_TOLERANCE_M = 0.1
"""Two looks at world points this close are one target (m): a followed gaze drifts."""


@dataclasses.dataclass(frozen=True)
class Look:
    """What a participant looks at: another participant's face (``name``), or a world point
    (``point``, m, world frame), or nothing (neither). ``why``: the rule that chose it
    (``addressing``, ``speaker``, ``glance``, ``mutual``, ``joint``, ``turn``, ``away``);
    ``following``: for ``joint``, whose gaze it follows."""

    name: str = ""
    point: tuple[float, float, float] | None = None
    why: str = ""
    following: str = ""

    @property
    def empty(self) -> bool:
        return not self.name and self.point is None

    def key(self) -> str:
        """The target's identity: the name, or the point on a :data:`POINT_TOLERANCE_M`
        grid."""
        if self.name or self.point is None:
            return self.name
        return "@" + ",".join(str(round(c / POINT_TOLERANCE_M)) for c in self.point)

    def same_target(self, other: Look | None) -> bool:
        if other is None:
            return self.empty
        if self.point is not None and other.point is not None:
            return math.dist(self.point, other.point) <= POINT_TOLERANCE_M
        return self.name == other.name and self.point is None and other.point is None


@dataclasses.dataclass(frozen=True)
class SocialTiming:
    """The rules' durations (s); docs/decision.md gives each one's source."""

    address_s: float = 2.0
    listen_s: float = 3.0
    glance_s: float = 0.4
    max_on_target_s: float = 3.0
    min_on_target_s: float = 0.5
    refractory_s: float = 4.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"social timing {f.name}: expected seconds > 0, got {value!r}")


@dataclasses.dataclass(frozen=True)
class SocialInputs:
    """What a participant knows at one instant: ``speaker`` (``""``: nobody),
    ``participants`` (every name, itself included, in the scene's order), ``gazes`` (what
    each other participant looks at, by name; missing: not known) and ``away`` (where to look
    when no one is to be looked at: a world point, m, or None)."""

    speaker: str
    participants: Sequence[str]
    gazes: Mapping[str, Look]
    away: tuple[float, float, float] | None = None


class SocialGaze:
    """One participant's social attention (module docstring). ``me``: its name."""

    def __init__(self, me: str, timing: SocialTiming | None = None) -> None:
        self.me = me
        self.timing = timing or SocialTiming()
        self.look = Look()
        self.since = 0.0  # when the current look began (s)
        self.left: dict[str, float] = {}  # target key -> when it was last left (s)
        self.floor: tuple[str, float] = ("", 0.0)  # the speaker, and since when (s)

    def choose(self, now: float, seen: SocialInputs) -> Look:
        """What to look at at ``now`` (s); the same :class:`Look` while its target holds."""
        if seen.speaker != self.floor[0]:
            self.floor = (seen.speaker, now)
        others = [p for p in seen.participants if p != self.me]
        held = now - self.floor[1]
        if seen.speaker == self.me:
            new = self._addressing(others, held)
        elif seen.speaker in others:
            new = self._listening(seen, others, held)
        else:
            new = self._silent(seen, others, now)
        return self._take(new, now)

    # --- the rules -------------------------------------------------------------------------

    def _addressing(self, others: list[str], held: float) -> Look:
        if not others:
            return Look()
        return Look(name=others[int(held // self.timing.address_s) % len(others)],
                    why="addressing")

    def _listening(self, seen: SocialInputs, others: list[str], held: float) -> Look:
        t = self.timing
        cycle = t.listen_s + t.glance_s
        if held % cycle < t.listen_s:
            return Look(name=seen.speaker, why="speaker")
        theirs = seen.gazes.get(seen.speaker, Look())
        if theirs.name and theirs.name not in (self.me, seen.speaker):
            return Look(name=theirs.name, why="joint", following=seen.speaker)
        if theirs.point is not None:
            return Look(point=theirs.point, why="joint", following=seen.speaker)
        listeners = [o for o in others if o != seen.speaker]
        if not listeners:
            return Look(name=seen.speaker, why="speaker")
        return Look(name=listeners[int(held // cycle) % len(listeners)], why="glance")

    def _silent(self, seen: SocialInputs, others: list[str], now: float) -> Look:
        held = now - self.since
        if not self.look.empty and (held < self.timing.min_on_target_s or (
                self._still_holds(self.look, seen) and held < self.timing.max_on_target_s)):
            return self.look
        current = self.look.key()

        def free(look: Look) -> bool:
            key = look.key()
            return key != current and now - self.left.get(key, -math.inf) >= self.timing.refractory_s

        for name in others:
            look = Look(name=name, why="mutual")
            if seen.gazes.get(name, Look()).name == self.me and free(look):
                return look
        for name in others:
            theirs = seen.gazes.get(name, Look())
            look = Look(name=theirs.name, point=theirs.point, why="joint", following=name)
            if not theirs.empty and theirs.name != self.me and free(look):
                return look
        start = others.index(self.look.name) + 1 if self.look.name in others else 0
        turns = [Look(name=name, why="turn") for name in others[start:] + others[:start]]
        if seen.away is not None:
            turns.append(Look(point=seen.away, why="away"))
        for look in turns:
            if free(look):
                return look
        # every other target was left too recently (two participants): the one left longest ago
        others_left = [look for look in turns if look.key() != current]
        if not others_left:
            return self.look
        return min(others_left, key=lambda look: self.left.get(look.key(), -math.inf))

    def _still_holds(self, look: Look, seen: SocialInputs) -> bool:
        """Whether the reason for ``look`` still holds (in silence)."""
        if look.name and look.name not in seen.participants:
            return False
        if look.why == "mutual":
            return seen.gazes.get(look.name, Look()).name == self.me
        if look.why == "joint":
            return look.same_target(seen.gazes.get(look.following))
        return look.why in ("turn", "away")

    def _take(self, new: Look, now: float) -> Look:
        if not new.same_target(self.look):
            if not self.look.empty:
                self.left[self.look.key()] = now
            self.since = now
        self.look = new
        return self.look


FACE_RADIUS_M = 0.15
"""A gaze at a point this close to a participant's face is a look at that participant (m):
an agent that fixates a face's surface without naming it (a world request) looks at her."""


def named(look: Look, faces: Mapping[str, Sequence[float] | np.ndarray]) -> Look:
    """``look``, as a look at the participant whose face (world point, m) its point lies
    within :data:`FACE_RADIUS_M` of; unchanged when it lies near none."""
    if look.point is None:
        return look
    near = [(math.dist(look.point, [float(x) for x in face]), name)
            for name, face in faces.items()]
    if near and min(near)[0] <= FACE_RADIUS_M:
        return Look(name=min(near)[1], why=look.why, following=look.following)
    return look


def look_of_gaze(state: m.GazeState, participants: Sequence[str]) -> Look:
    """What an agent looks at, from its gaze state: a participant when the fixated object
    names one, else the fixation point (or the target while moving), else nothing."""
    if state.object in participants:
        return Look(name=state.object)
    point = state.fixation if state.phase == m.Phase.FIXATED else state.target
    if point is not None and len(point) == 3:
        return Look(point=(float(point[0]), float(point[1]), float(point[2])))
    return Look()
