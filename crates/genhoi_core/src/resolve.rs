//! Online terminal re-solve at the walk → stance handover (issue 11 item 5).
//!
//! The walk leaves a root error (the paper's main failure cause). At the handover the terminal
//! problem is solved again with the root x, y and yaw pinned to the measured pelvis
//! ([`crate::terminal::solve_terminal_pinned`]: bounds collapsed to the measured values) from
//! the reference's key frame (its height, roll, pitch, legs and other joints), so the hands
//! still meet the extracted contacts from where the robot actually stands; then the rest of the
//! reference is re-blended from the current state to the new optimum with a quintic lasting at
//! least `blend_s` ([`crate::smoothing::resolve_blend`]). Optionally the frames after the (new)
//! key frame are contact-locked again ([`crate::contact_lock`]) around the new optimum.

use nalgebra::Isometry3;

use crate::contact_lock::{contact_locked_reference, ContactLockSettings};
use crate::error::{Error, Result};
use crate::reduced::{wrap_angle, Humanoid, YAW};
use crate::smoothing::{resolve_blend, ResolveBlend};
use crate::terminal::{solve_terminal_pinned, RootPin, TerminalParams, TerminalResult};

/// What the frames after the key frame do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PostContact {
    /// The key frame's correction as a constant offset (the paper's smoothing, Appendix C).
    #[default]
    Offset,
    /// Hands locked on the contacts carried with the object ([`crate::contact_lock`]).
    ContactLocked,
}

impl PostContact {
    /// Parses `"offset"` or `"contact_locked"`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "offset" => Ok(PostContact::Offset),
            "contact_locked" => Ok(PostContact::ContactLocked),
            other => Err(Error::invalid(
                "post_contact",
                format!("'offset' or 'contact_locked', got '{other}'"),
            )),
        }
    }
}

/// Result of [`resolve_from_state`].
#[derive(Debug, Clone, PartialEq)]
pub struct Resolved {
    /// The new reference and its key frame.
    pub blend: ResolveBlend,
    /// The pinned terminal solve.
    pub terminal: TerminalResult,
    /// Measured minus reference key-frame root `[dx (m), dy (m), dyaw (rad, wrapped)]`.
    pub root_correction: [f64; 3],
}

/// The re-solve: `reference` (`T × qpos_len`), its `key_frame`, the current reference frame
/// `now_frame` (fractional), the `measured` configuration, the un-biased world contacts
/// `targets`, the terminal params, the frame rate and the minimum blend duration (s).
#[allow(clippy::too_many_arguments)]
pub fn resolve_from_state(
    humanoid: &Humanoid,
    reference: &[f64],
    key_frame: usize,
    now_frame: f64,
    measured: &[f64],
    targets: &[Isometry3<f64>; 2],
    params: &TerminalParams,
    fps: f64,
    blend_s: f64,
    post_contact: PostContact,
) -> Result<Resolved> {
    let width = humanoid.kinematics.qpos_len();
    humanoid
        .kinematics
        .trajectory_frames("reference_qpos", reference, key_frame)?;
    humanoid.kinematics.check_qpos("measured_qpos", measured)?;
    let key_qpos = &reference[key_frame * width..(key_frame + 1) * width];
    let pin = RootPin::of_qpos(measured);
    let terminal = solve_terminal_pinned(humanoid, key_qpos, targets, params, &pin)?;
    let key_state = humanoid.state_from_qpos(key_qpos)?;
    let root_correction = [
        pin.x - key_state[0],
        pin.y - key_state[1],
        wrap_angle(pin.yaw - key_state[YAW]),
    ];
    let mut blend = resolve_blend(
        humanoid,
        reference,
        key_frame,
        now_frame,
        measured,
        &terminal.qpos,
        fps,
        blend_s,
    )?;
    if post_contact == PostContact::ContactLocked {
        blend.qpos = contact_locked_reference(
            humanoid,
            &blend.qpos,
            blend.key_frame,
            targets,
            None,
            params,
            &ContactLockSettings::default(),
        )?
        .qpos;
    }
    Ok(Resolved {
        blend,
        terminal,
        root_correction,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{arms_forward, standing_g1, trajectory};

    #[test]
    fn resolve_pins_the_measured_root_and_reaches_the_contacts() {
        let (robot, mut base) = standing_g1(8);
        let width = 36;
        let frames = 90;
        let key = 60;
        arms_forward(&mut base, 0.2, -0.5, 0.6);
        let traj = trajectory(frames, |t| {
            let mut q = base.clone();
            q[0] = 0.01 * (t.min(40) as f64);
            q
        });
        let targets = robot.hand_poses_unchecked(&traj[key * width..(key + 1) * width]);
        let mut measured = traj[45 * width..46 * width].to_vec();
        measured[0] -= 0.06;
        measured[1] += 0.04;
        let params = TerminalParams {
            inward_bias: 0.0,
            ..TerminalParams::default()
        };
        let resolved = resolve_from_state(
            &robot,
            &traj,
            key,
            45.0,
            &measured,
            &targets,
            &params,
            30.0,
            0.5,
            PostContact::ContactLocked,
        )
        .unwrap();
        assert_eq!(resolved.terminal.state[0], measured[0]);
        assert_eq!(resolved.terminal.state[1], measured[1]);
        assert!((resolved.root_correction[0] + 0.06).abs() < 1e-12);
        assert!((resolved.root_correction[1] - 0.04).abs() < 1e-12);
        let q = &resolved.blend.qpos[key * width..(key + 1) * width];
        assert_eq!((q[0], q[1]), (measured[0], measured[1]));
        let hands = robot.hand_poses_unchecked(q);
        for k in 0..2 {
            let error = (hands[k].translation.vector - targets[k].translation.vector).norm();
            assert!(error < 0.02, "hand {k}: {error}");
        }
    }
}
