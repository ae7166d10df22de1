//! Benchmark support (benches/python_fit.py): the Rust fits timed inside the same process, on
//! owned copies of the arrays, so the binding's own cost is what `fluxcal.fit` adds to them.

use std::time::Instant;

use fluxcal::solve::{FitOptions, Reference, Samples, fit};
use numpy::PyReadonlyArrayDyn;
use pyo3::prelude::*;

use crate::arrays;
use crate::errors::to_py;

/// The fastest of `repeat` calls, on a copy of `vectors` (N, 3) and `reference` (N,) made
/// before the clock starts, s: with `paired` false the bare solver (`fluxcal::fit`, default
/// options); with `paired` true the whole Rust side of `fluxcal.fit(vectors, reference)` with its
/// defaults, as `fluxcal fit` does it (the constant-reference and units checks, the readings
/// check, the fit, the residuals' correlation and the common-scale check).
#[pyfunction]
#[pyo3(signature = (vectors, reference, repeat, paired = false))]
pub fn _rust_fit_seconds(
    py: Python<'_>,
    vectors: PyReadonlyArrayDyn<'_, f64>,
    reference: PyReadonlyArrayDyn<'_, f64>,
    repeat: usize,
    paired: bool,
) -> PyResult<f64> {
    let owned: Vec<[f64; 3]> = arrays::vectors("vectors", &vectors, 1.0)?.into_owned();
    let column: Vec<f64> = arrays::column("reference", &reference, owned.len(), 1.0)?.into_owned();
    let options = crate::fit::options("full", Some("fluxgate"), None, None)?;
    let checked = options.check().map_err(|e| to_py(py, e, None))?;
    let timed = py.detach(|| -> Result<f64, fluxcal::Error> {
        let mut fastest = f64::INFINITY;
        for _ in 0..repeat.max(1) {
            let started = Instant::now();
            if paired {
                let reference = fluxcal::column_reference(&column);
                let guess = fluxcal::guess_reference_units(&reference, false);
                let samples = Samples {
                    vector_nt: &owned,
                    reference,
                    cluster: None,
                    temperature_c: None,
                };
                let result =
                    fluxcal::fit_paired("vectors", ["x", "y", "z"], &samples, &checked, None);
                fastest = fastest.min(started.elapsed().as_secs_f64());
                std::hint::black_box(guess);
                std::hint::black_box(result)?;
            } else {
                let samples = Samples {
                    vector_nt: &owned,
                    reference: Reference::PerSample(&column),
                    cluster: None,
                    temperature_c: None,
                };
                let result = fit(&samples, &FitOptions::default());
                fastest = fastest.min(started.elapsed().as_secs_f64());
                std::hint::black_box(result)?;
            }
        }
        Ok(fastest)
    });
    timed.map_err(|e| to_py(py, e, None))
}
