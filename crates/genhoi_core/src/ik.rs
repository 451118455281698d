//! General multi-frame inverse kinematics on the bounded Levenberg–Marquardt solver.
//!
//! Unknowns: any subset of [`Dof`]s of a floating-base [`Kinematics`] model. Root rotation
//! DoFs are ZYX-Euler angles (`R = Rz(yaw) Ry(pitch) Rx(roll)`), matching
//! [`Kinematics::frame_jacobian_unchecked`]; coordinates not chosen are held at `qpos_init`.
//!
//! Residual, stacked in target order then the regularisation:
//! - per target with a position: `√w_p (p − p*)` (m);
//! - per target with a rotation: `√w_R Log(R*ᵀ R)` (rad; paper eq. 4);
//! - if `regularization > 0`: `√w_reg (x − x_ref)` with `x_ref` the chosen DoFs of the
//!   reference configuration (by default `qpos_init`): keeps under-determined IK well posed.
//!   This block is handed to the solver as its analytic Tikhonov term
//!   ([`LeastSquares::regularization`]) rather than as residual rows.
//!
//! Jacobian: position rows `√w_p J_v`, rotation rows `√w_R J_r⁻¹(φ) Rᵀ J_ω` (world-frame
//! angular Jacobian rotated into the frame, times the inverse right Jacobian of `Log`).

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use crate::error::{check_finite, check_non_negative, Error, Result};
use crate::kinematics::{Dof, Frame, Kinematics};
use crate::lm::{self, LeastSquares, LmOptions, Summary, Workspace};
use crate::so3;

/// One frame to place: a position target, a rotation target, or both.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkTarget {
    pub frame: Frame,
    /// World position of the frame origin (m), if constrained.
    pub position: Option<Vector3<f64>>,
    /// World orientation of the frame, if constrained.
    pub rotation: Option<UnitQuaternion<f64>>,
    /// Weight `w_p` of the position error (per m², ≥ 0).
    pub position_weight: f64,
    /// Weight `w_R` of the rotation error (per rad², ≥ 0).
    pub rotation_weight: f64,
}

/// Which side of its box a coordinate ended on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundSide {
    Lower,
    Upper,
}

/// A coordinate that ended on a bound: its index in the DoF list and the side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActiveBound {
    pub index: usize,
    pub side: BoundSide,
}

/// The IK problem besides the model and the targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSettings {
    /// Weight `w_reg` of `x − x_ref` (0 disables the term).
    pub regularization: f64,
    pub options: LmOptions,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self {
            regularization: 0.0,
            options: LmOptions::default(),
        }
    }
}

/// What an IK solve starts from, places and moves: the problem besides the model and the
/// [`IkSettings`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkRequest<'a> {
    /// Start configuration (MuJoCo layout); the coordinates not in `dofs` keep its values.
    pub qpos_init: &'a [f64],
    pub targets: &'a [IkTarget],
    /// The coordinates solved for (no repeats).
    pub dofs: &'a [Dof],
    /// One `(lower, upper)` per DoF (see [`default_bounds`]); the start is projected onto them.
    pub bounds: &'a [(f64, f64)],
    /// Configuration the regularisation pulls toward; `None` = `qpos_init`.
    pub reference: Option<&'a [f64]>,
}

/// Result of [`solve_ik`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Solved full configuration (MuJoCo layout).
    pub qpos: Vec<f64>,
    /// Solved values of the chosen DoFs, in the order given.
    pub state: Vec<f64>,
    pub summary: Summary,
    /// Per target `‖p − p*‖` (m), 0 when the target has no position.
    pub position_errors: Vec<f64>,
    /// Per target `‖Log(R*ᵀ R)‖` (rad), 0 when the target has no rotation.
    pub rotation_errors: Vec<f64>,
    /// Coordinates on a bound at the solution (within 1e-12 m or rad).
    pub active_bounds: Vec<ActiveBound>,
}

/// Default bounds of a DoF list: URDF limits for joints, unbounded root coordinates.
pub fn default_bounds(kinematics: &Kinematics, dofs: &[Dof]) -> Vec<(f64, f64)> {
    dofs.iter()
        .map(|dof| match *dof {
            Dof::Joint(index) => kinematics.joint_limits()[index],
            _ => (f64::NEG_INFINITY, f64::INFINITY),
        })
        .collect()
}

/// Values of `dofs` in a configuration (root rotations as ZYX-Euler angles). Unvalidated.
pub fn state_from_qpos(qpos: &[f64], dofs: &[Dof], out: &mut [f64]) {
    let (roll, pitch, yaw) = Kinematics::root_pose(qpos).rotation.euler_angles();
    for (slot, dof) in out.iter_mut().zip(dofs) {
        *slot = match *dof {
            Dof::RootX => qpos[0],
            Dof::RootY => qpos[1],
            Dof::RootZ => qpos[2],
            Dof::RootRoll => roll,
            Dof::RootPitch => pitch,
            Dof::RootYaw => yaw,
            Dof::Joint(index) => qpos[7 + index],
        };
    }
}

/// The least-squares form of an IK problem (see the module docs), usable with [`lm::solve`].
#[derive(Debug, Clone)]
pub struct IkProblem<'a> {
    kinematics: &'a Kinematics,
    targets: &'a [IkTarget],
    dofs: &'a [Dof],
    /// Configuration the unchosen coordinates come from.
    base: Vec<f64>,
    /// ZYX-Euler angles of the base root rotation.
    base_euler: [f64; 3],
    rotates_root: bool,
    regularization: f64,
    reference: Vec<f64>,
    chains: Vec<Vec<usize>>,
    scratch: Vec<Isometry3<f64>>,
    frame_jacobian: Vec<f64>,
    qpos: Vec<f64>,
    residual_count: usize,
}

impl<'a> IkProblem<'a> {
    /// Builds the problem. Unvalidated (see [`solve_ik`] for the checks); `reference` has
    /// one value per DoF.
    pub fn new(
        kinematics: &'a Kinematics,
        qpos_init: &[f64],
        targets: &'a [IkTarget],
        dofs: &'a [Dof],
        regularization: f64,
        reference: Vec<f64>,
    ) -> Self {
        let chains: Vec<Vec<usize>> = targets
            .iter()
            .map(|t| kinematics.chain(t.frame.link))
            .collect();
        let longest = chains.iter().map(Vec::len).max().unwrap_or(1);
        let (roll, pitch, yaw) = Kinematics::root_pose(qpos_init).rotation.euler_angles();
        let rows: usize = targets
            .iter()
            .map(|t| 3 * usize::from(t.position.is_some()) + 3 * usize::from(t.rotation.is_some()))
            .sum();
        Self {
            kinematics,
            targets,
            dofs,
            base: qpos_init.to_vec(),
            base_euler: [roll, pitch, yaw],
            rotates_root: dofs
                .iter()
                .any(|d| matches!(d, Dof::RootRoll | Dof::RootPitch | Dof::RootYaw)),
            regularization: regularization.max(0.0),
            reference,
            chains,
            scratch: vec![Isometry3::identity(); longest],
            frame_jacobian: vec![0.0; 6 * dofs.len()],
            qpos: qpos_init.to_vec(),
            residual_count: rows,
        }
    }

    /// Writes the configuration of state `x` into `out` (length `qpos_len`).
    pub fn qpos_into(&self, x: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&self.base);
        let mut euler = self.base_euler;
        for (value, dof) in x.iter().zip(self.dofs) {
            match *dof {
                Dof::RootX => out[0] = *value,
                Dof::RootY => out[1] = *value,
                Dof::RootZ => out[2] = *value,
                Dof::RootRoll => euler[0] = *value,
                Dof::RootPitch => euler[1] = *value,
                Dof::RootYaw => euler[2] = *value,
                Dof::Joint(index) => out[7 + index] = *value,
            }
        }
        if self.rotates_root {
            let q = UnitQuaternion::from_euler_angles(euler[0], euler[1], euler[2]);
            Kinematics::set_root_rotation(out, &q);
        }
    }

    /// Position and rotation error of every target at state `x`: `(‖p − p*‖, ‖Log‖)`.
    pub fn errors(&mut self, x: &[f64]) -> Vec<(f64, f64)> {
        let mut qpos = std::mem::take(&mut self.qpos);
        self.qpos_into(x, &mut qpos);
        let errors = self
            .targets
            .iter()
            .map(|target| {
                let pose = self.kinematics.frame_pose_unchecked(&qpos, &target.frame);
                let position = target
                    .position
                    .map_or(0.0, |p| (pose.translation.vector - p).norm());
                let rotation = target
                    .rotation
                    .map_or(0.0, |r| so3::log(&(r.inverse() * pose.rotation)).norm());
                (position, rotation)
            })
            .collect();
        self.qpos = qpos;
        errors
    }
}

impl LeastSquares for IkProblem<'_> {
    fn parameter_count(&self) -> usize {
        self.dofs.len()
    }

    fn residual_count(&self) -> usize {
        self.residual_count
    }

    fn regularization(&self) -> Option<(f64, &[f64])> {
        (self.regularization > 0.0).then_some((self.regularization, self.reference.as_slice()))
    }

    fn evaluate(&mut self, x: &[f64], residual: &mut [f64], mut jacobian: Option<&mut [f64]>) {
        let n = self.dofs.len();
        let m = self.residual_count;
        let mut qpos = std::mem::take(&mut self.qpos);
        self.qpos_into(x, &mut qpos);
        let mut row = 0;
        for (target, chain) in self.targets.iter().zip(&self.chains) {
            let pose = match jacobian {
                Some(_) => self.kinematics.frame_jacobian_unchecked(
                    &qpos,
                    &target.frame,
                    chain,
                    &mut self.scratch,
                    self.dofs,
                    &mut self.frame_jacobian,
                ),
                None => self.kinematics.frame_pose_unchecked(&qpos, &target.frame),
            };
            if let Some(position) = target.position {
                let w = target.position_weight.sqrt();
                let error = pose.translation.vector - position;
                for axis in 0..3 {
                    residual[row + axis] = w * error[axis];
                }
                if let Some(jac) = jacobian.as_deref_mut() {
                    for column in 0..n {
                        for axis in 0..3 {
                            jac[column * m + row + axis] =
                                w * self.frame_jacobian[6 * column + axis];
                        }
                    }
                }
                row += 3;
            }
            if let Some(rotation) = target.rotation {
                let w = target.rotation_weight.sqrt();
                let phi = so3::log(&(rotation.inverse() * pose.rotation));
                for axis in 0..3 {
                    residual[row + axis] = w * phi[axis];
                }
                if let Some(jac) = jacobian.as_deref_mut() {
                    // d φ = J_r⁻¹(φ) Rᵀ ω.
                    let map = so3::right_jacobian_inverse(&phi)
                        * pose.rotation.to_rotation_matrix().matrix().transpose();
                    for column in 0..n {
                        let omega = Vector3::new(
                            self.frame_jacobian[6 * column + 3],
                            self.frame_jacobian[6 * column + 4],
                            self.frame_jacobian[6 * column + 5],
                        );
                        let d = map * omega;
                        for axis in 0..3 {
                            jac[column * m + row + axis] = w * d[axis];
                        }
                    }
                }
                row += 3;
            }
        }
        self.qpos = qpos;
    }
}

/// Validates an IK problem: qpos, frames, DoFs (no repeats), bounds, weights, targets, settings,
/// reference.
pub fn check_problem(
    kinematics: &Kinematics,
    request: &IkRequest<'_>,
    settings: &IkSettings,
) -> Result<()> {
    let dofs = request.dofs;
    let bounds = request.bounds;
    kinematics.check_qpos("qpos_init", request.qpos_init)?;
    kinematics.check_dofs(dofs)?;
    for (k, dof) in dofs.iter().enumerate() {
        if dofs[..k].contains(dof) {
            return Err(Error::invalid("dofs", format!("{dof:?} is listed twice")));
        }
    }
    if bounds.len() != dofs.len() {
        return Err(Error::shape(
            "bounds",
            format!("{} (lower, upper) pairs", dofs.len()),
            format!("{}", bounds.len()),
        ));
    }
    for (k, (lower, upper)) in bounds.iter().enumerate() {
        if lower.is_nan() || upper.is_nan() || lower > upper {
            return Err(Error::invalid(
                "bounds",
                format!(
                    "entry {k} ({dof:?}): need lower <= upper, got [{lower}, {upper}]",
                    dof = dofs[k]
                ),
            ));
        }
    }
    for (k, target) in request.targets.iter().enumerate() {
        kinematics.check_frame(&target.frame)?;
        let name = format!("targets[{k}]");
        check_finite(
            &name,
            target.frame.link_from_frame.translation.vector.as_slice(),
        )?;
        check_finite(
            &name,
            target.frame.link_from_frame.rotation.coords.as_slice(),
        )?;
        if let Some(p) = target.position {
            check_finite(&format!("targets[{k}].position"), p.as_slice())?;
        }
        if let Some(r) = target.rotation {
            check_finite(&format!("targets[{k}].rotation"), r.coords.as_slice())?;
        }
        for (weight, label) in [
            (target.position_weight, "position_weight"),
            (target.rotation_weight, "rotation_weight"),
        ] {
            check_non_negative(&format!("targets[{k}].{label}"), weight)?;
        }
    }
    check_non_negative("regularization", settings.regularization)?;
    if settings.options.max_iterations == 0 {
        return Err(Error::invalid("max_iterations", "must be at least 1"));
    }
    settings.options.check_tolerances()?;
    if let Some(reference) = request.reference {
        kinematics.check_qpos("reference", reference)?;
    }
    Ok(())
}

/// Solves a multi-frame IK problem from `request.qpos_init`, regularised toward
/// `request.reference`, after [`check_problem`].
pub fn solve_ik(
    kinematics: &Kinematics,
    request: &IkRequest<'_>,
    settings: &IkSettings,
) -> Result<IkSolution> {
    check_problem(kinematics, request, settings)?;
    Ok(solve_ik_unchecked(
        kinematics,
        request,
        settings,
        &mut Workspace::default(),
    ))
}

/// [`solve_ik`] without validation, reusing a solver workspace.
pub fn solve_ik_unchecked(
    kinematics: &Kinematics,
    request: &IkRequest<'_>,
    settings: &IkSettings,
    workspace: &mut Workspace,
) -> IkSolution {
    let IkRequest {
        qpos_init,
        targets,
        dofs,
        bounds,
        reference,
    } = *request;
    let n = dofs.len();
    let mut x = vec![0.0; n];
    state_from_qpos(qpos_init, dofs, &mut x);
    let mut reference_state = vec![0.0; n];
    state_from_qpos(reference.unwrap_or(qpos_init), dofs, &mut reference_state);
    let lower: Vec<f64> = bounds.iter().map(|b| b.0).collect();
    let upper: Vec<f64> = bounds.iter().map(|b| b.1).collect();
    let mut problem = IkProblem::new(
        kinematics,
        qpos_init,
        targets,
        dofs,
        settings.regularization,
        reference_state,
    );
    let summary = lm::solve(
        &mut problem,
        &mut x,
        &lower,
        &upper,
        &settings.options,
        workspace,
    );
    let mut qpos = vec![0.0; qpos_init.len()];
    problem.qpos_into(&x, &mut qpos);
    let errors = problem.errors(&x);
    IkSolution {
        qpos,
        active_bounds: active_bounds(&x, &lower, &upper),
        state: x,
        summary,
        position_errors: errors.iter().map(|e| e.0).collect(),
        rotation_errors: errors.iter().map(|e| e.1).collect(),
    }
}

/// Coordinates within 1e-12 of a bound.
pub fn active_bounds(x: &[f64], lower: &[f64], upper: &[f64]) -> Vec<ActiveBound> {
    let mut out = Vec::new();
    for (index, value) in x.iter().enumerate() {
        if *value <= lower[index] + 1e-12 {
            out.push(ActiveBound {
                index,
                side: BoundSide::Lower,
            });
        } else if *value >= upper[index] - 1e-12 {
            out.push(ActiveBound {
                index,
                side: BoundSide::Upper,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{
        all_dofs, assert_errors_below, g1, random_qpos, random_root_rotation, Lcg,
    };

    /// Targets for both hands at their poses in `goal`, with the given weights.
    fn hand_targets(
        robot: &crate::Humanoid,
        goal: &[f64],
        position_weight: f64,
        rotation_weight: f64,
    ) -> Vec<IkTarget> {
        robot
            .hands
            .iter()
            .map(|frame| {
                let pose = robot.kinematics.frame_pose_unchecked(goal, frame);
                IkTarget {
                    frame: *frame,
                    position: Some(pose.translation.vector),
                    rotation: Some(pose.rotation),
                    position_weight,
                    rotation_weight,
                }
            })
            .collect()
    }

    #[test]
    fn residual_jacobian_matches_central_differences() {
        let robot = g1();
        let kinematics = &robot.kinematics;
        let mut rng = Lcg(5);
        let dofs = all_dofs(kinematics.joint_count());
        for trial in 0..20 {
            let mut qpos = random_qpos(&robot, &mut rng, 0.8);
            let rotation = random_root_rotation(&mut rng, 0.3);
            Kinematics::set_root_rotation(&mut qpos, &rotation);
            let goal = random_qpos(&robot, &mut rng, 0.8);
            let targets = hand_targets(&robot, &goal, 20.0, 5.0);
            let mut reference = vec![0.0; dofs.len()];
            state_from_qpos(&goal, &dofs, &mut reference);
            let mut problem = IkProblem::new(kinematics, &qpos, &targets, &dofs, 0.25, reference);
            let n = dofs.len();
            let m = problem.residual_count();
            let mut x = vec![0.0; n];
            state_from_qpos(&qpos, &dofs, &mut x);
            let mut residual = vec![0.0; m];
            let mut jacobian = vec![0.0; m * n];
            problem.evaluate(&x, &mut residual, Some(&mut jacobian));
            let step = 1e-6;
            let (mut plus, mut minus) = (vec![0.0; m], vec![0.0; m]);
            for column in 0..n {
                let mut xp = x.clone();
                xp[column] += step;
                problem.evaluate(&xp, &mut plus, None);
                let mut xm = x.clone();
                xm[column] -= step;
                problem.evaluate(&xm, &mut minus, None);
                for row in 0..m {
                    let numeric = (plus[row] - minus[row]) / (2.0 * step);
                    let analytic = jacobian[column * m + row];
                    assert!(
                        (numeric - analytic).abs() < 1e-6 * (1.0 + numeric.abs()),
                        "trial {trial} dof {:?} row {row}: {analytic} vs {numeric}",
                        dofs[column]
                    );
                }
            }
        }
    }

    #[test]
    fn reachable_targets_are_met_within_bounds() {
        let robot = g1();
        let kinematics = &robot.kinematics;
        let dofs = robot.reduced.dofs()[4..].to_vec();
        let bounds = default_bounds(kinematics, &dofs);
        let mut rng = Lcg(9);
        for _ in 0..10 {
            let goal = random_qpos(&robot, &mut rng, 0.5);
            // Start within about 0.3 rad per joint (a local method needs the goal's basin).
            let mut start = goal.clone();
            for (k, dof) in dofs.iter().enumerate() {
                if let Dof::Joint(j) = dof {
                    start[7 + j] =
                        (goal[7 + j] + rng.range(-0.3, 0.3)).clamp(bounds[k].0, bounds[k].1);
                }
            }
            let targets = hand_targets(&robot, &goal, 1.0, 1.0);
            let request = IkRequest {
                qpos_init: &start,
                targets: &targets,
                dofs: &dofs,
                bounds: &bounds,
                reference: None,
            };
            let solution = solve_ik(kinematics, &request, &IkSettings::default()).unwrap();
            assert!(
                solution.summary.status.is_converged(),
                "{:?}",
                solution.summary
            );
            for (value, (lower, upper)) in solution.state.iter().zip(&bounds) {
                assert!(value >= lower && value <= upper);
            }
            assert_errors_below(&solution.position_errors, &solution.rotation_errors, 1e-6);
        }
    }

    #[test]
    fn repeated_dof_is_rejected() {
        let robot = g1();
        let qpos = random_qpos(&robot, &mut Lcg(1), 0.0);
        let dofs = [Dof::RootX, Dof::RootX];
        let bounds = default_bounds(&robot.kinematics, &dofs);
        let request = IkRequest {
            qpos_init: &qpos,
            targets: &[],
            dofs: &dofs,
            bounds: &bounds,
            reference: None,
        };
        let error = solve_ik(&robot.kinematics, &request, &IkSettings::default());
        assert!(matches!(error, Err(Error::InvalidValue { .. })));
    }
}
