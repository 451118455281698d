"""Virtual cameras: where the third-person camera goes (:class:`CameraSpec`) and the calibrated
pinhole camera it yields (:class:`Camera`, written as ``camera.json``).

**Azimuth convention.** The camera orbits the look-at point (the robot–object midpoint) in the
horizontal plane. Azimuth ``a`` puts the camera in the world direction ``(cos a, sin a)`` from
that point (counter-clockwise seen from above):

- ``0°``: on the far side of the object, on the robot's +x facing axis, looking back at the
  robot's front (the robot and the object both fully visible);
- ``90°``: at the robot's left (+y), looking at the robot's side;
- ``180°``: behind the robot, looking past it at the object (the robot occludes the object).

This is the paper's 0–180° sweep (Sec. V-B): the setup is mirror-symmetric about the x–z
plane, so the sweep's two ends lie on the robot–object axis, and success drops at 150–180°
where the robot hides the object. Elevation is the angle above the horizontal (camera above
the look-at point, looking down).

**Camera frame: OpenCV convention**: +x right, +y down, +z forward (optical axis). Pixel
coordinates ``(u, v)`` are column, row with the centre of the top-left pixel at ``(0, 0)``;
``K = [[f, 0, cx], [0, f, cy], [0, 0, 1]]`` with ``f = (height / 2) / tan(fovy / 2)`` (square
pixels, vertical field of view like MuJoCo) and ``(cx, cy) = ((width - 1) / 2, (height - 1) / 2)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import FileFormatError, InvalidInputError, ShapeError
from .io import read_json, write_json
from .validation import require_shape

#: MuJoCo cameras look along their local -z with +y up; OpenCV cameras along +z with +y down.
MUJOCO_FROM_OPENCV = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraSpec:
    """Placement of the virtual third-person camera (see the module docstring for the azimuth zero).

    Attributes:
        azimuth_deg: horizontal angle around the look-at point (deg); 0 = looking at the
            robot's front from beyond the object, 90 = the robot's left side, 180 = behind it.
        elevation_deg: angle above the horizontal (deg), camera looking down.
        distance: from the look-at point (m).
        fovy_deg: vertical field of view (deg).
        width, height: image size (pixels).
        name: MuJoCo camera name.
    """

    azimuth_deg: float = 30.0
    elevation_deg: float = 20.0
    distance: float = 3.5
    fovy_deg: float = 60.0
    width: int = 640
    height: int = 480
    name: str = "third_person"

    def __post_init__(self) -> None:
        values = (self.azimuth_deg, self.elevation_deg, self.distance, self.fovy_deg)
        if not all(np.isfinite(v) for v in values):
            raise InvalidInputError(f"camera spec: non-finite value in {values}")
        if self.distance <= 0:
            raise InvalidInputError(f"camera distance: must be positive, got {self.distance}")
        if not 0 < self.fovy_deg < 180:
            raise InvalidInputError(f"camera fovy_deg: must be in (0, 180), got {self.fovy_deg}")
        if not -90 < self.elevation_deg < 90:
            raise InvalidInputError(f"camera elevation_deg: must be in (-90, 90), got {self.elevation_deg}")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise InvalidInputError(f"camera size: must be positive, got {self.width}x{self.height}")

    def position(self, target) -> np.ndarray:
        """Camera centre (m, world) for the look-at point ``target`` (3,)."""
        target = np.asarray(target, dtype=float).reshape(3)
        azimuth, elevation = np.radians(self.azimuth_deg), np.radians(self.elevation_deg)
        direction = np.array(
            [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)]
        )
        return target + self.distance * direction

    def world_from_camera(self, target) -> np.ndarray:
        """4×4 pose of the camera looking at ``target``, OpenCV axes (+z forward, +y down)."""
        target = np.asarray(target, dtype=float).reshape(3)
        return look_at(self.position(target), target)

    def intrinsics(self) -> np.ndarray:
        """3×3 ``K`` (pixels), see the module docstring."""
        return intrinsics_from_fovy(self.fovy_deg, self.width, self.height)

    def camera(self, target) -> Camera:
        """The calibrated camera looking at ``target``."""
        return Camera(self.name, int(self.width), int(self.height), self.intrinsics(), self.world_from_camera(target))


def intrinsics_from_fovy(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """Pinhole ``K`` for a vertical field of view, square pixels, principal point at the image centre."""
    focal = (height / 2.0) / np.tan(np.radians(fovy_deg) / 2.0)
    return np.array([[focal, 0.0, (width - 1) / 2.0], [0.0, focal, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """4×4 ``world_from_camera`` (OpenCV axes) of a camera at ``eye`` looking at ``target``,
    image rows aligned so that world ``up`` points up in the image."""
    eye, target, up = (np.asarray(v, dtype=float).reshape(3) for v in (eye, target, up))
    forward = target - eye
    norm = np.linalg.norm(forward)
    if norm == 0:
        raise InvalidInputError("look_at: eye and target coincide")
    forward /= norm
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        raise InvalidInputError("look_at: viewing direction is parallel to up")
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([right, down, forward])
    pose[:3, 3] = eye
    return pose


@dataclass
class Camera:
    """A calibrated pinhole camera.

    Attributes:
        name: camera name (the MuJoCo camera it came from).
        width, height: image size (pixels).
        K: 3×3 intrinsics (pixels).
        world_from_camera: 4×4 pose, OpenCV axes (+x right, +y down, +z forward), m.
    """

    name: str
    width: int
    height: int
    K: np.ndarray
    world_from_camera: np.ndarray

    def __post_init__(self) -> None:
        self.K = require_shape("K", self.K, (3, 3))
        self.world_from_camera = require_shape("world_from_camera", self.world_from_camera, (4, 4))
        if not (np.all(np.isfinite(self.K)) and np.all(np.isfinite(self.world_from_camera))):
            raise InvalidInputError("camera: K and world_from_camera must be finite")
        rotation = self.world_from_camera[:3, :3]
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0:
            raise InvalidInputError("world_from_camera: rotation block is not a proper rotation")

    @property
    def center(self) -> np.ndarray:
        """Camera centre (3,), world (m)."""
        return self.world_from_camera[:3, 3].copy()

    @property
    def camera_from_world(self) -> np.ndarray:
        """4×4 inverse of :attr:`world_from_camera`."""
        rotation, translation = self.world_from_camera[:3, :3], self.world_from_camera[:3, 3]
        inverse = np.eye(4)
        inverse[:3, :3] = rotation.T
        inverse[:3, 3] = -rotation.T @ translation
        return inverse

    def to_camera(self, points_world) -> np.ndarray:
        """``(N, 3)`` world points in the camera frame (m)."""
        points = _points(points_world, "points_world")
        transform = self.camera_from_world
        return points @ transform[:3, :3].T + transform[:3, 3]

    def depth(self, points_world) -> np.ndarray:
        """``(N,)`` depth along the optical axis (m) of world points."""
        return self.to_camera(points_world)[:, 2]

    def project(self, points_world) -> np.ndarray:
        """``(N, 3)`` world points → ``(N, 2)`` pixel coordinates ``(u, v)``. Points behind the
        camera (depth ≤ 0) give NaN."""
        camera_points = self.to_camera(points_world)
        z = camera_points[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            homogeneous = camera_points @ self.K.T
            pixels = homogeneous[:, :2] / homogeneous[:, 2:3]
        pixels[z <= 0] = np.nan
        return pixels

    def ray(self, pixels) -> np.ndarray:
        """``(N, 2)`` pixels → ``(N, 3)`` unit ray directions in the world frame (from :attr:`center`)."""
        pixels = np.asarray(pixels, dtype=float)
        if pixels.ndim == 1:
            pixels = pixels.reshape(1, -1)
        if pixels.ndim != 2 or pixels.shape[1] != 2:
            raise ShapeError(f"pixels: expected (N, 2), got {pixels.shape}")
        homogeneous = np.column_stack([pixels, np.ones(len(pixels))])
        directions = homogeneous @ np.linalg.inv(self.K).T
        directions = directions @ self.world_from_camera[:3, :3].T
        return directions / np.linalg.norm(directions, axis=1, keepdims=True)

    def unproject(self, pixels, depth) -> np.ndarray:
        """``(N, 2)`` pixels with ``(N,)`` depths along the optical axis → ``(N, 3)`` world points."""
        pixels = np.asarray(pixels, dtype=float).reshape(-1, 2)
        depth = np.asarray(depth, dtype=float).reshape(-1)
        if len(depth) != len(pixels):
            raise ShapeError(f"depth: expected ({len(pixels)},), got {depth.shape}")
        homogeneous = np.column_stack([pixels, np.ones(len(pixels))])
        camera_points = (homogeneous @ np.linalg.inv(self.K).T) * depth[:, None]
        return camera_points @ self.world_from_camera[:3, :3].T + self.world_from_camera[:3, 3]

    # -- files -----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "width": int(self.width),
            "height": int(self.height),
            "K": self.K.tolist(),
            "world_from_camera": self.world_from_camera.tolist(),
            "convention": "opencv: +x right, +y down, +z forward; pixel centres at integer (u, v)",
        }

    @classmethod
    def from_dict(cls, data: dict) -> Camera:
        try:
            return cls(
                str(data["name"]),
                int(data["width"]),
                int(data["height"]),
                np.asarray(data["K"], dtype=float),
                np.asarray(data["world_from_camera"], dtype=float),
            )
        except (KeyError, TypeError, ValueError) as error:
            if isinstance(error, InvalidInputError):
                raise
            raise FileFormatError(f"camera record: missing or malformed field ({error})") from error

    def to_json(self, path: str | Path) -> Path:
        """Writes ``camera.json`` atomically."""
        return write_json(path, self.to_dict())

    @classmethod
    def from_json(cls, path: str | Path) -> Camera:
        return cls.from_dict(read_json(path, "camera file"))


def _points(points, name: str) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    if points.ndim == 1 and points.shape[0] == 3:
        points = points.reshape(1, 3)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ShapeError(f"{name}: expected (N, 3), got {points.shape}")
    return points


__all__ = ["CameraSpec", "Camera", "intrinsics_from_fovy", "look_at", "MUJOCO_FROM_OPENCV"]
