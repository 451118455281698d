//! Floating-base kinematics of a URDF tree: forward kinematics of every link, poses of
//! frames fixed to links, and their world-frame Jacobians with respect to any subset of
//! degrees of freedom.
//!
//! `qpos` layout (MuJoCo's): `[x, y, z, qw, qx, qy, qz, q_1 … q_n]` with the joints in the
//! order given at construction. The root link's frame is the floating base.
//! Jacobian rows are `[v; ω]` in the world frame: the linear velocity of the frame origin
//! and the angular velocity, as MuJoCo's `mj_jac` reports them.

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::error::{check_finite, Error, Result};

/// Number of root coordinates in `qpos` (position 3 + quaternion 4).
pub const ROOT_COORDINATES: usize = 7;

/// How a link moves relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    /// Rigidly attached (URDF `fixed`, or a movable joint not in the model's joint list).
    Fixed,
    /// Rotation about a unit axis in the joint frame; `index` into the joint vector.
    Revolute {
        axis: Unit<Vector3<f64>>,
        index: usize,
    },
    /// Translation along a unit axis in the joint frame.
    Prismatic {
        axis: Unit<Vector3<f64>>,
        index: usize,
    },
}

/// One link in topological order (a parent always precedes its children).
#[derive(Debug, Clone)]
struct Link {
    name: String,
    parent: Option<usize>,
    /// Joint origin: parent link frame → joint frame at zero joint value.
    origin: Isometry3<f64>,
    motion: Motion,
    /// URDF `<inertial>`: mass (kg) and centre of mass in the link frame (m); zero without one.
    mass: f64,
    center_of_mass: Vector3<f64>,
}

/// A degree of freedom a Jacobian column can be taken with respect to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dof {
    /// Root translation along world x.
    RootX,
    /// Root translation along world y.
    RootY,
    /// Root translation along world z.
    RootZ,
    /// ZYX-Euler roll of the root (rotation about the root's yawed-and-pitched x axis).
    RootRoll,
    /// ZYX-Euler pitch of the root (rotation about the yawed y axis).
    RootPitch,
    /// ZYX-Euler yaw of the root (rotation about world z).
    RootYaw,
    /// A joint, by its index in the model's joint order.
    Joint(usize),
}

/// A frame rigidly attached to a link: `world_from_frame = world_from_link * link_from_frame`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Link index (see [`Kinematics::link_index`]).
    pub link: usize,
    /// Fixed offset from the link frame.
    pub link_from_frame: Isometry3<f64>,
}

/// Kinematic model of a floating-base tree read from a URDF.
#[derive(Debug, Clone)]
pub struct Kinematics {
    links: Vec<Link>,
    joint_names: Vec<String>,
    /// `(lower, upper)` per joint, rad or m; infinite for continuous joints.
    joint_limits: Vec<(f64, f64)>,
    /// For each joint, the index of the link it moves.
    joint_links: Vec<usize>,
}

fn isometry_from_pose(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let rotation = UnitQuaternion::from_euler_angles(pose.rpy[0], pose.rpy[1], pose.rpy[2]);
    Isometry3::from_parts(
        Translation3::new(pose.xyz[0], pose.xyz[1], pose.xyz[2]),
        rotation,
    )
}

impl Kinematics {
    /// Reads a URDF document. `joint_names` fixes the joint order of `qpos`; movable URDF
    /// joints not listed are held at zero. Every listed joint must be revolute, continuous
    /// or prismatic.
    pub fn from_urdf_str(urdf: &str, joint_names: &[String]) -> Result<Self> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|error| Error::Urdf {
            reason: error.to_string(),
        })?;
        Self::from_urdf_robot(&robot, joint_names)
    }

    fn from_urdf_robot(robot: &urdf_rs::Robot, joint_names: &[String]) -> Result<Self> {
        if robot.links.is_empty() {
            return Err(Error::Urdf {
                reason: "the robot has no links".into(),
            });
        }
        let mut parent_joint: std::collections::HashMap<&str, &urdf_rs::Joint> =
            std::collections::HashMap::new();
        for joint in &robot.joints {
            if parent_joint
                .insert(joint.child.link.as_str(), joint)
                .is_some()
            {
                return Err(Error::Urdf {
                    reason: format!("link '{}' has two parent joints", joint.child.link),
                });
            }
        }
        let link_names: std::collections::HashSet<&str> =
            robot.links.iter().map(|l| l.name.as_str()).collect();
        for joint in &robot.joints {
            for end in [&joint.parent.link, &joint.child.link] {
                if !link_names.contains(end.as_str()) {
                    return Err(Error::Urdf {
                        reason: format!("joint '{}' names unknown link '{}'", joint.name, end),
                    });
                }
            }
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !parent_joint.contains_key(n))
            .collect();
        if roots.len() != 1 {
            return Err(Error::Urdf {
                reason: format!("expected one root link, found {}: {:?}", roots.len(), roots),
            });
        }
        let joint_index = |name: &str| joint_names.iter().position(|n| n == name);
        for (i, name) in joint_names.iter().enumerate() {
            if joint_names[..i].contains(name) {
                return Err(Error::invalid(
                    "joint_names",
                    format!("'{name}' is listed twice"),
                ));
            }
            if !robot.joints.iter().any(|j| &j.name == name) {
                return Err(Error::UnknownName {
                    kind: "joint",
                    name: name.clone(),
                });
            }
        }

        let inertials: std::collections::HashMap<&str, (f64, Vector3<f64>)> = robot
            .links
            .iter()
            .map(|l| {
                let origin = &l.inertial.origin.xyz;
                (
                    l.name.as_str(),
                    (
                        l.inertial.mass.value,
                        Vector3::new(origin[0], origin[1], origin[2]),
                    ),
                )
            })
            .collect();
        for (name, (mass, center)) in &inertials {
            if !(mass.is_finite() && *mass >= 0.0 && center.iter().all(|v| v.is_finite())) {
                return Err(Error::Urdf {
                    reason: format!("link '{name}' has an invalid inertial (mass {mass})"),
                });
            }
        }
        let inertial = |name: &str| {
            inertials
                .get(name)
                .copied()
                .unwrap_or((0.0, Vector3::zeros()))
        };
        // Breadth-first from the root: parents precede children.
        let (root_mass, root_center) = inertial(roots[0]);
        let mut links: Vec<Link> = vec![Link {
            name: roots[0].to_owned(),
            parent: None,
            origin: Isometry3::identity(),
            motion: Motion::Fixed,
            mass: root_mass,
            center_of_mass: root_center,
        }];
        let mut joint_links = vec![usize::MAX; joint_names.len()];
        let mut joint_limits = vec![(f64::NEG_INFINITY, f64::INFINITY); joint_names.len()];
        let mut cursor = 0;
        while cursor < links.len() {
            let parent_name = links[cursor].name.clone();
            for joint in robot.joints.iter().filter(|j| j.parent.link == parent_name) {
                let axis = Vector3::new(joint.axis.xyz[0], joint.axis.xyz[1], joint.axis.xyz[2]);
                let motion = match (joint_index(&joint.name), &joint.joint_type) {
                    (None, _) | (_, urdf_rs::JointType::Fixed) => Motion::Fixed,
                    (Some(index), kind) => {
                        let axis = Unit::try_new(axis, 1e-12).ok_or_else(|| Error::Urdf {
                            reason: format!("joint '{}' has a zero axis", joint.name),
                        })?;
                        joint_links[index] = links.len();
                        match kind {
                            urdf_rs::JointType::Revolute => {
                                joint_limits[index] = (joint.limit.lower, joint.limit.upper);
                                Motion::Revolute { axis, index }
                            }
                            urdf_rs::JointType::Continuous => Motion::Revolute { axis, index },
                            urdf_rs::JointType::Prismatic => {
                                joint_limits[index] = (joint.limit.lower, joint.limit.upper);
                                Motion::Prismatic { axis, index }
                            }
                            other => {
                                return Err(Error::Urdf {
                                    reason: format!(
                                        "joint '{}' is {:?}; only revolute, continuous and prismatic joints can be driven",
                                        joint.name, other
                                    ),
                                })
                            }
                        }
                    }
                };
                let (mass, center_of_mass) = inertial(&joint.child.link);
                links.push(Link {
                    name: joint.child.link.clone(),
                    parent: Some(cursor),
                    origin: isometry_from_pose(&joint.origin),
                    motion,
                    mass,
                    center_of_mass,
                });
            }
            cursor += 1;
        }
        if links.len() != robot.links.len() {
            return Err(Error::Urdf {
                reason: format!(
                    "{} of {} links are not reachable from the root (a cycle?)",
                    robot.links.len() - links.len(),
                    robot.links.len()
                ),
            });
        }
        Ok(Self {
            links,
            joint_names: joint_names.to_vec(),
            joint_limits,
            joint_links,
        })
    }

    /// Number of driven joints.
    pub fn joint_count(&self) -> usize {
        self.joint_names.len()
    }

    /// Length of a full configuration vector (7 + joints).
    pub fn qpos_len(&self) -> usize {
        ROOT_COORDINATES + self.joint_names.len()
    }

    /// Joint names in `qpos` order.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// `(lower, upper)` per joint.
    pub fn joint_limits(&self) -> &[(f64, f64)] {
        &self.joint_limits
    }

    /// Link names in the model's topological order (root first).
    pub fn link_names(&self) -> impl Iterator<Item = &str> {
        self.links.iter().map(|l| l.name.as_str())
    }

    /// Number of links.
    pub fn link_count(&self) -> usize {
        self.links.len()
    }

    /// Mass of a link (kg, URDF `<inertial>`; 0 without one). Panics on an index out of range.
    pub fn link_mass(&self, link: usize) -> f64 {
        self.links[link].mass
    }

    /// Centre of mass of a link in its own frame (m, URDF `<inertial><origin>`).
    pub fn link_center_of_mass(&self, link: usize) -> Vector3<f64> {
        self.links[link].center_of_mass
    }

    /// Parent link index (`None` for the root). Parents precede children in index order.
    pub fn link_parent(&self, link: usize) -> Option<usize> {
        self.links[link].parent
    }

    /// Total mass of the model (kg).
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.mass).sum()
    }

    /// World linear-velocity Jacobian column of `dof` for a world point `p` moved by it (root
    /// DoFs move every link; a joint moves its subtree: the caller decides that `p` is in it),
    /// from the link poses of [`Self::forward_kinematics_into`]. Root rotations are ZYX Euler,
    /// as in [`Self::frame_jacobian_unchecked`].
    pub(crate) fn point_column(
        &self,
        poses: &[Isometry3<f64>],
        dof: Dof,
        p: &Vector3<f64>,
    ) -> Vector3<f64> {
        let root = &poses[0];
        let root_p = root.translation.vector;
        let (yaw_axis, pitch_axis, roll_axis) = Self::euler_axes(root);
        match dof {
            Dof::RootX => Vector3::x(),
            Dof::RootY => Vector3::y(),
            Dof::RootZ => Vector3::z(),
            Dof::RootYaw => yaw_axis.cross(&(p - root_p)),
            Dof::RootPitch => pitch_axis.cross(&(p - root_p)),
            Dof::RootRoll => roll_axis.cross(&(p - root_p)),
            Dof::Joint(index) => {
                let link = self.joint_links[index];
                let frame = &poses[link];
                match self.links[link].motion {
                    Motion::Revolute { axis, .. } => {
                        (frame.rotation * axis.into_inner()).cross(&(p - frame.translation.vector))
                    }
                    Motion::Prismatic { axis, .. } => frame.rotation * axis.into_inner(),
                    Motion::Fixed => Vector3::zeros(),
                }
            }
        }
    }

    /// The link a joint moves (its child link).
    pub fn joint_link(&self, joint: usize) -> usize {
        self.joint_links[joint]
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Result<usize> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| Error::UnknownName {
                kind: "link",
                name: name.to_owned(),
            })
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Result<usize> {
        self.joint_names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| Error::UnknownName {
                kind: "joint",
                name: name.to_owned(),
            })
    }

    /// Checks the length and finiteness of `qpos` and that its quaternion is a unit one
    /// (to 1e-6; the quaternion is normalised before use).
    pub fn check_qpos(&self, input: &str, qpos: &[f64]) -> Result<()> {
        if qpos.len() != self.qpos_len() {
            return Err(Error::shape(
                input,
                format!(
                    "{} values (7 root + {} joints)",
                    self.qpos_len(),
                    self.joint_count()
                ),
                format!("{}", qpos.len()),
            ));
        }
        check_finite(input, qpos)?;
        let norm = qpos[3..7].iter().map(|v| v * v).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(Error::invalid(
                input,
                format!("root quaternion (wxyz) has norm {norm:.9}, expected 1"),
            ));
        }
        Ok(())
    }

    /// [`Self::check_qpos`] for frame `t` of a trajectory; the error names `qpos[t]`.
    pub fn check_qpos_row(&self, t: usize, row: &[f64]) -> Result<()> {
        self.check_qpos("qpos", row).map_err(|error| match error {
            Error::Shape {
                expected, actual, ..
            } => Error::Shape {
                input: format!("qpos[{t}]"),
                expected,
                actual,
            },
            Error::NonFinite { index, .. } => Error::NonFinite {
                input: format!("qpos[{t}]"),
                index,
            },
            Error::InvalidValue { reason, .. } => Error::InvalidValue {
                input: format!("qpos[{t}]"),
                reason,
            },
            other => other,
        })
    }

    /// Checks that the flat trajectory `input` holds `T × qpos_len` values with `T ≥ 1` and that
    /// `key_frame` is one of its frames; returns `T`. The rows themselves are checked by
    /// [`Self::check_trajectory_rows`].
    pub fn trajectory_frames(
        &self,
        input: &str,
        qpos_traj: &[f64],
        key_frame: usize,
    ) -> Result<usize> {
        let width = self.qpos_len();
        if qpos_traj.is_empty() || qpos_traj.len() % width != 0 {
            return Err(Error::shape(
                input,
                format!("(T, {width}) with T >= 1"),
                format!("{} values", qpos_traj.len()),
            ));
        }
        let frames = qpos_traj.len() / width;
        if key_frame >= frames {
            return Err(Error::invalid(
                "key_frame",
                format!("{key_frame} is not a frame of a {frames}-frame trajectory"),
            ));
        }
        Ok(frames)
    }

    /// [`Self::check_qpos`] for every frame `t` of the flat trajectory `input`, naming `input[t]`.
    pub fn check_trajectory_rows(&self, input: &str, qpos_traj: &[f64]) -> Result<()> {
        for (t, row) in qpos_traj.chunks_exact(self.qpos_len()).enumerate() {
            self.check_qpos(&format!("{input}[{t}]"), row)?;
        }
        Ok(())
    }

    /// World pose of the root from `qpos` (quaternion renormalised).
    pub fn root_pose(qpos: &[f64]) -> Isometry3<f64> {
        let rotation = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            qpos[3], qpos[4], qpos[5], qpos[6],
        ));
        Isometry3::from_parts(Translation3::new(qpos[0], qpos[1], qpos[2]), rotation)
    }

    /// Writes the root orientation `rotation` into `qpos[3..7]` (wxyz, the order
    /// [`Kinematics::root_pose`] reads).
    pub fn set_root_rotation(qpos: &mut [f64], rotation: &UnitQuaternion<f64>) {
        qpos[3] = rotation.w;
        qpos[4] = rotation.i;
        qpos[5] = rotation.j;
        qpos[6] = rotation.k;
    }

    #[inline]
    fn local(&self, link: &Link, joints: &[f64]) -> Isometry3<f64> {
        match link.motion {
            Motion::Fixed => link.origin,
            Motion::Revolute { axis, index } => {
                link.origin * UnitQuaternion::from_axis_angle(&axis, joints[index])
            }
            Motion::Prismatic { axis, index } => {
                link.origin * Translation3::from(axis.into_inner() * joints[index])
            }
        }
    }

    /// World poses of every link into `out` (length [`Self::link_count`]). `qpos` is not
    /// validated: call [`Self::check_qpos`] first on untrusted input.
    pub fn forward_kinematics_into(&self, qpos: &[f64], out: &mut [Isometry3<f64>]) {
        let joints = &qpos[ROOT_COORDINATES..];
        for (i, link) in self.links.iter().enumerate() {
            out[i] = match link.parent {
                None => Self::root_pose(qpos),
                Some(parent) => out[parent] * self.local(link, joints),
            };
        }
    }

    /// World poses of every link, validated.
    pub fn forward_kinematics(&self, qpos: &[f64]) -> Result<Vec<Isometry3<f64>>> {
        self.check_qpos("qpos", qpos)?;
        let mut out = vec![Isometry3::identity(); self.links.len()];
        self.forward_kinematics_into(qpos, &mut out);
        Ok(out)
    }

    /// Forward kinematics of a whole trajectory, `qpos` flattened `(T, qpos_len)`; returns
    /// `(T, links)` poses flattened. Frames are computed in parallel for long trajectories.
    pub fn forward_kinematics_batch(&self, qpos: &[f64]) -> Result<Vec<Isometry3<f64>>> {
        let width = self.qpos_len();
        if qpos.len() % width != 0 {
            return Err(Error::shape(
                "qpos",
                format!("(T, {width})"),
                format!("{} values", qpos.len()),
            ));
        }
        for (t, row) in qpos.chunks_exact(width).enumerate() {
            self.check_qpos_row(t, row)?;
        }
        let n = self.links.len();
        let mut out = vec![Isometry3::identity(); qpos.len() / width * n];
        let work = |(row, poses): (&[f64], &mut [Isometry3<f64>])| {
            self.forward_kinematics_into(row, poses)
        };
        if qpos.len() / width >= PARALLEL_MIN_FRAMES {
            qpos.par_chunks_exact(width)
                .zip(out.par_chunks_exact_mut(n))
                .for_each(work);
        } else {
            qpos.chunks_exact(width)
                .zip(out.chunks_exact_mut(n))
                .for_each(work);
        }
        Ok(out)
    }

    /// Indices of the links from the root to `link`, root first.
    pub fn chain(&self, link: usize) -> Vec<usize> {
        let mut chain = vec![link];
        let mut cursor = link;
        while let Some(parent) = self.links[cursor].parent {
            chain.push(parent);
            cursor = parent;
        }
        chain.reverse();
        chain
    }

    /// World poses of the links of `chain` (as given by [`Self::chain`]) into `poses`
    /// (indexed like the chain). Unvalidated.
    pub fn chain_poses_into(&self, qpos: &[f64], chain: &[usize], poses: &mut [Isometry3<f64>]) {
        let joints = &qpos[ROOT_COORDINATES..];
        for (k, &link) in chain.iter().enumerate() {
            poses[k] = if k == 0 {
                Self::root_pose(qpos)
            } else {
                poses[k - 1] * self.local(&self.links[link], joints)
            };
        }
    }

    /// World pose of `frame`. Unvalidated.
    pub fn frame_pose_unchecked(&self, qpos: &[f64], frame: &Frame) -> Isometry3<f64> {
        let joints = &qpos[ROOT_COORDINATES..];
        let mut pose = frame.link_from_frame;
        let mut cursor = frame.link;
        loop {
            let link = &self.links[cursor];
            match link.parent {
                Some(parent) => {
                    pose = self.local(link, joints) * pose;
                    cursor = parent;
                }
                None => return Self::root_pose(qpos) * pose,
            }
        }
    }

    /// World pose of `frame`, validated.
    pub fn frame_pose(&self, qpos: &[f64], frame: &Frame) -> Result<Isometry3<f64>> {
        self.check_qpos("qpos", qpos)?;
        self.check_frame(frame)?;
        Ok(self.frame_pose_unchecked(qpos, frame))
    }

    /// Fails if the frame's link index is out of range.
    pub fn check_frame(&self, frame: &Frame) -> Result<()> {
        if frame.link >= self.links.len() {
            return Err(Error::invalid(
                "frame",
                format!(
                    "link index {} out of range ({} links)",
                    frame.link,
                    self.links.len()
                ),
            ));
        }
        Ok(())
    }

    /// Fails if a [`Dof::Joint`] index is out of range.
    pub fn check_dofs(&self, dofs: &[Dof]) -> Result<()> {
        for dof in dofs {
            if let Dof::Joint(index) = dof {
                if *index >= self.joint_count() {
                    return Err(Error::invalid(
                        "dofs",
                        format!(
                            "joint index {index} out of range ({} joints)",
                            self.joint_count()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// World pose of `frame` and its Jacobian `(6, dofs.len())`, column-major into
    /// `jacobian` (rows `[v; ω]`, world frame). Unvalidated; `chain` is
    /// `self.chain(frame.link)` and `scratch` has its length.
    ///
    /// Root rotation DoFs follow the ZYX-Euler parametrisation `R = Rz(yaw) Ry(pitch) Rx(roll)`:
    /// yaw turns about world z, pitch about `Rz(yaw) ŷ`, roll about `Rz(yaw) Ry(pitch) x̂`.
    pub fn frame_jacobian_unchecked(
        &self,
        qpos: &[f64],
        frame: &Frame,
        chain: &[usize],
        scratch: &mut [Isometry3<f64>],
        dofs: &[Dof],
        jacobian: &mut [f64],
    ) -> Isometry3<f64> {
        self.chain_poses_into(qpos, chain, scratch);
        let pose = scratch[chain.len() - 1] * frame.link_from_frame;
        let p = pose.translation.vector;
        let root = &scratch[0];
        let root_p = root.translation.vector;
        let (yaw_axis, pitch_axis, roll_axis) = Self::euler_axes(root);
        for (column, dof) in dofs.iter().enumerate() {
            let out = &mut jacobian[6 * column..6 * column + 6];
            let (linear, angular) = match *dof {
                Dof::RootX => (Vector3::x(), Vector3::zeros()),
                Dof::RootY => (Vector3::y(), Vector3::zeros()),
                Dof::RootZ => (Vector3::z(), Vector3::zeros()),
                Dof::RootYaw => (yaw_axis.cross(&(p - root_p)), yaw_axis),
                Dof::RootPitch => (pitch_axis.cross(&(p - root_p)), pitch_axis),
                Dof::RootRoll => (roll_axis.cross(&(p - root_p)), roll_axis),
                Dof::Joint(index) => {
                    let link = self.joint_links[index];
                    match chain.iter().position(|&l| l == link) {
                        None => (Vector3::zeros(), Vector3::zeros()),
                        Some(k) => {
                            let joint_frame = &scratch[k];
                            match self.links[link].motion {
                                Motion::Revolute { axis, .. } => {
                                    let a = joint_frame.rotation * axis.into_inner();
                                    (a.cross(&(p - joint_frame.translation.vector)), a)
                                }
                                Motion::Prismatic { axis, .. } => {
                                    (joint_frame.rotation * axis.into_inner(), Vector3::zeros())
                                }
                                Motion::Fixed => (Vector3::zeros(), Vector3::zeros()),
                            }
                        }
                    }
                }
            };
            out[..3].copy_from_slice(linear.as_slice());
            out[3..].copy_from_slice(angular.as_slice());
        }
        pose
    }

    /// World axes of the ZYX-Euler root rotation: (yaw, pitch, roll) axes.
    fn euler_axes(root: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (_, _, yaw) = root.rotation.euler_angles();
        let rz = Matrix3::new(
            yaw.cos(),
            -yaw.sin(),
            0.0,
            yaw.sin(),
            yaw.cos(),
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let pitch_axis = rz * Vector3::y();
        // Rx(roll) leaves x̂ fixed, so the roll axis is the root's own x axis.
        let roll_axis = root.rotation * Vector3::x();
        (Vector3::z(), pitch_axis, roll_axis)
    }

    /// World pose of `frame` and its Jacobian `(6, dofs.len())` column-major, validated.
    pub fn frame_jacobian(
        &self,
        qpos: &[f64],
        frame: &Frame,
        dofs: &[Dof],
    ) -> Result<(Isometry3<f64>, Vec<f64>)> {
        self.check_qpos("qpos", qpos)?;
        self.check_frame(frame)?;
        self.check_dofs(dofs)?;
        let chain = self.chain(frame.link);
        let mut scratch = vec![Isometry3::identity(); chain.len()];
        let mut jacobian = vec![0.0; 6 * dofs.len()];
        let pose =
            self.frame_jacobian_unchecked(qpos, frame, &chain, &mut scratch, dofs, &mut jacobian);
        Ok((pose, jacobian))
    }
}

/// Trajectories at least this long are processed on the rayon pool.
pub const PARALLEL_MIN_FRAMES: usize = 64;

#[cfg(test)]
mod tests {
    use super::*;

    const TOY: &str = r#"<robot name="toy">
      <link name="base"/><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
        <origin xyz="0 0 0.5" rpy="0.1 0.2 0.3"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
        <origin xyz="0.3 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.2" effort="1" velocity="1"/></joint>
      <joint name="j3" type="continuous"><parent link="b"/><child link="c"/>
        <origin xyz="0 0.1 0" rpy="0 0 1.0"/><axis xyz="0 0 1"/></joint>
    </robot>"#;

    fn toy() -> Kinematics {
        let names: Vec<String> = ["j1", "j2", "j3"].iter().map(|s| s.to_string()).collect();
        Kinematics::from_urdf_str(TOY, &names).expect("toy parses")
    }

    fn qpos_from_euler(
        position: [f64; 3],
        roll: f64,
        pitch: f64,
        yaw: f64,
        joints: &[f64],
    ) -> Vec<f64> {
        let q = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
        let mut qpos = vec![position[0], position[1], position[2], q.w, q.i, q.j, q.k];
        qpos.extend_from_slice(joints);
        qpos
    }

    #[test]
    fn jacobian_matches_central_differences_for_every_dof() {
        let model = toy();
        let frame = Frame {
            link: model.link_index("c").unwrap(),
            link_from_frame: Isometry3::translation(0.05, -0.02, 0.1),
        };
        let dofs = crate::test_support::all_dofs(3);
        let coordinates = [0.1, -0.2, 0.3, 0.2, -0.3, 0.4, 0.5, 0.1, -0.7];
        let make = |c: &[f64]| qpos_from_euler([c[0], c[1], c[2]], c[3], c[4], c[5], &c[6..]);
        let (_, jacobian) = model
            .frame_jacobian(&make(&coordinates), &frame, &dofs)
            .unwrap();
        let step = 1e-6;
        for (column, _) in dofs.iter().enumerate() {
            let mut plus = coordinates;
            let mut minus = coordinates;
            plus[column] += step;
            minus[column] -= step;
            let p = model.frame_pose(&make(&plus), &frame).unwrap();
            let m = model.frame_pose(&make(&minus), &frame).unwrap();
            let linear = (p.translation.vector - m.translation.vector) / (2.0 * step);
            let angular = (p.rotation * m.rotation.inverse()).scaled_axis() / (2.0 * step);
            for row in 0..3 {
                assert!(
                    (jacobian[6 * column + row] - linear[row]).abs() < 1e-7,
                    "linear {column} {row}"
                );
                assert!(
                    (jacobian[6 * column + 3 + row] - angular[row]).abs() < 1e-7,
                    "angular {column} {row}"
                );
            }
        }
    }

    #[test]
    fn forward_kinematics_closed_form() {
        let model = toy();
        let qpos = qpos_from_euler([0.0; 3], 0.0, 0.0, 0.0, &[0.0, 0.15, 0.0]);
        let poses = model.forward_kinematics(&qpos).unwrap();
        let a = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let expected_b = Vector3::new(0.0, 0.0, 0.5) + a * Vector3::new(0.45, 0.0, 0.0);
        assert!(
            (poses[model.link_index("b").unwrap()].translation.vector - expected_b).norm() < 1e-14
        );
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let model = toy();
        assert!(matches!(
            model.forward_kinematics(&[0.0; 5]),
            Err(Error::Shape { .. })
        ));
        let mut qpos = qpos_from_euler([0.0; 3], 0.0, 0.0, 0.0, &[0.0; 3]);
        qpos[8] = f64::NAN;
        assert!(matches!(
            model.forward_kinematics(&qpos),
            Err(Error::NonFinite { index: 8, .. })
        ));
        assert!(matches!(
            Kinematics::from_urdf_str("<robot", &[]),
            Err(Error::Urdf { .. })
        ));
        let names = vec!["nope".to_string()];
        assert!(matches!(
            Kinematics::from_urdf_str(TOY, &names),
            Err(Error::UnknownName { .. })
        ));
        let frame = Frame {
            link: 99,
            link_from_frame: Isometry3::identity(),
        };
        let qpos = qpos_from_euler([0.0; 3], 0.0, 0.0, 0.0, &[0.0; 3]);
        assert!(model.frame_pose(&qpos, &frame).is_err());
        assert!(model
            .frame_jacobian(
                &qpos,
                &Frame {
                    link: 0,
                    link_from_frame: Isometry3::identity()
                },
                &[Dof::Joint(7)]
            )
            .is_err());
    }
}
