"""The stance whole-body QP: per-step build and solve time, the same QPs solved by other solvers
through qpsolvers (the reference, timed in the same run), and the stance rollout's real-time
factor.

Scenario: the vendored G1 at the walking policy's standing pose, arms raised forward, a free
5 kg box squeezed between the palms (as in ``tests/test_whole_body_stance.py``), 0.005 s physics
step (the walking policy's), QP every step. Timed per step:

- *build*: everything :meth:`StanceController.torques` does except the solver call (``mj_forward``,
  ``mj_fullM``, the Jacobians, the task rows, the dense QP matrices);
- *solve*: proxsuite dense, warm-started, the QP object reused across steps;
- the QPs of every ``--sample``-th step are stored and re-solved afterwards by proxsuite (a fresh
  warm-started sequence) and by qpsolvers' ``daqp`` and ``quadprog`` (cold, as qpsolvers calls them);
- real-time factor: simulated time / wall time of the whole rollout loop (controller + ``mj_step``).

Run: ``python benches/bench_whole_body_qp.py [--seconds 5] [--sample 10]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import genhoi
import mujoco
import numpy as np
from genhoi.tracking import SceneBindings, prepare_model
from genhoi.tracking.bindings import lowest_point_height
from genhoi.tracking.policy import G1_POLICY_DEFAULT_ANGLES, _robot_collision_geoms
from genhoi.tracking.whole_body import (
    GraspState,
    ProxsuiteBackend,
    QpsolversBackend,
    StanceController,
    StanceTarget,
    read_hand_contacts,
)
from genhoi.tracking.whole_body.qp import QpMatrices

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from tracking_scene import solve_hands

TIMESTEP = 0.005
BOX_HALF = np.array([0.10, 0.12, 0.10])
BOX_MASS = 5.0
BOX_FRICTION = 1.0
HOLD = np.array([0.33, 0.0, 0.95])


def box_hold_scene(robot):
    """(model, bindings, data): robot lowered onto the floor, palms 3 mm inside the box's ±y faces."""
    spec = robot.spec
    qpos = robot.default_qpos()
    qpos[7:] = G1_POLICY_DEFAULT_ANGLES
    palms = np.array([HOLD + [0, BOX_HALF[1] - 0.003, 0], HOLD - [0, BOX_HALF[1] - 0.003, 0]])
    qpos = solve_hands(robot, qpos, palms, iterations=100)
    model_spec = mujoco.MjSpec.from_file(str(spec.mjcf_path))
    model_spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10, 10, 0.1])
    body = model_spec.worldbody.add_body(name="object", pos=HOLD.tolist())
    body.add_freejoint(name="object_free")
    body.add_geom(
        name="object_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=BOX_HALF.tolist(),
        mass=BOX_MASS,
        friction=[BOX_FRICTION, 0.02, 0.0001],
    )
    model = prepare_model(model_spec.compile(), spec, TIMESTEP)
    bindings = SceneBindings.of(model, spec)
    data = mujoco.MjData(model)
    data.qpos[bindings.robot_qpos] = qpos
    mujoco.mj_kinematics(model, data)
    drop = lowest_point_height(model, data, _robot_collision_geoms(model, bindings.root_body)) - 0.0005
    data.qpos[bindings.root_qpos[2]] -= drop
    data.qpos[bindings.object_qpos[2]] = HOLD[2] - drop
    data.qpos[bindings.object_qpos[3]] = 1.0
    mujoco.mj_forward(model, data)
    return model, bindings, data


class Recorder(ProxsuiteBackend):
    """proxsuite that keeps a copy of every ``sample``-th QP."""

    def __init__(self, sample: int):
        super().__init__()
        self.sample, self.count, self.stored = sample, 0, []

    def solve(self, matrices):
        if self.count % self.sample == 0:
            self.stored.append(
                QpMatrices(*(np.array(getattr(matrices, k)) for k in ["H", "g", "A", "b", "C", "l", "u"]))
            )
        self.count += 1
        return super().solve(matrices)


def time_backend(backend, problems) -> tuple[float, np.ndarray]:
    """Median solve time (s) and the solutions."""
    times, solutions = [], []
    for matrices in problems:
        start = time.perf_counter()
        x, _, _ = backend.solve(matrices)
        times.append(time.perf_counter() - start)
        solutions.append(x)
    return float(np.median(times)), np.array(solutions)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--sample", type=int, default=10)
    args = parser.parse_args()
    robot = genhoi.Robot.g1()
    model, bindings, data = box_hold_scene(robot)
    recorder = Recorder(args.sample)
    controller = StanceController(model, bindings, robot.spec, backend=recorder)
    controller.reset(data)
    hands = np.tile(np.eye(4), (2, 1, 1))
    hands[:, :3, :3] = data.site_xmat[bindings.hand_sites].reshape(2, 3, 3)
    hands[:, :3, 3] = data.site_xpos[bindings.hand_sites]
    reference = data.qpos[bindings.robot_qpos].copy()
    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    box_start = data.qpos[bindings.object_qpos[2]]
    steps = round(args.seconds / TIMESTEP)
    build, solve, step_time, saturated, iterations = [], [], [], 0, []
    wall = time.perf_counter()
    cpu = time.process_time()
    for _ in range(steps):
        reading = read_hand_contacts(model, data, bindings.hand_bodies, bindings.object_body)
        grasp = GraspState(bindings.object_body, BOX_MASS, BOX_FRICTION, inward, reading.touching, weight_share=1.0)
        data.ctrl[bindings.actuator] = controller.torques(data, StanceTarget(reference, np.zeros(35), hands, grasp))
        mujoco.mj_step(model, data)
        info = controller.last_solve
        build.append(info.step_time_s - info.solve_time_s)
        solve.append(info.solve_time_s)
        step_time.append(info.step_time_s)
        iterations.append(info.iterations)
        saturated += bool(info.saturated.any())
    wall = time.perf_counter() - wall
    cpu = time.process_time() - cpu
    ms = 1e3

    def stats(values) -> str:
        values = np.asarray(values) * ms
        return f"median {np.median(values):.3f} ms (10th percentile {np.percentile(values, 10):.3f} ms)"

    print(f"stance QP, box hold {BOX_MASS:.0f} kg, {args.seconds:.1f} s at {TIMESTEP} s ({steps} steps)")
    print(f"  build (MuJoCo terms + tasks + matrices) {stats(build)}")
    print(f"  solve (proxsuite dense, warm)            {stats(solve)}, {np.median(iterations):.0f} it")
    print(f"  QP step (build + solve)                   {stats(step_time)}")
    print(
        f"  rollout real-time factor {args.seconds / wall:.2f}x wall, {args.seconds / cpu:.2f}x CPU time (controller + mj_step, one core)"
    )
    print(f"  warm solves that failed and were rebuilt: {recorder.reinitialisations}/{steps}")
    print(f"  saturated steps {saturated}/{steps}, box moved {data.qpos[bindings.object_qpos[2]] - box_start:+.3f} m")
    problems = recorder.stored
    reference_time, reference_x = time_backend(ProxsuiteBackend(), problems)
    print(f"re-solve of {len(problems)} stored QPs ({problems[0].H.shape[0]} variables):")
    print(f"  proxsuite dense (warm sequence)   median {reference_time * ms:.3f} ms")
    for solver in ("daqp", "quadprog"):
        other_time, other_x = time_backend(QpsolversBackend(solver), problems)
        gap = np.nanmax(np.abs(other_x[:, : controller.nv] - reference_x[:, : controller.nv]))
        print(
            f"  qpsolvers:{solver:<9} (cold)       median {other_time * ms:.3f} ms"
            f"  ratio {other_time / reference_time:.2f}x proxsuite  (max |Δq̈| {gap:.1e})"
        )


if __name__ == "__main__":
    main()
