"""One row per step of the thesis' tables: the thesis' values, the same in true degrees, the
thesis' rule replayed in its units, and cambio's runs; the rows of ``results.json``
(docs/experiments.md describes them).

True degrees: a thesis direction v (units sideways) set for a target d units in front stands
for atan(v / d); it is given here with cambio's joint names and signs (a positive pan turns
the gaze left, i.e. towards the thesis' −X; a positive tilt raises it), so it reads against
cambio's ``joints_deg`` directly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from cambio.kinematics import JOINT_NAMES, HeadDescription, eye_errors

from .run import Series, StepRun
from .scenes import head_path
from .thesis import EYE_X, NOTES, TABLES, Direction, Row, from_world, literal_rule, true_deg

EXP3_NOTE = ("The thesis gives no numbers for Fig. 6.4: the speaker turns its head and eyes "
             "to the participant in front, on its left and on its right, in that order.")


def _dirs(d: Mapping[str, Direction]) -> dict[str, list[float]]:
    return {k: [float(v.x), float(v.y)] for k, v in d.items()}


def thesis_joints_deg(dirs: Mapping[str, Direction], depth: float | None) -> dict[str, float]:
    """Table directions (units) as cambio joint angles (deg, cambio's signs) for a target
    ``depth`` units in front (None: all directions must be zero, the parallel start)."""
    def deg(v: float) -> float:
        if v == 0:
            return 0.0
        if depth is None:
            raise ValueError("a non-zero thesis direction needs the depth it was set for")
        return true_deg(v, depth)
    return {"neck_pan": -deg(dirs["neck"].x), "neck_tilt": deg(dirs["neck"].y),
            "eye_tilt": deg(dirs["left"].y), "left_eye_pan": -deg(dirs["left"].x),
            "right_eye_pan": -deg(dirs["right"].x)}


def _depths(rows: tuple[Row, ...]) -> list[tuple[float | None, float | None]]:
    """(depth the initial directions were set for, depth of this row's target) per row."""
    out: list[tuple[float | None, float | None]] = []
    last: float | None = None
    for r in rows:
        here = -r.zbuffer[2] if r.zbuffer is not None else last
        out.append((last, here))
        last = here
    return out


def _run(step: StepRun) -> dict[str, Any]:
    r = step.result
    return {"status": r.status, "reason": r.reason, "moved": list(step.order),
            "joints_deg": {n: round(math.degrees(r.joints[n]), 4) for n in JOINT_NAMES},
            "eye_error_deg": r.eye_error_deg, "settle_time_s": r.settle_time_s,
            "target_world": r.target_world, "time_s": step.outcome_s,
            "disparity_steps": step.disparity_steps}


def against(run: dict[str, Any], head: HeadDescription, truth: list[float] | None
            ) -> dict[str, Any]:
    """How far a run's final pose is from the Z-buffer's point ``truth`` (m): each eye's
    angle to it (deg) and the distance (mm) of the run's own target from it."""
    if truth is None:
        return {"error_vs_zbuffer_deg": None, "target_offset_mm": None}
    q = np.radians([run["joints_deg"][n] for n in JOINT_NAMES])
    err = {e: round(math.degrees(v), 4) for e, v in eye_errors(head, q, np.array(truth)).items()}
    own = run["target_world"]
    offset = None if own is None else round(1000 * float(np.linalg.norm(
        np.subtract(own, truth))), 2)
    return {"error_vs_zbuffer_deg": err, "target_offset_mm": offset}


def experiment_rows(experiment: str, series: Mapping[str, Series]) -> list[dict[str, Any]]:
    """The rows of one experiment from its series by mode (``exact`` fills the row's own
    ``status``/``moved``/``joints_deg`` when it ran, else the first mode given)."""
    main = series.get("exact") or next(iter(series.values()))
    head = HeadDescription.load(head_path())
    rows = []
    table = TABLES.get(experiment)
    literal_state: tuple[Direction, dict[str, Direction] | None] = (Direction(0.0, 0.0), None)
    for i, step in enumerate(main.steps):
        run = _run(step)
        row: dict[str, Any] = {"step": step.step, "target": step.target, **run,
                               "runs": {mode: _run(s.steps[i]) for mode, s in series.items()}}
        zbuffer = row["runs"].get("exact", row["runs"].get("literal", run))["target_world"]
        if "disparity" in row["runs"]:
            row["runs"]["disparity"].update(against(row["runs"]["disparity"], head, zbuffer))
        if run["target_world"] is not None:
            row["target_thesis_units"] = [round(float(v), 2) for v in from_world(
                run["target_world"])]
        if table is not None:
            t = table[i]
            initial_depth, depth = _depths(table)[i]
            rule = literal_rule(t.zbuffer, *literal_state)
            literal_state = (rule.final["neck"], {e: rule.final[e] for e in EYE_X})
            row["thesis"] = {"screen": list(t.screen), "zbuffer": None if t.zbuffer is None
                             else list(t.zbuffer), "initial": _dirs(t.initial),
                             "final": _dirs(t.final)}
            row["thesis_deg"] = {"initial": _round(thesis_joints_deg(t.initial, initial_depth)),
                                 "final": _round(thesis_joints_deg(t.final, depth))}
            row["literal_rule"] = {"final": _dirs(rule.final), "moved": list(rule.moved),
                                   "final_deg": _round(thesis_joints_deg(rule.final, depth))}
            row["note"] = NOTES.get((experiment, t.step), "")
        else:
            row["note"] = EXP3_NOTE if i == 0 else ""
        rows.append(row)
    return rows


def _round(d: Mapping[str, float]) -> dict[str, float]:
    return {k: round(float(v), 2) for k, v in d.items()}


def results_json(rows_by_experiment: Mapping[str, list[dict]]) -> dict[str, Any]:
    """``{"experiments": {"1": [row, ...], ...}}``, the whole of ``results.json``."""
    return {"experiments": {k: v for k, v in rows_by_experiment.items()}}


def csv_lines(rows_by_experiment: Mapping[str, list[dict]]) -> list[list[Any]]:
    """One line per (experiment, step, mode): status, moved order, joints (deg), per-eye
    error (deg), settle time (s), time to the outcome (s), disparity steps; header first."""
    header = ["experiment", "step", "mode", "status", "moved", *(f"{n}_deg" for n in JOINT_NAMES),
              "error_left_deg", "error_right_deg", "settle_time_s", "time_s", "disparity_steps"]
    out: list[list[Any]] = [header]
    for exp, rows in rows_by_experiment.items():
        for row in rows:
            for mode, run in row["runs"].items():
                err = run["eye_error_deg"] or {}
                out.append([exp, row["step"], mode, run["status"], " ".join(run["moved"]),
                            *(run["joints_deg"][n] for n in JOINT_NAMES),
                            _num(err.get("left")), _num(err.get("right")),
                            run["settle_time_s"], run["time_s"], run["disparity_steps"]])
    return out


def _num(v: float | None) -> float | str:
    return "" if v is None else float(np.round(v, 5))
