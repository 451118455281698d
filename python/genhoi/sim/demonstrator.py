"""The ``sim`` video source (:class:`SimDemonstratorSource`): the simulated demonstrator of
:mod:`genhoi.sim.demonstration` rendered from the scene camera, with its ground truth written beside the video
(what it emulates: see :mod:`genhoi.sim.demonstration`)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ..robot import Robot
from ..sources.video_source import VideoSource, register_video_source
from ..video import Video, write_video
from .demonstration import VIDEO_FILE, Demonstration, demonstrate
from .ground_truth import GroundTruth


def hand_pixel_counts(segmentation: np.ndarray) -> tuple[int, int]:
    """Pixels labelled left hand and right hand in a :class:`~genhoi.scene.SegmentLabel` image."""
    from ..scene import SegmentLabel

    return int(np.sum(segmentation == SegmentLabel.LEFT_HAND)), int(np.sum(segmentation == SegmentLabel.RIGHT_HAND))


def visibility_threshold(width: int, height: int) -> int:
    """Fewest hand pixels that count as visible: 30 at 640×480, scaled with the image area."""
    return max(4, int(round(30 * width * height / (640 * 480))))


class SimDemonstratorSource(VideoSource):
    """The offline ``sim`` video source (module docstring: what it emulates).

    ``generate`` ignores the pixels of ``first_frame`` except for its size (the video has the
    same width and height, like an image-to-video model) and records ``prompt`` in the ground
    truth; the motion comes from :func:`demonstrate` on the scene this source was built with.

    Args:
        scene: the digital twin (:class:`genhoi.scene.Scene`).
        seed: seed of :func:`demonstrate`.
        out_dir: if given, each ``generate`` writes ``out_dir/video.mp4`` and
            ``out_dir/ground_truth.json`` (+ ``ground_truth_motion.npz``).
        fps: frame rate (30).
        robot: kinematics (default: from ``scene.robot``).
    """

    name = "sim"

    def __init__(
        self,
        scene,
        seed: int = 0,
        out_dir: str | Path | None = None,
        fps: float = 30.0,
        robot: Robot | None = None,
        carry_to=None,
    ):
        from ..scene import VisualDetail, build_model

        self.scene = scene
        self.seed = int(seed)
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.fps = float(fps)
        self.robot = robot or Robot(scene.robot)
        #: a :class:`~genhoi.sim.carry.CarryTarget`: demonstrate the ``carry`` task (pick up, carry there, put down)
        self.carry_to = carry_to
        self.model = build_model(scene)
        #: the same scene with decimated robot meshes, for the colour frames (about 2× faster)
        self.colour_model = build_model(scene, VisualDetail.REDUCED)
        #: the last generated demonstration and its ground truth
        self.last_demonstration: Demonstration | None = None
        self.last_ground_truth: GroundTruth | None = None

    def generate(self, first_frame: np.ndarray, prompt: str, duration_s: float = 5.0) -> Video:
        """Synthesizes and renders the demonstration (30 fps, ``first_frame``'s size)."""
        frame = self.check_inputs(first_frame, prompt, duration_s)
        height, width = frame.shape[:2]
        if self.carry_to is not None:
            from .carry import demonstrate_carry

            carry = demonstrate_carry(self.scene, self.carry_to, duration_s, self.fps, self.seed, self.robot,
                                      model=self.model)  # fmt: skip
            demonstration = carry.demonstration
        else:
            demonstration = demonstrate(self.scene, duration_s, self.fps, self.seed, self.robot, model=self.model)
        video, pixels = render_demonstration(self.model, self.scene, demonstration, width, height, self.colour_model)
        threshold = visibility_threshold(width, height)
        truth = GroundTruth(
            trajectory=demonstration.trajectory,
            object_poses=demonstration.object_poses,
            fps=self.fps,
            seed=self.seed,
            contact_frame=demonstration.contact_frame,
            contact_time=demonstration.contact_time,
            contact_points_world=demonstration.contact_points,
            contact_points_object=demonstration.contact_points_object,
            contact_normals_object=demonstration.contact_normals_object,
            hand_visible=(pixels[0] >= threshold, pixels[1] >= threshold),
            hand_pixels=pixels,
            object_name=self.scene.object.name,
            prompt=prompt,
            lift_height=demonstration.lift_height,
            video_file=VIDEO_FILE if self.out_dir is not None else "",
        )
        if self.out_dir is not None:
            write_video(self.out_dir / VIDEO_FILE, video)
            truth.save(self.out_dir)
        self.last_demonstration, self.last_ground_truth = demonstration, truth
        return video


def render_demonstration(
    model: mujoco.MjModel,
    scene,
    demonstration: Demonstration,
    width: int,
    height: int,
    colour_model: mujoco.MjModel | None = None,
) -> tuple[Video, tuple[int, int]]:
    """Renders every frame from the scene camera (``RenderQuality.FAST`` colour, from
    ``colour_model`` if given, e.g. ``build_model(scene, VisualDetail.REDUCED)``); returns the
    video and the hands' pixel counts in the contact frame's segmentation (from ``model``)."""
    from ..scene import RenderQuality, SceneRenderer

    frames = np.empty((len(demonstration.trajectory), height, width, 3), dtype=np.uint8)
    with SceneRenderer(
        model, width, height, scene.camera.name, scene.robot, RenderQuality.FAST, colour_model
    ) as renderer:
        for index, (qpos, pose) in enumerate(zip(demonstration.trajectory.qpos, demonstration.object_poses)):
            renderer.set_state(qpos, pose)
            frames[index] = renderer.render_rgb()
        contact = demonstration.contact_frame
        renderer.set_state(demonstration.trajectory.qpos[contact], demonstration.object_poses[contact])
        pixels = hand_pixel_counts(renderer.render_segmentation())
    return Video(frames, demonstration.fps), pixels


register_video_source("sim", SimDemonstratorSource)


__all__ = ["SimDemonstratorSource", "render_demonstration", "hand_pixel_counts", "visibility_threshold"]
