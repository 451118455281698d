//! Criterion benches of the mesh queries on a 1024-face closed cylinder (r = 0.2 m, h = 0.7 m),
//! the size the reference figures were measured on.

use std::f64::consts::TAU;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use genhoi_core::{Mesh, RayEnd};
use nalgebra::{Point3, Vector3};

/// Closed cylinder about z with `segments` sides: 4·segments faces (2 per side + 2 caps).
fn cylinder(radius: f64, height: f64, segments: u32) -> Mesh {
    let mut vertices = Vec::new();
    for k in 0..segments {
        let angle = TAU * f64::from(k) / f64::from(segments);
        let (s, c) = angle.sin_cos();
        vertices.push(Point3::new(radius * c, radius * s, -height / 2.0));
        vertices.push(Point3::new(radius * c, radius * s, height / 2.0));
    }
    let bottom = vertices.len() as u32;
    vertices.push(Point3::new(0.0, 0.0, -height / 2.0));
    vertices.push(Point3::new(0.0, 0.0, height / 2.0));
    let top = bottom + 1;
    let mut faces = Vec::new();
    for k in 0..segments {
        let (a0, a1) = (2 * k, 2 * k + 1);
        let (b0, b1) = (2 * ((k + 1) % segments), 2 * ((k + 1) % segments) + 1);
        faces.push([a0, b0, b1]);
        faces.push([a0, b1, a1]);
        faces.push([bottom, b0, a0]);
        faces.push([top, a1, b1]);
    }
    Mesh::new(&vertices, &faces).expect("valid cylinder")
}

/// Deterministic pseudo-random values in [0, 1).
fn uniform(count: usize, seed: u64) -> Vec<f64> {
    let mut state = seed;
    (0..count)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64) / ((1u64 << 53) as f64)
        })
        .collect()
}

fn bench_mesh(c: &mut Criterion) {
    let mesh = cylinder(0.2, 0.7, 256);
    assert!(mesh.is_closed() && mesh.faces().len() == 1024);
    let points: Vec<f64> = uniform(3 * 1000, 1)
        .iter()
        .map(|u| (u - 0.5) * 1.2)
        .collect();
    let directions: Vec<f64> = uniform(3 * 1000, 2).iter().map(|u| u - 0.5).collect();
    let origins: Vec<f64> = (0..1000)
        .flat_map(|k| [-1.0, points[3 * k + 1] * 0.3, points[3 * k + 2] * 0.5])
        .collect();
    let towards: Vec<f64> = (0..1000).flat_map(|_| [1.0, 0.0, 0.0]).collect();
    let query = Point3::new(0.31, -0.12, 0.2);
    let origin = Point3::new(-1.0, 0.05, 0.1);
    let direction = Vector3::new(1.0, 0.02, -0.01);

    c.bench_function("closest_point (1024-face cylinder)", |b| {
        b.iter(|| mesh.closest_point(black_box(&query), None))
    });
    c.bench_function("first_ray_hit", |b| {
        b.iter(|| {
            mesh.cast_ray(
                black_box(&origin),
                black_box(&direction),
                f64::INFINITY,
                RayEnd::First,
                None,
            )
        })
    });
    c.bench_function("last_ray_hit", |b| {
        b.iter(|| {
            mesh.cast_ray(
                black_box(&origin),
                black_box(&direction),
                f64::INFINITY,
                RayEnd::Last,
                None,
            )
        })
    });
    c.bench_function("ray_hits (all)", |b| {
        b.iter(|| {
            mesh.ray_hits(
                black_box(&origin),
                black_box(&direction),
                f64::INFINITY,
                None,
            )
        })
    });
    c.bench_function("signed_distance", |b| {
        b.iter(|| mesh.signed_distance(black_box(&query), None))
    });
    c.bench_function("closest_points x1000 (batched)", |b| {
        b.iter(|| mesh.closest_points(black_box(&points), None))
    });
    c.bench_function("last_ray_hits x1000 (batched)", |b| {
        b.iter(|| {
            mesh.cast_rays(
                black_box(&origins),
                black_box(&towards),
                f64::INFINITY,
                RayEnd::Last,
                None,
            )
        })
    });
    c.bench_function("first_ray_hits x1000 random (batched)", |b| {
        b.iter(|| {
            mesh.cast_rays(
                black_box(&points),
                black_box(&directions),
                f64::INFINITY,
                RayEnd::First,
                None,
            )
        })
    });
}

criterion_group!(benches, bench_mesh);
criterion_main!(benches);
