//! genhoi core: everything numeric of the GenHOI pipeline, with no Python in it.
//!
//! - [`kinematics`]: URDF tree, forward kinematics, frame Jacobians of a floating-base humanoid.
//! - [`reduced`]: the paper's reduced terminal state `[x, y, z, yaw, waist_pitch, q_L, q_R]`
//!   and the two-hand [`Humanoid`] model built on it.
//! - [`so3`], [`lm`], [`ik`]: SO(3) log map, the bounded Levenberg–Marquardt solver and
//!   multi-frame IK on it.
//! - [`terminal`], [`smoothing`], [`retarget`]: the paper's terminal problem (Sec. III-C),
//!   quintic tail smoothing (Appendix C) and object-frame re-targeting.
//! - [`resolve`], [`contact_lock`]: the online terminal re-solve at the walk → stance handover
//!   and the contact-locked reference after the key frame (issue 11).
//! - [`qp_assembly`]: the dense matrices of the stance controller's inverse-dynamics QP.
//! - [`stance_rows`]: the per-step task rows of that QP from MuJoCo's quantities.
//! - [`com`]: centre of mass (+ a held point mass), its Jacobian and the static-balance residual.
//! - [`mesh`]: triangle-mesh queries on parry (closest point, first/last/all ray hits,
//!   containment, signed distance), single and batched, mesh or world frame.
//!
//! Conventions: SI units; `qpos` is MuJoCo's layout (root position, root quaternion wxyz,
//! joints in model order); Jacobians are world-frame, rows `[linear; angular]`.

pub mod com;
pub mod contact_lock;
pub mod error;
pub mod g1;
pub mod ik;
pub mod kinematics;
pub mod lm;
pub mod mesh;
pub mod qp_assembly;
pub mod reduced;
pub mod resolve;
pub mod retarget;
pub mod smoothing;
pub mod so3;
pub mod stance_rows;
pub mod terminal;
#[cfg(test)]
mod test_support;

pub use error::{Error, Result};
pub use ik::{IkSettings, IkSolution, IkTarget};
pub use kinematics::{Dof, Frame, Kinematics};
pub use lm::{ConvergenceReason, LmOptions, Status};
pub use mesh::{ClosestPoint, Mesh, RayEnd, RayHit, Topology, Winding};
pub use reduced::{Hand, HandJacobians, Humanoid, ReducedState};
pub use retarget::{Retargeted, TerminalConstraints};
pub use terminal::{Reach, TerminalParams, TerminalResult};
