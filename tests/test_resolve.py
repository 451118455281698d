"""The online terminal re-solve and the contact-locked reference (issue 11 items 4b, 5) against
independent expectations: genhoi FK recomputed on the outputs, the quintic blend written out here
with scipy's Euler angles, and the carried contacts composed with numpy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import genhoi
from genhoi.optimize import (
    ContactLockSettings,
    PostContact,
    ResolveResult,
    TerminalParams,
    contact_locked_reference,
    contact_locked_reference_with_result,
    resolve_from_state,
    solve_terminal,
)

FPS = 30.0


@pytest.fixture(scope="module")
def robot():
    return genhoi.Robot.g1()


def holding_pose(robot):
    """Standing, waist pitched, arms forward and apart (palms ~0.35 m apart in front)."""
    qpos = robot.default_qpos()
    qpos[2] = 0.75
    qpos[7 + 14] = 0.25
    for shoulder, elbow in ((15, 18), (22, 25)):
        qpos[7 + shoulder] = -0.6
        qpos[7 + elbow] = 0.5
    qpos[7 + 16], qpos[7 + 23] = 0.3, -0.3
    return qpos


def approach_and_lift(robot, frames=120, key=80):
    """Walk 0.5 m along x until frame 50 while the arms come up, reach at the key frame, then lift:
    the root rises 5 cm and the recovered arms open and close (±0.15 rad shoulder roll)."""
    base = holding_pose(robot)
    t = np.arange(frames)
    qpos = np.repeat(base[None], frames, axis=0)
    qpos[:, 0] = 0.5 * np.minimum(t / 50.0, 1.0)
    reach = np.clip(t / key, 0.0, 1.0)
    qpos[:, 7 + 15] = -0.2 - 0.4 * reach
    qpos[:, 7 + 22] = -0.2 - 0.4 * reach
    lift = np.clip((t - key) / (frames - 1 - key), 0.0, 1.0)
    qpos[:, 2] += 0.05 * lift
    qpos[:, 7 + 15] -= 0.3 * lift
    qpos[:, 7 + 22] -= 0.3 * lift
    wave = 0.15 * np.sin(2 * np.pi * 1.5 * lift)
    qpos[:, 7 + 16] += wave
    qpos[:, 7 + 23] -= wave
    return qpos, key


def contacts_at(robot, qpos, outward=0.06):
    """Un-biased contacts: the key frame's palm poses moved apart by ``outward`` each, so that the
    biased targets are where the palms are."""
    targets = robot.hand_poses(qpos)
    d = targets[1, :3, 3] - targets[0, :3, 3]
    d /= np.linalg.norm(d)
    targets[0, :3, 3] -= outward * d
    targets[1, :3, 3] += outward * d
    return targets


def yaw_of(qpos):
    return Rotation.from_quat(qpos[3:7], scalar_first=True).as_euler("ZYX")[0]


# -- re-solve ------------------------------------------------------------------------------------


def measured_with_root_error(robot, reference, frame, dx, dy, dyaw):
    measured = reference[frame].copy()
    measured[0] += dx
    measured[1] += dy
    yaw = yaw_of(measured) + dyaw
    euler = Rotation.from_quat(measured[3:7], scalar_first=True).as_euler("ZYX")
    measured[3:7] = Rotation.from_euler("ZYX", [yaw, euler[1], euler[2]]).as_quat(scalar_first=True)
    measured[7 + 15] += 0.1  # the arms are not where the reference is either
    return measured


@pytest.mark.parametrize("seed", range(4))
def test_resolve_pins_the_measured_root_and_reaches_the_contacts(robot, seed):
    rng = np.random.default_rng(seed)
    reference, key = approach_and_lift(robot)
    targets = contacts_at(robot, reference[key])
    dx, dy = rng.uniform(-0.09, 0.09, 2)
    dyaw = rng.uniform(-0.12, 0.12)
    measured = measured_with_root_error(robot, reference, 55, dx, dy, dyaw)
    result = resolve_from_state(
        robot, reference, FPS, key, 55.0, measured, targets, TerminalParams(), post_contact=PostContact.OFFSET
    )
    assert result.ran and result.key_frame == key and result.inserted_frames == 0
    solved = result.terminal.qpos
    assert abs(solved[0] - measured[0]) <= 1e-12 and abs(solved[1] - measured[1]) <= 1e-12
    assert abs(yaw_of(solved) - yaw_of(measured)) <= 1e-12
    frame = result.qpos[key]
    assert abs(frame[0] - measured[0]) <= 1e-12 and abs(frame[1] - measured[1]) <= 1e-12
    assert abs(yaw_of(frame) - yaw_of(measured)) <= 1e-12
    np.testing.assert_allclose(result.root_correction, [dx, dy, dyaw], atol=1e-12)
    # The palms, recomputed by FK, reach the (biased) contacts from where the robot stands ...
    biased = result.terminal.targets
    errors = np.linalg.norm(robot.hand_poses(frame)[:, :3, 3] - biased[:, :3, 3], axis=1)
    assert np.all(errors < 0.03), errors
    # ... which the reference would miss by the root error without the re-solve.
    shifted = reference[key].copy()
    shifted[:2] = measured[:2]
    shifted[3:7] = measured[3:7]
    missed = np.linalg.norm(robot.hand_poses(shifted)[:, :3, 3] - biased[:, :3, 3], axis=1)
    assert missed.mean() > 2 * errors.mean(), (missed, errors)


def coordinates(qpos):
    """``[x, y, z, roll, pitch, yaw, joints]`` of (T, 36) rows (ZYX Euler, scipy)."""
    qpos = np.atleast_2d(qpos)
    yaw, pitch, roll = Rotation.from_quat(qpos[:, 3:7], scalar_first=True).as_euler("ZYX").T
    return np.column_stack([qpos[:, :3], roll, pitch, yaw, qpos[:, 7:]])


def wrapped(d):
    out = np.array(d, dtype=float)
    out[..., 3:6] = (out[..., 3:6] + np.pi) % (2 * np.pi) - np.pi
    return out


def at(g, tau):
    lower = int(np.floor(tau))
    if lower + 1 >= len(g):
        return g[-1].copy()
    return g[lower] + (tau - lower) * wrapped(g[lower + 1] - g[lower])


@pytest.mark.parametrize("now", [55.0, 61.5, 74.0])
def test_blend_is_the_closed_form_quintic_from_the_current_state(robot, now):
    reference, key = approach_and_lift(robot)
    targets = contacts_at(robot, reference[key])
    measured = measured_with_root_error(robot, reference, int(now), 0.06, -0.05, 0.08)
    result = resolve_from_state(
        robot, reference, FPS, key, now, measured, targets, blend_s=0.5, post_contact=PostContact.OFFSET
    )
    new_key = max(key, int(np.ceil(now + 0.5 * FPS - 1e-9)))
    assert result.key_frame == new_key and result.inserted_frames == new_key - key
    assert result.qpos.shape == (len(reference) + new_key - key, 36)
    assert np.array_equal(result.qpos[: int(np.ceil(now))], reference[: int(np.ceil(now))])
    g_ref = coordinates(reference)
    error = wrapped(coordinates(measured)[0] - at(g_ref, min(now, key)))
    correction = wrapped(coordinates(result.terminal.qpos)[0] - g_ref[key])
    g_new = coordinates(result.qpos)
    start = min(now, key)
    blend = []
    for i in range(int(np.ceil(now)), len(result.qpos)):
        if i <= new_key:
            s = (i - now) / (new_key - now)
            alpha = 10 * s**3 - 15 * s**4 + 6 * s**5
            base = at(g_ref, start + s * (key - start))
            expected = base + (1 - alpha) * error + alpha * correction
            blend.append(wrapped(g_new[i] - base))
        else:
            expected = g_ref[i - (new_key - key)] + correction
        np.testing.assert_allclose(wrapped(g_new[i] - expected), 0.0, atol=1e-9, err_msg=f"frame {i}")
    if now == int(now):  # the blend starts at the current state
        np.testing.assert_allclose(result.qpos[int(now)], measured, atol=1e-12)
    np.testing.assert_allclose(wrapped(g_new[new_key] - coordinates(result.terminal.qpos)[0]), 0.0, atol=1e-12)
    # C² at both ends: with frames on s = 0, 1/K, 2/K (K = N' − n), the blend term (1 − α)E + αΔ
    # moves by α(1/K)|Δ − E| ≤ 10/K³ and bends by at most α(2/K) ≤ 80/K³ of |Δ − E| (a C¹ blend
    # would give O(1/K²)); the end mirrors the start.
    if now == int(now):
        blend = np.array(blend)
        span = new_key - now
        scale = np.abs(correction - error)
        for end in (blend[:3], blend[::-1][:3]):
            assert np.all(np.abs(end[1] - end[0]) <= 10 / span**3 * scale + 1e-12)
            assert np.all(np.abs(end[2] - 2 * end[1] + end[0]) <= 80 / span**3 * scale + 1e-12)


def test_resolve_skipped_and_bad_input(robot):
    reference, key = approach_and_lift(robot, frames=100, key=70)
    skipped = ResolveResult.skipped(reference, key)
    assert not skipped.ran and skipped.terminal is None and np.array_equal(skipped.qpos, reference)
    targets = contacts_at(robot, reference[key])
    measured = reference[50]
    with pytest.raises(genhoi.InvalidInputError):
        resolve_from_state(robot, reference, FPS, key, 120.0, measured, targets)
    with pytest.raises(genhoi.InvalidInputError):
        resolve_from_state(robot, reference, 0.0, key, 50.0, measured, targets)
    with pytest.raises(genhoi.InvalidInputError):
        resolve_from_state(robot, reference, FPS, key, 50.0, measured, targets, blend_s=0.0)
    with pytest.raises(genhoi.InvalidInputError):
        resolve_from_state(robot, reference, FPS, 100, 50.0, measured, targets)
    with pytest.raises(genhoi.ShapeError):
        resolve_from_state(robot, reference, FPS, key, 50.0, measured[:30], targets)
    with pytest.raises(genhoi.NonFiniteError):
        bad = measured.copy()
        bad[0] = np.nan
        resolve_from_state(robot, reference, FPS, key, 50.0, bad, targets)
    with pytest.raises(ValueError):
        resolve_from_state(robot, reference, FPS, key, 50.0, measured, targets, post_contact="sideways")


def test_resolve_with_contact_lock_keeps_the_palms_on_the_contacts(robot):
    reference, key = approach_and_lift(robot)
    targets = contacts_at(robot, reference[key])
    measured = measured_with_root_error(robot, reference, 60, -0.07, 0.05, -0.06)
    result = resolve_from_state(robot, reference, FPS, key, 60.0, measured, targets)
    distance = np.linalg.norm(targets[1, :3, 3] - targets[0, :3, 3]) - 2 * TerminalParams().inward_bias
    for frame in result.qpos[result.key_frame :]:
        palms = robot.hand_poses(frame)[:, :3, 3]
        assert abs(np.linalg.norm(palms[1] - palms[0]) - distance) < 0.01
        assert abs(frame[0] - measured[0]) < 1e-12 and abs(frame[1] - measured[1]) < 1e-12


# -- contact-locked reference -------------------------------------------------------------------


def palms(robot, qpos):
    return np.array([robot.hand_poses(q)[:, :3, 3] for q in qpos])


def test_contact_lock_keeps_the_palms_on_the_carried_contacts(robot):
    reference, key = approach_and_lift(robot)
    params = TerminalParams()
    targets = contacts_at(robot, reference[key], outward=params.inward_bias)
    locked = contact_locked_reference(robot, reference, FPS, key, targets, params=params)
    assert locked.shape == reference.shape
    assert np.array_equal(locked[:key], reference[:key])
    distance = np.linalg.norm(targets[1, :3, 3] - targets[0, :3, 3]) - 2 * params.inward_bias
    before, after = palms(robot, reference[key:]), palms(robot, locked[key:])
    gap_before = np.abs(np.linalg.norm(before[:, 1] - before[:, 0], axis=1) - distance)
    gap_after = np.abs(np.linalg.norm(after[:, 1] - after[:, 0], axis=1) - distance)
    assert gap_before.max() > 0.03  # the recovered arms open and close: a constant offset fails
    assert gap_after.max() < 5e-3, gap_after.max()
    # The palms' midpoint follows the object path: the recovered hands' midpoint relative to its
    # key-frame value, added to the contacts' midpoint.
    path = before.mean(axis=1) - before[0].mean(axis=0)
    expected = targets[:, :3, 3].mean(axis=0) + path
    assert np.max(np.linalg.norm(after.mean(axis=1) - expected, axis=1)) < 5e-3
    # Only waist pitch and arms changed; everything else is each frame's own.
    moved = np.flatnonzero(np.any(locked != reference, axis=0))
    allowed = 7 + np.array(robot.reduced_joint_indices)
    assert set(moved) <= set(allowed)


def test_contact_lock_follows_an_explicit_object_path(robot):
    reference, key = approach_and_lift(robot)
    params = TerminalParams(inward_bias=0.04)
    targets = contacts_at(robot, reference[key], outward=0.04)
    frames = len(reference)
    world_from_object = np.tile(np.eye(4), (frames, 1, 1))
    centre = targets[:, :3, 3].mean(axis=0)
    lift = np.clip((np.arange(frames) - key) / (frames - 1 - key), 0.0, 1.0)
    world_from_object[:, :3, 3] = centre + np.outer(lift, [-0.03, 0.0, 0.08])
    world_from_object[:, :3, :3] = Rotation.from_euler("z", (0.15 * lift)[:, None]).as_matrix()
    result = contact_locked_reference_with_result(
        robot, reference, FPS, key, targets, world_from_object, params=params, settings=ContactLockSettings()
    )
    biased = solve_terminal(robot, reference[key], targets, params).targets
    for k, t in enumerate(range(key, frames)):
        carry = world_from_object[t] @ np.linalg.inv(world_from_object[key])
        expected = carry @ biased
        np.testing.assert_allclose(result.targets[k], expected, atol=1e-12)
        fk = robot.hand_poses(result.qpos[t])
        assert np.all(np.linalg.norm(fk[:, :3, 3] - expected[:, :3, 3], axis=1) < 5e-3), t
        np.testing.assert_allclose(
            np.linalg.norm(fk[:, :3, 3] - expected[:, :3, 3], axis=1), result.position_errors[k], atol=1e-9
        )


def test_contact_lock_rejects_bad_input(robot):
    reference, key = approach_and_lift(robot, frames=100, key=70)
    targets = contacts_at(robot, reference[key])
    with pytest.raises(genhoi.InvalidInputError):
        contact_locked_reference(robot, reference, FPS, 100, targets)
    with pytest.raises(genhoi.ShapeError):
        contact_locked_reference(robot, reference, FPS, key, targets, np.tile(np.eye(4), (5, 1, 1)))
    with pytest.raises(genhoi.InvalidInputError):
        contact_locked_reference(robot, reference, FPS, key, np.stack([targets[0], targets[0]]))
    with pytest.raises(genhoi.InvalidInputError):
        contact_locked_reference(robot, reference, -1.0, key, targets)
    with pytest.raises(genhoi.InvalidInputError):
        contact_locked_reference(
            robot, reference, FPS, key, targets, settings=ContactLockSettings(position_weight=-1.0)
        )
