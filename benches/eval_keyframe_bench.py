"""The offline key frame on the bench's own videos against the demonstrator's truth (no rollouts).

Usage: ``python benches/eval_keyframe_bench.py [--no-table2] [--table4] [--azimuths 0,150] [--tasks carry]
[--task-seeds 10] [--task-object-yaw 30] [--seed 0]`` — the jobs of ``genhoi bench`` with the same options (the
same videos and seeds). Per job it prints the chosen key frame, the true contact frame (both palms on the object),
the lift's first frame (the object's first motion), the detected motion onset and how far the object has moved at
the key frame (cm); then how many key frames fall after the object moved more than 1 cm, and how many before the
contact. Renders each video lazily (only the frames the selector reads): ≈ 10–20 s per job.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(",") if v)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-table2", action="store_true")
    parser.add_argument("--table4", action="store_true")
    parser.add_argument("--azimuths", type=_floats, default=())
    parser.add_argument("--objects", default="box,chair,table,cylinder")
    parser.add_argument("--tasks", default="")
    parser.add_argument("--task-seeds", type=int, default=10)
    parser.add_argument("--task-object-yaw", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    from genhoi.bench import BenchConfig, job_video, plan
    from genhoi.pipeline import extractor_for
    from genhoi.robot import Robot

    config = BenchConfig(
        objects=tuple(args.objects.split(",")),
        table2=not args.no_table2,
        table4=args.table4,
        azimuths=args.azimuths,
        seed=args.seed,
        tasks=tuple(t for t in args.tasks.split(",") if t),
        task_seeds=args.task_seeds,
        task_object_yaw_deg=args.task_object_yaw,
    )
    robot = Robot.g1()
    late = early = total = 0
    for job in plan(config):
        start = time.perf_counter()
        made = job_video(job, robot)
        base, scene, demonstration, truth, video = made.base, made.scene, made.demonstration, made.truth, made.video
        extractor, _ = extractor_for(scene, base, robot, None, video, truth=truth)
        selector = extractor.keyframe_selector
        choice = selector.select(video)
        truth.close()
        positions = demonstration.object_poses[:, :3, 3]
        moved = np.linalg.norm(positions - positions[0], axis=1)  # (T,) m from the initial pose
        lift = int(np.argmax(moved > 1e-6)) if (moved > 1e-6).any() else -1
        moved_cm = 100 * float(moved[choice.video_frame])
        contact = int(demonstration.contact_frame)
        is_late, is_early = moved_cm > 1.0, choice.video_frame < contact
        late, early, total = late + is_late, early + is_early, total + 1
        print(
            f"{job.key:58s} key {choice.video_frame:3d} ({choice.time_s:.2f} s) contact {contact:3d} "
            f"({contact / video.fps:.2f} s) lift {lift:3d} onset {getattr(selector, 'motion_onset', None)} "
            f"moved at key {moved_cm:5.2f} cm{'  LATE' if is_late else ''}{'  EARLY' if is_early else ''} "
            f"({time.perf_counter() - start:.0f} s)",
            flush=True,
        )
    print(f"{total} videos: {late} key frames after the object moved > 1 cm, {early} before the contact")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
