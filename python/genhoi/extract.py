"""Contact-aware geometric constraint extraction (paper Sec. III-B, Fig. 7): video → :class:`Constraints`.

Stages, each a pluggable backend:

1. **key frame** (:mod:`genhoi.keyframe`): the earliest sampled frame where both hands hold the object;
2. **metric depth** (:mod:`genhoi.depth`): relative inverse depth of the key frame, its scale and shift fitted
   on the object's pixels, whose true depth comes from the digital twin (:class:`DigitalTwin`: the object
   mesh ray-cast at its known pose through the known camera);
3. **hand keypoints** (:mod:`genhoi.hands`) on the key frame and its ``±keypoint_frames`` neighbours; each
   hand's point at the key frame is a confidence-weighted local linear fit over those frames (the hands
   hardly move around contact; this averages detector noise without lagging a moving hand);
4. **lift**: the keypoint's metric depth is the median over a ``(2r+1)²`` window (over the hand-mask pixels
   in the window when there are enough of them, so background and object pixels at the hand's border do not
   leak in), back-projected along the camera ray → the **coarse** contact (world);
5. **visibility** from the colour inside the hand mask (:func:`genhoi.visibility.hand_visibility`), made robust
   with what the twin knows: a pixel counts as the hand only if its metric depth is consistent with a hand
   touching the object (the robot's own body shares the hand's grey and hides it at azimuths near 180°), and a
   mask covering less than a quarter of the palm's expected image area is a hidden hand's sliver. An empty mask
   means the hand is hidden (:class:`EmptyMaskPolicy`; or a disc of ``disc_radius_px`` around the keypoint is
   judged by colour);
6. **refine** on the object mesh (:class:`RefinementMode`). Default ``SURFACE_SEARCH``
   (:meth:`ConstraintExtractor.surface_candidates`): every crossing with the mesh of the camera rays near the
   keypoint is scored by its reprojection error, by how well its normal opposes the palm's facing direction
   (from ``R*``), by its depth against the hand's (visible) or the occluder's (hidden: behind it, and not on
   surface the image shows bare), and both hands are chosen together so that their offset matches the palms'
   in the recovered motion. ``PAPER``: the paper's rules (:func:`genhoi.contacts.refine_contact`): nearest
   surface point if the hand is visible; if it is occluded, where the camera ray through the keypoint leaves
   the object — the paper's last hit, or (identical on convex objects) the exit of the first solid part it
   crosses (:class:`OccludedHit`);
7. **orientation** ``R*`` from the recovered trajectory at the key frame (``robot.hand_poses``), as the paper
   keeps it.

``contact_detection=False`` skips 6 and uses the coarse points as targets (the paper's "W/o Cont. Det.").
The object has not moved before contact, so its initial (digital-twin) pose is its pose at the key frame.
"""

from __future__ import annotations

import enum
import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

from .camera import Camera
from .contacts import RefinementRule, refine_contact
from .depth import DepthEstimator, DepthFit, FitMethod, fit_depth_scale
from .errors import FileFormatError, HandDetectionError, InvalidInputError, ShapeError
from .hands import HandDetections, HandDetector, HandKeypoint, disc_mask
from .keyframe import Composite, KeyframeChoice, KeyframeSelector
from .mesh import Mesh, RaySelection
from .preflight import check_video_and_motion
from .trajectory import Trajectory, atomic_write
from .visibility import G1_HAND_RGB, Visibility, VisibilityThresholds, colour_matches

CONSTRAINTS_FILE = "constraints.json"
FORMAT_VERSION = 1
HANDS = ("left", "right")


# ------------------------------------------------------------------------------------------ records


@dataclass
class HandConstraint:
    """One hand's terminal constraint (all positions m, world frame unless named otherwise).

    Attributes:
        coarse: ``(3,)`` coarse contact lifted from the key frame's keypoint and metric depth.
        visible: whether the hand is visible (not occluded) in the key frame, from the hand-mask colour.
        visibility_confidence: fraction of hand-coloured pixels in the mask, ``[0, 1]``.
        target: ``(3,)`` the target contact position ``p*`` (refined on the mesh, or the coarse point when
            contact detection is off).
        target_in_object: ``(3,)`` ``target`` in the object frame.
        rotation: ``(3, 3)`` world rotation ``R*`` of the hand contact frame from the recovered trajectory.
        keypoint: ``(2,)`` the 2D hand point used (px).
        rule: how ``target`` was obtained (a :class:`genhoi.contacts.RefinementRule` value, or ``"coarse"``).
    """

    coarse: np.ndarray
    visible: bool
    visibility_confidence: float
    target: np.ndarray
    target_in_object: np.ndarray
    rotation: np.ndarray
    keypoint: np.ndarray
    rule: str

    def __post_init__(self) -> None:
        for name, shape in (("coarse", (3,)), ("target", (3,)), ("target_in_object", (3,)), ("rotation", (3, 3)),
                            ("keypoint", (2,))):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise ShapeError(f"{name}: expected {shape}, got {value.shape}")
            setattr(self, name, value)
        self.visible = bool(self.visible)
        self.visibility_confidence = float(self.visibility_confidence)

    @property
    def target_pose(self) -> np.ndarray:
        """4×4 world target pose ``T*`` of the hand contact frame (``R*``, ``p*``)."""
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = self.rotation, self.target
        return pose

    def to_json(self) -> dict:
        return {
            "coarse": self.coarse.tolist(), "visible": self.visible,
            "visibility_confidence": self.visibility_confidence, "target": self.target.tolist(),
            "target_in_object": self.target_in_object.tolist(), "rotation": self.rotation.tolist(),
            "keypoint": self.keypoint.tolist(), "rule": self.rule,
        }

    @classmethod
    def from_json(cls, record: dict) -> HandConstraint:
        return cls(
            coarse=record["coarse"], visible=record["visible"], visibility_confidence=record["visibility_confidence"],
            target=record["target"], target_in_object=record["target_in_object"], rotation=record["rotation"],
            keypoint=record.get("keypoint", [np.nan, np.nan]), rule=str(record.get("rule", "")),
        )


@dataclass
class Constraints:
    """The object-centric terminal constraints the optimizer consumes (``constraints.json``).

    Attributes:
        key_frame: index of the key (terminal interaction) frame in the recovered trajectory (30 fps).
        key_time_s: its time in the video (s).
        video_frame: its index in the video.
        left, right: the two hands' constraints.
        object_pose: 4×4 ``world_from_object`` at the key frame (the digital twin's pose).
        depth_fit: the metric-depth fit (its residuals are the ``depth_fit_residual`` of the file).
        contact_detection: whether targets were refined on the mesh (False: the coarse points).
    """

    key_frame: int
    key_time_s: float
    video_frame: int
    left: HandConstraint
    right: HandConstraint
    object_pose: np.ndarray
    depth_fit: DepthFit
    contact_detection: bool = True

    def __post_init__(self) -> None:
        self.object_pose = np.asarray(self.object_pose, dtype=float)
        if self.object_pose.shape != (4, 4):
            raise ShapeError(f"object_pose: expected (4, 4), got {self.object_pose.shape}")

    @property
    def hands(self) -> tuple[HandConstraint, HandConstraint]:
        return self.left, self.right

    def target_poses(self) -> np.ndarray:
        """``(2, 4, 4)`` [left, right] world target poses ``T*`` (``R*``, ``p*``)."""
        return np.stack([hand.target_pose for hand in self.hands])

    def target_poses_in_object(self) -> np.ndarray:
        """``(2, 4, 4)`` [left, right] target poses in the object frame (``object_from_hand``), the form
        that steerable re-targeting moves with a new object pose."""
        return np.linalg.inv(self.object_pose)[None] @ self.target_poses()

    def target_poses_for(self, object_pose: np.ndarray) -> np.ndarray:
        """``(2, 4, 4)`` world target poses for the object placed at ``object_pose`` (re-targeting)."""
        return np.asarray(object_pose, dtype=float)[None] @ self.target_poses_in_object()

    def to_terminal_constraints(self):
        """The optimizer's :class:`genhoi.optimize.TerminalConstraints` (object-frame hand poses + key frame)."""
        from .optimize import TerminalConstraints

        return TerminalConstraints(self.target_poses_in_object(), self.key_frame)

    def to_json(self) -> dict:
        return {
            "format_version": FORMAT_VERSION,
            "key_frame": int(self.key_frame),
            "key_time_s": float(self.key_time_s),
            "video_frame": int(self.video_frame),
            "hands": {name: hand.to_json() for name, hand in zip(HANDS, self.hands)},
            "object_pose": self.object_pose.tolist(),
            "depth_fit_residual": {"inverse_rms": self.depth_fit.residual_inverse_rms,
                                   "depth_median_m": self.depth_fit.residual_depth_median_m},
            "depth_fit": self.depth_fit.to_json(),
            "contact_detection": bool(self.contact_detection),
        }

    @classmethod
    def from_json(cls, record: dict) -> Constraints:
        try:
            return cls(
                key_frame=int(record["key_frame"]), key_time_s=float(record["key_time_s"]),
                video_frame=int(record.get("video_frame", -1)),
                left=HandConstraint.from_json(record["hands"]["left"]),
                right=HandConstraint.from_json(record["hands"]["right"]),
                object_pose=np.array(record["object_pose"], dtype=float),
                depth_fit=DepthFit.from_json(record["depth_fit"]),
                contact_detection=bool(record.get("contact_detection", True)),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise FileFormatError(f"constraints: not a genhoi constraints record ({error!r})") from error

    def save(self, path: str | Path) -> Path:
        """Writes ``constraints.json`` (``path`` a file, or a folder to hold it), atomically."""
        path = Path(path)
        if path.is_dir() or not path.suffix:
            path = path / CONSTRAINTS_FILE
        text = json.dumps(self.to_json(), indent=2)
        return atomic_write(path, lambda tmp: tmp.write_text(text))

    @classmethod
    def load(cls, path: str | Path) -> Constraints:
        path = Path(path)
        if path.is_dir():
            path = path / CONSTRAINTS_FILE
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise FileFormatError(f"path: cannot read {path} as JSON ({error})") from error
        return cls.from_json(record)


# ----------------------------------------------------------------------------------- digital twin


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
    """

    camera: Camera
    object_mesh: Mesh
    object_pose: np.ndarray
    object_rgb: np.ndarray
    hand_rgb: np.ndarray = field(default_factory=lambda: np.array([G1_HAND_RGB, G1_WRIST_RGB], dtype=float))
    _object_depth: np.ndarray | None = field(default=None, repr=False)
    _face_normals: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.object_pose = np.asarray(self.object_pose, dtype=float)
        if self.object_pose.shape != (4, 4):
            raise ShapeError(f"object_pose: expected (4, 4), got {self.object_pose.shape}")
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
        )

    @classmethod
    def from_scene_dir(cls, folder: str | Path) -> DigitalTwin:
        """From an exported scene folder (``camera.json`` + ``scene.xml`` of ``genhoi scene``): the object
        mesh, initial pose and colour are read from the MuJoCo model."""
        import mujoco

        from .scene import OBJECT_BODY, OBJECT_VISUAL_GEOM, free_joint_to_pose, object_qpos_address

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
        vertices = np.asarray(model.mesh_vert[start:start + count], dtype=float)
        faces = np.asarray(model.mesh_face[face_start:face_start + face_count], dtype=np.int64)
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, model.geom_quat[geom])
        vertices = vertices @ rotation.reshape(3, 3).T + model.geom_pos[geom]  # mesh → body (= object) frame
        data = mujoco.MjData(model)
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "initial")
        if key >= 0:
            mujoco.mj_resetDataKeyframe(model, data, key)
        address = object_qpos_address(model)
        pose = free_joint_to_pose(data.qpos[address:address + 7])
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


# ------------------------------------------------------------------------------------------ config


class EmptyMaskPolicy(enum.Enum):
    """What to do when a detected hand mask has too few pixels (the hand is hidden)."""

    #: the hand is hidden: the detector segments the hand's visible pixels (e.g. the ``sim`` emulator, or a
    #: segmenter prompted with the keypoint) and found (almost) none
    OCCLUDED = "occluded"
    #: judge visibility on a disc around the keypoint (paper: colour region), for detectors whose masks are
    #: unreliable; only the hand's own colour counts there (the robot body shares the wrist's)
    KEYPOINT_DISC = "keypoint_disc"
    ERROR = "error"  #: raise :class:`~genhoi.errors.HandDetectionError`


class OccludedHit(enum.Enum):
    """Which intersection of the camera ray an occluded hand's contact is."""

    LAST_HIT = "last_hit"  #: the paper's rule: where the ray finally leaves the object
    FIRST_EXIT = "first_exit"  #: where it leaves the first solid part it enters (the same for convex objects;
    #: for a chair or table, the back of the part that hides the hand rather than a leg farther on)


class RefinementMode(enum.Enum):
    """How a hand's 2D keypoint (and depth) becomes a contact point on the object mesh."""

    #: the paper's rules: nearest surface point to the coarse point if visible, the camera ray's last hit (or
    #: first exit, :class:`OccludedHit`) if occluded, with the safeguards of :class:`ExtractionConfig`
    PAPER = "paper"
    #: the most probable surface points near the keypoints' camera rays
    #: (:meth:`ConstraintExtractor.surface_candidates`): every crossing of the rays through the pixels within
    #: ``search_radius_px`` of the keypoint with the mesh is scored by its reprojection error, by how well its
    #: outward normal opposes the palm's facing direction (``R*`` from the recovered trajectory) and by its depth
    #: against the hand's measured depth (visible) or the occluder's (the hand lies behind what hides it); the
    #: two hands are chosen together, their offset matching the palms' in the recovered trajectory
    SURFACE_SEARCH = "surface_search"


#: Palm facing direction of the G1's hand contact frames, in the frame (left, right): the palms face −y on the
#: left hand and +y on the right (:mod:`genhoi.sources.grasp_plan`); a palm on a surface faces along −normal.
G1_PALM_AXES = ((0.0, -1.0, 0.0), (0.0, 1.0, 0.0))


@dataclass(frozen=True)
class ExtractionConfig:
    """Parameters of the lift-and-refine stage.

    Attributes:
        depth_window_px: half size ``r`` of the depth median window (px): ``(2r+1)²`` pixels.
        min_mask_window_pixels: hand-mask pixels needed in the window to take the depth over them only.
        mask_depth_percentile: percentile of the hand-mask pixels' depths taken as the hand's depth: below the
            median because a thin hand region seen past the object is smeared toward the farther background.
        keypoint_frames: neighbours on each side of the key frame whose detections are fitted (0: key only).
        min_mask_pixels: a hand mask with fewer pixels counts as empty (see ``empty_mask``).
        empty_mask: :class:`EmptyMaskPolicy`.
        disc_radius_px: radius of the keypoint disc for the visibility test of an empty mask (px).
        visibility_radius_px: the colour test looks at the hand mask within this radius of the keypoint (the
            palm itself, not a finger or wrist that peeks out beside an occluder); if fewer than
            ``min_mask_window_pixels`` mask pixels lie there, at the disc of ``disc_radius_px`` instead, where
            only the first (the hand's own) colour of ``DigitalTwin.hand_rgb`` counts — the others (the wrist's
            silver) are also the robot body's, which often hides a hand at azimuths near 180°.
        hand_depth_offset_m: the keypoint marks the palm centre, the depth map sees the hand's surface in
            front of it: this much is added to the measured depth of a visible hand (m).
        snap_radius_px: an occluded hand whose camera ray misses the object (it sits just beyond the
            silhouette's edge) is ray-cast through the nearest silhouette pixel if it lies within this radius.
        max_contact_gap_m: a hand judged visible whose coarse point is farther than this from the object has
            a wrong depth (a thin hand region smeared with what lies beside it, or something in front of it,
            e.g. the robot's own body at azimuths near 180°); its contact is then the object point closest to
            the keypoint's camera ray within ±``ray_search_m`` of the measured distance, each metre away from
            that distance costing ``ray_depth_weight`` metres of gap.
        occluded_hit: :class:`OccludedHit`. Default ``FIRST_EXIT``: the same point as the paper's last hit on
            convex objects (box, cylinder); on the demonstrator's table (hands under the top) the last hit lands
            on a leg or the far edge (35 cm off) while the first exit is the top's underside (4 cm).
        fit_method: scale/shift estimator of the depth fit.
        min_object_pixels: fewer visible object pixels → :class:`~genhoi.errors.DepthFitError`.
        contact_band_m: depth test of the visibility decision (None: colour only): at the key frame the hand
            touches the object, so a pixel counts as the hand only if its metric depth is at most this much in
            front of the nearest object depth of the twin within ``object_radius_px`` of the keypoint (the
            robot's own body, which often hides a hand at azimuths near 180° and shares its dark grey, lies
            20–30 cm in front of the object; the hand's back at most its thickness).
        object_radius_px: see ``contact_band_m``.
        min_visible_fraction: a hand mask is judged visible only if it covers at least this fraction of the
            hand's expected image area ``hand_area_m2 · fx · fy / z²`` (``z``: the object's twin depth near the
            keypoint): a sliver of a hidden hand has a depth smeared with its occluder's (0 disables the test;
            not applied to the guessed disc of an empty mask).
        hand_area_m2: the hand's projected area (m²; the G1 rubber hand is about 13 × 6.5 cm).
        refinement: :class:`RefinementMode`; default ``SURFACE_SEARCH``, ``PAPER`` gives the paper's rules.
        keypoint_sigma_px: the fitted keypoint's standard error (px) in the surface search (the emulated
            detector's 4 px per frame over the ``2·keypoint_frames + 1`` fitted frames: about 1.6 px RMS).
        search_radius_px: rays are cast through every pixel within this radius of the keypoint.
        palm_weight: cost of a surface point whose normal points along the palm instead of against it (the
            cost is ``palm_weight · (1 + f·n) / 2``; reprojection costs ``(e / keypoint_sigma_px)²``).
        palm_axes: palm facing direction in each hand's contact frame (left, right); default the G1's.
        visible_depth_offset_m: how far behind the hand mask's depth (its ``mask_depth_percentile``) the contact
            lies: the camera sees the hand's back or side, in front of the palm (the G1 rubber hand is 6.7 cm
            thick). Measured on 20 visible hands of the demonstrator videos with the ``sim`` depth emulator:
            mean 5.0 cm, standard deviation 2.1 cm, no clear dependence on the viewing direction.
        depth_sigma_m: standard deviation of the depth term (that scatter, plus the depth fit's).
        occluder_tolerance_m: an occluded hand's surface may lie this much in front of its occluder's depth.
        bare_surface_weight: cost of a hidden hand's candidate on object surface the image shows bare.
        span_sigma_m: the two contacts are chosen together, their offset expected to match the palms' offset in
            the recovered trajectory within this standard deviation (m; None: each hand alone).
    """

    depth_window_px: int = 3
    min_mask_window_pixels: int = 8
    keypoint_frames: int = 5
    min_mask_pixels: int = 15
    empty_mask: EmptyMaskPolicy = EmptyMaskPolicy.OCCLUDED
    disc_radius_px: float = 6.0
    visibility_radius_px: float = 8.0
    hand_depth_offset_m: float = 0.03
    snap_radius_px: float = 20.0
    mask_depth_percentile: float = 25.0
    occluded_hit: OccludedHit = OccludedHit.FIRST_EXIT
    max_contact_gap_m: float = 0.06
    ray_search_m: float = 0.4
    ray_depth_weight: float = 0.1
    fit_method: FitMethod = FitMethod.RANSAC
    min_object_pixels: int = 100
    contact_band_m: float | None = 0.12
    object_radius_px: float = 12.0
    min_visible_fraction: float = 0.25
    hand_area_m2: float = 0.008
    refinement: RefinementMode = RefinementMode.SURFACE_SEARCH
    keypoint_sigma_px: float = 2.0
    search_radius_px: float = 6.0
    palm_weight: float = 8.0
    palm_axes: tuple[tuple[float, float, float], tuple[float, float, float]] = G1_PALM_AXES
    visible_depth_offset_m: float = 0.05
    depth_sigma_m: float = 0.025
    occluder_tolerance_m: float = 0.02
    span_sigma_m: float | None = 0.05
    bare_surface_weight: float = 8.0

    def __post_init__(self) -> None:
        if self.depth_window_px < 0 or self.keypoint_frames < 0 or self.disc_radius_px <= 0:
            raise InvalidInputError("depth_window_px / keypoint_frames: must be ≥ 0; disc_radius_px: > 0")
        if self.keypoint_sigma_px <= 0 or self.search_radius_px < 0 or self.depth_sigma_m <= 0:
            raise InvalidInputError("keypoint_sigma_px, depth_sigma_m: must be > 0; search_radius_px: ≥ 0")
        object.__setattr__(self, "refinement", RefinementMode(self.refinement))


# -------------------------------------------------------------------------------------------- lift


#: The G1's wrist links (MJCF material ``silver``), part of the hand's segment.
G1_WRIST_RGB = (0.7, 0.7, 0.7)


def hand_colour_visibility(image: np.ndarray, region: np.ndarray, hand_rgb: np.ndarray, object_rgb: np.ndarray,
                           thresholds: VisibilityThresholds = VisibilityThresholds(),
                           depth_ok: np.ndarray | None = None) -> Visibility:
    """:func:`genhoi.visibility.hand_visibility` for a hand of several colours: the hand fraction counts the
    region's pixels matching any of ``hand_rgb (k, 3)`` (and, given ``depth_ok (H, W)`` bool, whose depth is
    consistent with a hand touching the object); visible iff that fraction ≥ ``thresholds.min_hand_fraction``
    and ≥ the object-colour fraction."""
    pixels = np.asarray(image)[region]
    if len(pixels) == 0:
        return Visibility(visible=False, confidence=0.0, object_fraction=0.0, pixel_count=0)
    matches = np.zeros(len(pixels), dtype=bool)
    for colour in np.atleast_2d(hand_rgb):
        matches |= colour_matches(pixels, colour, thresholds.colour)
    if depth_ok is not None:
        matches &= np.asarray(depth_ok, dtype=bool)[region]
    hand_fraction = float(matches.mean())
    object_fraction = float(colour_matches(pixels, object_rgb, thresholds.colour).mean())
    visible = hand_fraction >= thresholds.min_hand_fraction and hand_fraction >= object_fraction
    return Visibility(visible=visible, confidence=hand_fraction, object_fraction=object_fraction,
                      pixel_count=len(pixels))


def lift_keypoint(camera: Camera, metric_depth: np.ndarray, point: np.ndarray, *, window_px: int = 3,
                  mask: np.ndarray | None = None, min_mask_pixels: int = 8,
                  mask_percentile: float = 50.0) -> tuple[np.ndarray, float]:
    """Back-projects a pixel with a robust depth: the median of the finite metric depths in a
    ``(2·window_px+1)²`` window around ``point``. With a ``mask`` (eroded by 2 px when enough survives), the
    ``mask_percentile`` percentile (default the median) is over mask pixels only, the window doubling up to 3
    times until ``min_mask_pixels`` of them are in it; without one (or with none near), the median over every
    finite pixel, the window doubling until it has one.

    Returns ``((3,) world point, depth used (m))``; :class:`~genhoi.errors.HandDetectionError` if no depth.
    """
    height, width = metric_depth.shape
    if mask is not None:  # drop the mask's border: depth there is smeared with what lies beside the hand
        eroded = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        mask = eroded if np.count_nonzero(eroded) >= min_mask_pixels else mask
    u, v = float(point[0]), float(point[1])
    if not (np.isfinite(u) and np.isfinite(v)) or not (-0.5 <= u < width - 0.5 and -0.5 <= v < height - 0.5):
        raise HandDetectionError(f"point: hand keypoint ({u:.1f}, {v:.1f}) lies outside the {width}×{height} image")
    column, row = int(round(u)), int(round(v))

    def window(radius: int, within: np.ndarray | None) -> np.ndarray:
        r0, r1 = max(row - radius, 0), min(row + radius + 1, height)
        c0, c1 = max(column - radius, 0), min(column + radius + 1, width)
        values = metric_depth[r0:r1, c0:c1]
        keep = np.isfinite(values) & (values > 0)
        if within is not None:
            keep &= within[r0:r1, c0:c1]
        return values[keep]

    base = max(1, int(window_px))
    if mask is not None:  # the hand's own pixels, searched up to 8× the window (a keypoint just off the mask)
        for radius in (base, 2 * base, 4 * base, 8 * base):
            values = window(radius, mask)
            if len(values) >= min_mask_pixels:
                depth = float(np.percentile(values, mask_percentile))
                return camera.unproject(np.array([[u, v]]), np.array([depth]))[0], depth
    for radius in (base, 2 * base, 4 * base, 8 * base):
        values = window(radius, None)
        if len(values):
            depth = float(np.median(values))
            return camera.unproject(np.array([[u, v]]), np.array([depth]))[0], depth
    raise HandDetectionError(f"metric depth: no finite depth around the hand keypoint ({u:.1f}, {v:.1f})")


def fit_keypoint_track(frames: np.ndarray, points: np.ndarray, confidences: np.ndarray, key_frame: int) -> np.ndarray:
    """Confidence-weighted least-squares line through ``points (n, 2)`` over ``frames (n,)``, evaluated at
    ``key_frame`` (with one frame, that frame's point)."""
    frames = np.asarray(frames, dtype=float)
    weights = np.maximum(np.asarray(confidences, dtype=float), 1e-6)
    if len(frames) < 3 or np.ptp(frames) == 0:
        return (points * weights[:, None]).sum(0) / weights.sum()
    design = np.column_stack([np.ones_like(frames), frames - key_frame])
    sqrt_w = np.sqrt(weights)[:, None]
    coefficients, *_ = np.linalg.lstsq(design * sqrt_w, points * sqrt_w, rcond=None)
    return coefficients[0]


# ------------------------------------------------------------------------------------------ result


@dataclass
class Extraction:
    """Everything one extraction produced (the constraints plus what the diagnostics draw).

    Attributes:
        constraints: the record written to ``constraints.json``.
        choice: the key-frame choice; ``composite``: the candidate grid it was chosen from.
        key_image: ``(H, W, 3)`` the key frame.
        detections: hand detections on the key frame (masks drawn in ``contacts.png``).
        keypoints: ``(2, 2)`` [left, right] fitted hand points at the key frame (px).
        metric_depth: ``(H, W)`` the key frame's metric depth (m).
        refined: ``(2, 3)`` refined contacts (world) whether or not they were used as targets.
        timings_s: seconds per step; ``"neural"`` sums the backends' (networks', emulators' or the VLM's)
            time, ``"total_excluding_neural"`` is the rest.
    """

    constraints: Constraints
    choice: KeyframeChoice
    composite: Composite
    key_image: np.ndarray
    detections: HandDetections
    keypoints: np.ndarray
    metric_depth: np.ndarray
    refined: np.ndarray
    timings_s: dict[str, float]


@dataclass
class _HandLift:
    """One hand after lifting: its keypoint (px), coarse point (world), visibility, the depth of its mask (m;
    the window's when it has none) and the depth seen at the keypoint (m)."""

    keypoint: np.ndarray
    coarse: np.ndarray
    visibility: Visibility
    hand_depth: float
    seen_depth: float


class ConstraintExtractor:
    """Runs the extraction for one video (see the module docstring).

    Args:
        twin: the digital twin (camera, object mesh, pose, colours).
        robot: the robot model (hand contact frames for ``R*``).
        keyframe_selector, depth_estimator, hand_detector: the stage backends.
        config: :class:`ExtractionConfig`.
        person_box: ``[x0, y0, x1, y1]`` box around the robot for a top-down hand detector (None: whole frame).
    """

    def __init__(self, twin: DigitalTwin, robot, keyframe_selector: KeyframeSelector,
                 depth_estimator: DepthEstimator, hand_detector: HandDetector,
                 config: ExtractionConfig | None = None, person_box: np.ndarray | None = None) -> None:
        self.twin = twin
        self.robot = robot
        self.keyframe_selector = keyframe_selector
        self.depth_estimator = depth_estimator
        self.hand_detector = hand_detector
        self.config = config or ExtractionConfig()
        self.person_box = person_box

    def extract(self, video, trajectory: Trajectory, *, contact_detection: bool = True) -> Extraction:
        """Constraints from ``video`` (frames ``(N, H, W, 3)`` uint8 RGB, ``fps``) and the motion recovered
        from it (``trajectory``, 30 fps). ``contact_detection=False``: coarse points as targets."""
        config, twin, camera = self.config, self.twin, self.twin.camera
        frames = video.frames  # an array, or lazily decoded/rendered frames with shape and integer indexing
        if len(frames.shape) != 4 or tuple(frames.shape[1:3]) != (camera.height, camera.width):
            raise ShapeError(f"video: frames {frames.shape} do not match the camera's {camera.height}×{camera.width}")
        check_video_and_motion(len(frames), video.fps, trajectory)  # the motion must cover the video
        timings: dict[str, float] = {"neural": 0.0}
        neural = _NeuralClock(timings)

        start = time.perf_counter()
        object_depth = twin.object_depth
        timings["twin_render"] = time.perf_counter() - start

        start = time.perf_counter()
        choice = self.keyframe_selector.select(video)
        composite = self.keyframe_selector.last_composite
        timings["keyframe"] = time.perf_counter() - start
        # backend time inside the selection: its hand detector's (offline), or all of it (a VLM request)
        timings["neural"] += getattr(self.keyframe_selector, "detector_time_s", timings["keyframe"])
        key = choice.video_frame
        key_image = frames[key]
        trajectory_frame = min(choice.trajectory_frame, len(trajectory.qpos) - 1)

        start = time.perf_counter()
        with neural:
            prediction = self.depth_estimator.predict(key_image, frame_index=key)
        fit_start = time.perf_counter()
        depth_fit = fit_depth_scale(prediction, object_depth, np.isfinite(object_depth), method=config.fit_method,
                                    min_pixels=config.min_object_pixels)
        metric_depth = depth_fit.metric_depth(prediction)
        timings["depth_fit"] = time.perf_counter() - fit_start
        timings["depth"] = time.perf_counter() - start

        start = time.perf_counter()
        neighbours = [f for f in range(key - config.keypoint_frames, key + config.keypoint_frames + 1)
                      if 0 <= f < len(frames)]
        tracks: dict[int, HandDetections] = {}
        for frame_index in neighbours:
            with neural:
                tracks[frame_index] = self.hand_detector.detect(frames[frame_index], frame_index=frame_index,
                                                                person_box=self.person_box)
        detections = tracks[key]
        keypoints = np.zeros((2, 2))
        for hand_index in range(2):
            points = np.array([tracks[f].left.point if hand_index == 0 else tracks[f].right.point for f in neighbours])
            confidences = np.array([(tracks[f].left if hand_index == 0 else tracks[f].right).confidence
                                    for f in neighbours])
            keypoints[hand_index] = fit_keypoint_track(np.array(neighbours), points, confidences, key)
        timings["hands"] = time.perf_counter() - start

        start = time.perf_counter()
        hand_poses = np.asarray(self.robot.hand_poses(trajectory.qpos[trajectory_frame]))
        hand_rotations = hand_poses[:, :3, :3]
        object_from_world = np.linalg.inv(twin.object_pose)
        lifts = [self._lift(HANDS[hand_index], hand, keypoints[hand_index], key_image, metric_depth)
                 for hand_index, hand in enumerate(detections)]
        if config.refinement is RefinementMode.PAPER:
            refinements = [self._refine(lift.keypoint, lift.coarse, lift.visibility.visible) for lift in lifts]
        else:
            palms = [hand_rotations[index] @ np.asarray(config.palm_axes[index], dtype=float) for index in range(2)]
            refinements = self._search_pair(lifts, palms, hand_poses[1, :3, 3] - hand_poses[0, :3, 3], metric_depth)
        hands, refined_points = [], np.zeros((2, 3))
        for hand_index, (lift, (refined, refined_rule)) in enumerate(zip(lifts, refinements)):
            target = refined if contact_detection else lift.coarse
            target_in_object = object_from_world[:3, :3] @ target + object_from_world[:3, 3]
            hands.append(HandConstraint(
                coarse=lift.coarse, visible=lift.visibility.visible,
                visibility_confidence=lift.visibility.confidence, target=target, target_in_object=target_in_object,
                rotation=hand_rotations[hand_index], keypoint=lift.keypoint,
                rule=refined_rule if contact_detection else "coarse"))
            refined_points[hand_index] = refined
        timings["lift_refine"] = time.perf_counter() - start

        constraints = Constraints(
            key_frame=trajectory_frame, key_time_s=choice.time_s, video_frame=key, left=hands[0], right=hands[1],
            object_pose=twin.object_pose, depth_fit=depth_fit, contact_detection=contact_detection,
        )
        timings["total"] = sum(v for k, v in timings.items() if k in ("twin_render", "keyframe", "depth", "hands",
                                                                      "lift_refine"))
        timings["total_excluding_neural"] = timings["total"] - timings["neural"]
        return Extraction(constraints, choice, composite, key_image, detections, keypoints, metric_depth,
                          refined_points, timings)

    def _lift(self, name: str, hand: HandKeypoint, keypoint: np.ndarray, image: np.ndarray,
              metric_depth: np.ndarray) -> _HandLift:
        """Steps 4–5 for one hand: visibility, coarse point, the depths the refinement uses."""
        config, twin, camera = self.config, self.twin, self.twin.camera
        if hand.mask.shape != image.shape[:2]:
            raise ShapeError(f"{name} hand mask: shape {hand.mask.shape} differs from the frame's {image.shape[:2]}")
        has_mask = hand.mask_pixels >= config.min_mask_pixels
        if not has_mask and config.empty_mask is EmptyMaskPolicy.ERROR:
            raise HandDetectionError(f"{name} hand mask: {hand.mask_pixels} pixels (need ≥ {config.min_mask_pixels})")
        near = disc_mask(image.shape[:2], keypoint, config.visibility_radius_px)
        inner = cv2.erode(hand.mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & near
        # the mask's inner pixels: video codecs bleed a saturated neighbour's chroma into a thin hand's border
        region = inner if np.count_nonzero(inner) >= config.min_mask_window_pixels else hand.mask & near
        hand_colours = twin.hand_rgb
        guessed = False
        if np.count_nonzero(region) < config.min_mask_window_pixels:
            region = disc_mask(image.shape[:2], keypoint, config.disc_radius_px)
            hand_colours = twin.hand_rgb[:1]  # a guessed region: only the hand's own colour, not the robot's
            guessed = True
            if not region.any():
                raise HandDetectionError(f"{name} hand: keypoint {keypoint.round(1).tolist()} is off the image and "
                                         "its mask is empty")
        object_depth = self._object_depth_near(keypoint)
        depth_ok = None
        if config.contact_band_m is not None and object_depth is not None:
            with np.errstate(invalid="ignore"):
                depth_ok = metric_depth >= object_depth - config.contact_band_m
        visibility = hand_colour_visibility(image, region, hand_colours, twin.object_rgb, depth_ok=depth_ok)
        if not has_mask and config.empty_mask is EmptyMaskPolicy.OCCLUDED:
            visibility = Visibility(visible=False, confidence=0.0, object_fraction=visibility.object_fraction,
                                    pixel_count=hand.mask_pixels)
        if visibility.visible and not guessed and config.min_visible_fraction > 0 and object_depth is not None:
            expected = config.hand_area_m2 * camera.K[0, 0] * camera.K[1, 1] / object_depth**2
            if hand.mask_pixels < config.min_visible_fraction * expected:  # a sliver of a hidden hand
                visibility = replace(visibility, visible=False)
        coarse, depth = lift_keypoint(camera, metric_depth, keypoint, window_px=config.depth_window_px,
                                      mask=hand.mask if has_mask else None,
                                      min_mask_pixels=config.min_mask_window_pixels,
                                      mask_percentile=config.mask_depth_percentile)
        if visibility.visible:
            coarse = camera.unproject(keypoint[None], np.array([depth + config.hand_depth_offset_m]))[0]
        _, seen_depth = lift_keypoint(camera, metric_depth, keypoint, window_px=config.depth_window_px)
        return _HandLift(keypoint=keypoint, coarse=coarse, visibility=visibility, hand_depth=depth,
                         seen_depth=seen_depth)

    def _object_depth_near(self, keypoint: np.ndarray) -> float | None:
        """The nearest twin object depth within ``object_radius_px`` of ``keypoint`` (m), None if none."""
        depth = self.twin.object_depth
        radius = int(np.ceil(self.config.object_radius_px))
        column, row = int(round(keypoint[0])), int(round(keypoint[1]))
        r0, r1 = max(row - radius, 0), min(row + radius + 1, depth.shape[0])
        c0, c1 = max(column - radius, 0), min(column + radius + 1, depth.shape[1])
        if r0 >= r1 or c0 >= c1:
            return None
        window = depth[r0:r1, c0:c1]
        finite = window[np.isfinite(window)]
        return float(finite.min()) if len(finite) else None

    def surface_candidates(self, keypoint: np.ndarray, palm: np.ndarray, visible: bool, measured_depth: float,
                           metric_depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Candidate contacts of one hand on the object surface and their costs
        (:attr:`RefinementMode.SURFACE_SEARCH`; the pair is chosen by :meth:`_search_pair`).

        Candidates: every crossing (entry or exit) with the mesh of the camera rays through the pixels within
        ``search_radius_px`` of ``keypoint``. A crossing ``p`` on a face of outward normal ``n``, cast through a
        pixel ``e`` px from the keypoint, costs

        - ``(e / keypoint_sigma_px)²`` (the keypoint's error);
        - ``palm_weight · (1 + f·n) / 2`` with ``f`` = ``palm`` (the palm's facing direction from ``R*``): a palm
          pressed on a surface faces along −n, so this picks the right side of a part the ray crosses;
        - visible hand: ``((z(p) − o − measured_depth) / depth_sigma_m)²``, ``measured_depth`` the hand mask's
          depth and ``o`` = ``visible_depth_offset_m`` how far in front of the contact the seen hand surface lies;
        - occluded hand: ``(max(0, d − occluder_tolerance_m − (z(p) − o)) / depth_sigma_m)²``, ``d`` the depth
          the image shows at the ray's pixel (``metric_depth``, 3×3 median): the hidden hand lies behind what
          hides it; and ``bare_surface_weight`` if ``p`` is the first crossing of its ray and ``d`` shows nothing
          in front of it (within ``occluder_tolerance_m``): a hand pressed there would be seen.
          ``measured_depth`` is not used for a hidden hand.

        Returns ``(points (n, 3) world, costs (n,))``, empty when no ray hits the object.
        """
        config, twin, camera = self.config, self.twin, self.twin.camera
        radius = int(np.floor(config.search_radius_px))
        grid = np.arange(-radius, radius + 1, dtype=float)
        offsets = np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2)
        offsets = offsets[np.einsum("ij,ij->i", offsets, offsets) <= config.search_radius_px**2 + 1e-9]
        directions = camera.ray(keypoint[None] + offsets)
        center = camera.center
        height, width = twin.object_depth.shape
        # what the image shows at each ray's pixel: the metric depth, 3×3-median filtered (per-pixel noise)
        margin = radius + 2
        column0, row0 = int(round(keypoint[0])) - margin, int(round(keypoint[1])) - margin
        crop = np.full((2 * margin + 1, 2 * margin + 1), 1e3, dtype=np.float32)
        r0, r1 = max(row0, 0), min(row0 + 2 * margin + 1, height)
        c0, c1 = max(column0, 0), min(column0 + 2 * margin + 1, width)
        if r0 < r1 and c0 < c1:
            crop[r0 - row0:r1 - row0, c0 - column0:c1 - column0] = metric_depth[r0:r1, c0:c1]
        crop[~np.isfinite(crop)] = 1e3
        crop = cv2.medianBlur(crop, 3)
        points, triangles, offset_sq, first, seen = [], [], [], [], []
        for direction, offset in zip(directions, offsets):
            hits = twin.object_mesh.ray_all_hits(center, direction, np.inf, twin.object_pose)
            if len(hits) == 0:
                continue
            distances = np.asarray(hits.distances)
            keep = np.concatenate([[True], np.diff(distances) > 1e-7])  # one hit per crossing
            count = int(keep.sum())
            points.append(np.asarray(hits.points)[keep])
            triangles.append(np.asarray(hits.triangles)[keep])
            offset_sq.append(np.full(count, float(offset @ offset)))
            first.append(np.arange(count) == 0)
            column, row = int(round(keypoint[0] + offset[0])), int(round(keypoint[1] + offset[1]))
            inside = 0 <= row < height and 0 <= column < width
            seen.append(np.full(count, float(crop[row - row0, column - column0]) if inside else np.nan))
        if not points:
            return np.zeros((0, 3)), np.zeros(0)
        points, triangles, offset_sq = np.concatenate(points), np.concatenate(triangles), np.concatenate(offset_sq)
        first, seen = np.concatenate(first), np.concatenate(seen)
        normals = twin.face_normals[triangles]
        palm = np.asarray(palm, dtype=float)
        palm = palm / max(np.linalg.norm(palm), 1e-12)
        cost = offset_sq / config.keypoint_sigma_px**2 + config.palm_weight * (1.0 + normals @ palm) / 2.0
        surface_depth = camera.depth(points) - config.visible_depth_offset_m  # where the hand's surface would be
        if visible:
            cost += ((surface_depth - measured_depth) / config.depth_sigma_m) ** 2
        else:  # a hidden hand's pixel shows something in front of it (NaN: off the image, no constraint)
            with np.errstate(invalid="ignore"):
                behind = np.nan_to_num(np.maximum(0.0, seen - config.occluder_tolerance_m - surface_depth))
            cost += (behind / config.depth_sigma_m) ** 2
            # a hidden hand is not pressed on object surface that the image shows bare (nothing in front of it)
            with np.errstate(invalid="ignore"):
                bare = first & (seen >= camera.depth(points) - config.occluder_tolerance_m)
            cost += config.bare_surface_weight * bare
        return points, cost

    def _search_pair(self, lifts: list[_HandLift], palms: list[np.ndarray], span: np.ndarray,
                     metric_depth: np.ndarray) -> list[tuple[np.ndarray, str]]:
        """Both hands' contacts from their :meth:`surface_candidates`, chosen jointly: the pair minimising the
        sum of their costs plus ``(|p_right − p_left − span| / span_sigma_m)²``, ``span`` the right palm's offset
        from the left in the recovered trajectory at the key frame (world). The body-relative pose of a
        monocular recovery is reliable even when its root path is not (scale, drift), so this settles a hidden
        hand whose ray crosses two parts alike (a chair's leg and its seat) from the other hand."""
        config = self.config
        candidates = [self.surface_candidates(lift.keypoint, palm, lift.visibility.visible,
                                              lift.hand_depth if lift.visibility.visible else lift.seen_depth,
                                              metric_depth)
                      for lift, palm in zip(lifts, palms)]
        result: list[tuple[np.ndarray, str] | None] = [None, None]
        for index, (points, _) in enumerate(candidates):
            if len(points) == 0:  # no ray hits the object: the object point closest to the keypoint's ray
                result[index] = (self._closest_to_ray(lifts[index].keypoint), "nearest_to_ray")
        if result[0] is None and result[1] is None:
            (left, left_cost), (right, right_cost) = candidates
            total = left_cost[:, None] + right_cost[None, :]
            if config.span_sigma_m is not None:
                gap = right[None, :, :] - left[:, None, :] - np.asarray(span, dtype=float)
                total = total + np.einsum("ijk,ijk->ij", gap, gap) / config.span_sigma_m**2
            i, j = np.unravel_index(int(np.argmin(total)), total.shape)
            return [(left[i], "surface_search"), (right[j], "surface_search")]
        for index in range(2):
            if result[index] is None:
                points, cost = candidates[index]
                other = result[1 - index][0]
                if config.span_sigma_m is not None:
                    expected = other + (span if index == 1 else -span)
                    cost = cost + np.sum((points - expected) ** 2, axis=1) / config.span_sigma_m**2
                result[index] = (points[int(np.argmin(cost))], "surface_search")
        return result  # type: ignore[return-value]


    def _refine(self, keypoint: np.ndarray, coarse: np.ndarray, visible: bool) -> tuple[np.ndarray, str]:
        """The paper's refinement (nearest surface point if visible, last ray hit if occluded) with the
        documented safeguards of :class:`ExtractionConfig` (silhouette snap, ray-closest point)."""
        config, twin, camera = self.config, self.twin, self.twin.camera
        mesh, pose = twin.object_mesh, twin.object_pose
        if visible:
            gap = float(np.asarray(mesh.closest(coarse, pose).distances))
            if gap <= config.max_contact_gap_m:
                refinement = refine_contact(coarse, camera.center, mesh, pose, True)
                return np.asarray(refinement.point, float), refinement.rule.value
            return self._closest_to_ray(keypoint, float(np.linalg.norm(coarse - camera.center))), "nearest_to_ray"
        if config.occluded_hit is OccludedHit.FIRST_EXIT:
            exit_point = self._first_exit(camera.ray(keypoint[None])[0])
            if exit_point is not None:
                return exit_point, "first_exit"
        refinement = refine_contact(coarse, camera.center, mesh, pose, False)
        if refinement.rule is RefinementRule.NEAREST_FALLBACK_RAY_MISSED:
            snapped = self._snap_to_silhouette(keypoint)
            if snapped is not None:
                direction = camera.ray(snapped[None])[0]
                hit = mesh.cast(camera.center, direction, np.inf, pose, RaySelection.LAST)
                if bool(np.asarray(hit.hit)):
                    return np.asarray(hit.points, float).reshape(3), "last_ray_hit_snapped"
            return self._closest_to_ray(keypoint), "nearest_to_ray"
        return np.asarray(refinement.point, float), refinement.rule.value

    def _first_exit(self, direction: np.ndarray) -> np.ndarray | None:
        """Where the camera ray along ``direction`` leaves the first solid part it enters (None: a miss)."""
        twin = self.twin
        hits = twin.object_mesh.ray_all_hits(twin.camera.center, direction, np.inf, twin.object_pose)
        distances = np.asarray(hits.distances)
        if len(distances) == 0:
            return None
        keep = np.concatenate([[True], np.diff(distances) > 1e-7])  # one hit per crossing (edges list two faces)
        points = np.asarray(hits.points)[keep]
        return points[1] if len(points) >= 2 else points[0]

    def _snap_to_silhouette(self, keypoint: np.ndarray) -> np.ndarray | None:
        mask = self.twin.object_mask
        radius = int(np.ceil(self.config.snap_radius_px))
        column, row = int(round(keypoint[0])), int(round(keypoint[1]))
        r0, r1 = max(row - radius, 0), min(row + radius + 1, mask.shape[0])
        c0, c1 = max(column - radius, 0), min(column + radius + 1, mask.shape[1])
        rows, columns = np.nonzero(mask[r0:r1, c0:c1])
        if len(rows) == 0:
            return None
        pixels = np.column_stack([columns + c0, rows + r0]).astype(float)
        distances = np.linalg.norm(pixels - keypoint, axis=1)
        best = int(np.argmin(distances))
        return pixels[best] if distances[best] <= self.config.snap_radius_px else None

    def _closest_to_ray(self, keypoint: np.ndarray, around_m: float | None = None, samples: int = 256) -> np.ndarray:
        """The object surface point closest to the camera ray through ``keypoint``: the ray is sampled over the
        object's distance range, or within ±``ray_search_m`` of ``around_m`` (the measured distance, m) with a
        cost ``distance to the object + ray_depth_weight × |t − around_m|`` that prefers the measured depth."""
        config, twin, camera = self.config, self.twin, self.twin.camera
        direction = camera.ray(keypoint[None])[0]
        if around_m is None:
            vertices = np.asarray(twin.object_mesh.vertices) @ twin.object_pose[:3, :3].T + twin.object_pose[:3, 3]
            distances = np.linalg.norm(vertices - camera.center, axis=1)
            steps = np.linspace(max(1e-3, distances.min() - 0.2), distances.max() + 0.2, samples)
            penalty = np.zeros(samples)
        else:
            steps = np.linspace(max(1e-3, around_m - config.ray_search_m), around_m + config.ray_search_m, samples)
            penalty = config.ray_depth_weight * np.abs(steps - around_m)
        points = camera.center + steps[:, None] * direction
        closest = twin.object_mesh.closest(points, twin.object_pose)
        return np.asarray(closest.points)[int(np.argmin(np.asarray(closest.distances) + penalty))]


class _NeuralClock:
    """Accumulates time spent inside backends into ``timings["neural"]``."""

    def __init__(self, timings: dict[str, float]) -> None:
        self.timings = timings

    def __enter__(self):
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.timings["neural"] += time.perf_counter() - self.start
        return False


# ------------------------------------------------------------------------------------- diagnostics

_LEFT_COLOUR = (40, 120, 255)
_RIGHT_COLOUR = (255, 70, 40)


def contacts_image(extraction: Extraction, camera: Camera) -> np.ndarray:
    """The key frame with the hand masks tinted (left blue, right red), the hand keypoints (crosses), the
    coarse contacts (rings) and the refined contacts (filled dots), projected through ``camera``; a legend."""
    image = extraction.key_image.copy()
    overlay = image.copy()
    constraints = extraction.constraints
    for hand, colour in zip(extraction.detections, (_LEFT_COLOUR, _RIGHT_COLOUR)):
        overlay[hand.mask] = colour
    image = cv2.addWeighted(overlay, 0.45, image, 0.55, 0)
    size = max(6, image.shape[1] // 80)
    for index, (hand, colour) in enumerate(zip(constraints.hands, (_LEFT_COLOUR, _RIGHT_COLOUR))):
        key = tuple(int(round(c)) for c in extraction.keypoints[index])
        cv2.drawMarker(image, key, colour, cv2.MARKER_CROSS, size * 2, 2, cv2.LINE_AA)
        coarse, refined = camera.project(np.stack([hand.coarse, extraction.refined[index]]))
        if np.all(np.isfinite(coarse)):
            cv2.circle(image, tuple(int(round(c)) for c in coarse), size, colour, 2, cv2.LINE_AA)
        if np.all(np.isfinite(refined)):
            cv2.circle(image, tuple(int(round(c)) for c in refined), max(3, size // 2), colour, -1, cv2.LINE_AA)
            cv2.circle(image, tuple(int(round(c)) for c in refined), max(3, size // 2), (255, 255, 255), 1,
                       cv2.LINE_AA)
    lines = [f"key frame {constraints.video_frame} (t = {constraints.key_time_s:.2f} s)",
             "x keypoint  o coarse  * refined",
             *(f"{name}: {'visible' if hand.visible else 'occluded'} ({hand.visibility_confidence:.2f}), {hand.rule}"
               for name, hand in zip(HANDS, constraints.hands))]
    scale = max(0.4, image.shape[1] / 1400)
    for row, text in enumerate(lines):
        position = (8, int(22 * scale / 0.45) * (row + 1))
        cv2.putText(image, text, position, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(image, text, position, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return image


def write_outputs(extraction: Extraction, camera: Camera, out_dir: str | Path) -> dict[str, Path]:
    """Writes ``constraints.json``, ``keyframe_composite.png`` (chosen tile marked) and ``contacts.png`` into
    ``out_dir`` (atomically); returns their paths."""
    from .scene import write_png

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return {
        "constraints": extraction.constraints.save(out_dir / CONSTRAINTS_FILE),
        "keyframe_composite": write_png(out_dir / "keyframe_composite.png",
                                        extraction.composite.marked(extraction.choice.tile_index)),
        "contacts": write_png(out_dir / "contacts.png", contacts_image(extraction, camera)),
    }


__all__ = [
    "CONSTRAINTS_FILE",
    "HandConstraint",
    "Constraints",
    "DigitalTwin",
    "render_object_depth",
    "EmptyMaskPolicy",
    "ExtractionConfig",
    "OccludedHit",
    "RefinementMode",
    "G1_PALM_AXES",
    "lift_keypoint",
    "fit_keypoint_track",
    "Extraction",
    "ConstraintExtractor",
    "contacts_image",
    "write_outputs",
    "RefinementRule",
]
