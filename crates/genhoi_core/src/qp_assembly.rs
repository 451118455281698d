//! Dense matrices of the task-space inverse-dynamics QP of a floating-base robot on point
//! contacts (the stance controller's QP, issue 11; Python: `genhoi.tracking.whole_body.qp`).
//!
//! Variables `x = [q̈ (nv), f (3 n_c), λ (n_d), s (n_a)]`, `n_a = nv − 6`: generalized
//! accelerations (floating base first), one world-frame force per contact point (N), the
//! magnitudes of `n_d` directed forces (N; generalized force per newton = a row `d_i` of `D`) and
//! one torque slack per actuated joint (N·m). With `J = [J_c; D]` (`(3 n_c + n_d) × nv`) and
//! `τ(x) = M_a q̈ + b_a − J_aᵀ [f; λ]` (the actuated rows of `M q̈ + b = Sᵀ τ + Jᵀ [f; λ]`):
//!
//! - cost `½ xᵀ H x + gᵀ x` = `Σ_k w_k (A_k q̈ − a_k)² + Σ_i d_i (q̈_i − t_i)² + w_f ‖f‖²
//!   + Σ_i w_{λ,i} (λ_i − λ*_i)² + w_s ‖s‖²` up to a constant and the factor ½ (H carries the
//!   Gauss–Newton `AᵀWA`, not `2 AᵀWA`: the minimiser is the same);
//! - equalities `A x = b`: the 6 floating-base rows `M_u q̈ − J_uᵀ [f; λ] = −b_u`, then the
//!   acceleration constraint rows `E q̈ = e`;
//! - inequalities `l ≤ C x ≤ u`: per contact point the pyramid rows `±f_x − μ f_z ≤ 0`,
//!   `±f_y − μ f_z ≤ 0`, `f_z ≥ f_min`; then `λ_lo ≤ λ ≤ λ_hi`; then the torque rows
//!   `lo − b_a ≤ M_a q̈ − J_aᵀ [f; λ] − s ≤ hi − b_a`. An absent bound is ±[`INFINITY`].
//!
//! Every matrix is dense and row-major (`m[i · cols + j]`), the layout numpy hands over; every
//! entry of the outputs is written on each call (no state between calls).

use crate::error::{check_finite, check_non_negative, check_positive, expect_len, Error, Result};

/// The floating base's dofs in front of the actuated ones.
pub const FLOATING_DOFS: usize = 6;
/// Stands for an absent bound (proxsuite's convention for "no bound" is any value ≥ 1e20).
pub const INFINITY: f64 = 1e20;
/// Inequality rows of one contact point's friction pyramid (4 faces + the normal-force bound).
pub const PYRAMID_ROWS: usize = 5;

/// A dense row-major matrix borrowed from the caller (`rows × cols`, `data.len() == rows · cols`).
#[derive(Debug, Clone, Copy)]
pub struct RowMajor<'a> {
    pub data: &'a [f64],
    pub rows: usize,
    pub cols: usize,
}

impl<'a> RowMajor<'a> {
    /// Wraps `data` as `rows × cols`; a length mismatch is a [`Error::Shape`] naming `input`.
    pub fn new(input: &str, data: &'a [f64], rows: usize, cols: usize) -> Result<Self> {
        if data.len() != rows * cols {
            return Err(Error::shape(
                input,
                format!("{rows}×{cols} = {} values", rows * cols),
                format!("{} values", data.len()),
            ));
        }
        Ok(Self { data, rows, cols })
    }

    fn row(&self, i: usize) -> &'a [f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }
}

/// Sizes and constant parameters of the QP (fixed for a controller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpLayout {
    /// Robot dofs, floating base first (`> 6`).
    pub nv: usize,
    /// Point contacts `n_c`.
    pub contact_points: usize,
    /// Acceleration-constraint rows `n_e`.
    pub constraint_rows: usize,
    /// Directed force magnitudes `n_d`.
    pub directed_forces: usize,
    /// Pyramid coefficient `μ` (> 0).
    pub friction: f64,
    /// `f_min` (N, ≥ 0).
    pub min_normal_force: f64,
    /// Weight on every contact-force component (1/N², > 0).
    pub force_regularization: f64,
    /// Weight on every torque slack (1/(N·m)², > 0).
    pub slack_weight: f64,
}

impl QpLayout {
    /// Checks the sizes and constants (`InvalidValue` naming the field otherwise).
    pub fn validate(&self) -> Result<()> {
        if self.nv <= FLOATING_DOFS {
            return Err(Error::invalid(
                "nv",
                format!("must be > {FLOATING_DOFS}, got {}", self.nv),
            ));
        }
        let positive = [
            ("friction", self.friction),
            ("force_regularization", self.force_regularization),
            ("slack_weight", self.slack_weight),
        ];
        for (name, value) in positive {
            check_positive(name, value)?;
        }
        check_non_negative("min_normal_force", self.min_normal_force)
    }

    /// Actuated joints `n_a = nv − 6`.
    pub fn actuated(&self) -> usize {
        self.nv - FLOATING_DOFS
    }

    /// Force unknowns `3 n_c + n_d` (contact components, then the directed magnitudes).
    pub fn forces(&self) -> usize {
        3 * self.contact_points + self.directed_forces
    }

    /// Variables `nv + 3 n_c + n_d + n_a`.
    pub fn variables(&self) -> usize {
        self.nv + self.forces() + self.actuated()
    }

    /// Equality rows `6 + n_e`.
    pub fn equality_rows(&self) -> usize {
        FLOATING_DOFS + self.constraint_rows
    }

    /// Inequality rows `5 n_c + n_d + n_a`.
    pub fn inequality_rows(&self) -> usize {
        PYRAMID_ROWS * self.contact_points + self.directed_forces + self.actuated()
    }
}

/// One step's data (robot block, floating base first); sizes as in the module docs, `k` task rows.
#[derive(Debug, Clone, Copy)]
pub struct QpInputs<'a> {
    /// `(nv, nv)` joint-space inertia.
    pub mass: RowMajor<'a>,
    /// `(nv,)` bias forces minus known external generalized forces.
    pub bias: &'a [f64],
    /// `(3 n_c, nv)` world-frame point Jacobians of the contact points.
    pub contact_jacobian: RowMajor<'a>,
    /// `(n_e, nv)` and `(n_e,)`: `E q̈ = e`.
    pub constraint_matrix: RowMajor<'a>,
    pub constraint_target: &'a [f64],
    /// `(k, nv)`, `(k,)`, `(k,)`: weighted task rows.
    pub task_matrix: RowMajor<'a>,
    pub task_target: &'a [f64],
    pub task_weight: &'a [f64],
    /// `(nv,)` each: `Σ d_i (q̈_i − t_i)²`.
    pub diagonal_weight: &'a [f64],
    pub diagonal_target: &'a [f64],
    /// `(n_a,)` actuator limits (N·m).
    pub torque_low: &'a [f64],
    pub torque_high: &'a [f64],
    /// `(n_d, nv)` generalized force per newton of each directed force.
    pub directed_jacobian: RowMajor<'a>,
    /// `(n_d,)` each: target (N), weight (1/N²), bounds (N) of the directed forces.
    pub directed_target: &'a [f64],
    pub directed_weight: &'a [f64],
    pub directed_low: &'a [f64],
    pub directed_high: &'a [f64],
}

/// The dense QP `min ½ xᵀHx + gᵀx  s.t.  A x = b,  l ≤ C x ≤ u`, written into caller buffers
/// (row-major; sizes from [`QpLayout`]: `H` n×n, `A` (6+n_e)×n, `C` (5n_c+n_d+n_a)×n).
#[derive(Debug)]
pub struct QpMatricesMut<'a> {
    pub h: &'a mut [f64],
    pub g: &'a mut [f64],
    pub a: &'a mut [f64],
    pub b: &'a mut [f64],
    pub c: &'a mut [f64],
    pub l: &'a mut [f64],
    pub u: &'a mut [f64],
}

fn expect_matrix(input: &str, m: &RowMajor<'_>, rows: usize, cols: usize) -> Result<()> {
    if m.rows != rows || m.cols != cols {
        return Err(Error::shape(
            input,
            format!("({rows}, {cols})"),
            format!("({}, {})", m.rows, m.cols),
        ));
    }
    Ok(())
}

/// Checks every input's shape against `layout` (task rows `k` from `task_target`) and that every
/// input is finite (the bounds `torque_low/high`, `directed_low/high` may be ±∞ or ±[`INFINITY`]).
pub fn check_inputs(layout: &QpLayout, p: &QpInputs<'_>) -> Result<()> {
    let (nv, na, nd) = (layout.nv, layout.actuated(), layout.directed_forces);
    let k = p.task_target.len();
    expect_matrix("mass", &p.mass, nv, nv)?;
    expect_len("bias", p.bias.len(), nv)?;
    expect_matrix(
        "contact_jacobian",
        &p.contact_jacobian,
        3 * layout.contact_points,
        nv,
    )?;
    expect_matrix(
        "constraint_matrix",
        &p.constraint_matrix,
        layout.constraint_rows,
        nv,
    )?;
    expect_len(
        "constraint_target",
        p.constraint_target.len(),
        layout.constraint_rows,
    )?;
    expect_matrix("task_matrix", &p.task_matrix, k, nv)?;
    expect_len("task_weight", p.task_weight.len(), k)?;
    expect_len("diagonal_weight", p.diagonal_weight.len(), nv)?;
    expect_len("diagonal_target", p.diagonal_target.len(), nv)?;
    expect_len("torque_low", p.torque_low.len(), na)?;
    expect_len("torque_high", p.torque_high.len(), na)?;
    expect_matrix("directed_jacobian", &p.directed_jacobian, nd, nv)?;
    expect_len("directed_target", p.directed_target.len(), nd)?;
    expect_len("directed_weight", p.directed_weight.len(), nd)?;
    expect_len("directed_low", p.directed_low.len(), nd)?;
    expect_len("directed_high", p.directed_high.len(), nd)?;
    let finite = [
        ("mass", p.mass.data),
        ("bias", p.bias),
        ("contact_jacobian", p.contact_jacobian.data),
        ("constraint_matrix", p.constraint_matrix.data),
        ("constraint_target", p.constraint_target),
        ("task_matrix", p.task_matrix.data),
        ("task_target", p.task_target),
        ("task_weight", p.task_weight),
        ("diagonal_weight", p.diagonal_weight),
        ("diagonal_target", p.diagonal_target),
        ("directed_jacobian", p.directed_jacobian.data),
        ("directed_target", p.directed_target),
        ("directed_weight", p.directed_weight),
    ];
    for (name, values) in finite {
        check_finite(name, values)?;
    }
    for (name, values) in [
        ("torque_low", p.torque_low),
        ("torque_high", p.torque_high),
        ("directed_low", p.directed_low),
        ("directed_high", p.directed_high),
    ] {
        if let Some(index) = values.iter().position(|v| v.is_nan()) {
            return Err(Error::NonFinite {
                input: name.to_owned(),
                index,
            });
        }
    }
    Ok(())
}

fn check_outputs(layout: &QpLayout, out: &QpMatricesMut<'_>) -> Result<()> {
    let n = layout.variables();
    let (ne, ni) = (layout.equality_rows(), layout.inequality_rows());
    expect_len("H", out.h.len(), n * n)?;
    expect_len("g", out.g.len(), n)?;
    expect_len("A", out.a.len(), ne * n)?;
    expect_len("b", out.b.len(), ne)?;
    expect_len("C", out.c.len(), ni * n)?;
    expect_len("l", out.l.len(), ni)?;
    expect_len("u", out.u.len(), ni)
}

/// Element `k` of the force Jacobian `J = [J_c; D]`, row `k`, column `column`.
#[inline]
fn force_jacobian(p: &QpInputs<'_>, contact_rows: usize, k: usize, column: usize) -> f64 {
    if k < contact_rows {
        p.contact_jacobian.data[k * p.contact_jacobian.cols + column]
    } else {
        p.directed_jacobian.data[(k - contact_rows) * p.directed_jacobian.cols + column]
    }
}

/// Writes the dense QP of `inputs` into `out` (every entry). Checks `layout`, the input shapes and
/// finiteness ([`check_inputs`]) and the output sizes first; nothing is written on an error.
pub fn assemble(
    layout: &QpLayout,
    inputs: &QpInputs<'_>,
    out: &mut QpMatricesMut<'_>,
) -> Result<()> {
    layout.validate()?;
    check_inputs(layout, inputs)?;
    check_outputs(layout, out)?;
    assemble_unchecked(layout, inputs, out);
    Ok(())
}

/// [`assemble`] without the checks (sizes must match; the caller has checked them).
pub fn assemble_unchecked(layout: &QpLayout, p: &QpInputs<'_>, out: &mut QpMatricesMut<'_>) {
    let (nv, na) = (layout.nv, layout.actuated());
    let nc3 = 3 * layout.contact_points;
    let nf = layout.forces();
    let n = layout.variables();
    let force0 = nv;
    let directed0 = nv + nc3;
    let slack0 = nv + nf;

    // cost: H[:nv, :nv] = Tᵀ W T + diag(d), g[:nv] = −Tᵀ W t − d ∘ t_d (upper triangle, mirrored)
    out.h.fill(0.0);
    out.g.fill(0.0);
    for (r, &weight) in p.task_weight.iter().enumerate() {
        let row = p.task_matrix.row(r);
        let weighted_target = weight * p.task_target[r];
        for i in 0..nv {
            let a = weight * row[i];
            if a != 0.0 {
                let h_row = &mut out.h[i * n + i..i * n + nv];
                for (h, &t) in h_row.iter_mut().zip(&row[i..]) {
                    *h += a * t;
                }
            }
            out.g[i] -= weighted_target * row[i];
        }
    }
    for i in 0..nv {
        out.h[i * n + i] += p.diagonal_weight[i];
        out.g[i] -= p.diagonal_weight[i] * p.diagonal_target[i];
        for j in 0..i {
            out.h[i * n + j] = out.h[j * n + i];
        }
    }
    for k in 0..nc3 {
        out.h[(force0 + k) * (n + 1)] = layout.force_regularization;
    }
    for i in 0..layout.directed_forces {
        let index = directed0 + i;
        out.h[index * (n + 1)] = p.directed_weight[i];
        out.g[index] = -p.directed_weight[i] * p.directed_target[i];
    }
    for j in 0..na {
        out.h[(slack0 + j) * (n + 1)] = layout.slack_weight;
    }

    // equalities: floating-base rows of the dynamics, then E q̈ = e
    out.a.fill(0.0);
    for r in 0..FLOATING_DOFS {
        let a_row = &mut out.a[r * n..(r + 1) * n];
        a_row[..nv].copy_from_slice(p.mass.row(r));
        for k in 0..nf {
            a_row[force0 + k] = -force_jacobian(p, nc3, k, r);
        }
        out.b[r] = -p.bias[r];
    }
    for r in 0..layout.constraint_rows {
        let row = FLOATING_DOFS + r;
        out.a[row * n..row * n + nv].copy_from_slice(p.constraint_matrix.row(r));
        out.b[row] = p.constraint_target[r];
    }

    // inequalities: friction pyramids, directed bounds, torque rows with slack
    out.c.fill(0.0);
    let mu = layout.friction;
    for point in 0..layout.contact_points {
        let (fx, fy, fz) = (
            force0 + 3 * point,
            force0 + 3 * point + 1,
            force0 + 3 * point + 2,
        );
        let row0 = PYRAMID_ROWS * point;
        for (face, (column, sign)) in [(fx, 1.0), (fx, -1.0), (fy, 1.0), (fy, -1.0)]
            .into_iter()
            .enumerate()
        {
            let row = row0 + face;
            out.c[row * n + column] = sign;
            out.c[row * n + fz] = -mu;
            out.l[row] = -INFINITY;
            out.u[row] = 0.0;
        }
        let row = row0 + 4;
        out.c[row * n + fz] = 1.0;
        out.l[row] = layout.min_normal_force;
        out.u[row] = INFINITY;
    }
    let directed_rows0 = PYRAMID_ROWS * layout.contact_points;
    for i in 0..layout.directed_forces {
        let row = directed_rows0 + i;
        out.c[row * n + directed0 + i] = 1.0;
        out.l[row] = p.directed_low[i];
        out.u[row] = p.directed_high[i];
    }
    let torque_rows0 = directed_rows0 + layout.directed_forces;
    for j in 0..na {
        let row = torque_rows0 + j;
        let dof = FLOATING_DOFS + j;
        let c_row = &mut out.c[row * n..(row + 1) * n];
        c_row[..nv].copy_from_slice(p.mass.row(dof));
        for k in 0..nf {
            c_row[force0 + k] = -force_jacobian(p, nc3, k, dof);
        }
        c_row[slack0 + j] = -1.0;
        out.l[row] = p.torque_low[j] - p.bias[dof];
        out.u[row] = p.torque_high[j] - p.bias[dof];
    }
}

/// `(n_a,)` joint torques implied by the solution's accelerations and forces (the actuated rows
/// of the equations of motion): `τ = M_a q̈ + b_a − J_aᵀ [f; λ]`, N·m, not clipped.
pub fn implied_torque(
    layout: &QpLayout,
    p: &QpInputs<'_>,
    x: &[f64],
    torque: &mut [f64],
) -> Result<()> {
    expect_len("x", x.len(), layout.variables())?;
    expect_len("torque", torque.len(), layout.actuated())?;
    check_inputs(layout, p)?;
    let (nv, nc3, nf) = (layout.nv, 3 * layout.contact_points, layout.forces());
    let (acceleration, forces) = (&x[..nv], &x[nv..nv + nf]);
    for (j, out) in torque.iter_mut().enumerate() {
        let dof = FLOATING_DOFS + j;
        let inertial: f64 = p
            .mass
            .row(dof)
            .iter()
            .zip(acceleration)
            .map(|(m, a)| m * a)
            .sum();
        let external: f64 = (0..nf)
            .map(|k| force_jacobian(p, nc3, k, dof) * forces[k])
            .sum();
        *out = inertial + p.bias[dof] - external;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A small deterministic pseudo-random generator (no dependency).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
        fn vec(&mut self, n: usize) -> Vec<f64> {
            (0..n).map(|_| self.next()).collect()
        }
    }

    struct Owned {
        layout: QpLayout,
        data: Vec<Vec<f64>>,
        k: usize,
    }

    fn random(seed: u64, nv: usize, nc: usize, ne: usize, nd: usize, k: usize) -> Owned {
        let mut rng = Lcg(seed);
        let na = nv - FLOATING_DOFS;
        let sizes = [
            nv * nv,
            nv,
            3 * nc * nv,
            ne * nv,
            ne,
            k * nv,
            k,
            k,
            nv,
            nv,
            na,
            na,
            nd * nv,
            nd,
            nd,
            nd,
            nd,
        ];
        let mut data: Vec<Vec<f64>> = sizes.iter().map(|&s| rng.vec(s)).collect();
        for index in [6, 7, 8, 14] {
            for v in &mut data[index] {
                *v = v.abs() + 0.1; // weights > 0
            }
        }
        for v in &mut data[10] {
            *v = -v.abs() - 1.0;
        }
        for v in &mut data[11] {
            *v = v.abs() + 1.0;
        }
        let layout = QpLayout {
            nv,
            contact_points: nc,
            constraint_rows: ne,
            directed_forces: nd,
            friction: 0.57,
            min_normal_force: 1.5,
            force_regularization: 1e-5,
            slack_weight: 1e3,
        };
        Owned { layout, data, k }
    }

    impl Owned {
        fn inputs(&self) -> QpInputs<'_> {
            let (nv, d, l, k) = (self.layout.nv, &self.data, &self.layout, self.k);
            QpInputs {
                mass: RowMajor::new("mass", &d[0], nv, nv).unwrap(),
                bias: &d[1],
                contact_jacobian: RowMajor::new(
                    "contact_jacobian",
                    &d[2],
                    3 * l.contact_points,
                    nv,
                )
                .unwrap(),
                constraint_matrix: RowMajor::new("constraint_matrix", &d[3], l.constraint_rows, nv)
                    .unwrap(),
                constraint_target: &d[4],
                task_matrix: RowMajor::new("task_matrix", &d[5], k, nv).unwrap(),
                task_target: &d[6],
                task_weight: &d[7],
                diagonal_weight: &d[8],
                diagonal_target: &d[9],
                torque_low: &d[10],
                torque_high: &d[11],
                directed_jacobian: RowMajor::new(
                    "directed_jacobian",
                    &d[12],
                    l.directed_forces,
                    nv,
                )
                .unwrap(),
                directed_target: &d[13],
                directed_weight: &d[14],
                directed_low: &d[15],
                directed_high: &d[16],
            }
        }
    }

    fn assembled(owned: &Owned) -> [Vec<f64>; 7] {
        let l = &owned.layout;
        let (n, ne, ni) = (l.variables(), l.equality_rows(), l.inequality_rows());
        let mut buffers = [
            vec![f64::NAN; n * n],
            vec![f64::NAN; n],
            vec![f64::NAN; ne * n],
            vec![f64::NAN; ne],
            vec![f64::NAN; ni * n],
            vec![f64::NAN; ni],
            vec![f64::NAN; ni],
        ];
        let [h, g, a, b, c, lo, up] = &mut buffers;
        let mut out = QpMatricesMut {
            h,
            g,
            a,
            b,
            c,
            l: lo,
            u: up,
        };
        assemble(l, &owned.inputs(), &mut out).unwrap();
        buffers
    }

    fn matrix(data: &[f64], rows: usize, cols: usize) -> DMatrix<f64> {
        DMatrix::from_row_slice(rows, cols, data)
    }

    /// The QP's meaning, independent of the layout: for random `x`, the cost `½xᵀHx + gᵀx` equals
    /// the sum of squares of the module docs (minus its constant, halved), `A x − b` the
    /// dynamics/constraint residuals and `C x` the pyramid, bound and torque expressions.
    #[test]
    fn matrices_encode_the_documented_cost_and_constraints() {
        for (seed, nd) in [(1u64, 1usize), (2, 0), (3, 2)] {
            let owned = random(seed, 11, 3, 4, nd, 5);
            let l = owned.layout;
            let p = owned.inputs();
            let [h, g, a, b, c, lo, up] = assembled(&owned);
            let (nv, na, nc3, n) = (l.nv, l.actuated(), 3 * l.contact_points, l.variables());
            let h = matrix(&h, n, n);
            assert!((&h - h.transpose()).abs().max() == 0.0, "H symmetric");
            let mass = matrix(p.mass.data, nv, nv);
            let jacobian = {
                let mut j = DMatrix::zeros(l.forces(), nv);
                j.rows_mut(0, nc3)
                    .copy_from(&matrix(p.contact_jacobian.data, nc3, nv));
                j.rows_mut(nc3, nd)
                    .copy_from(&matrix(p.directed_jacobian.data, nd, nv));
                j
            };
            let mut rng = Lcg(seed + 100);
            for _ in 0..3 {
                let x = DVector::from_vec(rng.vec(n));
                let qdd = x.rows(0, nv).into_owned();
                let forces = x.rows(nv, l.forces()).into_owned();
                let slack = x.rows(nv + l.forces(), na).into_owned();
                // cost
                let tasks = matrix(p.task_matrix.data, owned.k, nv);
                let residual = &tasks * &qdd - DVector::from_column_slice(p.task_target);
                let mut expected: f64 = residual
                    .iter()
                    .zip(p.task_weight)
                    .map(|(r, w)| w * r * r)
                    .sum();
                for i in 0..nv {
                    expected += p.diagonal_weight[i] * (qdd[i] - p.diagonal_target[i]).powi(2);
                }
                expected += l.force_regularization * forces.rows(0, nc3).norm_squared();
                for i in 0..nd {
                    expected +=
                        p.directed_weight[i] * (forces[nc3 + i] - p.directed_target[i]).powi(2);
                }
                expected += l.slack_weight * slack.norm_squared();
                let constant: f64 = p
                    .task_weight
                    .iter()
                    .zip(p.task_target)
                    .map(|(w, t)| w * t * t)
                    .sum::<f64>()
                    + (0..nv)
                        .map(|i| p.diagonal_weight[i] * p.diagonal_target[i].powi(2))
                        .sum::<f64>()
                    + (0..nd)
                        .map(|i| p.directed_weight[i] * p.directed_target[i].powi(2))
                        .sum::<f64>();
                let cost = 0.5 * x.dot(&(&h * &x)) + DVector::from_column_slice(&g).dot(&x);
                assert!(
                    (cost - 0.5 * (expected - constant)).abs() < 1e-10 * (1.0 + expected.abs())
                );
                // equalities
                let dynamics = &mass * &qdd + DVector::from_column_slice(p.bias)
                    - jacobian.transpose() * &forces;
                let ax = matrix(&a, l.equality_rows(), n) * &x - DVector::from_column_slice(&b);
                for r in 0..FLOATING_DOFS {
                    assert!((ax[r] - dynamics[r]).abs() < 1e-12);
                }
                let constraint = matrix(p.constraint_matrix.data, l.constraint_rows, nv) * &qdd
                    - DVector::from_column_slice(p.constraint_target);
                for r in 0..l.constraint_rows {
                    assert!((ax[FLOATING_DOFS + r] - constraint[r]).abs() < 1e-12);
                }
                // inequalities
                let cx = matrix(&c, l.inequality_rows(), n) * &x;
                for point in 0..l.contact_points {
                    let (fx, fy, fz) = (
                        forces[3 * point],
                        forces[3 * point + 1],
                        forces[3 * point + 2],
                    );
                    let rows = PYRAMID_ROWS * point;
                    let faces = [
                        fx - l.friction * fz,
                        -fx - l.friction * fz,
                        fy - l.friction * fz,
                        -fy - l.friction * fz,
                    ];
                    for (face, value) in faces.into_iter().enumerate() {
                        assert!((cx[rows + face] - value).abs() < 1e-12);
                        assert_eq!((lo[rows + face], up[rows + face]), (-INFINITY, 0.0));
                    }
                    assert!((cx[rows + 4] - fz).abs() < 1e-12);
                    assert_eq!((lo[rows + 4], up[rows + 4]), (l.min_normal_force, INFINITY));
                }
                let head = PYRAMID_ROWS * l.contact_points;
                for i in 0..nd {
                    assert!((cx[head + i] - forces[nc3 + i]).abs() < 1e-12);
                    assert_eq!(
                        (lo[head + i], up[head + i]),
                        (p.directed_low[i], p.directed_high[i])
                    );
                }
                let mut torque = vec![0.0; na];
                implied_torque(&l, &p, x.as_slice(), &mut torque).unwrap();
                for j in 0..na {
                    let row = head + nd + j;
                    // lo ≤ τ − s ≤ hi  ⇔  lo − b ≤ C x ≤ hi − b
                    assert!((torque[j] - dynamics[FLOATING_DOFS + j]).abs() < 1e-12);
                    assert!(
                        (cx[row] + p.bias[FLOATING_DOFS + j] - (torque[j] - slack[j])).abs()
                            < 1e-12
                    );
                    assert!((lo[row] + p.bias[FLOATING_DOFS + j] - p.torque_low[j]).abs() < 1e-12);
                    assert!((up[row] + p.bias[FLOATING_DOFS + j] - p.torque_high[j]).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn bad_shapes_and_values_are_named() {
        let owned = random(7, 9, 2, 3, 1, 4);
        let mut layout = owned.layout;
        let mut buffers = assembled(&owned);
        let [h, g, a, b, c, lo, up] = &mut buffers;
        let mut out = QpMatricesMut {
            h,
            g,
            a,
            b,
            c,
            l: lo,
            u: up,
        };
        layout.contact_points = 3;
        match assemble(&layout, &owned.inputs(), &mut out) {
            Err(Error::Shape { input, .. }) => assert_eq!(input, "contact_jacobian"),
            other => panic!("expected a shape error, got {other:?}"),
        }
        layout = owned.layout;
        layout.friction = 0.0;
        match assemble(&layout, &owned.inputs(), &mut out) {
            Err(Error::InvalidValue { input, .. }) => assert_eq!(input, "friction"),
            other => panic!("expected an invalid value, got {other:?}"),
        }
        let mut bad = random(7, 9, 2, 3, 1, 4);
        bad.data[1][3] = f64::NAN;
        match assemble(&owned.layout, &bad.inputs(), &mut out) {
            Err(Error::NonFinite { input, index }) => {
                assert_eq!((input.as_str(), index), ("bias", 3))
            }
            other => panic!("expected a non-finite error, got {other:?}"),
        }
        let mut short = vec![0.0; 3];
        out.g = &mut short;
        match assemble(&owned.layout, &owned.inputs(), &mut out) {
            Err(Error::Shape { input, .. }) => assert_eq!(input, "g"),
            other => panic!("expected a shape error, got {other:?}"),
        }
    }
}
