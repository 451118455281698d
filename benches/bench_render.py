"""Benchmark: rendering a 5 s, 30 fps, 640×480 video of the box scene (target ≤ 20 s on the
project's CPU software renderer, MUJOCO_GL=egl), plus MP4 encoding.

genhoi's ``SceneRenderer.for_scene`` (RenderQuality.FAST: no shadows, no multisampling, robot
meshes of VisualDetail.REDUCED) is timed against the reference, a bare ``mujoco.Renderer`` in the
same run, frames interleaved: (a) on the full-detail model with the same flat settings, (b) on
the full-detail model with its own visual settings (shadows + 4× MSAA, what a plain MuJoCo render
of the scene costs; genhoi's RenderQuality.FINE).

    MUJOCO_GL=egl python benches/bench_render.py [--seconds 5] [--fps 30] [--reference-frames 20]
"""

from __future__ import annotations

import argparse
import copy
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from genhoi.scene import RenderQuality, Scene, SceneRenderer, set_robot_qpos  # noqa: E402
from genhoi.video import Video, write_video  # noqa: E402


def robot_motion(scene: Scene, frames: int, fps: float) -> np.ndarray:
    """A walking-like motion: the root moves 1 m towards the object, arms and legs swing."""
    qpos = np.repeat(scene.robot_qpos[None], frames, axis=0)
    time_s = np.arange(frames) / fps
    qpos[:, 0] = np.linspace(0.0, 1.0, frames)
    swing = 0.4 * np.sin(2 * np.pi * 1.0 * time_s)
    qpos[:, 7 + 0], qpos[:, 7 + 6] = swing, -swing  # hip pitch
    qpos[:, 7 + 3], qpos[:, 7 + 9] = 0.3 + 0.3 * swing, 0.3 - 0.3 * swing  # knees
    qpos[:, 7 + 15], qpos[:, 7 + 22] = -swing, swing  # shoulder pitch
    return qpos


def timed(call) -> float:
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--reference-frames", type=int, default=15, help="frames timed for each reference")
    args = parser.parse_args()

    scene = Scene.default("box")
    frames = int(round(args.seconds * args.fps))
    motion = robot_motion(scene, frames, args.fps)

    start = time.perf_counter()
    renderer = SceneRenderer.for_scene(scene, RenderQuality.FAST)
    setup = time.perf_counter() - start
    model, data = renderer.model, renderer.data
    renderer.render_rgb(data)  # context creation + first upload outside the timing

    flat = copy.copy(model)
    flat.vis.quality.offsamples = 0
    flat.light_castshadow[:] = 0
    references = {
        "bare mujoco.Renderer, full meshes, same flat settings": mujoco.Renderer(flat, 480, 640),
        "bare mujoco.Renderer, full meshes, shadows + 4x MSAA (FINE)": mujoco.Renderer(model, 480, 640),
    }
    for bare in references.values():
        bare.update_scene(data, camera=scene.camera.name)
        bare.render()
    reference_at = set(np.linspace(0, frames - 1, args.reference_frames).astype(int).tolist())
    reference_times: dict[str, list[float]] = {label: [] for label in references}

    images, genhoi_times = [], []
    for index, qpos in enumerate(motion):
        set_robot_qpos(model, data, qpos)
        mujoco.mj_forward(model, data)
        genhoi_times.append(timed(lambda: images.append(renderer.render_rgb(data))))
        if index in reference_at:  # interleaved: the same machine load for both
            for label, bare in references.items():

                def render(bare=bare):
                    bare.update_scene(data, camera=scene.camera.name)
                    bare.render()

                reference_times[label].append(timed(render))
    with tempfile.TemporaryDirectory() as folder:
        encode = timed(lambda: write_video(Path(folder) / "bench.mp4", Video(np.stack(images), args.fps)))
    renderer.close()
    for bare in references.values():
        bare.close()

    total = float(np.sum(genhoi_times))
    genhoi_median = float(np.median(genhoi_times))
    load = os.getloadavg()[0]
    print(f"video: {frames} frames, 640x480, {args.fps:g} fps; load average {load:.1f} on {os.cpu_count()} cores")
    print(
        f"genhoi SceneRenderer.for_scene (FAST, REDUCED meshes): setup {setup:.2f} s, "
        f"median {genhoi_median * 1e3:.1f} ms/frame, render total {total:.2f} s "
        f"+ mp4 encode {encode:.2f} s = {total + encode:.2f} s (target <= 20 s)"
    )
    for label, times in reference_times.items():
        median = float(np.median(times))
        print(
            f"reference {label}: median {median * 1e3:.1f} ms/frame ({len(times)} frames); "
            f"ratio genhoi/reference = {genhoi_median / median:.2f}"
        )


if __name__ == "__main__":
    main()
