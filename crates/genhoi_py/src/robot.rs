//! Binding of the core's `Humanoid` (kinematics + hand frames + reduced state).

use genhoi_core::kinematics::Frame;
use genhoi_core::{Kinematics, ReducedState};
use nalgebra::Isometry3;
use numpy::ndarray::{Array1, Array2, Array3, Array4, Axis};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayDyn, PyReadonlyArray2, PyReadonlyArray3,
    PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::convert::{
    expect_last_dim, pose_pair_array, pose_pairs_array, read_matrix, to_vec, with_slice,
    write_matrix,
};
use crate::errors::{IntoPyResult, ShapeError};

/// Floating-base humanoid kinematics with two hand contact frames (see `genhoi.Robot`).
#[pyclass(module = "genhoi._core", frozen)]
pub struct Humanoid {
    pub inner: genhoi_core::Humanoid,
}

fn joint_indices(kinematics: &Kinematics, names: &[String]) -> PyResult<Vec<usize>> {
    names
        .iter()
        .map(|n| kinematics.joint_index(n).py())
        .collect()
}

#[pymethods]
impl Humanoid {
    /// Builds the model from URDF text. Offsets are 4×4 `link_from_frame` matrices.
    #[new]
    #[pyo3(signature = (urdf, joint_names, left_hand_link, left_link_from_frame, right_hand_link, right_link_from_frame, waist_pitch_joint, left_arm_joints, right_arm_joints, support_links=None, support_offsets=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        urdf: &str,
        joint_names: Vec<String>,
        left_hand_link: &str,
        left_link_from_frame: PyReadonlyArray2<'_, f64>,
        right_hand_link: &str,
        right_link_from_frame: PyReadonlyArray2<'_, f64>,
        waist_pitch_joint: &str,
        left_arm_joints: Vec<String>,
        right_arm_joints: Vec<String>,
        support_links: Option<Vec<String>>,
        support_offsets: Option<PyReadonlyArray3<'_, f64>>,
    ) -> PyResult<Self> {
        let kinematics = Kinematics::from_urdf_str(urdf, &joint_names).py()?;
        let hands = [
            Frame {
                link: kinematics.link_index(left_hand_link).py()?,
                link_from_frame: read_matrix(
                    "left_link_from_frame",
                    left_link_from_frame.as_array(),
                )?,
            },
            Frame {
                link: kinematics.link_index(right_hand_link).py()?,
                link_from_frame: read_matrix(
                    "right_link_from_frame",
                    right_link_from_frame.as_array(),
                )?,
            },
        ];
        let reduced = ReducedState {
            waist_pitch: kinematics.joint_index(waist_pitch_joint).py()?,
            left_arm: joint_indices(&kinematics, &left_arm_joints)?,
            right_arm: joint_indices(&kinematics, &right_arm_joints)?,
        };
        let support = match (support_links, support_offsets) {
            (None, None) => Vec::new(),
            (Some(links), Some(offsets)) => {
                let offsets = offsets.as_array();
                if offsets.shape() != [links.len(), 4, 4] {
                    return Err(ShapeError::new_err(format!(
                        "support_offsets: expected ({}, 4, 4), got {:?}",
                        links.len(),
                        offsets.shape()
                    )));
                }
                links
                    .iter()
                    .enumerate()
                    .map(|(k, link)| {
                        Ok(Frame {
                            link: kinematics.link_index(link).py()?,
                            link_from_frame: read_matrix(
                                &format!("support_offsets[{k}]"),
                                offsets.index_axis(Axis(0), k),
                            )?,
                        })
                    })
                    .collect::<PyResult<Vec<Frame>>>()?
            }
            _ => {
                return Err(crate::errors::InvalidInputError::new_err(
                    "support_links and support_offsets: give both or neither",
                ))
            }
        };
        let humanoid = genhoi_core::Humanoid::new(kinematics, hands, reduced).py()?;
        let humanoid = if support.is_empty() {
            humanoid
        } else {
            humanoid.with_support(support).py()?
        };
        Ok(Self { inner: humanoid })
    }

    /// Joint names in `qpos` order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner.kinematics.joint_names().to_vec()
    }

    /// Link names, root first (topological order).
    #[getter]
    fn link_names(&self) -> Vec<String> {
        self.inner
            .kinematics
            .link_names()
            .map(str::to_owned)
            .collect()
    }

    /// `(n_joints, 2)` lower/upper limits (rad or m; ±inf for continuous joints).
    #[getter]
    fn joint_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let limits = self.inner.kinematics.joint_limits();
        let mut out = Array2::<f64>::zeros((limits.len(), 2));
        for (k, (lower, upper)) in limits.iter().enumerate() {
            out[[k, 0]] = *lower;
            out[[k, 1]] = *upper;
        }
        out.into_pyarray(py)
    }

    /// Length of the reduced state.
    #[getter]
    fn state_len(&self) -> usize {
        self.inner.state_len()
    }

    /// Length of `qpos`.
    #[getter]
    fn qpos_len(&self) -> usize {
        self.inner.kinematics.qpos_len()
    }

    /// Reduced-state joint indices: (waist_pitch, left_arm, right_arm).
    #[getter]
    fn reduced_joints(&self) -> (usize, Vec<usize>, Vec<usize>) {
        let r = &self.inner.reduced;
        (r.waist_pitch, r.left_arm.clone(), r.right_arm.clone())
    }

    /// World poses of links: `qpos (36,)` → `(n, 4, 4)`; `(T, 36)` → `(T, n, 4, 4)`.
    #[pyo3(signature = (qpos, links=None))]
    fn forward_kinematics<'py>(
        &self,
        py: Python<'py>,
        qpos: PyReadonlyArrayDyn<'py, f64>,
        links: Option<Vec<usize>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let kinematics = &self.inner.kinematics;
        let (data, shape) = to_vec(&qpos);
        expect_last_dim("qpos", &shape, kinematics.qpos_len())?;
        let count = kinematics.link_count();
        let selection: Vec<usize> = links.unwrap_or_else(|| (0..count).collect());
        if let Some(bad) = selection.iter().find(|&&l| l >= count) {
            return Err(ShapeError::new_err(format!(
                "links: index {bad} out of range ({count} links)"
            )));
        }
        let poses = py
            .detach(|| kinematics.forward_kinematics_batch(&data))
            .py()?;
        let frames = data.len() / kinematics.qpos_len();
        let mut out = Array4::<f64>::zeros((frames, selection.len(), 4, 4));
        for t in 0..frames {
            for (k, &link) in selection.iter().enumerate() {
                write_matrix(
                    &poses[t * count + link],
                    out.index_axis_mut(Axis(0), t).index_axis_mut(Axis(0), k),
                );
            }
        }
        let out = if shape.len() == 1 {
            out.index_axis_move(Axis(0), 0).into_dyn()
        } else {
            out.into_dyn()
        };
        Ok(out.into_pyarray(py))
    }

    /// World poses of both hand contact frames: `(36,)` → `(2, 4, 4)`; `(T, 36)` → `(T, 2, 4, 4)`.
    fn hand_poses<'py>(
        &self,
        py: Python<'py>,
        qpos: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let width = self.inner.kinematics.qpos_len();
        let shape = qpos.shape().to_vec();
        expect_last_dim("qpos", &shape, width)?;
        if shape.len() == 1 {
            let poses = with_slice(&qpos, |q| self.inner.hand_poses(q)).py()?;
            return Ok(pose_pair_array(&poses).into_dyn().into_pyarray(py));
        }
        let (data, _) = to_vec(&qpos);
        let inner = &self.inner;
        let poses: Vec<[Isometry3<f64>; 2]> = py
            .detach(|| -> genhoi_core::Result<Vec<[Isometry3<f64>; 2]>> {
                data.chunks_exact(width)
                    .enumerate()
                    .map(|(t, row)| {
                        inner.kinematics.check_qpos_row(t, row)?;
                        Ok(inner.hand_poses_unchecked(row))
                    })
                    .collect()
            })
            .py()?;
        Ok(pose_pairs_array(&poses).into_dyn().into_pyarray(py))
    }

    /// Jacobians of both hand frames w.r.t. the reduced state: `(2, 6, n)`, rows `[v; ω]`
    /// in the world frame (n = 19 for the G1).
    fn hand_jacobian<'py>(
        &self,
        py: Python<'py>,
        qpos: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let shape = qpos.shape().to_vec();
        if shape.len() != 1 {
            return Err(ShapeError::new_err(format!(
                "qpos: expected ({},), got {shape:?}",
                self.inner.kinematics.qpos_len()
            )));
        }
        let result = with_slice(&qpos, |q| self.inner.hand_jacobians(q)).py()?;
        let n = self.inner.state_len();
        let mut out = Array3::<f64>::zeros((2, 6, n));
        for (hand, jacobian) in result.jacobians.iter().enumerate() {
            for column in 0..n {
                for row in 0..6 {
                    out[[hand, row, column]] = jacobian[6 * column + row];
                }
            }
        }
        Ok(out.into_pyarray(py))
    }

    /// Reduced state `(n,)` of a configuration `(36,)`.
    fn state_from_qpos<'py>(
        &self,
        py: Python<'py>,
        qpos: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let state = with_slice(&qpos, |q| self.inner.state_from_qpos(q)).py()?;
        Ok(Array1::from(state).into_pyarray(py))
    }

    /// Full configuration `(36,)` from a reference `(36,)` and a reduced state `(n,)`.
    fn qpos_from_state<'py>(
        &self,
        py: Python<'py>,
        qpos_ref: PyReadonlyArrayDyn<'py, f64>,
        state: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (reference, _) = to_vec(&qpos_ref);
        let (state, _) = to_vec(&state);
        let qpos = self.inner.qpos_from_state(&reference, &state).py()?;
        Ok(Array1::from(qpos).into_pyarray(py))
    }
}
