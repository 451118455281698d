//! Centre of mass of a floating-base model (link masses and inertial origins from the URDF)
//! plus an optional point mass held at the midpoint of the two hand frames (the grasped
//! object), its Jacobian with respect to any DoFs, and the static-balance residual of the
//! terminal problem (issue 11 item 6).
//!
//! - CoM: `c = Σ_i m_i p_i / M` with `p_i` the world position of link `i`'s inertial origin.
//! - Jacobian: a joint `j` moves the links of its subtree rigidly, so its column is
//!   `(M_j / M) a_j × (c_j − o_j)` with `M_j`, `c_j` the subtree's mass and CoM, `a_j`, `o_j` the
//!   joint's world axis and origin (prismatic: `(M_j / M) a_j`); root DoFs move every link.
//!   With a held mass `m_o` at `p_o = (p_L + p_R)/2`: `c' = (M c + m_o p_o)/(M + m_o)`,
//!   `J' = (M J + m_o (J_L + J_R)/2)/(M + m_o)`.
//! - Support polygon: the convex hull (ground plane, x–y) of the sole corner frames of both
//!   feet ([`Humanoid::support`]). [`Balance::Centre`] pulls the CoM's ground projection to the
//!   mean of the corners (two residual rows); [`Balance::Inside`] is a hinge on the signed
//!   distance `d` of the projection to the polygon (negative inside) beyond a margin:
//!   `r = √w max(0, d + margin)` (one row; zero while the CoM is at least `margin` inside, so a
//!   balanced posture is not disturbed). Both carry the exact Jacobian, including the motion of
//!   the support itself (the feet move with the root in the terminal problem).

use nalgebra::{Isometry3, Point3, Vector2, Vector3};

use crate::error::{Error, Result};
use crate::kinematics::{Dof, Frame, Kinematics};
use crate::reduced::Humanoid;

/// How the terminal problem treats static balance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Balance {
    /// No balance term (the paper).
    #[default]
    Off,
    /// Pull the CoM's ground projection to the centre of the support corners.
    Centre,
    /// Hinge on the distance of the CoM's ground projection outside the support polygon shrunk
    /// by the margin.
    Inside,
}

impl Balance {
    /// Parses `"off"`, `"centre"` or `"inside"`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "off" => Ok(Balance::Off),
            "centre" => Ok(Balance::Centre),
            "inside" => Ok(Balance::Inside),
            other => Err(Error::invalid(
                "balance",
                format!("'off', 'centre' or 'inside', got '{other}'"),
            )),
        }
    }

    /// The name [`Self::from_name`] reads.
    pub fn name(self) -> &'static str {
        match self {
            Balance::Off => "off",
            Balance::Centre => "centre",
            Balance::Inside => "inside",
        }
    }

    /// Residual rows the term adds.
    pub fn rows(self) -> usize {
        match self {
            Balance::Off => 0,
            Balance::Centre => 2,
            Balance::Inside => 1,
        }
    }
}

/// The balance term of the terminal problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalanceTerm {
    pub mode: Balance,
    /// `w_balance` (per m²).
    pub weight: f64,
    /// Margin inside the support polygon (m) for [`Balance::Inside`].
    pub margin: f64,
    /// Mass held at the hands' midpoint (kg).
    pub object_mass: f64,
}

/// Buffers of the CoM computations (reused across evaluations).
#[derive(Debug, Clone, Default)]
pub struct ComWorkspace {
    poses: Vec<Isometry3<f64>>,
    /// Per link: `Σ m p` over its subtree, then (after [`Self::subtrees`]) unchanged.
    weighted: Vec<Vector3<f64>>,
    masses: Vec<f64>,
    scratch: Vec<Isometry3<f64>>,
    hand_jacobians: [Vec<f64>; 2],
    corner_jacobian: Vec<f64>,
    corners: Vec<Vector2<f64>>,
    corner_columns: Vec<f64>,
}

impl ComWorkspace {
    /// FK and subtree sums of `qpos` (unvalidated).
    fn subtrees(&mut self, kinematics: &Kinematics, qpos: &[f64]) {
        let n = kinematics.link_count();
        self.poses.resize(n, Isometry3::identity());
        self.weighted.resize(n, Vector3::zeros());
        self.masses.resize(n, 0.0);
        kinematics.forward_kinematics_into(qpos, &mut self.poses);
        for link in 0..n {
            let mass = kinematics.link_mass(link);
            self.masses[link] = mass;
            self.weighted[link] = mass
                * (self.poses[link] * Point3::from(kinematics.link_center_of_mass(link))).coords;
        }
        // Parents precede children: accumulate children into parents from the leaves up.
        for link in (1..n).rev() {
            if let Some(parent) = kinematics.link_parent(link) {
                let (mass, weighted) = (self.masses[link], self.weighted[link]);
                self.masses[parent] += mass;
                self.weighted[parent] += weighted;
            }
        }
    }
}

/// The model's CoM (m, world) and total mass (kg) at `qpos`, validated.
pub fn center_of_mass(kinematics: &Kinematics, qpos: &[f64]) -> Result<(Vector3<f64>, f64)> {
    kinematics.check_qpos("qpos", qpos)?;
    let mut workspace = ComWorkspace::default();
    workspace.subtrees(kinematics, qpos);
    let mass = workspace.masses[0];
    if mass <= 0.0 {
        return Err(Error::invalid("kinematics", "the model has no mass"));
    }
    Ok((workspace.weighted[0] / mass, mass))
}

/// The model's CoM and its Jacobian `(3, dofs.len())`, column-major into `jacobian`
/// (unvalidated; the model must have mass).
pub fn com_jacobian_into(
    kinematics: &Kinematics,
    qpos: &[f64],
    dofs: &[Dof],
    workspace: &mut ComWorkspace,
    jacobian: &mut [f64],
) -> Vector3<f64> {
    workspace.subtrees(kinematics, qpos);
    let total = workspace.masses[0];
    for (column, dof) in dofs.iter().enumerate() {
        let link = match *dof {
            Dof::Joint(index) => kinematics.joint_link(index),
            _ => 0,
        };
        let mass = workspace.masses[link];
        let value = if mass > 0.0 {
            let center = workspace.weighted[link] / mass;
            kinematics.point_column(&workspace.poses, *dof, &center) * (mass / total)
        } else {
            Vector3::zeros()
        };
        jacobian[3 * column..3 * column + 3].copy_from_slice(value.as_slice());
    }
    workspace.weighted[0] / total
}

/// The model's CoM and its Jacobian, validated.
pub fn com_jacobian(
    kinematics: &Kinematics,
    qpos: &[f64],
    dofs: &[Dof],
) -> Result<(Vector3<f64>, Vec<f64>)> {
    kinematics.check_qpos("qpos", qpos)?;
    kinematics.check_dofs(dofs)?;
    if kinematics.total_mass() <= 0.0 {
        return Err(Error::invalid("kinematics", "the model has no mass"));
    }
    let mut jacobian = vec![0.0; 3 * dofs.len()];
    let mut workspace = ComWorkspace::default();
    let com = com_jacobian_into(kinematics, qpos, dofs, &mut workspace, &mut jacobian);
    Ok((com, jacobian))
}

/// CoM of robot + a point mass `object_mass` at the hands' midpoint, and its Jacobian `(3, n)`
/// with respect to the reduced state (column-major into `jacobian`). Unvalidated.
pub fn system_com_jacobian_into(
    humanoid: &Humanoid,
    qpos: &[f64],
    object_mass: f64,
    workspace: &mut ComWorkspace,
    jacobian: &mut [f64],
) -> Vector3<f64> {
    let dofs = humanoid.reduced.dofs();
    system_com_jacobian_dofs_into(humanoid, qpos, object_mass, &dofs, workspace, jacobian)
}

/// [`system_com_jacobian_into`] with respect to any DoFs (unvalidated).
pub fn system_com_jacobian_dofs_into(
    humanoid: &Humanoid,
    qpos: &[f64],
    object_mass: f64,
    dofs: &[Dof],
    workspace: &mut ComWorkspace,
    jacobian: &mut [f64],
) -> Vector3<f64> {
    let n = dofs.len();
    let com = com_jacobian_into(&humanoid.kinematics, qpos, dofs, workspace, jacobian);
    if object_mass <= 0.0 {
        return com;
    }
    let total = workspace.masses[0];
    workspace
        .scratch
        .resize(humanoid.scratch_len(), Isometry3::identity());
    let mut hands = [Isometry3::identity(); 2];
    for (hand, pose) in hands.iter_mut().enumerate() {
        let frame = &humanoid.hands[hand];
        let chain = humanoid.kinematics.chain(frame.link);
        let buffer = &mut workspace.hand_jacobians[hand];
        buffer.resize(6 * n, 0.0);
        *pose = humanoid.kinematics.frame_jacobian_unchecked(
            qpos,
            frame,
            &chain,
            &mut workspace.scratch[..chain.len()],
            dofs,
            buffer,
        );
    }
    let [left, right] = &workspace.hand_jacobians;
    let object = 0.5 * (hands[0].translation.vector + hands[1].translation.vector);
    let share = object_mass / (total + object_mass);
    for column in 0..n {
        for axis in 0..3 {
            let hand = 0.5 * (left[6 * column + axis] + right[6 * column + axis]);
            let slot = &mut jacobian[3 * column + axis];
            *slot = (1.0 - share) * *slot + share * hand;
        }
    }
    (1.0 - share) * com + share * object
}

/// CoM of robot + `object_mass` at the hands' midpoint, without the Jacobian (unvalidated).
pub fn system_com(
    humanoid: &Humanoid,
    qpos: &[f64],
    object_mass: f64,
    workspace: &mut ComWorkspace,
) -> Vector3<f64> {
    workspace.subtrees(&humanoid.kinematics, qpos);
    let total = workspace.masses[0];
    let com = workspace.weighted[0] / total;
    if object_mass <= 0.0 {
        return com;
    }
    let hands = humanoid.hand_poses_unchecked(qpos);
    let object = 0.5 * (hands[0].translation.vector + hands[1].translation.vector);
    let share = object_mass / (total + object_mass);
    (1.0 - share) * com + share * object
}

/// Ground-plane positions of the sole points (unvalidated).
fn sole_points(humanoid: &Humanoid, qpos: &[f64], out: &mut Vec<Vector2<f64>>) {
    out.clear();
    out.extend(humanoid.support().iter().map(|frame| {
        humanoid
            .kinematics
            .frame_pose_unchecked(qpos, frame)
            .translation
            .vector
            .xy()
    }));
}

/// Convex hull of 2-D points (Andrew's monotone chain): indices counter-clockwise, collinear
/// points dropped. Fewer than three distinct points give what is left (a segment or a point).
pub fn convex_hull(points: &[Vector2<f64>]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| {
        points[a]
            .x
            .total_cmp(&points[b].x)
            .then(points[a].y.total_cmp(&points[b].y))
    });
    let cross = |o: usize, a: usize, b: usize| {
        let (u, v) = (points[a] - points[o], points[b] - points[o]);
        u.x * v.y - u.y * v.x
    };
    let mut hull: Vec<usize> = Vec::with_capacity(2 * points.len());
    for pass in 0..2 {
        let start = hull.len();
        let sequence: Box<dyn Iterator<Item = &usize>> = if pass == 0 {
            Box::new(order.iter())
        } else {
            Box::new(order.iter().rev())
        };
        for &p in sequence {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Signed distance of `p` to the convex polygon `hull` (CCW vertex indices into `points`;
/// negative inside) and its derivative as weights: `∂d = n·(δp − Σ_k w_k δv_k)` with `n` the
/// returned unit vector and `(k, w_k)` the vertices involved (envelope theorem on the closest
/// boundary point `q = (1 − t) a + t b`).
pub fn signed_distance(
    points: &[Vector2<f64>],
    hull: &[usize],
    p: &Vector2<f64>,
) -> (f64, Vector2<f64>, [(usize, f64); 2]) {
    let count = hull.len();
    let mut inside = count >= 3;
    let mut best_outside = (
        f64::INFINITY,
        Vector2::zeros(),
        [(hull[0], 1.0), (hull[0], 0.0)],
    );
    let mut best_inside = (
        f64::NEG_INFINITY,
        Vector2::zeros(),
        [(hull[0], 1.0), (hull[0], 0.0)],
    );
    for k in 0..count {
        let (ia, ib) = (hull[k], hull[(k + 1) % count]);
        let (a, b) = (points[ia], points[ib]);
        let edge = b - a;
        let length2 = edge.norm_squared();
        if count >= 3 && edge.x * (p.y - a.y) - edge.y * (p.x - a.x) < 0.0 {
            inside = false;
        }
        let t = if length2 > 0.0 {
            ((p - a).dot(&edge) / length2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = a + t * edge;
        let distance = (p - q).norm();
        if distance < best_outside.0 {
            let n = if distance > 0.0 {
                (p - q) / distance
            } else {
                Vector2::zeros()
            };
            best_outside = (distance, n, [(ia, 1.0 - t), (ib, t)]);
        }
        if count >= 3 && length2 > 0.0 {
            let length = length2.sqrt();
            let normal = Vector2::new(edge.y, -edge.x) / length; // outward for a CCW polygon
            let value = normal.dot(&(p - a));
            if value > best_inside.0 {
                let t = ((p - a).dot(&edge) / length2).clamp(0.0, 1.0);
                best_inside = (value, normal, [(ia, 1.0 - t), (ib, t)]);
            }
        }
    }
    if inside {
        best_inside
    } else {
        best_outside
    }
}

/// The support polygon at `qpos`: the counter-clockwise ground-plane (x, y) hull of the sole
/// points; empty without a support model. Unvalidated.
pub fn support_polygon(humanoid: &Humanoid, qpos: &[f64]) -> Vec<Vector2<f64>> {
    let mut corners = Vec::new();
    sole_points(humanoid, qpos, &mut corners);
    convex_hull(&corners)
        .into_iter()
        .map(|k| corners[k])
        .collect()
}

/// Signed distance (m, negative inside) of the ground projection of the CoM of robot +
/// `object_mass` to the support polygon, and the CoM itself; `None` without a support model.
pub fn support_distance(
    humanoid: &Humanoid,
    qpos: &[f64],
    object_mass: f64,
) -> Option<(f64, Vector3<f64>)> {
    if humanoid.support().is_empty() {
        return None;
    }
    let mut workspace = ComWorkspace::default();
    let com = system_com(humanoid, qpos, object_mass, &mut workspace);
    let mut corners = Vec::new();
    sole_points(humanoid, qpos, &mut corners);
    let hull = convex_hull(&corners);
    Some((signed_distance(&corners, &hull, &com.xy()).0, com))
}

/// Writes the balance rows (see the module docs) into `residual` and, when asked, into the
/// column-major `(stride, n)` `jacobian` at rows `row …`; `n` is the reduced-state length.
/// Unvalidated: the humanoid has a support model.
#[allow(clippy::too_many_arguments)]
pub fn balance_rows(
    humanoid: &Humanoid,
    qpos: &[f64],
    term: &BalanceTerm,
    workspace: &mut ComWorkspace,
    com_jacobian: &mut [f64],
    residual: &mut [f64],
    jacobian: Option<&mut [f64]>,
    stride: usize,
    row: usize,
) {
    if term.mode == Balance::Off {
        return;
    }
    let dofs = humanoid.reduced.dofs();
    let n = dofs.len();
    if term.mode == Balance::Inside {
        // The hinge is inactive while the CoM is the margin inside: skip the Jacobians then.
        let com = system_com(humanoid, qpos, term.object_mass, workspace);
        // `system_com` left every link's world pose in the workspace.
        workspace.corners.clear();
        for frame in humanoid.support() {
            let pose = workspace.poses[frame.link] * frame.link_from_frame;
            workspace.corners.push(pose.translation.vector.xy());
        }
        let hull = convex_hull(&workspace.corners);
        let (distance, _, _) = signed_distance(&workspace.corners, &hull, &com.xy());
        if distance + term.margin <= 0.0 {
            residual[row] = 0.0;
            if let Some(jacobian) = jacobian {
                for column in 0..n {
                    jacobian[column * stride + row] = 0.0;
                }
            }
            return;
        }
    }
    let com = system_com_jacobian_into(humanoid, qpos, term.object_mass, workspace, com_jacobian);
    let support = humanoid.support();
    let want_jacobian = jacobian.is_some();
    workspace.corners.clear();
    workspace.corner_columns.resize(2 * n * support.len(), 0.0);
    workspace.corner_jacobian.resize(6 * n, 0.0);
    // Sole points share few links: one link Jacobian per link, then v_p = v + ω × (p − o).
    let mut current: Option<(usize, Vector3<f64>)> = None;
    for (k, (frame, chain)) in support.iter().zip(humanoid.support_chains()).enumerate() {
        let link_pose = workspace.poses[frame.link];
        let p = (link_pose * frame.link_from_frame).translation.vector;
        workspace.corners.push(p.xy());
        if !want_jacobian {
            continue;
        }
        if current.map(|(link, _)| link) != Some(frame.link) {
            workspace.scratch.resize(
                chain.len().max(workspace.scratch.len()),
                Isometry3::identity(),
            );
            let origin = humanoid.kinematics.frame_jacobian_unchecked(
                qpos,
                &Frame {
                    link: frame.link,
                    link_from_frame: Isometry3::identity(),
                },
                chain,
                &mut workspace.scratch[..chain.len()],
                &dofs,
                &mut workspace.corner_jacobian,
            );
            current = Some((frame.link, origin.translation.vector));
        }
        let origin = current.map(|(_, o)| o).unwrap_or_default();
        let lever = p - origin;
        for column in 0..n {
            let j = &workspace.corner_jacobian[6 * column..6 * column + 6];
            let velocity =
                Vector3::new(j[0], j[1], j[2]) + Vector3::new(j[3], j[4], j[5]).cross(&lever);
            workspace.corner_columns[2 * (k * n + column)] = velocity.x;
            workspace.corner_columns[2 * (k * n + column) + 1] = velocity.y;
        }
    }
    let w = term.weight.sqrt();
    let corners = &workspace.corners;
    match term.mode {
        Balance::Off => {}
        Balance::Centre => {
            let count = corners.len() as f64;
            let centre = corners.iter().fold(Vector2::zeros(), |sum, c| sum + c) / count;
            residual[row] = w * (com.x - centre.x);
            residual[row + 1] = w * (com.y - centre.y);
            if let Some(jacobian) = jacobian {
                for column in 0..n {
                    for axis in 0..2 {
                        let mean = (0..corners.len())
                            .map(|k| workspace.corner_columns[2 * (k * n + column) + axis])
                            .sum::<f64>()
                            / count;
                        jacobian[column * stride + row + axis] =
                            w * (com_jacobian[3 * column + axis] - mean);
                    }
                }
            }
        }
        Balance::Inside => {
            let hull = convex_hull(corners);
            let (distance, normal, vertices) = signed_distance(corners, &hull, &com.xy());
            let value = distance + term.margin;
            residual[row] = w * value.max(0.0);
            if let Some(jacobian) = jacobian {
                for column in 0..n {
                    jacobian[column * stride + row] = if value > 0.0 {
                        let mut d =
                            Vector2::new(com_jacobian[3 * column], com_jacobian[3 * column + 1]);
                        for (k, weight) in vertices {
                            d -= weight
                                * Vector2::new(
                                    workspace.corner_columns[2 * (k * n + column)],
                                    workspace.corner_columns[2 * (k * n + column) + 1],
                                );
                        }
                        w * normal.dot(&d)
                    } else {
                        0.0
                    };
                }
            }
        }
    }
}

/// Validates sole corner frames for [`Humanoid::with_support`]: at least three, on known links.
pub fn check_support(kinematics: &Kinematics, corners: &[Frame]) -> Result<()> {
    if corners.len() < 3 {
        return Err(Error::invalid(
            "support",
            format!("need at least 3 sole corners, got {}", corners.len()),
        ));
    }
    for corner in corners {
        kinematics.check_frame(corner)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{all_dofs, g1, random_qpos, random_root_rotation, Lcg};
    use nalgebra::UnitQuaternion;

    fn random_pose(rng: &mut Lcg) -> Vec<f64> {
        let robot = g1();
        let mut qpos = random_qpos(&robot, rng, 0.6);
        let limits = robot.kinematics.joint_limits();
        for j in 0..12 {
            qpos[7 + j] = 0.5 * (limits[j].0 + limits[j].1)
                + 0.3 * (limits[j].1 - limits[j].0) * rng.range(-1.0, 1.0);
        }
        let q = random_root_rotation(rng, 0.3);
        qpos[..3].copy_from_slice(&[
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(0.5, 0.9),
        ]);
        Kinematics::set_root_rotation(&mut qpos, &q);
        qpos
    }

    #[test]
    fn com_jacobian_matches_central_differences() {
        let robot = g1();
        let mut rng = Lcg(41);
        let dofs = all_dofs(29);
        for _ in 0..5 {
            let qpos = random_pose(&mut rng);
            let (com, jacobian) = com_jacobian(&robot.kinematics, &qpos, &dofs).unwrap();
            let (direct, mass) = center_of_mass(&robot.kinematics, &qpos).unwrap();
            assert!(
                (com - direct).norm() < 1e-14
                    && (mass - robot.kinematics.total_mass()).abs() < 1e-12
            );
            let (roll, pitch, yaw) = Kinematics::root_pose(&qpos).rotation.euler_angles();
            let coordinates: Vec<f64> = qpos[..3]
                .iter()
                .copied()
                .chain([roll, pitch, yaw])
                .chain(qpos[7..].iter().copied())
                .collect();
            let make = |c: &[f64]| {
                let q = UnitQuaternion::from_euler_angles(c[3], c[4], c[5]);
                let mut out = vec![c[0], c[1], c[2], q.w, q.i, q.j, q.k];
                out.extend_from_slice(&c[6..]);
                out
            };
            let step = 1e-6;
            for column in 0..dofs.len() {
                let (mut plus, mut minus) = (coordinates.clone(), coordinates.clone());
                plus[column] += step;
                minus[column] -= step;
                let difference = (center_of_mass(&robot.kinematics, &make(&plus)).unwrap().0
                    - center_of_mass(&robot.kinematics, &make(&minus)).unwrap().0)
                    / (2.0 * step);
                for axis in 0..3 {
                    assert!(
                        (jacobian[3 * column + axis] - difference[axis]).abs() < 1e-8,
                        "{column} {axis}"
                    );
                }
            }
        }
    }

    /// Balance rows at reduced state `h` around `qpos_ref`.
    fn rows(
        robot: &Humanoid,
        qpos_ref: &[f64],
        h: &[f64],
        term: &BalanceTerm,
        jacobian: bool,
    ) -> (Vec<f64>, Vec<f64>) {
        let qpos = robot.qpos_from_state(qpos_ref, h).unwrap();
        let m = term.mode.rows();
        let n = robot.state_len();
        let mut residual = vec![0.0; m];
        let mut jac = vec![0.0; m * n];
        let mut workspace = ComWorkspace::default();
        let mut com = vec![0.0; 3 * n];
        balance_rows(
            robot,
            &qpos,
            term,
            &mut workspace,
            &mut com,
            &mut residual,
            jacobian.then_some(jac.as_mut_slice()),
            m,
            0,
        );
        (residual, jac)
    }

    #[test]
    fn balance_jacobians_match_central_differences() {
        let robot = g1();
        let mut rng = Lcg(77);
        let mut checked = [0usize; 2];
        for trial in 0..24 {
            let mut qpos_ref = random_qpos(&robot, &mut rng, 0.5);
            let q = random_root_rotation(&mut rng, 0.05);
            Kinematics::set_root_rotation(&mut qpos_ref, &q);
            qpos_ref[7 + 14] = rng.range(0.0, 0.5);
            let mode = if trial % 2 == 0 {
                Balance::Centre
            } else {
                Balance::Inside
            };
            let term = BalanceTerm {
                mode,
                weight: 50.0,
                margin: rng.range(0.0, 0.04),
                object_mass: rng.range(0.0, 12.0),
            };
            let h = robot.state_from_qpos(&qpos_ref).unwrap();
            let (residual, jacobian) = rows(&robot, &qpos_ref, &h, &term, true);
            if mode == Balance::Inside && residual[0] == 0.0 {
                continue;
            }
            checked[trial % 2] += 1;
            let m = mode.rows();
            let step = 1e-6;
            for column in 0..h.len() {
                let (mut plus, mut minus) = (h.clone(), h.clone());
                plus[column] += step;
                minus[column] -= step;
                let (rp, _) = rows(&robot, &qpos_ref, &plus, &term, false);
                let (rm, _) = rows(&robot, &qpos_ref, &minus, &term, false);
                for row in 0..m {
                    let difference = (rp[row] - rm[row]) / (2.0 * step);
                    assert!(
                        (jacobian[column * m + row] - difference).abs() < 1e-6,
                        "{mode:?} column {column} row {row}: {} vs {difference}",
                        jacobian[column * m + row]
                    );
                }
            }
        }
        assert!(checked[0] >= 5 && checked[1] >= 3, "{checked:?}");
    }

    #[test]
    fn held_mass_moves_the_com_toward_the_hands() {
        let robot = g1();
        let mut rng = Lcg(5);
        let qpos = random_qpos(&robot, &mut rng, 0.4);
        let n = robot.state_len();
        let (mut plain, mut held) = (vec![0.0; 3 * n], vec![0.0; 3 * n]);
        let mut workspace = ComWorkspace::default();
        let c0 = system_com_jacobian_into(&robot, &qpos, 0.0, &mut workspace, &mut plain);
        let c1 = system_com_jacobian_into(&robot, &qpos, 5.0, &mut workspace, &mut held);
        let hands = robot.hand_poses_unchecked(&qpos);
        let object = 0.5 * (hands[0].translation.vector + hands[1].translation.vector);
        let total = robot.kinematics.total_mass();
        assert!((c1 - (total * c0 + 5.0 * object) / (total + 5.0)).norm() < 1e-14);
    }

    #[test]
    fn hull_and_signed_distance_closed_forms() {
        let square: Vec<Vector2<f64>> = [
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
            (0.5, 0.0),
        ]
        .iter()
        .map(|&(x, y)| Vector2::new(x, y))
        .collect();
        let hull = convex_hull(&square);
        assert_eq!(hull, vec![0, 1, 2, 3]);
        let (d, n, _) = signed_distance(&square, &hull, &Vector2::new(0.5, 0.2));
        assert!((d + 0.2).abs() < 1e-15 && (n - Vector2::new(0.0, -1.0)).norm() < 1e-15);
        let (d, _, w) = signed_distance(&square, &hull, &Vector2::new(2.0, 2.0));
        assert!((d - 2f64.sqrt()).abs() < 1e-15);
        assert!(w.iter().any(|&(k, weight)| k == 2 && weight == 1.0));
        let (d, _, _) = signed_distance(&square, &hull, &Vector2::new(1.5, 0.5));
        assert!((d - 0.5).abs() < 1e-15);
    }
}
