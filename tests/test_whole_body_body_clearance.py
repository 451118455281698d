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
    # a half-engaged left palm moves half way, a disengaged right palm not at all
    cleared = clearance.apply(_world(pelvis, yaw, local), pelvis, yaw, engaged=np.array([0.5, 0.0]))
    expected[:, 1] = [-0.03 + 0.5 * 0.20, 0.02]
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


def test_the_shift_fades_out_by_a_quintic_before_the_key_frame():
    clearance = BodyClearance(half_width_m=0.15, closing_s=0.5)
    pelvis, local = np.zeros(3), np.array([[0.0, 0.05, -0.1], [0.0, 0.0, -0.1]])
    for to_key, x in ((10.0, 1.0), (0.5, 1.0), (0.25, 0.5), (0.1, 0.2), (0.0, 0.0), (-1.0, 0.0)):
        weight = x**3 * (10 - 15 * x + 6 * x * x)
        expected = local.copy()
        expected[:, 1] += weight * np.array([0.10, -0.15])
        np.testing.assert_allclose(clearance.apply(local, pelvis, 0.0, to_key), expected, atol=1e-12)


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
    with pytest.raises(InvalidInputError, match="closing_s"):
        BodyClearance(closing_s=0.0)
    with pytest.raises(InvalidInputError, match="engage_m"):
        BodyClearance(engage_m=0.0)
    with pytest.raises(ShapeError, match="engaged"):
        BodyClearance().apply(np.zeros((2, 3)), np.zeros(3), 0.0, engaged=np.ones(3))
    with pytest.raises(ShapeError, match="positions"):
        BodyClearance().engagement(np.zeros(3), np.zeros(3), 0.0)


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
    # as the controller runs it: each palm's engagement latched along the path (it starts behind the pelvis)
    engaged, latched = np.zeros(2), []
    for points in path:
        engaged = np.maximum(engaged, clearance.engagement(points, pelvis, yaw))
        latched.append(clearance.apply(points, pelvis, yaw, engaged=engaged)[0])
    np.testing.assert_array_equal(np.array(latched), cleared)


def test_engagement_rises_linearly_to_the_frontal_plane_inside_the_box_only():
    clearance = BodyClearance(half_width_m=0.15, top_m=0.05, ramp_m=0.10, engage_m=0.05)
    pelvis, yaw = np.array([0.4, 0.3, 0.7]), -0.6
    # [left, right] at 0.05 m and 0.025 m ahead, at the plane and behind it, on their own sides inside the width
    for (x_left, x_right), expected in (((0.08, 0.05), [0.0, 0.0]), ((0.025, 0.0125), [0.5, 0.75]),
                                        ((0.0, -0.2), [1.0, 1.0])):  # fmt: skip
        local = np.array([[x_left, 0.10, -0.1], [x_right, -0.14, -0.1]])
        np.testing.assert_allclose(clearance.engagement(_world(pelvis, yaw, local), pelvis, yaw), expected, atol=1e-12)
    # behind the pelvis but out beside the body, or across on the other palm's side, or above the top's ramp
    local = np.array([[-0.1, 0.16, -0.1], [-0.1, -0.15, -0.1]])
    np.testing.assert_array_equal(clearance.engagement(_world(pelvis, yaw, local), pelvis, yaw), [0.0, 0.0])
    local = np.array([[-0.1, -0.05, -0.1], [-0.1, 0.0, 0.10]])  # the left palm across the midline counts
    np.testing.assert_allclose(clearance.engagement(_world(pelvis, yaw, local), pelvis, yaw), [1.0, 0.5], atol=1e-12)
    local[1, 2] = 0.15
    assert clearance.engagement(_world(pelvis, yaw, local), pelvis, yaw)[1] == 0.0


def test_a_palm_reaching_forward_beside_the_thigh_is_left_alone_and_one_that_went_behind_is_cleared_ahead_too():
    """The latch as the controller runs it: Table IV's chair at 1 m (the right palm's target 0.10-0.14 m ahead of
    the pelvis, 0.12 m out, then forward to the seat) is never moved; the sweep's table (the left palm behind the
    pelvis near the midline, then forward along the thigh's inner side) is moved to the half width ahead of the
    pelvis as well, with the engagement rising inside its ramp so that the cleared path has no jump."""
    clearance = BodyClearance(half_width_m=0.15, front_m=0.25, top_m=0.05, ramp_m=0.10, engage_m=0.05)
    pelvis, yaw = np.array([-0.2, 0.5, 0.68]), 2.1
    steps = np.linspace(0.0, 1.0, 401)
    chair = np.stack([np.stack([0.12 + 0.4 * u, 0.25, -0.1], 0) for u in steps])  # the left palm well out
    chair = np.stack([chair, np.stack([[0.13 + 0.4 * u, -0.12 - 0.02 * u, -0.14] for u in steps])], axis=1)
    table = np.stack([[0.05 - 0.2 * u if u < 0.5 else -0.15 + 0.5 * (u - 0.5), 0.06, -0.12] for u in steps])
    table = np.stack([table, np.tile([0.5, -0.3, 0.0], (len(steps), 1))], axis=1)  # the right palm far ahead
    for local, moved in ((chair, False), (table, True)):
        engaged, out = np.zeros(2), []
        for points in (_world(pelvis, yaw, p) for p in local):
            engaged = np.maximum(engaged, clearance.engagement(points, pelvis, yaw))
            out.append(clearance.apply(points, pelvis, yaw, engaged=engaged))
        out = np.array(out)
        raw = np.array([_world(pelvis, yaw, p) for p in local])
        if not moved:
            np.testing.assert_array_equal(out, raw)
            continue
        np.testing.assert_array_equal(out[:, 1], raw[:, 1])
        back = (out[:, 0] - pelvis) @ np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)], [0, 0]])
        ahead = (local[:, 0, 0] > 0.0) & (steps > 0.5) & (local[:, 0, 0] < 0.25)  # coming forward, inside the box
        np.testing.assert_allclose(back[ahead, 1], 0.15, atol=1e-12)
        assert np.all(back[steps < 0.1, 1] < 0.15)  # not engaged yet: still ahead of the plane's ramp
        # no jump: each step of the cleared path is no longer than the raw step plus the lateral ramp's share
        step = np.linalg.norm(np.diff(out[:, 0], axis=0), axis=1).max()
        raw_step = np.linalg.norm(np.diff(raw[:, 0], axis=0), axis=1).max()
        assert step < raw_step * (1.0 + 0.09 / clearance.engage_m + 0.09 / clearance.ramp_m) + 1e-12
