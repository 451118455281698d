"""Times genhoi's hand poses / FK against MuJoCo's mj_kinematics (and Pinocchio's FK if
installed) on the same G1 model, in the same run, and prints medians and ratios.

    python benches/bench_kinematics.py          (build with `maturin develop --release` first)
"""

from __future__ import annotations

import statistics
import time

import mujoco
import numpy as np

import genhoi


def median_seconds(function, repeat: int = 2000, rounds: int = 7) -> float:
    function()
    samples = []
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(repeat):
            function()
        samples.append((time.perf_counter() - start) / repeat)
    return statistics.median(samples)


def main() -> None:
    robot = genhoi.Robot.g1()
    rng = np.random.default_rng(0)
    qpos = robot.default_qpos()
    qpos[7:] = rng.uniform(robot.joint_limits[:, 0], robot.joint_limits[:, 1]) * 0.5
    batch = np.tile(qpos, (150, 1))

    spec = mujoco.MjSpec.from_file(str(robot.mjcf_path))
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
    model = spec.compile()
    data = mujoco.MjData(model)
    sites = [model.site("left_palm").id, model.site("right_palm").id]

    def mujoco_hands():
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        return data.site_xpos[sites].copy()

    def mujoco_batch():
        for row in batch:
            data.qpos[:] = row
            mujoco.mj_kinematics(model, data)

    rows = [
        ("hand_poses (2, 4, 4)", median_seconds(lambda: robot.hand_poses(qpos)), median_seconds(mujoco_hands)),
        ("hand_jacobian (2, 6, 19)", median_seconds(lambda: robot.hand_jacobian(qpos)), None),
        ("forward_kinematics all links", median_seconds(lambda: robot.forward_kinematics(qpos), 500), None),
        (
            "hand_poses batch 150 frames",
            median_seconds(lambda: robot.hand_poses(batch), 200),
            median_seconds(mujoco_batch, 20),
        ),
    ]
    try:
        import pinocchio

        pin_model = pinocchio.buildModelFromUrdf(str(robot.urdf_path), pinocchio.JointModelFreeFlyer())
        pin_data = pin_model.createData()
        pin_q = np.concatenate([qpos[:3], qpos[4:7], qpos[3:4], qpos[7:]])  # xyzw

        def pinocchio_fk():
            pinocchio.forwardKinematics(pin_model, pin_data, pin_q)

        rows.append(("pinocchio forwardKinematics (reference)", median_seconds(pinocchio_fk), None))
    except ImportError:
        print("pinocchio not installed: skipped")

    print(f"{'operation':40s} {'genhoi':>12s} {'mujoco':>12s} {'ratio':>8s}")
    for name, ours, reference in rows:
        ref = f"{reference * 1e6:10.2f}us" if reference else " " * 12
        ratio = f"{reference / ours:7.1f}x" if reference else ""
        print(f"{name:40s} {ours * 1e6:10.2f}us {ref} {ratio}")


if __name__ == "__main__":
    main()
