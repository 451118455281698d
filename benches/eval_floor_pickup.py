"""floor-pickup (issue 14 item 1): the demonstrator's TRUE trajectory of the box on the ground at 1 m, executed
with the default ``whole_body`` controller, per seed (lifted ≥ 1 s, falls, drops); ``--yaw DEG`` turns the box
about z.

Usage: ``MUJOCO_GL=egl python benches/eval_floor_pickup.py [--yaw DEG] [--distance M] [SEEDS…]`` (default seeds
0–9, the box at 1 m; the bench's task table puts it at 1.8 m).

Measured: 10/10 lifted ≥ 1 s (box turned 30°: 10/10), 0 falls, 0 drops — with the balanced grasp posture and the
lift to the waist (was 6/10: the box, grasped ~6 cm behind its centroid, pivoted ~30° in the palms and its lowest
point rose < 3 cm). With the re-solve pinned over the feet (``whole_body``'s ``resolve_pin = FEET``, floor6): at 1 m
and at ``--distance 1.8``, straight and ``--yaw 30``: 10/10 each, 0 falls, 0 drops, lifts 2.61–3.06 s.
"""

from __future__ import annotations

import sys
import time

import numpy as np

import genhoi
from genhoi.config import Method, RunConfig, SceneConfig, TaskName
from genhoi.metrics import evaluate
from genhoi.pipeline import build_scene, task_for_targets, track
from genhoi.scene import build_model
from genhoi.sim.demonstration import Pickup, demonstrate


def main(seeds: list[int], yaw_deg: float = 0.0, distance: float = 1.0) -> None:
    robot = genhoi.Robot.g1()
    lifted = 0
    for seed in seeds:
        config = RunConfig(
            scene=SceneConfig(distance=distance, task=TaskName.FLOOR_PICKUP, object_yaw_deg=yaw_deg), seed=seed
        )
        scene = build_scene(config)
        model = build_model(scene)
        demo = demonstrate(scene, 5.0, 30.0, seed, robot, model=model, pickup=Pickup.FROM_FLOOR)
        targets = np.array(robot.hand_poses(demo.trajectory.qpos[demo.contact_frame]))
        targets[:, :3, 3] = demo.contact_points  # the true contacts, palm orientations of the demonstration
        task = task_for_targets(scene, demo.contact_frame, targets, Method.FULL, robot)
        start = time.perf_counter()
        rollout, _ = track(scene, demo.trajectory, config, model, task)
        evaluation = evaluate(rollout, demo.contact_points, rollout.time_at_reference(demo.contact_time))
        lifted += bool(evaluation.success)
        print(f"seed {seed}: lift {evaluation.lift_duration_s:.2f} s, fell {evaluation.fell}, drops "
              f"{evaluation.object_drops}, pelvis at contact {demo.trajectory.qpos[demo.contact_frame, 2]:.3f} m, "
              f"{time.perf_counter() - start:.1f} s wall")  # fmt: skip
    print(f"box at {distance:g} m turned {yaw_deg:g}°: lifted ≥ 1 s: {lifted}/{len(seeds)}")


if __name__ == "__main__":
    arguments = sys.argv[1:]
    options = {"--yaw": 0.0, "--distance": 1.0}
    while arguments[:1] and arguments[0] in options:
        options[arguments[0]], arguments = float(arguments[1]), arguments[2:]
    main([int(a) for a in arguments] or list(range(10)), options["--yaw"], options["--distance"])
