"""The digital twin: robot + object + support + camera as a MuJoCo model (paper Sec. III-A).

:class:`Scene` is the record (robot start pose, :class:`~genhoi.objects.ObjectModel` and its world
pose, :class:`~genhoi.camera.CameraSpec`); :func:`build_spec` turns it into an ``mujoco.MjSpec``:

- the G1 from the vendored MJCF (its spec is the base of the scene, so every robot name —
  bodies, joints, ``left_palm``/``right_palm`` sites, actuators — is kept unprefixed);
- ``floor``: an infinite plane (the G1's explicit foot–floor contact pairs reference it; MuJoCo
  then generates those geom pairs once, through the tuned pairs — measured: 24 foot contacts
  either way — and the rest of the robot, e.g. a kneeling knee, collides with it normally);
- lights and a sky;
- ``object``: a free body (free joint ``object_joint``) with the object's mass and inertia at
  its centroid, primitive collision geoms ``object_collision_<i>`` (group 3, hidden in renders)
  and the visual mesh ``object_visual`` (group 2);
- ``support``: a static body + box geom (the stand, group 0) when the object is above the floor
  (:attr:`Scene.support`: the stand reaches up to the object's lowest point);
- a fixed camera named ``CameraSpec.name`` looking at the robot–object midpoint;
- keyframe ``initial`` = the scene's start state.

``qpos`` layout of the scene model: ``[0:36]`` the robot (root position, root quaternion
**wxyz**, 29 joints), ``[36:43]`` the object's free joint (position of its centroid, quaternion
**wxyz**), world frame.

Rendering (:class:`SceneRenderer`) gives RGB ``(H, W, 3) uint8``, metric depth ``(H, W) float32``
(m along the optical axis; ``np.inf`` where no geometry is hit, i.e. the sky — the floor has a
depth) and a segmentation ``(H, W) uint8`` of :class:`SegmentLabel` values. Colour comes in two
qualities (:class:`RenderQuality`): FAST (no shadows, no multisampling, ~0.1 s per 640×480 frame
with the software renderer: videos) and FINE (shadows, 4× multisampling, ~1 s: the first frame).
"""

from __future__ import annotations

import copy
import enum
import functools
import shutil
import weakref
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from .camera import MUJOCO_FROM_OPENCV, Camera, CameraSpec, intrinsics_from_fovy
from .errors import InvalidInputError, ShapeError, UnknownNameError
from .objects import ObjectModel, ShapeKind, Support, SupportKind, get_object
from .robot import RobotSpec, g1_spec
from .trajectory import atomic_write

OBJECT_BODY = "object"
OBJECT_JOINT = "object_joint"
OBJECT_MESH = "object_mesh"
OBJECT_VISUAL_GEOM = "object_visual"
SUPPORT_BODY = "support"
FLOOR_GEOM = "floor"
INITIAL_KEYFRAME = "initial"
#: an object whose lowest point is within this height of the floor rests on the ground (m)
SUPPORT_TOLERANCE = 0.01

#: geom groups: 0 floor/support, 1 robot visuals (MJCF), 2 object visuals, 3 collision shapes
GROUP_ENVIRONMENT, GROUP_ROBOT, GROUP_OBJECT, GROUP_COLLISION = 0, 1, 2, 3

#: the robot's hand bodies (their geoms are the rubber hand + wrist yaw link)
HAND_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link")


class SegmentLabel(enum.IntEnum):
    """Segmentation labels (uint8). The floor and the sky are BACKGROUND."""

    BACKGROUND = 0
    ROBOT = 1
    LEFT_HAND = 2
    RIGHT_HAND = 3
    OBJECT = 4
    SUPPORT = 5


class Visibility(enum.Enum):
    """What a render shows."""

    ALL = "all"
    OBJECT_ONLY = "object_only"  #: only the object's visual geoms (no robot, floor, stand)


class MeshAssets(enum.Enum):
    """How :func:`export_scene` makes ``scene.xml`` find the robot meshes."""

    REFERENCE = "reference"  #: absolute path to the installed genhoi assets
    COPY = "copy"  #: copied into ``<out_dir>/meshes`` (a self-contained folder)


# -- the record ------------------------------------------------------------------------------


@dataclass
class Scene:
    """A real-to-sim scene.

    Attributes:
        object: the object model.
        object_pose: 4×4 ``world_from_object`` (m); the object frame's origin is its centroid.
        camera: virtual camera placement.
        robot: the robot description (default the vendored G1).
        robot_qpos: ``(36,)`` robot start configuration (MuJoCo layout, root quaternion wxyz);
            default standing at the origin facing +x with all joints zero.
    """

    object: ObjectModel
    object_pose: np.ndarray
    camera: CameraSpec = field(default_factory=CameraSpec)
    robot: RobotSpec = field(default_factory=g1_spec)
    robot_qpos: np.ndarray | None = None

    def __post_init__(self) -> None:
        pose = np.asarray(self.object_pose, dtype=float)
        if pose.shape != (4, 4):
            raise ShapeError(f"object_pose: expected (4, 4), got {pose.shape}")
        if not np.all(np.isfinite(pose)):
            raise InvalidInputError("object_pose: must be finite")
        rotation = pose[:3, :3]
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0:
            raise InvalidInputError("object_pose: rotation block is not a proper rotation")
        self.object_pose = pose
        if self.robot.mjcf_path is None:
            raise InvalidInputError(f"robot '{self.robot.name}': has no MJCF to simulate")
        if self.robot_qpos is None:
            qpos = np.zeros(self.robot.qpos_len)
            qpos[2] = self.robot.standing_height
            qpos[3] = 1.0
            self.robot_qpos = qpos
        qpos = np.asarray(self.robot_qpos, dtype=float).reshape(-1)
        if qpos.shape != (self.robot.qpos_len,):
            raise ShapeError(f"robot_qpos: expected ({self.robot.qpos_len},), got {qpos.shape}")
        if not np.all(np.isfinite(qpos)):
            raise InvalidInputError("robot_qpos: must be finite")
        qpos = qpos.copy()
        qpos[3:7] /= np.linalg.norm(qpos[3:7])
        self.robot_qpos = qpos
        self.support  # validates the height: raises if the object would sink into the floor
        self._check_in_view()

    def _check_in_view(self) -> None:
        """Raises :class:`InvalidInputError` unless the object's centroid is in front of the camera
        and projects inside its image (else the first frame cannot show the object)."""
        camera = self.camera_model()
        centre = self.object_pose[:3, 3][None]
        depth = float(camera.depth(centre)[0])
        if not depth > 0:
            raise InvalidInputError(f"object_pose: the object's centroid {self.object_pose[:3, 3]} is behind the camera")
        u, v = camera.project(centre)[0]
        if not (0 <= u < camera.width and 0 <= v < camera.height):
            raise InvalidInputError(
                f"object_pose: the object's centroid {self.object_pose[:3, 3]} is outside the camera's view "
                f"(pixel {u:.0f}, {v:.0f} of {camera.width}×{camera.height})"
            )

    @classmethod
    def default(
        cls,
        object_name: str = "box",
        distance: float | None = None,
        azimuth_deg: float = 30.0,
        **camera_fields,
    ) -> Scene:
        """A library object in its paper placement (``distance`` m along +x overrides it), seen
        from ``azimuth_deg``; other :class:`CameraSpec` fields by keyword."""
        model = get_object(object_name)
        return cls(model, model.default_pose(distance), CameraSpec(azimuth_deg=azimuth_deg, **camera_fields))

    @classmethod
    def from_object(
        cls, model: ObjectModel, distance: float | None = None, azimuth_deg: float = 30.0, **camera_fields
    ) -> Scene:
        """Like :meth:`default` for any object model."""
        return cls(model, model.default_pose(distance), CameraSpec(azimuth_deg=azimuth_deg, **camera_fields))

    @property
    def support(self) -> Support:
        """What the object rests on at :attr:`object_pose`: the ground when its lowest point is
        within 1 cm of it, otherwise a box stand reaching up to that point (the object's own
        stand size, or 80 % of its footprint). Raises if the object would sink into the floor."""
        vertices = np.asarray(self.object.mesh.vertices) @ self.object_pose[:3, :3].T + self.object_pose[:3, 3]
        lowest = float(vertices[:, 2].min())
        if lowest < -SUPPORT_TOLERANCE:
            raise InvalidInputError(f"object_pose: the object's lowest point is {-lowest:.3f} m below the floor")
        if lowest <= SUPPORT_TOLERANCE:
            return Support.ground()
        size = self.object.support.size
        if self.object.support.kind is not SupportKind.STAND:
            footprint = self.object.mesh.extents[:2] * 0.8
            size = (float(footprint[0]), float(footprint[1]))
        return Support.stand(lowest, size)

    @property
    def look_at_point(self) -> np.ndarray:
        """(3,) midpoint between the robot root and the object centroid (m, world)."""
        return 0.5 * (self.robot_qpos[:3] + self.object_pose[:3, 3])

    def camera_model(self) -> Camera:
        """The calibrated camera this scene's spec places (identical to :func:`camera_from_model`)."""
        return self.camera.camera(self.look_at_point)

    @property
    def qpos(self) -> np.ndarray:
        """Full start ``qpos`` of the scene model: robot (36) + object free joint (7)."""
        return np.concatenate([self.robot_qpos, pose_to_free_joint(self.object_pose)])


# -- pose helpers ----------------------------------------------------------------------------


def pose_to_free_joint(pose: np.ndarray) -> np.ndarray:
    """4×4 pose → free-joint ``qpos`` (7,): position, quaternion **wxyz**."""
    pose = np.asarray(pose, dtype=float)
    quaternion = np.zeros(4)
    mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(pose[:3, :3]).reshape(9))
    return np.concatenate([pose[:3, 3], quaternion])


def free_joint_to_pose(qpos7) -> np.ndarray:
    """Free-joint ``qpos`` (7,) (position, quaternion **wxyz**) → 4×4 pose."""
    qpos7 = np.asarray(qpos7, dtype=float).reshape(7)
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, qpos7[3:7] / np.linalg.norm(qpos7[3:7]))
    pose = np.eye(4)
    pose[:3, :3] = rotation.reshape(3, 3)
    pose[:3, 3] = qpos7[:3]
    return pose


def object_qpos_address(model: mujoco.MjModel) -> int:
    """Index in ``qpos`` of the object's free joint (7 entries)."""
    return int(model.jnt_qposadr[_id(model, mujoco.mjtObj.mjOBJ_JOINT, OBJECT_JOINT)])


def object_dof_address(model: mujoco.MjModel) -> int:
    """Index in ``qvel`` of the object's free joint (6 entries: linear, angular)."""
    return int(model.jnt_dofadr[_id(model, mujoco.mjtObj.mjOBJ_JOINT, OBJECT_JOINT)])


def set_object_pose(model: mujoco.MjModel, data: mujoco.MjData, pose: np.ndarray) -> None:
    """Writes the object's 4×4 world pose into ``data.qpos`` (and zeroes its velocity)."""
    address = object_qpos_address(model)
    data.qpos[address : address + 7] = pose_to_free_joint(pose)
    dof = object_dof_address(model)
    data.qvel[dof : dof + 6] = 0.0


def get_object_pose(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The object's 4×4 world pose from ``data.qpos``."""
    address = object_qpos_address(model)
    return free_joint_to_pose(data.qpos[address : address + 7])


def set_robot_qpos(
    model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray, robot: RobotSpec | None = None
) -> None:
    """Writes a robot configuration ``(36,)`` (MuJoCo layout) into ``data.qpos[0:36]``."""
    robot = robot or g1_spec()
    qpos = np.asarray(qpos, dtype=float).reshape(-1)
    if qpos.shape != (robot.qpos_len,):
        raise ShapeError(f"robot qpos: expected ({robot.qpos_len},), got {qpos.shape}")
    data.qpos[: robot.qpos_len] = qpos


# -- the MuJoCo model ------------------------------------------------------------------------


class VisualDetail(enum.Enum):
    """Detail of the robot's visual meshes in a built model."""

    FULL = "full"  #: the vendored meshes (≈290 k triangles)
    #: robot visual meshes decimated to 25 % of their triangles (fast-simplification, cached per
    #: process) and the MJCF's duplicated visual geoms dropped: about half the per-frame cost with
    #: the software renderer, no visible difference at 640×480. Kinematics, collision geoms, the
    #: object and the qpos layout are unchanged. Used for the colour renders of videos.
    REDUCED = "reduced"


#: fraction of the triangles removed from every robot mesh in ``VisualDetail.REDUCED``
REDUCED_MESH_REDUCTION = 0.75


def build_spec(scene: Scene, visual_detail: VisualDetail = VisualDetail.FULL) -> mujoco.MjSpec:
    """The scene as an ``MjSpec`` (see the module docstring for what it contains)."""
    robot = scene.robot
    spec = mujoco.MjSpec.from_file(str(robot.mjcf_path))
    spec.modelname = f"genhoi_{scene.object.name}"
    spec.meshdir = str((Path(robot.mjcf_path).parent / spec.meshdir).resolve())
    root = spec.body(robot.root_link)
    if root is None:
        raise UnknownNameError(f"robot root body '{robot.root_link}' not in {robot.mjcf_path}")
    root.pos = scene.robot_qpos[:3]
    root.quat = scene.robot_qpos[3:7]

    _add_environment(spec, robot, scene.camera, scene.look_at_point)
    _add_support(spec, scene)
    _add_object(spec, scene.object, scene.object_pose)
    _add_camera(spec, scene)
    qpos = scene.qpos
    spec.add_key(name=INITIAL_KEYFRAME, qpos=qpos.tolist(), qvel=[0.0] * (len(qpos) - 2))
    if visual_detail is VisualDetail.REDUCED:
        _reduce_robot_meshes(spec)
    return spec


#: the scene each full-detail model of :func:`build_model` was built from (weak keys), so that a
#: :class:`SceneRenderer` can build the REDUCED colour model of a model it is given
_SCENE_OF_MODEL: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def build_model(scene: Scene, visual_detail: VisualDetail = VisualDetail.FULL) -> mujoco.MjModel:
    """Compiles :func:`build_spec`; ``data.qpos`` of a fresh ``MjData`` is the scene's start state."""
    model = build_spec(scene, visual_detail).compile()
    if visual_detail is VisualDetail.FULL:
        _SCENE_OF_MODEL[model] = copy.deepcopy(scene)
    return model


@functools.lru_cache(maxsize=256)
def _decimated(path: str, reduction: float) -> tuple[tuple[float, ...], tuple[int, ...]]:
    import fast_simplification
    import trimesh

    mesh = trimesh.load(path, force="mesh")
    vertices, faces = fast_simplification.simplify(
        np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.int32), target_reduction=reduction
    )
    return tuple(np.asarray(vertices, dtype=float).reshape(-1)), tuple(np.asarray(faces, dtype=int).reshape(-1))


def _reduce_robot_meshes(spec: mujoco.MjSpec) -> None:
    for mesh in spec.meshes:
        if not mesh.file:
            continue
        vertices, faces = _decimated(str(Path(spec.meshdir) / mesh.file), REDUCED_MESH_REDUCTION)
        mesh.file = ""
        mesh.content_type = ""
        mesh.uservert = list(vertices)
        mesh.userface = list(faces)
    for body in spec.bodies:
        seen = set()
        for geom in list(body.geoms):
            if geom.type != mujoco.mjtGeom.mjGEOM_MESH or geom.contype or geom.conaffinity:
                continue
            signature = (geom.meshname, tuple(geom.pos), tuple(geom.quat), geom.material)
            if signature in seen:
                spec.delete(geom)
            seen.add(signature)


def _add_environment(spec: mujoco.MjSpec, robot: RobotSpec, camera: CameraSpec, look_at: np.ndarray) -> None:
    spec.visual.global_.offwidth = max(int(camera.width), 640)
    spec.visual.global_.offheight = max(int(camera.height), 480)
    spec.visual.quality.shadowsize = 4096
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.78, 0.84, 0.92], rgb2=[0.95, 0.96, 0.98], width=512, height=3072,
    )  # fmt: skip
    spec.add_texture(
        name="floor_texture", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.74, 0.74, 0.72], rgb2=[0.66, 0.66, 0.64], width=512, height=512,
    )  # fmt: skip
    floor_material = spec.add_material(name="floor_material", texrepeat=[2.0, 2.0], texuniform=True, reflectance=0.0)
    floor_material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_texture"
    spec.add_material(name="support_material", rgba=[0.32, 0.33, 0.36, 1.0])
    spec.worldbody.add_geom(
        name=robot.floor_geom, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05], material="floor_material",
        group=GROUP_ENVIRONMENT, contype=1, conaffinity=1, condim=3, friction=[1.0, 0.005, 0.0001],
    )  # fmt: skip
    # a shadow-casting spot light high above the robot–object midpoint (directional-light shadow
    # maps speckle with the software renderer) and a shadowless directional fill light
    target = look_at
    spec.worldbody.add_light(
        name="sun", type=mujoco.mjtLightType.mjLIGHT_SPOT, pos=[target[0] + 1.2, target[1] - 1.0, 6.0],
        dir=[-1.2, 1.0, -(6.0 - target[2])], cutoff=80.0, exponent=1.0,
        diffuse=[0.5, 0.5, 0.5], specular=[0.15, 0.15, 0.15], castshadow=True,
    )  # fmt: skip
    spec.worldbody.add_light(
        name="fill", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0.0, 0.0, 5.0], dir=[-0.4, -0.3, -1.0],
        diffuse=[0.3, 0.3, 0.3], specular=[0.0, 0.0, 0.0], castshadow=False,
    )  # fmt: skip


def _yaw_matrix(pose: np.ndarray) -> np.ndarray:
    """The yaw-only part of a pose's rotation (the stand turns with the object's heading)."""
    x_axis = pose[:3, 0].copy()
    x_axis[2] = 0.0
    yaw = np.arctan2(x_axis[1], x_axis[0]) if np.linalg.norm(x_axis) > 1e-9 else 0.0
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _quat(rotation: np.ndarray) -> list[float]:
    quaternion = np.zeros(4)
    mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return quaternion.tolist()


def _add_support(spec: mujoco.MjSpec, scene: Scene) -> None:
    support = scene.support
    if support.kind is not SupportKind.STAND:
        return
    center = scene.object_pose[:3, 3]
    body = spec.worldbody.add_body(
        name=SUPPORT_BODY, pos=[center[0], center[1], support.height / 2.0], quat=_quat(_yaw_matrix(scene.object_pose))
    )
    body.add_geom(
        name=SUPPORT_BODY, type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[support.size[0] / 2.0, support.size[1] / 2.0, support.height / 2.0],
        material="support_material", group=GROUP_ENVIRONMENT, contype=1, conaffinity=1,
        friction=[1.0, 0.005, 0.0001],
    )  # fmt: skip


def _add_object(spec: mujoco.MjSpec, model: ObjectModel, pose: np.ndarray) -> None:
    mesh = model.mesh
    spec.add_mesh(
        name=OBJECT_MESH,
        uservert=np.asarray(mesh.vertices, dtype=float).reshape(-1).tolist(),
        userface=np.asarray(mesh.faces, dtype=np.int32).reshape(-1).tolist(),
    )
    spec.add_material(name="object_material", rgba=list(model.rgba), specular=0.2, shininess=0.3)
    body = spec.worldbody.add_body(name=OBJECT_BODY, pos=pose[:3, 3].tolist(), quat=_quat(pose[:3, :3]))
    body.add_freejoint(name=OBJECT_JOINT)
    inertia = model.inertia()
    body.explicitinertial = True
    body.mass = float(model.mass)
    body.ipos = [0.0, 0.0, 0.0]
    body.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    body.add_geom(
        name=OBJECT_VISUAL_GEOM, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=OBJECT_MESH, material="object_material",
        group=GROUP_OBJECT, contype=0, conaffinity=0, density=0.0,
    )  # fmt: skip
    friction = [float(model.friction), 0.01, 0.0001]
    for index, shape in enumerate(model.collision):
        common = dict(
            name=f"object_collision_{index}", group=GROUP_COLLISION, contype=1, conaffinity=1, condim=4,
            friction=friction, density=0.0, rgba=[0.9, 0.2, 0.2, 0.4],
            pos=shape.position.tolist(), quat=shape.quaternion.tolist(),
        )  # fmt: skip
        if shape.kind is ShapeKind.BOX:
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=shape.size.tolist(), **common)
        elif shape.kind is ShapeKind.CYLINDER:
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=shape.size.tolist(), **common)
        else:
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=OBJECT_MESH, **common)


def _add_camera(spec: mujoco.MjSpec, scene: Scene) -> None:
    camera = scene.camera_model()
    rotation = camera.world_from_camera[:3, :3] @ MUJOCO_FROM_OPENCV
    spec.worldbody.add_camera(
        name=scene.camera.name, pos=camera.center.tolist(), quat=_quat(rotation), fovy=float(scene.camera.fovy_deg)
    )


def _id(model: mujoco.MjModel, kind, name: str) -> int:
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise UnknownNameError(f"{kind.name[6:].lower()} '{name}' not in the model")
    return index


# -- camera ----------------------------------------------------------------------------------


def camera_from_model(
    model: mujoco.MjModel,
    name: str = "third_person",
    width: int = 640,
    height: int = 480,
    data: mujoco.MjData | None = None,
) -> Camera:
    """The calibrated :class:`Camera` of MuJoCo camera ``name`` rendered at ``width``×``height``:
    ``K`` from its vertical ``fovy`` (square pixels, principal point at the image centre, as
    MuJoCo's OpenGL projection), pose from ``data`` (default: a forward pass at ``qpos0``)."""
    camera_id = _id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
    pose = np.eye(4)
    pose[:3, :3] = data.cam_xmat[camera_id].reshape(3, 3) @ MUJOCO_FROM_OPENCV
    pose[:3, 3] = data.cam_xpos[camera_id]
    K = intrinsics_from_fovy(float(model.cam_fovy[camera_id]), width, height)
    return Camera(name, int(width), int(height), K, pose)


# -- rendering -------------------------------------------------------------------------------


@dataclass
class RenderedFrame:
    """One render.

    Attributes:
        rgb: ``(H, W, 3) uint8``.
        depth: ``(H, W) float32`` metres along the optical axis; ``np.inf`` where nothing is hit.
        segmentation: ``(H, W) uint8`` :class:`SegmentLabel` values.
    """

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray


def segmentation_lut(model: mujoco.MjModel, robot: RobotSpec | None = None) -> np.ndarray:
    """``(ngeom,) uint8`` :class:`SegmentLabel` of every geom of a scene model."""
    robot = robot or g1_spec()
    labels = np.full(model.ngeom, SegmentLabel.BACKGROUND, dtype=np.uint8)
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.root_link)
    object_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    support_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, SUPPORT_BODY)
    hands = {
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, HAND_BODIES[0]): SegmentLabel.LEFT_HAND,
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, HAND_BODIES[1]): SegmentLabel.RIGHT_HAND,
    }
    for geom in range(model.ngeom):
        body = int(model.geom_bodyid[geom])
        if body in hands and body >= 0:
            labels[geom] = hands[body]
        elif root >= 0 and int(model.body_rootid[body]) == root:
            labels[geom] = SegmentLabel.ROBOT
        elif object_body >= 0 and body == object_body:
            labels[geom] = SegmentLabel.OBJECT
        elif support_body >= 0 and body == support_body:
            labels[geom] = SegmentLabel.SUPPORT
    return labels


class RenderQuality(enum.Enum):
    """Colour rendering quality (depth and segmentation are always rendered without shadows or
    multisampling, so that every pixel holds exactly one geom's id and depth).

    Measured with Mesa's software renderer (EGL) on this project's 2-core machines, 640×480, box
    scene: FAST ≈ 0.1 s per frame, FINE ≈ 1 s per frame (shadows re-render the meshes).
    """

    FAST = "fast"  #: no shadows, no multisampling: for videos
    FINE = "fine"  #: the model's shadows and 4× multisampling: for the first frame given to a video model


class SceneRenderer:
    """Headless renderer of a scene model (set ``MUJOCO_GL=egl`` before importing mujoco).

    Holds its own ``MjData`` (start state = keyframe ``initial`` if present). Renders a given
    ``data``, or its own after :meth:`set_state`. ``quality`` is the default colour quality.
    FAST colour frames come from a model of ``colour_detail``: with REDUCED (the default) the
    renderer builds, on the first FAST colour render, ``build_model(scene, VisualDetail.REDUCED)``
    of the scene ``model`` was built from by :func:`build_model` (about twice as fast per frame;
    edits made to ``model`` afterwards do not show in FAST colour frames — use FULL to render
    ``model`` itself; models not from :func:`build_model` are always rendered themselves).
    ``colour_model`` gives that model explicitly (same ``qpos`` layout). Depth, segmentation and
    FINE colour always come from ``model``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int = 640,
        height: int = 480,
        camera: str = "third_person",
        robot: RobotSpec | None = None,
        quality: RenderQuality = RenderQuality.FAST,
        colour_model: mujoco.MjModel | None = None,
        colour_detail: VisualDetail = VisualDetail.REDUCED,
    ):
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise InvalidInputError(
                f"render size {width}x{height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} (set CameraSpec width/height)"
            )
        self.model = model
        self.width, self.height = int(width), int(height)
        self.camera_name = camera
        _id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        self.robot = robot or g1_spec()
        self.quality = RenderQuality(quality)
        self.data = mujoco.MjData(model)
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, INITIAL_KEYFRAME)
        if key >= 0:
            mujoco.mj_resetDataKeyframe(model, self.data, key)
        mujoco.mj_forward(model, self.data)
        if colour_model is not None and colour_model.nq != model.nq:
            raise InvalidInputError(f"colour_model: nq {colour_model.nq} differs from the model's {model.nq}")
        self._colour_model = colour_model
        self._colour_data = mujoco.MjData(colour_model) if colour_model is not None else None
        scene = _SCENE_OF_MODEL.get(model)
        self._colour_scene = scene if colour_model is None and colour_detail is VisualDetail.REDUCED else None
        self._renderers: dict[str, mujoco.Renderer] = {}
        self._labels = segmentation_lut(model, self.robot)
        self._options = {Visibility.ALL: mujoco.MjvOption(), Visibility.OBJECT_ONLY: mujoco.MjvOption()}
        only = self._options[Visibility.OBJECT_ONLY]
        only.geomgroup[:] = 0
        only.geomgroup[GROUP_OBJECT] = 1

    @classmethod
    def for_scene(
        cls,
        scene: Scene,
        quality: RenderQuality = RenderQuality.FAST,
        visual_detail: VisualDetail = VisualDetail.REDUCED,
    ) -> SceneRenderer:
        """A renderer of ``scene`` at its camera's size; FAST colour frames use robot meshes of
        ``visual_detail`` (REDUCED: about twice as fast)."""
        camera = scene.camera
        return cls(
            build_model(scene), camera.width, camera.height, camera.name, scene.robot, quality,
            colour_detail=visual_detail,
        )  # fmt: skip

    def _ensure_colour_model(self) -> bool:
        """Builds the REDUCED colour model if this renderer derives one; True if there is one."""
        if self._colour_model is None and self._colour_scene is not None:
            self._colour_model = build_model(self._colour_scene, VisualDetail.REDUCED)
            self._colour_data = mujoco.MjData(self._colour_model)
            self._colour_scene = None
        return self._colour_model is not None

    @staticmethod
    def _flat(model: mujoco.MjModel) -> mujoco.MjModel:
        flat = copy.copy(model)  # a deep copy (mj_copyModel); the caller's model is untouched
        flat.vis.quality.offsamples = 0
        flat.light_castshadow[:] = 0
        return flat

    def _renderer(self, kind: str) -> mujoco.Renderer:
        """``exact_flat`` (depth, segmentation, FAST colour without a colour model),
        ``colour_flat`` (FAST colour of the colour model), ``fine`` (FINE colour)."""
        renderer = self._renderers.get(kind)
        if renderer is None:
            if kind == "exact_flat":
                model = self._flat(self.model)
            elif kind == "colour_flat":
                model = self._flat(self._colour_model)
            else:
                model = self.model
            renderer = mujoco.Renderer(model, self.height, self.width)
            self._renderers[kind] = renderer
        return renderer

    # -- state -------------------------------------------------------------------------
    def set_state(self, robot_qpos: np.ndarray | None = None, object_pose: np.ndarray | None = None) -> mujoco.MjData:
        """Puts the robot (``(36,)`` qpos) and/or the object (4×4 world pose) of the renderer's own
        data in place and runs forward kinematics; returns that data."""
        if robot_qpos is not None:
            set_robot_qpos(self.model, self.data, robot_qpos, self.robot)
        if object_pose is not None:
            set_object_pose(self.model, self.data, object_pose)
        mujoco.mj_forward(self.model, self.data)
        return self.data

    def camera(self, data: mujoco.MjData | None = None) -> Camera:
        """The calibrated camera of this renderer."""
        return camera_from_model(self.model, self.camera_name, self.width, self.height, data or self.data)

    # -- renders ----------------------------------------------------------------------
    def _update(self, data, visibility: Visibility, kind: str) -> mujoco.Renderer:
        renderer = self._renderer(kind)
        data = data or self.data
        if kind == "colour_flat":  # same state, the colour model's own kinematics
            self._colour_data.qpos[:] = data.qpos
            mujoco.mj_kinematics(self._colour_model, self._colour_data)
            mujoco.mj_camlight(self._colour_model, self._colour_data)
            data = self._colour_data
        renderer.update_scene(data, camera=self.camera_name, scene_option=self._options[visibility])
        return renderer

    def render_rgb(
        self,
        data: mujoco.MjData | None = None,
        visibility: Visibility = Visibility.ALL,
        quality: RenderQuality | None = None,
    ) -> np.ndarray:
        """``(H, W, 3) uint8`` colour image (``quality`` default: the renderer's)."""
        quality = quality or self.quality
        if quality is RenderQuality.FINE:
            kind = "fine"
        else:
            kind = "colour_flat" if self._ensure_colour_model() else "exact_flat"
        return self._update(data, visibility, kind).render().copy()

    def _raw_depth(self, data, visibility: Visibility) -> np.ndarray:
        renderer = self._update(data, visibility, "exact_flat")
        renderer.enable_depth_rendering()
        try:
            return renderer.render().astype(np.float32)
        finally:
            renderer.disable_depth_rendering()

    def _raw_segmentation(self, data, visibility: Visibility) -> np.ndarray:
        renderer = self._update(data, visibility, "exact_flat")
        renderer.enable_segmentation_rendering()
        try:
            raw = renderer.render()
        finally:
            renderer.disable_segmentation_rendering()
        ids = raw[:, :, 0].astype(np.int64)
        ids[raw[:, :, 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def _labels_of(self, ids: np.ndarray) -> np.ndarray:
        labels = np.zeros(ids.shape, dtype=np.uint8)
        hit = ids >= 0
        labels[hit] = self._labels[ids[hit]]
        return labels

    def render_depth(self, data: mujoco.MjData | None = None, visibility: Visibility = Visibility.ALL) -> np.ndarray:
        """``(H, W) float32`` metric depth along the optical axis, ``np.inf`` where nothing is hit."""
        depth = self._raw_depth(data, visibility)
        depth[self._raw_segmentation(data, visibility) < 0] = np.inf
        return depth

    def render_segmentation(
        self, data: mujoco.MjData | None = None, visibility: Visibility = Visibility.ALL
    ) -> np.ndarray:
        """``(H, W) uint8`` :class:`SegmentLabel` image."""
        return self._labels_of(self._raw_segmentation(data, visibility))

    def render(
        self,
        data: mujoco.MjData | None = None,
        visibility: Visibility = Visibility.ALL,
        quality: RenderQuality | None = None,
    ) -> RenderedFrame:
        """RGB, depth and segmentation of one state."""
        rgb = self.render_rgb(data, visibility, quality)
        depth = self._raw_depth(data, visibility)
        ids = self._raw_segmentation(data, visibility)
        depth[ids < 0] = np.inf
        return RenderedFrame(rgb, depth, self._labels_of(ids))

    def render_object_only(self, data: mujoco.MjData | None = None) -> RenderedFrame:
        """The object alone (no robot, floor or stand) through the same camera."""
        return self.render(data, Visibility.OBJECT_ONLY)

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def render_scene(
    scene: Scene, visibility: Visibility = Visibility.ALL, quality: RenderQuality = RenderQuality.FINE
) -> tuple[RenderedFrame, Camera]:
    """Builds the scene and renders its first frame; returns it with the calibrated camera."""
    model = build_model(scene)
    camera = scene.camera
    with SceneRenderer(model, camera.width, camera.height, camera.name, scene.robot, quality) as renderer:
        return renderer.render(visibility=visibility), renderer.camera()


# -- export ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class ExportedScene:
    """Paths written by :func:`export_scene` and the calibrated camera."""

    first_frame: Path
    camera_json: Path
    scene_xml: Path
    camera: Camera


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Writes an ``(H, W, 3) uint8`` RGB image as PNG, atomically."""
    import cv2

    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ShapeError(f"rgb: expected (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")

    def write(tmp: Path) -> None:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
            raise OSError(f"cannot write {tmp}")

    return atomic_write(path, write)


def export_scene(
    scene: Scene,
    out_dir: str | Path,
    mesh_assets: MeshAssets = MeshAssets.REFERENCE,
    quality: RenderQuality = RenderQuality.FINE,
) -> ExportedScene:
    """Writes ``first_frame.png``, ``camera.json`` and ``scene.xml`` into ``out_dir``.

    ``scene.xml`` loads with plain ``mujoco.MjModel.from_xml_path``; the object mesh is inline,
    the robot meshes are found through an absolute ``meshdir`` (``MeshAssets.REFERENCE``) or
    copied to ``out_dir/meshes`` (``MeshAssets.COPY``).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    spec = build_spec(scene)
    model = spec.compile()
    camera_spec = scene.camera
    size = (camera_spec.width, camera_spec.height)
    with SceneRenderer(model, *size, camera_spec.name, scene.robot, quality) as renderer:
        rgb = renderer.render_rgb()
        camera = renderer.camera()
    first_frame = write_png(out_dir / "first_frame.png", rgb)
    camera_json = camera.to_json(out_dir / "camera.json")
    if mesh_assets is MeshAssets.COPY:
        source = Path(spec.meshdir)
        target = out_dir / "meshes"
        target.mkdir(exist_ok=True)
        for mesh in spec.meshes:
            if mesh.file:
                shutil.copy2(source / mesh.file, target / mesh.file)
        spec.meshdir = "meshes"
    xml = _full_precision_xml(spec)
    scene_xml = atomic_write(out_dir / "scene.xml", lambda tmp: Path(tmp).write_text(xml))
    return ExportedScene(first_frame, camera_json, scene_xml, camera)


def _numbers(values) -> str:
    return " ".join(repr(float(value)) for value in values)


def _full_precision_xml(spec: mujoco.MjSpec) -> str:
    """``spec.to_xml()`` with body/camera poses and keyframes at full double precision (MuJoCo's
    writer rounds to 6 significant digits, ~1e-6 rad on the robot's joint origins)."""
    import xml.etree.ElementTree as ElementTree

    root = ElementTree.fromstring(spec.to_xml())
    orientation_attributes = ("axisangle", "euler", "xyaxes", "zaxis")
    for tag, lookup in (("body", spec.body), ("camera", spec.camera)):
        for element in root.iter(tag):
            name = element.get("name")
            item = lookup(name) if name else None
            if item is None:
                continue
            element.set("pos", _numbers(item.pos))
            if not any(attribute in element.attrib for attribute in orientation_attributes):
                element.set("quat", _numbers(item.quat))
    for element in root.iter("key"):
        key = spec.key(element.get("name")) if element.get("name") else None
        if key is not None:
            element.set("qpos", _numbers(key.qpos))
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="unicode") + "\n"


__all__ = [
    "Scene",
    "SegmentLabel",
    "Visibility",
    "MeshAssets",
    "RenderQuality",
    "VisualDetail",
    "RenderedFrame",
    "ExportedScene",
    "SceneRenderer",
    "build_spec",
    "build_model",
    "camera_from_model",
    "segmentation_lut",
    "render_scene",
    "export_scene",
    "write_png",
    "pose_to_free_joint",
    "free_joint_to_pose",
    "object_qpos_address",
    "object_dof_address",
    "set_object_pose",
    "get_object_pose",
    "set_robot_qpos",
    "OBJECT_BODY",
    "OBJECT_JOINT",
    "SUPPORT_BODY",
    "FLOOR_GEOM",
    "INITIAL_KEYFRAME",
]
