//! Criterion bench — the "solver latency" bench: the paper's terminal problem on the G1
//! (bounded LM, paper defaults), tail smoothing and retargeting of a 150-frame trajectory,
//! and a 4-target whole-body IK.
use criterion::{criterion_group, criterion_main, Criterion};
use genhoi_core::ik::{self, IkSettings, IkTarget};
use genhoi_core::kinematics::{Dof, Frame};
use genhoi_core::lm::{LeastSquares, Workspace};
use genhoi_core::retarget::{retarget, retarget_batch, RetargetRequest, TerminalConstraints};
use genhoi_core::smoothing::{smooth_tail, RootPath};
use genhoi_core::terminal::{
    biased_targets, solve_terminal, solve_terminal_unchecked, terminal_bounds, TerminalParams,
};
use genhoi_core::Humanoid;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::hint::black_box;

fn g1() -> Humanoid {
    genhoi_core::g1::humanoid().expect("vendored G1")
}

/// The reference terminal frame: standing, waist pitched, arms forward and bent.
fn reference() -> Vec<f64> {
    let mut qpos = vec![0.0; 36];
    qpos[2] = 0.75;
    qpos[3] = 1.0;
    qpos[7 + 14] = 0.2;
    for (shoulder, elbow) in [(15, 18), (22, 25)] {
        qpos[7 + shoulder] = -0.5;
        qpos[7 + elbow] = 0.6;
    }
    // Shoulders rolled out: palms about 0.32 m apart.
    qpos[7 + 16] = 0.3;
    qpos[7 + 23] = -0.3;
    qpos
}

/// Targets: the reference hands moved 6 cm forward, 3 cm down and turned by 0.1 rad.
fn targets(robot: &Humanoid, qpos: &[f64]) -> [Isometry3<f64>; 2] {
    robot.hand_poses_unchecked(qpos).map(|pose| {
        Isometry3::from_parts(
            Translation3::from(pose.translation.vector + Vector3::new(0.06, 0.0, -0.03)),
            UnitQuaternion::from_euler_angles(0.0, 0.1, 0.0) * pose.rotation,
        )
    })
}

fn bench(c: &mut Criterion) {
    let robot = g1();
    let params = TerminalParams::default();
    let qpos_ref = reference();
    let goal = targets(&robot, &qpos_ref);
    c.bench_function("solve_terminal", |b| {
        b.iter(|| {
            solve_terminal(&robot, black_box(&qpos_ref), black_box(&goal), &params).expect("solves")
        })
    });
    let bounds = terminal_bounds(&robot, &params).expect("bounds");
    let biased = biased_targets(&goal, params.inward_bias).expect("targets");
    // One residual + Jacobian evaluation of the terminal problem (31 × 19).
    let dofs_reduced = robot.reduced.dofs();
    let hand_targets: Vec<IkTarget> = (0..2)
        .map(|hand| IkTarget {
            frame: robot.hands[hand],
            position: Some(biased[hand].translation.vector),
            rotation: Some(biased[hand].rotation),
            position_weight: 20.0,
            rotation_weight: 5.0,
        })
        .collect();
    let mut state = vec![0.0; dofs_reduced.len()];
    ik::state_from_qpos(&qpos_ref, &dofs_reduced, &mut state);
    let mut problem = ik::IkProblem::new(
        &robot.kinematics,
        &qpos_ref,
        &hand_targets,
        &dofs_reduced,
        0.25,
        state.clone(),
    );
    let mut residual = vec![0.0; problem.residual_count()];
    let mut jacobian = vec![0.0; problem.residual_count() * dofs_reduced.len()];
    c.bench_function("terminal_residual_and_jacobian", |b| {
        b.iter(|| problem.evaluate(black_box(&state), &mut residual, Some(&mut jacobian)))
    });
    let mut scratch = vec![Isometry3::identity(); robot.scratch_len()];
    let mut left = vec![0.0; 6 * robot.state_len()];
    let mut right = vec![0.0; 6 * robot.state_len()];
    c.bench_function("hand_jacobians_only", |b| {
        b.iter(|| {
            robot.hand_jacobians_into(black_box(&qpos_ref), &mut scratch, [&mut left, &mut right])
        })
    });
    let mut workspace = Workspace::default();
    c.bench_function("solve_terminal_unchecked_reused_workspace", |b| {
        b.iter(|| {
            solve_terminal_unchecked(
                &robot,
                black_box(&qpos_ref),
                &biased,
                &bounds,
                &params,
                &mut workspace,
            )
        })
    });

    // A 150-frame trajectory walking forward into the reference terminal frame.
    let frames = 150;
    let key = 120;
    let mut trajectory = Vec::with_capacity(frames * 36);
    for t in 0..frames {
        let mut q = qpos_ref.clone();
        q[0] = 0.01 * (t as f64 - key as f64).min(0.0);
        trajectory.extend(q);
    }
    let solution = solve_terminal(&robot, &qpos_ref, &goal, &params).expect("solves");
    c.bench_function("smooth_tail_150_frames", |b| {
        b.iter(|| {
            smooth_tail(
                &robot,
                black_box(&trajectory),
                key,
                &solution.state,
                90,
                &bounds,
                RootPath::Similarity,
            )
            .expect("smooths")
        })
    });
    let world_from_object = Isometry3::from_parts(
        Translation3::new(0.45, 0.0, 0.85),
        UnitQuaternion::identity(),
    );
    let constraints = TerminalConstraints {
        object_from_hands: goal.map(|pose| world_from_object.inverse() * pose),
        key_frame: key,
    };
    let moved = Isometry3::from_parts(
        Translation3::new(0.5, 0.05, 0.82),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.2),
    );
    let request = |trajectory| RetargetRequest {
        qpos_traj: trajectory,
        constraints: &constraints,
        params: &params,
        window: 90,
        root_path: RootPath::Similarity,
    };
    c.bench_function("retarget_150_frames", |b| {
        b.iter(|| retarget(&robot, &request(black_box(&trajectory)), &moved).expect("retargets"))
    });
    let poses: Vec<Isometry3<f64>> = (0..64)
        .map(|k| {
            let angle = -0.4 + 0.8 * k as f64 / 63.0;
            Isometry3::from_parts(
                Translation3::new(0.45 + 0.1 * angle.cos(), 0.1 * angle.sin(), 0.85),
                UnitQuaternion::from_euler_angles(0.0, 0.0, angle),
            )
        })
        .collect();
    c.bench_function("retarget_batch_64_poses_150_frames", |b| {
        b.iter(|| retarget_batch(&robot, &request(black_box(&trajectory)), &poses).expect("batch"))
    });

    // Whole-body IK: both hands (pose) and both feet (pose), all 35 DoFs, light regularisation.
    let kinematics = &robot.kinematics;
    let mut dofs = vec![
        Dof::RootX,
        Dof::RootY,
        Dof::RootZ,
        Dof::RootRoll,
        Dof::RootPitch,
        Dof::RootYaw,
    ];
    dofs.extend((0..29).map(Dof::Joint));
    let feet = ["left_ankle_roll_link", "right_ankle_roll_link"].map(|name| Frame {
        link: kinematics.link_index(name).expect("link"),
        link_from_frame: Isometry3::identity(),
    });
    let mut ik_targets: Vec<IkTarget> = feet
        .iter()
        .map(|frame| {
            let pose = kinematics.frame_pose_unchecked(&qpos_ref, frame);
            IkTarget {
                frame: *frame,
                position: Some(pose.translation.vector),
                rotation: Some(pose.rotation),
                position_weight: 100.0,
                rotation_weight: 10.0,
            }
        })
        .collect();
    for (hand, target) in robot.hands.iter().zip(&goal) {
        ik_targets.push(IkTarget {
            frame: *hand,
            position: Some(target.translation.vector),
            rotation: Some(target.rotation),
            position_weight: 20.0,
            rotation_weight: 5.0,
        });
    }
    let ik_bounds = ik::default_bounds(kinematics, &dofs);
    let settings = IkSettings {
        regularization: 1e-3,
        ..IkSettings::default()
    };
    c.bench_function("solve_ik_4_frames_35_dofs", |b| {
        b.iter(|| {
            let request = ik::IkRequest {
                qpos_init: black_box(&qpos_ref),
                targets: &ik_targets,
                dofs: &dofs,
                bounds: &ik_bounds,
                reference: None,
            };
            ik::solve_ik(kinematics, &request, &settings).expect("ik")
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
