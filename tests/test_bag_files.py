"""Recordings in-process: the lossless record format, the MCAP file written and read back
(with the mcap package's own reader), torn files, and the Foxglove/JSON conversions checked
against geometry computed here."""

from __future__ import annotations

import json
import math

import cv2
import jsonschema
import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter

from cambio import messages as m
from cambio.bag.codec import RAW, SAME, VIEW, XOR, ZSTD, unpack_compact
from cambio.bag.file import BagWriter, iter_recorded, read_info
from cambio.bag.lossless import BagError, pack_frames, unpack_frames
from cambio.bag.select import TopicSelection
from cambio.bag.view import ViewConverter, calibration, json_message, quaternion
from cambio.camera import camera_info
from cambio.kinematics.head import HeadDescription
from cambio.messages.wire import decode, encode
from cambio.nodes.foxglove_bridge import PointError, parse_point
from tests.support.transforms import matrix_of, pose_of, ry, rz, tr

# ---------------------------------------------------------------- lossless records

@pytest.mark.parametrize("frames", [[b"x"], [b"", b""], [b"body", b"\0" * 7, bytes(range(256))],
                                    [b"b"] + [bytes([i]) * i for i in range(40)]])
def test_lossless_record_round_trip(frames: list[bytes]) -> None:
    assert [bytes(f) for f in unpack_frames(pack_frames(frames))] == frames


@pytest.mark.parametrize("data, reason", [
    (b"", "shorter"), (b"\0\0\0\0", "announces 0 frames"), (b"\2\0\0\0" + b"\0" * 8, "announces 2"),
    (b"\1\0\0\0" + (5).to_bytes(8, "little") + b"abc", "add up to 5 bytes, 3 stored"),
    (b"\1\0\0\0" + (1).to_bytes(8, "little") + b"abc", "add up to 1 bytes, 3 stored")])
def test_malformed_lossless_records_are_refused_with_the_reason(data: bytes, reason: str) -> None:
    with pytest.raises(BagError, match=reason):
        unpack_frames(data)


# ---------------------------------------------------------------- files

def _camera(name: str = "left") -> m.CameraInfo:
    return camera_info(name, 8, 6, 60.0, np.eye(4))


def _messages(n: int) -> list[tuple[str, m.Message]]:
    rng = np.random.default_rng(1)
    out: list[tuple[str, m.Message]] = []
    for i in range(n):
        image = m.Image(camera=_camera(), image=rng.integers(0, 256, (6, 8, 3), dtype=np.uint8))
        depth = m.Depth(camera=_camera(), depth=rng.random((6, 8), dtype=np.float32),
                        ids=rng.integers(0, 9, (6, 8), dtype=np.uint16))
        depth.depth[0, 0] = np.inf
        joints = m.JointState(name=list(m.JOINT_NAMES), position=list(rng.normal(size=5) * 0.1),
                              velocity=[0.0] * 5)
        state = m.GazeState(phase="fixated", fixation=[1.0, 0.1 * i, 0.0], vergence=float("inf"))
        for topic, msg in (("/env/left/image", image), ("/env/left/depth", depth),
                           ("/head/joint_states", joints), ("/gaze/state", state)):
            msg.header.stamp = 1_800_000_000.0 + i * 0.01
            msg.stamped(i + 1)
            out.append((topic, msg))
    return out


def _write(path: str, items: list[tuple[str, m.Message]], chunk_size: int = 1 << 20,
           profile: str = "lossless") -> None:
    writer = BagWriter(path, chunk_size=chunk_size, view=ViewConverter(), profile=profile)
    for k, (topic, msg) in enumerate(items):
        writer.write(topic, encode(topic, msg)[1:], 1_000_000_000 + k * 1_000_000)
    writer.close()


@pytest.mark.parametrize("profile", ["lossless", "full"])
def test_a_file_reads_back_every_message_exactly_and_with_its_times(tmp_path, profile) -> None:
    path = str(tmp_path / "a.mcap")
    items = _messages(20)
    _write(path, items, profile=profile)
    back = list(iter_recorded(path))
    assert [r.topic for r in back] == [t for t, _ in items]
    for k, ((topic, msg), rec) in enumerate(zip(items, back, strict=True)):
        sent = encode(topic, msg)
        assert [bytes(f) for f in rec.frames] == [bytes(f) for f in sent[1:]]
        assert rec.log_time == 1_000_000_000 + k * 1_000_000
        assert rec.publish_time == pytest.approx(msg.header.stamp * 1e9, abs=1e3)
        assert rec.schema == msg.SCHEMA
    info = read_info(path)
    assert info.complete and info.messages == len(read_all(path))
    counts = {c.topic: c.count for c in info.channels}
    assert counts["/cambio/env/left/image"] == counts["/env/left/image"] == 20
    assert counts["/env/left/calibration"] == counts["/tf"] == counts["/gaze/state/fixation"] == 20
    assert info.duration_s == pytest.approx(79e-3)


def read_all(path: str) -> list:
    with open(path, "rb") as f:
        return list(make_reader(f).iter_messages())


def test_topic_patterns_and_time_bounds_select_what_is_read(tmp_path) -> None:
    path = str(tmp_path / "a.mcap")
    _write(path, _messages(10))
    assert {r.topic for r in iter_recorded(path, ["/env/*"])} == {"/env/left/image",
                                                                  "/env/left/depth"}
    picked = list(iter_recorded(path, ["/gaze/state"], 1_010_000_000, 1_020_000_000))
    assert [r.log_time for r in picked] == [1_011_000_000, 1_015_000_000, 1_019_000_000]


@pytest.mark.parametrize("profile", ["lossless", "full"])
def test_a_torn_file_is_read_up_to_its_last_complete_chunk(tmp_path, profile) -> None:
    """Cut a recording anywhere: what is read is an exact prefix of what was written, the
    file says it is incomplete, and a cut after a chunk keeps every message before it."""
    path = str(tmp_path / "whole.mcap")
    items = _still(_messages(40))
    _write(path, items, chunk_size=4096, profile=profile)
    whole = (tmp_path / "whole.mcap").read_bytes()
    sent = [[bytes(f) for f in encode(t, msg)[1:]] for t, msg in items]
    kept = []
    for cut in range(64, len(whole), max(1, len(whole) // 37)):
        torn = tmp_path / f"torn{cut}.mcap"
        torn.write_bytes(whole[:cut])
        back = [[bytes(f) for f in r.frames] for r in iter_recorded(str(torn))]
        assert back == sent[:len(back)]
        info = read_info(str(torn))
        assert not info.complete and info.problem
        assert info.messages >= len(back)
        kept.append(len(back))
    assert kept == sorted(kept) and kept[-1] > len(items) // 2


def test_unwritable_paths_and_bad_settings_are_refused(tmp_path) -> None:
    with pytest.raises(BagError, match="cannot write"):
        BagWriter(str(tmp_path / "no" / "such" / "dir.mcap"))
    with pytest.raises(BagError, match="unknown compression 'gzip'"):
        BagWriter(str(tmp_path / "a.mcap"), compression="gzip")
    (tmp_path / "b.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        read_info(str(tmp_path / "b.mcap"))
    with pytest.raises(BagError, match="cannot read"):
        read_info(str(tmp_path / "missing.mcap"))


def test_a_full_disk_raises_oserror_and_the_file_keeps_its_complete_chunks(tmp_path) -> None:
    path = str(tmp_path / "full.mcap")
    writer = BagWriter(path, chunk_size=4096, view=None)
    items = _messages(30)
    limit = 8_000
    real = writer._file.write

    def write(data):  # the disk fills up at `limit` bytes
        if writer._file.tell() + len(memoryview(data).cast("B")) > limit:
            raise OSError(28, "No space left on device")
        return real(data)

    writer._file.write = write
    written = 0
    with pytest.raises(OSError, match="No space"):
        for k, (topic, msg) in enumerate(items):
            writer.write(topic, encode(topic, msg)[1:], k)
            written += 1
    writer.abandon()
    back = list(iter_recorded(path))
    assert 0 < len(back) <= written
    assert [[bytes(f) for f in r.frames] for r in back] == [
        [bytes(f) for f in encode(t, msg)[1:]] for t, msg in items[:len(back)]]


# ---------------------------------------------------------------- Foxglove view

def _random_rotations(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    out = []
    for _ in range(n):
        q, r = np.linalg.qr(rng.normal(size=(3, 3)))
        q = q @ np.diag(np.sign(np.diag(r)))
        out.append(q if np.linalg.det(q) > 0 else -q)
    half_turns = [np.diag(d) for d in ([1, -1, -1], [-1, 1, -1], [-1, -1, 1])]
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    half_turns.append(2 * np.outer(axis, axis) - np.eye(3))
    return out + half_turns + [np.eye(3)]


@pytest.mark.parametrize("rotation", _random_rotations(200))
def test_quaternions_give_back_their_rotation(rotation: np.ndarray) -> None:
    q = quaternion(rotation)
    assert math.isclose(sum(v * v for v in q), 1.0, abs_tol=1e-12) and q[3] >= 0
    np.testing.assert_allclose(matrix_of(q), rotation, atol=1e-12)


JOINT_CASES = [dict(zip(m.JOINT_NAMES, q, strict=True)) for q in (
    (0, 0, 0, 0, 0), (2.0944, 0.7854, 0.1745, -0.2618, 0.2618), (-2.0944, -0.7854, -0.1745, 0.2618,
                                                                 -0.2618),
    (math.pi, 0.3, -0.1, 0.05, -0.05), (0.4, -0.2, 0.1, -0.1, 0.12))]


@pytest.mark.parametrize("joints", JOINT_CASES)
def test_frame_transforms_compose_to_the_heads_eye_frames(joints: dict[str, float]) -> None:
    """world → neck → eye_tilt → eye → optical, composed here, against the chain
    Rz(pan)·Ry(−tilt)·Trans(0.08, 0, 0.10)·Ry(−eye_tilt)·Trans(0, y, 0)·Rz(eye_pan)."""
    msg = m.JointState(name=list(joints), position=list(joints.values()), velocity=[0.0] * 5)
    msg.header.stamp = 12.5
    out = ViewConverter().convert(m.topics.JOINT_STATES, msg)
    tf = FrameTransforms.FromString(next(v.data for v in out if v.topic == "/tf"))
    edges = {t.child_frame_id: (t.parent_frame_id, pose_of(t)) for t in tf.transforms}
    assert all(t.timestamp.seconds == 12 and t.timestamp.nanos == 500_000_000
               for t in tf.transforms)

    def world_pose(frame: str) -> np.ndarray:
        parent, pose = edges[frame]
        return pose if parent == "world" else world_pose(parent) @ pose

    for eye, y in (("left", 0.0325), ("right", -0.0325)):
        expected = (rz(joints["neck_pan"]) @ ry(-joints["neck_tilt"]) @ tr(0.08, 0, 0.10)
                    @ ry(-joints["eye_tilt"]) @ tr(0, y, 0) @ rz(joints[f"{eye}_eye_pan"]))
        np.testing.assert_allclose(world_pose(f"{eye}_eye"), expected, atol=1e-9)
        optical = world_pose(f"{eye}_optical")
        # optical z is the eye's x (the gaze), optical x its −y (right), optical y its −z (down)
        np.testing.assert_allclose(optical[:3, 2], expected[:3, 0], atol=1e-9)
        np.testing.assert_allclose(optical[:3, 0], -expected[:3, 1], atol=1e-9)
        np.testing.assert_allclose(optical[:3, 1], -expected[:3, 2], atol=1e-9)
        np.testing.assert_allclose(optical[:3, 3], expected[:3, 3], atol=1e-9)


def test_the_head_description_shapes_the_chain() -> None:
    head = HeadDescription.from_dict({"tilt_axis_offset": [0.1, 0.0, 0.2], "baseline": 0.2})
    msg = m.JointState(name=list(m.JOINT_NAMES), position=[0.0] * 5, velocity=[0.0] * 5)
    tf = FrameTransforms.FromString(ViewConverter(head).convert(m.topics.JOINT_STATES, msg)[1].data)
    by_child = {t.child_frame_id: t for t in tf.transforms}
    assert (by_child["eye_tilt"].translation.x, by_child["eye_tilt"].translation.z) == (0.1, 0.2)
    assert by_child["left_eye"].translation.y == pytest.approx(0.1)


def test_images_depth_and_calibration_in_foxglove_conventions() -> None:
    rgb = np.arange(6 * 8 * 3, dtype=np.uint8).reshape(6, 8, 3)
    depth = np.linspace(0.5, 3.0, 48, dtype=np.float32).reshape(6, 8)
    depth[2, 3] = np.inf
    conv = ViewConverter()
    img = m.Image(camera=_camera(), image=rgb)
    out = {v.topic: v for v in conv.convert("/env/left/image", img)}
    raw = RawImage.FromString(out["/env/left/image"].data)
    assert (raw.width, raw.height, raw.encoding, raw.step, raw.frame_id) == (8, 6, "rgb8", 24,
                                                                            "left_optical")
    assert raw.data == rgb.tobytes()
    d = RawImage.FromString(conv.convert("/env/left/depth", m.Depth(camera=_camera(),
                                                                     depth=depth))[0].data)
    assert (d.encoding, d.step) == ("32FC1", 32)
    np.testing.assert_array_equal(np.frombuffer(d.data, "<f4").reshape(6, 8), depth)
    # ROS/Foxglove pixel centres are integers: the optical axis hits ((W-1)/2, (H-1)/2)
    cal = calibration(raw.timestamp, _camera())
    f = 4 / math.tan(math.radians(30))
    assert list(cal.K) == pytest.approx([f, 0, 3.5, 0, f, 2.5, 0, 0, 1])
    assert list(cal.P) == pytest.approx([f, 0, 3.5, 0, 0, f, 2.5, 0, 0, 0, 1, 0])
    assert "/env/left/calibration" in out


def test_the_overview_camera_is_placed_by_its_pose() -> None:
    pose = tr(2.0, -1.0, 1.5) @ rz(2.5) @ ry(0.3)
    cam = camera_info("overview", 8, 6, 60.0, pose)
    out = {v.topic: v for v in ViewConverter().convert(
        "/env/overview/image", m.Image(camera=cam, image=np.zeros((6, 8, 3), np.uint8)))}
    (t,) = FrameTransforms.FromString(out["/tf"].data).transforms
    assert (t.parent_frame_id, t.child_frame_id) == ("world", "overview_optical")
    np.testing.assert_allclose(pose_of(t), pose, atol=1e-12)


JSON_MESSAGES = [
    m.GazeState(phase="fixated", fixation=None, eye_error={"left": 1e-4, "right": 2e-4},
                vergence=float("inf"), version=-1e300, object="red_ball"),
    m.GazeState(phase="unreachable", reason="outside the limits", target=[1e308, 0, 0]),
    m.Recognition(label="ball", activation=0.93, learned=True, object="red_ball", tries=3),
    m.AttentionRequest(kind="pixel", camera="left", pixel=[12.5, 200.0], request_id=7),
    m.Features(vector=np.arange(700, dtype=np.float32), layout=["a"] * 700),
    m.Fovea(images=np.zeros((2, 4, 32, 32), np.float32), center={"left": [128.0, 128.0]}),
    m.Scene(objects=[m.SceneObject(name="bob", shape="avatar", position=[1, 2, 3], id=4,
                                   head=m.HeadInfo(tilt_axis_offset=[0.1, 0, 0.1],
                                                   eye_y={"left": 0.03, "right": -0.03},
                                                   limits={"neck_pan": [-1, 1, 2, 3]}),
                                   joints={"neck_pan": 0.2})], revision=3),
]


@pytest.mark.parametrize("msg", JSON_MESSAGES, ids=lambda x: type(x).__name__)
def test_json_channels_validate_against_their_schema(msg: m.Message) -> None:
    v = json_message("/x", msg)
    schema = json.loads(v.schema_data)
    jsonschema.Draft202012Validator.check_schema(schema)
    doc = json.loads(v.data)
    jsonschema.validate(doc, schema)
    assert v.schema_name == msg.SCHEMA.replace("/", ".") and v.message_encoding == "json"
    if isinstance(msg, m.GazeState) and msg.vergence == float("inf"):
        assert doc["vergence"] is None and doc["version"] == -1e300
    if isinstance(msg, m.Features):
        assert doc["vector"]["values"] == list(range(700))
    if isinstance(msg, m.Fovea):
        assert doc["images"] == {"dtype": "<f4", "shape": [2, 4, 32, 32]}  # too big for values
    bad = dict(doc, **{next(iter(k for k in doc if k != "header")): {"not": "this"}})
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)


# ---------------------------------------------------------------- selection, client points

def test_topic_selection() -> None:
    sel = TopicSelection(["/env/*", "/head/joint_states"], exclude=["/env/*/depth"])
    assert sel.explicit() == ["/head/joint_states", "/env/left/image", "/env/right/image",
                              "/env/overview/image", "/env/scene"]
    assert TopicSelection(["/gaze/state", "/my/topic"]).explicit() == ["/gaze/state", "/my/topic"]
    assert len(TopicSelection().explicit()) == 14
    graph = {"env": {"publishes": {"/env/left/image": "cambio/Image",
                                   "/env/left/depth": "cambio/Depth"}},
             "ctl": {"publishes": {"/gaze/state": "cambio/GazeState"}}, "odd": "entry"}
    assert sel.advertised(graph) == {"/env/left/image": "cambio/Image"}
    assert TopicSelection().advertised(graph).keys() == {"/env/left/image", "/env/left/depth",
                                                         "/gaze/state"}
    for bad in ("env/left", "", 3):
        with pytest.raises(ValueError, match="expected a topic name"):
            TopicSelection([bad])


@pytest.mark.parametrize("doc, point", [
    ({"header": {"frame_id": "world"}, "point": {"x": 1, "y": 0.2, "z": -0.1}}, [1, 0.2, -0.1]),
    ({"frame_id": "", "point": {"x": 1e6, "y": 0, "z": 0}}, [1e6, 0, 0]),
    ({"x": -2.5, "y": 3, "z": 0.5}, [-2.5, 3, 0.5])])
def test_client_points_in_the_accepted_forms(doc: dict, point: list[float]) -> None:
    assert parse_point(json.dumps(doc).encode()) == point


@pytest.mark.parametrize("data, reason", [
    (b"{", "not JSON"), (b"[1, 2, 3]", "expected a JSON object"),
    (b'{"point": {"x": 1, "y": 2}}', "no 'z'"), (b'{"x": 1, "y": 2, "z": NaN}', "finite"),
    (b'{"x": 1, "y": true, "z": 0}', "finite numbers"), (b'{"x": "1", "y": 0, "z": 0}', "finite"),
    (b'{"x": 1e999, "y": 0, "z": 0}', "finite"), (b'{"point": 3}', "not an object"),
    (b'{"header": {"frame_id": "left_optical"}, "point": {"x": 0, "y": 0, "z": 1}}',
     "frame 'left_optical'")])
def test_client_messages_that_are_not_world_points_say_why(data: bytes, reason: str) -> None:
    with pytest.raises(PointError, match=reason):
        parse_point(data)


def test_decoded_lossless_frames_equal_the_message(tmp_path) -> None:
    path = str(tmp_path / "a.mcap")
    items = _messages(3)
    _write(path, items)
    for (topic, msg), rec in zip(items, iter_recorded(path), strict=True):
        _, back = decode([topic.encode() + b"\0", *rec.frames])
        assert type(back) is type(msg) and back.header == msg.header


def test_bag_verbs_refuse_bad_input_before_joining_a_graph(tmp_path, capsys) -> None:
    from cambio.cli.main import main

    missing = str(tmp_path / "missing.mcap")
    assert main(["bag", "info", missing]) == 2
    assert "cannot read" in capsys.readouterr().err
    (tmp_path / "x.mcap").write_bytes(b"\x89MCAP0\r\n")  # a header and nothing more
    assert main(["bag", "play", missing]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert main(["bag", "record", "env/left", "-o", str(tmp_path / "o.mcap")]) == 2
    assert "expected a topic name" in capsys.readouterr().err
    assert main(["bag", "play", str(tmp_path / "x.mcap"), "--topics", "nope"]) == 2
    assert "expected a topic name" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["bag", "play", missing, "--rate", "0"])
    assert "expected a factor" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["bag", "record", "-o", str(tmp_path / "o.mcap"), "--profile", "tiny"])
    assert "invalid choice: 'tiny'" in capsys.readouterr().err
    for size in ("0", "2000000"):
        with pytest.raises(SystemExit):
            main(["bag", "record", "-o", str(tmp_path / "o.mcap"), "--chunk-kb", size])
        assert f"expected a chunk size of 1 to 1048576 KiB, got {size}" in capsys.readouterr().err


def test_bag_info_of_a_torn_file_says_it_is_incomplete(tmp_path, capsys) -> None:
    from cambio.cli.main import main

    path = tmp_path / "a.mcap"
    _write(str(path), _messages(30), chunk_size=4096)
    whole = path.read_bytes()
    path.write_bytes(whole[:len(whole) // 2])
    assert main(["bag", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "INCOMPLETE" in out and "/cambio/env/left/image" in out


def test_the_head_rides_on_the_body_of_the_odometry_converted_before() -> None:
    """world → body → neck ...: the eye frames where the tests' own chain puts them on a body
    moved and turned by /body/odometry (the origin before any)."""
    from tests.support.body_chain import eye_centre_and_axis

    conv = ViewConverter()
    odom = m.BodyOdometry(x=2.0, y=-1.0, yaw=2.0, vx=0.5)
    odom.header.stamp = 100.0
    assert conv.convert(m.topics.BODY_ODOMETRY, odom)[0].schema_encoding == "jsonschema"
    joints = {"neck_pan": 0.4, "neck_tilt": 0.1, "eye_tilt": -0.05, "left_eye_pan": 0.1,
              "right_eye_pan": 0.2}
    msg = m.JointState(name=list(joints), position=list(joints.values()), velocity=[0.0] * 5)
    msg.header.stamp = 100.1  # the body 5 cm on along x
    tf = FrameTransforms.FromString(next(v.data for v in conv.convert(m.topics.JOINT_STATES, msg)
                                         if v.topic == "/tf"))
    edges = {t.child_frame_id: (t.parent_frame_id, pose_of(t)) for t in tf.transforms}
    assert edges["body"][0] == "world" and edges["neck"][0] == "body"
    pose, frame = np.eye(4), "left_eye"
    while frame != "world":
        parent, edge = edges[frame]
        pose, frame = edge @ pose, parent
    centre, axis = eye_centre_and_axis((2.05, -1.0, 2.0), joints, "left")
    np.testing.assert_allclose(pose[:3, 3], centre, atol=1e-6)
    np.testing.assert_allclose(pose[:3, 0], axis, atol=1e-6)


# ---------------------------------------------------------------- profiles

def _still(items: list[tuple[str, m.Message]]) -> list[tuple[str, m.Message]]:
    """``items`` with each picture (image, depth) repeating the one before it but every third:
    a camera that sees a still scene for a while, then moves."""
    last: dict[str, m.Message] = {}
    for k, (topic, msg) in enumerate(items):
        if isinstance(msg, m.Image | m.Depth):
            if topic in last and k % 3:
                previous = last[topic]
                for name in ("image", "depth", "ids"):
                    if hasattr(msg, name):
                        setattr(msg, name, getattr(previous, name).copy())
            last[topic] = msg
    return items


def _scene(n: int) -> list[tuple[str, m.Message]]:
    """Pictures large enough for every codec (64×48): each third one moved (all new), each
    third after it a patch changed (an object moving before a still camera), the rest repeated,
    between joint states."""
    rng = np.random.default_rng(3)
    cam = camera_info("left", 64, 48, 60.0, np.eye(4))
    yy, xx = np.mgrid[0:48, 0:64]
    out: list[tuple[str, m.Message]] = []
    image, depth = None, None
    for k in range(n):
        if k % 3 == 0:
            image = ((xx + yy + 7 * k)[..., None] * [1, 2, 3] % 256).astype(np.uint8)
            depth = (1.0 + 0.01 * xx + 0.02 * yy + 0.1 * k).astype(np.float32)
            depth[:5] = np.inf
        else:
            assert image is not None and depth is not None
            image, depth = image.copy(), depth.copy()
            if k % 3 == 1:
                image[10:14, 20:26] = rng.integers(0, 256, (4, 6, 3))
                depth[10:14, 20:26] = rng.random((4, 6))
        ids = (depth < 1.5).astype(np.uint16) * 3
        joints = m.JointState(name=list(m.JOINT_NAMES), position=[0.01 * k] * 5,
                              velocity=[0.0] * 5)
        for topic, msg in (("/env/left/image", m.Image(camera=cam, image=image)),
                           ("/env/left/depth", m.Depth(camera=cam, depth=depth, ids=ids)),
                           ("/head/joint_states", joints)):
            msg.header.stamp = 1_800_000_000.0 + k * 0.03
            msg.stamped(k + 1)
            out.append((topic, msg))
    return out


def _spaced(items: list[tuple[str, m.Message]], step_ns: int) -> list[tuple[int, str, m.Message]]:
    return [(1_000_000_000 + k * step_ns, t, msg) for k, (t, msg) in enumerate(items)]


def _write_at(path: str, timed: list[tuple[int, str, m.Message]], profile: str,
              view: bool = True) -> None:
    writer = BagWriter(path, profile=profile, view=ViewConverter() if view else None)
    for log_ns, topic, msg in timed:
        writer.write(topic, encode(topic, msg)[1:], log_ns)
    writer.close()


@pytest.mark.parametrize("profile", ["lossless", "full"])
@pytest.mark.parametrize("view", [True, False])
def test_bit_identical_profiles_give_back_every_frame_from_any_start(tmp_path, profile,
                                                                     view) -> None:
    """Still and moving pictures, read from the start and from times in the middle (where a
    compact record refers to records before the start): each frame as it was sent."""
    path = str(tmp_path / "a.mcap")
    timed = _spaced(_scene(60) + _still(_messages(20)), 12_500_000)  # 3.2 s of log time
    _write_at(path, timed, profile, view)
    if profile == "lossless":  # every codec is exercised
        codecs = set()
        with open(path, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages():
                if channel.topic.startswith("/cambio/"):
                    codecs |= {s.codec for s in unpack_compact(message.data)}
        assert codecs == {RAW, SAME, ZSTD, XOR} | ({VIEW} if view else set()), codecs
    sent = [(t, [bytes(f) for f in encode(topic, msg)[1:]], topic) for t, topic, msg in timed]
    for start in (None, 1_000_000_000, 1_700_000_000, 2_400_000_000, 3_100_000_000,
                  5_000_000_000):
        back = [(r.log_time, [bytes(f) for f in r.frames], r.topic)
                for r in iter_recorded(path, start_ns=start)]
        assert back == [x for x in sent if start is None or x[0] >= start], start


def test_the_lossless_profile_stores_a_repeated_picture_once(tmp_path) -> None:
    moving, still = str(tmp_path / "moving.mcap"), str(tmp_path / "still.mcap")
    rng = np.random.default_rng(2)
    cam = camera_info("left", 64, 48, 60.0, np.eye(4))
    items: list[tuple[str, m.Message]] = []
    for k in range(30):
        image = m.Image(camera=cam, image=rng.integers(0, 256, (48, 64, 3), dtype=np.uint8))
        image.header.stamp = 1_800_000_000.0 + k / 30
        image.stamped(k + 1)
        items.append(("/env/left/image", image))
    _write(moving, items)
    for _, msg in items:
        msg.image = items[0][1].image
    _write(still, items)
    info = {c.topic: c.count for c in read_info(still).channels}
    assert info["/cambio/env/left/image"] == 30 and info["/env/left/image"] == 1
    assert read_info(still).size < read_info(moving).size / 5
    assert [bytes(r.frames[1]) for r in iter_recorded(still)] == [
        items[0][1].image.tobytes()] * 30


def test_the_small_profile_keeps_its_documented_bounds(tmp_path) -> None:
    """Colour within RGB_STEP // 2 levels, finite depth within a relative
    2 ** -(DEPTH_MANTISSA_BITS + 1), inf kept, labels and every other message exact."""
    from cambio.bag.codec import DEPTH_MANTISSA_BITS, RGB_STEP

    path = str(tmp_path / "a.mcap")
    items = _messages(10)
    for _, msg in items:
        if isinstance(msg, m.Depth):
            msg.depth = (msg.depth * 10 + 0.1).astype(np.float32)
            msg.depth[0, 0] = np.inf
    _write(path, items, profile="small")
    for (topic, msg), rec in zip(items, iter_recorded(path), strict=True):
        _, back = decode([topic.encode() + b"\0", *rec.frames])
        if isinstance(msg, m.Image):
            error = np.abs(back.image.astype(int) - msg.image.astype(int))
            assert error.max() <= RGB_STEP // 2 and error.any()
        elif isinstance(msg, m.Depth):
            finite = np.isfinite(msg.depth)
            relative = np.abs(back.depth[finite] / msg.depth[finite] - 1)
            assert relative.max() <= 2.0 ** -(DEPTH_MANTISSA_BITS + 1)
            assert np.array_equal(~finite, np.isinf(back.depth))
            assert np.array_equal(back.ids, msg.ids)
        else:
            assert [bytes(f) for f in rec.frames] == [bytes(f) for f in encode(topic, msg)[1:]]


@pytest.mark.parametrize("profile", ["lossless", "small"])
def test_compact_views_decode_in_foxglove_schemas(tmp_path, profile) -> None:
    """The image's PNG (decoded here by OpenCV) is the recorded image; the 16UC1 depth view
    is the depth in millimetres, 0 where there is none."""
    path = str(tmp_path / "a.mcap")
    _write(path, _messages(4), profile=profile)
    recorded = {(r.topic, r.log_time): decode([r.topic.encode() + b"\0", *r.frames])[1]
                for r in iter_recorded(path)}
    checked = 0
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
                topics=["/env/left/image", "/env/left/depth"]):
            msg = recorded[(channel.topic, message.log_time)]
            if schema.name == "foxglove.CompressedImage":
                view = CompressedImage.FromString(message.data)
                bgr = cv2.imdecode(np.frombuffer(view.data, np.uint8), cv2.IMREAD_COLOR)
                assert view.format == "png" and np.array_equal(bgr[..., ::-1], msg.image)
            else:
                raw = RawImage.FromString(message.data)
                mm = np.frombuffer(raw.data, "<u2").reshape(raw.height, raw.width)
                finite = np.isfinite(msg.depth)
                assert raw.encoding == "16UC1" and not mm[~finite].any()
                np.testing.assert_allclose(mm[finite], msg.depth[finite] * 1000, atol=0.5)
            checked += 1
    assert checked == 8


def test_bag_info_rates_follow_the_stamps_not_a_burst_at_the_start(tmp_path) -> None:
    """A recorder that starts with the graph receives the frames queued meanwhile at once:
    30 frames stamped 1/30 s apart, the first ten logged within 1 ms, are 30 Hz."""
    path = str(tmp_path / "a.mcap")
    items = [(t, msg) for t, msg in _messages(30) if t == "/env/left/image"]
    for k, (_, msg) in enumerate(items):
        msg.header.stamp = 1_800_000_000.0 + k / 30
    log = [1_000_000_000 + k * 100_000 if k < 10 else 1_000_000_000 + k * 33_333_333
           for k in range(30)]
    _write_at(path, [(t, topic, msg) for t, (topic, msg) in zip(log, items, strict=True)],
              "lossless")
    rates = {c.topic: c.rate_hz for c in read_info(path).channels}
    assert rates["/cambio/env/left/image"] == pytest.approx(30, rel=1e-3)
    assert rates["/env/left/calibration"] == pytest.approx(30, rel=1e-3)


@pytest.mark.parametrize("profile", ["lossless", "full", "small"])
def test_bag_info_and_the_recorder_give_the_files_size_and_rate(tmp_path, capsys,
                                                                 profile) -> None:
    """The line both print (the recorder prints it from the finished file): the messages
    written, the file's size, the span of their log times and the size per second of it."""
    from cambio.cli.main import main

    path = tmp_path / "a.mcap"
    items = _messages(10)
    log = [1_000_000_000 + k * 250_000_000 for k in range(len(items))]  # 9.75 s
    _write_at(str(path), [(t, topic, msg) for t, (topic, msg) in zip(log, items, strict=True)],
              profile)
    info = read_info(str(path))
    size = path.stat().st_size
    assert (info.size, info.recorded) == (size, 40)
    assert info.duration_s == pytest.approx(9.75)
    assert info.mb_per_s == pytest.approx(size / 1e6 / 9.75)
    assert info.summary() == (f"40 messages, {size / 1e6:.1f} MB in 9.8 s "
                              f"({size / 1e6 / 9.75:.2f} MB per second of run)")
    assert main(["bag", "info", str(path)]) == 0
    assert f"recorded:  {info.summary()}" in capsys.readouterr().out


def test_a_file_of_the_first_format_is_still_read(tmp_path) -> None:
    """A recording as cambio wrote it before the compact records (lossless channels of
    encoding cambio.frames, raw Foxglove views), written here with the mcap writer."""
    path = tmp_path / "old.mcap"
    items = _messages(5)
    with open(path, "wb") as f:
        writer = McapWriter(f)
        writer.start(profile="cambio", library="cambio")
        schema = writer.register_schema("cambio/Image", "cambio.msgpack", b"{}")
        channel = writer.register_channel("/cambio/env/left/image", "cambio.frames", schema)
        images = [msg for topic, msg in items if topic == "/env/left/image"]
        for k, msg in enumerate(images):
            writer.add_message(channel, 1_000 + k, pack_frames(encode("/env/left/image", msg)[1:]),
                               1_000 + k)
        writer.finish()
    back = list(iter_recorded(str(path)))
    assert [[bytes(f) for f in r.frames] for r in back] == [
        [bytes(f) for f in encode("/env/left/image", msg)[1:]] for msg in images]


def test_a_lossless_channel_of_an_unknown_encoding_is_refused_with_the_reason(tmp_path,
                                                                              capsys) -> None:
    from cambio.cli.main import main

    path = tmp_path / "new.mcap"
    with open(path, "wb") as f:
        writer = McapWriter(f)
        writer.start(profile="cambio", library="cambio")
        schema = writer.register_schema("cambio/Image", "cambio.msgpack", b"{}")
        channel = writer.register_channel("/cambio/env/left/image", "cambio.frames.v9", schema)
        writer.add_message(channel, 1_000, b"\0" * 16, 1_000)
        writer.finish()
    with pytest.raises(BagError, match="stored as 'cambio.frames.v9', which this version"):
        list(iter_recorded(str(path)))
    assert main(["bag", "info", str(path)]) == 0
    assert "unreadable (cambio.frames.v9)" in capsys.readouterr().out
    assert main(["bag", "play", str(path)]) == 2
    assert "which this version of cambio cannot read" in capsys.readouterr().err


@pytest.mark.parametrize("data, reason", [
    (b"", "shorter"), (b"\0\0\0\0", "announces 0 frames"),
    (b"\1\0\0\0\0\0" + (5).to_bytes(8, "little") + b"abc", "add up to 5 bytes, 3 stored"),
    (b"\1\0\0\0\7\0" + (3).to_bytes(8, "little") + b"abc", "unknown frame codec 7")])
def test_malformed_compact_records_are_refused_with_the_reason(data: bytes, reason: str) -> None:
    with pytest.raises(BagError, match=reason):
        unpack_compact(data)


def test_unknown_profiles_are_refused(tmp_path) -> None:
    with pytest.raises(BagError, match="unknown recording profile 'tiny'"):
        BagWriter(str(tmp_path / "a.mcap"), profile="tiny")


@pytest.mark.parametrize("profile", ["lossless", "full", "small"])
def test_a_picture_whose_frames_do_not_match_its_body_is_stored_as_it_came(tmp_path,
                                                                          profile) -> None:
    """A depth body that points at a missing payload, or at one of another size: recorded
    exactly, and the next messages too."""
    import msgpack

    depth = m.Depth(camera=_camera(), depth=np.ones((6, 8), np.float32),
                    ids=np.zeros((6, 8), np.uint16))
    depth.header.stamp = 1_800_000_000.0
    depth.stamped(1)
    body, *payloads = encode("/env/left/depth", depth)[1:]
    doc = msgpack.unpackb(bytes(body))
    doc["fields"]["depth"]["__ndarray__"] = 7
    bad = [[msgpack.packb(doc), *payloads], [bytes(body), b"\1\2\3", bytes(payloads[1])]]
    path = str(tmp_path / "a.mcap")
    writer = BagWriter(path, profile=profile, view=ViewConverter())
    for k, frames in enumerate([*bad, encode("/env/left/depth", depth)[1:]]):
        writer.write("/env/left/depth", frames, 1_000 + k)
    writer.close()
    back = [[bytes(f) for f in r.frames] for r in iter_recorded(path)]
    assert back[:2] == [[bytes(f) for f in frames] for frames in bad]
    assert len(back) == 3 and writer.stats.undecodable == 2


def _recording_doc() -> str:
    from pathlib import Path

    return (Path(__file__).resolve().parents[1] / "docs" / "recording.md").read_text()


def test_the_recording_docs_commands_parse_and_name_the_profiles_there_are() -> None:
    """Each ``cambio bag``/``cambio launch`` line of docs/recording.md's first example is a
    command cambio accepts (a profile named there exists), and its profile table lists
    exactly the writer's profiles, the default first."""
    import re
    import shlex

    from cambio.bag.file import DEFAULT_PROFILE, PROFILES
    from cambio.cli.main import build_parser
    from cambio.launcher import load_launch

    doc = _recording_doc()
    block = doc.split("```sh\n", 1)[1].split("```", 1)[0]
    commands = [shlex.split(line, comments=True) for line in block.splitlines()]
    bag = [c[1:] for c in commands if c[:2] == ["cambio", "bag"]]
    assert len(bag) >= 8 and any("--profile" in c for c in bag)
    parser = build_parser()
    for argv in bag:
        args = parser.parse_args(argv)
        assert args.verb == "bag" and getattr(args, "profile", DEFAULT_PROFILE) in PROFILES
    for c in commands:
        if c[:3] == ["cambio", "launch", "default"]:
            given = dict(a.split(":=", 1) for a in c[3:])
            (recorder,) = [n for n in load_launch("default", given).nodes
                           if n.name == "recorder"]
            assert recorder.parameters["profile"] == given.get("record_profile",
                                                               DEFAULT_PROFILE)
    table = doc.split("## Profiles", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `(\w+)`", table, re.MULTILINE)
    assert tuple(rows) == PROFILES and rows[0] == DEFAULT_PROFILE


@pytest.mark.parametrize("profile", ["lossless", "full", "small"])
def test_messages_stored_plain_replay_exactly_without_views_and_are_counted(tmp_path,
                                                                            profile) -> None:
    """A writer catching up stores some messages plain: read back they equal the fully
    stored run's, they have no Foxglove view, and the file counts them by topic."""
    from cambio.bag.file import plain_counts

    items = _messages(12)  # 12 of each of 4 topics
    plain_at = {k for k in range(len(items)) if k % 3 == 1}
    paths = {}
    for name, chosen in (("full", set()), ("plain", plain_at)):
        path = paths[name] = str(tmp_path / f"{name}.mcap")
        writer = BagWriter(path, view=ViewConverter(), profile=profile)
        for k, (topic, msg) in enumerate(items):
            writer.write(topic, encode(topic, msg)[1:], 1_000_000_000 + k * 1_000_000,
                         plain=k in chosen)
        writer.close()
    back = {name: [[bytes(f) for f in r.frames] for r in iter_recorded(path)]
            for name, path in paths.items()}
    assert back["plain"] == back["full"] and len(back["plain"]) == len(items)
    expected: dict[str, int] = {}
    for k in plain_at:
        expected[items[k][0]] = expected.get(items[k][0], 0) + 1
    assert plain_counts(paths["plain"]) == expected and plain_counts(paths["full"]) == {}
    views = {c.topic: c.count for c in read_info(paths["plain"]).channels}
    for topic in ("/head/joint_states", "/gaze/state", "/env/left/image"):
        assert views[topic] == 12 - expected[topic], topic
    if profile != "full":  # plain records store changed frames raw: no compression, no PNG
        with open(paths["plain"], "rb") as f:
            codecs = {s.codec for _, ch, msg in make_reader(f).iter_messages(
                topics=["/cambio/env/left/image"]) for s in unpack_compact(msg.data)}
        assert VIEW in codecs and RAW in codecs


def test_the_pacer_schedules_at_the_rate_and_reports_what_it_did() -> None:
    """On a simulated clock: each message due its recorded spacing divided by the rate after
    the first; the report gives the sends' span, the schedule's and the lateness exactly."""
    from cambio.bag.pace import Pacer

    logs = [5_000_000_000 + int(t * 1e9) for t in (0.0, 0.1, 0.35, 1.0, 2.0)]
    pacer = Pacer(2.0)
    pacer.begin(logs[0], 100.0)
    assert [pacer.due(t) for t in logs] == pytest.approx([100.0, 100.05, 100.175, 100.5, 101.0],
                                                         abs=1e-12)
    late = [0.0, 0.002, 0.0, 0.010, 0.004]
    for t, extra in zip(logs, late, strict=True):
        pacer.sent(t, pacer.due(t) + extra)
    report = pacer.report()
    assert report.sent == 5
    assert report.scheduled_span_s == pytest.approx(1.0, abs=1e-12)
    assert report.sent_span_s == pytest.approx(1.004, abs=1e-12)
    assert (report.late_min_s, report.late_max_s) == pytest.approx((0.0, 0.010), abs=1e-12)
    assert report.late_median_s == pytest.approx(0.002, abs=1e-12)
    assert "scheduled 1.000000 s at 2x" in report.line(2.0)
    # a second pass (looping) starts its schedule again at its own first send
    pacer.begin(logs[0], 200.0)
    assert pacer.due(logs[3]) == pytest.approx(200.5, abs=1e-12)
    pacer.sent(logs[0], 200.0)
    pacer.sent(logs[1], 200.05)
    assert pacer.report().sent == 7 and pacer.report().scheduled_span_s == pytest.approx(0.05)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="replay rate"):
            Pacer(bad)
