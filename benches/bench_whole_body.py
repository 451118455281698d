"""The ``whole_body`` rollout's speed: the default scene (box at 1.8 m) tracking the simulated
demonstrator's true trajectory — walk, handover, squat, squeeze, lift, hold — timed end to end,
with its real-time factor next to the references timed in the same run on the same model and
trajectory: the ``assisted`` controller (joint PD + pelvis spring, no QP) and bare ``mj_step``
(no Python control, zero torques).

Prints the median over ``--repeats`` of wall time (s), simulated time (s) and real-time factor,
and the ratio whole_body / assisted. On a shared machine run it alone (one core is used).

Run: ``python benches/bench_whole_body.py [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import genhoi
import mujoco
from genhoi import metrics
from genhoi.scene import Scene, build_model
from genhoi.sim.demonstrator import demonstrate
from genhoi.tracking import get_controller, prepare_model
from genhoi.tracking.task import TrackingTask


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    robot = genhoi.Robot.g1()
    scene = Scene.default("box")
    demo = demonstrate(scene, 5.0, 30.0, seed=0)
    targets = robot.hand_poses(demo.trajectory.qpos[demo.contact_frame][None])[0]
    task = TrackingTask(demo.contact_frame, targets, scene.object.mass, scene.object.friction)
    model = build_model(scene)
    rows = {}
    for name in ("whole_body", "assisted"):
        walls, sims, lifted = [], [], []
        for repeat in range(args.repeats):
            controller = get_controller(name)
            start = time.perf_counter()
            rollout = controller.run(model, demo.trajectory, scene.object.support.height, seed=repeat, spec=scene.robot,
                                     task=task)  # fmt: skip
            walls.append(time.perf_counter() - start)
            sims.append(rollout.duration)
            lifted.append(metrics.is_success(rollout) and not rollout.fell)
        rows[name] = (statistics.median(walls), statistics.median(sims), sum(lifted))
    sim = prepare_model(model, 0.005)
    data = mujoco.MjData(sim)
    data.qpos[:36] = demo.trajectory.qpos[0]
    steps = int(5.0 / sim.opt.timestep)
    walls = []
    for _ in range(args.repeats):
        mujoco.mj_resetData(sim, data)
        data.qpos[:36] = demo.trajectory.qpos[0]
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(sim, data)
        walls.append(time.perf_counter() - start)
    rows["bare mj_step (0.005 s)"] = (statistics.median(walls), steps * sim.opt.timestep, None)
    print(f"{'controller':24s} {'wall s':>8s} {'sim s':>8s} {'RTF':>7s}  lifted")
    for name, (wall, simulated, wins) in rows.items():
        won = "" if wins is None else f"{wins}/{args.repeats}"
        print(f"{name:24s} {wall:8.2f} {simulated:8.2f} {simulated / wall:7.2f}  {won}")
    whole, assisted = rows["whole_body"], rows["assisted"]
    print(f"whole_body RTF / assisted RTF = {(whole[1] / whole[0]) / (assisted[1] / assisted[0]):.2f}")


if __name__ == "__main__":
    main()
