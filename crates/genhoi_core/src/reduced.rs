//! The paper's reduced terminal state (eq. 2) and the two-hand model built on it.
//!
//! `h = [x, y, z, yaw, waist_pitch, q_L (arm joints), q_R (arm joints)]`: root position,
//! ZYX-Euler yaw of the root, the waist pitch joint and the arm joints of both sides. Root
//! roll and pitch, legs and the other waist joints are held at a reference configuration.

use nalgebra::{Isometry3, UnitQuaternion};

use crate::error::{check_finite, expect_len, Error, Result};
use crate::kinematics::{Dof, Frame, Kinematics};

/// Which joints make up the reduced state (indices into the joint order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReducedState {
    pub waist_pitch: usize,
    pub left_arm: Vec<usize>,
    pub right_arm: Vec<usize>,
}

/// Index of yaw in the reduced state.
pub const YAW: usize = 3;
/// Index of the waist pitch in the reduced state.
pub const WAIST_PITCH: usize = 4;

/// Wraps an angle to `[-π, π)`.
pub fn wrap_angle(angle: f64) -> f64 {
    (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

impl ReducedState {
    /// Length of the reduced state (19 for the G1).
    pub fn len(&self) -> usize {
        5 + self.left_arm.len() + self.right_arm.len()
    }

    /// Never empty (it always holds the root coordinates); for clippy's `len` rule.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The degrees of freedom in state order.
    pub fn dofs(&self) -> Vec<Dof> {
        let mut dofs = vec![
            Dof::RootX,
            Dof::RootY,
            Dof::RootZ,
            Dof::RootYaw,
            Dof::Joint(self.waist_pitch),
        ];
        dofs.extend(self.left_arm.iter().map(|&j| Dof::Joint(j)));
        dofs.extend(self.right_arm.iter().map(|&j| Dof::Joint(j)));
        dofs
    }

    /// Joint indices in state order after the four root coordinates (waist, left, right).
    pub fn joints(&self) -> impl Iterator<Item = usize> + '_ {
        std::iter::once(self.waist_pitch)
            .chain(self.left_arm.iter().copied())
            .chain(self.right_arm.iter().copied())
    }

    /// Fails unless every joint index is below `joint_count` and none repeats.
    pub fn check(&self, joint_count: usize) -> Result<()> {
        let joints: Vec<usize> = self.joints().collect();
        for (k, &j) in joints.iter().enumerate() {
            if j >= joint_count {
                return Err(Error::invalid(
                    "reduced_state",
                    format!("joint index {j} out of range ({joint_count} joints)"),
                ));
            }
            if joints[..k].contains(&j) {
                return Err(Error::invalid(
                    "reduced_state",
                    format!("joint index {j} appears twice"),
                ));
            }
        }
        Ok(())
    }

    /// Reduced state of a full `qpos` (unvalidated).
    pub fn from_qpos(&self, qpos: &[f64], out: &mut [f64]) {
        out[..3].copy_from_slice(&qpos[..3]);
        out[YAW] = Kinematics::root_pose(qpos).rotation.euler_angles().2;
        for (slot, joint) in out[WAIST_PITCH..].iter_mut().zip(self.joints()) {
            *slot = qpos[7 + joint];
        }
    }

    /// Full `qpos` from a reference configuration and a reduced state: root roll and pitch
    /// (ZYX Euler) and every other joint come from `qpos_ref`.
    pub fn to_qpos(&self, qpos_ref: &[f64], state: &[f64], out: &mut [f64]) {
        out.copy_from_slice(qpos_ref);
        out[..3].copy_from_slice(&state[..3]);
        let (roll, pitch, _) = Kinematics::root_pose(qpos_ref).rotation.euler_angles();
        let q = UnitQuaternion::from_euler_angles(roll, pitch, state[YAW]);
        Kinematics::set_root_rotation(out, &q);
        for (value, joint) in state[WAIST_PITCH..].iter().zip(self.joints()) {
            out[7 + joint] = *value;
        }
    }
}

/// Side of a hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hand {
    Left = 0,
    Right = 1,
}

/// A humanoid with two hand contact frames and its reduced state: everything the terminal
/// problem needs, with the kinematic chains of the hands cached.
#[derive(Debug, Clone)]
pub struct Humanoid {
    pub kinematics: Kinematics,
    /// Left and right hand contact frames.
    pub hands: [Frame; 2],
    pub reduced: ReducedState,
    chains: [Vec<usize>; 2],
    dofs: Vec<Dof>,
    /// Sole points of both feet (their ground-plane hull is the support polygon); may be empty.
    support: Vec<Frame>,
    support_chains: Vec<Vec<usize>>,
}

/// Poses of both hands and their Jacobians with respect to the reduced state.
#[derive(Debug, Clone)]
pub struct HandJacobians {
    /// World poses [left, right].
    pub poses: [Isometry3<f64>; 2],
    /// Column-major `(6, n)` per hand, rows `[v; ω]` in the world frame, `n` = reduced length.
    pub jacobians: [Vec<f64>; 2],
}

impl Humanoid {
    /// Bundles a model with hand frames and a reduced-state definition, validating both.
    pub fn new(kinematics: Kinematics, hands: [Frame; 2], reduced: ReducedState) -> Result<Self> {
        for frame in &hands {
            kinematics.check_frame(frame)?;
        }
        reduced.check(kinematics.joint_count())?;
        let chains = [
            kinematics.chain(hands[0].link),
            kinematics.chain(hands[1].link),
        ];
        let dofs = reduced.dofs();
        Ok(Self {
            kinematics,
            hands,
            reduced,
            chains,
            dofs,
            support: Vec::new(),
            support_chains: Vec::new(),
        })
    }

    /// The same humanoid with a support model: sole points of both feet (frames fixed to the
    /// foot links) whose ground-plane convex hull is the support polygon when both feet are
    /// down (needed by the balance term of [`crate::com`]). At least three points.
    pub fn with_support(mut self, support: Vec<Frame>) -> Result<Self> {
        crate::com::check_support(&self.kinematics, &support)?;
        self.support_chains = support
            .iter()
            .map(|frame| self.kinematics.chain(frame.link))
            .collect();
        self.support = support;
        Ok(self)
    }

    /// The sole points (empty without a support model).
    pub fn support(&self) -> &[Frame] {
        &self.support
    }

    /// Kinematic chains of the sole points' links (as [`Kinematics::chain`]).
    pub fn support_chains(&self) -> &[Vec<usize>] {
        &self.support_chains
    }

    /// Length of the reduced state.
    pub fn state_len(&self) -> usize {
        self.dofs.len()
    }

    /// World poses of both hand frames (unvalidated).
    pub fn hand_poses_unchecked(&self, qpos: &[f64]) -> [Isometry3<f64>; 2] {
        [
            self.kinematics.frame_pose_unchecked(qpos, &self.hands[0]),
            self.kinematics.frame_pose_unchecked(qpos, &self.hands[1]),
        ]
    }

    /// World poses of both hand frames, validated.
    pub fn hand_poses(&self, qpos: &[f64]) -> Result<[Isometry3<f64>; 2]> {
        self.kinematics.check_qpos("qpos", qpos)?;
        Ok(self.hand_poses_unchecked(qpos))
    }

    /// Hand poses and Jacobians w.r.t. the reduced state into caller buffers (unvalidated):
    /// `scratch` at least as long as the longest hand chain, `jacobians` `6 * state_len` each.
    pub fn hand_jacobians_into(
        &self,
        qpos: &[f64],
        scratch: &mut [Isometry3<f64>],
        jacobians: [&mut [f64]; 2],
    ) -> [Isometry3<f64>; 2] {
        let [left, right] = jacobians;
        let mut hand = |k: usize, out: &mut [f64]| {
            self.kinematics.frame_jacobian_unchecked(
                qpos,
                &self.hands[k],
                &self.chains[k],
                scratch,
                &self.dofs,
                out,
            )
        };
        [hand(0, left), hand(1, right)]
    }

    /// Longest hand chain length (scratch size for [`Self::hand_jacobians_into`]).
    pub fn scratch_len(&self) -> usize {
        self.chains[0].len().max(self.chains[1].len())
    }

    /// Hand poses and Jacobians w.r.t. the reduced state, validated.
    pub fn hand_jacobians(&self, qpos: &[f64]) -> Result<HandJacobians> {
        self.kinematics.check_qpos("qpos", qpos)?;
        let mut scratch = vec![Isometry3::identity(); self.scratch_len()];
        let mut left = vec![0.0; 6 * self.state_len()];
        let mut right = vec![0.0; 6 * self.state_len()];
        let poses = self.hand_jacobians_into(qpos, &mut scratch, [&mut left, &mut right]);
        Ok(HandJacobians {
            poses,
            jacobians: [left, right],
        })
    }

    /// Reduced state of `qpos`, validated.
    pub fn state_from_qpos(&self, qpos: &[f64]) -> Result<Vec<f64>> {
        self.kinematics.check_qpos("qpos", qpos)?;
        let mut state = vec![0.0; self.state_len()];
        self.reduced.from_qpos(qpos, &mut state);
        Ok(state)
    }

    /// Full `qpos` from a reference and a reduced state, validated.
    pub fn qpos_from_state(&self, qpos_ref: &[f64], state: &[f64]) -> Result<Vec<f64>> {
        self.kinematics.check_qpos("qpos_ref", qpos_ref)?;
        expect_len("state", state.len(), self.state_len())?;
        check_finite("state", state)?;
        let mut out = vec![0.0; qpos_ref.len()];
        self.reduced.to_qpos(qpos_ref, state, &mut out);
        Ok(out)
    }
}
