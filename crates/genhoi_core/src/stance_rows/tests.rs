//! Unit tests of the stance rows: against independent constructions on random layouts.

use super::*;
use crate::test_support::Lcg;

/// A random layout over a model of `nt` dofs whose robot block is `nv` of them (not
/// contiguous), 4 corners per foot, and random inputs.
struct Case {
    layout: StanceRowsLayout,
    nq: usize,
    arrays: Vec<Vec<f64>>,
    hands: Vec<f64>,
    previous: Vec<f64>,
}

fn random_rotation(rng: &mut Lcg) -> Matrix3<f64> {
    let axis = Vector3::new(
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
    );
    *so3::exp(&(axis * rng.range(0.1, 1.5)))
        .to_rotation_matrix()
        .matrix()
}

fn rotations(rng: &mut Lcg, count: usize) -> Vec<f64> {
    (0..count)
        .flat_map(|_| {
            let r = random_rotation(rng);
            (0..9).map(move |k| r[(k / 3, k % 3)])
        })
        .collect()
}

fn poses(rng: &mut Lcg) -> Vec<f64> {
    let mut out = vec![0.0; 32];
    for side in 0..2 {
        let r = random_rotation(rng);
        for i in 0..3 {
            for j in 0..3 {
                out[16 * side + 4 * i + j] = r[(i, j)];
            }
            out[16 * side + 4 * i + 3] = rng.range(-1.0, 1.0);
        }
        out[16 * side + 15] = 1.0;
    }
    out
}

fn case(seed: u64) -> Case {
    let mut rng = Lcg(seed);
    let nt = 12;
    let columns = vec![1, 2, 3, 4, 5, 6, 8, 9, 11];
    let nq = 14;
    let gains = StanceRowGains {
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
    };
    let corners = (0..8)
        .map(|_| [rng.range(-0.1, 0.1), rng.range(-0.05, 0.05), -0.03])
        .collect();
    let layout = StanceRowsLayout {
        columns,
        total_dofs: nt,
        joint_qpos: vec![8, 9, 11],
        foot_bodies: [2, 3],
        hand_sites: [0, 2],
        root_body: 1,
        corners,
        robot_mass: 35.0,
        gains,
    };
    let nbody = 4;
    let mut random = |n: usize| -> Vec<f64> { (0..n).map(|_| rng.range(-1.0, 1.0)).collect() };
    let arrays = vec![
        random(nt * nt),                   // 0 mass
        random(nt),                        // 1 bias
        random(nt),                        // 2 passive
        random(nq),                        // 3 qpos
        random(nt),                        // 4 qvel
        random(3 * nbody),                 // 5 xpos
        vec![],                            // 6 xmat (below)
        random(9),                         // 7 site_xpos
        vec![],                            // 8 site_xmat (below)
        random(3 * nbody),                 // 9 subtree_com
        random(jacobian_rows::TOTAL * nt), // 10 jacobians
        random(6),                         // 11 foot_position
        vec![],                            // 12 foot_rotation (below)
        random(3),                         // 13 support_center
        random(7 + 3),                     // 14 target qpos
        random(9),                         // 15 target qvel
        random(6),                         // 16 hand force
        random(6),                         // 17 hand moment
        random(6),                         // 18 normals
    ];
    let mut arrays = arrays;
    arrays[6] = rotations(&mut rng, nbody);
    arrays[8] = rotations(&mut rng, 3);
    arrays[12] = rotations(&mut rng, 2);
    for normal in arrays[18].chunks_exact_mut(3) {
        let length = Vector3::new(normal[0], normal[1], normal[2]).norm();
        normal.iter_mut().for_each(|v| *v /= length);
    }
    let hands = poses(&mut rng);
    let previous = poses(&mut rng);
    Case {
        layout,
        nq,
        arrays,
        hands,
        previous,
    }
}

fn inputs<'a>(c: &'a Case, directed: DirectedRows, carried_kg: f64) -> StanceRowsInputs<'a> {
    let a = &c.arrays;
    StanceRowsInputs {
        mass: &a[0],
        bias: &a[1],
        passive: &a[2],
        qpos: &a[3],
        qvel: &a[4],
        body_position: &a[5],
        body_rotation: &a[6],
        site_position: &a[7],
        site_rotation: &a[8],
        subtree_com: &a[9],
        jacobians: &a[10],
        foot_position: &a[11],
        foot_rotation: &a[12],
        support_center: &a[13],
        target_qpos: &a[14],
        target_qvel: &a[15],
        hand_targets: Some(&c.hands),
        previous_hand_targets: Some(&c.previous),
        hand_force: &a[16],
        hand_moment: &a[17],
        normals: &a[18],
        directed,
        carried_kg,
    }
}

struct Owned {
    buffers: Vec<Vec<f64>>,
}

impl Owned {
    fn new(layout: &StanceRowsLayout) -> Self {
        let nv = layout.nv();
        let sizes = [
            nv * nv,
            nv,
            3 * layout.contact_points() * nv,
            12 * nv,
            12,
            17 * nv,
            17,
            nv,
            2 * nv,
            2,
        ];
        Self {
            buffers: sizes.iter().map(|&n| vec![f64::NAN; n]).collect(),
        }
    }

    fn run(&mut self, layout: &StanceRowsLayout, p: &StanceRowsInputs<'_>) -> Result<usize> {
        let [mass, bias, contact, constraint, ct, tasks, tt, dt, directed, com] =
            &mut self.buffers[..]
        else {
            unreachable!()
        };
        let mut out = StanceRowsOutputs {
            mass,
            bias,
            contact_jacobian: contact,
            constraint,
            constraint_target: ct,
            task_matrix: tasks,
            task_target: tt,
            diagonal_target: dt,
            directed_jacobian: directed,
            com_error: com,
        };
        compute(layout, p, &mut out)
    }
}

/// Column `c` of stacked Jacobian row `row`.
fn jac(c: &Case, row: usize, column: usize) -> f64 {
    c.arrays[10][row * c.layout.total_dofs + column]
}

#[test]
fn corner_jacobians_are_the_point_velocity_map() {
    // independent: the velocity of a point fixed in the foot is v + ω × (R c)
    let c = case(3);
    let mut out = Owned::new(&c.layout);
    out.run(&c.layout, &inputs(&c, DirectedRows::None, 0.0))
        .unwrap();
    let nv = c.layout.nv();
    let qdot: Vec<f64> = (0..nv).map(|i| (i as f64 * 0.37).sin()).collect();
    for side in 0..2 {
        let r = rotation(&c.arrays[6], c.layout.foot_bodies[side]);
        let (mut v, mut w) = (Vector3::zeros(), Vector3::zeros());
        for (j, &col) in c.layout.columns.iter().enumerate() {
            for a in 0..3 {
                v[a] += jac(&c, 6 * side + a, col) * qdot[j];
                w[a] += jac(&c, 6 * side + 3 + a, col) * qdot[j];
            }
        }
        for k in 0..4 {
            let corner = Vector3::from(c.layout.corners[4 * side + k]);
            let expected = v + w.cross(&(r * corner));
            for a in 0..3 {
                let row = 3 * (4 * side + k) + a;
                let got = dot(&out.buffers[2][row * nv..(row + 1) * nv], &qdot);
                assert!(
                    (got - expected[a]).abs() < 1e-12,
                    "{got} vs {}",
                    expected[a]
                );
            }
        }
    }
}

#[test]
fn blocks_targets_and_directed_rows_follow_the_formulas() {
    let c = case(5);
    let l = &c.layout;
    let (nv, nt) = (l.nv(), l.total_dofs);
    let a = &c.arrays;
    for directed in [
        DirectedRows::None,
        DirectedRows::SharedSqueeze,
        DirectedRows::PerHand,
    ] {
        let mut out = Owned::new(l);
        let rows = out.run(l, &inputs(&c, directed, 2.0)).unwrap();
        assert_eq!(rows, TASK_ROWS_WITH_HANDS);
        let b = &out.buffers;
        let qvel: Vec<f64> = l.columns.iter().map(|&k| a[4][k]).collect();
        for (i, &ci) in l.columns.iter().enumerate() {
            for (j, &cj) in l.columns.iter().enumerate() {
                assert_eq!(b[0][i * nv + j], a[0][ci * nt + cj]);
            }
            // bias minus the hands' known force and moment through their Jacobians
            let mut external = 0.0;
            for side in 0..2 {
                for axis in 0..3 {
                    external += a[16][3 * side + axis] * jac(&c, 24 + 6 * side + axis, ci);
                    external += a[17][3 * side + axis] * jac(&c, 27 + 6 * side + axis, ci);
                }
            }
            let expected = a[1][ci] - a[2][ci] - external;
            assert!((b[1][i] - expected).abs() < 1e-12);
        }
        // the foot constraint target: kp err − kd v − J̇ q̇ (position rows)
        for side in 0..2 {
            let body = l.foot_bodies[side];
            for axis in 0..3 {
                let row = 6 * side + axis;
                let v: f64 = (0..nv).map(|j| jac(&c, row, l.columns[j]) * qvel[j]).sum();
                let drift: f64 = (0..nv)
                    .map(|j| jac(&c, 12 + row, l.columns[j]) * qvel[j])
                    .sum();
                let error = a[11][3 * side + axis] - a[5][3 * body + axis];
                let expected = 400.0 * error - 40.0 * v - drift;
                assert!((b[4][row] - expected).abs() < 1e-12);
            }
        }
        // directed rows
        for i in 0..nv {
            let col = l.columns[i];
            let per: Vec<f64> = (0..2)
                .map(|s| {
                    (0..3)
                        .map(|k| a[18][3 * s + k] * jac(&c, 24 + 6 * s + k, col))
                        .sum()
                })
                .collect();
            let (first, second) = match directed {
                DirectedRows::None => (0.0, 0.0),
                DirectedRows::SharedSqueeze => (-(per[0] + per[1]), 0.0),
                DirectedRows::PerHand => (-per[0], -per[1]),
            };
            assert!((b[8][i] - first).abs() < 1e-12 && (b[8][nv + i] - second).abs() < 1e-12);
        }
        // CoM target shifted by the carried mass: (M + m) c − m o = M target
        let hands = [l.hand_sites[0], l.hand_sites[1]];
        for axis in 0..2 {
            let object = 0.5 * (a[7][3 * hands[0] + axis] + a[7][3 * hands[1] + axis]);
            let target = b[9][axis] + a[9][3 * l.root_body + axis];
            let balanced = l.robot_mass * target + 2.0 * object;
            assert!((balanced - (l.robot_mass + 2.0) * a[13][axis]).abs() < 1e-9);
        }
        // posture targets
        for (j, &address) in l.joint_qpos.iter().enumerate() {
            let dof = 6 + j;
            let expected = 50.0 * (a[14][7 + j] - a[3][address]) + 7.0 * (a[15][dof] - qvel[dof]);
            assert!((b[7][dof] - expected).abs() < 1e-12);
        }
        assert!(b[7][..6].iter().all(|&v| v == 0.0));
        // a shared squeeze drops the palm position error along the normal
        if directed == DirectedRows::SharedSqueeze {
            for side in 0..2 {
                let n = vector(&a[18], side);
                let mut along = 0.0;
                for axis in 0..3 {
                    let row = 5 + 6 * side + axis;
                    let jr = &b[5][row * nv..(row + 1) * nv];
                    let v: f64 = dot(jr, &qvel);
                    let drift: f64 = (0..nv)
                        .map(|j| jac(&c, 36 + 6 * side + axis, l.columns[j]) * qvel[j])
                        .sum();
                    let ff =
                        hand_target_velocity(&l.gains, &c.hands, Some(&c.previous))[side][axis];
                    // recover the error from the target: (t + kd (v − ff) + drift) / kp
                    let error = (b[6][row] + 25.0 * (v - ff) + drift) / 200.0;
                    along += error * n[axis];
                }
                assert!(along.abs() < 1e-9, "{along}");
            }
        }
    }
}

#[test]
fn pelvis_target_keeps_the_current_yaw() {
    // a reference that differs from the pelvis only in yaw gives no pelvis error
    let mut c = case(9);
    let root = c.layout.root_body;
    let angle: f64 = 0.7;
    let (s, co) = angle.sin_cos();
    let pelvis = Matrix3::new(co, -s, 0.0, s, co, 0.0, 0.0, 0.0, 1.0);
    for k in 0..9 {
        c.arrays[6][9 * root + k] = pelvis[(k / 3, k % 3)];
    }
    c.arrays[14][3..7].copy_from_slice(&[0.8_f64.cos(), 0.0, 0.0, 0.8_f64.sin()]);
    for row in 51..54 {
        for k in 0..c.layout.total_dofs {
            c.arrays[10][row * c.layout.total_dofs + k] = 0.0;
        }
    }
    let mut out = Owned::new(&c.layout);
    out.run(&c.layout, &inputs(&c, DirectedRows::None, 0.0))
        .unwrap();
    for row in 2..5 {
        assert!(out.buffers[6][row].abs() < 1e-9, "{}", out.buffers[6][row]);
    }
}

#[test]
fn quaternion_matrix_is_the_rotation() {
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
    let m = quaternion_matrix(&[q.w, q.i, q.j, q.k]);
    assert!((m - q.to_rotation_matrix().matrix()).norm() < 1e-14);
    assert_eq!(
        quaternion_matrix(&[1.0, 0.0, 0.0, 0.0]),
        Matrix3::identity()
    );
}

#[test]
fn feed_forward_velocity_is_capped() {
    let c = case(11);
    let v = hand_target_velocity(&c.layout.gains, &c.hands, Some(&c.previous));
    for side in v {
        let linear = Vector3::new(side[0], side[1], side[2]).norm();
        let angular = Vector3::new(side[3], side[4], side[5]).norm();
        assert!(linear <= 0.5 + 1e-12 && angular <= 2.0 + 1e-12);
    }
    assert_eq!(
        hand_target_velocity(&c.layout.gains, &c.hands, None),
        [[0.0; 6]; 2]
    );
}

#[test]
fn without_palm_targets_five_rows_and_bad_inputs_are_named() {
    let c = case(13);
    let mut p = inputs(&c, DirectedRows::None, 0.0);
    p.hand_targets = None;
    let mut out = Owned::new(&c.layout);
    assert_eq!(out.run(&c.layout, &p).unwrap(), BODY_TASK_ROWS);
    let short = vec![0.0; 3];
    let mut bad = p;
    bad.qvel = &short;
    let error = out.run(&c.layout, &bad).unwrap_err();
    assert!(matches!(error, Error::Shape { ref input, .. } if input == "qvel"));
    let mut rotations = c.arrays[12].clone();
    rotations[4] = f64::NAN;
    let mut bad = p;
    bad.foot_rotation = &rotations;
    let error = out.run(&c.layout, &bad).unwrap_err();
    assert!(matches!(error, Error::NonFinite { ref input, .. } if input == "foot_rotation"));
    let mut bad = p;
    bad.carried_kg = -1.0;
    assert!(matches!(
        out.run(&c.layout, &bad).unwrap_err(),
        Error::InvalidValue { .. }
    ));
    let mut layout = c.layout.clone();
    layout.columns[0] = 99;
    assert!(matches!(
        out.run(&layout, &p).unwrap_err(),
        Error::InvalidValue { ref input, .. } if input == "columns"
    ));
    let _ = c.nq;
}
