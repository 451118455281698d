"""The feet's support polygon (:mod:`genhoi.tracking.whole_body.support_polygon`) against scipy's convex hull and closed
forms, and the stance controller's ``REFERENCE`` CoM target against MuJoCo's own CoM of the reference posture."""

from __future__ import annotations

import genhoi
import mujoco
import numpy as np
import pytest
from genhoi.errors import InvalidInputError, ShapeError
from genhoi.tracking import SceneBindings, prepare_model
from genhoi.tracking.bindings import lowest_point_height
from genhoi.tracking.policy import G1_POLICY_DEFAULT_ANGLES, _robot_collision_geoms
from genhoi.tracking.whole_body import StanceController, StanceGains, StanceTarget
from genhoi.tracking.whole_body.grasp import GraspMode
from genhoi.tracking.whole_body.stance_gains import ComTarget
from genhoi.tracking.whole_body.support_polygon import SupportPolygon
from scipy.spatial import ConvexHull


def test_polygon_matches_scipy_hull_and_signed_distance():
    rng = np.random.default_rng(3)
    points = rng.normal(size=(40, 2))
    polygon = SupportPolygon.from_points(points)
    hull = ConvexHull(points)
    assert len(polygon.vertices) == len(hull.vertices)
    assert {tuple(v) for v in polygon.vertices.round(12)} == {tuple(v) for v in points[hull.vertices].round(12)}
    for probe in rng.normal(scale=2.0, size=(50, 2)):
        # scipy's facet equations: n·p + d ≤ 0 inside, n outward unit
        expected = float(np.max(hull.equations[:, :2] @ probe + hull.equations[:, 2]))
        assert polygon.signed_distance(probe) == pytest.approx(expected, abs=1e-12)


def test_clamp_toward_the_centre_of_a_square():
    square = SupportPolygon.from_points(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]]))
    centre = np.array([0.5, 0.5])
    np.testing.assert_allclose(square.clamp_toward(centre, [2.0, 0.5], 0.1), [0.9, 0.5])
    np.testing.assert_allclose(square.clamp_toward(centre, [2.0, 2.0], 0.1), [0.9, 0.9])
    np.testing.assert_allclose(square.clamp_toward(centre, [0.6, 0.3], 0.1), [0.6, 0.3])  # inside: kept
    np.testing.assert_allclose(square.clamp_toward(centre, [0.5, -3.0], 0.0), [0.5, 0.0])
    np.testing.assert_allclose(square.clamp_toward(centre, [3.0, 0.5], 0.7), centre)  # margin wider than the square


def test_polygon_rejects_bad_points():
    with pytest.raises(ShapeError, match="points"):
        SupportPolygon.from_points(np.zeros((4, 4)))
    with pytest.raises(InvalidInputError, match="points"):
        SupportPolygon.from_points(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]))
    with pytest.raises(InvalidInputError, match="points"):
        SupportPolygon.from_points(np.array([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]]))


def test_gains_com_target_from_plain_value():
    assert StanceGains(com_target="reference").com_target is ComTarget.REFERENCE
    with pytest.raises(ValueError):
        StanceGains(com_target="elsewhere")
    with pytest.raises(InvalidInputError, match="com_reference_margin_m"):
        StanceGains(com_reference_margin_m=-0.01)


def _standing(robot, model, bindings) -> mujoco.MjData:
    data = mujoco.MjData(model)
    qpos = robot.default_qpos()
    qpos[7:] = G1_POLICY_DEFAULT_ANGLES
    data.qpos[bindings.robot_qpos] = qpos
    mujoco.mj_kinematics(model, data)
    data.qpos[bindings.root_qpos[2]] -= lowest_point_height(
        model, data, _robot_collision_geoms(model, bindings.root_body)
    )
    mujoco.mj_forward(model, data)
    return data


def _standing_on_a_floor():
    """The G1 on a floor plane at the policy's default posture, feet on the floor: ``(robot, spec, model,
    bindings, data)``."""
    robot = genhoi.Robot.g1()
    spec = robot.spec
    model_spec = mujoco.MjSpec.from_file(str(spec.mjcf_path))
    model_spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10, 10, 0.1])
    model = prepare_model(model_spec.compile(), 0.005)
    bindings = SceneBindings.of(model, spec)
    return robot, spec, model, bindings, _standing(robot, model, bindings)


@pytest.mark.parametrize("lean", [0.0, 0.5, 1.2])
def test_reference_com_target_is_the_reference_com_kept_inside_the_feet(lean):
    """The CoM row's target with ``REFERENCE``: MuJoCo's CoM of the target posture (a fresh ``MjData``,
    ``mj_forward``), or — leaning far forward — the point on the way back to the support centre that lies the
    margin inside the feet's corners' hull (scipy's); the core's CoM error is that target minus the robot's CoM."""
    robot, spec, model, bindings, data = _standing_on_a_floor()
    margin = 0.03
    controller = StanceController(model, bindings, spec, StanceGains(com_target=ComTarget.REFERENCE,
                                                                     com_reference_margin_m=margin))  # fmt: skip
    controller.reset(data)
    target_qpos = data.qpos[bindings.robot_qpos].copy()
    names = list(spec.joint_names)
    target_qpos[7 + names.index("waist_pitch_joint")] = 0.4 * lean
    for side in ("left", "right"):
        target_qpos[7 + names.index(f"{side}_shoulder_pitch_joint")] = -1.2 * lean
    target = StanceTarget(target_qpos, np.zeros(35))
    controller.torques(data, target)

    oracle = mujoco.MjData(model)
    oracle.qpos[bindings.robot_qpos] = target_qpos
    mujoco.mj_forward(model, oracle)
    reference = oracle.subtree_com[bindings.root_body][:2]
    feet = controller.feet
    corners = np.concatenate([
        data.xmat[body].reshape(3, 3) @ feet.corners[index].T + data.xpos[body][:, None]
        for index, body in enumerate(feet.bodies)
    ], axis=1).T[:, :2]  # fmt: skip
    equations = ConvexHull(corners).equations
    centre = corners.mean(axis=0)
    inside = np.max(equations[:, :2] @ reference + equations[:, 2]) <= -margin
    got = controller.com_target[:2]
    if inside:
        np.testing.assert_allclose(got, reference, atol=1e-9)
    else:
        # on the segment centre → reference, exactly the margin inside the hull
        direction = reference - centre
        fraction = float((got - centre) @ direction / (direction @ direction))
        np.testing.assert_allclose(got, centre + fraction * direction, atol=1e-9)
        assert 0.0 <= fraction < 1.0
        assert np.max(equations[:, :2] @ got + equations[:, 2]) == pytest.approx(-margin, abs=1e-9)
    np.testing.assert_allclose(
        controller.last_solve.com_error_m, got - data.subtree_com[bindings.root_body][:2], atol=1e-9
    )
    # the hands carrying the object's weight: the lean goes back toward the support centre with the carried share
    support = controller.support_center[:2]
    np.testing.assert_allclose(controller._com_target(target, 1.0)[:2], support, atol=1e-12)
    np.testing.assert_allclose(controller._com_target(target, 0.25)[:2], support + 0.75 * (got - support), atol=1e-9)
    if lean == 0.0:
        assert inside  # standing: the reference's CoM is over the feet
    if lean == 1.2:
        assert not inside  # the arms far forward: clamped


@pytest.mark.parametrize("planned", [GraspMode.SQUEEZE, GraspMode.HOOK, GraspMode.SUPPORT, None])
def test_reference_for_squeeze_leans_only_for_a_planned_squeeze(planned):
    """``REFERENCE_FOR_SQUEEZE``: the CoM row's target is MuJoCo's CoM of the target posture (a fresh ``MjData``,
    ``mj_forward``; the posture bends forward with the arms raised, inside the feet) when the planned grasp is a
    squeeze, and the centre of the feet's corners (MuJoCo's foot poses) for a hook, a support or no planned grasp."""
    robot, spec, model, bindings, data = _standing_on_a_floor()
    gains = StanceGains(com_target="reference-for-squeeze", com_reference_margin_m=0.0)
    controller = StanceController(model, bindings, spec, gains)
    controller.planned_grasp = planned
    controller.reset(data)
    target_qpos = data.qpos[bindings.robot_qpos].copy()
    names = list(spec.joint_names)
    target_qpos[7 + names.index("waist_pitch_joint")] = 0.25
    for side in ("left", "right"):
        target_qpos[7 + names.index(f"{side}_shoulder_pitch_joint")] = -0.8
    controller.torques(data, StanceTarget(target_qpos, np.zeros(35)))

    feet = controller.feet
    corners = np.concatenate([
        data.xmat[body].reshape(3, 3) @ feet.corners[index].T + data.xpos[body][:, None]
        for index, body in enumerate(feet.bodies)
    ], axis=1).T[:, :2]  # fmt: skip
    centre = corners.mean(axis=0)
    oracle = mujoco.MjData(model)
    oracle.qpos[bindings.robot_qpos] = target_qpos
    mujoco.mj_forward(model, oracle)
    reference = oracle.subtree_com[bindings.root_body][:2]
    assert np.max(ConvexHull(corners).equations[:, :2] @ reference + ConvexHull(corners).equations[:, 2]) < 0
    assert np.linalg.norm(reference - centre) > 0.005  # the lean is measurable
    expected = reference if planned is GraspMode.SQUEEZE else centre
    np.testing.assert_allclose(controller.com_target[:2], expected, atol=1e-9)
