"""Object pose from an image: AprilTag 36h11 markers, or an external estimator's pose file
(paper Sec. III-A: "we first estimate the 6D pose of the object relative to the robot ... based
on FoundationPose or AprilTag").

**Tag frame** (OpenCV's ``SOLVEPNP_IPPE_SQUARE`` convention): origin at the tag centre, +x to the
right and +y up as the tag is printed, +z out of the tag's face (towards a camera that sees it).
``size`` is the edge of the tag's outer black square (m); the printed tag also has a one-cell
white quiet zone around it (total edge ``size · 10 / 8``), which detection needs.

Detection uses OpenCV's aruco module (``DICT_APRILTAG_36h11``, AprilTag corner refinement,
corners shifted to the pixel-centre convention of :mod:`genhoi.camera`);
a tag's pose is ``solvePnPGeneric(..., SOLVEPNP_IPPE_SQUARE)`` (the lower-reprojection-error
solution of IPPE's two). Several tags on one object are fused by one iterative PnP over all
their corners (object frame), seeded with the best single-tag pose. The object pose in the
world is ``world_from_camera · camera_from_tag · tag_from_object``.
"""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..errors import FileFormatError, InvalidInputError, ShapeError
from ..validation import require_positive, require_shape

#: OpenCV's AprilTag corner refinement reports corners in the pixel-*corner* convention (a black
#: square covering pixels 60..139 comes out at 60 and 140, its edges being at 59.5 and 139.5 in the
#: pixel-centre convention of :mod:`genhoi.camera`): this shift puts them back. It beats
#: CORNER_REFINE_SUBPIX on rendered tags (max corner error 0.15–0.36 px vs 0.3–1.3 px), which is
#: biased inwards (~0.1 px) and costs ~1 cm of depth on a 40-px tag.
APRILTAG_CORNER_SHIFT = -0.5

#: cells across the tag's black square (6 data + 2 border) and with the quiet zone
TAG_CELLS, TAG_CELLS_WITH_MARGIN = 8, 10


@dataclass(frozen=True)
class TagPlacement:
    """A tag fixed on an object.

    Attributes:
        tag_id: AprilTag 36h11 id (0–586).
        size: edge of the black square (m).
        object_from_tag: 4×4 pose of the tag frame in the object frame.
    """

    tag_id: int
    size: float
    object_from_tag: np.ndarray

    def __post_init__(self) -> None:
        pose = require_shape("object_from_tag", self.object_from_tag, (4, 4))
        require_positive("tag size", self.size)
        if not 0 <= int(self.tag_id) < 587:
            raise InvalidInputError(f"tag_id: AprilTag 36h11 ids are 0..586, got {self.tag_id}")
        object.__setattr__(self, "object_from_tag", pose)

    def corners_in_tag(self) -> np.ndarray:
        """``(4, 3)`` black-square corners in the tag frame, in detection order (top-left,
        top-right, bottom-right, bottom-left)."""
        half = self.size / 2.0
        return np.array([[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0], [-half, -half, 0.0]])

    def corners_in_object(self) -> np.ndarray:
        """``(4, 3)`` the same corners in the object frame."""
        corners = self.corners_in_tag()
        return corners @ self.object_from_tag[:3, :3].T + self.object_from_tag[:3, 3]


@dataclass(frozen=True)
class TagDetection:
    """One detected tag.

    Attributes:
        tag_id: decoded id.
        corners: ``(4, 2)`` pixel corners (top-left, top-right, bottom-right, bottom-left of the tag).
        camera_from_tag: 4×4 pose (OpenCV camera frame), or ``None`` if the size was unknown.
        reprojection_error: RMS corner error of that pose (pixels).
    """

    tag_id: int
    corners: np.ndarray
    camera_from_tag: np.ndarray | None = None
    reprojection_error: float = float("nan")


@dataclass(frozen=True)
class ObjectPoseEstimate:
    """An object pose recovered from tags.

    Attributes:
        world_from_object: 4×4 (m).
        camera_from_object: 4×4 (OpenCV camera frame).
        tag_ids: tags used.
        reprojection_error: RMS corner error (pixels).
    """

    world_from_object: np.ndarray
    camera_from_object: np.ndarray
    tag_ids: tuple[int, ...]
    reprojection_error: float


def _cv2():
    import cv2

    return cv2


def _dictionary():
    cv2 = _cv2()
    return cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)


def tag_image(tag_id: int, pixels_per_cell: int = 16) -> np.ndarray:
    """The printable tag with its white quiet zone: ``(10·p, 10·p) uint8`` grey (0 black, 255 white)."""
    cv2 = _cv2()
    marker = cv2.aruco.generateImageMarker(_dictionary(), int(tag_id), TAG_CELLS * pixels_per_cell, borderBits=1)
    margin = pixels_per_cell
    return cv2.copyMakeBorder(marker, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=255)


def _pose(rvec, tvec) -> np.ndarray:
    cv2 = _cv2()
    rotation, _ = cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3, 1))
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = np.asarray(tvec, dtype=float).reshape(3)
    return pose


def _invert(pose: np.ndarray) -> np.ndarray:
    inverse = np.eye(4)
    inverse[:3, :3] = pose[:3, :3].T
    inverse[:3, 3] = -pose[:3, :3].T @ pose[:3, 3]
    return inverse


def _grey(image: np.ndarray) -> np.ndarray:
    cv2 = _cv2()
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    if image.ndim == 2:
        return image
    raise ShapeError(f"image: expected (H, W, 3) RGB or (H, W) grey, got {image.shape}")


def detect_tags(
    image: np.ndarray,
    K: np.ndarray | None = None,
    tag_size: float | dict[int, float] | None = None,
    distortion: np.ndarray | None = None,
) -> list[TagDetection]:
    """Detects AprilTag 36h11 tags in an RGB (or grey) image; with intrinsics ``K`` and the tag
    size (m; one for all, or per id) also gives each tag's ``camera_from_tag``."""
    cv2 = _cv2()
    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_APRILTAG
    detector = cv2.aruco.ArucoDetector(_dictionary(), parameters)
    corners, ids, _ = detector.detectMarkers(_grey(image))
    detections: list[TagDetection] = []
    if ids is None:
        return detections
    for tag_corners, tag_id in zip(corners, ids.reshape(-1)):
        pixels = np.asarray(tag_corners, dtype=float).reshape(4, 2) + APRILTAG_CORNER_SHIFT
        size = tag_size.get(int(tag_id)) if isinstance(tag_size, dict) else tag_size
        if K is None or size is None:
            detections.append(TagDetection(int(tag_id), pixels))
            continue
        placement = TagPlacement(int(tag_id), float(size), np.eye(4))
        pose, error = _solve_square(placement.corners_in_tag(), pixels, np.asarray(K, dtype=float), distortion)
        detections.append(TagDetection(int(tag_id), pixels, pose, error))
    return detections


def _solve_square(points: np.ndarray, pixels: np.ndarray, K: np.ndarray, distortion) -> tuple[np.ndarray, float]:
    cv2 = _cv2()
    distortion = np.zeros(5) if distortion is None else np.asarray(distortion, dtype=float)
    count, rvecs, tvecs, errors = cv2.solvePnPGeneric(
        points.astype(np.float64), pixels.astype(np.float64), K, distortion, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    if count == 0:
        raise InvalidInputError("tag pose: solvePnP found no solution")
    errors = np.asarray(errors, dtype=float).reshape(-1)
    best = int(np.argmin(errors))
    return _pose(rvecs[best], tvecs[best]), float(errors[best])


def estimate_object_pose(
    image: np.ndarray,
    camera: Camera,
    tags: list[TagPlacement],
    distortion: np.ndarray | None = None,
) -> ObjectPoseEstimate:
    """The object's world pose from the tags of ``tags`` visible in ``image``.

    Raises:
        InvalidInputError: none of the object's tags is detected.
    """
    cv2 = _cv2()
    by_id = {int(t.tag_id): t for t in tags}
    detections = [d for d in detect_tags(image) if d.tag_id in by_id]
    if not detections:
        raise InvalidInputError(f"object pose: none of the tags {sorted(by_id)} is visible")
    K = camera.K
    best: tuple[np.ndarray, float] | None = None
    for detection in detections:
        placement = by_id[detection.tag_id]
        camera_from_tag, error = _solve_square(placement.corners_in_tag(), detection.corners, K, distortion)
        if best is None or error < best[1]:
            best = (camera_from_tag @ _invert(placement.object_from_tag), error)
    assert best is not None  # detections is not empty
    camera_from_object, error = best
    if len(detections) > 1:
        points = np.concatenate([by_id[d.tag_id].corners_in_object() for d in detections])
        pixels = np.concatenate([d.corners for d in detections])
        rvec, _ = cv2.Rodrigues(camera_from_object[:3, :3])
        tvec = camera_from_object[:3, 3].reshape(3, 1).copy()
        dist = np.zeros(5) if distortion is None else np.asarray(distortion, dtype=float)
        ok, rvec, tvec = cv2.solvePnP(points, pixels, K, dist, rvec, tvec, True, cv2.SOLVEPNP_ITERATIVE)
        if ok:
            camera_from_object = _pose(rvec, tvec)
            projected, _ = cv2.projectPoints(points, rvec, tvec, K, dist)
            error = float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - pixels) ** 2, axis=1))))
    world_from_object = camera.world_from_camera @ camera_from_object
    return ObjectPoseEstimate(world_from_object, camera_from_object, tuple(d.tag_id for d in detections), error)


# -- external estimators ---------------------------------------------------------------------


class PoseFrame(enum.Enum):
    """Frame a pose file is expressed in."""

    WORLD = "world"  #: ``world_from_object``
    CAMERA = "camera"  #: ``camera_from_object`` in the OpenCV camera frame (FoundationPose's output)


def load_pose_file(path: str | Path, frame: PoseFrame = PoseFrame.WORLD, camera: Camera | None = None) -> np.ndarray:
    """An external estimator's 4×4 object pose (FoundationPose etc.) as ``world_from_object``.

    Accepted files: text with 16 numbers (4 rows of 4, whitespace or comma separated), ``.npy``
    with a (4, 4) array, or JSON with a ``world_from_object`` / ``camera_from_object`` /
    ``pose`` 4×4 list (a JSON key says its own frame). Poses in the camera frame need ``camera``.
    """
    path = Path(path)
    try:
        if path.suffix == ".npy":
            pose = np.load(path)
        elif path.suffix == ".json":
            data = json.loads(path.read_text())
            if "world_from_object" in data:
                pose, frame = data["world_from_object"], PoseFrame.WORLD
            elif "camera_from_object" in data:
                pose, frame = data["camera_from_object"], PoseFrame.CAMERA
            else:
                pose = data["pose"]
        else:
            pose = np.array(path.read_text().replace(",", " ").split(), dtype=float)
        pose = np.asarray(pose, dtype=float).reshape(4, 4)
    except (OSError, ValueError, KeyError, TypeError, json.JSONDecodeError) as error:
        raise FileFormatError(f"pose file {path}: expected a 4x4 pose ({error})") from error
    if not np.all(np.isfinite(pose)) or not np.allclose(pose[3], [0, 0, 0, 1], atol=1e-6):
        raise FileFormatError(f"pose file {path}: not a homogeneous transform")
    rotation = pose[:3, :3]
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-4) or np.linalg.det(rotation) < 0:
        raise FileFormatError(f"pose file {path}: rotation block is not a rotation")
    if frame is PoseFrame.CAMERA:
        if camera is None:
            raise InvalidInputError(f"pose file {path}: a camera-frame pose needs the camera")
        pose = camera.world_from_camera @ pose
    return pose


# -- tags in the simulated scene -------------------------------------------------------------


def face_tag_placement(
    object_mesh_bounds: np.ndarray, face: str, tag_id: int = 0, size: float = 0.12, lift: float = 0.0005
) -> TagPlacement:
    """A tag centred on a face of the object's bounding box, ``lift`` m proud of it.

    ``face`` is ``"+x"``, ``"-x"``, ``"+y"``, ``"-y"`` or ``"+z"``: the tag's +z is that outward
    normal; for side faces its +y is world-up (object +z), for ``+z`` its +y is object +x.
    """
    bounds = np.asarray(object_mesh_bounds, dtype=float).reshape(2, 3)
    center = bounds.mean(axis=0)
    axes = {"+x": (0, 1.0), "-x": (0, -1.0), "+y": (1, 1.0), "-y": (1, -1.0), "+z": (2, 1.0)}
    if face not in axes:
        raise InvalidInputError(f"face: expected one of {', '.join(axes)}, got '{face}'")
    axis, sign = axes[face]
    normal = np.zeros(3)
    normal[axis] = sign
    up = np.array([1.0, 0.0, 0.0]) if axis == 2 else np.array([0.0, 0.0, 1.0])
    right = np.cross(up, normal)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([right, up, normal])
    position = center.copy()
    position[axis] = bounds[1 if sign > 0 else 0, axis] + sign * lift
    pose[:3, 3] = position
    return TagPlacement(tag_id, size, pose)


def add_tag_to_spec(spec, placement: TagPlacement, body: str = "object", pixels_per_cell: int = 16) -> None:
    """Adds a textured tag (with its quiet zone) as a thin visual quad on ``body`` of a MuJoCo
    ``MjSpec`` (a :func:`genhoi.scene.build_spec` result). Visual only (no collision, no mass)."""
    import mujoco

    from ..scene import GROUP_OBJECT

    parent = spec.body(body)
    if parent is None:
        from ..errors import UnknownNameError

        raise UnknownNameError(f"body '{body}' not in the spec")
    name = f"apriltag_{placement.tag_id}"
    image = tag_image(placement.tag_id, pixels_per_cell)
    rgb = np.repeat(image[:, :, None], 3, axis=2)
    spec.add_texture(
        name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=rgb.shape[1], height=rgb.shape[0], nchannel=3,
        data=np.ascontiguousarray(rgb).reshape(-1).tolist(),
    )  # fmt: skip
    material = spec.add_material(name=name, rgba=[1.0, 1.0, 1.0, 1.0], specular=0.0, shininess=0.0)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
    half = placement.size * TAG_CELLS_WITH_MARGIN / TAG_CELLS / 2.0
    thickness = 0.0002
    # a thin box: front face (tag +z) textured with the tag, image top at tag +y
    vertices, texcoords, faces = _textured_slab(half, thickness)
    spec.add_mesh(
        name=name, uservert=vertices.reshape(-1).tolist(), usertexcoord=texcoords.reshape(-1).tolist(),
        userface=faces.reshape(-1).tolist(), userfacetexcoord=faces.reshape(-1).tolist(),
    )  # fmt: skip
    rotation = placement.object_from_tag[:3, :3]
    quaternion = np.zeros(4)
    mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(rotation).reshape(9))
    parent.add_geom(
        name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, material=name, group=GROUP_OBJECT,
        contype=0, conaffinity=0, density=0.0, pos=placement.object_from_tag[:3, 3].tolist(), quat=quaternion.tolist(),
    )  # fmt: skip


def _textured_slab(half: float, thickness: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed thin box ``[-h, h]² × [-t, 0]``, vertices duplicated per face so that only the
    front (+z) face carries the texture; texcoord (0, 0) = top-left of the image."""
    front = np.array([[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0], [-half, -half, 0.0]])
    back = front + np.array([0.0, 0.0, -thickness])
    uv_front = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    white = np.full((4, 2), 0.02)  # a white corner pixel of the quiet zone
    quads = [
        (front, uv_front, [0, 3, 2, 1]),  # normal +z (counter-clockwise seen from +z)
        (back, white, [0, 1, 2, 3]),
    ]
    sides = []
    for i in range(4):
        j = (i + 1) % 4
        sides.append((np.array([front[i], back[i], back[j], front[j]]), white, [0, 3, 2, 1]))
    vertices: list[np.ndarray] = []
    texcoords: list[np.ndarray] = []
    faces: list[list[int]] = []
    for points, uv, order in quads + sides:
        base = len(vertices)
        vertices.extend(points)
        texcoords.extend(uv)
        a, b, c, d = (base + k for k in order)
        faces.extend([[a, b, c], [a, c, d]])
    return np.asarray(vertices), np.asarray(texcoords), np.asarray(faces, dtype=np.int32)


__all__ = [
    "TagPlacement",
    "TagDetection",
    "ObjectPoseEstimate",
    "PoseFrame",
    "tag_image",
    "detect_tags",
    "estimate_object_pose",
    "load_pose_file",
    "face_tag_placement",
    "add_tag_to_spec",
]
