//! Per-step rows of the stance whole-body QP (issue 11; Python:
//! `genhoi.tracking.whole_body.stance`): from MuJoCo's quantities of the current state to the
//! inputs of [`crate::qp_assembly`], in one call instead of ~150 small numpy operations.
//!
//! What [`compute`] writes (robot block = the `nv` dofs [`StanceRowsLayout::columns`] of the
//! model's `nt`, floating base first; Jacobians world-frame, rows `[linear; angular]`, MuJoCo's):
//!
//! - `mass = M[cols, cols]`; `bias = b[cols] − passive[cols] − Σ_h (J_h,linᵀ f_h + J_h,angᵀ m_h)`
//!   with `f_h`, `m_h` the object's known force and moment on hand `h`;
//! - the foot-corner contact Jacobians `J_point = J_p − R [c]× Rᵀ J_r` (corner `c` in the foot's
//!   frame, `R` its rotation); the frozen-feet constraint `E = [J_foot]` and
//!   `e = k_p err − k_d E q̇ − J̇_foot q̇` with `err = [p* − p; Log(R* Rᵀ)]` per foot;
//! - task rows `[J_com,xy; J_pelvis,ang; (J_palm,l; J_palm,r)]` and their PD targets: CoM over
//!   the support centre (shifted for a carried mass), the pelvis toward the reference's roll and
//!   pitch at the current yaw, each palm toward its target pose (relative to the targets'
//!   finite-difference velocity, capped), minus `J̇ q̇`; with a shared squeeze the palm position
//!   error's component along the inward normal is dropped (the squeeze sets that axis);
//! - the posture targets `k_p (q_ref − q) + k_d (q̇_ref − q̇)` of the joints (0 on the base);
//! - the directed-force rows: `−(n_l J_l,lin + n_r J_r,lin)` for one shared squeeze, or
//!   `−n_h J_h,lin` per hand, per newton of each force.
//!
//! Arrays are dense row-major slices (the layout numpy and MuJoCo hand over). Units SI.

use nalgebra::{Matrix3, Vector3};

use crate::error::{check_finite, Error, Result};
use crate::so3;

/// The floating base's dofs in front of the actuated ones.
pub const FLOATING_DOFS: usize = 6;
/// Feet (left, right) and hands (left, right).
pub const SIDES: usize = 2;
/// Acceleration-constraint rows per foot (linear, angular).
pub const FOOT_ROWS: usize = 6;
/// Task rows without the palms: CoM (x, y) and pelvis orientation (3).
pub const BODY_TASK_ROWS: usize = 5;
/// Task rows with both palms (6 each).
pub const TASK_ROWS_WITH_HANDS: usize = BODY_TASK_ROWS + 12;
/// Directed-force rows (one per hand; a shared squeeze uses the first).
pub const DIRECTED_ROWS: usize = 2;

/// Row blocks of the stacked per-step Jacobian buffer (`JACOBIAN_ROWS × nt`, what
/// `mj_jacBody` / `mj_jacDot` / `mj_jacSite` / `mj_jacSubtreeCom` wrote into its views).
pub mod jacobian_rows {
    /// `(2, 6)` rows: each foot body's Jacobian at its origin (`mj_jacBody`).
    pub const FOOT: usize = 0;
    /// `(2, 6)` rows: their time derivatives (`mj_jacDot` at the origin).
    pub const FOOT_DOT: usize = 12;
    /// `(2, 6)` rows: each palm contact site's Jacobian (`mj_jacSite`).
    pub const HAND: usize = 24;
    /// `(2, 6)` rows: their time derivatives (read only when palm targets are given).
    pub const HAND_DOT: usize = 36;
    /// `3` rows: the robot's subtree-CoM Jacobian (x, y used).
    pub const COM: usize = 48;
    /// `3` rows: the pelvis's angular Jacobian.
    pub const PELVIS_ANGULAR: usize = 51;
    /// Total rows.
    pub const TOTAL: usize = 54;
}

/// Which directed-force rows the step has (the grasp mode's decision, made by the caller).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DirectedRows {
    /// No hand force variables: both rows zero.
    None,
    /// One squeeze shared by both palms (row 0; row 1 zero); the palms' position servo along
    /// their normals is dropped.
    SharedSqueeze,
    /// One normal force per hand (support and hook grasps).
    PerHand,
}

/// PD gains of the rows (SI: 1/s², 1/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceRowGains {
    pub foot_kp: f64,
    pub foot_kd: f64,
    pub com_kp: f64,
    pub com_kd: f64,
    pub pelvis_kp: f64,
    pub pelvis_kd: f64,
    /// `[position, orientation]` palm gains.
    pub hand_kp: [f64; 2],
    pub hand_kd: [f64; 2],
    /// Caps of the palm targets' feed-forward velocity `[linear (m/s), angular (rad/s)]`.
    pub hand_velocity_caps: [f64; 2],
    pub posture_kp: f64,
    pub posture_kd: f64,
    /// Physics step (s): the palm targets' finite-difference interval.
    pub timestep: f64,
}

/// What stays fixed for a controller: indices into MuJoCo's arrays, the foot corners, gains.
#[derive(Debug, Clone, PartialEq)]
pub struct StanceRowsLayout {
    /// The robot block's dof indices in the model (`nv`, floating base first).
    pub columns: Vec<usize>,
    /// The model's dofs `nt` (`mjModel.nv`).
    pub total_dofs: usize,
    /// `qpos` addresses of the `nv − 6` joints.
    pub joint_qpos: Vec<usize>,
    /// Body ids of the [left, right] feet.
    pub foot_bodies: [usize; SIDES],
    /// Site ids of the [left, right] palm contact frames.
    pub hand_sites: [usize; SIDES],
    /// Body id of the pelvis (the robot's root).
    pub root_body: usize,
    /// Contact points in each foot's frame (m), left foot's first, the same count per foot.
    pub corners: Vec<[f64; 3]>,
    /// Robot mass (kg).
    pub robot_mass: f64,
    pub gains: StanceRowGains,
}

impl StanceRowsLayout {
    /// Checks sizes, indices and constants (an error naming the field otherwise).
    pub fn validate(&self) -> Result<()> {
        let nv = self.columns.len();
        if nv <= FLOATING_DOFS {
            return Err(Error::invalid(
                "columns",
                format!("must hold > {FLOATING_DOFS} dofs, got {nv}"),
            ));
        }
        if let Some(&column) = self.columns.iter().find(|&&c| c >= self.total_dofs) {
            return Err(Error::invalid(
                "columns",
                format!("dof {column} outside the model's {}", self.total_dofs),
            ));
        }
        if self.joint_qpos.len() != nv - FLOATING_DOFS {
            return Err(Error::shape(
                "joint_qpos",
                format!("{} addresses", nv - FLOATING_DOFS),
                self.joint_qpos.len().to_string(),
            ));
        }
        if self.corners.is_empty() || self.corners.len() % SIDES != 0 {
            return Err(Error::shape(
                "corners",
                "the same positive number of points per foot",
                format!("{} points", self.corners.len()),
            ));
        }
        if !self.corners.iter().flatten().all(|v| v.is_finite()) {
            return Err(Error::invalid("corners", "must be finite"));
        }
        if !(self.robot_mass.is_finite() && self.robot_mass > 0.0) {
            return Err(Error::invalid(
                "robot_mass",
                format!("must be finite and > 0, got {}", self.robot_mass),
            ));
        }
        let g = &self.gains;
        let scalars = [
            ("foot_kp", g.foot_kp),
            ("foot_kd", g.foot_kd),
            ("com_kp", g.com_kp),
            ("com_kd", g.com_kd),
            ("pelvis_kp", g.pelvis_kp),
            ("pelvis_kd", g.pelvis_kd),
            ("hand_kp", g.hand_kp[0]),
            ("hand_orientation_kp", g.hand_kp[1]),
            ("hand_kd", g.hand_kd[0]),
            ("hand_orientation_kd", g.hand_kd[1]),
            ("hand_velocity_cap", g.hand_velocity_caps[0]),
            ("hand_angular_velocity_cap", g.hand_velocity_caps[1]),
            ("posture_kp", g.posture_kp),
            ("posture_kd", g.posture_kd),
        ];
        for (name, value) in scalars {
            if !value.is_finite() {
                return Err(Error::invalid(name, format!("must be finite, got {value}")));
            }
        }
        if !(g.timestep.is_finite() && g.timestep > 0.0) {
            return Err(Error::invalid(
                "timestep",
                format!("must be finite and > 0, got {}", g.timestep),
            ));
        }
        Ok(())
    }

    /// Robot-block dofs `nv`.
    pub fn nv(&self) -> usize {
        self.columns.len()
    }

    /// Contact points over both feet.
    pub fn contact_points(&self) -> usize {
        self.corners.len()
    }
}

/// One step's inputs (MuJoCo's arrays of the current state, the reference and the grasp's forces).
#[derive(Debug, Clone, Copy)]
pub struct StanceRowsInputs<'a> {
    /// `(nt, nt)` joint-space inertia (`mj_fullM`).
    pub mass: &'a [f64],
    /// `(nt,)` bias forces (`mj_rne` without acceleration).
    pub bias: &'a [f64],
    /// `(nt,)` passive forces (`qfrc_passive`).
    pub passive: &'a [f64],
    /// `(nq,)` and `(nt,)`: the state.
    pub qpos: &'a [f64],
    pub qvel: &'a [f64],
    /// `(nbody, 3)`, `(nbody, 9)`: body frame origins and rotations (`xpos`, `xmat`).
    pub body_position: &'a [f64],
    pub body_rotation: &'a [f64],
    /// `(nsite, 3)`, `(nsite, 9)`: site frames (`site_xpos`, `site_xmat`).
    pub site_position: &'a [f64],
    pub site_rotation: &'a [f64],
    /// `(nbody, 3)`: subtree centres of mass (`subtree_com`).
    pub subtree_com: &'a [f64],
    /// `(jacobian_rows::TOTAL, nt)` stacked Jacobians ([`jacobian_rows`]).
    pub jacobians: &'a [f64],
    /// `(2, 3)`, `(2, 9)`: the frozen foot poses (world).
    pub foot_position: &'a [f64],
    pub foot_rotation: &'a [f64],
    /// `(3,)` centre of the frozen feet's corners (m, world; x, y used).
    pub support_center: &'a [f64],
    /// `(7 + nv − 6,)`, `(nv,)`: reference configuration (quaternion wxyz) and velocity.
    pub target_qpos: &'a [f64],
    pub target_qvel: &'a [f64],
    /// `(2, 4, 4)` world palm target poses (after any contact lock), or none: no palm rows.
    pub hand_targets: Option<&'a [f64]>,
    /// `(2, 4, 4)` the previous step's palm targets, or none: zero feed-forward velocity.
    pub previous_hand_targets: Option<&'a [f64]>,
    /// `(2, 3)` known force (N) and moment (N·m) of the object on each hand (world).
    pub hand_force: &'a [f64],
    pub hand_moment: &'a [f64],
    /// `(2, 3)` inward unit normals of the directed forces (world).
    pub normals: &'a [f64],
    pub directed: DirectedRows,
    /// Object mass the hands carry (kg, ≥ 0): the CoM target moves to balance it.
    pub carried_kg: f64,
}

/// Caller buffers (every entry written on each call).
#[derive(Debug)]
pub struct StanceRowsOutputs<'a> {
    /// `(nv, nv)`, `(nv,)`.
    pub mass: &'a mut [f64],
    pub bias: &'a mut [f64],
    /// `(3 n_c, nv)` the corners' point Jacobians, left foot's first.
    pub contact_jacobian: &'a mut [f64],
    /// `(12, nv)`, `(12,)`.
    pub constraint: &'a mut [f64],
    pub constraint_target: &'a mut [f64],
    /// `(17, nv)`, `(17,)`: the first 5 (no palm targets) or all 17 rows are meaningful.
    pub task_matrix: &'a mut [f64],
    pub task_target: &'a mut [f64],
    /// `(nv,)`.
    pub diagonal_target: &'a mut [f64],
    /// `(2, nv)`.
    pub directed_jacobian: &'a mut [f64],
    /// `(2,)` CoM target − CoM, horizontal (m).
    pub com_error: &'a mut [f64],
}

fn expect_len(input: &str, actual: usize, expected: usize) -> Result<()> {
    if actual != expected {
        return Err(Error::shape(
            input,
            format!("{expected} values"),
            actual.to_string(),
        ));
    }
    Ok(())
}

fn expect_at_least(input: &str, actual: usize, needed: usize) -> Result<()> {
    if actual < needed {
        return Err(Error::shape(
            input,
            format!("at least {needed} values"),
            actual.to_string(),
        ));
    }
    Ok(())
}

/// Checks every input and output length against `layout` (indices inside MuJoCo's arrays) and
/// that every rotation the errors are taken of is finite (what the batched rotation error checks).
pub fn check(
    layout: &StanceRowsLayout,
    p: &StanceRowsInputs<'_>,
    out: &StanceRowsOutputs<'_>,
) -> Result<()> {
    let (nv, nt) = (layout.nv(), layout.total_dofs);
    let na = nv - FLOATING_DOFS;
    expect_len("mass", p.mass.len(), nt * nt)?;
    expect_len("bias", p.bias.len(), nt)?;
    expect_len("passive", p.passive.len(), nt)?;
    expect_len("qvel", p.qvel.len(), nt)?;
    let qpos_needed = layout.joint_qpos.iter().max().map_or(0, |&a| a + 1);
    expect_at_least("qpos", p.qpos.len(), qpos_needed)?;
    let bodies = layout.foot_bodies.iter().chain([&layout.root_body]).max();
    let bodies = bodies.map_or(0, |&b| b + 1);
    expect_at_least("body_position", p.body_position.len(), 3 * bodies)?;
    expect_at_least("body_rotation", p.body_rotation.len(), 9 * bodies)?;
    expect_at_least(
        "subtree_com",
        p.subtree_com.len(),
        3 * (layout.root_body + 1),
    )?;
    let sites = layout.hand_sites.iter().max().map_or(0, |&s| s + 1);
    expect_at_least("site_position", p.site_position.len(), 3 * sites)?;
    expect_at_least("site_rotation", p.site_rotation.len(), 9 * sites)?;
    expect_len("jacobians", p.jacobians.len(), jacobian_rows::TOTAL * nt)?;
    expect_len("foot_position", p.foot_position.len(), 3 * SIDES)?;
    expect_len("foot_rotation", p.foot_rotation.len(), 9 * SIDES)?;
    expect_len("support_center", p.support_center.len(), 3)?;
    expect_len("target_qpos", p.target_qpos.len(), 7 + na)?;
    expect_len("target_qvel", p.target_qvel.len(), nv)?;
    for (name, poses) in [
        ("hand_targets", p.hand_targets),
        ("previous_hand_targets", p.previous_hand_targets),
    ] {
        if let Some(poses) = poses {
            expect_len(name, poses.len(), 16 * SIDES)?;
            check_finite(name, poses)?;
        }
    }
    expect_len("hand_force", p.hand_force.len(), 3 * SIDES)?;
    expect_len("hand_moment", p.hand_moment.len(), 3 * SIDES)?;
    expect_len("normals", p.normals.len(), 3 * SIDES)?;
    if !p.carried_kg.is_finite() || p.carried_kg < 0.0 {
        return Err(Error::invalid(
            "carried_kg",
            format!("must be finite and >= 0, got {}", p.carried_kg),
        ));
    }
    check_finite("foot_rotation", p.foot_rotation)?;
    for &body in layout.foot_bodies.iter().chain([&layout.root_body]) {
        check_finite("body_rotation", &p.body_rotation[9 * body..9 * body + 9])?;
    }
    check_finite("target_qpos", &p.target_qpos[3..7])?;
    if p.hand_targets.is_some() {
        for &site in &layout.hand_sites {
            check_finite("site_rotation", &p.site_rotation[9 * site..9 * site + 9])?;
        }
    }
    let nc3 = 3 * layout.contact_points();
    let outputs = [
        ("mass (output)", out.mass.len(), nv * nv),
        ("bias (output)", out.bias.len(), nv),
        ("contact_jacobian", out.contact_jacobian.len(), nc3 * nv),
        ("constraint", out.constraint.len(), SIDES * FOOT_ROWS * nv),
        (
            "constraint_target",
            out.constraint_target.len(),
            SIDES * FOOT_ROWS,
        ),
        (
            "task_matrix",
            out.task_matrix.len(),
            TASK_ROWS_WITH_HANDS * nv,
        ),
        ("task_target", out.task_target.len(), TASK_ROWS_WITH_HANDS),
        ("diagonal_target", out.diagonal_target.len(), nv),
        (
            "directed_jacobian",
            out.directed_jacobian.len(),
            DIRECTED_ROWS * nv,
        ),
        ("com_error", out.com_error.len(), 2),
    ];
    for (name, actual, expected) in outputs {
        expect_len(name, actual, expected)?;
    }
    Ok(())
}

/// Rotation `R` (row-major 3×3) at `values[9 i..]`.
fn rotation(values: &[f64], i: usize) -> Matrix3<f64> {
    Matrix3::from_row_slice(&values[9 * i..9 * i + 9])
}

fn vector(values: &[f64], i: usize) -> Vector3<f64> {
    Vector3::new(values[3 * i], values[3 * i + 1], values[3 * i + 2])
}

/// Rotation and position of the `i`-th 4×4 row-major pose of `poses`.
fn pose(poses: &[f64], i: usize) -> (Matrix3<f64>, Vector3<f64>) {
    let m = &poses[16 * i..16 * i + 16];
    let r = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    (r, Vector3::new(m[3], m[7], m[11]))
}

/// MuJoCo's `mju_quat2Mat` (wxyz; not normalised; `[1, 0, 0, 0]` gives the identity exactly).
pub fn quaternion_matrix(q: &[f64]) -> Matrix3<f64> {
    let (q00, q01, q02, q03) = (q[0] * q[0], q[0] * q[1], q[0] * q[2], q[0] * q[3]);
    let (q11, q12, q13) = (q[1] * q[1], q[1] * q[2], q[1] * q[3]);
    let (q22, q23, q33) = (q[2] * q[2], q[2] * q[3], q[3] * q[3]);
    if q[0] == 1.0 && q[1] == 0.0 && q[2] == 0.0 && q[3] == 0.0 {
        return Matrix3::identity();
    }
    Matrix3::new(
        q00 + q11 - q22 - q33,
        2.0 * (q12 - q03),
        2.0 * (q13 + q02),
        2.0 * (q12 + q03),
        q00 - q11 + q22 - q33,
        2.0 * (q23 - q01),
        2.0 * (q13 - q02),
        2.0 * (q23 + q01),
        q00 - q11 - q22 + q33,
    )
}

fn yaw_of(r: &Matrix3<f64>) -> f64 {
    r[(1, 0)].atan2(r[(0, 0)])
}

/// The stacked Jacobian row `row` restricted to the robot block's columns, into `out`.
fn gather(jacobians: &[f64], nt: usize, columns: &[usize], row: usize, out: &mut [f64]) {
    let source = &jacobians[row * nt..(row + 1) * nt];
    for (value, &c) in out.iter_mut().zip(columns) {
        *value = source[c];
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The palm targets' feed-forward velocity `(2, [linear; angular])` (finite difference over one
/// step, each part scaled down to its cap where faster; zero without a previous target).
fn hand_target_velocity(
    gains: &StanceRowGains,
    poses: &[f64],
    previous: Option<&[f64]>,
) -> [[f64; 6]; SIDES] {
    let mut result = [[0.0; 6]; SIDES];
    let Some(previous) = previous else {
        return result;
    };
    let dt = gains.timestep;
    for (side, velocity) in result.iter_mut().enumerate() {
        let (rotation, position) = pose(poses, side);
        let (previous_rotation, previous_position) = pose(previous, side);
        let linear = position - previous_position;
        let angular = so3::rotation_error(&rotation, &previous_rotation);
        for (part, value) in [linear, angular].iter().enumerate() {
            let scaled = value / dt;
            let speed = scaled.norm();
            let cap = gains.hand_velocity_caps[part];
            let factor = if speed > cap { cap / speed } else { 1.0 };
            for axis in 0..3 {
                velocity[3 * part + axis] = scaled[axis] * factor;
            }
        }
    }
    result
}

/// Writes one step's rows into `out` (module docs) and returns how many task rows are meaningful
/// ([`BODY_TASK_ROWS`] without palm targets, else [`TASK_ROWS_WITH_HANDS`]). Checks first
/// ([`check`], [`StanceRowsLayout::validate`]); nothing is written on an error.
pub fn compute(
    layout: &StanceRowsLayout,
    p: &StanceRowsInputs<'_>,
    out: &mut StanceRowsOutputs<'_>,
) -> Result<usize> {
    layout.validate()?;
    check(layout, p, out)?;
    Ok(compute_unchecked(layout, p, out))
}

/// [`compute`] without the checks (the sizes must match; the caller has checked them).
pub fn compute_unchecked(
    layout: &StanceRowsLayout,
    p: &StanceRowsInputs<'_>,
    out: &mut StanceRowsOutputs<'_>,
) -> usize {
    let (nv, nt) = (layout.nv(), layout.total_dofs);
    let cols = &layout.columns;
    let g = &layout.gains;
    let jac = p.jacobians;
    let qvel: Vec<f64> = cols.iter().map(|&c| p.qvel[c]).collect();

    // dynamics of the robot block
    for (i, &ci) in cols.iter().enumerate() {
        let source = &p.mass[ci * nt..(ci + 1) * nt];
        for (value, &cj) in out.mass[i * nv..(i + 1) * nv].iter_mut().zip(cols) {
            *value = source[cj];
        }
        out.bias[i] = p.bias[ci] - p.passive[ci];
    }

    // hands: Jacobians (robot block), the known force and moment of the object
    let mut hand = vec![0.0; SIDES * 6 * nv];
    for (r, row) in hand.chunks_exact_mut(nv).enumerate() {
        gather(jac, nt, cols, jacobian_rows::HAND + r, row);
    }
    let hand_row = |side: usize, r: usize| &hand[(6 * side + r) * nv..(6 * side + r + 1) * nv];
    for (i, b) in out.bias.iter_mut().enumerate() {
        let mut force = 0.0;
        let mut moment = 0.0;
        for side in 0..SIDES {
            for axis in 0..3 {
                force += p.hand_force[3 * side + axis] * hand_row(side, axis)[i];
                moment += p.hand_moment[3 * side + axis] * hand_row(side, 3 + axis)[i];
            }
        }
        *b -= force;
        *b -= moment;
    }

    // feet: corner Jacobians, the frozen-feet constraint
    let corners = layout.contact_points() / SIDES;
    let mut drift = vec![0.0; nv];
    let mut angular_body = vec![Vector3::zeros(); nv];
    for (side, &body) in layout.foot_bodies.iter().enumerate() {
        let r = rotation(p.body_rotation, body);
        let base = jacobian_rows::FOOT + FOOT_ROWS * side;
        for (j, &c) in cols.iter().enumerate() {
            let angular = Vector3::new(
                jac[(base + 3) * nt + c],
                jac[(base + 4) * nt + c],
                jac[(base + 5) * nt + c],
            );
            angular_body[j] = r.transpose() * angular;
        }
        for k in 0..corners {
            let corner = Vector3::from(layout.corners[side * corners + k]);
            let point = 3 * (side * corners + k);
            for (j, &c) in cols.iter().enumerate() {
                let moved = r * corner.cross(&angular_body[j]);
                for axis in 0..3 {
                    out.contact_jacobian[(point + axis) * nv + j] =
                        jac[(base + axis) * nt + c] - moved[axis];
                }
            }
        }
        let position_error = vector(p.foot_position, side) - vector(p.body_position, body);
        let rotation_error = so3::rotation_error(&rotation(p.foot_rotation, side), &r);
        for row in 0..FOOT_ROWS {
            let constraint_row = FOOT_ROWS * side + row;
            let e = &mut out.constraint[constraint_row * nv..(constraint_row + 1) * nv];
            gather(jac, nt, cols, base + row, e);
            let velocity = dot(e, &qvel);
            gather(
                jac,
                nt,
                cols,
                jacobian_rows::FOOT_DOT + constraint_row,
                &mut drift,
            );
            let error = if row < 3 {
                position_error[row]
            } else {
                rotation_error[row - 3]
            };
            out.constraint_target[constraint_row] =
                g.foot_kp * error - g.foot_kd * velocity - dot(&drift, &qvel);
        }
    }

    // directed-force rows per newton
    out.directed_jacobian.fill(0.0);
    let normal = |side: usize, axis: usize| p.normals[3 * side + axis];
    match p.directed {
        DirectedRows::None => {}
        DirectedRows::SharedSqueeze => {
            for i in 0..nv {
                let mut sum = [0.0; SIDES];
                for (side, value) in sum.iter_mut().enumerate() {
                    *value = (0..3).map(|a| normal(side, a) * hand_row(side, a)[i]).sum();
                }
                out.directed_jacobian[i] = -(sum[0] + sum[1]);
            }
        }
        DirectedRows::PerHand => {
            for side in 0..SIDES {
                for i in 0..nv {
                    let value: f64 = (0..3).map(|a| normal(side, a) * hand_row(side, a)[i]).sum();
                    out.directed_jacobian[side * nv + i] = -value;
                }
            }
        }
    }

    // CoM of robot (+ the carried mass) over the support centre
    let tasks = &mut out.task_matrix;
    for axis in 0..2 {
        gather(
            jac,
            nt,
            cols,
            jacobian_rows::COM + axis,
            &mut tasks[axis * nv..(axis + 1) * nv],
        );
    }
    let com = &p.subtree_com[3 * layout.root_body..3 * layout.root_body + 2];
    let mut com_target = [p.support_center[0], p.support_center[1]];
    if p.carried_kg > 0.0 {
        let mass = layout.robot_mass;
        for (axis, target) in com_target.iter_mut().enumerate() {
            let object = 0.5
                * (p.site_position[3 * layout.hand_sites[0] + axis]
                    + p.site_position[3 * layout.hand_sites[1] + axis]);
            *target = ((mass + p.carried_kg) * *target - p.carried_kg * object) / mass;
        }
    }
    for axis in 0..2 {
        out.com_error[axis] = com_target[axis] - com[axis];
        let velocity = dot(&tasks[axis * nv..(axis + 1) * nv], &qvel);
        out.task_target[axis] = g.com_kp * out.com_error[axis] - g.com_kd * velocity;
    }

    // pelvis orientation: the reference's roll and pitch at the current yaw
    for axis in 0..3 {
        let row = 2 + axis;
        let source = jacobian_rows::PELVIS_ANGULAR + axis;
        gather(jac, nt, cols, source, &mut tasks[row * nv..(row + 1) * nv]);
    }
    let pelvis = rotation(p.body_rotation, layout.root_body);
    let reference = quaternion_matrix(&p.target_qpos[3..7]);
    let (sine, cosine) = (yaw_of(&pelvis) - yaw_of(&reference)).sin_cos();
    let yaw = Matrix3::new(cosine, -sine, 0.0, sine, cosine, 0.0, 0.0, 0.0, 1.0);
    let pelvis_error = so3::rotation_error(&(yaw * reference), &pelvis);
    for axis in 0..3 {
        let row = 2 + axis;
        let velocity = dot(&tasks[row * nv..(row + 1) * nv], &qvel);
        out.task_target[row] = g.pelvis_kp * pelvis_error[axis] - g.pelvis_kd * velocity;
    }

    // palms toward their targets
    let mut task_rows = BODY_TASK_ROWS;
    if let Some(poses) = p.hand_targets {
        let feed_forward = hand_target_velocity(g, poses, p.previous_hand_targets);
        for (side, (&site, feed_forward)) in layout.hand_sites.iter().zip(&feed_forward).enumerate()
        {
            let (target_rotation, target_position) = pose(poses, side);
            let mut position_error = target_position - vector(p.site_position, site);
            let rotation_error =
                so3::rotation_error(&target_rotation, &rotation(p.site_rotation, site));
            if p.directed == DirectedRows::SharedSqueeze {
                let n = vector(p.normals, side);
                position_error -= position_error.dot(&n) * n;
            }
            for r in 0..6 {
                let row = BODY_TASK_ROWS + 6 * side + r;
                let jacobian = hand_row(side, r);
                tasks[row * nv..(row + 1) * nv].copy_from_slice(jacobian);
                let velocity = dot(jacobian, &qvel) - feed_forward[r];
                gather(
                    jac,
                    nt,
                    cols,
                    jacobian_rows::HAND_DOT + 6 * side + r,
                    &mut drift,
                );
                let (error, part) = if r < 3 {
                    (position_error[r], 0)
                } else {
                    (rotation_error[r - 3], 1)
                };
                out.task_target[row] =
                    g.hand_kp[part] * error - g.hand_kd[part] * velocity - dot(&drift, &qvel);
            }
        }
        task_rows = TASK_ROWS_WITH_HANDS;
    } else {
        tasks[BODY_TASK_ROWS * nv..].fill(0.0);
        out.task_target[BODY_TASK_ROWS..].fill(0.0);
    }

    // posture (diagonal rows): joints toward the reference
    out.diagonal_target[..FLOATING_DOFS].fill(0.0);
    for (j, &address) in layout.joint_qpos.iter().enumerate() {
        let dof = FLOATING_DOFS + j;
        out.diagonal_target[dof] = g.posture_kp * (p.target_qpos[7 + j] - p.qpos[address])
            + g.posture_kd * (p.target_qvel[dof] - qvel[dof]);
    }
    task_rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::Lcg;

    /// A random layout over a model of `nt` dofs whose robot block is `nv` of them (not
    /// contiguous), 4 corners per foot, and random inputs.
    struct Case {
        layout: StanceRowsLayout,
        nq: usize,
        arrays: Vec<Vec<f64>>,
        hands: Vec<f64>,
        previous: Vec<f64>,
    }

    fn random_rotation(rng: &mut Lcg) -> Matrix3<f64> {
        let axis = Vector3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        *so3::exp(&(axis * rng.range(0.1, 1.5)))
            .to_rotation_matrix()
            .matrix()
    }

    fn rotations(rng: &mut Lcg, count: usize) -> Vec<f64> {
        (0..count)
            .flat_map(|_| {
                let r = random_rotation(rng);
                (0..9).map(move |k| r[(k / 3, k % 3)])
            })
            .collect()
    }

    fn poses(rng: &mut Lcg) -> Vec<f64> {
        let mut out = vec![0.0; 32];
        for side in 0..2 {
            let r = random_rotation(rng);
            for i in 0..3 {
                for j in 0..3 {
                    out[16 * side + 4 * i + j] = r[(i, j)];
                }
                out[16 * side + 4 * i + 3] = rng.range(-1.0, 1.0);
            }
            out[16 * side + 15] = 1.0;
        }
        out
    }

    fn case(seed: u64) -> Case {
        let mut rng = Lcg(seed);
        let nt = 12;
        let columns = vec![1, 2, 3, 4, 5, 6, 8, 9, 11];
        let nq = 14;
        let gains = StanceRowGains {
            foot_kp: 400.0,
            foot_kd: 40.0,
            com_kp: 30.0,
            com_kd: 10.0,
            pelvis_kp: 100.0,
            pelvis_kd: 20.0,
            hand_kp: [200.0, 150.0],
            hand_kd: [25.0, 20.0],
            hand_velocity_caps: [0.5, 2.0],
            posture_kp: 50.0,
            posture_kd: 7.0,
            timestep: 0.005,
        };
        let corners = (0..8)
            .map(|_| [rng.range(-0.1, 0.1), rng.range(-0.05, 0.05), -0.03])
            .collect();
        let layout = StanceRowsLayout {
            columns,
            total_dofs: nt,
            joint_qpos: vec![8, 9, 11],
            foot_bodies: [2, 3],
            hand_sites: [0, 2],
            root_body: 1,
            corners,
            robot_mass: 35.0,
            gains,
        };
        let nbody = 4;
        let mut random = |n: usize| -> Vec<f64> { (0..n).map(|_| rng.range(-1.0, 1.0)).collect() };
        let arrays = vec![
            random(nt * nt),                   // 0 mass
            random(nt),                        // 1 bias
            random(nt),                        // 2 passive
            random(nq),                        // 3 qpos
            random(nt),                        // 4 qvel
            random(3 * nbody),                 // 5 xpos
            vec![],                            // 6 xmat (below)
            random(9),                         // 7 site_xpos
            vec![],                            // 8 site_xmat (below)
            random(3 * nbody),                 // 9 subtree_com
            random(jacobian_rows::TOTAL * nt), // 10 jacobians
            random(6),                         // 11 foot_position
            vec![],                            // 12 foot_rotation (below)
            random(3),                         // 13 support_center
            random(7 + 3),                     // 14 target qpos
            random(9),                         // 15 target qvel
            random(6),                         // 16 hand force
            random(6),                         // 17 hand moment
            random(6),                         // 18 normals
        ];
        let mut arrays = arrays;
        arrays[6] = rotations(&mut rng, nbody);
        arrays[8] = rotations(&mut rng, 3);
        arrays[12] = rotations(&mut rng, 2);
        for normal in arrays[18].chunks_exact_mut(3) {
            let length = Vector3::new(normal[0], normal[1], normal[2]).norm();
            normal.iter_mut().for_each(|v| *v /= length);
        }
        let hands = poses(&mut rng);
        let previous = poses(&mut rng);
        Case {
            layout,
            nq,
            arrays,
            hands,
            previous,
        }
    }

    fn inputs<'a>(c: &'a Case, directed: DirectedRows, carried_kg: f64) -> StanceRowsInputs<'a> {
        let a = &c.arrays;
        StanceRowsInputs {
            mass: &a[0],
            bias: &a[1],
            passive: &a[2],
            qpos: &a[3],
            qvel: &a[4],
            body_position: &a[5],
            body_rotation: &a[6],
            site_position: &a[7],
            site_rotation: &a[8],
            subtree_com: &a[9],
            jacobians: &a[10],
            foot_position: &a[11],
            foot_rotation: &a[12],
            support_center: &a[13],
            target_qpos: &a[14],
            target_qvel: &a[15],
            hand_targets: Some(&c.hands),
            previous_hand_targets: Some(&c.previous),
            hand_force: &a[16],
            hand_moment: &a[17],
            normals: &a[18],
            directed,
            carried_kg,
        }
    }

    struct Owned {
        buffers: Vec<Vec<f64>>,
    }

    impl Owned {
        fn new(layout: &StanceRowsLayout) -> Self {
            let nv = layout.nv();
            let sizes = [
                nv * nv,
                nv,
                3 * layout.contact_points() * nv,
                12 * nv,
                12,
                17 * nv,
                17,
                nv,
                2 * nv,
                2,
            ];
            Self {
                buffers: sizes.iter().map(|&n| vec![f64::NAN; n]).collect(),
            }
        }

        fn run(&mut self, layout: &StanceRowsLayout, p: &StanceRowsInputs<'_>) -> Result<usize> {
            let [mass, bias, contact, constraint, ct, tasks, tt, dt, directed, com] =
                &mut self.buffers[..]
            else {
                unreachable!()
            };
            let mut out = StanceRowsOutputs {
                mass,
                bias,
                contact_jacobian: contact,
                constraint,
                constraint_target: ct,
                task_matrix: tasks,
                task_target: tt,
                diagonal_target: dt,
                directed_jacobian: directed,
                com_error: com,
            };
            compute(layout, p, &mut out)
        }
    }

    /// Column `c` of stacked Jacobian row `row`.
    fn jac(c: &Case, row: usize, column: usize) -> f64 {
        c.arrays[10][row * c.layout.total_dofs + column]
    }

    #[test]
    fn corner_jacobians_are_the_point_velocity_map() {
        // independent: the velocity of a point fixed in the foot is v + ω × (R c)
        let c = case(3);
        let mut out = Owned::new(&c.layout);
        out.run(&c.layout, &inputs(&c, DirectedRows::None, 0.0))
            .unwrap();
        let nv = c.layout.nv();
        let qdot: Vec<f64> = (0..nv).map(|i| (i as f64 * 0.37).sin()).collect();
        for side in 0..2 {
            let r = rotation(&c.arrays[6], c.layout.foot_bodies[side]);
            let (mut v, mut w) = (Vector3::zeros(), Vector3::zeros());
            for (j, &col) in c.layout.columns.iter().enumerate() {
                for a in 0..3 {
                    v[a] += jac(&c, 6 * side + a, col) * qdot[j];
                    w[a] += jac(&c, 6 * side + 3 + a, col) * qdot[j];
                }
            }
            for k in 0..4 {
                let corner = Vector3::from(c.layout.corners[4 * side + k]);
                let expected = v + w.cross(&(r * corner));
                for a in 0..3 {
                    let row = 3 * (4 * side + k) + a;
                    let got = dot(&out.buffers[2][row * nv..(row + 1) * nv], &qdot);
                    assert!(
                        (got - expected[a]).abs() < 1e-12,
                        "{got} vs {}",
                        expected[a]
                    );
                }
            }
        }
    }

    #[test]
    fn blocks_targets_and_directed_rows_follow_the_formulas() {
        let c = case(5);
        let l = &c.layout;
        let (nv, nt) = (l.nv(), l.total_dofs);
        let a = &c.arrays;
        for directed in [
            DirectedRows::None,
            DirectedRows::SharedSqueeze,
            DirectedRows::PerHand,
        ] {
            let mut out = Owned::new(l);
            let rows = out.run(l, &inputs(&c, directed, 2.0)).unwrap();
            assert_eq!(rows, TASK_ROWS_WITH_HANDS);
            let b = &out.buffers;
            let qvel: Vec<f64> = l.columns.iter().map(|&k| a[4][k]).collect();
            for (i, &ci) in l.columns.iter().enumerate() {
                for (j, &cj) in l.columns.iter().enumerate() {
                    assert_eq!(b[0][i * nv + j], a[0][ci * nt + cj]);
                }
                // bias minus the hands' known force and moment through their Jacobians
                let mut external = 0.0;
                for side in 0..2 {
                    for axis in 0..3 {
                        external += a[16][3 * side + axis] * jac(&c, 24 + 6 * side + axis, ci);
                        external += a[17][3 * side + axis] * jac(&c, 27 + 6 * side + axis, ci);
                    }
                }
                let expected = a[1][ci] - a[2][ci] - external;
                assert!((b[1][i] - expected).abs() < 1e-12);
            }
            // the foot constraint target: kp err − kd v − J̇ q̇ (position rows)
            for side in 0..2 {
                let body = l.foot_bodies[side];
                for axis in 0..3 {
                    let row = 6 * side + axis;
                    let v: f64 = (0..nv).map(|j| jac(&c, row, l.columns[j]) * qvel[j]).sum();
                    let drift: f64 = (0..nv)
                        .map(|j| jac(&c, 12 + row, l.columns[j]) * qvel[j])
                        .sum();
                    let error = a[11][3 * side + axis] - a[5][3 * body + axis];
                    let expected = 400.0 * error - 40.0 * v - drift;
                    assert!((b[4][row] - expected).abs() < 1e-12);
                }
            }
            // directed rows
            for i in 0..nv {
                let col = l.columns[i];
                let per: Vec<f64> = (0..2)
                    .map(|s| {
                        (0..3)
                            .map(|k| a[18][3 * s + k] * jac(&c, 24 + 6 * s + k, col))
                            .sum()
                    })
                    .collect();
                let (first, second) = match directed {
                    DirectedRows::None => (0.0, 0.0),
                    DirectedRows::SharedSqueeze => (-(per[0] + per[1]), 0.0),
                    DirectedRows::PerHand => (-per[0], -per[1]),
                };
                assert!((b[8][i] - first).abs() < 1e-12 && (b[8][nv + i] - second).abs() < 1e-12);
            }
            // CoM target shifted by the carried mass: (M + m) c − m o = M target
            let hands = [l.hand_sites[0], l.hand_sites[1]];
            for axis in 0..2 {
                let object = 0.5 * (a[7][3 * hands[0] + axis] + a[7][3 * hands[1] + axis]);
                let target = b[9][axis] + a[9][3 * l.root_body + axis];
                let balanced = l.robot_mass * target + 2.0 * object;
                assert!((balanced - (l.robot_mass + 2.0) * a[13][axis]).abs() < 1e-9);
            }
            // posture targets
            for (j, &address) in l.joint_qpos.iter().enumerate() {
                let dof = 6 + j;
                let expected =
                    50.0 * (a[14][7 + j] - a[3][address]) + 7.0 * (a[15][dof] - qvel[dof]);
                assert!((b[7][dof] - expected).abs() < 1e-12);
            }
            assert!(b[7][..6].iter().all(|&v| v == 0.0));
            // a shared squeeze drops the palm position error along the normal
            if directed == DirectedRows::SharedSqueeze {
                for side in 0..2 {
                    let n = vector(&a[18], side);
                    let mut along = 0.0;
                    for axis in 0..3 {
                        let row = 5 + 6 * side + axis;
                        let jr = &b[5][row * nv..(row + 1) * nv];
                        let v: f64 = dot(jr, &qvel);
                        let drift: f64 = (0..nv)
                            .map(|j| jac(&c, 36 + 6 * side + axis, l.columns[j]) * qvel[j])
                            .sum();
                        let ff =
                            hand_target_velocity(&l.gains, &c.hands, Some(&c.previous))[side][axis];
                        // recover the error from the target: (t + kd (v − ff) + drift) / kp
                        let error = (b[6][row] + 25.0 * (v - ff) + drift) / 200.0;
                        along += error * n[axis];
                    }
                    assert!(along.abs() < 1e-9, "{along}");
                }
            }
        }
    }

    #[test]
    fn pelvis_target_keeps_the_current_yaw() {
        // a reference that differs from the pelvis only in yaw gives no pelvis error
        let mut c = case(9);
        let root = c.layout.root_body;
        let angle: f64 = 0.7;
        let (s, co) = angle.sin_cos();
        let pelvis = Matrix3::new(co, -s, 0.0, s, co, 0.0, 0.0, 0.0, 1.0);
        for k in 0..9 {
            c.arrays[6][9 * root + k] = pelvis[(k / 3, k % 3)];
        }
        c.arrays[14][3..7].copy_from_slice(&[0.8_f64.cos(), 0.0, 0.0, 0.8_f64.sin()]);
        for row in 51..54 {
            for k in 0..c.layout.total_dofs {
                c.arrays[10][row * c.layout.total_dofs + k] = 0.0;
            }
        }
        let mut out = Owned::new(&c.layout);
        out.run(&c.layout, &inputs(&c, DirectedRows::None, 0.0))
            .unwrap();
        for row in 2..5 {
            assert!(out.buffers[6][row].abs() < 1e-9, "{}", out.buffers[6][row]);
        }
    }

    #[test]
    fn quaternion_matrix_is_the_rotation() {
        let q = nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let m = quaternion_matrix(&[q.w, q.i, q.j, q.k]);
        assert!((m - q.to_rotation_matrix().matrix()).norm() < 1e-14);
        assert_eq!(
            quaternion_matrix(&[1.0, 0.0, 0.0, 0.0]),
            Matrix3::identity()
        );
    }

    #[test]
    fn feed_forward_velocity_is_capped() {
        let c = case(11);
        let v = hand_target_velocity(&c.layout.gains, &c.hands, Some(&c.previous));
        for side in v {
            let linear = Vector3::new(side[0], side[1], side[2]).norm();
            let angular = Vector3::new(side[3], side[4], side[5]).norm();
            assert!(linear <= 0.5 + 1e-12 && angular <= 2.0 + 1e-12);
        }
        assert_eq!(
            hand_target_velocity(&c.layout.gains, &c.hands, None),
            [[0.0; 6]; 2]
        );
    }

    #[test]
    fn without_palm_targets_five_rows_and_bad_inputs_are_named() {
        let c = case(13);
        let mut p = inputs(&c, DirectedRows::None, 0.0);
        p.hand_targets = None;
        let mut out = Owned::new(&c.layout);
        assert_eq!(out.run(&c.layout, &p).unwrap(), BODY_TASK_ROWS);
        let short = vec![0.0; 3];
        let mut bad = p;
        bad.qvel = &short;
        let error = out.run(&c.layout, &bad).unwrap_err();
        assert!(matches!(error, Error::Shape { ref input, .. } if input == "qvel"));
        let mut rotations = c.arrays[12].clone();
        rotations[4] = f64::NAN;
        let mut bad = p;
        bad.foot_rotation = &rotations;
        let error = out.run(&c.layout, &bad).unwrap_err();
        assert!(matches!(error, Error::NonFinite { ref input, .. } if input == "foot_rotation"));
        let mut bad = p;
        bad.carried_kg = -1.0;
        assert!(matches!(
            out.run(&c.layout, &bad).unwrap_err(),
            Error::InvalidValue { .. }
        ));
        let mut layout = c.layout.clone();
        layout.columns[0] = 99;
        assert!(matches!(
            out.run(&layout, &p).unwrap_err(),
            Error::InvalidValue { ref input, .. } if input == "columns"
        ));
        let _ = c.nq;
    }
}
