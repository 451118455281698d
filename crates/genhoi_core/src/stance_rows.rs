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

use crate::error::{check_finite, check_non_negative, check_positive, expect_len, Error, Result};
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
        check_positive("robot_mass", self.robot_mass)?;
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
        check_positive("timestep", g.timestep)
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
    check_non_negative("carried_kg", p.carried_kg)?;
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
mod tests;
