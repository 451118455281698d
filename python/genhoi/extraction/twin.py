"""The digital twin: what the simulation knows about the scene (camera, object mesh, pose, colour), and the
object's rendered depth through the camera."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..camera import Camera
from ..errors import FileFormatError
from ..mesh import Mesh, RaySelection
from ..robot import G1_HAND_RGB, G1_WRIST_RGB
from ..validation import require_shape
from .silhouette import RobotSilhouette


@dataclass
class DigitalTwin:
    """What the simulation knows about the scene: the calibrated camera and the object (mesh, pose, colour).

    Attributes:
        camera: the video's camera (``K``, ``world_from_camera`` OpenCV).
        object_mesh: the object's mesh, object frame (m).
        object_pose: 4×4 ``world_from_object`` before contact.
        object_rgb: ``(3,)`` object colour in ``[0, 1]`` (for the visibility test).
        hand_rgb: ``(k, 3)`` the colours of the robot's hand in ``[0, 1]``: default the G1's rubber hand
            (0.12 grey) and its silver wrist link (0.7 grey, MJCF material ``silver``); a pixel matching any of
            them counts as hand.
        robot_silhouette: renders the robot at a recovered pose through the camera
            (:class:`~genhoi.extraction.silhouette.RobotSilhouette`; None: the robot's model is unknown, its
            pixels are not excluded from the depth fit). :meth:`from_scene` sets it.
    """

    camera: Camera
    object_mesh: Mesh
    object_pose: np.ndarray
    object_rgb: np.ndarray
    hand_rgb: np.ndarray = field(default_factory=lambda: np.array([G1_HAND_RGB, G1_WRIST_RGB], dtype=float))
    robot_silhouette: RobotSilhouette | None = field(default=None, repr=False)
    _object_depth: np.ndarray | None = field(default=None, repr=False)
    _face_normals: np.ndarray | None = field(default=None, repr=False)
    _floor_depth: np.ndarray | None = field(default=None, repr=False)
    _surface_samples: tuple | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.object_pose = require_shape("object_pose", self.object_pose, (4, 4))
        self.object_rgb = np.asarray(self.object_rgb, dtype=float).reshape(-1)[:3]
        self.hand_rgb = np.atleast_2d(np.asarray(self.hand_rgb, dtype=float))[:, :3]

    @classmethod
    def from_scene(cls, scene, camera: Camera | None = None) -> DigitalTwin:
        """From a :class:`genhoi.scene.Scene` (its object model, pose and camera)."""
        return cls(
            camera=camera or scene.camera_model(),
            object_mesh=Mesh.from_trimesh(scene.object.mesh),
            object_pose=scene.object_pose,
            object_rgb=np.asarray(scene.object.rgba[:3], dtype=float),
            hand_rgb=np.array(scene.robot.hand_rgb or (G1_HAND_RGB, G1_WRIST_RGB), dtype=float),
            robot_silhouette=RobotSilhouette(scene, *((camera.width, camera.height) if camera is not None else ())),
        )

    @classmethod
    def from_scene_dir(cls, folder: str | Path) -> DigitalTwin:
        """From an exported scene folder (``camera.json`` + ``scene.xml`` of ``genhoi scene``): the object
        mesh, initial pose and colour are read from the MuJoCo model."""
        import mujoco

        from ..scene import OBJECT_BODY, OBJECT_VISUAL_GEOM, free_joint_to_pose, object_qpos_address

        folder = Path(folder)
        try:
            camera = Camera.from_json(folder / "camera.json")
            model = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
        except (OSError, ValueError) as error:
            raise FileFormatError(f"scene: cannot read {folder} as a genhoi scene folder ({error})") from error
        geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, OBJECT_VISUAL_GEOM)
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
        if geom < 0 or body < 0 or model.geom_dataid[geom] < 0:
            raise FileFormatError(f"scene: {folder / 'scene.xml'} has no '{OBJECT_VISUAL_GEOM}' mesh geom")
        mesh_id = int(model.geom_dataid[geom])
        start, count = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
        face_start, face_count = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
        vertices = np.asarray(model.mesh_vert[start : start + count], dtype=float)
        faces = np.asarray(model.mesh_face[face_start : face_start + face_count], dtype=np.int64)
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, model.geom_quat[geom])
        vertices = vertices @ rotation.reshape(3, 3).T + model.geom_pos[geom]  # mesh → body (= object) frame
        data = mujoco.MjData(model)
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "initial")
        if key >= 0:
            mujoco.mj_resetDataKeyframe(model, data, key)
        address = object_qpos_address(model)
        pose = free_joint_to_pose(data.qpos[address : address + 7])
        material = int(model.geom_matid[geom])
        rgba = model.mat_rgba[material] if material >= 0 else model.geom_rgba[geom]
        return cls(camera=camera, object_mesh=Mesh(vertices, faces), object_pose=pose, object_rgb=rgba[:3])

    @property
    def object_depth(self) -> np.ndarray:
        """``(H, W)`` metric depth (m, along the optical axis) of the object alone at its pose through the
        camera, ``inf`` off it: the mesh ray-cast through the centre of every pixel of its projected bounding
        box (computed once)."""
        if self._object_depth is None:
            self._object_depth = render_object_depth(self.camera, self.object_mesh, self.object_pose)
        return self._object_depth

    @property
    def floor_depth(self) -> np.ndarray:
        """``(H, W)`` metric depth (m, along the optical axis) of the floor plane ``z = 0`` (world) through the
        camera, ``inf`` where the pixel's ray does not reach it (at or above the horizon; computed once)."""
        if self._floor_depth is None:
            height, width = int(self.camera.height), int(self.camera.width)
            rows, columns = np.mgrid[0:height, 0:width]
            pixels = np.column_stack([columns.ravel(), rows.ravel()]).astype(float)
            directions = self.camera.ray(pixels)
            center = np.asarray(self.camera.center, dtype=float)
            depth = np.full(len(pixels), np.inf)
            down = directions[:, 2] < -1e-9
            if center[2] > 0:
                distance = -center[2] / directions[down, 2]
                depth[down] = self.camera.depth(center + distance[:, None] * directions[down])
            self._floor_depth = depth.reshape(height, width)
        return self._floor_depth

    def surface_samples(self, spacing_m: float = 0.005, max_samples: int = 200_000) -> tuple[np.ndarray, np.ndarray]:
        """Points spread over the object's surface about ``spacing_m`` apart (area-weighted, seeded) and their
        faces' outward normals: ``((n, 3), (n, 3))`` world at the object's pose (computed once per spacing)."""
        key = (float(spacing_m), int(max_samples))
        if self._surface_samples is None or self._surface_samples[0] != key:
            vertices = np.asarray(self.object_mesh.vertices, dtype=float)
            faces = np.asarray(self.object_mesh.faces, dtype=np.int64)
            a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
            areas = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
            count = int(min(max_samples, max(1, np.ceil(areas.sum() / spacing_m**2))))
            rng = np.random.default_rng(0)
            chosen = rng.choice(len(faces), size=count, p=areas / areas.sum())
            u, v = rng.random(count), rng.random(count)
            flip = u + v > 1.0
            u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
            points = a[chosen] + u[:, None] * (b - a)[chosen] + v[:, None] * (c - a)[chosen]
            points = points @ self.object_pose[:3, :3].T + self.object_pose[:3, 3]
            self._surface_samples = (key, points, self.face_normals[chosen])
        return self._surface_samples[1], self._surface_samples[2]

    @property
    def object_mask(self) -> np.ndarray:
        """``(H, W)`` bool silhouette of the object."""
        return np.isfinite(self.object_depth)

    @property
    def face_normals(self) -> np.ndarray:
        """``(m, 3)`` outward unit normals of the mesh faces at the object's pose (world; computed once)."""
        if self._face_normals is None:
            vertices = np.asarray(self.object_mesh.vertices, dtype=float)
            faces = np.asarray(self.object_mesh.faces, dtype=np.int64)
            a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
            normals = np.cross(b - a, c - a)
            normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
            self._face_normals = normals @ self.object_pose[:3, :3].T
        return self._face_normals


def render_object_depth(camera: Camera, mesh: Mesh, pose: np.ndarray) -> np.ndarray:
    """``(H, W)`` float64 depth of ``mesh`` at ``pose`` seen by ``camera`` (ray cast per pixel centre; ``inf``
    where the ray misses). Only pixels inside the convex hull of the projected vertices are cast (every pixel
    when the mesh straddles the camera plane)."""
    height, width = int(camera.height), int(camera.width)
    depth = np.full((height, width), np.inf)
    vertices = np.asarray(mesh.vertices, dtype=float)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])
    corners_world = corners @ pose[:3, :3].T + pose[:3, 3]
    in_front = camera.depth(corners_world)
    if np.all(in_front <= 0):
        return depth
    if np.any(in_front <= 1e-6):  # the box straddles the camera plane: cast every pixel
        candidates = np.ones((height, width), dtype=bool)
    else:  # only pixels inside the convex hull of the projected vertices (dilated by a pixel) can see the mesh
        vertices_world = vertices @ pose[:3, :3].T + pose[:3, 3]
        projected = camera.project(vertices_world)
        hull = cv2.convexHull(np.round(projected).astype(np.int32))
        canvas = np.zeros((height, width), dtype=np.uint8)
        cv2.fillConvexPoly(canvas, hull, 1)
        candidates = cv2.dilate(canvas, np.ones((3, 3), np.uint8)).astype(bool)
    rows, columns = np.nonzero(candidates)
    if len(rows) == 0:
        return depth
    pixels = np.column_stack([columns, rows]).astype(float)
    directions = camera.ray(pixels)
    hits = mesh.cast(camera.center, directions, np.inf, pose, RaySelection.FIRST)
    hit = np.asarray(hits.hit, dtype=bool)
    values = np.full(len(pixels), np.inf)
    values[hit] = camera.depth(np.asarray(hits.points)[hit])
    depth[rows, columns] = values
    return depth


__all__ = ["DigitalTwin", "render_object_depth"]
