//! Benchmark support (benches/python_fit.py): the Rust fit timed inside the same process, on an
//! owned copy of the arrays, so the binding's own cost is what `fluxcal.fit` adds to it.

use std::time::Instant;

use fluxcal::solve::{FitOptions, Reference, Samples, fit};
use numpy::PyReadonlyArrayDyn;
use pyo3::prelude::*;

use crate::arrays;
use crate::errors::to_py;

/// The fastest of `repeat` calls of the Rust `fit` (default options, a per-sample reference) on
/// a copy of `vectors` (N, 3) and `reference` (N,) made before the clock starts, s.
#[pyfunction]
pub fn _rust_fit_seconds(
    py: Python<'_>,
    vectors: PyReadonlyArrayDyn<'_, f64>,
    reference: PyReadonlyArrayDyn<'_, f64>,
    repeat: usize,
) -> PyResult<f64> {
    let owned: Vec<[f64; 3]> = arrays::vectors("vectors", &vectors, 1.0)?.into_owned();
    let column: Vec<f64> = arrays::column("reference", &reference, owned.len(), 1.0)?.into_owned();
    let options = FitOptions::default();
    py.detach(|| {
        let mut fastest = f64::INFINITY;
        for _ in 0..repeat.max(1) {
            let samples = Samples {
                vector_nt: &owned,
                reference: Reference::PerSample(&column),
                cluster: None,
                temperature_c: None,
            };
            let started = Instant::now();
            let result = fit(&samples, &options);
            fastest = fastest.min(started.elapsed().as_secs_f64());
            std::hint::black_box(result)?;
        }
        Ok(fastest)
    })
    .map_err(|e: fluxcal::solve::SolveError| to_py(py, e, None))
}
