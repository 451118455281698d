//! Criterion bench: the stance QP's dense matrices (`genhoi_core::qp_assembly`) at the G1 stance
//! sizes (35 dofs, 8 foot corners, 12 foot rows, 1 squeeze, 17 task rows), checked and unchecked,
//! and the batched rotation error (`so3::rotation_errors_into`, 2 frames).
use criterion::{criterion_group, criterion_main, Criterion};
use genhoi_core::qp_assembly::{self, QpInputs, QpLayout, QpMatricesMut, RowMajor};
use genhoi_core::so3;
use std::hint::black_box;

fn values(n: usize, seed: f64) -> Vec<f64> {
    (0..n).map(|i| ((i as f64 + seed) * 0.618).sin()).collect()
}

fn bench(c: &mut Criterion) {
    let layout = QpLayout {
        nv: 35,
        contact_points: 8,
        constraint_rows: 12,
        directed_forces: 1,
        friction: 0.57,
        min_normal_force: 1.0,
        force_regularization: 1e-5,
        slack_weight: 1e3,
    };
    let (nv, k) = (35, 17);
    let mass = values(nv * nv, 1.0);
    let contact = values(24 * nv, 2.0);
    let constraint = values(12 * nv, 3.0);
    let tasks = values(k * nv, 4.0);
    let directed = values(nv, 5.0);
    let (bias, e, t, w) = (
        values(nv, 6.0),
        values(12, 7.0),
        values(k, 8.0),
        vec![3.0; k],
    );
    let (dw, dt) = (vec![0.1; nv], values(nv, 9.0));
    let (lo, hi) = (vec![-25.0; 29], vec![25.0; 29]);
    let one = [20.0];
    let inputs = QpInputs {
        mass: RowMajor::new("mass", &mass, nv, nv).unwrap(),
        bias: &bias,
        contact_jacobian: RowMajor::new("contact_jacobian", &contact, 24, nv).unwrap(),
        constraint_matrix: RowMajor::new("constraint_matrix", &constraint, 12, nv).unwrap(),
        constraint_target: &e,
        task_matrix: RowMajor::new("task_matrix", &tasks, k, nv).unwrap(),
        task_target: &t,
        task_weight: &w,
        diagonal_weight: &dw,
        diagonal_target: &dt,
        torque_low: &lo,
        torque_high: &hi,
        directed_jacobian: RowMajor::new("directed_jacobian", &directed, 1, nv).unwrap(),
        directed_target: &one,
        directed_weight: &one,
        directed_low: &one,
        directed_high: &one,
    };
    let (n, ne, ni) = (
        layout.variables(),
        layout.equality_rows(),
        layout.inequality_rows(),
    );
    let (mut h, mut g, mut a, mut b) = (
        vec![0.0; n * n],
        vec![0.0; n],
        vec![0.0; ne * n],
        vec![0.0; ne],
    );
    let (mut cm, mut l, mut u) = (vec![0.0; ni * n], vec![0.0; ni], vec![0.0; ni]);
    let mut out = QpMatricesMut {
        h: &mut h,
        g: &mut g,
        a: &mut a,
        b: &mut b,
        c: &mut cm,
        l: &mut l,
        u: &mut u,
    };
    c.bench_function("stance_qp_assemble_checked", |bench| {
        bench.iter(|| qp_assembly::assemble(&layout, black_box(&inputs), &mut out).unwrap())
    });
    c.bench_function("stance_qp_assemble_unchecked", |bench| {
        bench.iter(|| qp_assembly::assemble_unchecked(&layout, black_box(&inputs), &mut out))
    });
    let identity: Vec<f64> = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0].repeat(2);
    let turned: Vec<f64> = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0].repeat(2);
    let mut errors = [0.0; 6];
    c.bench_function("rotation_errors_2", |bench| {
        bench
            .iter(|| so3::rotation_errors_into(black_box(&turned), &identity, &mut errors).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
