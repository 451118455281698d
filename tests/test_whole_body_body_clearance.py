"""The reach's palm targets kept out of the robot's own hips and thighs (whole_body.body_clearance)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from genhoi.errors import InvalidInputError, ShapeError
from genhoi.rotations import quat_from_yaw
from genhoi.tracking.whole_body.body_clearance import BodyClearance


def _world(pelvis: np.ndarray, yaw: float, local: np.ndarray) -> np.ndarray:
    """``(N, 3)`` world points of pelvis-heading-frame points ``local (N, 3)``."""
    c, s = np.cos(yaw), np.sin(yaw)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return pelvis + np.asarray(local) @ rotation.T


def test_targets_inside_the_box_go_to_the_half_width_on_their_own_side_in_the_heading_frame():
    clearance = BodyClearance(half_width_m=0.17, front_m=0.25, top_m=0.05, ramp_m=0.10)
    pelvis, yaw = np.array([1.2, -0.4, 0.6]), 0.7
    # left palm behind the pelvis across the midline (the sweep's table), right palm in front of the crotch
    local = np.array([[-0.18, -0.03, -0.10], [0.10, 0.02, -0.20]])
    cleared = clearance.apply(_world(pelvis, yaw, local), pelvis, yaw)
    expected = local.copy()
    expected[:, 1] = [0.17, -0.17]
    np.testing.assert_allclose(cleared, _world(pelvis, yaw, expected), atol=1e-12)


def test_targets_outside_the_box_are_unchanged_and_the_bound_falls_linearly_over_the_ramp():
    clearance = BodyClearance(half_width_m=0.2, front_m=0.25, top_m=0.05, ramp_m=0.10)
    pelvis, yaw = np.array([0.0, 0.0, 0.5]), -1.1
    # beside the body already, far ahead (the key frame's reach), above the box's top ramp
    for local in ([[-0.1, 0.25, -0.1], [-0.1, -0.22, -0.1]], [[0.4, 0.0, -0.1], [0.36, 0.01, 0.0]],
                  [[0.0, 0.05, 0.16], [0.0, -0.05, 0.2]]):  # fmt: skip
        points = _world(pelvis, yaw, np.array(local))
        np.testing.assert_array_equal(clearance.apply(points, pelvis, yaw), points)
    # halfway along the front ramp half the shift to the width, 1/16 of it at three quarters along both ramps
    local = np.array([[0.30, 0.0, -0.1], [0.325, 0.0, 0.125]])
    cleared = clearance.apply(_world(pelvis, yaw, local), pelvis, yaw)
    expected = local.copy()
    expected[:, 1] = [0.1, -0.2 * 0.25 * 0.25]  # from the midline: the shift is w · half_width
    np.testing.assert_allclose(cleared, _world(pelvis, yaw, expected), atol=1e-12)


def test_a_zero_half_width_turns_it_off_and_bad_input_is_typed():
    points = np.array([[0.0, 0.0, 0.5], [0.05, 0.0, 0.5]])
    np.testing.assert_array_equal(BodyClearance(half_width_m=0.0).apply(points, np.zeros(3) + 0.5, 0.0), points)
    with pytest.raises(ShapeError, match="positions"):
        BodyClearance().apply(np.zeros((3, 3)), np.zeros(3), 0.0)
    with pytest.raises(ShapeError, match="pelvis"):
        BodyClearance().apply(np.zeros((2, 3)), np.zeros(2), 0.0)
    with pytest.raises(InvalidInputError, match="half_width_m"):
        BodyClearance(half_width_m=-0.1)
    with pytest.raises(ValueError, match="ramp_m"):
        BodyClearance(ramp_m=0.0)


def _hip_geoms(model: mujoco.MjModel, side: str) -> list[int]:
    names = (f"{side}_hip_roll_link", f"{side}_hip_pitch_link", f"{side}_hip_yaw_link", "pelvis")
    bodies = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in names}
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies and model.geom_contype[g] > 0]


def test_the_cleared_path_passes_outside_the_g1_hips_where_the_reference_path_went_through_them(g1):
    """MuJoCo's own geometry: a 1 cm sphere swept forward past the pelvis (0.1 m behind to 0.1 m ahead, 0.1 m
    below) 0.03 m off its midline — the sweep table's left palm path — goes 4 cm deep into the G1's left hip /
    pelvis collision geoms at the standing pose (``mj_geomDistance``); the cleared path passes at the outer side of
    the thigh, under 2 cm into it (measured 4.4 cm and 1.5 cm; the arms hang there and slide past it)."""
    spec = mujoco.MjSpec.from_file(str(g1.mjcf_path))
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])  # its contact pairs'
    probe = spec.worldbody.add_body(name="probe", mocap=True)
    probe.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], contype=0, conaffinity=0)
    model = spec.compile()
    data = mujoco.MjData(model)
    qpos = g1.default_qpos()
    yaw = 0.4
    qpos[:3] = [0.3, 0.2, 0.75]
    qpos[3:7] = quat_from_yaw(yaw)
    data.qpos[:36] = qpos
    probe_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "probe")
    hips = _hip_geoms(model, "left")
    assert hips

    def deepest(points: np.ndarray) -> float:
        distances = []
        for point in points:
            data.mocap_pos[0] = point
            mujoco.mj_kinematics(model, data)
            distances.append(min(mujoco.mj_geomDistance(model, data, probe_geom, g, 0.5, None) for g in hips))
        return min(distances)

    pelvis, clearance = qpos[:3], BodyClearance()
    path = [_world(pelvis, yaw, np.array([[x, 0.03, -0.10], [x, -0.3, -0.10]])) for x in np.linspace(-0.1, 0.1, 21)]
    assert deepest(np.array([p[0] for p in path])) < -0.04
    cleared = np.array([clearance.apply(p, pelvis, yaw)[0] for p in path])
    assert deepest(cleared) > -0.02
