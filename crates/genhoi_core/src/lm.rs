//! A bounded Levenberg–Marquardt solver for small dense nonlinear least squares:
//! `min ½‖r(x)‖²` subject to `lower ≤ x ≤ upper` (bounds may be infinite).
//!
//! Method (projected LM with an ε-active set, after Bertsekas' projected Newton and Ceres'
//! projected steps):
//! 1. at a feasible `x` with gradient `g = Jᵀr`, a coordinate is *active* when it sits within
//!    `ε = min(ε₀, ‖x − P(x − g)‖∞)` of a bound and the gradient pushes it outward;
//! 2. the damped Gauss–Newton system `(JᵀJ + μ D) δ = −g` is solved over the free coordinates
//!    (Cholesky; `D` = Marquardt's diagonal of `JᵀJ`, running maximum, clamped to `[1e-6, 1e32]`
//!    as in Ceres), active coordinates do not move. An optional Tikhonov term
//!    ([`LeastSquares::regularization`]) enters `JᵀJ`, `g` and the cost analytically. Free coordinates sitting on a bound whose step would point outward are pinned and the
//!    system re-solved, so the projection does not spoil the step;
//! 3. the trial point is the projection `P(x + δ)` onto the box; it is accepted when the
//!    actual cost reduction is a positive fraction of the reduction the linear model predicts
//!    for the *projected* step, and `μ` is updated with Nielsen's rule.
//!
//! Stops on a small projected gradient, a small accepted step, a small relative cost change
//! (or a model-predicted reduction below it, so that rounding noise is never chased; all
//! reported in [`Status`]), the iteration cap, or when the damping runs away
//! (no descent possible: [`Status::Stalled`]). The iterates never leave the box.

use crate::error::{check_non_negative, Result};

/// A least-squares problem: residual and Jacobian written into caller buffers.
pub trait LeastSquares {
    /// Number of parameters `n`.
    fn parameter_count(&self) -> usize;
    /// Number of residuals `m`.
    fn residual_count(&self) -> usize;
    /// Residual `r(x)` into `residual` (length `m`) and, when asked, the Jacobian `∂r/∂x`
    /// into `jacobian`, column-major `m × n` (`jacobian[column * m + row]`).
    fn evaluate(&mut self, x: &[f64], residual: &mut [f64], jacobian: Option<&mut [f64]>);

    /// An optional Tikhonov term `½ w ‖x − x_ref‖²` that the solver adds analytically
    /// (cheaper than `n` extra residual rows): `Some((w, x_ref))`.
    fn regularization(&self) -> Option<(f64, &[f64])> {
        None
    }
}

/// Which stopping test was met.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvergenceReason {
    /// `‖x − P(x − ∇F)‖∞ ≤ gradient_tolerance` (first-order optimality on the box).
    Gradient,
    /// An accepted step with `‖Δx‖ ≤ step_tolerance (‖x‖ + step_tolerance)`.
    Step,
    /// An accepted step that lowered the cost by at most `cost_tolerance · F`.
    CostChange,
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Converged(ConvergenceReason),
    /// The iteration cap was reached first.
    MaxIterations,
    /// The damping exceeded its cap without an acceptable step (no descent direction found).
    Stalled,
}

impl Status {
    /// True for every [`Status::Converged`] reason.
    pub fn is_converged(&self) -> bool {
        matches!(self, Status::Converged(_))
    }
}

/// Solver settings. Tolerances are absolute for the gradient, relative for step and cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    pub max_iterations: usize,
    pub gradient_tolerance: f64,
    pub step_tolerance: f64,
    pub cost_tolerance: f64,
    /// Initial `μ` (multiplies Marquardt's diagonal).
    pub initial_damping: f64,
    /// `μ` above this ends the solve as [`Status::Stalled`].
    pub max_damping: f64,
}

impl LmOptions {
    /// Fails with [`crate::Error::InvalidValue`] naming the first tolerance that is not finite and
    /// non-negative.
    pub fn check_tolerances(&self) -> Result<()> {
        check_non_negative("gradient_tolerance", self.gradient_tolerance)?;
        check_non_negative("step_tolerance", self.step_tolerance)?;
        check_non_negative("cost_tolerance", self.cost_tolerance)
    }
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            gradient_tolerance: 1e-10,
            step_tolerance: 1e-12,
            cost_tolerance: 1e-14,
            initial_damping: 1e-4,
            max_damping: 1e16,
        }
    }
}

/// What a solve did; the solution is left in the caller's `x`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub status: Status,
    /// Iterations (one linear solve and one trial evaluation each).
    pub iterations: usize,
    /// Residual + Jacobian evaluations.
    pub evaluations: usize,
    /// `½‖r‖²` at the (projected) start.
    pub initial_cost: f64,
    /// `½‖r‖²` at the solution.
    pub cost: f64,
    /// `‖x − P(x − ∇F)‖∞` at the solution.
    pub projected_gradient: f64,
}

const MIN_DIAGONAL: f64 = 1e-6;
const MAX_DIAGONAL: f64 = 1e32;
/// ε₀ of the active set.
const ACTIVE_EPSILON: f64 = 1e-8;
/// Minimum ratio of actual to predicted reduction for a step to be accepted.
const ACCEPT_RATIO: f64 = 1e-4;

/// Reusable buffers of the solver (allocation-free repeated solves of one size).
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    residual: Vec<f64>,
    jacobian: Vec<f64>,
    trial_residual: Vec<f64>,
    trial_jacobian: Vec<f64>,
    normal: Vec<f64>,
    gradient: Vec<f64>,
    diagonal: Vec<f64>,
    factor: Vec<f64>,
    free: Vec<usize>,
    delta: Vec<f64>,
    trial: Vec<f64>,
    reference: Vec<f64>,
}

impl Workspace {
    fn resize(&mut self, m: usize, n: usize) {
        self.residual.resize(m, 0.0);
        self.trial_residual.resize(m, 0.0);
        self.jacobian.resize(m * n, 0.0);
        self.trial_jacobian.resize(m * n, 0.0);
        self.normal.resize(n * n, 0.0);
        self.gradient.resize(n, 0.0);
        self.diagonal.clear();
        self.diagonal.resize(n, MIN_DIAGONAL);
        self.factor.resize(n * n, 0.0);
        self.free.clear();
        self.delta.resize(n, 0.0);
        self.trial.resize(n, 0.0);
    }
}

/// Projects `x` onto the box in place.
pub fn project(x: &mut [f64], lower: &[f64], upper: &[f64]) {
    for ((value, &lo), &hi) in x.iter_mut().zip(lower).zip(upper) {
        *value = value.max(lo).min(hi);
    }
}

/// `‖x − P(x − g)‖∞`.
pub fn projected_gradient_norm(x: &[f64], gradient: &[f64], lower: &[f64], upper: &[f64]) -> f64 {
    let mut norm: f64 = 0.0;
    for i in 0..x.len() {
        let moved = (x[i] - gradient[i]).max(lower[i]).min(upper[i]);
        norm = norm.max((x[i] - moved).abs());
    }
    norm
}

fn half_squared_norm(v: &[f64]) -> f64 {
    0.5 * v.iter().map(|a| a * a).sum::<f64>()
}

/// `Σ a_i b_i` with four independent accumulators (lets the compiler vectorise).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut lanes = [0.0; 4];
    let chunks = a.len() / 4;
    for c in 0..chunks {
        for l in 0..4 {
            lanes[l] += a[4 * c + l] * b[4 * c + l];
        }
    }
    let mut sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    for i in 4 * chunks..a.len() {
        sum += a[i] * b[i];
    }
    sum
}

/// `JᵀJ` (full `n × n`, row = column index) and `Jᵀr`.
fn normal_equations(
    jacobian: &[f64],
    residual: &[f64],
    m: usize,
    n: usize,
    normal: &mut [f64],
    gradient: &mut [f64],
) {
    for a in 0..n {
        let column_a = &jacobian[a * m..a * m + m];
        gradient[a] = dot(column_a, residual);
        for b in 0..=a {
            let value = dot(column_a, &jacobian[b * m..b * m + m]);
            normal[a * n + b] = value;
            normal[b * n + a] = value;
        }
    }
}

/// `½ w ‖x − x_ref‖²`, or 0.
fn regularization_cost(regularization: Option<(f64, &[f64])>, x: &[f64]) -> f64 {
    regularization.map_or(0.0, |(w, reference)| {
        0.5 * w
            * x.iter()
                .zip(reference)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
    })
}

/// Adds the Tikhonov term to `JᵀJ` (`+ w I`) and `Jᵀr` (`+ w (x − x_ref)`).
/// Sets `free` to the coordinates `0..n` not ε-active: not at a bound (within `epsilon`) that the
/// gradient pushes outward.
fn epsilon_free(
    x: &[f64],
    gradient: &[f64],
    lower: &[f64],
    upper: &[f64],
    epsilon: f64,
    n: usize,
    free: &mut Vec<usize>,
) {
    free.clear();
    for i in 0..n {
        let at_lower = x[i] <= lower[i] + epsilon && gradient[i] > 0.0;
        let at_upper = x[i] >= upper[i] - epsilon && gradient[i] < 0.0;
        if !(at_lower || at_upper) {
            free.push(i);
        }
    }
}

/// The running scaling diagonal: each entry the largest `JᵀJ` diagonal seen so far, clamped.
fn update_diagonal(diagonal: &mut [f64], normal: &[f64], n: usize) {
    for i in 0..n {
        diagonal[i] = diagonal[i]
            .max(normal[i * n + i])
            .clamp(MIN_DIAGONAL, MAX_DIAGONAL);
    }
}

/// Raises the damping after a rejected step (multiplied by `growth`, which doubles each time);
/// whether it has passed `max_damping`, i.e. the solve has stalled.
fn raise_damping(damping: &mut f64, growth: &mut f64, max_damping: f64) -> bool {
    *damping *= *growth;
    *growth *= 2.0;
    *damping > max_damping
}

fn add_regularization(
    regularization: Option<(f64, &[f64])>,
    x: &[f64],
    n: usize,
    normal: &mut [f64],
    gradient: &mut [f64],
) {
    if let Some((w, reference)) = regularization {
        for i in 0..n {
            normal[i * n + i] += w;
            gradient[i] += w * (x[i] - reference[i]);
        }
    }
}

/// In-place Cholesky of the `k × k` matrix `a` (row-major, lower triangle used) and solve of
/// `a x = b` into `b`. False if `a` is not numerically positive definite.
fn cholesky_solve(a: &mut [f64], b: &mut [f64], k: usize) -> bool {
    for j in 0..k {
        let row_j = &mut a[j * k..j * k + k];
        let d = row_j[j] - dot(&row_j[..j], &row_j[..j]);
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        row_j[j] = d;
        for i in j + 1..k {
            let (upper, lower) = a.split_at_mut(i * k);
            let row_j = &upper[j * k..j * k + j];
            let row_i = &mut lower[..k];
            row_i[j] = (row_i[j] - dot(&row_i[..j], row_j)) / d;
        }
    }
    for i in 0..k {
        let row = &a[i * k..i * k + k];
        b[i] = (b[i] - dot(&row[..i], &b[..i])) / row[i];
    }
    for i in (0..k).rev() {
        let mut s = b[i];
        for p in i + 1..k {
            s -= a[p * k + i] * b[p];
        }
        b[i] = s / a[i * k + i];
    }
    true
}

/// Solves `(JᵀJ + μD) δ = −g` restricted to the `free` coordinates into `delta[..free.len()]`.
#[allow(clippy::too_many_arguments)]
fn solve_free(
    normal: &[f64],
    gradient: &[f64],
    diagonal: &[f64],
    damping: f64,
    free: &[usize],
    n: usize,
    factor: &mut [f64],
    delta: &mut [f64],
) -> bool {
    let k = free.len();
    for (a, &i) in free.iter().enumerate() {
        for (b, &j) in free.iter().enumerate() {
            factor[a * k + b] = normal[i * n + j];
        }
        factor[a * k + a] += damping * diagonal[i];
        delta[a] = -gradient[i];
    }
    cholesky_solve(&mut factor[..k * k], &mut delta[..k], k)
}

/// Minimises `½‖r(x)‖²` on the box from `x` (projected onto the box first); the solution is
/// written back into `x`. `lower`/`upper` have length `n` with `lower ≤ upper` (checked by
/// callers: this function assumes it).
pub fn solve<P: LeastSquares + ?Sized>(
    problem: &mut P,
    x: &mut [f64],
    lower: &[f64],
    upper: &[f64],
    options: &LmOptions,
    workspace: &mut Workspace,
) -> Summary {
    let n = problem.parameter_count();
    let m = problem.residual_count();
    workspace.resize(m, n);
    // Copy the Tikhonov reference: `problem` is borrowed mutably by every evaluation.
    let weight = match problem.regularization() {
        Some((w, reference)) if w > 0.0 => {
            workspace.reference.clear();
            workspace.reference.extend_from_slice(reference);
            w
        }
        _ => 0.0,
    };
    let Workspace {
        residual,
        jacobian,
        trial_residual,
        trial_jacobian,
        normal,
        gradient,
        diagonal,
        factor,
        free,
        delta,
        trial,
        reference,
    } = workspace;
    let regularization = (weight > 0.0).then_some((weight, reference.as_slice()));

    project(x, lower, upper);
    problem.evaluate(x, residual, Some(jacobian));
    let mut evaluations = 1;
    let mut cost = half_squared_norm(residual) + regularization_cost(regularization, x);
    let initial_cost = cost;
    normal_equations(jacobian, residual, m, n, normal, gradient);
    add_regularization(regularization, x, n, normal, gradient);
    update_diagonal(diagonal, normal, n);
    let mut damping = options.initial_damping;
    let mut growth = 2.0;
    let mut iterations = 0;
    let mut status = Status::MaxIterations;

    while iterations < options.max_iterations {
        let projected = projected_gradient_norm(x, gradient, lower, upper);
        if projected <= options.gradient_tolerance {
            status = Status::Converged(ConvergenceReason::Gradient);
            break;
        }
        if !cost.is_finite() {
            status = Status::Stalled;
            break;
        }
        iterations += 1;

        // ε-active set: coordinates at a bound that the gradient pushes outward stay put.
        let epsilon = ACTIVE_EPSILON.min(projected);
        epsilon_free(x, gradient, lower, upper, epsilon, n, free);
        // Solve on the free set; then pin free coordinates that sit on a bound and whose
        // step points outward (coupling can push them out even when their own gradient
        // points in) and re-solve, so that the projection does not spoil the step.
        let mut solved = false;
        let mut pinned_any = false;
        loop {
            let k = free.len();
            if !solve_free(normal, gradient, diagonal, damping, free, n, factor, delta) {
                break;
            }
            solved = true;
            let before = free.len();
            let mut a = 0;
            let mut kept = 0;
            while a < k {
                let i = free[a];
                let outward =
                    (x[i] <= lower[i] && delta[a] < 0.0) || (x[i] >= upper[i] && delta[a] > 0.0);
                if !outward {
                    free[kept] = i;
                    delta[kept] = delta[a];
                    kept += 1;
                }
                a += 1;
            }
            free.truncate(kept);
            if kept == before {
                break;
            }
            pinned_any = true;
            if kept == 0 {
                break;
            }
        }
        if pinned_any && free.is_empty() {
            // Every free coordinate was pinned: fall back to the plain ε-active step.
            epsilon_free(x, gradient, lower, upper, epsilon, n, free);
            solved = solve_free(normal, gradient, diagonal, damping, free, n, factor, delta);
        }
        if !solved {
            if raise_damping(&mut damping, &mut growth, options.max_damping) {
                status = Status::Stalled;
                break;
            }
            continue;
        }
        trial.copy_from_slice(x);
        for (a, &i) in free.iter().enumerate() {
            trial[i] = (x[i] + delta[a]).max(lower[i]).min(upper[i]);
        }
        // Predicted reduction of the linear model for the projected step s = trial − x:
        // F − ½‖r + J s‖² = −(gᵀs + ½ sᵀ JᵀJ s).
        let mut linear = 0.0;
        let mut quadratic = 0.0;
        let mut step_norm_squared = 0.0;
        for &i in free.iter() {
            let s_i = trial[i] - x[i];
            linear += gradient[i] * s_i;
            step_norm_squared += s_i * s_i;
            for &j in free.iter() {
                quadratic += s_i * normal[i * n + j] * (trial[j] - x[j]);
            }
        }
        let predicted = -(linear + 0.5 * quadratic);
        if predicted.is_finite()
            && predicted >= 0.0
            && predicted <= options.cost_tolerance * cost
            && damping < 1.0
        {
            // Even the model's best (nearly Gauss–Newton) step cannot lower the cost by more
            // than the tolerance: numerically converged (evaluating it would only measure
            // rounding noise).
            status = Status::Converged(ConvergenceReason::CostChange);
            break;
        }
        let x_norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        let step_norm = step_norm_squared.sqrt();
        if predicted <= 0.0 || !predicted.is_finite() {
            if step_norm <= options.step_tolerance * (x_norm + options.step_tolerance) {
                // The model cannot improve any more: numerically at the optimum.
                status = Status::Converged(ConvergenceReason::Step);
                break;
            }
            if raise_damping(&mut damping, &mut growth, options.max_damping) {
                status = Status::Stalled;
                break;
            }
            continue;
        }
        problem.evaluate(trial, trial_residual, Some(trial_jacobian));
        evaluations += 1;
        let trial_cost =
            half_squared_norm(trial_residual) + regularization_cost(regularization, trial);
        // ½(‖r‖² − ‖r′‖²) = ½ Σ (r − r′)(r + r′): exact differences keep the ratio test
        // meaningful when the reduction is far below the cost's rounding error.
        let actual: f64 = 0.5
            * residual
                .iter()
                .zip(trial_residual.iter())
                .map(|(a, b)| (a - b) * (a + b))
                .sum::<f64>();
        let actual = actual
            + regularization.map_or(0.0, |(w, reference)| {
                // ½w Σ ((x − x₀)² − (x′ − x₀)²) = ½w Σ (x − x′)(x + x′ − 2x₀)
                0.5 * w
                    * x.iter()
                        .zip(trial.iter())
                        .zip(reference)
                        .map(|((a, b), c)| (a - b) * (a + b - 2.0 * c))
                        .sum::<f64>()
            });
        let ratio = actual / predicted;
        if trial_cost.is_finite() && ratio > ACCEPT_RATIO {
            x.copy_from_slice(trial);
            std::mem::swap(residual, trial_residual);
            std::mem::swap(jacobian, trial_jacobian);
            let previous_cost = cost;
            cost = trial_cost;
            normal_equations(jacobian, residual, m, n, normal, gradient);
            add_regularization(regularization, x, n, normal, gradient);
            update_diagonal(diagonal, normal, n);
            let t = 2.0 * ratio - 1.0;
            damping *= (1.0 - t * t * t).max(1.0 / 3.0);
            growth = 2.0;
            if step_norm <= options.step_tolerance * (x_norm + options.step_tolerance) {
                status = Status::Converged(ConvergenceReason::Step);
                break;
            }
            if actual <= options.cost_tolerance * previous_cost {
                status = Status::Converged(ConvergenceReason::CostChange);
                break;
            }
        } else if raise_damping(&mut damping, &mut growth, options.max_damping) {
            status = Status::Stalled;
            break;
        }
    }
    Summary {
        status,
        iterations,
        evaluations,
        initial_cost,
        cost,
        projected_gradient: projected_gradient_norm(x, gradient, lower, upper),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `solve` with the default options and a fresh workspace.
    fn solve_default<P: LeastSquares>(
        problem: &mut P,
        x: &mut [f64],
        lower: &[f64],
        upper: &[f64],
    ) -> Summary {
        solve(
            problem,
            x,
            lower,
            upper,
            &LmOptions::default(),
            &mut Workspace::default(),
        )
    }

    /// Rosenbrock as least squares: r = [10 (x1 − x0²), 1 − x0].
    struct Rosenbrock;

    impl LeastSquares for Rosenbrock {
        fn parameter_count(&self) -> usize {
            2
        }
        fn residual_count(&self) -> usize {
            2
        }
        fn evaluate(&mut self, x: &[f64], residual: &mut [f64], jacobian: Option<&mut [f64]>) {
            residual[0] = 10.0 * (x[1] - x[0] * x[0]);
            residual[1] = 1.0 - x[0];
            if let Some(j) = jacobian {
                j[0] = -20.0 * x[0];
                j[1] = -1.0;
                j[2] = 10.0;
                j[3] = 0.0;
            }
        }
    }

    #[test]
    fn unbounded_rosenbrock_reaches_the_minimum() {
        let mut x = [-1.2, 1.0];
        let inf = f64::INFINITY;
        let summary = solve_default(&mut Rosenbrock, &mut x, &[-inf, -inf], &[inf, inf]);
        assert!(summary.status.is_converged(), "{summary:?}");
        assert!(
            (x[0] - 1.0).abs() < 1e-8 && (x[1] - 1.0).abs() < 1e-8,
            "{x:?}"
        );
        assert!(summary.cost < 1e-20);
    }

    #[test]
    fn bounded_rosenbrock_stops_on_the_bound_with_kkt() {
        // With x0 ≤ 0.5 the minimiser is x0 = 0.5, x1 = 0.25 (r0 = 0 there, r1 pulls x0 up).
        let mut x = [-1.2, 1.0];
        let inf = f64::INFINITY;
        let lower = [-inf, -inf];
        let upper = [0.5, inf];
        let summary = solve_default(&mut Rosenbrock, &mut x, &lower, &upper);
        assert!(summary.status.is_converged(), "{summary:?}");
        assert!(
            (x[0] - 0.5).abs() < 1e-12 && (x[1] - 0.25).abs() < 1e-8,
            "{x:?}"
        );
        assert!(summary.projected_gradient <= 1e-9, "{summary:?} {x:?}");
    }

    /// A linear problem with a box: the solution is the clipped unconstrained one when the
    /// normal matrix is diagonal.
    struct Diagonal;

    impl LeastSquares for Diagonal {
        fn parameter_count(&self) -> usize {
            3
        }
        fn residual_count(&self) -> usize {
            3
        }
        fn evaluate(&mut self, x: &[f64], residual: &mut [f64], jacobian: Option<&mut [f64]>) {
            let target = [2.0, -3.0, 0.1];
            for i in 0..3 {
                residual[i] = (i as f64 + 1.0) * (x[i] - target[i]);
            }
            if let Some(j) = jacobian {
                j.fill(0.0);
                for i in 0..3 {
                    j[i * 3 + i] = i as f64 + 1.0;
                }
            }
        }
    }

    #[test]
    fn linear_box_problem_matches_clipping() {
        let mut x = [0.0, 0.0, 0.0];
        let summary = solve_default(&mut Diagonal, &mut x, &[-1.0, -1.0, -1.0], &[1.0, 1.0, 1.0]);
        assert!(summary.status.is_converged(), "{summary:?}");
        assert_eq!(x[0], 1.0, "{summary:?} {x:?}");
        assert_eq!(x[1], -1.0);
        // Stopped by the relative cost test: the constant part (8.5) hides the last 1e-19.
        assert!((x[2] - 0.1).abs() < 1e-9, "{summary:?} {x:?}");
    }

    /// Rosenbrock plus a Tikhonov term, either analytic or as explicit rows.
    struct Regularized {
        explicit: bool,
        reference: [f64; 2],
    }

    impl LeastSquares for Regularized {
        fn parameter_count(&self) -> usize {
            2
        }
        fn residual_count(&self) -> usize {
            if self.explicit {
                4
            } else {
                2
            }
        }
        fn evaluate(&mut self, x: &[f64], residual: &mut [f64], jacobian: Option<&mut [f64]>) {
            let m = self.residual_count();
            residual[0] = 10.0 * (x[1] - x[0] * x[0]);
            residual[1] = 1.0 - x[0];
            if self.explicit {
                residual[2] = 0.5 * (x[0] - self.reference[0]);
                residual[3] = 0.5 * (x[1] - self.reference[1]);
            }
            if let Some(j) = jacobian {
                j.fill(0.0);
                j[0] = -20.0 * x[0];
                j[1] = -1.0;
                j[m] = 10.0;
                if self.explicit {
                    j[2] = 0.5;
                    j[m + 3] = 0.5;
                }
            }
        }
        fn regularization(&self) -> Option<(f64, &[f64])> {
            if self.explicit {
                None
            } else {
                Some((0.25, &self.reference))
            }
        }
    }

    #[test]
    fn analytic_regularization_equals_explicit_rows() {
        let inf = f64::INFINITY;
        let (lower, upper) = ([-inf, -inf], [0.8, inf]);
        let mut results = Vec::new();
        for explicit in [false, true] {
            let mut problem = Regularized {
                explicit,
                reference: [-0.5, 0.3],
            };
            let mut x = [-1.2, 1.0];
            let summary = solve_default(&mut problem, &mut x, &lower, &upper);
            assert!(summary.status.is_converged(), "{summary:?}");
            results.push((x, summary.cost, summary.initial_cost));
        }
        assert!(
            (results[0].0[0] - results[1].0[0]).abs() < 1e-8,
            "{results:?}"
        );
        assert!(
            (results[0].0[1] - results[1].0[1]).abs() < 1e-8,
            "{results:?}"
        );
        assert!(
            (results[0].1 - results[1].1).abs() < 1e-12 * results[1].1,
            "{results:?}"
        );
        assert!(
            (results[0].2 - results[1].2).abs() < 1e-12 * results[1].2,
            "{results:?}"
        );
    }

    #[test]
    fn iteration_cap_is_reported() {
        let mut x = [-1.2, 1.0];
        let inf = f64::INFINITY;
        let options = LmOptions {
            max_iterations: 2,
            ..LmOptions::default()
        };
        let summary = solve(
            &mut Rosenbrock,
            &mut x,
            &[-inf, -inf],
            &[inf, inf],
            &options,
            &mut Workspace::default(),
        );
        assert_eq!(summary.status, Status::MaxIterations);
        assert_eq!(summary.iterations, 2);
    }
}
