//! Shared fixtures of the unit tests: the vendored G1 and a seeded generator.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use crate::kinematics::Frame;
use crate::{Humanoid, Kinematics, ReducedState};

pub const G1_URDF: &str = include_str!("../../../python/genhoi/assets/unitree_g1/g1_29dof.urdf");

/// The 29 G1 joint names in qpos order.
pub fn g1_joint_names() -> Vec<String> {
    [
        "left_hip_pitch",
        "left_hip_roll",
        "left_hip_yaw",
        "left_knee",
        "left_ankle_pitch",
        "left_ankle_roll",
        "right_hip_pitch",
        "right_hip_roll",
        "right_hip_yaw",
        "right_knee",
        "right_ankle_pitch",
        "right_ankle_roll",
        "waist_yaw",
        "waist_roll",
        "waist_pitch",
        "left_shoulder_pitch",
        "left_shoulder_roll",
        "left_shoulder_yaw",
        "left_elbow",
        "left_wrist_roll",
        "left_wrist_pitch",
        "left_wrist_yaw",
        "right_shoulder_pitch",
        "right_shoulder_roll",
        "right_shoulder_yaw",
        "right_elbow",
        "right_wrist_roll",
        "right_wrist_pitch",
        "right_wrist_yaw",
    ]
    .iter()
    .map(|n| format!("{n}_joint"))
    .collect()
}

/// The G1 with palm contact frames (wrist_yaw_link + 0.08 m x) and the paper's reduced state.
pub fn g1() -> Humanoid {
    let kinematics =
        Kinematics::from_urdf_str(G1_URDF, &g1_joint_names()).expect("vendored URDF parses");
    let offset = Isometry3::from_parts(
        Translation3::new(0.08, 0.0, 0.0),
        UnitQuaternion::identity(),
    );
    let hands = [
        Frame {
            link: kinematics.link_index("left_wrist_yaw_link").expect("link"),
            link_from_frame: offset,
        },
        Frame {
            link: kinematics.link_index("right_wrist_yaw_link").expect("link"),
            link_from_frame: offset,
        },
    ];
    let reduced = ReducedState {
        waist_pitch: 14,
        left_arm: (15..22).collect(),
        right_arm: (22..29).collect(),
    };
    Humanoid::new(kinematics, hands, reduced).expect("G1 humanoid")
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
