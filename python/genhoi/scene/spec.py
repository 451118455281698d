"""The scene record and its MuJoCo model: :class:`Scene` → ``mujoco.MjSpec`` / ``MjModel`` (paper Sec. III-A;
see :mod:`genhoi.scene`)."""

from __future__ import annotations

import copy
import enum
import functools
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import mujoco
import numpy as np

from ..camera import MUJOCO_FROM_OPENCV, Camera, CameraSpec, intrinsics_from_fovy
from ..errors import InvalidInputError, ShapeError, UnknownNameError
from ..validation import require_shape
from ..objects import ObjectModel, ShapeKind, Support, SupportKind, get_object
from ..robot import RobotSpec, g1_spec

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


class SegmentLabel(enum.IntEnum):
    """Segmentation labels (uint8). The floor and the sky are BACKGROUND."""

    BACKGROUND = 0
    ROBOT = 1
    LEFT_HAND = 2
    RIGHT_HAND = 3
    OBJECT = 4
    SUPPORT = 5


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
        pose = require_shape("object_pose", self.object_pose, (4, 4))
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
            raise InvalidInputError(
                f"object_pose: the object's centroid {self.object_pose[:3, 3]} is behind the camera"
            )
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
        return 0.5 * (np.asarray(self.robot_qpos)[:3] + self.object_pose[:3, 3])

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
    return int(model.jnt_qposadr[name_to_id(model, mujoco.mjtObj.mjOBJ_JOINT, OBJECT_JOINT)])


def object_dof_address(model: mujoco.MjModel) -> int:
    """Index in ``qvel`` of the object's free joint (6 entries: linear, angular)."""
    return int(model.jnt_dofadr[name_to_id(model, mujoco.mjtObj.mjOBJ_JOINT, OBJECT_JOINT)])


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
    spec.meshdir = str((Path(str(robot.mjcf_path)).parent / spec.meshdir).resolve())
    root = spec.body(robot.root_link)
    if root is None:
        raise UnknownNameError(f"robot root body '{robot.root_link}' not in {robot.mjcf_path}")
    start = np.asarray(scene.robot_qpos)
    root.pos = start[:3]
    root.quat = start[3:7]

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


def scene_of_model(model: mujoco.MjModel) -> Scene | None:
    """The scene a full-detail model of :func:`build_model` was built from (None for any other model)."""
    return _SCENE_OF_MODEL.get(model)


@functools.lru_cache(maxsize=256)
def _decimated(path: str, reduction: float) -> tuple[tuple[float, ...], tuple[int, ...]]:
    import fast_simplification
    import trimesh

    mesh = cast(trimesh.Trimesh, trimesh.load(path, force="mesh"))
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


def name_to_id(model: mujoco.MjModel, kind, name: str) -> int:
    """Id of the element ``name`` of type ``kind`` (``mujoco.mjtObj``); :class:`~genhoi.errors.UnknownNameError`
    if the model has none."""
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
    camera_id = name_to_id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
    pose = np.eye(4)
    pose[:3, :3] = data.cam_xmat[camera_id].reshape(3, 3) @ MUJOCO_FROM_OPENCV
    pose[:3, 3] = data.cam_xpos[camera_id]
    K = intrinsics_from_fovy(float(model.cam_fovy[camera_id]), width, height)
    return Camera(name, int(width), int(height), K, pose)
