"""Constraint extraction speed on one 5 s demonstrator video (offline backends), after the frames are decoded.

Usage: ``python benches/bench_extract.py [--demo DIR] [--repeats 7]``. ``DIR`` holds ``genhoi demo`` output
(``video.mp4``, ``ground_truth.json``) and a ``scene/`` folder from ``genhoi scene`` with the same object and
azimuth; both are generated (box, azimuth 30°) when missing.

Reported (medians over ``repeats`` runs, the emulators' truth renders cached after the first run):

- the whole extraction excluding the backends' time (``total_excluding_neural``: key-frame logic, depth-scale
  fit, keypoint track fit, lift, visibility, refinement) — the issue's target is ≤ 0.2 s;
- its steps;
- the digital twin's object depth (the object alone through the camera): genhoi's parry ray cast against the
  references in the same run — MuJoCo's object-only render and trimesh's ray casting of the same pixels.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def ensure_demo(folder: Path) -> Path:
    if not (folder / "video.mp4").exists():
        subprocess.run(
            [sys.executable, "-m", "genhoi.cli", "demo", "--object", "box", "--azimuth", "30", "--out", str(folder)],
            check=True,
        )
    if not (folder / "scene" / "scene.xml").exists():
        subprocess.run(
            [
                sys.executable,
                "-m",
                "genhoi.cli",
                "scene",
                "--object",
                "box",
                "--azimuth",
                "30",
                "--out",
                str(folder / "scene"),
            ],
            check=True,
        )
    return folder


def median_time(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--demo", default=None)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    import mujoco
    import trimesh

    from genhoi.sim.depth import SimDepthEstimator
    from genhoi.extraction import ConstraintExtractor, DigitalTwin, render_object_depth
    from genhoi.sim.hands import SimHandDetector
    from genhoi.perception.keyframe_offline import OfflineKeyframeSelector
    from genhoi.robot import Robot
    from genhoi.scene import SceneRenderer
    from genhoi.sim.truth import RenderedTruth
    from genhoi.sim.ground_truth import GroundTruth
    from genhoi.trajectory import Trajectory
    from genhoi.video import read_video

    folder = ensure_demo(Path(args.demo) if args.demo else Path(tempfile.mkdtemp(prefix="genhoi_bench_extract_")))
    video = read_video(folder / "video.mp4")
    ground_truth = GroundTruth.load(folder)
    twin = DigitalTwin.from_scene_dir(folder / "scene")
    model = mujoco.MjModel.from_xml_path(str(folder / "scene" / "scene.xml"))
    truth = RenderedTruth.from_model(
        model,
        twin.camera.name,
        twin.camera.width,
        twin.camera.height,
        ground_truth.trajectory.qpos,
        ground_truth.object_poses,
    )
    trajectory = Trajectory(ground_truth.trajectory.qpos, 30.0)
    hands = SimHandDetector(truth, twin.camera)
    extractor = ConstraintExtractor(
        twin, Robot.g1(), OfflineKeyframeSelector.from_twin(twin, hands), SimDepthEstimator(truth, seed=1), hands
    )
    print(f"video: {len(video.frames)} frames at {video.fps:g} fps, {video.width}×{video.height}")
    first = extractor.extract(video, trajectory)
    print(
        f"first run (renders the emulators' truth): {first.timings_s['total']:.2f} s, of which backends "
        f"{first.timings_s['neural']:.2f} s"
    )
    runs = []
    for _ in range(args.repeats):
        twin._object_depth = None  # re-render the twin's object depth every run (it is part of extraction)
        runs.append(extractor.extract(video, trajectory).timings_s)
    keys = ["total_excluding_neural", "twin_render", "keyframe", "depth_fit", "hands", "lift_refine", "neural", "total"]
    for key in keys:
        print(f"  {key:24s} median {statistics.median(r[key] for r in runs) * 1e3:8.2f} ms")
    excluding = statistics.median(r["total_excluding_neural"] for r in runs)
    print(
        f"extraction excluding backends: {excluding * 1e3:.1f} ms (target ≤ 200 ms: "
        f"{'met' if excluding <= 0.2 else 'NOT met'})"
    )

    # the twin's object depth against the references
    camera, mesh, pose = twin.camera, twin.object_mesh, twin.object_pose
    genhoi_time = median_time(lambda: render_object_depth(camera, mesh, pose), args.repeats)
    renderer = SceneRenderer(model, camera.width, camera.height, camera.name)
    mujoco_time = median_time(lambda: renderer.render_object_only(), args.repeats)
    renderer.close()
    depth = render_object_depth(camera, mesh, pose)
    rows, columns = np.nonzero(np.isfinite(depth) | np.isfinite(np.roll(depth, 3, axis=0)))
    pixels = np.column_stack([columns, rows]).astype(float)
    tm = trimesh.Trimesh(np.asarray(mesh.vertices) @ pose[:3, :3].T + pose[:3, 3], np.asarray(mesh.faces))
    directions = camera.ray(pixels)
    origins = np.repeat(camera.center[None], len(pixels), axis=0)
    trimesh_time = median_time(lambda: tm.ray.intersects_first(origins, directions), max(1, args.repeats // 2))
    print(f"object depth of the twin ({len(pixels)} pixels around the silhouette for trimesh):")
    print(f"  genhoi parry ray cast  median {genhoi_time * 1e3:8.2f} ms")
    print(f"  MuJoCo object render   median {mujoco_time * 1e3:8.2f} ms  (ratio {mujoco_time / genhoi_time:.2f})")
    print(f"  trimesh ray casting    median {trimesh_time * 1e3:8.2f} ms  (ratio {trimesh_time / genhoi_time:.2f})")
    truth.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
