//! `genhoi._core`: the pyo3 binding of `genhoi_core`. Each submodule only converts
//! arguments, calls the core (releasing the GIL around long calls) and converts back.

use pyo3::prelude::*;

mod balance;
mod convert;
mod errors;
mod mesh;
mod optimize;
mod qp;
mod robot;
mod so3;
mod stance_rows;
mod terminal_params;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<robot::Humanoid>()?;
    m.add_class::<mesh::Mesh>()?;
    optimize::register(m)?;
    balance::register(m)?;
    qp::register(m)?;
    so3::register(m)?;
    stance_rows::register(m)?;
    Ok(())
}
