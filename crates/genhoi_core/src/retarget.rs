//! Steerable re-targeting (paper Sec. IV-D, Table IV): contact constraints stored in the
//! **object frame** re-optimise one recovered trajectory for a new object pose — terminal
//! solve ([`crate::terminal`]) at the key frame, then tail smoothing ([`crate::smoothing`]).
//! The batch form solves many object poses in parallel (rayon).

use nalgebra::Isometry3;
use rayon::prelude::*;

use crate::error::{check_finite, Error, Result};
use crate::lm::Workspace;
use crate::reduced::Humanoid;
use crate::smoothing::{blend_tail, RootPath, TailBlend};
use crate::terminal::{
    biased_targets, solve_terminal_unchecked, terminal_bounds, TerminalParams, TerminalResult,
};

/// Hand contact poses in the object frame and the key frame they apply to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerminalConstraints {
    /// `object_from_hand` for [left, right]: the contact poses `T*_e` expressed in the object frame.
    pub object_from_hands: [Isometry3<f64>; 2],
    /// Index of the key (terminal interaction) frame in the trajectory.
    pub key_frame: usize,
}

/// A re-targeted trajectory and its terminal solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Retargeted {
    /// `T × qpos_len`, row-major.
    pub qpos: Vec<f64>,
    pub terminal: TerminalResult,
}

/// Checks the trajectory (shape, key frame, every row) and then `window`.
fn check_inputs(
    humanoid: &Humanoid,
    qpos_traj: &[f64],
    constraints: &TerminalConstraints,
    window: usize,
) -> Result<()> {
    let kinematics = &humanoid.kinematics;
    kinematics.trajectory_frames("qpos_traj", qpos_traj, constraints.key_frame)?;
    kinematics.check_trajectory_rows("qpos_traj", qpos_traj)?;
    if window == 0 {
        return Err(Error::invalid("window", "must be at least 1"));
    }
    Ok(())
}

/// Checks the object-frame hand contacts.
fn check_object_from_hands(constraints: &TerminalConstraints) -> Result<()> {
    for (k, pose) in constraints.object_from_hands.iter().enumerate() {
        check_pose(&format!("object_from_hands[{k}]"), pose)?;
    }
    Ok(())
}

fn check_pose(name: &str, pose: &Isometry3<f64>) -> Result<()> {
    check_finite(name, pose.translation.vector.as_slice())?;
    check_finite(name, pose.rotation.coords.as_slice())
}

/// What re-targeting re-optimises for each object pose: one recovered trajectory with its
/// object-frame contacts, the terminal problem's parameters, and the tail smoothing's window and
/// root path.
#[derive(Debug, Clone, Copy)]
pub struct RetargetRequest<'a> {
    /// `T × qpos_len`, row-major.
    pub qpos_traj: &'a [f64],
    pub constraints: &'a TerminalConstraints,
    pub params: &'a TerminalParams,
    /// Tail-smoothing window `K` (frames, ≥ 1).
    pub window: usize,
    pub root_path: RootPath,
}

/// A checked request with its terminal bounds, re-targeted per object pose.
struct Retargeting<'a> {
    humanoid: &'a Humanoid,
    request: RetargetRequest<'a>,
    bounds: Vec<(f64, f64)>,
}

impl<'a> Retargeting<'a> {
    /// Checks the trajectory, `window` and the object-frame contacts.
    fn new(humanoid: &'a Humanoid, request: &RetargetRequest<'a>) -> Result<Self> {
        check_inputs(
            humanoid,
            request.qpos_traj,
            request.constraints,
            request.window,
        )?;
        check_object_from_hands(request.constraints)?;
        let bounds = terminal_bounds(humanoid, request.params)?;
        Ok(Self {
            humanoid,
            request: *request,
            bounds,
        })
    }

    /// Terminal solve for the object at `world_from_object`, then tail smoothing toward it.
    fn run(
        &self,
        world_from_object: &Isometry3<f64>,
        workspace: &mut Workspace,
    ) -> Result<Retargeted> {
        let humanoid = self.humanoid;
        let request = &self.request;
        let width = humanoid.kinematics.qpos_len();
        let targets = request
            .constraints
            .object_from_hands
            .map(|object_from_hand| world_from_object * object_from_hand);
        let biased = biased_targets(&targets, request.params.inward_bias)?;
        let key = request.constraints.key_frame;
        let qpos_ref = &request.qpos_traj[key * width..(key + 1) * width];
        let terminal = solve_terminal_unchecked(
            humanoid,
            qpos_ref,
            &biased,
            &self.bounds,
            request.params,
            workspace,
        );
        let tail = TailBlend {
            key_frame: key,
            state_opt: &terminal.state,
            window: request.window,
            bounds: &self.bounds,
            root_path: request.root_path,
        };
        let qpos = blend_tail(humanoid, request.qpos_traj, &tail);
        Ok(Retargeted { qpos, terminal })
    }
}

/// Re-targets `request` to an object at `world_from_object`.
pub fn retarget(
    humanoid: &Humanoid,
    request: &RetargetRequest<'_>,
    world_from_object: &Isometry3<f64>,
) -> Result<Retargeted> {
    check_pose("world_from_object", world_from_object)?;
    Retargeting::new(humanoid, request)?.run(world_from_object, &mut Workspace::default())
}

/// [`retarget`] for many object poses, in parallel; results in the order of `world_from_objects`.
pub fn retarget_batch(
    humanoid: &Humanoid,
    request: &RetargetRequest<'_>,
    world_from_objects: &[Isometry3<f64>],
) -> Result<Vec<Retargeted>> {
    for (k, pose) in world_from_objects.iter().enumerate() {
        check_pose(&format!("world_from_objects[{k}]"), pose)?;
    }
    let job = Retargeting::new(humanoid, request)?;
    world_from_objects
        .par_iter()
        .map_init(Workspace::default, |workspace, pose| {
            job.run(pose, workspace)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{standing_g1, trajectory};
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    #[test]
    fn moved_object_moves_the_hands_with_it() {
        let (robot, base) = standing_g1(8);
        let width = 36;
        let traj = trajectory(150, |t| {
            let mut q = base.clone();
            q[0] = 0.002 * t as f64;
            q[7 + 14] = 0.2;
            q[7 + 15] = -0.3; // shoulders forward a little
            q[7 + 22] = -0.3;
            q
        });
        let key = 120;
        let hands = robot.hand_poses_unchecked(&traj[key * width..(key + 1) * width]);
        let world_from_object =
            Isometry3::from_parts(Translation3::new(0.5, 0.0, 0.8), UnitQuaternion::identity());
        let constraints = TerminalConstraints {
            object_from_hands: hands.map(|h| world_from_object.inverse() * h),
            key_frame: key,
        };
        let params = TerminalParams {
            inward_bias: 0.0,
            ..TerminalParams::default()
        };
        let shift = Vector3::new(0.05, 0.04, -0.03);
        let moved = Isometry3::from_parts(
            Translation3::from(world_from_object.translation.vector + shift),
            UnitQuaternion::identity(),
        );
        let request = RetargetRequest {
            qpos_traj: &traj,
            constraints: &constraints,
            params: &params,
            window: 90,
            root_path: RootPath::Offset,
        };
        let result = retarget(&robot, &request, &moved).unwrap();
        let new_hands = robot.hand_poses_unchecked(&result.qpos[key * width..(key + 1) * width]);
        for (new, old) in new_hands.iter().zip(&hands) {
            let moved_by = new.translation.vector - old.translation.vector;
            assert!((moved_by - shift).norm() < 0.01, "{moved_by} vs {shift}");
        }
        let batch = retarget_batch(&robot, &request, &[world_from_object, moved]).unwrap();
        assert_eq!(batch[1], result);
        // The original pose keeps the key frame (up to the regulariser's zero pull).
        let same = robot.hand_poses_unchecked(&batch[0].qpos[key * width..(key + 1) * width]);
        assert!((same[0].translation.vector - hands[0].translation.vector).norm() < 1e-9);
    }
}
