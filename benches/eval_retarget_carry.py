"""``genhoi retarget`` on a carry file (issue 14 item 4): the sim demonstrator's true ``carry`` (box picked up from
the floor at 1.8 m, carried 1.5 m to the left and turned 90°, put down, step back) written in the whole-body-tracking
layout ((T, 36) + the object's trajectory), re-targeted to the box moved and turned, and tracked with the task's
controller (``whole_body_carry``: the whole carry); the un-re-targeted motion (``--method raw``) on the same moved box
as the baseline. Per placement: lifted (≥ 1 s), lift duration, fall, and the carry metrics against where the
re-targeted motion puts the box down (success: lifted, no drop, ≤ 0.25 m, upright on the ground, no fall).

Usage: ``MUJOCO_GL=egl python benches/eval_retarget_carry.py [--reference recorded|object_aligned] [SEED]`` (the
terminal problem's reference key frame, :class:`genhoi.motion_retarget.TerminalReference`, default ``recorded``;
the demonstrator's seed, default 0).

Measured (main at 0449aa7 + retarget6, recorded reference): seeds 0, 1, 2 — re-targeted 5/5, 5/5, 4/5 lifted ≥ 1 s
and carried (upright 0.07–0.24 m from the re-targeted put-down), the raw motion 0/5 each (5 falls in all); the miss
is seed 2's +30° turn with the box to the right (no grasp). ``--reference object_aligned``, seed 0: 3/5 lifted,
2/5 carried.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from scipy.spatial.transform import Rotation

import genhoi
from genhoi.config import RunConfig, SceneConfig, TaskName
from genhoi.motion_retarget import Execution, RetargetConfig, TerminalReference, retarget_motion
from genhoi.planar_pose import PlanarPose
from genhoi.pipeline import build_scene
from genhoi.scene import build_model
from genhoi.sim.carry import demonstrate_carry
from genhoi.sources.formats import ObjectTrajectory

#: (forward m, left m, turn deg) of the box from its recorded pose
PLACEMENTS = ((0.0, 0.25, 20.0), (0.0, -0.25, -20.0), (0.25, 0.0, 20.0), (-0.2, 0.15, -20.0), (0.15, -0.2, 30.0))


def carry_file(folder: Path, seed: int) -> tuple[Path, PlanarPose]:
    """The demonstrator's carry as a whole-body-tracking file, and the box's recorded pose."""
    robot = genhoi.Robot.g1()
    scene = build_scene(RunConfig(scene=SceneConfig(task=TaskName.CARRY), seed=seed))
    demo = demonstrate_carry(scene, seed=seed, robot=robot, model=build_model(scene)).demonstration
    poses = demo.object_poses
    objects = ObjectTrajectory(poses[:, :3, 3], Rotation.from_matrix(poses[:, :3, :3]).as_quat(scalar_first=True),
                               demo.fps)  # fmt: skip
    path = demo.trajectory.to_whole_body_npz(folder / "carry.npz", layout="root_and_joints", object_trajectory=objects)
    return path, PlanarPose.from_matrix(scene.object_pose)


def main(seed: int, reference: TerminalReference) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path, recorded = carry_file(Path(folder), seed)
        counts = {"full": 0, "raw": 0}
        for forward, left, turn in PLACEMENTS:
            to_pose = PlanarPose(recorded.x + forward, recorded.y + left, recorded.z, recorded.yaw_deg + turn)
            for method in ("full", "raw"):
                start = time.perf_counter()
                config = RetargetConfig(str(path), to_pose, method=method, execution=Execution.TRACK,
                                        render_rollout=False, seed=seed, terminal_reference=reference)  # fmt: skip
                report = retarget_motion(config, None).report
                carry = report["carry"]
                counts[method] += bool(report["lifted"])
                print(f"box {forward:+.2f} m forward, {left:+.2f} m left, turned {turn:+.0f}°, {method}: lifted "
                      f"{report['lifted']} ({report['lift_duration_s']:.2f} s), fell {report['fell']}, carry "
                      f"success {carry['success']} (box {carry['position_error_m']:.2f} m from the put-down, yaw "
                      f"error {carry['yaw_error_deg']:.0f}°, upright on the ground {carry['upright_on_ground']}, "
                      f"drops {carry['drops_during_carry']}), {time.perf_counter() - start:.1f} s")  # fmt: skip
        print(f"lifted ≥ 1 s: re-targeted {counts['full']}/{len(PLACEMENTS)}, raw {counts['raw']}/{len(PLACEMENTS)}")


if __name__ == "__main__":
    arguments = sys.argv[1:]
    reference = TerminalReference.RECORDED
    if arguments[:1] == ["--reference"]:
        reference, arguments = TerminalReference(arguments[1]), arguments[2:]
    main(int(arguments[0]) if arguments else 0, reference)
