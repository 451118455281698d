//! Shared fixtures of the unit tests: the vendored G1 and a seeded generator.

use crate::kinematics::Dof;
use crate::Humanoid;

/// Every degree of freedom: the six root coordinates, then joints `0..joint_count`.
pub fn all_dofs(joint_count: usize) -> Vec<Dof> {
    [
        Dof::RootX,
        Dof::RootY,
        Dof::RootZ,
        Dof::RootRoll,
        Dof::RootPitch,
        Dof::RootYaw,
    ]
    .into_iter()
    .chain((0..joint_count).map(Dof::Joint))
    .collect()
}

/// Asserts that every position error (m) and every rotation error (rad) is below `tolerance`.
#[track_caller]
pub fn assert_errors_below(position_errors: &[f64], rotation_errors: &[f64], tolerance: f64) {
    assert!(
        position_errors.iter().all(|e| *e < tolerance),
        "{position_errors:?}"
    );
    assert!(
        rotation_errors.iter().all(|e| *e < tolerance),
        "{rotation_errors:?}"
    );
}

/// A random root rotation from ZYX Euler angles: roll and pitch uniform in `±tilt`, yaw in ±3 rad
/// (drawn in that order).
pub fn random_root_rotation(rng: &mut Lcg, tilt: f64) -> nalgebra::UnitQuaternion<f64> {
    nalgebra::UnitQuaternion::from_euler_angles(
        rng.range(-tilt, tilt),
        rng.range(-tilt, tilt),
        rng.range(-3.0, 3.0),
    )
}

/// A flat `frames × qpos_len` trajectory whose frame `t` is `frame(t)`.
pub fn trajectory(frames: usize, frame: impl FnMut(usize) -> Vec<f64>) -> Vec<f64> {
    (0..frames).flat_map(frame).collect()
}

/// Puts the G1's waist pitch and both arms forward (shoulder pitch, elbow) and apart (shoulder
/// roll ±0.3 rad), rad.
pub fn arms_forward(qpos: &mut [f64], waist_pitch: f64, shoulder_pitch: f64, elbow: f64) {
    qpos[7 + 14] = waist_pitch;
    for (shoulder_joint, elbow_joint) in [(15, 18), (22, 25)] {
        qpos[7 + shoulder_joint] = shoulder_pitch;
        qpos[7 + elbow_joint] = elbow;
    }
    qpos[7 + 16] = 0.3;
    qpos[7 + 23] = -0.3;
}

/// The G1 of [`crate::g1::humanoid`].
pub fn g1() -> Humanoid {
    crate::g1::humanoid().expect("vendored G1")
}

/// The vendored G1 and a standing configuration ([`random_qpos`] with scale 0) drawn from
/// `Lcg(seed)`: the opening of the trajectory tests.
pub fn standing_g1(seed: u64) -> (Humanoid, Vec<f64>) {
    let robot = g1();
    let base = random_qpos(&robot, &mut Lcg(seed), 0.0);
    (robot, base)
}

/// A small deterministic generator (LCG) for seeded tests.
pub struct Lcg(pub u64);

impl Lcg {
    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64) / ((1u64 << 53) as f64)
    }

    /// Uniform in `[lower, upper)`.
    pub fn range(&mut self, lower: f64, upper: f64) -> f64 {
        lower + (upper - lower) * self.uniform()
    }
}

/// Standing G1 with random (within `scale` of the range around the middle) upper-body joints.
pub fn random_qpos(robot: &Humanoid, rng: &mut Lcg, scale: f64) -> Vec<f64> {
    let mut qpos = vec![0.0; robot.kinematics.qpos_len()];
    qpos[2] = 0.793;
    qpos[3] = 1.0;
    for (j, (lower, upper)) in robot.kinematics.joint_limits().iter().enumerate() {
        if j >= 12 {
            let middle = 0.5 * (lower + upper);
            let half = 0.5 * (upper - lower);
            qpos[7 + j] = middle + scale * half * rng.range(-1.0, 1.0);
        }
    }
    qpos
}
