"""The stereo rig the camera node runs: joint states interpolated at each frame's capture time,
left/right pairing by time, undistortion, and disparity vergence on its output.

The footage: two lossless video files of a textured sphere rendered along a known joint
trajectory (tests/support/footage.py), read back through the camera node's own source
(OpenCV), on a simulated clock.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cambio import messages as m
from cambio.cameras.calibration import OPENCV_OFFSET, Intrinsics
from cambio.cameras.rig import Rig, Undistorter
from cambio.cameras.sources import SourceError, open_source
from cambio.cameras.stamping import JointBuffer, Pairer, Stamped
from cambio.vision import disparity as dp
from tests.support import footage

START = 1000.0
"""The simulated clock's time (s) of the footage's frame 0."""
FRAMES = 19


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Rotation angle (rad) between two 3×3 rotations."""
    return math.acos(max(-1.0, min(1.0, (np.trace(a.T @ b) - 1.0) / 2.0)))


@pytest.fixture(scope="module")
def published(tmp_path_factory):
    """The rig's image pairs for the whole footage, with each frame's index."""
    folder = tmp_path_factory.mktemp("footage")
    paths, rendered = footage.write(folder, FRAMES)
    duration = (FRAMES - 1) / footage.FPS
    rig = Rig(footage.calibration(), max_pair_error_s=0.005, joint_wait_s=0.1)
    states = footage.joint_states(START, duration)
    sources = {eye: open_source(str(p)) for eye, p in zip(("left", "right"), paths, strict=True)}
    pairs: list[tuple[m.Image, m.Image]] = []
    sent = 0
    for _ in range(FRAMES):
        for eye, source in sources.items():
            frame = source.read()
            rig.add_frame(eye, START + frame.position_s, frame.image)
        now = START + frame.position_s
        while sent < len(states) and states[sent].header.stamp <= now + 0.02:  # joints lead
            assert rig.add_joints(states[sent]) is None
            sent += 1
        out = rig.poll(now)
        assert out.problems == []
        pairs += out.pairs
    for source in sources.values():
        with pytest.raises(SourceError, match="end of the file after 19 frames"):
            source.read()
        source.release()
    return pairs, duration, rendered


def test_frames_carry_the_poses_of_the_trajectory_at_their_capture_time(published):
    pairs, duration, _ = published
    assert len(pairs) == FRAMES
    for k, (left, right) in enumerate(pairs):
        t = k / footage.FPS
        assert left.header.stamp == pytest.approx(START + t, abs=1e-9)
        assert right.header.stamp == left.header.stamp
        truth = footage.optical(footage.trajectory(t, duration))
        for img in (left, right):
            pose = img.camera.pose_matrix()
            want = truth[img.camera.name]
            assert np.linalg.norm(pose[:3, 3] - want[:3, 3]) < 1e-6
            assert _angle(pose[:3, :3], want[:3, :3]) < 2e-5
            assert (img.camera.fx, img.camera.cx, img.camera.cy) == (
                footage.FOCAL, footage.WIDTH / 2, footage.HEIGHT / 2)
            assert img.content_error() is None


def test_frames_are_the_recorded_pictures(published):
    """Lossless files and no distortion: each published image is the frame rendered at its
    joints, pixel for pixel, and in order."""
    pairs, _, rendered = published
    for (left, right), frames in zip(pairs, rendered, strict=True):
        assert np.array_equal(left.image, frames["left"])
        assert np.array_equal(right.image, frames["right"])


def test_disparity_vergence_on_the_footage_fixates_within_a_tenth_of_a_degree(published):
    """Each pair measured as perception measures a vergence step (fovea NCC at the image
    centres, triangulated with the published poses). The pairs disparity vergence calls
    fixated have their eyes verged within 0.1° of the vergence on the true surface point,
    and every pair's triangulated point gives that vergence within 0.1° too."""
    pairs, duration, _ = published
    fixated = []
    for k, (left, right) in enumerate(pairs):
        q = footage.trajectory(k / footage.FPS, duration)
        frames = footage.eye_frames(q)
        centres = {e: f[:3, 3] for e, f in frames.items()}
        truth = footage.vergence_deg(centres["left"], centres["right"],
                                     footage.surface_on_left_axis(q))
        origin, direction = dp.ray(left.camera, left.camera.width // 2, left.camera.height // 2)
        vergence = dp.Vergence(origin, direction, 0.7)
        step = vergence.measure(left.image, left.camera, right.image, right.camera)
        assert step.disparity.level == 3, f"frame {k}: stopped at level {step.disparity.level}"
        seen = footage.vergence_deg(centres["left"], centres["right"], step.surface)
        assert abs(seen - truth) < 0.1, f"frame {k}: triangulated vergence {seen:.3f}° vs {truth:.3f}°"
        if step.fixated:
            axes = [frames[e][:3, 0] for e in ("left", "right")]
            actual = math.degrees(math.acos(float(axes[0] @ axes[1])))
            fixated.append(k)
            assert abs(actual - truth) < 0.1, f"frame {k}: verged {actual:.3f}° vs {truth:.3f}°"
    # the sweep crosses the fixation mid-way: a few frames either side of it are within tolerance
    assert fixated and min(fixated) > 0 and max(fixated) < FRAMES - 1, fixated


# --- the parts ------------------------------------------------------------------------------

def test_joint_buffer_interpolates_between_the_states_either_side():
    buf = JointBuffer(span_s=1.0)
    names = list(m.JOINT_NAMES)
    assert buf.at(0.0) == "no joint state received yet"
    assert buf.add(10.0, names, [0.0, 0.1, 0.2, -0.1, 0.1]) is None
    assert buf.add(10.1, names, [1.0, 0.1, 0.0, -0.2, 0.3]) is None
    np.testing.assert_allclose(buf.at(10.025), [0.25, 0.1, 0.15, -0.125, 0.15])
    np.testing.assert_allclose(buf.at(10.1), [1.0, 0.1, 0.0, -0.2, 0.3])
    assert "no joint state at or after" in buf.at(10.2)
    assert "older" in buf.at(9.99)
    # a state naming only some joints keeps the others; out-of-order and bad ones are refused
    assert buf.add(10.2, ["neck_pan"], [2.0]) is None
    np.testing.assert_allclose(buf.at(10.2), [2.0, 0.1, 0.0, -0.2, 0.3])
    assert "older than the previous" in buf.add(10.15, names, [0.0] * 5)
    assert "not finite" in buf.add(10.3, names, [math.nan] + [0.0] * 4)
    assert "not finite" in buf.add(math.inf, names, [0.0] * 5)
    assert "2 names but 1 positions" in buf.add(10.3, ["neck_pan", "eye_tilt"], [0.0])
    # states older than the span are forgotten
    assert buf.add(11.5, names, [0.0] * 5) is None
    assert "older" in buf.at(10.3)


def test_pairer_matches_by_capture_time_and_drops_frames_without_a_partner():
    p: Pairer[str] = Pairer(max_error_s=0.01)
    p.add("left", Stamped(1.000, "L0"))
    p.add("left", Stamped(1.033, "L1"))
    assert p.pop() is None  # no right frame yet
    p.add("right", Stamped(1.036, "R1"))  # L0 has no partner: the right side is past it
    a, b = p.pop()
    assert (a.item, b.item, p.dropped) == ("L1", "R1", 1)
    p.add("right", Stamped(1.066, "R2"))
    p.add("left", Stamped(1.080, "L3"))  # 14 ms apart: R2 dropped, L3 waits
    assert p.pop() is None and p.dropped == 2
    p.add("right", Stamped(1.0805, "R3"))
    assert [f.item for f in p.pop()] == ["L3", "R3"]
    with pytest.raises(ValueError, match="> 0 s"):
        Pairer(0.0)


def test_a_frame_lost_on_one_side_does_not_shift_the_pairing():
    """60 Hz sources with a 20 ms tolerance, more than a frame period: frames arriving in
    time order, each still pairs with the one taken at its time, not the next one."""
    p: Pairer[str] = Pairer(max_error_s=0.02)
    period = 1 / 60
    pairs = []
    for k in range(6):  # the left camera's frame 1 and the right one's frame 4 are lost
        for eye, lost, offset in (("left", 1, 0.0), ("right", 4, 0.001)):
            if k != lost:
                p.add(eye, Stamped(k * period + offset, f"{eye[0].upper()}{k}"))
            while (pair := p.pop()) is not None:
                pairs.append((pair[0].item, pair[1].item))
    assert pairs == [("L0", "R0"), ("L2", "R2"), ("L3", "R3"), ("L5", "R5")]
    assert p.dropped == 2


def test_a_pair_waits_for_the_joint_states_then_is_dropped_with_the_reason():
    rig = Rig(footage.calibration(), max_pair_error_s=0.01, joint_wait_s=0.1)
    image = np.zeros((footage.HEIGHT, footage.WIDTH, 3), np.uint8)
    for eye in ("left", "right"):
        rig.add_frame(eye, 5.0, image)
    out = rig.poll(5.05)
    assert out.pairs == [] and out.problems == []  # waiting: no joint state yet
    rig.add_joints(m.JointState(header=m.Header(stamp=5.08), name=["neck_pan"],
                                position=[0.2], velocity=[0.0]))
    out = rig.poll(5.08)
    assert out.pairs == [] and "older" in out.problems[0]  # the first state came after it
    for eye in ("left", "right"):
        rig.add_frame(eye, 5.1, image)
    assert rig.poll(5.15).problems == []
    out = rig.poll(5.21)
    assert out.pairs == [] and "within 0.1 s" in out.problems[0]
    for eye in ("left", "right"):
        rig.add_frame(eye, 5.22, image)
    rig.add_joints(m.JointState(header=m.Header(stamp=5.3), name=["neck_pan"],
                                position=[0.4], velocity=[0.0]))
    (left, right), = rig.poll(5.3).pairs
    want = footage.optical(np.array([0.2 + 0.2 * (0.14 / 0.22), 0, 0, 0, 0]))
    np.testing.assert_allclose(left.camera.pose_matrix(), want["left"], atol=1e-9)
    assert rig.size_problem("left", np.zeros((10, 10, 3), np.uint8)).endswith(
        f"calibration is for {footage.WIDTH}×{footage.HEIGHT}")


def test_undistortion_undoes_the_lens_model():
    """A grid of points pushed through OpenCV's distortion model lands, after undistortion,
    back on its pinhole projection (within a quarter pixel)."""
    import cv2

    cam = Intrinsics(320, 240, 300.0, 300.0, 161.0, 119.0, (-0.25, 0.08, 0.001, -0.0005, 0.0))
    # an image with one white dot at each distorted grid point
    points = np.stack(np.meshgrid(np.linspace(60, 260, 5), np.linspace(40, 200, 5)), -1)
    points = points.reshape(-1, 2)
    rays = np.hstack([(points - [cam.cx, cam.cy]) / cam.fx, np.ones((len(points), 1))])
    distorted, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), cam.matrix,
                                     np.asarray(cam.distortion))
    image = np.zeros((240, 320, 3), np.uint8)
    for u, v in distorted.reshape(-1, 2):
        u, v = u - OPENCV_OFFSET, v - OPENCV_OFFSET  # OpenCV draws with centres at integers
        cv2.circle(image, (round(u * 16), round(v * 16)), 40, (255, 255, 255), -1,
                   lineType=cv2.LINE_AA, shift=4)
    fixed = Undistorter(cam)(image)[..., 0].astype(float)
    for u, v in points:
        iu, iv = int(u), int(v)
        patch = fixed[iv - 6: iv + 7, iu - 6: iu + 7]
        ys, xs = np.mgrid[iv - 6: iv + 7, iu - 6: iu + 7] + 0.5
        centroid = np.array([(patch * xs).sum(), (patch * ys).sum()]) / patch.sum()
        assert np.linalg.norm(centroid - [u, v]) < 0.25, (u, v, centroid)
    same = Intrinsics(320, 240, 300.0, 300.0, 160.0, 120.0)
    assert Undistorter(same)(image) is image


def test_an_image_folder_plays_in_sorted_order_then_ends(tmp_path):
    import cv2

    for k in (2, 0, 1):
        cv2.imwrite(str(tmp_path / f"frame_{k:02d}.png"), np.full((4, 6, 3), 40 * k, np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    source = open_source(str(tmp_path), folder_fps=20.0)
    frames = [source.read() for _ in range(3)]
    assert [int(f.image[0, 0, 0]) for f in frames] == [0, 40, 80]
    assert [f.position_s for f in frames] == [0.0, 0.05, 0.1]
    assert frames[0].image.shape == (4, 6, 3) and not source.live
    with pytest.raises(SourceError, match="end of the folder after 3 images"):
        source.read()


@pytest.mark.parametrize("spec, message", [
    ("", "a device index, a path or a URL"),
    ("/no/such/file.avi", "OpenCV cannot open it"),
    ("/dev/video99", "no such V4L2 device or busy"),
])
def test_a_source_that_does_not_open_says_why(spec, message):
    with pytest.raises(SourceError, match=message):
        open_source(spec)


def test_a_folder_without_images_or_with_a_broken_one_is_refused(tmp_path):
    with pytest.raises(SourceError, match="a folder without images"):
        open_source(str(tmp_path))
    (tmp_path / "a.png").write_bytes(b"not a png")
    source = open_source(str(tmp_path))
    with pytest.raises(SourceError, match="a.png is not a readable image"):
        source.read()
