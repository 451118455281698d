"""Probe: track the demonstrator's motion corrected onto its *true* contacts (an oracle extraction), per object and
distance, and print what the tracking stage makes of it.

    python benches/oracle_grasp_probe.py box,chair 1.5,2.0 [inward_bias_m] [--trace]
"""

import sys

import numpy as np

from genhoi.config import RunConfig, SceneConfig
from genhoi.metrics import evaluate
from genhoi.optimize import TerminalParams, smooth_tail, solve_terminal
from genhoi.pipeline import build_scene, track
from genhoi.robot import Robot
from genhoi.scene import build_model
from genhoi.sim.demonstration import demonstrate
from genhoi.trajectory import MOTION_FPS, TAIL_WINDOW_FRAMES, Trajectory

robot = Robot.g1()
delta = float(sys.argv[3]) if len(sys.argv) > 3 and not sys.argv[3].startswith("--") else 0.06
params = TerminalParams(inward_bias=delta)
rollout = None
for name in sys.argv[1].split(","):
    for distance in (float(x) for x in sys.argv[2].split(",")):
        config = RunConfig(scene=SceneConfig(object_name=name, distance=distance), render_rollout=False)
        scene = build_scene(config)
        model = build_model(scene)
        demo = demonstrate(scene, 5.0, MOTION_FPS, 0, robot, model=model)
        key, qpos = demo.contact_frame, demo.trajectory.qpos
        targets = robot.hand_poses(qpos[key]).copy()
        targets[:, :3, 3] = demo.contact_points
        result = solve_terminal(robot, qpos[key], targets, params)
        optimized = Trajectory(
            smooth_tail(qpos, key, result.qpos, TAIL_WINDOW_FRAMES, robot=robot, params=params), MOTION_FPS
        )
        rollout, _ = track(scene, optimized, config, model)
        evaluation = evaluate(rollout, demo.contact_points, demo.contact_time)
        print(
            f"{name} d={distance} δ={delta}: success={evaluation.success} lift={evaluation.lift_duration_s:.2f}s "
            f"max={evaluation.max_lift_height_m:.3f} err={evaluation.hand_contact_error_m:.3f} "
            f"reach={result.reach.value} position errors={result.position_errors.round(3)} fell={evaluation.fell} "
            f"contact={rollout.hand_object_contact[::70].astype(int).tolist()}",
            flush=True,
        )
if "--trace" in sys.argv and rollout is not None:
    for i in range(250, len(rollout.times), 25):
        hands = rollout.hand_positions[i]
        reference = robot.hand_poses(rollout.reference_qpos[i])[:, :3, 3]
        print(
            f"t={rollout.times[i]:.2f} object={rollout.object_pose[i, :3].round(3)} hands={hands.round(3).tolist()} "
            f"separation={np.linalg.norm(hands[0] - hands[1]):.3f} "
            f"reference separation={np.linalg.norm(reference[0] - reference[1]):.3f} "
            f"force={rollout.hand_object_force[i].round(1)}"
        )
