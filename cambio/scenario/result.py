"""What happened to each target of a scenario, and the JSON written for a run (DESIGN §10)."""

from __future__ import annotations

import dataclasses
from typing import Any


@dataclasses.dataclass(frozen=True)
class TargetResult:
    """The outcome of one target.

    ``status`` is a final gaze phase (fixated, unreachable, no_surface, invalid, fault,
    preempted) or ``timeout``; ``target_world`` the point looked at (m, world frame) or None;
    ``joints`` the joint positions after settling (name -> rad); ``eye_error_deg`` and ``center_offset_px``
    per eye (``left``, ``right``), None without a point; ``settle_time_s`` from sending to
    fixation (None unless fixated); ``moved`` the joints that moved for this target;
    ``expect`` the status the file asked for (None: any); ``body`` the body's pose [x, y,
    yaw] (m, rad, world frame) at the end (None without odometry). A walk target's status is
    arrived, blocked, no_path or timeout."""

    target: dict
    request_id: int
    status: str
    reason: str
    target_world: list[float] | None
    joints: dict[str, float]
    eye_error_deg: dict[str, float] | None = None
    center_offset_px: dict[str, float | None] | None = None
    settle_time_s: float | None = None
    moved: list[str] = dataclasses.field(default_factory=list)
    expect: str | None = None
    body: list[float] | None = None

    @property
    def as_expected(self) -> bool | None:
        """Whether the status is the one expected (None when nothing was expected)."""
        return None if self.expect is None else self.status == self.expect

    def to_json(self) -> dict[str, Any]:
        """The result as written in the results file (``expect`` and ``as_expected`` only
        where the target expects a status)."""
        out: dict[str, Any] = {
            "target": self.target, "request_id": self.request_id, "status": self.status,
            "reason": self.reason, "target_world": self.target_world, "joints": self.joints,
            "eye_error_deg": self.eye_error_deg, "center_offset_px": self.center_offset_px,
            "settle_time_s": self.settle_time_s, "moved": self.moved, "body": self.body,
        }
        if self.expect is not None:
            out["expect"] = self.expect
            out["as_expected"] = self.as_expected
        return out

    def __getitem__(self, key: str) -> Any:
        """A field by its JSON name, as read from a results file (KeyError if absent)."""
        return self.to_json()[key]


@dataclasses.dataclass(frozen=True)
class RunResult:
    """A scenario run: the file, the launch file, the results in target order and, for a run
    that stopped before its last target, why (the first line of the error)."""

    scenario: str
    launch: str
    results: list[TargetResult]
    aborted: str | None = None

    @property
    def failed(self) -> list[int]:
        """The 1-based indices of the targets that did not end as expected."""
        return [i + 1 for i, r in enumerate(self.results) if r.as_expected is False]

    def to_json(self) -> dict[str, Any]:
        """``{"scenario", "launch", "results"}``, plus ``"aborted"`` for a run cut short."""
        out: dict[str, Any] = {"scenario": self.scenario, "launch": self.launch,
                               "results": [r.to_json() for r in self.results]}
        if self.aborted is not None:
            out["aborted"] = self.aborted
        return out
