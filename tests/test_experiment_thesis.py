"""The thesis' tables, units and scenes (cambio.experiment), and the literal policy, checked
against geometry computed here."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from cambio.control.policy import ThesisLiteralPolicy, ThesisPolicy
from cambio.control.timing import TimingConfig
from cambio.experiment import scenes, thesis
from cambio.experiment.rows import thesis_joints_deg
from cambio.experiment.run import start_order
from cambio.kinematics import JOINT_NAMES, HeadDescription
from tests.support.thesis_head import eye_errors_deg

HEAD = HeadDescription.load(scenes.head_path())
U = thesis.UNIT_M
ROWS = {(exp, r.step): r for exp, rows in thesis.TABLES.items() for r in rows}


def world(p):  # thesis (X right, Y up, Z to the viewer) -> REP 103, written out again
    return np.array([-p[2], -p[0], p[1]]) * U


def test_thesis_head_is_the_thesis_geometry():
    assert HEAD.eye_y["left"] == pytest.approx(10 * U) and HEAD.eye_y["right"] == pytest.approx(-10 * U)
    assert HEAD.tilt_axis_offset == (0.0, 0.0, 0.0)
    for name, deg in (("left_eye_pan", 15), ("right_eye_pan", 15), ("eye_tilt", 10),
                      ("neck_pan", 127), ("neck_tilt", 127)):
        lim = HEAD.limits[name]
        assert (math.degrees(lim.lower), math.degrees(lim.upper)) == pytest.approx((-deg, deg))


def test_world_conversion_round_trip_and_axes():
    assert thesis.to_world((10, 0, 0)) == pytest.approx([0, -10 * U, 0])  # X right = -y
    assert thesis.to_world((0, 5, 0)) == pytest.approx([0, 0, 5 * U])  # Y up = z
    assert thesis.to_world((0, 0, -100)) == pytest.approx([100 * U, 0, 0])  # -Z = forward
    rng = np.random.default_rng(3)
    for p in rng.uniform(-1e6, 1e6, size=(50, 3)):
        assert thesis.from_world(thesis.to_world(p)) == pytest.approx(p, rel=1e-12)
    assert thesis.screen_to_pixel((0, 0)) == (0, 255)  # OpenGL's y up: bottom-left corner
    assert thesis.screen_to_pixel((255, 255)) == (255, 0)


def test_screen_points_fit_a_224_px_pinhole():
    f, res_px, res_units = thesis.fit_pinhole([r for t in thesis.TABLES.values() for r in t])
    assert f == pytest.approx(224, abs=1.5)
    assert res_px < 1.0 and res_units < 1.0
    assert thesis.fov_deg() == pytest.approx(2 * math.degrees(math.atan(128 / 224)))


@pytest.mark.parametrize("key", [("1", "VER_1"), ("2", "VER_2")])
def test_true_degrees_of_eyes_only_rows_are_the_exact_angles(key):
    """With the neck straight, a table's eye direction v at depth d is exactly atan(v/d):
    compare with the pans that fixate the Z-buffer point, computed here."""
    row = ROWS[key]
    p = world(row.zbuffer)
    converted = thesis_joints_deg(row.final, -row.zbuffer[2])
    for eye, y in (("left", 10 * U), ("right", -10 * U)):
        exact = math.degrees(math.atan2(p[1] - y, p[0]))
        assert converted[f"{eye}_eye_pan"] == pytest.approx(exact, abs=1e-9)
    assert converted["neck_pan"] == 0.0 and converted["neck_tilt"] == 0.0


@pytest.mark.parametrize("key,tol", [(("1", "VER_2"), 0.1), (("2", "VER_3"), 0.6)])
def test_true_degrees_of_neck_rows_match_geometry_to_the_units_approximation(key, tol):
    """The neck turned to DX: atan(DX/d) is the exact pan that centres the point; the eyes'
    ±10 then converge on it to within the thesis' approximation, which takes the depth d for
    the distance along the turned neck's axis: 0.06° off at a 10.6° turn, 0.5° at 24°."""
    row = ROWS[key]
    p = world(row.zbuffer)
    converted = thesis_joints_deg(row.final, -row.zbuffer[2])
    pan = math.atan2(p[1], p[0])
    assert converted["neck_pan"] == pytest.approx(math.degrees(pan), abs=1e-9)
    along = math.hypot(p[0], p[1])
    for eye, y in (("left", 10 * U), ("right", -10 * U)):
        exact = math.degrees(math.atan2(-y, along))
        assert converted[f"{eye}_eye_pan"] == pytest.approx(exact, abs=tol)
        assert abs(converted[f"{eye}_eye_pan"]) >= abs(exact)  # d < the true distance


def test_the_table_left_eye_15_is_7_degrees():
    assert thesis.true_deg(15, 122) == pytest.approx(7.01, abs=0.01)
    with pytest.raises(ValueError, match="positive depth"):
        thesis.true_deg(15, 0)


def test_rule_replay_matches_the_consistent_rows_and_not_the_noted_ones():
    for exp, rows in thesis.TABLES.items():
        neck, eyes = thesis.Direction(0, 0), None
        for r in rows:
            step = thesis.literal_rule(r.zbuffer, neck, eyes)
            same = {k: (step.final[k].x, step.final[k].y) == (r.final[k].x, r.final[k].y)
                    for k in ("left", "right", "neck")}
            if (exp, r.step) in {("1", "VER_1"), ("1", "VER_2"), ("2", "VER_1")}:
                assert all(same.values()), (exp, r.step)
            elif (exp, r.step) == ("1", "VER_3"):
                assert not same["neck"] and step.final["neck"].y == 0  # the table tilts it
            elif (exp, r.step) == ("1", "VER_4"):
                assert step.final["neck"].x == -20 and r.final["neck"].x == -23
                assert abs(r.final["left"].y) > thesis.EYE_TILT_LIMIT  # beyond the eyes' limit
            elif exp == "2":
                assert same["left"], r.step  # only the right eye's Y sign and VER_4's neck slip
                assert step.final["right"].y == step.final["left"].y
            if (exp, r.step) == ("2", "VER_4"):
                assert step.final["neck"].x == 40 and r.final["neck"].x == 45
            neck, eyes = step.final["neck"], {e: step.final[e] for e in thesis.EYE_X}
            assert (exp, r.step) in thesis.NOTES


def _ray_hit(pixel, spheres):
    """Depth (m, along x) where the screen camera's ray through ``pixel`` first meets a sphere."""
    f = 256 / 2 / math.tan(math.radians(thesis.fov_deg()) / 2)
    d = np.array([1.0, -(pixel[0] + 0.5 - 128) / f, -(pixel[1] + 0.5 - 128) / f])
    d /= np.linalg.norm(d)
    best = None
    for c, r in spheres:
        b = d @ c
        disc = b * b - (c @ c - r * r)
        if disc >= 0 and b - math.sqrt(disc) > 0:
            t = b - math.sqrt(disc)
            best = t if best is None else min(best, t)
    return None if best is None else d * best


@pytest.mark.parametrize("exp", ["1", "2"])
def test_scene_spheres_put_each_zbuffer_point_at_its_screen_pixel(exp):
    path = scenes.launch_dir() / "scenes" / f"{scenes.SCENE_NAMES[exp]}.yaml"
    data = yaml.safe_load(path.read_text())
    assert data == yaml.safe_load(yaml.safe_dump(scenes.thesis_scene(exp)))  # generated file
    spheres = [(np.array(o["position"]), o["radius"]) for o in data["objects"]]
    assert data["overview"]["position"] == [0, 0, 0] and data["overview"]["width"] == 256
    for r in thesis.TABLES[exp]:
        hit = _ray_hit(thesis.screen_to_pixel(r.screen), spheres)
        if r.zbuffer is None:
            assert hit is None  # the window's corner shows background
            continue
        got = thesis.from_world(hit)
        assert got[2] == pytest.approx(r.zbuffer[2], abs=1e-3)  # the table's depth
        assert got[:2] == pytest.approx(r.zbuffer[:2], abs=1.5)  # within the fit residual


def _plan_goal(policy, point, start):
    goal = policy.plan(HEAD, point, np.array(start, dtype=float), TimingConfig()).goal
    lower, upper = HEAD.joint_bounds()
    assert np.all(goal >= lower - 1e-12) and np.all(goal <= upper + 1e-12)
    assert max(eye_errors_deg(goal, point).values()) < 1e-6
    return goal


@pytest.mark.parametrize("key,neck_moves", [(("1", "VER_1"), False), (("1", "VER_2"), True),
                                            (("2", "VER_2"), False), (("2", "VER_3"), True)])
def test_literal_policy_moves_the_neck_where_the_rule_does(key, neck_moves):
    p = world(ROWS[key].zbuffer)
    goal = _plan_goal(ThesisLiteralPolicy(), p, np.zeros(5))
    assert bool(abs(goal[0]) > 1e-9) is neck_moves and goal[1] == 0.0
    if neck_moves:  # to the target: symmetric vergence
        assert goal[0] == pytest.approx(math.atan2(p[1], p[0]), abs=1e-9)
        assert goal[3] == pytest.approx(-goal[4], abs=1e-9)
    exact = _plan_goal(ThesisPolicy(), p, np.zeros(5))  # the true reach: the eyes alone
    assert exact[0] == 0.0 or key == ("2", "VER_3")


def test_literal_policy_vertical_rule_beyond_ten_units():
    p = world((-23, 15, -143))  # Table 6.1, VER_4: 15 units up, from a straight neck
    goal = _plan_goal(ThesisLiteralPolicy(), p, np.zeros(5))
    assert goal[1] == pytest.approx(math.atan2(p[2], math.hypot(p[0], p[1])), abs=1e-9)
    assert abs(goal[2]) < 1e-9  # the eyes level with the neck
    assert _plan_goal(ThesisPolicy(), p, np.zeros(5))[1] == 0.0  # 5.9°: the eyes alone


@pytest.mark.parametrize("point", [world((5, 0, -40)), world((-6, 10, -45)), world((-5, -3, -42)),
                                   np.array([1e6, -3e5, 2e5]), np.array([0.3, 0.3, -0.3]),
                                   np.array([-0.2, -0.5, 0.1])])
def test_literal_policy_falls_back_when_the_eyes_cannot_do_it(point):
    """Near points within the rule's few units need more than the eyes' true limits (and far
    ones behind or above): the plan still fixates within every limit."""
    _plan_goal(ThesisLiteralPolicy(), point, np.zeros(5))


def test_literal_policy_refuses_what_no_pose_fixates():
    too_near = world((0, 0, -12))  # 39 mm: the eyes would have to turn 40° inwards
    plan = ThesisLiteralPolicy().plan(HEAD, too_near, np.zeros(5), TimingConfig())
    assert plan.phase == "unreachable" and plan.reason


def test_start_order_groups_joints_that_start_together():
    t = np.linspace(0, 1, 101)
    q = np.zeros((101, 5))
    ramp = lambda t0: np.clip((t - t0) / 0.2, 0, 1)  # noqa: E731
    q[:, 1], q[:, 2], q[:, 3], q[:, 4] = ramp(0.0), ramp(0.3), ramp(0.6), ramp(0.605)
    names = ["right_eye_pan", "left_eye_pan", "eye_tilt", "neck_tilt"]
    assert start_order(t, q, names) == ("neck_tilt", "eye_tilt", "left_eye_pan", "right_eye_pan")
    assert start_order(t[:0], q[:0], ["eye_tilt"]) == ("eye_tilt",)
    assert JOINT_NAMES[1] == "neck_tilt"
