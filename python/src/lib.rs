//! The native module `fluxcal._fluxcal` of the Python package: a thin layer over the `fluxcal`
//! facade. It checks arrays at the edge (shape, with the argument's name), borrows them where
//! numpy's layout allows, releases the GIL around every fit, calibration and apply, and turns the
//! facade's errors into `fluxcal.FluxcalError`s carrying the CLI's message. It must not compute
//! anything the facade does not: the CLI, this module and a Rust caller write the same files.

// The facade's error crosses `py.detach` once per call and becomes a Python exception at once:
// its size costs nothing here, and boxing it would only add an allocation to every refusal.
#![allow(clippy::result_large_err)]

mod arrays;
mod bench;
mod calibration;
mod errors;
mod fit;
mod session;

use pyo3::prelude::*;

/// The native module; `fluxcal/__init__.py` is its public face.
#[pymodule]
fn _fluxcal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fit::fit, m)?)?;
    m.add_function(wrap_pyfunction!(session::calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(session::apply_session, m)?)?;
    m.add_function(wrap_pyfunction!(session::simulate_lab, m)?)?;
    m.add_function(wrap_pyfunction!(session::plan, m)?)?;
    m.add_function(wrap_pyfunction!(bench::_rust_fit_seconds, m)?)?;
    m.add_class::<fit::PyFit>()?;
    m.add_class::<fit::Parameters>()?;
    m.add_class::<calibration::Calibration>()?;
    Ok(())
}
