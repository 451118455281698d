"""Centre of mass, its Jacobian, the support polygon and the balance term of the terminal
problem (issue 11 item 6) against MuJoCo's own quantities (``subtree_com``, site and geom
positions), scipy's convex hull and central differences."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

import genhoi
from genhoi.balance import center_of_mass, support_distance, support_polygon
from genhoi.optimize import Balance, TerminalParams, solve_terminal


@pytest.fixture(scope="module")
def robot():
    return genhoi.Robot.g1()


def compile_with_floor(spec):
    if spec.geom("floor") is None:
        spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    return spec.compile()


@pytest.fixture(scope="module")
def mjcf(robot):
    """The vendored MJCF (what the simulation runs)."""
    model = compile_with_floor(mujoco.MjSpec.from_file(str(robot.mjcf_path)))
    return model, mujoco.MjData(model)


@pytest.fixture(scope="module")
def urdf_in_mujoco(robot):
    """MuJoCo's own import of the URDF the core reads, with a free joint on the pelvis."""
    spec = mujoco.MjSpec.from_file(str(robot.urdf_path))
    spec.compiler.discardvisual = True
    spec.body("pelvis").add_freejoint()
    model = spec.compile()
    return model, mujoco.MjData(model)


def random_qpos(robot, rng):
    qpos = robot.default_qpos()
    qpos[:3] = rng.uniform(-1.0, 1.0, 3)
    quaternion = rng.normal(size=4)
    qpos[3:7] = quaternion / np.linalg.norm(quaternion)
    limits = robot.joint_limits
    qpos[7:] = rng.uniform(limits[:, 0], limits[:, 1])
    return qpos


def mujoco_com(robot, model, data, qpos, object_mass=0.0):
    """MuJoCo's subtree CoM of the pelvis (+ a point mass at the midpoint of the palm-contact sites)."""
    addresses = [model.jnt_qposadr[model.joint(name).id] for name in robot.joint_names]
    data.qpos[:7] = qpos[:7]
    data.qpos[addresses] = qpos[7:]
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    pelvis = model.body("pelvis").id
    com = data.subtree_com[pelvis].copy()
    if object_mass:
        sites = [robot.spec.left_hand.mjcf_site, robot.spec.right_hand.mjcf_site]
        point = np.mean([data.site(s).xpos for s in sites], axis=0)
        mass = model.body_subtreemass[pelvis]
        com = (mass * com + object_mass * point) / (mass + object_mass)
    return com


def test_com_matches_mujocos_subtree_com(robot, urdf_in_mujoco, mjcf):
    rng = np.random.default_rng(1)
    for _ in range(10):
        qpos = random_qpos(robot, rng)
        com, _ = center_of_mass(robot, qpos)
        # Same inertials (MuJoCo's import of the URDF): equal to rounding.
        np.testing.assert_allclose(com, mujoco_com(robot, *urdf_in_mujoco, qpos), rtol=0, atol=1e-9)
        # The vendored MJCF merges the URDF's fixed links (head, logo, rubber hands, ...) into
        # their parents with inertials rounded to ~6 digits (total mass differs by 2e-8 kg):
        # equal to that rounding.
        np.testing.assert_allclose(com, mujoco_com(robot, *mjcf, qpos), rtol=0, atol=2e-6)


def test_com_with_a_held_mass_matches_mujoco(robot, mjcf):
    rng = np.random.default_rng(2)
    for mass in (1.0, 5.0, 15.0):
        qpos = random_qpos(robot, rng)
        com, _ = center_of_mass(robot, qpos, object_mass=mass)
        np.testing.assert_allclose(com, mujoco_com(robot, *mjcf, qpos, object_mass=mass), rtol=0, atol=2e-6)


def euler_coordinates(qpos):
    from scipy.spatial.transform import Rotation

    yaw, pitch, roll = Rotation.from_quat(qpos[3:7], scalar_first=True).as_euler("ZYX")
    return np.concatenate([qpos[:3], [roll, pitch, yaw], qpos[7:]])


def from_coordinates(c):
    from scipy.spatial.transform import Rotation

    quaternion = Rotation.from_euler("ZYX", [c[5], c[4], c[3]]).as_quat(scalar_first=True)
    return np.concatenate([c[:3], quaternion, c[6:]])


@pytest.mark.parametrize("object_mass", [0.0, 6.0])
def test_com_jacobian_matches_central_differences(robot, object_mass):
    rng = np.random.default_rng(3)
    dofs = ["root_x", "root_y", "root_z", "root_roll", "root_pitch", "root_yaw", *robot.joint_names]
    for _ in range(3):
        qpos = random_qpos(robot, rng)
        qpos[3:7] = from_coordinates(np.r_[0, 0, 0, rng.uniform(-0.4, 0.4, 2), rng.uniform(-3, 3), 0 * qpos[7:]])[3:7]
        _, jacobian = center_of_mass(robot, qpos, object_mass, dofs)
        c = euler_coordinates(qpos)
        step = 1e-6
        for k in range(len(c)):
            e = np.zeros(len(c))
            e[k] = step
            plus = center_of_mass(robot, from_coordinates(c + e), object_mass)[0]
            minus = center_of_mass(robot, from_coordinates(c - e), object_mass)[0]
            np.testing.assert_allclose(jacobian[:, k], (plus - minus) / (2 * step), atol=1e-8, err_msg=dofs[k])
        # The reduced-state Jacobian (the default) against differences of qpos_from_state.
        _, reduced = center_of_mass(robot, qpos, object_mass)
        h = robot.state_from_qpos(qpos)
        for k in range(len(h)):
            e = np.zeros(len(h))
            e[k] = step
            plus = center_of_mass(robot, robot.qpos_from_state(qpos, h + e), object_mass)[0]
            minus = center_of_mass(robot, robot.qpos_from_state(qpos, h - e), object_mass)[0]
            np.testing.assert_allclose(reduced[:, k], (plus - minus) / (2 * step), atol=1e-8)


def mujoco_feet_hull(robot, model, data, qpos):
    """Ground-plane hull of the sole points of MuJoCo's foot collision capsules: their axes' end
    points moved by the radius along the foot's −z (the capsules' bottom)."""
    addresses = [model.jnt_qposadr[model.joint(name).id] for name in robot.joint_names]
    data.qpos[:7] = qpos[:7]
    data.qpos[addresses] = qpos[7:]
    mujoco.mj_kinematics(model, data)
    points = []
    for side in ("left", "right"):
        for k in range(1, 8):
            geom = data.geom(f"{side}_foot{k}_collision")
            radius, half = model.geom(f"{side}_foot{k}_collision").size[:2]
            axis = geom.xmat.reshape(3, 3)[:, 2]
            down = -data.body(f"{side}_ankle_roll_link").xmat.reshape(3, 3)[:, 2]
            points += [geom.xpos + half * axis + radius * down, geom.xpos - half * axis + radius * down]
    points = np.array(points)[:, :2]
    return points[ConvexHull(points).vertices]


def hull_signed_distance(polygon, point):
    """Signed distance to a convex polygon: max facet offset inside, Euclidean distance outside."""
    hull = ConvexHull(polygon)
    offsets = hull.equations[:, :2] @ point + hull.equations[:, 2]
    if np.all(offsets <= 0):
        return offsets.max()
    best = np.inf
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0)):
        t = np.clip((point - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        best = min(best, np.linalg.norm(point - (a + t * (b - a))))
    return best


def test_support_polygon_is_mujocos_feet(robot, mjcf):
    rng = np.random.default_rng(4)
    for _ in range(5):
        qpos = robot.default_qpos()
        qpos[:2] = rng.uniform(-1, 1, 2)
        qpos[3:7] = from_coordinates(np.r_[0, 0, 0, 0, 0, rng.uniform(-3, 3), 0 * qpos[7:]])[3:7]
        qpos[7 + np.array([1, 7])] = rng.uniform(-0.2, 0.2, 2)  # hip rolls: feet apart or together
        polygon = support_polygon(robot, qpos)
        expected = mujoco_feet_hull(robot, *mjcf, qpos)
        assert len(polygon) == len(expected)
        # Same vertex set (counter-clockwise, any start), to 1.1 mm: the sole octagon is symmetric
        # with one capsule radius, while the MJCF skews the left foot's inner front capsule by 1 mm
        # and gives the right foot's ±0.018 capsules a radius of 8 mm (their bottom 2 mm higher).
        start = int(np.argmin(np.linalg.norm(expected - polygon[0], axis=1)))
        np.testing.assert_allclose(np.roll(expected, -start, axis=0), polygon, atol=1.1e-3)
        for mass in (0.0, 8.0):
            com = center_of_mass(robot, qpos, mass)[0][:2]
            assert support_distance(robot, qpos, mass) == pytest.approx(hull_signed_distance(expected, com), abs=1.1e-3)
            assert support_distance(robot, qpos, mass) == pytest.approx(hull_signed_distance(polygon, com), abs=1e-12)


def low_reach(x=0.45, z=0.3):
    """A reference standing with the waist pitched and targets low in front."""
    robot = genhoi.Robot.g1()
    qpos = robot.default_qpos()
    qpos[2] = 0.75
    qpos[7:] = 0.0
    qpos[7 + 14] = 0.4
    targets = np.tile(np.eye(4), (2, 1, 1))
    targets[:, :3, 3] = [[x, 0.17, z], [x, -0.17, z]]
    return qpos, targets


def test_balance_term_keeps_the_com_over_the_feet(robot, mjcf):
    """Checked in MuJoCo: the CoM of the simulated robot + the object at the palm sites, against
    the hull of the simulated foot capsules."""
    qpos_ref, targets = low_reach()
    off = TerminalParams(object_mass=15.0)
    without = solve_terminal(robot, qpos_ref, targets, off)
    on = off.replace(balance=Balance.INSIDE)
    with_balance = solve_terminal(robot, qpos_ref, targets, on)
    assert with_balance.status.converged
    distances = []
    for result in (without, with_balance):
        com = mujoco_com(robot, *mjcf, result.qpos, object_mass=15.0)
        hull = mujoco_feet_hull(robot, *mjcf, result.qpos)
        distances.append(hull_signed_distance(hull, com[:2]))
        assert result.support_distance == pytest.approx(distances[-1], abs=1.1e-3)
        np.testing.assert_allclose(result.center_of_mass, com, atol=2e-6)
    assert distances[0] > 0.005  # without the term: past the toes
    assert distances[1] < -on.balance_margin + 3e-3  # with it: the margin inside
    # The paper's problem is unchanged when the term is off (the default).
    assert TerminalParams().balance is Balance.OFF
    np.testing.assert_array_equal(without.qpos, solve_terminal(robot, qpos_ref, targets).qpos)


def test_retarget_with_the_balance_term_keeps_the_moved_key_frame_over_the_feet(robot, mjcf):
    """Table IV's re-targeting with the pipeline's terminal problem (``genhoi bench`` passes it since the paper's
    problem left the table's re-targeted postures unholdable): the key frame of the re-targeted trajectory for an
    object moved 8 cm further and turned 0.1 rad, checked in MuJoCo (CoM of the simulated robot + the held mass
    at the palm sites against the hull of the simulated foot capsules): past the toes with the paper's problem,
    inside with the balance term."""
    from scipy.spatial.transform import Rotation

    from genhoi.optimize import PIPELINE_TERMINAL_PARAMS, TerminalConstraints, retarget
    from genhoi.trajectory import Trajectory

    qpos_ref, targets = low_reach(x=0.4)
    key = 60
    trajectory = Trajectory(np.tile(qpos_ref, (key + 31, 1)), fps=30.0)
    world_from_object = np.eye(4)
    world_from_object[:3, 3] = targets[:, :3, 3].mean(axis=0)
    constraints = TerminalConstraints.from_world(targets, world_from_object, key)
    moved = world_from_object.copy()
    moved[:3, :3] = Rotation.from_euler("z", 0.1).as_matrix()
    moved[:3, 3] += [0.08, 0.0, 0.0]
    mass = 15.0
    paper = TerminalParams(object_mass=mass)
    balanced = PIPELINE_TERMINAL_PARAMS.replace(object_mass=mass)
    assert balanced.balance is Balance.INSIDE
    distances = []
    for params in (paper, balanced):
        qpos = retarget(trajectory, None, constraints, moved, params=params).qpos[key]
        com = mujoco_com(robot, *mjcf, qpos, object_mass=mass)
        distances.append(hull_signed_distance(mujoco_feet_hull(robot, *mjcf, qpos), com[:2]))
    assert distances[0] > 0.005  # the paper's problem: past the toes
    # the balance term (a soft hinge, weight 100): inside the hull, short of its 2 cm margin
    assert distances[1] < -0.005


def test_balance_needs_sole_points_and_valid_mass(robot):
    bare = genhoi.Robot(robot.spec.replace(sole_points=()))
    qpos_ref, targets = low_reach()
    with pytest.raises(genhoi.InvalidInputError):
        solve_terminal(bare, qpos_ref, targets, TerminalParams(balance=Balance.INSIDE))
    assert solve_terminal(bare, qpos_ref, targets).support_distance is None
    with pytest.raises(genhoi.InvalidInputError):
        solve_terminal(robot, qpos_ref, targets, TerminalParams(object_mass=-1.0))
    with pytest.raises(ValueError):
        TerminalParams(balance="sideways")
    with pytest.raises(genhoi.InvalidInputError):
        support_polygon(bare, qpos_ref)
    with pytest.raises(genhoi.InvalidInputError):
        center_of_mass(robot, qpos_ref, object_mass=np.nan)
