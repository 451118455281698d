"""Rendering a rollout to a video file."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ..errors import InvalidInputError
from ..robot import RobotSpec, g1_spec
from ..trajectory import atomic_write
from .bindings import SceneBindings
from .rollout import Rollout


def render_rollout(
    model: mujoco.MjModel,
    rollout: Rollout,
    camera_name: str | None,
    path: str | Path,
    *,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
    spec: RobotSpec | None = None,
) -> Path:
    """Writes ``rollout`` as an MP4 (``mp4v``) seen from the model's camera ``camera_name``
    (``None``: MuJoCo's free camera looking at the robot), at ``fps`` frames per second,
    ``width × height`` pixels. Needs an OpenGL backend (headless: ``MUJOCO_GL=egl``).
    The file is written atomically."""
    import copy

    import cv2

    if fps <= 0 or width <= 0 or height <= 0:
        raise InvalidInputError(f"fps, width, height: must be positive, got {fps}, {width}, {height}")
    bindings = SceneBindings.of(model, spec or g1_spec())
    camera: int | str | mujoco.MjvCamera
    if camera_name is None:
        camera = mujoco.MjvCamera()
        camera.lookat[:] = rollout.qpos[0, :3]
        camera.distance, camera.azimuth, camera.elevation = 3.0, 150.0, -20.0
    else:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name) < 0:
            raise InvalidInputError(f"camera_name: the model has no camera '{camera_name}'")
        camera = camera_name
    # Shadows and multisampling cost ~10x on a CPU renderer and add nothing to a rollout review.
    model = copy.copy(model)
    model.light_castshadow[:] = 0
    model.vis.quality.offsamples = 0
    data = mujoco.MjData(model)
    frame_times = np.arange(0.0, rollout.duration + 1e-9, 1.0 / fps)
    indices = np.searchsorted(rollout.times, frame_times).clip(0, len(rollout.times) - 1)

    def write(tmp: Path) -> None:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter.fourcc(*"mp4v"), fps, (width, height))
        if not writer.isOpened():
            raise InvalidInputError(f"path: OpenCV cannot write an MP4 to {path}")
        with mujoco.Renderer(model, height, width) as renderer:
            for index in indices:
                data.qpos[bindings.robot_qpos] = rollout.qpos[index]
                if bindings.has_object:
                    data.qpos[bindings.object_qpos] = rollout.object_pose[index]
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera)
                writer.write(cv2.cvtColor(renderer.render(), cv2.COLOR_RGB2BGR))
        writer.release()

    return atomic_write(path, write)


__all__ = ["render_rollout"]
