"""Sensitivity of a Table IV trial to millimetre shifts of the extracted contact targets.

Builds one Table IV job's extraction as :func:`genhoi.bench.run_job` does (the 1.5 m video, seed
``--seed`` = 1500 for the chair of the default bench), then for each requested evaluation distance and trial
(the bench's placement, :func:`genhoi.bench.table4_placement`) re-targets and tracks the trial once per target
shift: both hands' contact targets moved by the same vector along one object axis (``x``, ``y`` or ``z`` of the
object frame, by ±3 and ±6 mm by default), as a depth-fit or key-frame change would move them. The shifted
constraints feed both the re-targeting (terminal problem) and the controller's task, exactly as the bench's.
Prints one line per rollout (lift s, success, fell, hand contact error) and, per trial, the lifts out of the
shifts, then the total.

Usage: ``MUJOCO_GL=egl nice -n 5 python benches/eval_chair_sensitivity.py [--object chair] [--seed 1500]
[--distances 1,2,3] [--trials 0,1] [--shifts-mm 3,6] [--axes x,y,z] [--cache FILE.pkl]``
(``--cache``: the extraction pickled there on the first run and read back after, for repeated runs on unchanged
extraction code).

Measured on main 8bf76b4 (``--distances 1,2,3 --trials 0,4,6``, defaults otherwise: 13 rollouts per trial, the
unshifted one first; 224 s at a load of ~2): 105/117 lifts. Per trial 1 m: 9, 12, 10 of 13; 2 m: 11, 13, 12;
3 m: 13, 12, 13. The unshifted rollouts reproduce the bench (1 m trial 0 lifts 0.38 s, the Table IV miss). Misses:
1 m trial 0 none, x+3, x-3, x+6 (lifts 0.38-0.58 s; x-6 lifts 2.71 s); 1 m trial 4 y-6 (0.02 s); 1 m trial 6
y+3 (0.00 s), y-3 (0.41 s), z-3 (0.50 s); 2 m trial 0 z-3 (0.00 s), z-6 (0.36 s); 2 m trial 6 x+6 (0.93 s); 3 m
trial 4 y-3 (0.70 s). Mechanism of the 1 m trial 0 drops (per-step log of the stance, unshifted vs x-6 mm): the
right palm hooks under the seat's right edge (inward normal 0.69 y, 0.71 z), the left presses the backrest's side
face; in the lift the chair tilts ~5° either way, but in the drops the hooking palm rolls about the edge (a line
contact: no moment about it) away from its locked object-frame orientation, 2-3° in the lift that holds vs 8-12°
over 0.4 s and then 20-35° with both right wrist motors at their bound, its measured contact normal going from
0.55 to 0.25 upward, and the chair slides out. The chair rolls +4-6° about the world x axis (its right, hooked side
down) in both; the palm rolls the other way, out from under the edge. 2 m trial 0 z-3 mm (lift 0.00 s) is the same:
hook normal 0.55 to 0.36 upward within 0.2 s of the lift's start, the right contact lost, the chair left 2.2 cm up,
rolled 5.6°. Not the cause (each tried on 1 m trial 0, x shifts, 5 rollouts, 1/5 as main): the hook's release
threshold (``HOOK_RELEASE_NORMAL_Z`` 0.1 or -1: the drop comes 0.1 s later), the carried palm orientation weight
(100 instead of 30), the palm orientation kp (150 instead of 60), a carrying hook's force kept along its
pre-roll normal. On 1 m and 2 m trial 0 (26 rollouts, main 20): a hook's force along its nominal normal 20, the lift
rate 0.1 m/s instead of 0.2 20 (the same rollouts fail: decided before the lift), the hook tuck 3.5 cm under instead
of 2 cm 18, 3 cm down instead of 1.5 cm 12; hooking palms locked at the reference's orientation instead of the
measured one 108/117 on the full grid (but 2 m trial 0 unshifted then fails). Neither the hooking palm's height on
the seat edge nor its measured normal in the first 0.4 s after the lock predicts the outcome (26 rollouts: palm
0.051-0.068 m below the object origin, the seat's lower edge at 0.061 m; normal 0.39-0.76 upward; both among lifts
and drops).
"""

from __future__ import annotations

import argparse
import pickle
import time
from copy import deepcopy
from dataclasses import replace
from pathlib import Path

import numpy as np

from genhoi.bench import TABLE4_REFERENCE_DISTANCE, Job, _solve, job_video, table4_placement
from genhoi.config import Method
from genhoi.metrics import evaluate, key_frame_contact_time
from genhoi.pipeline import (
    build_scene,
    extractor_for,
    recover_motion,
    terminal_params,
    track,
    tracking_task,
)
from genhoi.robot import Robot
from genhoi.scene import build_model

AXES = {"x": 0, "y": 1, "z": 2}


def extract(job: Job, robot: Robot, cache: Path | None) -> tuple:
    """``(demonstration, motion, constraints)`` of ``job``'s video (as ``run_job``), from ``cache`` if present."""
    if cache is not None and cache.exists():
        with cache.open("rb") as handle:
            return pickle.load(handle)
    made = job_video(job, robot)
    base, scene, demonstration, truth, video = made.base, made.scene, made.demonstration, made.truth, made.video
    motion = recover_motion(base, video, demonstration.trajectory)
    try:
        extractor, _ = extractor_for(scene, base, robot, None, video, truth=truth)
        constraints = extractor.extract(video, motion).constraints
    finally:
        truth.close()
    result = (demonstration, motion, constraints)
    if cache is not None:
        with cache.open("wb") as handle:
            pickle.dump(result, handle)
    return result


def shifted(constraints, shift_object: np.ndarray):
    """A copy of ``constraints`` with both hands' targets moved by ``shift_object (3,)`` (m, object frame)."""
    moved = deepcopy(constraints)
    rotation = constraints.object_pose[:3, :3]
    hands = []
    for hand in moved.hands:
        hands.append(replace(hand, target=hand.target + rotation @ shift_object,
                             target_in_object=hand.target_in_object + shift_object))  # fmt: skip
    moved.left, moved.right = hands
    return moved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--object", default="chair")
    parser.add_argument("--seed", type=int, default=1500, help="the job's video seed (bench: seed + 1000·i + 500)")
    parser.add_argument("--distances", default="1,2,3")
    parser.add_argument("--trials", default="0,1")
    parser.add_argument("--shifts-mm", default="3,6")
    parser.add_argument("--axes", default="x,y,z")
    parser.add_argument("--cache", type=Path, default=None)
    arguments = parser.parse_args()
    distances = [float(value) for value in arguments.distances.split(",")]
    trials = [int(value) for value in arguments.trials.split(",")]
    magnitudes = [float(value) * 1e-3 for value in arguments.shifts_mm.split(",")]
    shifts = [("none", np.zeros(3))]
    for axis in arguments.axes.split(","):
        for magnitude in magnitudes:
            for sign in (1.0, -1.0):
                vector = np.zeros(3)
                vector[AXES[axis]] = sign * magnitude
                shifts.append((f"{axis}{sign * magnitude * 1e3:+.0f}mm", vector))

    robot = Robot.g1()
    job = Job("table4", arguments.object, TABLE4_REFERENCE_DISTANCE, 30.0, arguments.seed, ("full",),
              max(trials) + 1, tuple(distances))  # fmt: skip
    start = time.perf_counter()
    demonstration, motion, constraints = extract(job, robot, arguments.cache)
    print(f"extraction of {job.key}: {time.perf_counter() - start:.1f} s")
    params = terminal_params(build_scene(job.run_config()), job.run_config().optimization, job.task)
    total, count = 0, 0
    for distance in distances:
        eval_scene = build_scene(job.run_config(distance=distance))
        for trial in trials:
            placed, offset = table4_placement(eval_scene.object_pose, job.seed * 100 + trial)
            trial_scene = replace(eval_scene, object_pose=placed)
            trial_model = build_model(trial_scene)
            contacts = demonstration.contact_points_object @ placed[:3, :3].T + placed[:3, 3]
            lifts = 0
            for name, vector in shifts:
                moved = shifted(constraints, vector)
                trajectory, key_frame, failure, _, _ = _solve(job, "full", None, motion, moved, placed, robot, params)
                if failure is not None:
                    print(f"{distance:g} m trial {trial} {name}: {failure}")
                    continue
                task = tracking_task(trial_scene, moved, Method.FULL, robot, object_pose=placed, params=params,
                                     key_frame=key_frame)  # fmt: skip
                rollout, _ = track(trial_scene, trajectory, job.run_config(seed=job.seed * 100 + trial), trial_model,
                                   task)  # fmt: skip
                evaluation = evaluate(rollout, contacts, key_frame_contact_time(rollout, demonstration.contact_time))
                lifts += bool(evaluation.success)
                error = evaluation.hand_contact_error_m
                print(f"{distance:g} m trial {trial} {name:>8}: success {bool(evaluation.success)!s:5} lift "
                      f"{evaluation.lift_duration_s:.2f} s fell {bool(evaluation.fell)!s:5} hand error "
                      f"{'-' if error is None else f'{error:.3f} m'}", flush=True)  # fmt: skip
            print(f"== {distance:g} m trial {trial} (offset {np.round(offset, 3).tolist()}): {lifts}/{len(shifts)}",
                  flush=True)  # fmt: skip
            total, count = total + lifts, count + len(shifts)
    print(f"TOTAL lifts {total}/{count} ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
