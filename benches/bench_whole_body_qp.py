"""The stance whole-body QP: per-step build and solve time of the controller against the same
controller with main e50cf3b's numpy rows (``tests/stance_rows_numpy.py``: the step's rows before
``genhoi_core::stance_rows``, everything else shared), stepped in lockstep in the same run; the
assembly of the Rust core against the numpy builder it replaced (kept here as the reference,
timed in the same run on the same problems), the solve with and without the torque rows first,
other solvers through qpsolvers, and the stance rollout's real-time factor.

Scenario: the vendored G1 at the walking policy's standing pose, arms raised forward, a free
5 kg box squeezed between the palms (as in ``tests/test_whole_body_stance.py``), 0.005 s physics
step (the walking policy's), QP every step. Timed per step in wall time (build and solve) and the
whole step also in this thread's CPU time (``time.thread_time`` around the call: on a shared machine
the wall time also counts other processes' turns; no CPU-time probe inside the step, whose system
calls made the wall time of the solve jump to ~3 ms under a load of 12):

- *build*: everything :meth:`StanceController.torques` does except the solver calls (MuJoCo
  terms, the Jacobians, the grasp regulator, the rows, the dense QP matrices); the hand-contact
  read-back is the caller's (``WholeBodyController`` reads it once per step and hands it over on
  the grasp, as here) and is timed apart, and the step with it;
- *solve*: proxsuite dense, warm-started, one QP object per shape (default
  :attr:`TorqueLimitRows.WHEN_EXCEEDED`: the QP without the torque rows first);
- every ``--sample``-th step's QP inputs are stored and afterwards (a) assembled by the core and by
  the numpy reference builder (median time, ratio, max difference), (b) solved as a warm sequence
  by proxsuite with ``ALWAYS`` and with ``WHEN_EXCEEDED`` (median, ratio, max |Δq̈|), (c) solved
  by qpsolvers' ``daqp`` and ``quadprog`` (cold, as qpsolvers calls them);
- real-time factor: simulated time / time of the whole rollout loop (controller + ``mj_step``).

Run: ``python benches/bench_whole_body_qp.py [--seconds 5] [--sample 10] [--proxsuite-build portable|widest]``.
"""

from __future__ import annotations

import argparse
import os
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
from genhoi.tracking.whole_body.proxsuite_build import ProxsuiteBuild, loaded_build, proxqp_module
from genhoi.tracking.whole_body.qp import (
    FLOATING_DOFS,
    INFINITY,
    InverseDynamicsQp,
    QpMatrices,
    QpProblem,
    TorqueLimitRows,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from stance_rows_numpy import NumpyRowsStanceController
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
    model = prepare_model(model_spec.compile(), TIMESTEP)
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


def copy_problem(problem: QpProblem) -> QpProblem:
    """A deep copy (the controller reuses its buffers)."""
    return QpProblem(**{k: None if v is None else np.array(v) for k, v in vars(problem).items()})


class NumpyReferenceBuilder:
    """The numpy assembly of ``InverseDynamicsQp.matrices`` before the Rust core took it over
    (verbatim but for the names): the reference of the build timing."""

    def __init__(self, qp: InverseDynamicsQp):
        n, nv, nf, na, nc, nd = qp.n, qp.nv, qp.nf, qp.na, qp.nc, qp.nd
        self.nv, self.nd, self.nc = nv, nd, nc
        self._force = slice(nv, nv + nf)
        self._slack = slice(nv + nf, n)
        self._H = np.zeros((n, n))
        self._g = np.zeros(n)
        self._A = np.zeros((FLOATING_DOFS + qp.ne, n))
        self._b = np.zeros(FLOATING_DOFS + qp.ne)
        friction_rows = 5 * nc
        self._directed_rows = slice(friction_rows, friction_rows + nd)
        head = friction_rows + nd
        self._C = np.zeros((head + na, n))
        self._l = np.full(head + na, -INFINITY)
        self._u = np.zeros(head + na)
        self._directed = slice(nv + 3 * nc, nv + nf)
        self._C[self._directed_rows, self._directed] = np.eye(nd)
        mu = qp.friction
        for point in range(nc):
            fx, fy, fz = nv + 3 * point + np.arange(3)
            rows = 5 * point + np.arange(5)
            self._C[rows[0], [fx, fz]] = (1.0, -mu)
            self._C[rows[1], [fx, fz]] = (-1.0, -mu)
            self._C[rows[2], [fy, fz]] = (1.0, -mu)
            self._C[rows[3], [fy, fz]] = (-1.0, -mu)
            self._C[rows[4], fz] = 1.0
            self._l[rows[4]] = qp.min_normal_force
            self._u[rows[4]] = INFINITY
        self._torque_rows = slice(head, head + na)
        force_diagonal = np.arange(self._force.start, self._force.stop)
        self._H[force_diagonal, force_diagonal] = qp.weights.force_regularization
        slack_diagonal = np.arange(self._slack.start, self._slack.stop)
        self._H[slack_diagonal, slack_diagonal] = qp.weights.slack
        self._directed_index = np.arange(self._directed.start, self._directed.stop)
        self._C[self._torque_rows, self._slack] = -np.eye(na)

    def matrices(self, problem: QpProblem) -> QpMatrices:
        nv, u_rows = self.nv, FLOATING_DOFS
        H, g = self._H, self._g
        weighted = problem.task_matrix * problem.task_weight[:, None]
        block = problem.task_matrix.T @ weighted
        block.flat[:: nv + 1] += problem.diagonal_weight
        H[:nv, :nv] = block
        g[:nv] = -(weighted.T @ problem.task_target) - problem.diagonal_weight * problem.diagonal_target
        if self.nd:
            directed = self._directed_index
            H[directed, directed] = problem.directed_weight
            g[directed] = -np.asarray(problem.directed_weight) * np.asarray(problem.directed_target)
            self._l[self._directed_rows] = problem.directed_low
            self._u[self._directed_rows] = problem.directed_high
        jacobian = problem.contact_jacobian
        if self.nd:
            jacobian = np.vstack([problem.contact_jacobian, np.asarray(problem.directed_jacobian)])
        jacobian_t = jacobian.T
        A, b = self._A, self._b
        A[:u_rows, :nv] = problem.mass[:u_rows]
        A[:u_rows, self._force] = -jacobian_t[:u_rows]
        b[:u_rows] = -problem.bias[:u_rows]
        A[u_rows:, :nv] = problem.constraint_matrix
        b[u_rows:] = problem.constraint_target
        C = self._C
        rows = self._torque_rows
        C[rows, :nv] = problem.mass[u_rows:]
        C[rows, self._force] = -jacobian_t[u_rows:]
        self._l[rows] = problem.torque_low - problem.bias[u_rows:]
        self._u[rows] = problem.torque_high - problem.bias[u_rows:]
        return QpMatrices(H, g, A, b, C, self._l, self._u)


def median_time(function, values, repeats: int = 5) -> float:
    """Median over ``values`` of the best of ``repeats`` calls (s, thread CPU time)."""
    times = []
    for value in values:
        best = np.inf
        for _ in range(repeats):
            start = time.thread_time()
            function(value)
            best = min(best, time.thread_time() - start)
        times.append(best)
    return float(np.median(times))


def time_backend(backend, problems) -> tuple[float, np.ndarray]:
    """Median solve time (s, wall) and the solutions."""
    times, solutions = [], []
    for matrices in problems:
        start = time.perf_counter()
        x, _, _ = backend.solve(matrices)
        times.append(time.perf_counter() - start)
        solutions.append(x)
    return float(np.median(times)), np.array(solutions)


class Rollout:
    """One controller holding the box in its own scene, stepped on demand; records per step the
    controller's wall times (build, solve, whole step) and the thread CPU time of the step."""

    def __init__(self, robot, controller_type, sample: int = 0):
        self.model, self.bindings, self.data = box_hold_scene(robot)
        self.backend = ProxsuiteBackend()
        self.controller = controller_type(self.model, self.bindings, robot.spec, backend=self.backend)
        self.controller.reset(self.data)
        b, data = self.bindings, self.data
        self.hands = np.tile(np.eye(4), (2, 1, 1))
        self.hands[:, :3, :3] = data.site_xmat[b.hand_sites].reshape(2, 3, 3)
        self.hands[:, :3, 3] = data.site_xpos[b.hand_sites]
        self.reference = data.qpos[b.robot_qpos].copy()
        self.box_start = float(data.qpos[b.object_qpos[2]])
        self.wall_step: list[float] = []
        self.cpu_step: list[float] = []
        self.wall_solve: list[float] = []
        self.wall_read: list[float] = []
        self.iterations: list[int] = []
        self.saturated = 0
        self.loop_wall = self.loop_cpu = 0.0
        #: every ``sample``-th step's QP inputs (deep copies), when ``sample`` > 0
        self.stored: list[QpProblem] = []
        if sample > 0:
            solve, calls = self.controller.qp.solve, [0]

            def storing_solve(problem):
                if len(self.stored) * sample <= calls[0]:
                    self.stored.append(copy_problem(problem))
                calls[0] += 1
                return solve(problem)

            self.controller.qp.solve = storing_solve

    def step(self) -> None:
        """One physics step as ``WholeBodyController`` makes it: the hand contacts read as a wrist
        sensor would (timed apart: the reading rides on the grasp, the controller does not read
        them again), the controller, ``mj_step``."""
        model, b, data = self.model, self.bindings, self.data
        wall, cpu = time.perf_counter(), time.thread_time()
        reading = read_hand_contacts(model, data, b.hand_bodies, b.object_body)
        self.wall_read.append(time.perf_counter() - wall)
        inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
        grasp = GraspState(
            b.object_body, BOX_MASS, BOX_FRICTION, inward, reading.touching, weight_share=1.0, reading=reading
        )
        target = StanceTarget(self.reference, np.zeros(35), self.hands, grasp)
        start = time.thread_time()
        data.ctrl[b.actuator] = self.controller.torques(data, target)
        self.cpu_step.append(time.thread_time() - start)
        mujoco.mj_step(model, data)
        self.loop_wall += time.perf_counter() - wall
        self.loop_cpu += time.thread_time() - cpu
        info = self.controller.last_solve
        self.wall_step.append(info.step_time_s)
        self.wall_solve.append(info.solve_time_s)
        self.iterations.append(info.iterations)
        self.saturated += bool(info.saturated.any())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--sample", type=int, default=10)
    parser.add_argument(
        "--proxsuite-build",
        choices=[b.value for b in ProxsuiteBuild],
        default="portable",
        help="proxsuite build for the whole run (one per process: compare by running twice)",
    )
    args = parser.parse_args()
    proxqp_module(ProxsuiteBuild(args.proxsuite_build))
    robot = genhoi.Robot.g1()
    # the controller and the controller with main e50cf3b's numpy rows, in lockstep (one step of
    # each in turn: both see the same load), each in its own scene
    ours = Rollout(robot, StanceController, args.sample)
    previous = Rollout(robot, NumpyRowsStanceController)
    steps = round(args.seconds / TIMESTEP)
    for _ in range(steps):
        ours.step()
        previous.step()
    controller = ours.controller
    stored = ours.stored
    ms = 1e3

    def stats(values) -> str:
        values = np.asarray(values) * ms
        return f"median {np.median(values):.3f} ms (10th percentile {np.percentile(values, 10):.3f} ms)"

    print(f"stance QP, box hold {BOX_MASS:.0f} kg, {args.seconds:.1f} s at {TIMESTEP} s ({steps} steps)")
    print(
        f"  load average (1 min) {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; proxsuite build {loaded_build()}"
    )
    medians = {}
    for name, run in (("rows in the Rust core (StanceRows)", ours), ("previous numpy rows (main e50cf3b)", previous)):
        wall_build = np.subtract(run.wall_step, run.wall_solve)
        medians[name] = [float(np.median(v)) for v in (wall_build, run.wall_solve, run.wall_step, run.cpu_step)]
        print(f"  {name}:")
        print(f"    build (MuJoCo terms + grasp + rows + matrices)  wall {stats(wall_build)}")
        print(f"    solve (proxsuite dense, warm)                   wall {stats(run.wall_solve)}")
        print(f"    QP step (build + solve)                         wall {stats(run.wall_step)}")
        print(f"                                                    CPU  {stats(run.cpu_step)}")
        print(f"    hand-contact read (the caller's, apart)         wall {stats(run.wall_read)}")
        print(f"    QP step + contact read                          wall {stats(np.add(run.wall_step, run.wall_read))}")
        print(
            f"    rollout real-time factor {args.seconds / run.loop_wall:.2f}x wall,"
            f" {args.seconds / run.loop_cpu:.2f}x CPU time (controller + mj_step, one core)"
        )
        box = run.data.qpos[run.bindings.object_qpos[2]] - run.box_start
        print(
            f"    solver iterations median {np.median(run.iterations):.0f}; warm solves that failed and were"
            f" rebuilt {run.backend.reinitialisations}/{steps}; saturated steps {run.saturated}/{steps};"
            f" box moved {box:+.3f} m"
        )
    (build, solve, step, cpu), (build_0, solve_0, step_0, cpu_0) = medians.values()
    print(
        f"  ratio previous / core: build {build_0 / build:.2f}x, solve {solve_0 / solve:.2f}x,"
        f" step {step_0 / step:.2f}x wall, {cpu_0 / cpu:.2f}x CPU"
    )

    # (a) assembly: the core against the numpy reference, same problems
    qp = controller.qp
    reference_builder = NumpyReferenceBuilder(qp)
    gap = 0.0
    for problem in stored:
        ours = [np.array(v) for v in vars(qp.matrices(problem)).values()]
        theirs = vars(reference_builder.matrices(problem)).values()
        gap = max(gap, max(float(np.abs(a - b).max()) for a, b in zip(ours, theirs)))
    core_time = median_time(qp.matrices, stored)
    numpy_time = median_time(reference_builder.matrices, stored)
    print(f"assembly of {len(stored)} stored QPs ({qp.n} variables), CPU, best of 5 each:")
    print(f"  Rust core (genhoi._core)  median {core_time * 1e6:.1f} µs")
    print(f"  numpy reference builder   median {numpy_time * 1e6:.1f} µs  ratio {numpy_time / core_time:.2f}x the core")
    print(f"  max |difference| of H, g, A, b, C, l, u: {gap:.1e}")

    # (b) the solve with and without the torque rows first (fresh warm sequences)
    outcomes = {}
    for mode in TorqueLimitRows:
        sequence = InverseDynamicsQp(
            qp.nv, qp.nc, qp.friction, qp.min_normal_force, qp.ne, qp.weights, ProxsuiteBackend(),
            qp.nd, torque_limit_rows=mode,
        )  # fmt: skip
        solutions = [sequence.solve(problem) for problem in stored]
        outcomes[mode] = (
            float(np.median([s.solve_time_s for s in solutions])),
            np.array([s.acceleration for s in solutions]),
            sum(s.torque_rows for s in solutions),
        )
    always, first = outcomes[TorqueLimitRows.ALWAYS], outcomes[TorqueLimitRows.WHEN_EXCEEDED]
    print("solve of the stored QPs as warm proxsuite sequences, wall:")
    print(f"  torque rows always        median {always[0] * ms:.3f} ms")
    print(
        f"  torque rows when exceeded median {first[0] * ms:.3f} ms  ratio {always[0] / first[0]:.2f}x faster"
        f"  (full QP on {first[2]}/{len(stored)}; max |Δq̈| {np.abs(always[1] - first[1]).max():.1e})"
    )

    # (c) other solvers on the full matrices
    problems = [QpMatrices(*(np.array(v) for v in vars(qp.matrices(problem)).values())) for problem in stored]
    reference_time, reference_x = time_backend(ProxsuiteBackend(), problems)
    print(f"full QPs re-solved ({problems[0].H.shape[0]} variables), wall:")
    print(f"  proxsuite dense (warm sequence)   median {reference_time * ms:.3f} ms")
    import qpsolvers

    for solver in ("daqp", "quadprog"):
        if solver not in qpsolvers.available_solvers:
            print(f"  qpsolvers:{solver:<9} not installed (pip install {solver}): skipped")
            continue
        other_time, other_x = time_backend(QpsolversBackend(solver), problems)
        gap = np.nanmax(np.abs(other_x[:, : controller.nv] - reference_x[:, : controller.nv]))
        print(
            f"  qpsolvers:{solver:<9} (cold)       median {other_time * ms:.3f} ms"
            f"  ratio {other_time / reference_time:.2f}x proxsuite  (max |Δq̈| {gap:.1e})"
        )


if __name__ == "__main__":
    main()
