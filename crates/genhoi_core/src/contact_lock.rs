//! Contact-locked reference after the key frame (issue 11 item 4b).
//!
//! Smoothing gives every frame after the key frame `N` the key frame's constant correction
//! `Δh`, but a recovered arm motion opens and closes during the lift, so a constant joint
//! offset does not keep the palms on the contacts. Here, from `N` on, the hand targets are the
//! (inward-biased, eq. 6–8) contacts fixed in the object frame and carried along the object's
//! intended motion:
//!
//! `T̄*_e(t) = W(t) W(N)⁻¹ T̄*_e(N)` for `t ≥ N`, with `W(t)` the intended `world_from_object`
//! path (default: a pure translation following the midpoint of the trajectory's two hand
//! frames, i.e. the recovered hands' midpoint path relative to its key-frame value).
//!
//! The waist pitch and both arms (the joints of the reduced state) are regenerated per frame by
//! the multi-frame IK of [`crate::ik`] (both hand frames, position and rotation targets), warm
//! started from the previous frame's solution and regularised toward it (temporal smoothness);
//! root, legs and the other joints keep each frame's values, and the bounds are the terminal
//! box of those joints (waist pitch `[φ_min, φ_max] ∩ URDF`, arms URDF). Frames before `N`
//! are copied unchanged.

use nalgebra::{Isometry3, Translation3};

use crate::error::{check_finite, check_non_negative, Error, Result};
use crate::ik::{self, IkRequest, IkSettings, IkTarget};
use crate::kinematics::Dof;
use crate::lm::{LmOptions, Workspace};
use crate::reduced::{Humanoid, WAIST_PITCH};
use crate::terminal::{biased_targets, terminal_bounds, TerminalParams};

/// Weights of the per-frame IK.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLockSettings {
    /// `w_p` of each palm's position error (per m²).
    pub position_weight: f64,
    /// `w_R` of each palm's rotation error (per rad²).
    pub rotation_weight: f64,
    /// `w_reg` toward the previous frame's solution (per rad²).
    pub regularization: f64,
    pub options: LmOptions,
}

impl Default for ContactLockSettings {
    fn default() -> Self {
        Self {
            position_weight: 100.0,
            rotation_weight: 5.0,
            regularization: 1e-3,
            options: LmOptions {
                max_iterations: 50,
                cost_tolerance: 1e-12,
                ..LmOptions::default()
            },
        }
    }
}

/// Result of [`contact_locked_reference`].
#[derive(Debug, Clone, PartialEq)]
pub struct ContactLocked {
    /// `T × qpos_len`, row-major.
    pub qpos: Vec<f64>,
    /// `(T − N) × 2` world targets `[left, right]` of frames `N … T−1`.
    pub targets: Vec<[Isometry3<f64>; 2]>,
    /// Per frame `N … T−1`, `[left, right]` `‖p − p̄*‖` (m) after the IK.
    pub position_errors: Vec<[f64; 2]>,
    /// Per frame `N … T−1`, `[left, right]` rotation error angles (rad).
    pub rotation_errors: Vec<[f64; 2]>,
}

/// The default object path: translations following the midpoint of the two hand frames.
pub fn hands_midpoint_path(humanoid: &Humanoid, qpos_traj: &[f64]) -> Vec<Isometry3<f64>> {
    let width = humanoid.kinematics.qpos_len();
    qpos_traj
        .chunks_exact(width)
        .map(|row| {
            let hands = humanoid.hand_poses_unchecked(row);
            let middle = 0.5 * (hands[0].translation.vector + hands[1].translation.vector);
            Isometry3::from_parts(Translation3::from(middle), Default::default())
        })
        .collect()
}

/// Regenerates waist pitch and arms from `key_frame` on so that the palms stay on `targets`
/// (the un-biased world contact poses `[T*_L, T*_R]` at the key frame), biased inward by
/// `params.inward_bias` and carried along `object_path` (`T` world-from-object poses; `None` =
/// [`hands_midpoint_path`] of `qpos_traj`). See the module docs.
pub fn contact_locked_reference(
    humanoid: &Humanoid,
    qpos_traj: &[f64],
    key_frame: usize,
    targets: &[Isometry3<f64>; 2],
    object_path: Option<&[Isometry3<f64>]>,
    params: &TerminalParams,
    settings: &ContactLockSettings,
) -> Result<ContactLocked> {
    let width = humanoid.kinematics.qpos_len();
    let frames = humanoid
        .kinematics
        .trajectory_frames("qpos", qpos_traj, key_frame)?;
    humanoid
        .kinematics
        .check_trajectory_rows("qpos", qpos_traj)?;
    for (name, value) in [
        ("position_weight", settings.position_weight),
        ("rotation_weight", settings.rotation_weight),
        ("regularization", settings.regularization),
    ] {
        check_non_negative(name, value)?;
    }
    if settings.options.max_iterations == 0 {
        return Err(Error::invalid("max_iterations", "must be at least 1"));
    }
    let biased = biased_targets(targets, params.inward_bias)?;
    let path = match object_path {
        Some(path) => {
            if path.len() != frames {
                return Err(Error::shape(
                    "object_path",
                    format!("{frames} poses"),
                    format!("{}", path.len()),
                ));
            }
            for (t, pose) in path.iter().enumerate() {
                let name = format!("object_path[{t}]");
                check_finite(&name, pose.translation.vector.as_slice())?;
                check_finite(&name, pose.rotation.coords.as_slice())?;
            }
            path.to_vec()
        }
        None => hands_midpoint_path(humanoid, qpos_traj),
    };
    let box_bounds = terminal_bounds(humanoid, params)?;
    let dofs: Vec<Dof> = humanoid.reduced.joints().map(Dof::Joint).collect();
    let bounds: Vec<(f64, f64)> = box_bounds[WAIST_PITCH..].to_vec();
    debug_assert_eq!(bounds.len(), dofs.len());
    let ik_settings = IkSettings {
        regularization: settings.regularization,
        options: settings.options,
    };
    let object_from_world_key = path[key_frame].inverse();
    let mut out = qpos_traj.to_vec();
    let mut workspace = Workspace::default();
    let count = frames - key_frame;
    let mut locked = ContactLocked {
        qpos: Vec::new(),
        targets: Vec::with_capacity(count),
        position_errors: Vec::with_capacity(count),
        rotation_errors: Vec::with_capacity(count),
    };
    let mut previous: Option<Vec<f64>> = None;
    for t in key_frame..frames {
        let carry = path[t] * object_from_world_key;
        let frame_targets = [carry * biased[0], carry * biased[1]];
        let ik_targets = [0, 1].map(|hand| IkTarget {
            frame: humanoid.hands[hand],
            position: Some(frame_targets[hand].translation.vector),
            rotation: Some(frame_targets[hand].rotation),
            position_weight: settings.position_weight,
            rotation_weight: settings.rotation_weight,
        });
        let mut init = qpos_traj[t * width..(t + 1) * width].to_vec();
        if let Some(previous) = &previous {
            for joint in humanoid.reduced.joints() {
                init[7 + joint] = previous[7 + joint];
            }
        }
        let request = IkRequest {
            qpos_init: &init,
            targets: &ik_targets,
            dofs: &dofs,
            bounds: &bounds,
            reference: None,
        };
        let solution =
            ik::solve_ik_unchecked(&humanoid.kinematics, &request, &ik_settings, &mut workspace);
        out[t * width..(t + 1) * width].copy_from_slice(&solution.qpos);
        locked.targets.push(frame_targets);
        locked
            .position_errors
            .push([solution.position_errors[0], solution.position_errors[1]]);
        locked
            .rotation_errors
            .push([solution.rotation_errors[0], solution.rotation_errors[1]]);
        previous = Some(solution.qpos);
    }
    locked.qpos = out;
    Ok(locked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{arms_forward, standing_g1, trajectory};

    /// A lift: the robot stands still while its recovered arms open and close; the palms
    /// must stay on the contacts carried 0.15 m up (the hands' midpoint path).
    #[test]
    fn palms_follow_the_carried_contacts() {
        let (robot, mut base) = standing_g1(3);
        let width = 36;
        let frames: usize = 40;
        let key: usize = 10;
        arms_forward(&mut base, 0.3, -0.6, 0.5);
        let traj = trajectory(frames, |t| {
            let mut q = base.clone();
            let lift: f64 = (t.saturating_sub(key) as f64) / (frames - key) as f64;
            q[7 + 15] -= 0.5 * lift; // shoulders raise the hands
            q[7 + 22] -= 0.5 * lift;
            q[7 + 16] += 0.2 * (6.0 * lift).sin(); // the recovered arms open and close
            q[7 + 23] -= 0.2 * (6.0 * lift).sin();
            q
        });
        let targets = robot.hand_poses_unchecked(&traj[key * width..(key + 1) * width]);
        let params = TerminalParams::default();
        let locked = contact_locked_reference(
            &robot,
            &traj,
            key,
            &targets,
            None,
            &params,
            &ContactLockSettings::default(),
        )
        .unwrap();
        assert_eq!(&locked.qpos[..key * width], &traj[..key * width]);
        let distance = (targets[1].translation.vector - targets[0].translation.vector).norm()
            - 2.0 * params.inward_bias;
        let path = hands_midpoint_path(&robot, &traj);
        for (t, pose) in path.iter().enumerate().skip(key) {
            let hands = robot.hand_poses_unchecked(&locked.qpos[t * width..(t + 1) * width]);
            let d = (hands[1].translation.vector - hands[0].translation.vector).norm();
            assert!((d - distance).abs() < 5e-3, "frame {t}: {d} vs {distance}");
            let middle = 0.5 * (hands[0].translation.vector + hands[1].translation.vector);
            let expected = pose.translation.vector;
            assert!((middle - expected).norm() < 5e-3, "frame {t}");
        }
    }
}
