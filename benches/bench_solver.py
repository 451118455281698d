"""Times genhoi's terminal solve (paper eq. 10, bounded LM in Rust) against
``scipy.optimize.least_squares(method="trf")`` on the same problem in the same run, and the
re-targeting of a 150-frame trajectory (solve + tail smoothing); prints medians and ratios.
Issue 11: the terminal solve with the static-balance term on and off, the online re-solve
(``resolve_from_state``) and the contact-locked reference (``contact_locked_reference``, against
the same per-frame IK written for scipy's trf).

The scipy reference uses Pinocchio's FK inside its residual when ``import pinocchio`` works
(the fast Python reference a user would write), else genhoi's FK; its Jacobian is scipy's
default 2-point finite differences, its tolerances scipy's defaults.

    maturin develop --release && python benches/bench_solver.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

import genhoi

PARAMS = genhoi.TerminalParams()


CPU_TIMES: dict[str, float] = {}


def median_seconds(function, repeat: int, rounds: int = 7, label: str | None = None) -> float:
    """Median wall time per call over ``rounds`` rounds of ``repeat`` calls; the median CPU
    time of this thread is kept in ``CPU_TIMES[label]`` (robust to a loaded machine)."""
    function()
    samples, cpu = [], []
    for _ in range(rounds):
        start, start_cpu = time.perf_counter(), time.thread_time()
        for _ in range(repeat):
            function()
        samples.append((time.perf_counter() - start) / repeat)
        cpu.append((time.thread_time() - start_cpu) / repeat)
    if label:
        CPU_TIMES[label] = statistics.median(cpu)
    return statistics.median(samples)


def problem(robot: genhoi.Robot):
    """Reference terminal frame (standing, arms forward and apart) and targets 6 cm forward, 3 cm down,
    turned 0.1 rad about y."""
    qpos = robot.default_qpos()
    qpos[2] = 0.75
    qpos[7 + 14] = 0.2
    for shoulder, elbow in ((15, 18), (22, 25)):
        qpos[7 + shoulder] = -0.5
        qpos[7 + elbow] = 0.6
    qpos[7 + 16], qpos[7 + 23] = 0.3, -0.3  # shoulders rolled out: palms ~0.32 m apart
    targets = robot.hand_poses(qpos)
    turn = Rotation.from_euler("y", 0.1).as_matrix()
    for k in range(2):
        targets[k, :3, 3] += [0.06, 0.0, -0.03]
        targets[k, :3, :3] = turn @ targets[k, :3, :3]
    return qpos, targets


def make_hand_fk(robot: genhoi.Robot):
    """``qpos (36,) → (2, 4, 4)`` hand poses: Pinocchio if available, else genhoi."""
    try:
        import pinocchio as pin
    except ImportError:
        return robot.hand_poses, "genhoi FK"
    model = pin.buildModelFromUrdf(str(robot.urdf_path), pin.JointModelFreeFlyer())
    assert list(model.names[2:]) == list(robot.joint_names)
    data = model.createData()
    frames = [model.getFrameId(robot.spec.left_hand.link), model.getFrameId(robot.spec.right_hand.link)]
    offsets = [robot.spec.left_hand.link_from_frame, robot.spec.right_hand.link_from_frame]

    def hand_fk(qpos):
        q = qpos.copy()
        q[3:7] = qpos[[4, 5, 6, 3]]  # wxyz → xyzw
        pin.framesForwardKinematics(model, data, q)
        return np.stack([data.oMf[f].homogeneous @ o for f, o in zip(frames, offsets)])

    return hand_fk, "Pinocchio FK"


def scipy_terminal(robot, hand_fk, qpos_ref, targets):
    """Paper eq. 9–10 written for scipy (independent of genhoi's solver)."""
    h_ref = robot.state_from_qpos(qpos_ref)
    d = targets[1, :3, 3] - targets[0, :3, 3]
    d /= np.linalg.norm(d)
    goal = targets.copy()
    goal[0, :3, 3] += PARAMS.inward_bias * d
    goal[1, :3, 3] -= PARAMS.inward_bias * d
    limits = robot.joint_limits[robot.reduced_joint_indices]
    lower = np.array([-np.inf, -np.inf, PARAMS.z_min, -np.pi, max(0.0, limits[0, 0]), *limits[1:, 0]])
    upper = np.array([np.inf, np.inf, PARAMS.z_max, np.pi, min(0.58, limits[0, 1]), *limits[1:, 1]])
    (roll, pitch) = Rotation.from_quat(qpos_ref[3:7], scalar_first=True).as_euler("ZYX")[[2, 1]]
    joints = robot.reduced_joint_indices
    w_p, w_r, w_reg = np.sqrt(20.0), np.sqrt(5.0), np.sqrt(0.25)

    def residual(h):
        qpos = qpos_ref.copy()
        qpos[:3] = h[:3]
        qpos[3:7] = Rotation.from_euler("ZYX", [h[3], pitch, roll]).as_quat(scalar_first=True)
        qpos[7 + joints] = h[4:]
        poses = hand_fk(qpos)
        parts = []
        for pose, target in zip(poses, goal):
            parts.append(w_p * (pose[:3, 3] - target[:3, 3]))
            parts.append(w_r * Rotation.from_matrix(target[:3, :3].T @ pose[:3, :3]).as_rotvec())
        parts.append(w_reg * (h - h_ref))
        return np.concatenate(parts)

    return least_squares(residual, np.clip(h_ref, lower, upper), bounds=(lower, upper), method="trf")


def main() -> None:
    robot = genhoi.Robot.g1()
    qpos_ref, targets = problem(robot)
    hand_fk, fk_name = make_hand_fk(robot)
    assert np.allclose(hand_fk(qpos_ref), robot.hand_poses(qpos_ref), atol=1e-9)

    ours = genhoi.solve_terminal(robot, qpos_ref, targets)
    reference = scipy_terminal(robot, hand_fk, qpos_ref, targets)
    print(
        f"cost: genhoi {ours.cost:.12g} ({ours.iterations} iterations, {ours.status.value}), "
        f"scipy {reference.cost:.12g} ({reference.nfev} evaluations)"
    )

    genhoi_solve = median_seconds(lambda: genhoi.solve_terminal(robot, qpos_ref, targets), 2000, label="genhoi")
    scipy_solve = median_seconds(lambda: scipy_terminal(robot, hand_fk, qpos_ref, targets), 3, rounds=5, label="scipy")

    frames, key = 150, 120
    trajectory_qpos = np.repeat(qpos_ref[None], frames, axis=0)
    trajectory_qpos[:, 0] += 0.01 * np.minimum(np.arange(frames) - key, 0)
    trajectory = genhoi.Trajectory(trajectory_qpos, fps=30.0)
    world_from_object = np.eye(4)
    world_from_object[:3, 3] = [0.45, 0.0, 0.85]
    constraints = genhoi.TerminalConstraints.from_world(targets, world_from_object, key)
    moved = world_from_object.copy()
    moved[:3, 3] += [0.05, 0.05, -0.03]
    moved[:3, :3] = Rotation.from_euler("z", 0.2).as_matrix()
    retarget = median_seconds(lambda: genhoi.retarget(trajectory, key, constraints, moved), 500, label="retarget")
    smooth = median_seconds(lambda: genhoi.smooth_tail(trajectory_qpos, key, ours.qpos), 1000)
    similarity = median_seconds(
        lambda: genhoi.smooth_tail(trajectory_qpos, key, ours.qpos, root_path=genhoi.RootPath.SIMILARITY), 1000
    )
    poses = np.repeat(moved[None], 64, axis=0)
    poses[:, 0, 3] += np.linspace(-0.1, 0.1, 64)
    batch = median_seconds(lambda: genhoi.retarget_batch(trajectory, key, constraints, poses), 20)

    def scipy_retarget():
        solution = scipy_terminal(robot, hand_fk, qpos_ref, constraints.world_targets(moved))
        return robot.qpos_from_state(qpos_ref, solution.x)

    scipy_retarget_time = median_seconds(scipy_retarget, 3, rounds=5)

    print(f"{'operation':42s} {'genhoi':>12s} {'scipy trf + ' + fk_name:>26s} {'ratio':>9s}")
    print(
        f"{'solve_terminal (median)':42s} {genhoi_solve * 1e6:10.1f}µs {scipy_solve * 1e3:24.2f}ms "
        f"{scipy_solve / genhoi_solve:8.0f}×"
    )
    print(
        f"{'retarget 150 frames (solve + smoothing)':42s} {retarget * 1e6:10.1f}µs "
        f"{scipy_retarget_time * 1e3:24.2f}ms {scipy_retarget_time / retarget:8.0f}×  (scipy: solve only)"
    )
    print(f"{'smooth_tail 150 frames':42s} {smooth * 1e6:10.1f}µs")
    print(f"{'smooth_tail 150 frames, RootPath.SIMILARITY':42s} {similarity * 1e6:10.1f}µs")
    print(
        f"CPU time of this thread (medians): solve_terminal {CPU_TIMES['genhoi'] * 1e6:.1f}µs, scipy "
        f"{CPU_TIMES['scipy'] * 1e3:.2f}ms (ratio {CPU_TIMES['scipy'] / CPU_TIMES['genhoi']:.0f}×), retarget "
        f"{CPU_TIMES['retarget'] * 1e6:.1f}µs"
    )
    print(f"{'retarget_batch 64 poses × 150 frames':42s} {batch * 1e3:10.2f}ms  ({batch / 64 * 1e6:.1f}µs per pose)")
    issue_11(robot, hand_fk, qpos_ref, targets, genhoi_solve)


def scipy_locked(robot, hand_fk, qpos, key, locked_targets):
    """The contact lock's per-frame IK (waist pitch + arms, both palms, warm start and
    regularisation toward the previous frame) written for scipy's trf."""
    from genhoi.resolve import ContactLockSettings

    settings = ContactLockSettings()
    joints = 7 + robot.reduced_joint_indices
    limits = robot.joint_limits[robot.reduced_joint_indices]
    lower, upper = limits[:, 0].copy(), limits[:, 1].copy()
    lower[0], upper[0] = max(lower[0], 0.0), min(upper[0], 0.58)
    w_p, w_r, w_reg = (
        np.sqrt(settings.position_weight),
        np.sqrt(settings.rotation_weight),
        np.sqrt(settings.regularization),
    )
    out = qpos.copy()
    previous = qpos[key, joints]
    for k, t in enumerate(range(key, len(qpos))):
        frame = qpos[t].copy()
        goal = locked_targets[k]

        def residual(x, frame=frame, goal=goal, previous=previous):
            frame[joints] = x
            poses = hand_fk(frame)
            parts = []
            for pose, target in zip(poses, goal):
                parts.append(w_p * (pose[:3, 3] - target[:3, 3]))
                parts.append(w_r * Rotation.from_matrix(target[:3, :3].T @ pose[:3, :3]).as_rotvec())
            parts.append(w_reg * (x - previous))
            return np.concatenate(parts)

        start = np.clip(previous if t > key else frame[joints], lower, upper)
        previous = least_squares(residual, start, bounds=(lower, upper), method="trf").x
        out[t, joints] = previous
    return out


def issue_11(robot, hand_fk, qpos_ref, targets, paper_solve):
    """Balance on/off, the re-solve and the contact-locked reference."""
    from genhoi.optimize import Balance, PostContact, contact_locked_reference_with_result, resolve_from_state

    low_ref = robot.default_qpos()
    low_ref[2], low_ref[7:] = 0.75, 0.0
    low_ref[7 + 14] = 0.4
    low = np.tile(np.eye(4), (2, 1, 1))
    low[:, :3, 3] = [[0.45, 0.17, 0.3], [0.45, -0.17, 0.3]]  # low in front: leans past the toes with 15 kg
    rows = []
    for name, reference_qpos, goal, mass in (
        ("bench problem", qpos_ref, targets, 5.0),
        ("low reach", low_ref, low, 15.0),
    ):
        results = {}
        off = genhoi.TerminalParams(object_mass=mass)
        for label, params in (("off", off), ("inside", off.replace(balance=Balance.INSIDE))):
            solved = genhoi.solve_terminal(robot, reference_qpos, goal, params)
            tag = f"{name} {label}"
            seconds = median_seconds(
                lambda params=params, q=reference_qpos, g=goal: genhoi.solve_terminal(robot, q, g, params),
                500,
                label=tag,
            )
            results[label] = (seconds, solved, CPU_TIMES[tag])
        rows.append((f"{name} {mass:.0f} kg", results))
    frames, key = 150, 120
    trajectory_qpos = np.repeat(qpos_ref[None], frames, axis=0)
    trajectory_qpos[:, 0] += 0.01 * np.minimum(np.arange(frames) - key, 0)
    lift = np.clip((np.arange(frames) - key) / (frames - 1 - key), 0.0, 1.0)
    trajectory_qpos[:, 2] += 0.05 * lift
    trajectory_qpos[:, 7 + 15] -= 0.3 * lift
    trajectory_qpos[:, 7 + 22] -= 0.3 * lift
    trajectory_qpos[:, 7 + 16] += 0.15 * np.sin(3 * np.pi * lift)  # the recovered arms open and close
    trajectory_qpos[:, 7 + 23] -= 0.15 * np.sin(3 * np.pi * lift)
    contacts = genhoi.solve_terminal(robot, trajectory_qpos[key], targets).targets  # reachable, biased
    d = contacts[1, :3, 3] - contacts[0, :3, 3]
    d /= np.linalg.norm(d)
    contacts[0, :3, 3] -= 0.06 * d
    contacts[1, :3, 3] += 0.06 * d  # un-biased again
    measured = trajectory_qpos[100].copy()
    measured[:2] += [0.07, -0.05]
    resolve_offset = median_seconds(
        lambda: resolve_from_state(robot, trajectory_qpos, 30.0, key, 100.0, measured, contacts,
                                   post_contact=PostContact.OFFSET), 200, label="resolve offset"
    )  # fmt: skip
    resolve_locked = median_seconds(
        lambda: resolve_from_state(robot, trajectory_qpos, 30.0, key, 100.0, measured, contacts),
        50,
        label="resolve locked",
    )
    locked = contact_locked_reference_with_result(robot, trajectory_qpos, 30.0, key, contacts)
    lock = median_seconds(
        lambda: contact_locked_reference_with_result(robot, trajectory_qpos, 30.0, key, contacts), 50, label="lock"
    )
    reference = scipy_locked(robot, hand_fk, trajectory_qpos, key, locked.targets)
    scipy_lock = median_seconds(
        lambda: scipy_locked(robot, hand_fk, trajectory_qpos, key, locked.targets), 1, rounds=3, label="scipy lock"
    )
    reached = np.linalg.norm(
        np.array([robot.hand_poses(q)[:, :3, 3] for q in reference[key:]]) - locked.targets[:, :, :3, 3], axis=2
    )
    print()
    print("issue 11 (balance, re-solve, contact lock):")
    for name, results in rows:
        for label, (seconds, solved, cpu) in results.items():
            errors = np.round(solved.position_errors * 100, 1)
            print(
                f"  solve_terminal {name:19s} balance {label:6s} {seconds * 1e6:7.1f}µs (CPU {cpu * 1e6:6.1f}µs, "
                f"{cpu / CPU_TIMES['genhoi']:4.1f}× the paper's solve)  CoM to support edge "
                f"{solved.support_distance * 100:+5.1f} cm, hand errors {errors} cm, {solved.iterations} iterations"
            )
    print(
        f"  {'resolve_from_state 150 frames, offset':46s} {resolve_offset * 1e6:9.1f}µs "
        f"(CPU {CPU_TIMES['resolve offset'] * 1e6:.1f}µs)"
    )
    print(
        f"  {'resolve_from_state 150 frames, contact-locked':46s} {resolve_locked * 1e3:9.2f}ms "
        f"(CPU {CPU_TIMES['resolve locked'] * 1e3:.2f}ms)"
    )
    cpu_ratio = CPU_TIMES["scipy lock"] / CPU_TIMES["lock"]
    print(
        f"  {'contact_locked_reference 30 frames':46s} {lock * 1e3:9.2f}ms (CPU {CPU_TIMES['lock'] * 1e3:.2f}ms)  "
        f"scipy trf per frame {scipy_lock * 1e3:8.1f}ms  ratio {scipy_lock / lock:5.0f}×  (CPU {cpu_ratio:.0f}×)"
    )
    print(
        f"  palm errors: genhoi max {locked.position_errors.max() * 1e3:.2f} mm, scipy max {reached.max() * 1e3:.2f} mm"
    )


if __name__ == "__main__":
    main()
