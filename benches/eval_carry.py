"""carry (issue 14 item 1), first measurement: the demonstrator's TRUE carry trajectory (box picked up from the
floor at 1.8 m, carried to the default target 1.5 m to the left and turned 90°, put down, step back) executed with
the default ``whole_body`` controller, per seed: the carry metrics (:func:`genhoi.carry_metrics.evaluate_carry`).

Controllers: ``whole_body_carry`` (default: :class:`~genhoi.tracking.whole_body.carry.CarryingWholeBodyController`,
the locomotion policy walks while the arms hold) or ``whole_body`` (no carry phase).

Usage: ``MUJOCO_GL=egl python benches/eval_carry.py [--controller whole_body|whole_body_carry] [--yaw DEG]
[SEEDS…]`` (``--yaw``: the box turned about z)
(default seeds 0–9).

Measured (``whole_body_carry``, seeds 0–9): carry success 10/10 on carry2 at 152ced4 — no fall, no drop during
the carry, the box put down upright 0.09–0.11 m from the target; 9/10 after main's merges up to 9200b48 (the
stance's pick-up changed; seed 3: the box upright 0.15 m from the target, but counted as dropped, its lifted span
ending earlier than 0.5 s before the planned touch-down), the others 0.09–0.14 m; before the carry arm controller
0/5. Box turned 30° (``--yaw 30``): 5/10 at 46607b7 (seeds 1, 5, 8 tipped on their side at the put-down: the stance
QP's palm tasks drove the waist yaw/roll to their limits; seed 3 0.26 m off; seed 7 fell), 10/10 with the stance
without palm tasks until the touch-down (``StancePalms.AFTER_TOUCH_DOWN``), 0.11–0.20 m; straight then 10/10,
0.09–0.12 m. With the put-down's palm reach toward the reference's place (``put_down_reach_limit_m`` 0.1 m, carry7
merged with main 0891946): straight 10/10, 0.01–0.06 m; ``--yaw 30`` 10/10, 0.05–0.15 m.
"""

from __future__ import annotations

import sys
import time

import numpy as np

import genhoi
from genhoi.carry_metrics import evaluate_carry
from genhoi.config import Method, RunConfig, SceneConfig, TaskName
from genhoi.pipeline import build_scene, task_for_targets, track
from genhoi.presets import task_resolve_pin
from genhoi.scene import build_model
from genhoi.sim.carry import demonstrate_carry
from genhoi.tracking.whole_body.carry import CarryingWholeBodyController
from genhoi.tracking.whole_body.carry_schedule import CarrySchedule


def main(seeds: list[int], controller: str, yaw_deg: float = 0.0) -> None:
    robot = genhoi.Robot.g1()
    successes = 0
    for seed in seeds:
        config = RunConfig(scene=SceneConfig(task=TaskName.FLOOR_PICKUP, object_yaw_deg=yaw_deg), seed=seed)
        scene = build_scene(config)
        model = build_model(scene)
        carry = demonstrate_carry(scene, seed=seed, robot=robot, model=model)
        demo = carry.demonstration
        targets = np.array(robot.hand_poses(demo.trajectory.qpos[demo.contact_frame]))
        targets[:, :3, 3] = demo.contact_points
        task = task_for_targets(scene, demo.contact_frame, targets, Method.FULL, robot)
        start = time.perf_counter()
        if controller == "whole_body":
            rollout, _ = track(scene, demo.trajectory, config, model, task)
        else:
            schedule = CarrySchedule(carry.carry_start_frame / carry.fps, carry.put_contact_frame / carry.fps,
                                     carry.release_frame / carry.fps)  # fmt: skip
            # the pipeline's pin for the task (genhoi.presets.TASK_RESOLVE_PIN)
            runner = CarryingWholeBodyController(schedule=schedule, resolve_pin=task_resolve_pin(TaskName.CARRY))
            rollout = runner.run(model, demo.trajectory, scene.object.support.height, seed=seed, spec=scene.robot,
                                 task=task)  # fmt: skip
        put_down = rollout.time_at_reference(carry.put_contact_frame / carry.fps)
        result = evaluate_carry(rollout, scene.object.mesh.vertices, carry.target_pose, put_down)
        successes += result.success
        final = rollout.object_pose[-1, :3]
        print(f"seed {seed}: success {result.success}, lift {result.lift_duration_s:.2f} s, fell {result.fell}, "
              f"drops during carry {result.drops_during_carry}, object {result.position_error_m:.2f} m from the "
              f"target (ends at {final.round(2).tolist()}), yaw error {result.yaw_error_deg:.0f}°, upright on the "
              f"ground {result.upright_on_ground}, pelvis ends at {rollout.qpos[-1, :2].round(2).tolist()} "
              f"(reference {demo.trajectory.qpos[-1, :2].round(2).tolist()}), "
              f"{time.perf_counter() - start:.1f} s")  # fmt: skip
    print(f"carry success: {successes}/{len(seeds)}")


if __name__ == "__main__":
    arguments = sys.argv[1:]
    controller = "whole_body_carry"
    yaw_deg = 0.0
    while arguments[:1] in (["--controller"], ["--yaw"]):
        if arguments[0] == "--controller":
            controller = arguments[1]
        else:
            yaw_deg = float(arguments[1])
        arguments = arguments[2:]
    main([int(a) for a in arguments] or list(range(10)), controller, yaw_deg)
