"""floor-pickup diagnostics (issue 14): one bench job's pipeline (the ``tasks`` table's video of ``SEED``, the box at
``--distance`` m turned ``--yaw`` deg, the ``full`` method, the run's terminal problem) or the demonstrator's true
trajectory (``--true``), tracked with ``whole_body`` while a per-step log records the palms' distance from their
planned contacts (object frame carried to the box's current pose), the pelvis against the stance reference, the
squat depth, the torque saturation, the grasp mode and the box pose; prints it every ``--every`` s of simulated time
from the handover on, and the outcome.

Usage: ``MUJOCO_GL=egl python benches/diagnose_floor_pickup.py [--true] [--yaw DEG] [--distance M] [--every S]
SEED``. The pipeline's trajectory and task are cached under ``/tmp/genhoi_floor_diagnose`` by seed, yaw and
distance (delete it after a change before the controller: extraction, terminal problem).
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import mujoco
import numpy as np

import genhoi
from genhoi.bench import Job, _LazyVideo, _solve
from genhoi.config import Method, TaskName
from genhoi.metrics import evaluate, key_frame_contact_time
from genhoi.pipeline import (
    build_scene,
    extractor_for,
    pickup_for,
    recover_motion,
    task_for_targets,
    terminal_params,
    tracking_task,
)
from genhoi.rotations import yaw_of_quat
from genhoi.scene import build_model
from genhoi.sim.demonstration import demonstrate
from genhoi.sim.truth import RenderedFrames, RenderedTruth
from genhoi.tracking.whole_body.controller import Phase, WholeBodyController

CACHE = Path("/tmp/genhoi_floor_diagnose")


def prepared(seed: int, yaw: float, distance: float, true_trajectory: bool):
    """``(job, scene, model, demonstration, trajectory, task)`` of the job (cached for the pipeline)."""
    job = Job("tasks", "box", distance, 30.0, seed, ("full",), 1, task=TaskName.FLOOR_PICKUP, object_yaw_deg=yaw)
    robot = genhoi.Robot.g1()
    base = job.run_config()
    scene = build_scene(base)
    model = build_model(scene)
    demo = demonstrate(scene, base.video.duration_s, 30.0, seed, robot, model=model, pickup=pickup_for(job.task))
    params = terminal_params(scene, base.optimization, job.task)
    if true_trajectory:
        targets = np.array(robot.hand_poses(demo.trajectory.qpos[demo.contact_frame]))
        targets[:, :3, 3] = demo.contact_points
        task = task_for_targets(scene, demo.contact_frame, targets, Method.FULL, robot, params)
        return job, scene, model, demo, demo.trajectory, task
    path = CACHE / f"s{seed}_yaw{yaw:g}_d{distance:g}.pkl"
    if path.exists():
        trajectory, constraints = pickle.loads(path.read_bytes())
    else:
        truth = RenderedTruth(scene, demo.trajectory.qpos, demo.object_poses, robot)
        video = _LazyVideo(RenderedFrames(truth), demo.fps)
        motion = recover_motion(base, video, demo.trajectory)
        extractor, _ = extractor_for(scene, base, robot, None, video, truth=truth)
        constraints = extractor.extract(video, motion).constraints
        truth.close()
        trajectory, _, failure, _ = _solve(job, "full", None, motion, constraints, scene.object_pose, robot, params)
        if failure is not None:
            raise SystemExit(failure)
        CACHE.mkdir(exist_ok=True)
        path.write_bytes(pickle.dumps((trajectory, constraints)))
    task = tracking_task(scene, constraints, Method.FULL, robot, params=params)
    return job, scene, model, demo, trajectory, task


class LoggingController(WholeBodyController):
    """``whole_body`` that records a row per physics step once the stance runs."""

    def start(self, context) -> None:
        super().start(context)
        self.rows: list[dict] = []

    def control(self, context, step: int) -> None:
        super().control(context, step)
        if self.phase is Phase.WALK:
            return
        data, b = context.data, context.bindings
        index = self._stance_index(step)
        reference = self._stance_qpos[index]
        rotation = data.xmat[b.object_body].reshape(3, 3)
        row = {
            "t": float(data.time),
            "s": float(self.clock.s),
            "pelvis": data.qpos[b.root_qpos[:3]].copy(),
            "pelvis_reference": reference[:3].copy(),
            "reference": reference.copy(),
            "com": data.subtree_com[b.root_body, :2].copy(),
            "support": self.stance_controller.support_center[:2].copy(),
            "yaw": float(yaw_of_quat(data.qpos[b.root_qpos[3:7]])),
            "yaw_reference": float(yaw_of_quat(reference[3:7])),
            "palms": data.site_xpos[b.hand_sites].copy(),
            "palm_targets": None if self._stance_hands is None else self._stance_hands[index, :, :3, 3].copy(),
            "object": data.xpos[b.object_body].copy(),
            "object_yaw": float(np.arctan2(rotation[1, 0], rotation[0, 0])),
            "object_tilt": float(np.degrees(np.arccos(np.clip(rotation[2, 2], -1, 1)))),
            "saturated": None,
            "mode": None,
            "squeeze": None,
        }
        if self._contacts_object is not None:
            points, _ = self._contacts_object
            row["contacts"] = points @ rotation.T + data.xpos[b.object_body]
        solve = self.stance_controller.last_solve
        if solve is not None:
            names = np.array(context.spec.joint_names)
            row["saturated"] = list(names[solve.saturated])
            row["squeeze"] = solve.normal_command.copy()
            row["touch"] = solve.hand_reading.touching.copy()
            row["com_error"] = solve.com_error_m.copy()
        model = context.model
        pairs = set()
        for i in range(data.ncon):
            contact = data.contact[i]
            names = sorted(
                mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[g])) or "world"
                for g in contact.geom
            )
            if "world" in names and any("ankle_roll" in n for n in names):
                continue
            pairs.add("/".join(names))
        row["collisions"] = sorted(pairs)
        self.rows.append(row)


def main(seed: int, yaw: float, distance: float, true_trajectory: bool, every: float) -> None:
    job, scene, model, demo, trajectory, task = prepared(seed, yaw, distance, true_trajectory)
    config = job.run_config(seed=job.seed * 100)
    controller = LoggingController()
    rollout = controller.run(model, trajectory, scene.object.support.height, seed=config.seed, spec=scene.robot,
                             task=task)  # fmt: skip
    pose = scene.object_pose
    contacts = demo.contact_points_object @ pose[:3, :3].T + pose[:3, 3]
    evaluation = evaluate(rollout, contacts, key_frame_contact_time(rollout, demo.contact_time))
    print(f"seed {seed} yaw {yaw:g} {'true' if true_trajectory else 'pipeline'}: success {evaluation.success}, "
          f"lift {evaluation.lift_duration_s:.2f} s, fell {evaluation.fell}, drops {evaluation.object_drops}, "
          f"contact error {evaluation.hand_contact_error_m}, handover {controller.handover_time}, key frame at "
          f"{controller.key_frame_time}, root correction {controller.root_correction}")  # fmt: skip
    print(" key frame (task / demo):", task.key_frame, demo.contact_frame)
    print(" task contacts - true contacts (m):", np.round(task.contact_targets[:, :3, 3] - contacts, 3).tolist())
    print(
        " reference pelvis at key frame:",
        np.round(trajectory.qpos[task.key_frame, :3], 3).tolist(),
        " demo pelvis at contact:",
        np.round(demo.trajectory.qpos[demo.contact_frame, :3], 3).tolist(),
    )
    last = -np.inf
    import mujoco

    from genhoi.scene import set_robot_qpos

    scratch = mujoco.MjData(model)
    root_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, scene.robot.root_link)
    for row in controller.rows:
        if row["t"] - last < every - 1e-9:
            continue
        last = row["t"]
        pelvis_error = row["pelvis"] - row["pelvis_reference"]
        yaw_ref = row["yaw_reference"]
        forward = np.array([np.cos(yaw_ref), np.sin(yaw_ref)])
        along = float(pelvis_error[:2] @ forward)
        palm = (
            ""
            if "contacts" not in row
            else " ".join(f"{np.linalg.norm(row['palms'][h] - row['contacts'][h]):.3f}" for h in range(2))
        )
        target = (
            ""
            if row["palm_targets"] is None
            else " ".join(f"{np.linalg.norm(row['palms'][h] - row['palm_targets'][h]):.3f}" for h in range(2))
        )
        set_robot_qpos(model, scratch, row["reference"], scene.robot)
        mujoco.mj_kinematics(model, scratch)
        mujoco.mj_comPos(model, scratch)
        reference_com = scratch.subtree_com[root_body, :2]
        rotation = np.array([[np.cos(yaw_ref), np.sin(yaw_ref)], [-np.sin(yaw_ref), np.cos(yaw_ref)]])
        com_line = (
            f"com-sup {np.round(rotation @ (row['com'] - row['support']), 3).tolist()} refcom-sup "
            f"{np.round(rotation @ (reference_com - row['support']), 3).tolist()}"
        )
        if "contacts" in row:
            offsets = " ".join(str(np.round(row["palms"][h] - row["contacts"][h], 3).tolist()) for h in range(2))
            com_line += f" palm-contact vec {offsets}"
        print(com_line)
        print(f"t {row['t']:5.2f} s {row['s']:5.2f} pelvis z {row['pelvis'][2]:.3f} "
              f"(ref {row['pelvis_reference'][2]:.3f})"
              f" fwd err {along:+.3f} dyaw {np.degrees(row['yaw'] - yaw_ref):+5.1f} | palm-contact {palm} | "
              f"palm-target {target} | box z {row['object'][2]:.3f} yaw {np.degrees(row['object_yaw']):+5.1f} "
              f"tilt {row['object_tilt']:4.1f} xy {np.round(row['object'][:2], 3).tolist()} | touch "
              f"{row.get('touch')} sq {None if row['squeeze'] is None else np.round(row['squeeze'], 1).tolist()} "
              f"sat {row['saturated']} col {row['collisions']}")  # fmt: skip


if __name__ == "__main__":
    arguments = sys.argv[1:]
    options = {"--yaw": 0.0, "--distance": 1.8, "--every": 0.25}
    true_trajectory = "--true" in arguments
    arguments = [a for a in arguments if a != "--true"]
    while arguments[:1] and arguments[0] in options:
        options[arguments[0]], arguments = float(arguments[1]), arguments[2:]
    main(int(arguments[0]), options["--yaw"], options["--distance"], true_trajectory, options["--every"])
