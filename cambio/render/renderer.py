"""Headless OpenGL rendering of a scene with moderngl (EGL; Mesa's llvmpipe on a CPU).

One GL context per process, shared by every :class:`Renderer`. Each render returns the colour
image (H×W×3 uint8, row 0 at the top) and the depth image (H×W float32: metres along the
optical axis, ``inf`` on background), which each fragment writes itself (1 / gl_FragCoord.w,
the clip w being the optical z), beside its object id, into a second colour attachment of the
same framebuffer: :meth:`Renderer.render_ids` returns that object-identity image too (H×W
uint16: the id of the object each pixel shows, :meth:`cambio.render.scene.Scene.object_ids`).
The depth buffer serves the depth test alone. Lighting: one directional light plus ambient,
per fragment.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from cambio.camera import DEFAULT_FAR, DEFAULT_NEAR, camera_info, look_at
from cambio.kinematics import (
    JOINT_NAMES,
    HeadDescription,
    eye_poses,
    neck_pose,
    optical_pose,
    trans,
)
from cambio.messages import SELF_ID, CameraInfo
from cambio.messages.topics import BODY_CAMERA

from . import mesh as meshes
from .scene import AvatarSpec, Scene

# Every mesh is drawn instanced: one draw call per mesh per camera, each instance (an object,
# an avatar's part) with its own clip_T_object, normal matrix and material (:class:`_Item`)
_VERTEX = """
#version 330
in vec3 in_pos;
in vec3 in_normal;
in mat4 i_mvp;
in mat3 i_normal;
in vec3 i_color;
in float i_id;
in float i_eye;
in vec3 i_iris;
in float i_lid;
in vec3 i_skin;
out vec3 v_normal;
out vec3 v_local;
flat out vec3 v_color;
flat out float v_id;
flat out float v_eye;
flat out vec3 v_iris;
flat out float v_lid;
flat out vec3 v_skin;
void main() {
    gl_Position = i_mvp * vec4(in_pos, 1.0);
    v_normal = i_normal * in_normal;
    v_local = in_pos;
    v_color = i_color;
    v_id = i_id;
    v_eye = i_eye;
    v_iris = i_iris;
    v_lid = i_lid;
    v_skin = i_skin;
}
"""

# an eye (v_eye = 1) paints an eyeball: pupil and iris around its local +x axis (the optical
# axis), and the eyelid (skin) over the part of it above v_lid on its local +z axis (up)
_FRAGMENT = """
#version 330
uniform vec3 u_light;
uniform float u_ambient;
in vec3 v_normal;
in vec3 v_local;
flat in vec3 v_color;
flat in float v_id;
flat in float v_eye;
flat in vec3 v_iris;
flat in float v_lid;
flat in vec3 v_skin;
layout(location = 0) out vec4 f_color;
layout(location = 1) out vec2 f_depth_id;
void main() {
    f_depth_id = vec2(1.0 / gl_FragCoord.w, v_id);  // 1 / w: metres along the optical axis
    vec3 albedo = v_color;
    if (v_eye > 0.5) {
        vec3 d = normalize(v_local);
        albedo = d.x > 0.975 ? vec3(0.02) : (d.x > 0.87 ? v_iris : vec3(0.96));
        if (d.z > v_lid) albedo = v_skin;
    }
    float diffuse = max(dot(normalize(v_normal), u_light), 0.0);
    f_color = vec4(albedo * (u_ambient + (1.0 - u_ambient) * diffuse), 1.0);
}
"""
_INSTANCE_FORMAT = "16f 9f 3f 1f 1f 3f 1f 3f /i"
_INSTANCE_ATTRIBUTES = ("i_mvp", "i_normal", "i_color", "i_id", "i_eye", "i_iris", "i_lid",
                        "i_skin")
_INSTANCE_FLOATS = 37  # 16 of clip_T_object, then an item's 21 of :attr:`_Item.attributes`

EYE_RADIUS = 0.012
"""Radius (m) of an avatar's eyeball."""
TORSO_SIZE = (0.2, 0.36, 0.4)
"""An avatar's torso: a box [x, y, z] (m)."""
NECK_SIZE = (0.045, 0.12)
"""An avatar's neck: a cylinder [radius, height] (m)."""
PUPIL_COS = 0.975
"""Cosine of the pupil's angular radius seen from the eyeball's centre."""
LID_OPEN_Z = 1.001
LID_SHUT_Z = -1.001
"""The upper eyelid's edge, as the height (local +z, in eyeball radii) above which the lid
covers the eyeball: at LID_OPEN_Z with the lids open (none of it), at LID_SHUT_Z shut (all of
it), linear in the opening between. The lid turns with the eye's tilt, as a person's does."""


SELF_COLOR = (0.85, 0.68, 0.55)
"""The skin of the agent's own head, as the overview (and the agents of a group) see it."""
SELF_IRIS = (0.35, 0.25, 0.15)
"""The irises of the agent's own eyes."""


def lid_edge(opening: float) -> float:
    """The lid's edge height (eyeball radii, :data:`LID_OPEN_Z`) at ``opening`` (0 shut, 1
    open)."""
    return LID_SHUT_Z + min(max(opening, 0.0), 1.0) * (LID_OPEN_Z - LID_SHUT_Z)

_CONTEXT = None


def shared_context():
    """The process' headless GL context (created on first use)."""
    global _CONTEXT
    if _CONTEXT is None:
        import moderngl

        try:
            _CONTEXT = moderngl.create_standalone_context(backend="egl", require=330)
        except Exception as exc:  # moderngl raises plain Exception when EGL is missing
            raise RuntimeError(
                "cannot create a headless OpenGL 3.3 context through EGL "
                f"({exc}); install Mesa's EGL and its llvmpipe CPU renderer: scripts/setup.sh, "
                "or on Debian/Ubuntu apt-get install libegl1 libgl1 libegl-mesa0 "
                "libgl1-mesa-dri libgbm1 libegl-dev libgl-dev") from exc
    return _CONTEXT


@dataclasses.dataclass
class _Item:
    """One instance of a mesh: at world_T_object ``model``, with its colour and id (and an
    eye's iris, lid edge and lid colour)."""

    mesh: str
    model: np.ndarray
    color: tuple[float, float, float]
    id: int = 0
    eye: bool = False
    iris: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lid: float = LID_OPEN_Z  # an eye's lid edge (:func:`lid_edge`)
    skin: tuple[float, float, float] = (0.0, 0.0, 0.0)  # an eye's lid colour

    def __post_init__(self) -> None:
        # normals transform by the inverse transpose (the shell and eyes are scaled spheres);
        # GL reads matrices column-major, hence the transpose
        normal = np.linalg.inv(self.model[:3, :3]).T
        self.attributes = np.concatenate([
            normal.T.reshape(-1), self.color, [self.id, float(self.eye)], self.iris,
            [self.lid], self.skin]).astype(np.float32)
        """The instance's attributes after its clip_T_object (``_INSTANCE_FORMAT``)."""
        self.reach = float(np.linalg.norm(self.model[:3, :3]))
        """How far from its origin (m) a point of the mesh within a unit of the mesh's own
        origin can be (the Frobenius norm bounds every stretch of the model matrix)."""


def gl_projection(camera: CameraInfo) -> np.ndarray:
    """clip_T_optical: maps the optical frame (z forward, y down) to GL clip space so that the
    framebuffer, read bottom-up and flipped, matches the camera's pixel grid."""
    w, h, n, f = camera.width, camera.height, camera.near, camera.far
    return np.array([
        [2.0 * camera.fx / w, 0.0, 2.0 * camera.cx / w - 1.0, 0.0],
        [0.0, -2.0 * camera.fy / h, 1.0 - 2.0 * camera.cy / h, 0.0],
        [0.0, 0.0, (f + n) / (f - n), -2.0 * f * n / (f - n)],
        [0.0, 0.0, 1.0, 0.0]])


def avatar_parts(head: HeadDescription, joints: Mapping[str, float], base: np.ndarray,
                 color: tuple[float, float, float],
                 iris: tuple[float, float, float], ident: int = 0,
                 eyelid: float = 1.0) -> list[_Item]:
    """Torso, neck, head shell and the two eyeballs of a head at ``joints``, all with the
    object id ``ident``, the eyeballs under lids of the skin's colour open by ``eyelid`` (1
    open, 0 shut). Meshes: ``avatar_torso`` (box), ``avatar_neck`` (cylinder),
    ``avatar_shell`` and ``avatar_eye`` (unit spheres scaled by the model matrix)."""
    neck = neck_pose(head, joints, base)
    ox, _, oz = head.tilt_axis_offset
    half_width = max(0.075, max(abs(y) for y in head.eye_y.values()) + 0.04)
    shell = neck @ trans(ox - 0.085, 0.0, oz) @ np.diag([0.09, half_width, 0.115, 1.0])
    clothes = (0.3, 0.32, 0.4)
    items = [_Item("avatar_torso", base @ trans(-0.01, 0.0, -0.32), clothes, ident),
             _Item("avatar_neck", neck @ trans(0.0, 0.0, -0.06), color, ident),
             _Item("avatar_shell", shell, color, ident)]
    scale = np.diag([EYE_RADIUS, EYE_RADIUS, EYE_RADIUS, 1.0])
    for pose in eye_poses(head, joints, base).values():
        items.append(_Item("avatar_eye", pose @ scale, (1.0, 1.0, 1.0), ident, eye=True,
                           iris=iris, lid=lid_edge(eyelid), skin=color))
    return items


class Renderer:
    """Renders a :class:`Scene` plus the agent's own head (on its body, at ``base`` =
    world_T_base, the world origin until :meth:`set_base`) and the scene's avatars at their
    current joint positions.

    The agent's own head shows only in cameras rendered with ``show_self=True`` (the overview):
    its eye cameras sit inside its eyeballs, its body camera inside its neck; so its own
    eyelids (:meth:`set_eyelid`) show on its avatar and never in its own eye images.
    """

    def __init__(self, scene: Scene, head: HeadDescription | None = None,
                 tol: float = meshes.DEFAULT_TOL):
        self.scene = scene
        self.head = head or HeadDescription()
        self.joints: dict[str, float] = dict.fromkeys(JOINT_NAMES, 0.0)
        self.base = np.eye(4)
        self.avatar_joints = {a.name: dict(a.joints) for a in scene.avatars}
        self.eyelid = 1.0  # the agent's own lids' opening (1 open, 0 shut)
        self.avatar_eyelids = {a.name: 1.0 for a in scene.avatars}
        self.ctx = shared_context()
        self.prog = self.ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        self._parts: dict[str, tuple[tuple, list[_Item]]] = {}  # avatar -> (state, parts)
        self._own: tuple[tuple, list[_Item]] | None = None  # the agent's own (state, parts)
        self._vaos: dict[str, tuple] = {}
        self._mesh_radius: dict[str, float] = {}  # farthest vertex from the mesh's origin (m)
        self._targets: dict[tuple[int, int], tuple] = {}
        self._static: list[_Item] = []
        self._last_views: dict[tuple[str, bool, str], tuple[tuple, tuple]] = {}
        self.ids = scene.object_ids()
        for obj in scene.objects:
            key = f"object:{obj.name}"
            self._upload(key, meshes.primitive(obj.shape, obj.dims, tol))
            self._static.append(_Item(key, obj.pose, obj.color, self.ids[obj.name]))
        self._upload("avatar_torso", meshes.box(TORSO_SIZE))
        self._upload("avatar_neck", meshes.cylinder(*NECK_SIZE, tol=1e-3))
        self._upload("avatar_shell", meshes.sphere(1.0, tol=1e-3 / 0.12))
        self._upload("avatar_eye", meshes.sphere(1.0, tol=2e-4 / EYE_RADIUS))

    # --- state -----------------------------------------------------------------------------

    def set_joints(self, joints: Mapping[str, float], avatar: str | None = None) -> None:
        """Set joint positions (rad) of the agent's head, or of the avatar named ``avatar``;
        values are clamped to that head's limits, missing joints keep their value."""
        if avatar is None:
            head, target = self.head, self.joints
        else:
            if avatar not in self.avatar_joints:
                raise KeyError(f"no avatar named {avatar!r} in the scene")
            head, target = self.scene.avatar(avatar).head, self.avatar_joints[avatar]
        for name, value in joints.items():
            if name not in head.limits:
                raise KeyError(f"unknown joint {name!r} (expected one of {list(JOINT_NAMES)})")
            if math.isfinite(value):
                target[name] = head.limits[name].clamp(float(value))

    def set_eyelid(self, opening: float, avatar: str | None = None) -> None:
        """Set the eyelids' opening (1 open, 0 shut) of the agent's head, or of the avatar
        named ``avatar``; ValueError for an opening outside [0, 1]."""
        if not 0.0 <= opening <= 1.0:
            raise ValueError(f"eyelid opening must be in [0, 1] (0 shut, 1 open), got {opening}")
        if avatar is None:
            self.eyelid = float(opening)
        elif avatar not in self.avatar_eyelids:
            raise KeyError(f"no avatar named {avatar!r} in the scene")
        else:
            self.avatar_eyelids[avatar] = float(opening)

    def set_base(self, base: np.ndarray) -> None:
        """Place the agent's body: ``base`` is world_T_base (4×4, the head description's base
        frame, :func:`cambio.kinematics.body_pose`)."""
        base = np.asarray(base, dtype=float)
        if base.shape != (4, 4) or not np.all(np.isfinite(base)):
            raise ValueError(f"body pose must be a finite 4×4 transform, got {base!r}")
        self.base = base.copy()

    # --- cameras ---------------------------------------------------------------------------

    def eye_cameras(self, width: int = 256, height: int = 256, fov_deg: float = 60.0,
                    near: float = DEFAULT_NEAR, far: float = DEFAULT_FAR) -> dict[str, CameraInfo]:
        """The agent's ``left`` and ``right`` eye cameras at the current joint positions."""
        return {eye: camera_info(eye, width, height, fov_deg, optical_pose(pose), near, far)
                for eye, pose in eye_poses(self.head, self.joints, self.base).items()}

    def avatar_eye_cameras(self, avatar: str, width: int = 256, height: int = 256,
                           fov_deg: float = 60.0, near: float = DEFAULT_NEAR,
                           far: float = DEFAULT_FAR) -> dict[str, CameraInfo]:
        """The ``left`` and ``right`` eye cameras of the avatar named ``avatar`` (an agent of a
        group) at its current joints; KeyError for a name the scene has no avatar of."""
        av = self.scene.avatar(avatar)
        return {eye: camera_info(eye, width, height, fov_deg, optical_pose(pose), near, far)
                for eye, pose in eye_poses(av.head, self.avatar_joints[avatar], av.base).items()}

    def body_camera(self, width: int = 128, height: int = 64, fov_deg: float = 100.0,
                    near: float = DEFAULT_NEAR, far: float = DEFAULT_FAR) -> CameraInfo:
        """The agent's ``body`` camera: at the body's origin, level, looking along the body's
        +x (its optical frame is the base frame's, z along base +x)."""
        self.check_image_size(width, height, "body camera")
        return camera_info(BODY_CAMERA, width, height, fov_deg, optical_pose(self.base), near,
                           far)

    def overview_camera(self, width: int | None = None, height: int | None = None,
                        fov_deg: float | None = None, position=None, look_at_point=None,
                        ) -> CameraInfo:
        """The overview camera of the scene file, with any of its settings overridden."""
        o = self.scene.overview
        self.check_image_size(width or o.width, height or o.height, "overview")
        pose = look_at(o.position if position is None else position,
                       o.look_at if look_at_point is None else look_at_point)
        return camera_info("overview", width or o.width, height or o.height,
                           fov_deg or o.fov_deg, pose, DEFAULT_NEAR, 50.0)

    def max_image_size(self) -> int:
        """The largest width or height (pixels) this GL implementation renders."""
        info = self.ctx.info
        viewport = info.get("GL_MAX_VIEWPORT_DIMS", (1 << 30, 1 << 30))
        return int(min(info["GL_MAX_RENDERBUFFER_SIZE"], info["GL_MAX_TEXTURE_SIZE"],
                       *viewport))

    def check_image_size(self, width: int, height: int, what: str) -> None:
        """Raise ValueError unless a ``width``×``height`` image can be rendered here and sent
        (its depth image within the wire format's array limit)."""
        from cambio.messages.wire import MAX_ARRAY_BYTES

        limit = self.max_image_size()
        if not (0 < width <= limit and 0 < height <= limit):
            raise ValueError(f"{what} image {width}×{height} is larger than this GL "
                             f"implementation renders ({limit}×{limit} at most)")
        if width * height * 4 > MAX_ARRAY_BYTES:
            raise ValueError(f"{what} image {width}×{height}: its depth image would exceed "
                             f"the {MAX_ARRAY_BYTES // 2**20} MiB a message may carry")

    # --- drawing ---------------------------------------------------------------------------

    def render(self, camera: CameraInfo, show_self: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(colour H×W×3 uint8, depth H×W float32 m along the optical axis, inf = background)."""
        rgb, depth_ids = self._read(self._draw_frame(camera, show_self), camera)
        return rgb, np.ascontiguousarray(depth_ids[..., 0])

    def render_ids(self, camera: CameraInfo, show_self: bool = False, hide: str = "",
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(colour, depth, object ids H×W uint16) of one pass: each pixel's id is that of the
        object its colour and depth come from (0 = background, the agent's own head
        :data:`cambio.messages.SELF_ID`). ``hide``: an avatar left out (the one whose eyes
        ``camera`` is). The arrays are read-only: while nothing the view depends on changes,
        the same ones are handed out again (:meth:`_view_key`)."""
        key = self._view_key(camera, show_self, hide)
        kept = self._last_views.get((camera.name, show_self, hide))
        if kept is not None and kept[0] == key:
            return kept[1]
        rgb, depth_ids = self._read(self._draw_frame(camera, show_self, hide), camera)
        out = (rgb, np.ascontiguousarray(depth_ids[..., 0]), depth_ids[..., 1].astype(np.uint16))
        for array in out:
            array.flags.writeable = False  # handed out again while nothing changes
        self._last_views[(camera.name, show_self, hide)] = (key, out)
        return out

    def _view_key(self, camera: CameraInfo, show_self: bool, hide: str = "") -> tuple:
        """Everything a render of ``camera`` depends on: the camera, the agent's joints, lids
        and body, and the avatars' joints and lids (the scene itself is fixed for a renderer).
        An unchanged view is not drawn again (:meth:`render_ids` hands out its last images):
        a camera rendered at a steady rate while nothing moves costs no drawing."""
        return (camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy,
                camera.near, camera.far, tuple(camera.pose), show_self, hide,
                tuple(self.joints.values()), self.eyelid, self.base.tobytes(),
                tuple(tuple(j.values()) for j in self.avatar_joints.values()),
                tuple(self.avatar_eyelids.values()))

    def _draw_frame(self, camera: CameraInfo, show_self: bool, hide: str = ""):
        fbo = self._target(camera.width, camera.height)[0]
        self._clear(fbo)
        view_proj = gl_projection(camera) @ np.linalg.inv(camera.pose_matrix())
        by_mesh: dict[str, list[_Item]] = {}
        for item in self._in_view(self._items(show_self, hide), camera):
            by_mesh.setdefault(item.mesh, []).append(item)
        for mesh, items in reversed(by_mesh.items()):  # the room's planes last: fewer
            self._draw(mesh, items, view_proj)         # fragments shaded behind the avatars
        return fbo

    @staticmethod
    def _read(fbo, camera: CameraInfo) -> tuple[np.ndarray, np.ndarray]:
        """The colour image (H×W×3) and the depth and id planes (a view, H×W×2 float32) of the
        frame drawn in ``fbo``, row 0 at the top (GL's rows go bottom-up)."""
        h, w = camera.height, camera.width
        rgb = np.frombuffer(fbo.read(components=3, alignment=1), np.uint8).reshape(h, w, 3)
        depth_ids = np.frombuffer(fbo.read(components=2, attachment=1, dtype="f4", alignment=1),
                                  np.float32).reshape(h, w, 2)
        return np.ascontiguousarray(rgb[::-1]), depth_ids[::-1]

    def _in_view(self, items: list[_Item], camera: CameraInfo) -> list[_Item]:
        """The items whose bounding spheres reach into ``camera``'s view (between its near and
        far planes, inside its image's edges): the others would draw no pixel of it."""
        if not items:
            return items
        pose = camera.pose_matrix()
        centres = np.array([item.model[:3, 3] for item in items])
        radii = np.array([item.reach * self._mesh_radius[item.mesh] for item in items])
        x, y, z = ((centres - pose[:3, 3]) @ pose[:3, :3]).T  # in the optical frame
        w, h, fx, fy, cx, cy = (camera.width, camera.height, camera.fx, camera.fy, camera.cx,
                                camera.cy)
        inside = (z > camera.near - radii) & (z < camera.far + radii)
        for a, b, c in ((fx, 0.0, cx), (-fx, 0.0, w - cx), (0.0, fy, cy), (0.0, -fy, h - cy)):
            inside &= (a * x + b * y + c * z) > -radii * math.hypot(a, b, c)
        return [item for item, keep in zip(items, inside, strict=True) if keep]

    def _clear(self, fbo) -> None:
        fbo.use()
        # depth and ids are float (ids exact below 2**24) so that clearing them is defined:
        # all to (inf, 0), then the colour attachment alone to the background
        fbo.color_mask = ((True,) * 4, (True,) * 4)
        fbo.clear(math.inf, 0.0, 0.0, 0.0, depth=1.0)
        fbo.color_mask = ((True,) * 4, (False,) * 4)
        fbo.clear(*self.scene.background, 1.0, depth=1.0)
        fbo.color_mask = ((True,) * 4, (True,) * 4)
        self.ctx.enable(self.ctx.DEPTH_TEST | self.ctx.CULL_FACE)
        light = self.scene.light
        direction = np.asarray(light.direction, dtype=float)
        self.prog["u_light"].value = tuple(direction / np.linalg.norm(direction))
        self.prog["u_ambient"].value = light.ambient

    def release(self) -> None:
        """Free this renderer's GPU objects (the shared context stays)."""
        for objects in self._vaos.values():
            for obj in objects:
                obj.release()
        for target in self._targets.values():
            for obj in target:
                obj.release()
        self.prog.release()
        self._vaos.clear()
        self._targets.clear()

    def _items(self, show_self: bool, hide: str = "") -> list[_Item]:
        items = list(self._static)
        for av in self.scene.avatars:
            if av.name != hide:
                items += self._avatar_items(av)
        if show_self:
            items += self._own_items()
        return items

    def _own_items(self) -> list[_Item]:
        """The agent's own head at its joints, lids and body (kept while they hold: a group's
        renderer shows it in every other agent's eyes)."""
        key = (tuple(self.joints.values()), self.eyelid, self.base.tobytes())
        if self._own is None or self._own[0] != key:
            self._own = (key, avatar_parts(self.head, self.joints, self.base, SELF_COLOR,
                                           SELF_IRIS, SELF_ID, self.eyelid))
        return self._own[1]

    def _avatar_items(self, av: AvatarSpec) -> list[_Item]:
        """The avatar's parts at its current joints and lids (kept while they hold: a group's
        eyes render every avatar once per agent and eye)."""
        key = (tuple(self.avatar_joints[av.name].values()), self.avatar_eyelids[av.name])
        kept = self._parts.get(av.name)
        if kept is None or kept[0] != key:
            kept = (key, avatar_parts(av.head, self.avatar_joints[av.name], av.base, av.color,
                                      av.iris_color, self.ids[av.name],
                                      self.avatar_eyelids[av.name]))
            self._parts[av.name] = kept
        return kept[1]

    def _draw(self, mesh: str, items: list[_Item], view_proj: np.ndarray) -> None:
        """One instanced draw of ``mesh``: an instance per item, its clip_T_object computed
        here in float64."""
        vao, _, _, instances = self._vaos[mesh]
        data = np.empty((len(items), _INSTANCE_FLOATS), np.float32)
        mvp = view_proj @ np.stack([item.model for item in items])
        data[:, :16] = mvp.transpose(0, 2, 1).reshape(len(items), 16)  # column-major
        data[:, 16:] = np.stack([item.attributes for item in items])
        if instances.size < data.nbytes:
            instances.orphan(data.nbytes)
        instances.write(data.tobytes())
        vao.render(instances=len(items))

    def _upload(self, key: str, mesh: meshes.Mesh) -> None:
        self._mesh_radius[key] = float(np.linalg.norm(mesh.positions, axis=1).max())
        vbo = self.ctx.buffer(mesh.interleaved().tobytes())
        ibo = self.ctx.buffer(mesh.triangles.astype(np.uint32).tobytes())
        instances = self.ctx.buffer(reserve=_INSTANCE_FLOATS * 4, dynamic=True)
        vao = self.ctx.vertex_array(self.prog, [(vbo, "3f 3f", "in_pos", "in_normal"),
                                                (instances, _INSTANCE_FORMAT,
                                                 *_INSTANCE_ATTRIBUTES)],
                                    ibo, index_element_size=4)
        self._vaos[key] = (vao, vbo, ibo, instances)

    def _target(self, width: int, height: int) -> tuple:
        key = (width, height)
        if key not in self._targets:
            color = self.ctx.renderbuffer(key, components=3)
            ids = self.ctx.renderbuffer(key, components=2, dtype="f4")
            depth = self.ctx.depth_renderbuffer(key)
            self._targets[key] = (self.ctx.framebuffer([color, ids], depth), color, ids, depth)
        return self._targets[key]
