"""Closed-loop tracking: the policy controller's 2 m root-path demonstration (10 seeded trials,
arms raised forward, waist pitched 0.2 rad, then stopping) with its root tracking error, the
assisted controller's scripted box lift, and the simulation speed of both against bare MuJoCo
stepping of the same model (the reference: ``mj_step`` with no Python control, robot standing
still with gravity off).

Run: ``python benches/bench_tracking.py [--trials 10]``.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

import genhoi
from genhoi import metrics
from genhoi.tracking import get_controller, prepare_model
from genhoi.tracking.policy import G1_POLICY_DEFAULT_ANGLES

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from tracking_scene import SUPPORT_TOP, build_scene, grasp_trajectory  # noqa: E402

#: arms raised forward (hands ahead of the chest at about 0.9 m), left then right arm (rad)
ARMS_FORWARD = np.array([-0.69, 0.06, 0.14, 0.62, -0.02, 0.05, 0.03, -0.69, -0.06, -0.14, 0.62, 0.02, 0.05, -0.03])


def path_trajectory(robot, distance=2.0, move_s=6.0, total_s=9.0, waist_pitch=0.2, fps=30.0):
    """Stand 0.5 s, walk ``distance`` m along +x with a quintic time law over ``move_s``, stop."""
    times = np.arange(int(total_s * fps) + 1) / fps
    s = np.clip((times - 0.5) / move_s, 0.0, 1.0)
    s = s**3 * (10 - 15 * s + 6 * s * s)
    qpos = np.tile(robot.default_qpos(), (len(times), 1))
    qpos[:, 0] = distance * s
    qpos[:, 7:] = G1_POLICY_DEFAULT_ANGLES
    qpos[:, 7 + 14] = waist_pitch
    qpos[:, 7 + 15 :] = ARMS_FORWARD
    return genhoi.Trajectory(qpos, fps=fps)


def bare_mujoco_rtf(model, seconds=3.0, repeats=3):
    """Real-time factor of plain ``mj_step`` (no Python control) on the same simulated model with
    the robot standing still: zero torques and gravity off, so it keeps its standing contacts
    instead of collapsing into a pile of them."""
    model = copy.copy(model)
    model.opt.gravity[:] = 0.0
    rates = []
    for _ in range(repeats):
        data = mujoco.MjData(model)
        data.qpos[:36] = genhoi.Robot.g1().default_qpos()
        steps = int(seconds / model.opt.timestep)
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        rates.append(seconds / (time.perf_counter() - start))
    return statistics.median(rates)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=10)
    args = parser.parse_args()
    robot = genhoi.Robot.g1()
    empty = build_scene(with_object=False)

    print(f"policy: 2 m root path, arms raised forward, waist pitch 0.2 rad, {args.trials} seeded trials")
    trajectory = path_trajectory(robot)
    controller = get_controller("policy")
    rows, rates = [], []
    for seed in range(args.trials):
        rollout = controller.run(empty, trajectory, 0.0, seed=seed)
        error = metrics.root_tracking_error(rollout)
        rows.append((seed, rollout.fell, error))
        rates.append(rollout.real_time_factor)
        print(
            f"  seed {seed}: fell={rollout.fell}  horizontal root error mean {error.horizontal_mean_m:.3f} m, "
            f"max {error.horizontal_max_m:.3f} m, final {error.final_horizontal_m:.3f} m "
            f"(x={rollout.qpos[-1, 0]:.2f} m)"
        )
    standing = sum(not fell for _, fell, _ in rows)
    print(
        f"  stayed up {standing}/{len(rows)}; median horizontal error mean "
        f"{statistics.median(e.horizontal_mean_m for *_, e in rows):.3f} m, max "
        f"{statistics.median(e.horizontal_max_m for *_, e in rows):.3f} m, final "
        f"{statistics.median(e.final_horizontal_m for *_, e in rows):.3f} m"
    )
    policy_reference = bare_mujoco_rtf(prepare_model(empty, 0.005))
    policy_rate = statistics.median(rates)
    print(
        f"  speed: median real-time factor {policy_rate:.1f}x (200 Hz physics + 50 Hz ONNX policy) vs bare "
        f"mj_step {policy_reference:.1f}x: ratio {policy_rate / policy_reference:.2f}"
    )

    print("assisted: scripted squeeze-and-lift of a 2 kg box, and the same with the hands opening at 2.2 s")
    scene = build_scene()
    assisted = get_controller("assisted")
    lift_rates = []
    for label, release in (("lift", None), ("drop", 2.2)):
        grasp, _ = grasp_trajectory(robot, release_at_s=release)
        rollout = assisted.run(scene, grasp, SUPPORT_TOP)
        evaluation = metrics.evaluate(rollout)
        lift_rates.append(rollout.real_time_factor)
        print(
            f"  {label}: success={evaluation.success} lift {evaluation.lift_duration_s:.2f} s, max "
            f"{evaluation.max_lift_height_m * 100:.1f} cm, drops {evaluation.object_drops}, root error max "
            f"{evaluation.root.max_m * 1000:.1f} mm"
        )
    assisted_reference = bare_mujoco_rtf(prepare_model(scene))
    assisted_rate = statistics.median(lift_rates)
    print(
        f"  speed: median real-time factor {assisted_rate:.1f}x (500 Hz physics and control) vs bare mj_step "
        f"{assisted_reference:.1f}x: ratio {assisted_rate / assisted_reference:.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
