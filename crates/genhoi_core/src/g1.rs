//! The vendored Unitree G1 (29 DoF) as the core sees it: the layout that
//! `genhoi.robot.g1_spec()` passes through the binding, for Rust tests and benches.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use crate::error::Result;
use crate::kinematics::Frame;
use crate::{Humanoid, Kinematics, ReducedState};

/// The vendored URDF (holosoma 0.0.3; see the asset folder's README).
pub const URDF: &str = include_str!("../../../python/genhoi/assets/unitree_g1/g1_29dof.urdf");

/// Joint names in `qpos` order, without the `_joint` suffix.
const JOINTS: [&str; 29] = [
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
];

/// Distance from the palm site (hand capsule axis) to the palm surface (m).
pub const PALM_HALF_THICKNESS: f64 = 0.05;

/// The sole of each G1 foot in its ankle-roll link frame (m), half of it (y ≤ 0; mirrored in y for
/// the other half): the hull of the MJCF's seven foot collision capsules' axis end points, at the
/// capsules' bottom (z = −0.035).
pub const SOLE: [(f64, f64); 8] = [
    (-0.054, 0.0),
    (-0.052, -0.01),
    (-0.044, -0.018),
    (0.05, -0.026),
    (0.1, -0.026),
    (0.123, -0.018),
    (0.13, -0.01),
    (0.132, 0.0),
];

/// Height of the sole points in the ankle-roll link frame (m).
pub const SOLE_HEIGHT: f64 = -0.035;

/// The 29 joint names in `qpos` order.
pub fn joint_names() -> Vec<String> {
    JOINTS.iter().map(|n| format!("{n}_joint")).collect()
}

/// The G1 with its palm-surface contact frames (wrist yaw link + (0.08, ∓0.05, 0) m, the MJCF
/// `*_palm_contact` sites) and the paper's reduced state.
pub fn humanoid() -> Result<Humanoid> {
    let kinematics = Kinematics::from_urdf_str(URDF, &joint_names())?;
    let palm =
        |y: f64| Isometry3::from_parts(Translation3::new(0.08, y, 0.0), UnitQuaternion::identity());
    let hands = [
        Frame {
            link: kinematics.link_index("left_wrist_yaw_link")?,
            link_from_frame: palm(-PALM_HALF_THICKNESS),
        },
        Frame {
            link: kinematics.link_index("right_wrist_yaw_link")?,
            link_from_frame: palm(PALM_HALF_THICKNESS),
        },
    ];
    let reduced = ReducedState {
        waist_pitch: 14,
        left_arm: (15..22).collect(),
        right_arm: (22..29).collect(),
    };
    let mut support = Vec::new();
    for foot in ["left_ankle_roll_link", "right_ankle_roll_link"] {
        let link = kinematics.link_index(foot)?;
        for &(x, y) in &SOLE {
            for side in [1.0, -1.0] {
                support.push(Frame {
                    link,
                    link_from_frame: Isometry3::translation(x, side * y, SOLE_HEIGHT),
                });
            }
        }
    }
    Humanoid::new(kinematics, hands, reduced)?.with_support(support)
}
