//! `fluxcal.fit`: one probe from paired samples in numpy arrays, as `fluxcal fit` does it from a
//! file (the same reference handling, units check and calibration file: `fluxcal::paired`).

use fluxcal::model::{PLAUSIBLE_FIELD_NT, Units};
use fluxcal::paired::ReferenceOrigin;
use fluxcal::solve::{FitOptions, GnSolver, ModelKind, Reference, Robust, Samples, SensorProfile};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays;
use crate::calibration::Calibration;
use crate::errors::to_py;

/// The Huber threshold when none is given: 95 % efficiency for Gaussian residuals (the CLI's).
const DEFAULT_HUBER_K: f64 = 1.345;

/// Parses `units=` as the CLI's `--units` spells it.
pub fn parse_units(units: Option<&str>) -> PyResult<Option<Units>> {
    match units {
        None => Ok(None),
        Some("nT") => Ok(Some(Units::NanoTesla)),
        Some("uT" | "µT") => Ok(Some(Units::MicroTesla)),
        Some("G") => Ok(Some(Units::Gauss)),
        Some("counts") => Ok(Some(Units::Counts)),
        Some(other) => Err(PyValueError::new_err(format!(
            "units: {other:?} is not a unit; give \"nT\", \"uT\", \"G\" or \"counts\""
        ))),
    }
}

/// Parses `sensor=`: a profile's name, or `None` for no plausibility check.
pub fn parse_sensor(sensor: Option<&str>) -> PyResult<Option<SensorProfile>> {
    match sensor {
        None => Ok(None),
        Some(name) => SensorProfile::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .map(Some)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "sensor: {name:?} is not a sensor profile; give \"fluxgate\", \"mems\" or None (no plausibility check)"
                ))
            }),
    }
}

/// The solver's options from the keyword arguments, as the CLI's solver flags make them.
pub(crate) fn options(
    model: &str,
    sensor: Option<&str>,
    robust: Option<&str>,
    huber_k: Option<f64>,
) -> PyResult<FitOptions> {
    let model = match model {
        "full" => ModelKind::Full,
        "offsets" => ModelKind::OffsetsOnly,
        other => {
            return Err(PyValueError::new_err(format!(
                "model: {other:?} is not a model; give \"full\" or \"offsets\""
            )));
        }
    };
    let robust = match (robust, huber_k) {
        (None, Some(k)) => {
            return Err(PyValueError::new_err(format!(
                "huber_k: {k} is used only by a robust fit; add robust=\"huber\", or drop it"
            )));
        }
        (None, None) => None,
        (Some("huber"), k) => Some(Robust::Huber {
            k: k.unwrap_or(DEFAULT_HUBER_K),
        }),
        (Some(other), _) => {
            return Err(PyValueError::new_err(format!(
                "robust: {other:?} is not a robust fit; give \"huber\" or None"
            )));
        }
    };
    Ok(FitOptions {
        robust,
        model,
        gn_solver: GnSolver::NormalEquations,
        plausibility: parse_sensor(sensor)?.map(SensorProfile::plausibility),
        ..FitOptions::default()
    })
}

/// A fitted probe: the estimate, its standard errors and correlation, the residuals, how the
/// iteration stopped; `to_calibration(name)` makes the file `fluxcal fit` writes.
#[pyclass(frozen, module = "fluxcal", name = "Fit")]
pub struct PyFit {
    fit: fluxcal::Fit,
    options: FitOptions,
    units: Option<Units>,
}

/// Three (3,) arrays: of the scale factors (1), the non-orthogonality angles (rad) and the
/// offsets (nT, or counts).
#[pyclass(frozen, module = "fluxcal")]
pub struct Parameters {
    /// Of the scale factors (kx, ky, kz), dimensionless.
    #[pyo3(get)]
    scale: Py<PyArray1<f64>>,
    /// Of the non-orthogonality angles (θx, θy, θz), rad.
    #[pyo3(get)]
    theta: Py<PyArray1<f64>>,
    /// Of the offsets (bx, by, bz), nT (counts for readings in counts).
    #[pyo3(get)]
    offset: Py<PyArray1<f64>>,
}

#[pymethods]
impl Parameters {
    fn __repr__(&self, py: Python<'_>) -> String {
        let show =
            |a: &Py<PyArray1<f64>>| a.bind(py).repr().map(|r| r.to_string()).unwrap_or_default();
        format!(
            "Parameters(scale={}, theta={}, offset={})",
            show(&self.scale),
            show(&self.theta),
            show(&self.offset)
        )
    }
}

impl Parameters {
    pub fn new(py: Python<'_>, scale: &[f64; 3], theta: &[f64; 3], offset: &[f64; 3]) -> Self {
        Parameters {
            scale: arrays::triple_out(py, scale).unbind(),
            theta: arrays::triple_out(py, theta).unbind(),
            offset: arrays::triple_out(py, offset).unbind(),
        }
    }
}

#[pymethods]
impl PyFit {
    /// Scale factors (kx, ky, kz), dimensionless.
    #[getter]
    fn scale<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arrays::triple_out(py, &self.fit.model.scale)
    }

    /// Non-orthogonality angles (θx, θy, θz), rad.
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arrays::triple_out(py, &self.fit.model.theta)
    }

    /// Offsets (bx, by, bz), nT (counts for readings in counts).
    #[getter]
    fn offset<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arrays::triple_out(py, &self.fit.model.offset)
    }

    /// One-σ standard errors, with the same three names and units.
    #[getter]
    fn std_error(&self, py: Python<'_>) -> Parameters {
        let s = &self.fit.std_error;
        Parameters::new(py, &s.scale, &s.theta, &s.offset)
    }

    /// Correlation of the parameters, (n, n), in the order kx, ky, kz, θx, θy, θz, bx, by, bz.
    #[getter]
    fn correlation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        arrays::matrix_out(py, &self.fit.correlation)
    }

    /// RMS of the total-field error after correction, `| |Bt| − B0 |`, nT.
    #[getter]
    fn residual_rms_nt(&self) -> f64 {
        self.fit.after.rms_nt
    }

    /// Largest total-field error after correction, nT.
    #[getter]
    fn residual_max_nt(&self) -> f64 {
        self.fit.after.max_nt
    }

    /// Residual standard deviation σ̂, nT.
    #[getter]
    fn sigma_nt(&self) -> f64 {
        self.fit.sigma_nt
    }

    /// Gauss-Newton iterations taken.
    #[getter]
    fn iterations(&self) -> usize {
        self.fit.convergence.iterations
    }

    /// How the iteration stopped, as the calibration file says it (`StepTolerance`, …).
    #[getter]
    fn stop(&self) -> String {
        format!("{:?}", self.fit.convergence.stop)
    }

    /// Samples fitted.
    #[getter]
    fn n_samples(&self) -> usize {
        self.fit.n_samples
    }

    /// `"full"` or `"offsets"`.
    #[getter]
    fn model(&self) -> &'static str {
        self.fit.model_kind.flag_name()
    }

    /// The calibration file of this probe under `name`, as `fluxcal fit --name NAME` writes it.
    fn to_calibration(&self, py: Python<'_>, name: &str) -> PyResult<Calibration> {
        if name.trim().is_empty() {
            return Err(PyValueError::new_err(
                "name: give the sensor a non-empty name (it identifies the sensor in the calibration file)",
            ));
        }
        let file = fluxcal::paired_calibration(name, &self.fit, &self.options, self.units);
        Calibration::from_file(py, file)
    }

    fn __repr__(&self) -> String {
        format!(
            "Fit(n_samples={}, model={:?}, residual_rms_nt={:.4}, sigma_nt={:.4}, iterations={}, stop={:?})",
            self.fit.n_samples,
            self.model(),
            self.fit.after.rms_nt,
            self.fit.sigma_nt,
            self.fit.convergence.iterations,
            self.stop()
        )
    }
}

/// Refuses undeclared units that do not look like nT, naming the unit they look like.
fn check_units(reference: &Reference, from_field: bool) -> PyResult<()> {
    let Some(guess) = fluxcal::guess_reference_units(reference, from_field) else {
        return Ok(());
    };
    let what = match guess.origin {
        ReferenceOrigin::Field => "reference",
        ReferenceOrigin::ConstantColumn => "the reference column",
        ReferenceOrigin::ColumnMedian => "the reference column's median",
    };
    let (lo, hi) = PLAUSIBLE_FIELD_NT;
    Err(PyValueError::new_err(format!(
        "{what} {:.4} is outside {lo}–{hi} nT; it looks like {}: give units=\"{}\" (or units=\"nT\" if it is)",
        guess.value,
        guess.looks_like_words(),
        guess.looks_like
    )))
}

/// See `fluxcal.fit` (python/fluxcal/_fluxcal.pyi).
#[pyfunction]
#[pyo3(signature = (vectors, reference, *, model = "full", sensor = Some("fluxgate"), robust = None, units = None, huber_k = None))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of `fluxcal.fit`
pub fn fit(
    py: Python<'_>,
    vectors: &Bound<'_, PyAny>,
    reference: &Bound<'_, PyAny>,
    model: &str,
    sensor: Option<&str>,
    robust: Option<&str>,
    units: Option<&str>,
    huber_k: Option<f64>,
) -> PyResult<PyFit> {
    let declared = parse_units(units)?;
    let options = options(model, sensor, robust, huber_k)?;
    let checked = options.check().map_err(|e| to_py(py, e, None))?;
    let factor = declared.unwrap_or_default().factor_to_nt();
    let vectors = arrays::float64(py, "vectors", vectors)?;
    let readings = arrays::vectors("vectors", &vectors, factor)?;
    // A sequence (array, list) is a column; anything else must be one number.
    let known_field = if reference.hasattr("__len__")? {
        None
    } else {
        Some(reference.extract::<f64>().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(
                "reference: give the known total field (a number) or an (N,) array, one value per row",
            )
        })?)
    };
    let column_array = match known_field {
        Some(_) => None,
        None => Some(arrays::float64(py, "reference", reference)?),
    };
    let column;
    let (reference, from_field) = match (known_field, &column_array) {
        (Some(f), _) => {
            if !(f.is_finite() && f > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "reference: {f} is not a total field; give a positive number (or an array, one value per row)"
                )));
            }
            (Reference::Constant(f * factor), true)
        }
        (None, Some(array)) => {
            column = arrays::column("reference", array, readings.len(), factor)?;
            (fluxcal::column_reference(&column), false)
        }
        (None, None) => {
            return Err(PyValueError::new_err(
                "reference: give a total field or an array",
            ));
        }
    };
    if declared.is_none() {
        check_units(&reference, from_field)?;
    }
    let samples = Samples {
        vector_nt: &readings,
        reference,
        cluster: None,
        temperature_c: None,
    };
    // As `fluxcal fit` fits: readings checked, σ widened on correlated rows, common scale refused.
    let paired = py
        .detach(|| fluxcal::fit_paired("vectors", ["x", "y", "z"], &samples, &checked, declared))
        .map_err(|e| to_py(py, e, None))?;
    if let Some(doubt) = paired.correlation.and_then(|c| c.doubt()) {
        PyErr::warn(
            py,
            &py.get_type::<pyo3::exceptions::PyUserWarning>(),
            &std::ffi::CString::new(doubt).unwrap_or_default(),
            1,
        )?;
    }
    let result = paired.fit;
    Ok(PyFit {
        fit: result,
        options,
        units: declared,
    })
}
