"""Terminal problem, tail smoothing and re-targeting against independent oracles: the
residual of paper eq. 9 written here with numpy + genhoi FK and minimised by scipy's
``least_squares(method="trf")``, the Appendix-C formula, and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

import genhoi
from genhoi import TerminalConstraints, TerminalParams, Trajectory, smooth_tail, solve_terminal
from genhoi.optimize import Reach

PARAMS = TerminalParams()


@pytest.fixture(scope="module")
def robot():
    return genhoi.Robot.g1()


def reference_pose(robot, rng):
    """A standing posture with random arms (hands in front) and waist pitch in the box."""
    qpos = robot.default_qpos()
    qpos[:2] = rng.uniform(-0.5, 0.5, 2)
    qpos[2] = rng.uniform(0.65, 0.78)
    yaw = rng.uniform(-3.0, 3.0)
    qpos[3:7] = Rotation.from_euler("ZYX", [yaw, rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05)]).as_quat(
        scalar_first=True
    )
    limits = robot.joint_limits
    for j in range(12, 29):
        qpos[7 + j] = np.clip(rng.normal(0.0, 0.25), limits[j, 0], limits[j, 1])
    qpos[7 + 14] = rng.uniform(0.05, 0.5)
    qpos[7 + 15] = qpos[7 + 22] = -0.5  # shoulders forward
    qpos[7 + 18] = qpos[7 + 25] = 0.6  # elbows bent
    return qpos


def random_problem(robot, rng):
    """A reference and world targets from a perturbed posture (hands ≥ 0.25 m apart)."""
    while True:
        qpos_ref = reference_pose(robot, rng)
        goal = qpos_ref.copy()
        goal[:3] += rng.normal(0.0, 0.05, 3)
        limits = robot.joint_limits
        for j in range(14, 29):
            goal[7 + j] = np.clip(goal[7 + j] + rng.normal(0.0, 0.2), limits[j, 0], limits[j, 1])
        targets = robot.hand_poses(goal)
        targets[:, :3, 3] += rng.normal(0.0, 0.02, (2, 3))
        if np.linalg.norm(targets[0, :3, 3] - targets[1, :3, 3]) > 0.25:
            return qpos_ref, targets


# -- an independent implementation of eq. 6–10 ---------------------------------------------


def box(robot, params=PARAMS):
    limits = robot.joint_limits[robot.reduced_joint_indices]
    lower = np.array([-np.inf, -np.inf, params.z_min, params.yaw_min, 0.0, *limits[1:, 0]])
    upper = np.array([np.inf, np.inf, params.z_max, params.yaw_max, 0.0, *limits[1:, 1]])
    lower[4] = max(params.waist_pitch_min, limits[0, 0])
    upper[4] = min(params.waist_pitch_max, limits[0, 1])
    return lower, upper


def biased(targets, delta):
    d = targets[1, :3, 3] - targets[0, :3, 3]
    d /= np.linalg.norm(d)
    out = targets.copy()
    out[0, :3, 3] += delta * d
    out[1, :3, 3] -= delta * d
    return out


def residual(robot, qpos_ref, targets, h, params=PARAMS):
    """Eq. 9 with Log from scipy's rotation vectors."""
    h_ref = robot.state_from_qpos(qpos_ref)
    poses = robot.hand_poses(robot.qpos_from_state(qpos_ref, h))
    goal = biased(targets, params.inward_bias)
    weights = [
        (params.left_position_weight, params.left_rotation_weight),
        (params.right_position_weight, params.right_rotation_weight),
    ]
    parts = []
    for pose, target, (w_p, w_r) in zip(poses, goal, weights):
        parts.append(np.sqrt(w_p) * (pose[:3, 3] - target[:3, 3]))
        parts.append(np.sqrt(w_r) * Rotation.from_matrix(target[:3, :3].T @ pose[:3, :3]).as_rotvec())
    parts.append(np.sqrt(params.regularization) * (h - h_ref))
    return np.concatenate(parts)


def scipy_solve(robot, qpos_ref, targets, params=PARAMS):
    lower, upper = box(robot, params)
    h0 = np.clip(robot.state_from_qpos(qpos_ref), lower, upper)
    return least_squares(
        lambda h: residual(robot, qpos_ref, targets, h, params),
        h0,
        bounds=(lower, upper),
        method="trf",
        ftol=1e-15,
        xtol=1e-15,
        gtol=1e-15,
        max_nfev=400,
    )


# -- terminal problem ---------------------------------------------------------------------


def test_params_defaults_are_the_papers():
    p = TerminalParams()
    assert (p.left_position_weight, p.right_position_weight) == (20.0, 20.0)
    assert (p.left_rotation_weight, p.right_rotation_weight) == (5.0, 5.0)
    assert p.regularization == 0.25 and p.inward_bias == 0.06
    assert (p.z_min, p.z_max) == (0.3, 0.8)
    assert (p.waist_pitch_min, p.waist_pitch_max) == (0.0, 0.58)
    assert (p.yaw_min, p.yaw_max) == (-np.pi, np.pi)


def test_params_cross_by_field_name_with_the_cores_defaults(robot):
    """One source of defaults: the dataclass's are the core's; every field crosses by name."""
    import dataclasses

    from genhoi import _core

    core = _core.TerminalParams().fields()
    assert [f.name for f in dataclasses.fields(TerminalParams)] == list(core)
    assert dataclasses.asdict(TerminalParams()) == core
    changed = TerminalParams().replace(inward_bias=0.02, max_iterations=7, z_max=0.7)
    assert changed.as_core().fields() == {**core, "inward_bias": 0.02, "max_iterations": 7, "z_max": 0.7}
    with pytest.raises(genhoi.InvalidInputError):
        _core.TerminalParams(no_such_field=1.0)
    rng = np.random.default_rng(0)
    qpos_ref, targets = random_problem(robot, rng)
    for bad in ({"max_iterations": 0}, {"regularization": -1.0}, {"cost_tolerance": np.nan}, {"z_min": 0.9}):
        with pytest.raises(genhoi.InvalidInputError):
            solve_terminal(robot, qpos_ref, targets, TerminalParams(**bad))
    capped = solve_terminal(robot, qpos_ref, targets, TerminalParams(max_iterations=1))
    assert capped.iterations == 1


@pytest.mark.parametrize("seed", range(12))
def test_cost_not_above_scipy_trf_and_feasible(robot, seed):
    rng = np.random.default_rng(seed)
    qpos_ref, targets = random_problem(robot, rng)
    result = solve_terminal(robot, qpos_ref, targets)
    reference = scipy_solve(robot, qpos_ref, targets)
    assert result.cost <= reference.cost * (1 + 1e-9), (result.cost, reference.cost)
    # The reported cost is the independent residual's.
    r = residual(robot, qpos_ref, targets, result.state)
    assert 0.5 * r @ r == pytest.approx(result.cost, rel=1e-9, abs=1e-14)
    lower, upper = box(robot)
    assert np.all(result.state >= lower) and np.all(result.state <= upper)
    assert result.status.converged
    assert np.allclose(robot.state_from_qpos(result.qpos), result.state, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_projected_gradient_vanishes(robot, seed):
    """First-order optimality on the box, with the gradient Jᵀr from central differences of
    the independent residual."""
    rng = np.random.default_rng(50 + seed)
    qpos_ref, targets = random_problem(robot, rng)
    result = solve_terminal(robot, qpos_ref, targets)
    h = result.state
    r = residual(robot, qpos_ref, targets, h)
    step = 1e-6
    jacobian = np.empty((len(r), len(h)))
    for k in range(len(h)):
        e = np.zeros(len(h))
        e[k] = step
        jacobian[:, k] = (residual(robot, qpos_ref, targets, h + e) - residual(robot, qpos_ref, targets, h - e)) / (
            2 * step
        )
    gradient = jacobian.T @ r
    lower, upper = box(robot)
    projected = h - np.clip(h - gradient, lower, upper)
    assert np.max(np.abs(projected)) < 1e-6


def test_active_bounds_are_reported(robot):
    rng = np.random.default_rng(7)
    qpos_ref, targets = random_problem(robot, rng)
    targets[:, 2, 3] += 0.6  # far above: the root rises to z_max
    result = solve_terminal(robot, qpos_ref, targets)
    names = {b.name: b.side for b in result.active_bounds}
    assert names.get("z") == "upper"
    assert result.state[2] == PARAMS.z_max
    reference = scipy_solve(robot, qpos_ref, targets)
    assert result.cost <= reference.cost * (1 + 1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_reachable_targets_met_without_regularization(robot, seed):
    rng = np.random.default_rng(200 + seed)
    qpos_ref = reference_pose(robot, rng)
    goal = qpos_ref.copy()
    goal[:2] += rng.normal(0.0, 0.05, 2)
    for j in range(15, 29):
        goal[7 + j] += rng.normal(0.0, 0.1)
    goal[7:] = np.clip(goal[7:], robot.joint_limits[:, 0], robot.joint_limits[:, 1])
    targets = robot.hand_poses(goal)
    params = TerminalParams(regularization=1e-12, inward_bias=0.0)
    result = solve_terminal(robot, qpos_ref, targets, params)
    assert result.reached
    assert np.all(result.position_errors < 1e-3)
    assert np.all(result.rotation_errors < 1e-3)
    poses = robot.hand_poses(result.qpos)
    assert np.all(np.linalg.norm(poses[:, :3, 3] - targets[:, :3, 3], axis=1) < 1e-3)


def test_inward_bias_is_applied(robot):
    rng = np.random.default_rng(3)
    qpos_ref, targets = random_problem(robot, rng)
    result = solve_terminal(robot, qpos_ref, targets)
    assert np.allclose(result.targets, biased(targets, 0.06), atol=1e-12)


def test_degenerate_inputs_raise_or_flag(robot):
    rng = np.random.default_rng(4)
    qpos_ref, targets = random_problem(robot, rng)
    coincident = np.stack([targets[0], targets[0]])
    with pytest.raises(genhoi.InvalidInputError):
        solve_terminal(robot, qpos_ref, coincident)
    nan = targets.copy()
    nan[0, 0, 3] = np.nan
    with pytest.raises(genhoi.NonFiniteError):
        solve_terminal(robot, qpos_ref, nan)
    with pytest.raises(genhoi.NonFiniteError):
        bad = qpos_ref.copy()
        bad[10] = np.inf
        solve_terminal(robot, bad, targets)
    with pytest.raises(genhoi.ShapeError):
        solve_terminal(robot, qpos_ref, targets[:1])
    skewed = targets.copy()
    skewed[0, :3, :3] *= 1.5
    with pytest.raises(genhoi.InvalidInputError):
        solve_terminal(robot, qpos_ref, skewed)
    with pytest.raises(genhoi.InvalidInputError):
        solve_terminal(robot, qpos_ref, targets, TerminalParams(waist_pitch_min=2.0, waist_pitch_max=3.0))
    far = targets.copy()
    far[:, 2, 3] += 3.0  # x, y are free, but z is bounded: 3 m up is out of reach
    result = solve_terminal(robot, qpos_ref, far)
    assert result.reach is Reach.OUT_OF_REACH and not result.reached


# -- smoothing ----------------------------------------------------------------------------


def raw_trajectory(robot, rng, frames=150):
    """A smooth walking-and-reaching-like trajectory inside the box."""
    t = np.arange(frames) / 30.0
    base = reference_pose(robot, rng)
    qpos = np.repeat(base[None], frames, axis=0)
    qpos[:, 0] += 0.3 * t
    yaw = 0.4 * np.sin(0.5 * t) + 3.0  # crosses ±π: exercises the wrap
    qpos[:, 3:7] = Rotation.from_euler("ZYX", np.stack([yaw, 0 * t, 0 * t], 1)).as_quat(scalar_first=True)
    qpos[:, 7 + 14] = 0.2 + 0.1 * np.sin(t)
    qpos[:, 7 + 15 : 7 + 29] += 0.1 * np.sin(t)[:, None]
    return qpos


def appendix_formula(robot, qpos, key, qpos_opt, window, params=PARAMS):
    """Appendix C written out directly (with the documented extensions)."""
    out = qpos.copy()
    h = np.array([robot.state_from_qpos(q) for q in qpos])
    delta = robot.state_from_qpos(qpos_opt) - h[key]
    delta[3] = (delta[3] + np.pi) % (2 * np.pi) - np.pi
    start = max(0, key - window + 1)
    lower, upper = box(robot, params)
    for i in range(start, len(qpos)):
        if i >= key:
            alpha = 1.0
        else:
            s = (i - start) / (key - start)
            alpha = 10 * s**3 - 15 * s**4 + 6 * s**5
        new = h[i] + alpha * delta
        new[3] = (new[3] + np.pi) % (2 * np.pi) - np.pi
        keep = np.arange(len(new)) != 3
        new[keep] = np.clip(new[keep], lower[keep], upper[keep])
        out[i] = robot.qpos_from_state(qpos[i], new)
    return out


@pytest.mark.parametrize("key", [120, 149, 40, 0])
def test_smoothing_equals_the_appendix_formula(robot, key):
    rng = np.random.default_rng(11)
    qpos = raw_trajectory(robot, rng)
    qpos_ref, targets = qpos[key], robot.hand_poses(qpos[key])
    targets[:, 0, 3] += 0.04
    targets[:, 2, 3] -= 0.03
    optimum = solve_terminal(robot, qpos_ref, targets)
    out = smooth_tail(qpos, key, optimum.qpos, 90)
    assert out.shape == qpos.shape
    expected = appendix_formula(robot, qpos, key, optimum.qpos, 90)
    assert np.max(np.abs(out - expected)) < 1e-12
    start = max(0, key - 89)
    assert np.array_equal(out[:start], qpos[:start])
    assert np.allclose(robot.state_from_qpos(out[key]), optimum.state, atol=1e-12)


def test_core_smoothing_reads_fortran_ordered_and_strided_trajectories(robot):
    """The binding reads any memory order row-major (a Fortran-ordered array used to reach the core in
    column-major order): the same result as the C-ordered trajectory, bit for bit."""
    rng = np.random.default_rng(11)
    qpos = raw_trajectory(robot, rng)
    targets = robot.hand_poses(qpos[120])
    targets[:, 0, 3] += 0.04
    optimum = solve_terminal(robot, qpos[120], targets).qpos
    params = TerminalParams().as_core()
    expected = genhoi._core.smooth_tail(robot._core, qpos, 120, optimum, 90, params, "offset")
    wide = np.zeros((len(qpos), 2 * qpos.shape[1]))
    wide[:, ::2] = qpos
    for layout in (np.asfortranarray(qpos), wide[:, ::2]):
        np.testing.assert_array_equal(
            genhoi._core.smooth_tail(robot._core, layout, 120, optimum, 90, params, "offset"), expected
        )
    np.testing.assert_array_equal(smooth_tail(qpos, 120, optimum, 90), expected)


def test_smoothing_is_c2_at_the_window_start(robot):
    rng = np.random.default_rng(12)
    qpos = raw_trajectory(robot, rng)
    key = 120
    optimum_state = robot.state_from_qpos(qpos[key])
    optimum_state[4:] += 0.08
    optimum = robot.qpos_from_state(qpos[key], optimum_state)
    out = smooth_tail(qpos, key, optimum, 90)
    joints = [robot.joint_names.index(n) for n in robot.spec.left_arm_joints]
    blend = out[:, 7 + np.array(joints)] - qpos[:, 7 + np.array(joints)]  # = α_i Δh
    start = key - 89
    # Velocity and acceleration of the blend at the window start: α(s) ~ 10 s³, so the first
    # differences are O(1/K³) of Δh and the second differences O(1/K³) too.
    velocity = np.diff(blend, axis=0)
    acceleration = np.diff(blend, 2, axis=0)
    assert np.all(blend[: start + 1] == 0)
    # α(2/89) = 80/89³ bounds both (a C¹-only blend would give O(1/89²), a linear one O(1/89)).
    scale = 0.08 * 80 / 89**3
    assert np.max(np.abs(velocity[start : start + 2])) <= scale
    assert np.max(np.abs(acceleration[start - 1 : start + 1])) <= scale


def test_similarity_root_path_rescales_the_walk(robot):
    """RootPath.SIMILARITY against its closed form: a walk ``p₀ + c_t u`` (monotone progress
    ``c_t`` that arrives before the key frame) corrected to end at ``p₀ + v`` becomes ``p₀ + c_t v``
    on every frame; the rest of the state is the appendix blend; the offset blend overshoots."""
    from genhoi.optimize import RootPath

    rng = np.random.default_rng(13)
    qpos = raw_trajectory(robot, rng)
    frames, key = len(qpos), 120
    progress = np.minimum(np.arange(frames) / 80.0, 1.0) ** 2
    start, walk = np.array([0.1, 0.2]), np.array([1.9, -0.4])
    qpos[:, :2] = start + progress[:, None] * walk
    state = robot.state_from_qpos(qpos[key])
    corrected = np.array([1.5, -0.1])  # 20 % shorter and turned: the monocular scale error undone
    state[:2] = start + corrected
    state[5:] += 0.05
    optimum = robot.qpos_from_state(qpos[key], state)
    out = smooth_tail(qpos, key, optimum, 90, root_path=RootPath.SIMILARITY)
    np.testing.assert_allclose(out[:, :2], start + progress[:, None] * corrected, atol=1e-12)
    appendix = appendix_formula(robot, qpos, key, optimum, 90)
    np.testing.assert_allclose(out[:, 2:], appendix[:, 2:], atol=1e-12)
    along = (out[:, :2] - start) @ corrected / np.linalg.norm(corrected)
    assert along.max() <= np.linalg.norm(corrected) + 1e-12  # never past the optimum
    offset = smooth_tail(qpos, key, optimum, 90, root_path=RootPath.OFFSET)
    assert ((offset[:, :2] - start) @ corrected / np.linalg.norm(corrected)).max() > np.linalg.norm(corrected) + 0.05
    # a robot that does not walk: the similarity is undefined, the offset blend is used
    standing = qpos.copy()
    standing[:, :2] = start
    np.testing.assert_array_equal(
        smooth_tail(standing, key, optimum, 90, root_path=RootPath.SIMILARITY),
        smooth_tail(standing, key, optimum, 90, root_path=RootPath.OFFSET),
    )
    with pytest.raises(ValueError):
        smooth_tail(qpos, key, optimum, 90, root_path="sideways")


def test_smoothing_rejects_bad_input(robot):
    qpos = raw_trajectory(robot, np.random.default_rng(1), frames=20)
    with pytest.raises(genhoi.InvalidInputError):
        smooth_tail(qpos, 20, qpos[0])
    with pytest.raises(genhoi.ShapeError):
        smooth_tail(qpos[:, :30], 5, qpos[0])
    with pytest.raises(genhoi.InvalidInputError):
        smooth_tail(qpos, 5, qpos[0], window=0)


# -- re-targeting -------------------------------------------------------------------------


def test_retarget_moves_the_hands_with_the_object(robot):
    rng = np.random.default_rng(21)
    qpos = raw_trajectory(robot, rng)
    key = 120
    trajectory = Trajectory(qpos, fps=30.0)
    world_from_object = np.eye(4)
    world_from_object[:3, 3] = robot.hand_poses(qpos[key])[:, :3, 3].mean(axis=0)
    hands = robot.hand_poses(qpos[key])
    constraints = TerminalConstraints.from_world(hands, world_from_object, key)
    params = TerminalParams(inward_bias=0.0)
    moved = world_from_object.copy()
    moved[:3, :3] = Rotation.from_euler("z", 0.15).as_matrix()
    moved[:3, 3] += [0.06, -0.04, 0.03]
    result = genhoi.retarget_with_result(trajectory, None, constraints, moved, params=params)
    assert result.terminal.reached
    new_hands = robot.hand_poses(result.trajectory.qpos[key])
    expected = constraints.world_targets(moved)
    assert np.all(np.linalg.norm(new_hands[:, :3, 3] - expected[:, :3, 3], axis=1) < 0.02)
    original = np.linalg.norm(hands[:, :3, 3] - expected[:, :3, 3], axis=1)
    assert np.all(original > 0.05)
    # Equivalent to solving and smoothing by hand.
    direct = solve_terminal(robot, qpos[key], expected, params)
    assert np.allclose(result.trajectory.qpos, smooth_tail(qpos, key, direct.qpos, params=params), atol=1e-12)
    # The batch agrees with single calls.
    poses = np.stack([world_from_object, moved])
    batch = genhoi.retarget_batch(trajectory, key, constraints, poses, params=params)
    assert len(batch) == 2
    assert np.array_equal(batch[1].trajectory.qpos, result.trajectory.qpos)
    single = genhoi.retarget(trajectory, key, constraints, world_from_object, params=params)
    assert np.array_equal(batch[0].trajectory.qpos, single.qpos)


def test_constraints_validate_shapes():
    with pytest.raises(genhoi.ShapeError):
        TerminalConstraints(np.zeros((1, 4, 4)), 3)
    with pytest.raises(genhoi.InvalidInputError):
        TerminalConstraints(np.tile(np.eye(4), (2, 1, 1)), -1)


@pytest.mark.parametrize("key", [20, 1])
def test_retarget_with_the_key_frame_before_the_window_length(robot, key):
    """Contact 0.67 s (or one frame) into the motion, shorter than the 3 s window: re-targeting blends over the
    frames 0 … key only (the appendix formula with the clamped window), the first frame stays as recorded."""
    rng = np.random.default_rng(13)
    qpos = raw_trajectory(robot, rng)
    motion = Trajectory(qpos, 30.0)
    world_from_object = np.eye(4)
    world_from_object[:3, 3] = qpos[key, :3] + [0.4, 0.0, 0.0]
    constraints = TerminalConstraints.from_world(robot.hand_poses(qpos[key]), world_from_object, key)
    moved = world_from_object.copy()
    moved[:3, 3] += [0.05, 0.08, 0.0]
    result = genhoi.retarget_with_result(motion, key, constraints, moved, robot=robot, window=90)
    expected = appendix_formula(robot, qpos, key, result.terminal.qpos, 90)
    assert np.max(np.abs(result.trajectory.qpos - expected)) < 1e-12
    np.testing.assert_array_equal(result.trajectory.qpos[0], qpos[0])
    difference = robot.state_from_qpos(result.trajectory.qpos[key]) - result.terminal.state
    difference[3] = (difference[3] + np.pi) % (2 * np.pi) - np.pi  # yaw near ±π
    assert np.max(np.abs(difference)) < 1e-12
