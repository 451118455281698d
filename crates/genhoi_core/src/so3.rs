//! The SO(3) logarithm and the inverse of its right Jacobian: what the pose error of the
//! terminal problem (paper eq. 4, `Log(R*ᵀ R)`) and its derivative need.
//!
//! Conventions: rotation vectors `φ = θ a` (unit axis `a`, angle `θ ∈ [0, π]`, radians);
//! `Exp(φ)` is the rotation by `θ` about `a`. The right Jacobian `J_r(φ)` is defined by
//! `Exp(φ + δ) ≈ Exp(φ) Exp(J_r(φ) δ)`, so `Log(Exp(φ) Exp(ε)) ≈ φ + J_r⁻¹(φ) ε`.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::error::{check_finite, Error, Result};

/// Below this `‖v‖` (half-angle sine) the logarithm uses its Taylor expansion.
const SMALL_SINE: f64 = 1e-8;
/// Below this angle (rad) `J_r⁻¹` uses its Taylor expansion.
const SMALL_ANGLE: f64 = 1e-5;

/// The skew-symmetric matrix `[φ]×` with `[φ]× v = φ × v`.
pub fn hat(phi: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -phi.z, phi.y, phi.z, 0.0, -phi.x, -phi.y, phi.x, 0.0)
}

/// `Log`: the rotation vector (rad) of a unit quaternion, with angle in `[0, π]`. Uses
/// `2 atan2(‖v‖, |w|)`, accurate at every angle (no `acos`); at exactly π the axis sign is
/// the one of the quaternion's vector part.
pub fn log(rotation: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = rotation.quaternion();
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let sine = v.norm();
    if sine < SMALL_SINE {
        // atan2(s, w) / s = (1/w)(1 − s²/(3w²) + …); w ≈ 1 here.
        return v * (2.0 / w * (1.0 - sine * sine / (3.0 * w * w)));
    }
    v * (2.0 * sine.atan2(w) / sine)
}

/// `Log(target · currentᵀ)` (rad): the world-frame rotation vector that turns `current` into
/// `target` (both rotation matrices; the product is converted through a unit quaternion).
pub fn rotation_error(target: &Matrix3<f64>, current: &Matrix3<f64>) -> Vector3<f64> {
    let delta = Rotation3::from_matrix_unchecked(target * current.transpose());
    log(&UnitQuaternion::from_rotation_matrix(&delta))
}

/// [`rotation_error`] of `k` pairs of row-major 3×3 matrices (`targets`, `currents`: `9 k`
/// values each) into `out` (`3 k`). A length mismatch or a non-finite entry is an error naming
/// the input.
pub fn rotation_errors_into(targets: &[f64], currents: &[f64], out: &mut [f64]) -> Result<()> {
    let k = out.len() / 3;
    for (name, values) in [("targets", targets), ("currents", currents)] {
        if values.len() != 9 * k || out.len() != 3 * k {
            return Err(Error::shape(
                name,
                format!("{} values ({k} 3×3 matrices)", 9 * k),
                values.len().to_string(),
            ));
        }
        check_finite(name, values)?;
    }
    for (i, error) in out.chunks_exact_mut(3).enumerate() {
        let target = Matrix3::from_row_slice(&targets[9 * i..9 * i + 9]);
        let current = Matrix3::from_row_slice(&currents[9 * i..9 * i + 9]);
        error.copy_from_slice(rotation_error(&target, &current).as_slice());
    }
    Ok(())
}

/// `Exp`: the unit quaternion of a rotation vector (rad).
pub fn exp(phi: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*phi)
}

/// `J_r⁻¹(φ) = I + ½[φ]× + (1/θ² − cot(θ/2)/(2θ)) [φ]×²`, stable for `θ ∈ [0, π]`
/// (the cotangent form has no `sin θ` in a denominator, so it is finite at π).
pub fn right_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta_squared = phi.norm_squared();
    let theta = theta_squared.sqrt();
    let coefficient = if theta < SMALL_ANGLE {
        1.0 / 12.0 + theta_squared / 720.0
    } else {
        let half = 0.5 * theta;
        1.0 / theta_squared - half.cos() / (half.sin() * 2.0 * theta)
    };
    let skew = hat(phi);
    Matrix3::identity() + 0.5 * skew + coefficient * skew * skew
}

/// `J_r(φ) = I − (1 − cos θ)/θ² [φ]× + (θ − sin θ)/θ³ [φ]×²` (for tests and callers that need it).
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta_squared = phi.norm_squared();
    let theta = theta_squared.sqrt();
    let (a, b) = if theta < SMALL_ANGLE {
        (
            0.5 - theta_squared / 24.0,
            1.0 / 6.0 - theta_squared / 120.0,
        )
    } else {
        (
            (1.0 - theta.cos()) / theta_squared,
            (theta - theta.sin()) / (theta_squared * theta),
        )
    };
    let skew = hat(phi);
    Matrix3::identity() - a * skew + b * skew * skew
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pseudo_random(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
    }

    #[test]
    fn exp_and_log_match_known_rotations() {
        use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, PI};
        // Exp(π/2 · z) = (w, x, y, z) = (cos π/4, 0, 0, sin π/4): maps x to y.
        let quarter = exp(&Vector3::new(0.0, 0.0, FRAC_PI_2));
        let q = quarter.quaternion();
        assert!((q.w - FRAC_1_SQRT_2).abs() < 1e-15 && (q.k - FRAC_1_SQRT_2).abs() < 1e-15);
        assert!(q.i.abs() < 1e-15 && q.j.abs() < 1e-15);
        assert!((quarter * Vector3::x() - Vector3::y()).norm() < 1e-15);
        // Exp(π · x) = (0, 1, 0, 0): y → −y, z → −z.
        let half = exp(&Vector3::new(PI, 0.0, 0.0));
        assert!((half * Vector3::y() + Vector3::y()).norm() < 1e-15);
        assert!((half.quaternion().i.abs() - 1.0).abs() < 1e-15);
        // Log of the quaternions written out by hand (not produced by exp).
        let cases = [
            (
                (FRAC_1_SQRT_2, 0.0, 0.0, FRAC_1_SQRT_2),
                Vector3::new(0.0, 0.0, FRAC_PI_2),
            ),
            (
                (0.5, 0.5, 0.5, 0.5),
                Vector3::new(1.0, 1.0, 1.0) * (2.0 * PI / 3.0) / 3f64.sqrt(),
            ),
            (
                (-FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.0, 0.0),
                Vector3::new(-FRAC_PI_2, 0.0, 0.0),
            ),
            ((0.0, 0.0, 1.0, 0.0), Vector3::new(0.0, PI, 0.0)),
            ((1.0, 0.0, 0.0, 0.0), Vector3::zeros()),
        ];
        for ((w, x, y, z), expected) in cases {
            let rotation = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(w, x, y, z));
            let phi = log(&rotation);
            assert!((phi - expected).norm() < 1e-14, "{phi} vs {expected}");
        }
    }

    #[test]
    fn log_inverts_exp_at_all_angles() {
        let mut seed = 7;
        for k in 0..500 {
            let axis = Vector3::new(
                pseudo_random(&mut seed),
                pseudo_random(&mut seed),
                pseudo_random(&mut seed),
            )
            .normalize();
            let angle = match k {
                0 => 0.0,
                1 => 1e-12,
                2 => std::f64::consts::PI - 1e-9,
                _ => (pseudo_random(&mut seed) * 0.5 + 0.5) * std::f64::consts::PI,
            };
            let phi = axis * angle;
            let back = log(&exp(&phi));
            assert!(
                (back - phi).norm() < 1e-9 * (1.0 + angle),
                "angle {angle}: {back} vs {phi}"
            );
        }
    }

    #[test]
    fn right_jacobian_inverse_matches_finite_differences() {
        let mut seed = 11;
        for k in 0..200 {
            let scale = if k < 5 { 1e-7 } else { 3.0 };
            let phi = Vector3::new(
                pseudo_random(&mut seed),
                pseudo_random(&mut seed),
                pseudo_random(&mut seed),
            ) * scale
                / 3f64.sqrt();
            let analytic = right_jacobian_inverse(&phi);
            let base = exp(&phi);
            let step = 1e-6;
            let mut numeric = Matrix3::zeros();
            for c in 0..3 {
                let mut e = Vector3::zeros();
                e[c] = step;
                let plus = log(&(base * exp(&e)));
                let minus = log(&(base * exp(&-e)));
                numeric.set_column(c, &((plus - minus) / (2.0 * step)));
            }
            assert!(
                (analytic - numeric).amax() < 1e-7,
                "phi {phi}: {analytic} vs {numeric}"
            );
            assert!((analytic * right_jacobian(&phi) - Matrix3::identity()).amax() < 1e-10);
        }
    }

    #[test]
    fn right_jacobian_inverse_is_finite_at_pi() {
        let phi = Vector3::new(0.0, 0.0, std::f64::consts::PI);
        let inverse = right_jacobian_inverse(&phi);
        assert!(inverse.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn rotation_error_turns_current_into_target() {
        let current = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.9);
        for phi in [
            Vector3::new(0.2, -0.1, 0.4),
            Vector3::new(1e-9, 0.0, -2e-9),
            Vector3::new(0.0, 3.0, 0.1),
        ] {
            let target = exp(&phi) * current; // world-frame: target = Exp(φ) · current
            let error = rotation_error(
                target.to_rotation_matrix().matrix(),
                current.to_rotation_matrix().matrix(),
            );
            assert!((error - phi).norm() < 1e-12, "{error} vs {phi}");
        }
        let mut out = [0.0; 3];
        let bad = [f64::NAN; 9];
        let good: Vec<f64> = Matrix3::<f64>::identity().iter().copied().collect();
        match rotation_errors_into(&good, &bad, &mut out) {
            Err(Error::NonFinite { input, index }) => {
                assert_eq!((input.as_str(), index), ("currents", 0))
            }
            other => panic!("expected a non-finite error, got {other:?}"),
        }
        assert!(matches!(
            rotation_errors_into(&good[..8], &good, &mut out),
            Err(Error::Shape { .. })
        ));
    }
}
