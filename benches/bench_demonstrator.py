"""The ``sim`` video source: time to make a 5 s, 30 fps, 640×480 demonstrator video (the issue's
budget: ≤ 20 s on this machine's CPU renderer), split into the kinematic synthesis
(:func:`demonstrate`), the rendering and the MP4 encoding, against the reference: plain MuJoCo
(``mujoco.Renderer`` on the same colour model — decimated robot meshes, shadows and multisampling
off, as genhoi's FAST quality — the same camera and the same 150 states, nothing else) in the
same run. Prints medians over ``--repeats`` and the ratio genhoi / reference.

Run: ``MUJOCO_GL=egl python benches/bench_demonstrator.py [--object box] [--repeats 3]``
(build the extension with ``maturin develop --release`` first).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from genhoi.scene import (  # noqa: E402
    Scene,
    VisualDetail,
    build_model,
    render_scene,
    set_object_pose,
    set_robot_qpos,
)
from genhoi.sim.demonstration import demonstrate  # noqa: E402
from genhoi.sim.demonstrator import SimDemonstratorSource, render_demonstration  # noqa: E402
from genhoi.video import write_video  # noqa: E402


def reference_render(model: mujoco.MjModel, camera: str, demonstration, width: int, height: int) -> float:
    """Seconds for bare ``mujoco.Renderer`` to render the demonstration's states."""
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, height, width)
    try:
        start = time.perf_counter()
        for qpos, pose in zip(demonstration.trajectory.qpos, demonstration.object_poses):
            set_robot_qpos(model, data, qpos)
            set_object_pose(model, data, pose)
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)  # camera and light poses
            renderer.update_scene(data, camera=camera)
            renderer.render()
        return time.perf_counter() - start
    finally:
        renderer.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--object", default="box")
    parser.add_argument("--distance", type=float, default=None)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=5.0)
    args = parser.parse_args()
    scene = Scene.default(args.object, distance=args.distance)
    width, height = scene.camera.width, scene.camera.height
    first, _ = render_scene(scene)
    rows: dict[str, list[float]] = {k: [] for k in ("synthesis", "render", "encode", "total", "reference_render")}
    with tempfile.TemporaryDirectory() as folder:
        for repeat in range(args.repeats):
            start = time.perf_counter()
            source = SimDemonstratorSource(scene, seed=repeat, out_dir=Path(folder))
            video = source.generate(first.rgb, scene.object.prompt, args.duration)
            rows["total"].append(time.perf_counter() - start)
            model = source.model
            start = time.perf_counter()
            demonstration = demonstrate(scene, args.duration, 30.0, repeat, model=model)
            rows["synthesis"].append(time.perf_counter() - start)
            start = time.perf_counter()
            render_demonstration(model, scene, demonstration, width, height, source.colour_model)
            rows["render"].append(time.perf_counter() - start)
            start = time.perf_counter()
            write_video(Path(folder) / "again.mp4", video)
            rows["encode"].append(time.perf_counter() - start)
            reference_model = build_model(scene, VisualDetail.REDUCED)
            reference_model.vis.quality.offsamples = 0
            reference_model.light_castshadow[:] = 0
            reference = reference_render(reference_model, scene.camera.name, demonstration, width, height)
            rows["reference_render"].append(reference)
    frames = video.num_frames
    median = {key: statistics.median(values) for key, values in rows.items()}
    print(f"sim demonstrator, {args.object}, {frames} frames {width}x{height}, {args.repeats} repeats (medians)")
    print(f"  synthesis (demonstrate)      {median['synthesis']:7.2f} s")
    per_frame = 1000 * median["render"] / frames
    print(f"  rendering (genhoi)           {median['render']:7.2f} s  ({per_frame:.0f} ms/frame)")
    print(
        f"  rendering (bare MuJoCo ref.) {median['reference_render']:7.2f} s  "
        f"({1000 * median['reference_render'] / frames:.0f} ms/frame)"
    )
    print(f"  ratio genhoi / reference     {median['render'] / median['reference_render']:7.2f}")
    print(f"  MP4 encoding                 {median['encode']:7.2f} s")
    print(
        f"  generate() end to end        {median['total']:7.2f} s  (budget 20 s: "
        f"{'OK' if median['total'] <= 20.0 else 'OVER'})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
