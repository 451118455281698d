//! Criterion bench: one step's stance QP rows (`genhoi_core::stance_rows`) at the G1 stance sizes
//! (a 41-dof model whose first 35 dofs are the robot block, 8 foot corners, both palm targets, a
//! shared squeeze), checked and unchecked.
use criterion::{criterion_group, criterion_main, Criterion};
use genhoi_core::stance_rows::{
    self, jacobian_rows, DirectedRows, StanceRowGains, StanceRowsInputs, StanceRowsLayout,
    StanceRowsOutputs,
};
use std::hint::black_box;

fn values(n: usize, seed: f64) -> Vec<f64> {
    (0..n).map(|i| ((i as f64 + seed) * 0.618).sin()).collect()
}

fn rotations(count: usize, seed: f64) -> Vec<f64> {
    (0..count)
        .flat_map(|i| {
            let (s, c) = (seed + i as f64).sin_cos();
            [c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]
        })
        .collect()
}

fn poses(seed: f64) -> Vec<f64> {
    let rotation = rotations(2, seed);
    let mut out = vec![0.0; 32];
    for side in 0..2 {
        for i in 0..3 {
            for j in 0..3 {
                out[16 * side + 4 * i + j] = rotation[9 * side + 3 * i + j];
            }
            out[16 * side + 4 * i + 3] = 0.3 * (seed + i as f64).cos();
        }
        out[16 * side + 15] = 1.0;
    }
    out
}

fn bench(c: &mut Criterion) {
    let (nt, nv, nbody, nsite) = (41, 35, 32, 6);
    let corners = (0..8)
        .map(|k| [0.1 - 0.03 * k as f64, 0.02 * (k % 2) as f64, -0.03])
        .collect();
    let layout = StanceRowsLayout {
        columns: (0..nv).collect(),
        total_dofs: nt,
        joint_qpos: (7..7 + nv - 6).collect(),
        foot_bodies: [7, 13],
        hand_sites: [2, 4],
        root_body: 1,
        corners,
        robot_mass: 35.0,
        gains: StanceRowGains {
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
        },
    };
    let (mass, bias, passive) = (values(nt * nt, 1.0), values(nt, 2.0), values(nt, 3.0));
    let (qpos, qvel) = (values(nt + 1 + 7, 4.0), values(nt, 5.0));
    let (xpos, xmat) = (values(3 * nbody, 6.0), rotations(nbody, 7.0));
    let (site_xpos, site_xmat) = (values(3 * nsite, 8.0), rotations(nsite, 9.0));
    let subtree = values(3 * nbody, 10.0);
    let jacobians = values(jacobian_rows::TOTAL * nt, 11.0);
    let (foot_position, foot_rotation) = (values(6, 12.0), rotations(2, 13.0));
    let support = values(3, 14.0);
    let (target_qpos, target_qvel) = (values(nv + 1, 15.0), values(nv, 16.0));
    let (hands, previous) = (poses(17.0), poses(17.01));
    let (force, moment) = (values(6, 18.0), values(6, 19.0));
    let normals = [0.0, -1.0, 0.0, 0.0, 1.0, 0.0];
    let inputs = StanceRowsInputs {
        mass: &mass,
        bias: &bias,
        passive: &passive,
        qpos: &qpos,
        qvel: &qvel,
        body_position: &xpos,
        body_rotation: &xmat,
        site_position: &site_xpos,
        site_rotation: &site_xmat,
        subtree_com: &subtree,
        jacobians: &jacobians,
        foot_position: &foot_position,
        foot_rotation: &foot_rotation,
        support_center: &support,
        target_qpos: &target_qpos,
        target_qvel: &target_qvel,
        hand_targets: Some(&hands),
        previous_hand_targets: Some(&previous),
        hand_force: &force,
        hand_moment: &moment,
        normals: &normals,
        directed: DirectedRows::SharedSqueeze,
        carried_kg: 5.0,
    };
    let mut buffers: Vec<Vec<f64>> = [
        nv * nv,
        nv,
        24 * nv,
        12 * nv,
        12,
        17 * nv,
        17,
        nv,
        2 * nv,
        2,
    ]
    .iter()
    .map(|&n| vec![0.0; n])
    .collect();
    let [m, b, contact, constraint, ct, tasks, tt, dt, directed, com] = &mut buffers[..] else {
        unreachable!()
    };
    let mut out = StanceRowsOutputs {
        mass: m,
        bias: b,
        contact_jacobian: contact,
        constraint,
        constraint_target: ct,
        task_matrix: tasks,
        task_target: tt,
        diagonal_target: dt,
        directed_jacobian: directed,
        com_error: com,
    };
    c.bench_function("stance_rows_checked", |bench| {
        bench.iter(|| stance_rows::compute(&layout, black_box(&inputs), &mut out).unwrap())
    });
    c.bench_function("stance_rows_unchecked", |bench| {
        bench.iter(|| stance_rows::compute_unchecked(&layout, black_box(&inputs), &mut out))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
