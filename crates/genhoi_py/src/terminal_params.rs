//! `genhoi._core.TerminalParams`: the core's terminal params crossing the binding by field
//! name. The field names are the flat ones of the Python `genhoi.TerminalParams` dataclass,
//! whose defaults are read from [`TerminalParams::default`] through [`PyTerminalParams::fields`]
//! (one source of defaults: the core).

use genhoi_core::com::Balance;
use genhoi_core::terminal::{check_params, TerminalParams};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{IntoPyResult, InvalidInputError};

/// The core's terminal params (see `genhoi.TerminalParams` for the meaning of each field).
#[pyclass(module = "genhoi._core", name = "TerminalParams", frozen)]
pub struct PyTerminalParams {
    pub inner: TerminalParams,
}

/// A field value read from Python.
enum Value {
    Float(f64),
    Count(usize),
    Name(&'static str),
}

/// The flat field names, in the order of the Python dataclass.
pub const FIELDS: [&str; 22] = [
    "left_position_weight",
    "left_rotation_weight",
    "right_position_weight",
    "right_rotation_weight",
    "regularization",
    "inward_bias",
    "z_min",
    "z_max",
    "yaw_min",
    "yaw_max",
    "waist_pitch_min",
    "waist_pitch_max",
    "position_tolerance",
    "rotation_tolerance",
    "max_iterations",
    "gradient_tolerance",
    "step_tolerance",
    "cost_tolerance",
    "balance",
    "balance_weight",
    "balance_margin",
    "object_mass",
];

fn get(params: &TerminalParams, name: &str) -> Value {
    use Value::{Count, Float};
    match name {
        "left_position_weight" => Float(params.position_weights[0]),
        "left_rotation_weight" => Float(params.rotation_weights[0]),
        "right_position_weight" => Float(params.position_weights[1]),
        "right_rotation_weight" => Float(params.rotation_weights[1]),
        "regularization" => Float(params.regularization),
        "inward_bias" => Float(params.inward_bias),
        "z_min" => Float(params.z_bounds.0),
        "z_max" => Float(params.z_bounds.1),
        "yaw_min" => Float(params.yaw_bounds.0),
        "yaw_max" => Float(params.yaw_bounds.1),
        "waist_pitch_min" => Float(params.waist_pitch_bounds.0),
        "waist_pitch_max" => Float(params.waist_pitch_bounds.1),
        "position_tolerance" => Float(params.position_tolerance),
        "rotation_tolerance" => Float(params.rotation_tolerance),
        "max_iterations" => Count(params.options.max_iterations),
        "gradient_tolerance" => Float(params.options.gradient_tolerance),
        "step_tolerance" => Float(params.options.step_tolerance),
        "cost_tolerance" => Float(params.options.cost_tolerance),
        "balance" => Value::Name(params.balance.mode.name()),
        "balance_weight" => Float(params.balance.weight),
        "balance_margin" => Float(params.balance.margin),
        "object_mass" => Float(params.balance.object_mass),
        other => unreachable!("field table and getter disagree on '{other}'"),
    }
}

fn read_float(name: &str, value: &Bound<'_, PyAny>) -> PyResult<f64> {
    value.extract::<f64>().map_err(|_| {
        InvalidInputError::new_err(format!("{name}: expected a number, got {value:?}"))
    })
}

fn set(params: &mut TerminalParams, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
    if name == "max_iterations" {
        let count = read_float(name, value)?;
        if !(count.is_finite() && (1.0..=1e9).contains(&count) && count.fract() == 0.0) {
            return Err(InvalidInputError::new_err(format!(
                "max_iterations: must be an integer >= 1, got {count}"
            )));
        }
        params.options.max_iterations = count as usize;
        return Ok(());
    }
    if name == "balance" {
        let mode: String = value.extract().map_err(|_| {
            InvalidInputError::new_err(format!("balance: expected a name, got {value:?}"))
        })?;
        params.balance.mode = Balance::from_name(&mode).py()?;
        return Ok(());
    }
    let x = read_float(name, value)?;
    let slot = match name {
        "left_position_weight" => &mut params.position_weights[0],
        "left_rotation_weight" => &mut params.rotation_weights[0],
        "right_position_weight" => &mut params.position_weights[1],
        "right_rotation_weight" => &mut params.rotation_weights[1],
        "regularization" => &mut params.regularization,
        "inward_bias" => &mut params.inward_bias,
        "z_min" => &mut params.z_bounds.0,
        "z_max" => &mut params.z_bounds.1,
        "yaw_min" => &mut params.yaw_bounds.0,
        "yaw_max" => &mut params.yaw_bounds.1,
        "waist_pitch_min" => &mut params.waist_pitch_bounds.0,
        "waist_pitch_max" => &mut params.waist_pitch_bounds.1,
        "position_tolerance" => &mut params.position_tolerance,
        "rotation_tolerance" => &mut params.rotation_tolerance,
        "gradient_tolerance" => &mut params.options.gradient_tolerance,
        "step_tolerance" => &mut params.options.step_tolerance,
        "cost_tolerance" => &mut params.options.cost_tolerance,
        "balance_weight" => &mut params.balance.weight,
        "balance_margin" => &mut params.balance.margin,
        "object_mass" => &mut params.balance.object_mass,
        other => {
            return Err(InvalidInputError::new_err(format!(
                "params: unknown field '{other}' (known: {})",
                FIELDS.join(", ")
            )))
        }
    };
    *slot = x;
    Ok(())
}

#[pymethods]
impl PyTerminalParams {
    /// The core's defaults with the given fields (by name) changed; validated.
    #[new]
    #[pyo3(signature = (**fields))]
    fn new(fields: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut params = TerminalParams::default();
        if let Some(fields) = fields {
            for (name, value) in fields.iter() {
                let name: String = name.extract()?;
                set(&mut params, &name, &value)?;
            }
        }
        check_params(&params).py()?;
        Ok(Self { inner: params })
    }

    /// Every field by name (`max_iterations` an int, `balance` a name, the rest floats).
    fn fields<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for name in FIELDS {
            match get(&self.inner, name) {
                Value::Float(x) => out.set_item(name, x)?,
                Value::Count(n) => out.set_item(name, n)?,
                Value::Name(text) => out.set_item(name, text)?,
            }
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!("{:?}", self.inner)
    }
}
