//! Criterion bench: FK + both hand poses + hand Jacobians of the vendored G1.
use criterion::{criterion_group, criterion_main, Criterion};
use genhoi_core::kinematics::Frame;
use genhoi_core::{Humanoid, Kinematics, ReducedState};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use std::hint::black_box;

const URDF: &str = include_str!("../python/genhoi/assets/unitree_g1/g1_29dof.urdf");

fn g1() -> Humanoid {
    let names: Vec<String> = [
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
    .collect();
    let kinematics = Kinematics::from_urdf_str(URDF, &names).expect("vendored URDF parses");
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

fn bench(c: &mut Criterion) {
    let robot = g1();
    let mut qpos = vec![0.0; 36];
    qpos[2] = 0.79;
    qpos[3] = 1.0;
    for (i, q) in qpos[7..].iter_mut().enumerate() {
        *q = 0.1 * ((i as f64) * 0.7).sin();
    }
    let mut all = vec![Isometry3::identity(); robot.kinematics.link_count()];
    c.bench_function("fk_all_links", |b| {
        b.iter(|| {
            robot
                .kinematics
                .forward_kinematics_into(black_box(&qpos), &mut all)
        })
    });
    c.bench_function("hand_poses", |b| {
        b.iter(|| robot.hand_poses_unchecked(black_box(&qpos)))
    });
    let mut scratch = vec![Isometry3::identity(); robot.scratch_len()];
    let mut left = vec![0.0; 6 * robot.state_len()];
    let mut right = vec![0.0; 6 * robot.state_len()];
    c.bench_function("hand_poses_and_jacobians", |b| {
        b.iter(|| {
            robot.hand_jacobians_into(black_box(&qpos), &mut scratch, [&mut left, &mut right])
        })
    });
    let batch: Vec<f64> = (0..150).flat_map(|_| qpos.clone()).collect();
    c.bench_function("fk_batch_150_frames", |b| {
        b.iter(|| robot.kinematics.forward_kinematics_batch(black_box(&batch)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
