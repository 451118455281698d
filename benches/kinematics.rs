//! Criterion bench: FK + both hand poses + hand Jacobians of the vendored G1.
use criterion::{criterion_group, criterion_main, Criterion};
use genhoi_core::Humanoid;
use nalgebra::Isometry3;
use std::hint::black_box;

fn g1() -> Humanoid {
    genhoi_core::g1::humanoid().expect("vendored G1")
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
