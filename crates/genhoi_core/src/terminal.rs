//! The paper's terminal problem (Sec. III-C, eq. 2–10): align both hands with the
//! contact-aware targets by adjusting the reduced terminal state
//! `h = [x, y, z, yaw, waist_pitch, q_L (7), q_R (7)]`, regularised toward the reference
//! terminal frame of the recovered trajectory.
//!
//! - `h_ref` is the reduced state of `qpos_ref`; root roll/pitch (ZYX Euler), legs, waist yaw
//!   and roll stay at `qpos_ref`.
//! - Inward bias (eq. 6–7): `d = (p*_R − p*_L)/‖p*_R − p*_L‖`, `p̄*_L = p*_L + δ d`,
//!   `p̄*_R = p*_R − δ d`; target orientations are kept (eq. 8).
//! - Residual (eq. 9): `[W_L^½ e(T_L, T̄*_L); W_R^½ e(T_R, T̄*_R); √w_reg (h − h_ref)]` with
//!   `e = [p − p*; Log(R*ᵀ R)]`, `W_e = diag(w_p,e I₃, w_R,e I₃)`.
//! - Bounds (eq. 10): `z ∈ [z_min, z_max]`, `yaw ∈ [−π, π]`,
//!   `waist_pitch ∈ [φ_min, φ_max] ∩ URDF`, arm joints in their URDF limits; x, y free.
//!
//! - Static balance (not in the paper; issue 11 item 6; off by default): with
//!   [`TerminalParams::balance`] on, the residual gains the rows of [`crate::com::balance_rows`]:
//!   the CoM of robot + held object (`object_mass` at the hands' midpoint) over the support
//!   polygon of the feet (a hinge `√w max(0, d + margin)` on its signed distance `d`, or a pull
//!   to the polygon's centre), with its exact Jacobian. Every result reports that CoM and `d`.
//!
//! It is an instance of [`crate::ik`] (two hand frames, the reduced DoFs, regularisation
//! toward `qpos_ref`), solved by the bounded LM of [`crate::lm`]; with the balance term on, the
//! IK's residual is extended by the balance rows.
//!
//! Degenerate input: non-finite values → [`Error::NonFinite`]; hand targets closer than
//! `2δ` (coincident targets leave `d` undefined; closer than `2δ` the bias would cross the
//! hands over) → [`Error::InvalidValue`]; targets the hands cannot reach → a result whose
//! [`Reach`] is [`Reach::OutOfReach`] (errors above the params' tolerances), never a silent
//! success.

use nalgebra::{Isometry3, Translation3, Vector3};

use crate::com::{self, Balance, BalanceTerm, ComWorkspace};
use crate::error::{check_finite, check_non_negative, Error, Result};
use crate::ik::{self, ActiveBound, IkProblem, IkRequest, IkSettings, IkSolution, IkTarget};
use crate::kinematics::Dof;
use crate::lm::{self, LeastSquares, LmOptions, Workspace};
use crate::reduced::{Humanoid, WAIST_PITCH, YAW};

/// Parameters of the terminal problem; [`Default`] = the paper's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerminalParams {
    /// `w_p` per hand [left, right] (per m²). Paper: 20.
    pub position_weights: [f64; 2],
    /// `w_R` per hand [left, right] (per rad²). Paper: 5.
    pub rotation_weights: [f64; 2],
    /// `w_reg` of `h − h_ref`. Paper: 0.25.
    pub regularization: f64,
    /// Inward bias `δ` (m). Paper: 0.06.
    pub inward_bias: f64,
    /// `[z_min, z_max]` of the root height (m). Paper: [0.3, 0.8].
    pub z_bounds: (f64, f64),
    /// Bounds of the root yaw (rad). Paper: [−π, π].
    pub yaw_bounds: (f64, f64),
    /// `[φ_min, φ_max]` of the waist pitch (rad), intersected with the URDF limits. Paper: [0, 0.58].
    pub waist_pitch_bounds: (f64, f64),
    /// A hand position error above this (m) flags the result [`Reach::OutOfReach`].
    pub position_tolerance: f64,
    /// A hand rotation error above this (rad) flags the result [`Reach::OutOfReach`].
    pub rotation_tolerance: f64,
    pub options: LmOptions,
    /// The static-balance residual ([`crate::com`]; not in the paper). Default: off.
    pub balance: BalanceTerm,
}

impl Default for TerminalParams {
    fn default() -> Self {
        Self {
            position_weights: [20.0, 20.0],
            rotation_weights: [5.0, 5.0],
            regularization: 0.25,
            inward_bias: 0.06,
            z_bounds: (0.3, 0.8),
            yaw_bounds: (-std::f64::consts::PI, std::f64::consts::PI),
            waist_pitch_bounds: (0.0, 0.58),
            position_tolerance: 0.05,
            rotation_tolerance: 0.35,
            // 1e-12 relative (not the LM's 1e-14): the last LM step of this problem changes the
            // cost by ~1e-14 relative, below any use, and costs a full iteration.
            options: LmOptions {
                cost_tolerance: 1e-12,
                ..LmOptions::default()
            },
            balance: BalanceTerm {
                mode: Balance::Off,
                weight: 1.0e4,
                margin: 0.02,
                object_mass: 0.0,
            },
        }
    }
}

/// Whether both hands ended within the params' tolerances of their (biased) targets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reach {
    Reached,
    /// At least one hand is farther than `position_tolerance` / `rotation_tolerance`.
    OutOfReach,
}

/// Result of [`solve_terminal`].
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalResult {
    /// Optimised full configuration (MuJoCo layout).
    pub qpos: Vec<f64>,
    /// `h_opt` (19 for the G1).
    pub state: Vec<f64>,
    /// The solve's status and costs (`initial_cost` at `h_ref` projected on the box, `cost` at
    /// `h_opt`).
    pub summary: lm::Summary,
    /// `‖p − p̄*‖` per hand [left, right] (m), to the biased targets.
    pub position_errors: [f64; 2],
    /// `‖Log(R*ᵀ R)‖` per hand (rad).
    pub rotation_errors: [f64; 2],
    /// Reduced-state coordinates on a bound.
    pub active_bounds: Vec<ActiveBound>,
    pub reach: Reach,
    /// The biased targets `T̄*_L, T̄*_R` that were solved for.
    pub targets: [Isometry3<f64>; 2],
    /// World CoM of robot + `balance.object_mass` at the hands' midpoint (m).
    pub center_of_mass: Vector3<f64>,
    /// Signed distance (m, negative inside) of the CoM's ground projection to the support
    /// polygon; `None` without a support model.
    pub support_distance: Option<f64>,
}

/// Validates the params (finite, non-negative tolerances and weights, ordered bounds).
pub fn check_params(params: &TerminalParams) -> Result<()> {
    params.options.check_tolerances()?;
    let weights = [
        ("position_weights[0]", params.position_weights[0]),
        ("position_weights[1]", params.position_weights[1]),
        ("rotation_weights[0]", params.rotation_weights[0]),
        ("rotation_weights[1]", params.rotation_weights[1]),
        ("regularization", params.regularization),
        ("inward_bias", params.inward_bias),
        ("position_tolerance", params.position_tolerance),
        ("rotation_tolerance", params.rotation_tolerance),
        ("balance_weight", params.balance.weight),
        ("balance_margin", params.balance.margin),
        ("object_mass", params.balance.object_mass),
    ];
    for (name, value) in weights {
        check_non_negative(name, value)?;
    }
    for (name, (lower, upper)) in [
        ("z_bounds", params.z_bounds),
        ("yaw_bounds", params.yaw_bounds),
        ("waist_pitch_bounds", params.waist_pitch_bounds),
    ] {
        if lower.is_nan() || upper.is_nan() || lower > upper {
            return Err(Error::invalid(
                name,
                format!("need lower <= upper, got [{lower}, {upper}]"),
            ));
        }
    }
    if params.options.max_iterations == 0 {
        return Err(Error::invalid("max_iterations", "must be at least 1"));
    }
    Ok(())
}

/// The box of eq. 10 over the reduced state: x, y free; z, yaw and waist pitch from the
/// params (waist pitch intersected with its URDF limits); arm joints at their URDF limits.
pub fn terminal_bounds(humanoid: &Humanoid, params: &TerminalParams) -> Result<Vec<(f64, f64)>> {
    check_params(params)?;
    let limits = humanoid.kinematics.joint_limits();
    let mut bounds = Vec::with_capacity(humanoid.state_len());
    bounds.push((f64::NEG_INFINITY, f64::INFINITY));
    bounds.push((f64::NEG_INFINITY, f64::INFINITY));
    bounds.push(params.z_bounds);
    bounds.push(params.yaw_bounds);
    let urdf = limits[humanoid.reduced.waist_pitch];
    let waist = (
        params.waist_pitch_bounds.0.max(urdf.0),
        params.waist_pitch_bounds.1.min(urdf.1),
    );
    if waist.0 > waist.1 {
        return Err(Error::invalid(
            "waist_pitch_bounds",
            format!(
                "[{}, {}] does not intersect the URDF limits [{}, {}]",
                params.waist_pitch_bounds.0, params.waist_pitch_bounds.1, urdf.0, urdf.1
            ),
        ));
    }
    bounds.push(waist);
    for joint in humanoid
        .reduced
        .left_arm
        .iter()
        .chain(&humanoid.reduced.right_arm)
    {
        bounds.push(limits[*joint]);
    }
    debug_assert_eq!(bounds.len(), humanoid.state_len());
    debug_assert_eq!(bounds[YAW], params.yaw_bounds);
    debug_assert_eq!(bounds[WAIST_PITCH], waist);
    Ok(bounds)
}

/// The biased targets of eq. 6–8 (`targets` = `[T*_L, T*_R]`, world). Fails when the targets
/// are non-finite or closer than `max(2δ, 1e-6 m)`.
pub fn biased_targets(
    targets: &[Isometry3<f64>; 2],
    inward_bias: f64,
) -> Result<[Isometry3<f64>; 2]> {
    for (k, target) in targets.iter().enumerate() {
        let name = format!("targets[{k}]");
        check_finite(&name, target.translation.vector.as_slice())?;
        check_finite(&name, target.rotation.coords.as_slice())?;
    }
    let difference = targets[1].translation.vector - targets[0].translation.vector;
    let distance = difference.norm();
    if distance <= (2.0 * inward_bias).max(1e-6) {
        return Err(Error::invalid(
            "targets",
            format!(
                "the hand targets are {distance:.3e} m apart: the inter-hand direction d is undefined or the inward \
                 bias 2δ = {:.3} m would cross the hands",
                2.0 * inward_bias
            ),
        ));
    }
    let d = difference / distance;
    Ok([
        Isometry3::from_parts(
            Translation3::from(targets[0].translation.vector + inward_bias * d),
            targets[0].rotation,
        ),
        Isometry3::from_parts(
            Translation3::from(targets[1].translation.vector - inward_bias * d),
            targets[1].rotation,
        ),
    ])
}

/// Fails when the balance term is on but the humanoid has no support model.
pub fn check_balance(humanoid: &Humanoid, params: &TerminalParams) -> Result<()> {
    if params.balance.mode != Balance::Off && humanoid.support().is_empty() {
        return Err(Error::invalid(
            "balance",
            "the balance term needs the robot's sole points (RobotSpec.sole_points)",
        ));
    }
    Ok(())
}

/// Solves the terminal problem for `qpos_ref` (the reference terminal frame) and world hand
/// targets `[T*_L, T*_R]`.
pub fn solve_terminal(
    humanoid: &Humanoid,
    qpos_ref: &[f64],
    targets: &[Isometry3<f64>; 2],
    params: &TerminalParams,
) -> Result<TerminalResult> {
    humanoid.kinematics.check_qpos("qpos_ref", qpos_ref)?;
    let bounds = terminal_bounds(humanoid, params)?;
    check_balance(humanoid, params)?;
    let biased = biased_targets(targets, params.inward_bias)?;
    Ok(solve_terminal_unchecked(
        humanoid,
        qpos_ref,
        &biased,
        &bounds,
        params,
        &mut Workspace::default(),
    ))
}

/// Root coordinates held fixed in a terminal solve: their bounds collapse to these values
/// (the online re-solve at the walk → stance handover pins the measured pelvis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RootPin {
    /// World root position x, y (m).
    pub x: f64,
    pub y: f64,
    /// ZYX-Euler yaw of the root (rad), wrapped to `[−π, π)` before use.
    pub yaw: f64,
}

impl RootPin {
    /// The root x, y and ZYX-Euler yaw of a configuration.
    pub fn of_qpos(qpos: &[f64]) -> Self {
        let (_, _, yaw) = crate::kinematics::Kinematics::root_pose(qpos)
            .rotation
            .euler_angles();
        Self {
            x: qpos[0],
            y: qpos[1],
            yaw,
        }
    }
}

/// [`solve_terminal`] with root x, y and yaw pinned: `qpos_ref`'s root x, y and yaw are replaced by
/// the pin (its roll, pitch, height, legs and other joints kept) and their bounds collapse to the
/// pinned values, so the solution has exactly those coordinates; z, waist pitch and arms are
/// solved as usual. Fails when the pinned yaw lies outside the params' yaw bounds.
pub fn solve_terminal_pinned(
    humanoid: &Humanoid,
    qpos_ref: &[f64],
    targets: &[Isometry3<f64>; 2],
    params: &TerminalParams,
    pin: &RootPin,
) -> Result<TerminalResult> {
    humanoid.kinematics.check_qpos("qpos_ref", qpos_ref)?;
    check_finite("pin", &[pin.x, pin.y, pin.yaw])?;
    let mut bounds = terminal_bounds(humanoid, params)?;
    check_balance(humanoid, params)?;
    let yaw = crate::reduced::wrap_angle(pin.yaw);
    if yaw < bounds[YAW].0 || yaw > bounds[YAW].1 {
        return Err(Error::invalid(
            "pin",
            format!(
                "yaw {yaw} is outside the yaw bounds [{}, {}]",
                bounds[YAW].0, bounds[YAW].1
            ),
        ));
    }
    bounds[0] = (pin.x, pin.x);
    bounds[1] = (pin.y, pin.y);
    bounds[YAW] = (yaw, yaw);
    let biased = biased_targets(targets, params.inward_bias)?;
    let mut state = humanoid.state_from_qpos(qpos_ref)?;
    state[0] = pin.x;
    state[1] = pin.y;
    state[YAW] = yaw;
    let pinned_ref = humanoid.qpos_from_state(qpos_ref, &state)?;
    Ok(solve_terminal_unchecked(
        humanoid,
        &pinned_ref,
        &biased,
        &bounds,
        params,
        &mut Workspace::default(),
    ))
}

/// [`solve_terminal`] on already biased targets and computed bounds, without validation.
pub fn solve_terminal_unchecked(
    humanoid: &Humanoid,
    qpos_ref: &[f64],
    biased: &[Isometry3<f64>; 2],
    bounds: &[(f64, f64)],
    params: &TerminalParams,
    workspace: &mut Workspace,
) -> TerminalResult {
    let ik_targets = [0, 1].map(|hand| IkTarget {
        frame: humanoid.hands[hand],
        position: Some(biased[hand].translation.vector),
        rotation: Some(biased[hand].rotation),
        position_weight: params.position_weights[hand],
        rotation_weight: params.rotation_weights[hand],
    });
    let dofs = humanoid.reduced.dofs();
    let settings = IkSettings {
        regularization: params.regularization,
        options: params.options,
    };
    let solution = if params.balance.mode == Balance::Off {
        let request = IkRequest {
            qpos_init: qpos_ref,
            targets: &ik_targets,
            dofs: &dofs,
            bounds,
            reference: None,
        };
        ik::solve_ik_unchecked(&humanoid.kinematics, &request, &settings, workspace)
    } else {
        solve_balanced(
            humanoid,
            qpos_ref,
            &ik_targets,
            &dofs,
            bounds,
            params,
            workspace,
        )
    };
    let support = com::support_distance(humanoid, &solution.qpos, params.balance.object_mass);
    let center = match support {
        Some((_, c)) => c,
        None => com::system_com(
            humanoid,
            &solution.qpos,
            params.balance.object_mass,
            &mut ComWorkspace::default(),
        ),
    };
    let position_errors = [solution.position_errors[0], solution.position_errors[1]];
    let rotation_errors = [solution.rotation_errors[0], solution.rotation_errors[1]];
    let reach = if position_errors
        .iter()
        .all(|e| *e <= params.position_tolerance)
        && rotation_errors
            .iter()
            .all(|e| *e <= params.rotation_tolerance)
    {
        Reach::Reached
    } else {
        Reach::OutOfReach
    };
    TerminalResult {
        qpos: solution.qpos,
        state: solution.state,
        summary: solution.summary,
        position_errors,
        rotation_errors,
        active_bounds: solution.active_bounds,
        reach,
        targets: *biased,
        center_of_mass: center,
        support_distance: support.map(|(d, _)| d),
    }
}

/// The terminal problem with the balance rows appended to the IK's hand rows.
struct BalancedProblem<'a> {
    ik: IkProblem<'a>,
    humanoid: &'a Humanoid,
    term: BalanceTerm,
    hand_rows: usize,
    hand_residual: Vec<f64>,
    hand_jacobian: Vec<f64>,
    com_jacobian: Vec<f64>,
    qpos: Vec<f64>,
    workspace: ComWorkspace,
}

impl LeastSquares for BalancedProblem<'_> {
    fn parameter_count(&self) -> usize {
        self.ik.parameter_count()
    }

    fn residual_count(&self) -> usize {
        self.hand_rows + self.term.mode.rows()
    }

    fn regularization(&self) -> Option<(f64, &[f64])> {
        self.ik.regularization()
    }

    fn evaluate(&mut self, x: &[f64], residual: &mut [f64], mut jacobian: Option<&mut [f64]>) {
        let (n, hand, m) = (x.len(), self.hand_rows, self.residual_count());
        let wants = jacobian.is_some();
        self.ik.evaluate(
            x,
            &mut self.hand_residual,
            wants.then_some(self.hand_jacobian.as_mut_slice()),
        );
        residual[..hand].copy_from_slice(&self.hand_residual);
        self.ik.qpos_into(x, &mut self.qpos);
        if let Some(jacobian) = jacobian.as_deref_mut() {
            for column in 0..n {
                jacobian[column * m..column * m + hand]
                    .copy_from_slice(&self.hand_jacobian[column * hand..(column + 1) * hand]);
            }
        }
        com::balance_rows(
            self.humanoid,
            &self.qpos,
            &self.term,
            &mut self.workspace,
            &mut self.com_jacobian,
            residual,
            jacobian,
            m,
            hand,
        );
    }
}

/// The bounded LM on [`BalancedProblem`], reported like [`ik::solve_ik_unchecked`].
fn solve_balanced(
    humanoid: &Humanoid,
    qpos_ref: &[f64],
    targets: &[IkTarget],
    dofs: &[Dof],
    bounds: &[(f64, f64)],
    params: &TerminalParams,
    workspace: &mut Workspace,
) -> IkSolution {
    let n = dofs.len();
    let mut x = vec![0.0; n];
    ik::state_from_qpos(qpos_ref, dofs, &mut x);
    let reference = x.clone();
    let ik = IkProblem::new(
        &humanoid.kinematics,
        qpos_ref,
        targets,
        dofs,
        params.regularization,
        reference,
    );
    let hand_rows = ik.residual_count();
    let mut problem = BalancedProblem {
        ik,
        humanoid,
        term: params.balance,
        hand_rows,
        hand_residual: vec![0.0; hand_rows],
        hand_jacobian: vec![0.0; hand_rows * n],
        com_jacobian: vec![0.0; 3 * n],
        qpos: qpos_ref.to_vec(),
        workspace: ComWorkspace::default(),
    };
    let lower: Vec<f64> = bounds.iter().map(|b| b.0).collect();
    let upper: Vec<f64> = bounds.iter().map(|b| b.1).collect();
    let summary = lm::solve(
        &mut problem,
        &mut x,
        &lower,
        &upper,
        &params.options,
        workspace,
    );
    let mut qpos = vec![0.0; qpos_ref.len()];
    problem.ik.qpos_into(&x, &mut qpos);
    let errors = problem.ik.errors(&x);
    IkSolution {
        qpos,
        active_bounds: ik::active_bounds(&x, &lower, &upper),
        state: x,
        summary,
        position_errors: errors.iter().map(|e| e.0).collect(),
        rotation_errors: errors.iter().map(|e| e.1).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{assert_errors_below, g1, random_qpos, Lcg};
    use nalgebra::UnitQuaternion;

    fn reference_and_targets(rng: &mut Lcg) -> (Vec<f64>, [Isometry3<f64>; 2]) {
        let robot = g1();
        let mut qpos_ref = random_qpos(&robot, rng, 0.3);
        qpos_ref[7 + 14] = rng.range(0.0, 0.5);
        let mut goal = qpos_ref.clone();
        let limits = robot.kinematics.joint_limits();
        for j in 14..29 {
            goal[7 + j] = (goal[7 + j] + rng.range(-0.3, 0.3)).clamp(limits[j].0, limits[j].1);
        }
        goal[7 + 14] = goal[7 + 14].clamp(0.0, 0.58);
        goal[0] += rng.range(-0.1, 0.1);
        let targets = robot.hand_poses_unchecked(&goal);
        if (targets[0].translation.vector - targets[1].translation.vector).norm() < 0.2 {
            // Hands too close for the inward bias: draw again.
            return reference_and_targets(rng);
        }
        (qpos_ref, targets)
    }

    #[test]
    fn defaults_are_the_papers() {
        let p = TerminalParams::default();
        assert_eq!(p.position_weights, [20.0, 20.0]);
        assert_eq!(p.rotation_weights, [5.0, 5.0]);
        assert_eq!(p.regularization, 0.25);
        assert_eq!(p.inward_bias, 0.06);
        assert_eq!(p.z_bounds, (0.3, 0.8));
        assert_eq!(p.waist_pitch_bounds, (0.0, 0.58));
    }

    #[test]
    fn solution_is_feasible_and_first_order_optimal() {
        let robot = g1();
        let mut rng = Lcg(21);
        let params = TerminalParams::default();
        let bounds = terminal_bounds(&robot, &params).unwrap();
        for _ in 0..20 {
            let (qpos_ref, targets) = reference_and_targets(&mut rng);
            let result = solve_terminal(&robot, &qpos_ref, &targets, &params).unwrap();
            assert!(
                result.summary.status.is_converged(),
                "{:?}",
                result.summary.status
            );
            assert!(result.summary.projected_gradient < 1e-6);
            assert!(result.summary.cost <= result.summary.initial_cost);
            for (value, (lower, upper)) in result.state.iter().zip(&bounds) {
                assert!(value >= lower && value <= upper);
            }
            // The state and qpos agree.
            let state = robot.state_from_qpos(&result.qpos).unwrap();
            for (a, b) in state.iter().zip(&result.state) {
                assert!((a - b).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn reachable_targets_are_met_without_regularization() {
        let robot = g1();
        let mut rng = Lcg(33);
        let params = TerminalParams {
            regularization: 1e-12,
            inward_bias: 0.0,
            ..TerminalParams::default()
        };
        for _ in 0..10 {
            let (qpos_ref, targets) = reference_and_targets(&mut rng);
            let result = solve_terminal(&robot, &qpos_ref, &targets, &params).unwrap();
            assert_eq!(result.reach, Reach::Reached);
            assert_errors_below(&result.position_errors, &result.rotation_errors, 1e-3);
        }
    }

    #[test]
    fn degenerate_targets_are_rejected_or_flagged() {
        let robot = g1();
        let mut rng = Lcg(2);
        let (qpos_ref, targets) = reference_and_targets(&mut rng);
        let params = TerminalParams::default();
        let coincident = [targets[0], targets[0]];
        assert!(matches!(
            solve_terminal(&robot, &qpos_ref, &coincident, &params),
            Err(Error::InvalidValue { .. })
        ));
        let mut nan = targets;
        nan[1].translation.vector.x = f64::NAN;
        assert!(matches!(
            solve_terminal(&robot, &qpos_ref, &nan, &params),
            Err(Error::NonFinite { .. })
        ));
        // Root x and y are unbounded (a target 5 m ahead is reachable by walking); z is bounded,
        // so targets 3 m above the reference hands are out of reach.
        let mut far = targets;
        for target in &mut far {
            target.translation.vector.z += 3.0;
        }
        let result = solve_terminal(&robot, &qpos_ref, &far, &params).unwrap();
        assert_eq!(result.reach, Reach::OutOfReach);
    }

    #[test]
    fn pinned_solve_holds_x_y_yaw_exactly() {
        let robot = g1();
        let mut rng = Lcg(5);
        let params = TerminalParams::default();
        for _ in 0..5 {
            let (qpos_ref, targets) = reference_and_targets(&mut rng);
            let pin = RootPin {
                x: qpos_ref[0] + rng.range(-0.08, 0.08),
                y: qpos_ref[1] + rng.range(-0.08, 0.08),
                yaw: RootPin::of_qpos(&qpos_ref).yaw + rng.range(-0.1, 0.1),
            };
            let result = solve_terminal_pinned(&robot, &qpos_ref, &targets, &params, &pin).unwrap();
            assert_eq!(result.state[0], pin.x);
            assert_eq!(result.state[1], pin.y);
            assert!((result.state[YAW] - pin.yaw).abs() < 1e-15);
            let solved = RootPin::of_qpos(&result.qpos);
            assert_eq!((solved.x, solved.y), (pin.x, pin.y));
            assert!((solved.yaw - pin.yaw).abs() < 1e-12);
            assert!(
                result.summary.status.is_converged(),
                "{:?}",
                result.summary.status
            );
        }
        let (qpos_ref, targets) = reference_and_targets(&mut rng);
        let narrow = TerminalParams {
            yaw_bounds: (0.0, 0.1),
            ..params
        };
        let pin = RootPin {
            x: 0.0,
            y: 0.0,
            yaw: -1.0,
        };
        assert!(matches!(
            solve_terminal_pinned(&robot, &qpos_ref, &targets, &narrow, &pin),
            Err(Error::InvalidValue { .. })
        ));
    }

    /// Hands reaching low in front with a heavy object held: the paper's solve (free root, and
    /// pinned as at the handover) leans the CoM of robot + object past the toes; with the balance
    /// hinge it stays at least the margin inside the support polygon.
    #[test]
    fn balance_keeps_the_com_over_the_feet() {
        let robot = g1();
        let mut qpos_ref = vec![0.0; 36];
        qpos_ref[2] = 0.75;
        qpos_ref[3] = 1.0;
        qpos_ref[7 + 14] = 0.4;
        let pin = RootPin {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        };
        for (x, z, mass, pinned) in [(0.45, 0.3, 15.0, false), (0.5, 0.35, 10.0, true)] {
            let targets = [0.17, -0.17].map(|y| {
                Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::identity())
            });
            let off = TerminalParams {
                balance: BalanceTerm {
                    object_mass: mass,
                    ..TerminalParams::default().balance
                },
                ..TerminalParams::default()
            };
            let solve = |params: &TerminalParams| match pinned {
                true => solve_terminal_pinned(&robot, &qpos_ref, &targets, params, &pin).unwrap(),
                false => solve_terminal(&robot, &qpos_ref, &targets, params).unwrap(),
            };
            let without = solve(&off);
            assert!(without.support_distance.unwrap() > 0.005, "{without:?}");
            for mode in [Balance::Inside, Balance::Centre] {
                let on = TerminalParams {
                    balance: BalanceTerm {
                        mode,
                        ..off.balance
                    },
                    ..off
                };
                let with = solve(&on);
                assert!(
                    with.summary.status.is_converged(),
                    "{:?}",
                    with.summary.status
                );
                let distance = with.support_distance.unwrap();
                match mode {
                    Balance::Inside => assert!(distance < -on.balance.margin + 2e-3, "{distance}"),
                    _ => assert!(distance < -0.02, "{distance}"),
                }
            }
        }
        let mut bare = g1();
        bare = Humanoid::new(bare.kinematics, bare.hands, bare.reduced).unwrap();
        let on = TerminalParams {
            balance: BalanceTerm {
                mode: Balance::Inside,
                ..TerminalParams::default().balance
            },
            ..TerminalParams::default()
        };
        let targets = robot.hand_poses_unchecked(&qpos_ref);
        assert!(matches!(
            solve_terminal(&bare, &qpos_ref, &targets, &on),
            Err(Error::InvalidValue { .. })
        ));
    }

    #[test]
    fn inward_bias_moves_targets_toward_each_other() {
        let targets = [
            Isometry3::from_parts(Translation3::new(0.4, 0.2, 1.0), UnitQuaternion::identity()),
            Isometry3::from_parts(
                Translation3::new(0.4, -0.2, 1.0),
                UnitQuaternion::identity(),
            ),
        ];
        let biased = biased_targets(&targets, 0.06).unwrap();
        assert!((biased[0].translation.vector.y - 0.14).abs() < 1e-15);
        assert!((biased[1].translation.vector.y + 0.14).abs() < 1e-15);
    }
}
