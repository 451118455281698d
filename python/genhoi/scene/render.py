"""Rendering a scene model: RGB, metric depth and segmentation from its camera (:class:`SceneRenderer`)."""

from __future__ import annotations

import copy
import enum
from dataclasses import dataclass

import mujoco
import numpy as np

from ..camera import Camera
from ..errors import InvalidInputError
from ..robot import RobotSpec, g1_spec
from .spec import (
    GROUP_OBJECT,
    INITIAL_KEYFRAME,
    OBJECT_BODY,
    SUPPORT_BODY,
    Scene,
    SegmentLabel,
    VisualDetail,
    build_model,
    camera_from_model,
    name_to_id,
    scene_of_model,
    set_object_pose,
    set_robot_qpos,
)


class RenderLayers(enum.Enum):
    """What a render shows."""

    ALL = "all"
    OBJECT_ONLY = "object_only"  #: only the object's visual geoms (no robot, floor, stand)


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
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.hand_links[0]): SegmentLabel.LEFT_HAND,
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.hand_links[1]): SegmentLabel.RIGHT_HAND,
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
        name_to_id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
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
        scene = scene_of_model(model)
        self._colour_scene = scene if colour_model is None and colour_detail is VisualDetail.REDUCED else None
        self._renderers: dict[str, mujoco.Renderer] = {}
        self._labels = segmentation_lut(model, self.robot)
        self._options = {RenderLayers.ALL: mujoco.MjvOption(), RenderLayers.OBJECT_ONLY: mujoco.MjvOption()}
        only = self._options[RenderLayers.OBJECT_ONLY]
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
    def _update(self, data, visibility: RenderLayers, kind: str) -> mujoco.Renderer:
        renderer = self._renderer(kind)
        data = data or self.data
        if kind == "colour_flat":  # same state, the colour model's own kinematics
            assert self._colour_data is not None  # a colour model was given
            self._colour_data.qpos[:] = data.qpos
            mujoco.mj_kinematics(self._colour_model, self._colour_data)
            mujoco.mj_camlight(self._colour_model, self._colour_data)
            data = self._colour_data
        renderer.update_scene(data, camera=self.camera_name, scene_option=self._options[visibility])
        return renderer

    def render_rgb(
        self,
        data: mujoco.MjData | None = None,
        visibility: RenderLayers = RenderLayers.ALL,
        quality: RenderQuality | None = None,
    ) -> np.ndarray:
        """``(H, W, 3) uint8`` colour image (``quality`` default: the renderer's)."""
        quality = quality or self.quality
        if quality is RenderQuality.FINE:
            kind = "fine"
        else:
            kind = "colour_flat" if self._ensure_colour_model() else "exact_flat"
        return self._update(data, visibility, kind).render().copy()

    def _raw_depth(self, data, visibility: RenderLayers) -> np.ndarray:
        renderer = self._update(data, visibility, "exact_flat")
        renderer.enable_depth_rendering()
        try:
            return renderer.render().astype(np.float32)
        finally:
            renderer.disable_depth_rendering()

    def _raw_segmentation(self, data, visibility: RenderLayers) -> np.ndarray:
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

    def render_depth(
        self, data: mujoco.MjData | None = None, visibility: RenderLayers = RenderLayers.ALL
    ) -> np.ndarray:
        """``(H, W) float32`` metric depth along the optical axis, ``np.inf`` where nothing is hit."""
        depth = self._raw_depth(data, visibility)
        depth[self._raw_segmentation(data, visibility) < 0] = np.inf
        return depth

    def render_segmentation(
        self, data: mujoco.MjData | None = None, visibility: RenderLayers = RenderLayers.ALL
    ) -> np.ndarray:
        """``(H, W) uint8`` :class:`SegmentLabel` image."""
        return self._labels_of(self._raw_segmentation(data, visibility))

    def render(
        self,
        data: mujoco.MjData | None = None,
        visibility: RenderLayers = RenderLayers.ALL,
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
        return self.render(data, RenderLayers.OBJECT_ONLY)

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def render_scene(
    scene: Scene, visibility: RenderLayers = RenderLayers.ALL, quality: RenderQuality = RenderQuality.FINE
) -> tuple[RenderedFrame, Camera]:
    """Builds the scene and renders its first frame; returns it with the calibrated camera."""
    model = build_model(scene)
    camera = scene.camera
    with SceneRenderer(model, camera.width, camera.height, camera.name, scene.robot, quality) as renderer:
        return renderer.render(visibility=visibility), renderer.camera()
