//! `fluxcal.Calibration`: a calibration file in memory — loaded, saved (the CLI's bytes), read
//! per sensor, and applied to numpy arrays (the arrays `fluxcal apply` writes, bit for bit).

use std::borrow::Cow;
use std::path::PathBuf;

use fluxcal::apply::SurveyCorrection;
use fluxcal::calfile::{CalibrationFile, Format};
use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays;
use crate::errors::to_py;
use crate::fit::Parameters;

/// A calibration file in memory.
#[pyclass(module = "fluxcal", name = "Calibration")]
pub struct Calibration {
    pub file: CalibrationFile,
    /// The file it was loaded from, named in errors.
    pub source: Option<PathBuf>,
}

impl Calibration {
    pub fn from_file(_py: Python<'_>, file: CalibrationFile) -> PyResult<Calibration> {
        Ok(Calibration { file, source: None })
    }

    /// What errors name: the file it came from, or "the calibration".
    pub fn source_path(&self) -> PathBuf {
        self.source
            .clone()
            .unwrap_or_else(|| PathBuf::from("the calibration"))
    }
}

fn format_of(format: &str) -> PyResult<Format> {
    match format {
        "json" => Ok(Format::Json),
        "ron" => Ok(Format::Ron),
        other => Err(PyValueError::new_err(format!(
            "format: {other:?}; give \"json\" or \"ron\""
        ))),
    }
}

#[pymethods]
impl Calibration {
    /// Reads a calibration file (.json or .ron), checking every entry as `fluxcal apply` does.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Calibration> {
        let file = py
            .detach(|| CalibrationFile::load(&path))
            .map_err(|e| to_py(py, e, None))?;
        Ok(Calibration {
            file,
            source: Some(path),
        })
    }

    /// Parses the text of a calibration file; `format` is `"json"` or `"ron"`.
    #[staticmethod]
    #[pyo3(signature = (text, format = "json"))]
    fn from_text(py: Python<'_>, text: &str, format: &str) -> PyResult<Calibration> {
        let file = CalibrationFile::from_text(
            text,
            format_of(format)?,
            std::path::Path::new("the calibration"),
        )
        .map_err(|e| to_py(py, e, None))?;
        Ok(Calibration { file, source: None })
    }

    /// Writes the file atomically (a temporary file beside it, then a rename), JSON or RON by
    /// the extension: the same bytes as the CLI's. An existing file is kept unless `overwrite`.
    #[pyo3(signature = (path, *, overwrite = false))]
    fn save(&self, py: Python<'_>, path: PathBuf, overwrite: bool) -> PyResult<()> {
        py.detach(|| self.file.save(&path, overwrite))
            .map_err(|e| to_py(py, e, None))
    }

    /// The file's text, `"json"` or `"ron"`: what `save` writes.
    #[pyo3(signature = (format = "json"))]
    fn to_text(&self, py: Python<'_>, format: &str) -> PyResult<String> {
        self.file
            .to_text(format_of(format)?)
            .map_err(|e| to_py(py, e, None))
    }

    /// The probes, in the file's order (along the bar).
    #[getter]
    fn names(&self) -> Vec<String> {
        self.file.sensors.iter().map(|s| s.name.clone()).collect()
    }

    /// The probe whose frame is the common frame (gradiometers), or None.
    #[getter]
    fn reference_sensor(&self) -> Option<String> {
        self.file.reference_sensor.clone()
    }

    /// Name → a dict of the probe's parameters (`scale`, `theta`, `offset`), their `std_error`,
    /// `sigma_nt`, `alignment` ((3, 3) rotation into the common frame, or None),
    /// `alignment_sigma_rad`, `position` (m, or None), `model`, `n_samples`, `sensor`, `units`.
    #[getter]
    fn sensors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let all = PyDict::new(py);
        for s in &self.file.sensors {
            let d = PyDict::new(py);
            d.set_item("scale", arrays::triple_out(py, &s.scale))?;
            d.set_item("theta", arrays::triple_out(py, &s.theta))?;
            d.set_item("offset", arrays::triple_out(py, &s.offset))?;
            let e = &s.std_error;
            d.set_item(
                "std_error",
                Parameters::new(py, &e.scale, &e.theta, &e.offset),
            )?;
            d.set_item("correlation", arrays::matrix_out(py, &s.correlation)?)?;
            d.set_item("sigma_nt", s.sigma_nt)?;
            d.set_item("alignment", s.alignment.map(|m| arrays::mat3_out(py, &m)))?;
            d.set_item("alignment_sigma_rad", s.alignment_sigma_rad)?;
            d.set_item("position", s.position.map(|p| PyArray1::from_slice(py, &p)))?;
            d.set_item("model", s.model.kind().flag_name())?;
            d.set_item("n_samples", s.n_samples)?;
            d.set_item("residual_rms_nt", s.residual.rms_nt)?;
            d.set_item("sensor", s.sensor.clone())?;
            d.set_item("units", s.units.map(|u| u.to_string()))?;
            all.set_item(&s.name, d)?;
        }
        Ok(all)
    }

    /// Applies the calibration to in-memory readings: `vectors` maps each probe's name to its
    /// (N, 3) readings (nT; the mapping's order is the order along the bar), or is a sequence of
    /// arrays in the file's order, or one array for a file of one probe. Returns
    /// `{"corrected": {name: (N, 3)}, "total": {name: (N,)}, "gradient": {"A_B": (N, 3)}}`: nT in
    /// the common frame, nT/m for each consecutive pair; bit for bit what `fluxcal apply` writes.
    /// `positions` (m, one per probe), when given, must agree with the file's.
    #[pyo3(signature = (vectors, *, temperatures = None, positions = None))]
    fn apply<'py>(
        &self,
        py: Python<'py>,
        vectors: &Bound<'py, PyAny>,
        temperatures: Option<&Bound<'py, PyAny>>,
        positions: Option<Vec<[f64; 3]>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if temperatures.is_some() {
            return Err(PyValueError::new_err(
                "temperatures: the calibration file holds no temperature model; apply without temperatures",
            ));
        }
        let (names, given): (Vec<String>, Vec<Bound<'py, PyAny>>) = if let Ok(mapping) =
            vectors.cast::<PyDict>()
        {
            let mut names = Vec::new();
            let mut arrays = Vec::new();
            for (key, value) in mapping.iter() {
                names.push(key.extract::<String>().map_err(|_| {
                    PyTypeError::new_err("vectors: the keys are the probes' names (str)")
                })?);
                arrays.push(value);
            }
            (names, arrays)
        } else if vectors.hasattr("ndim")? {
            if self.file.sensors.len() != 1 {
                return Err(PyValueError::new_err(format!(
                    "vectors: one array for a calibration of {} probes; give a dict of name → (N, 3) array",
                    self.file.sensors.len()
                )));
            }
            (self.names(), vec![vectors.clone()])
        } else {
            let arrays: Vec<Bound<'py, PyAny>> = vectors
                    .try_iter()
                    .map_err(|_| {
                        PyTypeError::new_err(
                            "vectors: give a dict of probe name → (N, 3) array, a list of arrays in the file's order, or one array",
                        )
                    })?
                    .collect::<PyResult<_>>()?;
            if arrays.len() != self.file.sensors.len() {
                return Err(PyValueError::new_err(format!(
                    "vectors: {} arrays for the {} probes of the calibration",
                    arrays.len(),
                    self.file.sensors.len()
                )));
            }
            (self.names(), arrays)
        };
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let correction =
            SurveyCorrection::from_calibration_for(&self.file, &refs, positions.as_deref())
                .map_err(|e| to_py(py, e, None))?;
        let labels: Vec<String> = names.iter().map(|n| format!("vectors[{n:?}]")).collect();
        let readonly = given
            .iter()
            .zip(&labels)
            .map(|(value, label)| arrays::float64(py, label, value))
            .collect::<PyResult<Vec<_>>>()?;
        let mut views: Vec<Cow<'_, [[f64; 3]]>> = Vec::with_capacity(readonly.len());
        for (label, array) in labels.iter().zip(&readonly) {
            let view = arrays::vectors(label, array, 1.0)?;
            if let Some(first) = views.first().map(|v| v.len())
                && view.len() != first
            {
                return Err(PyValueError::new_err(format!(
                    "{label}: {} rows, the first probe's array has {first}; give every probe's readings at the same epochs",
                    view.len()
                )));
            }
            views.push(view);
        }
        let out = py
            .detach(|| correction.apply(&views))
            .map_err(|e| to_py(py, e, None))?;
        let corrected = PyDict::new(py);
        let totals = PyDict::new(py);
        for (i, name) in names.iter().enumerate() {
            corrected.set_item(name, arrays::rows_out(py, out.corrected_nt(i))?)?;
            totals.set_item(name, PyArray1::from_slice(py, out.total_nt(i)))?;
        }
        let gradients = PyDict::new(py);
        for (pair, ends) in names.windows(2).enumerate() {
            gradients.set_item(
                format!("{}_{}", ends[0], ends[1]),
                arrays::rows_out(py, out.gradient_nt_per_m(pair))?,
            )?;
        }
        let result = PyDict::new(py);
        result.set_item("corrected", corrected)?;
        result.set_item("total", totals)?;
        result.set_item("gradient", gradients)?;
        Ok(result)
    }

    fn __eq__(&self, other: &Calibration) -> bool {
        self.file == other.file
    }

    fn __repr__(&self) -> String {
        format!("Calibration(names={:?})", self.names())
    }
}
