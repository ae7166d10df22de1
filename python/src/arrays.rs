//! numpy arrays in and out, checked at the edge with the argument's name: an (N, 3) array of
//! readings is borrowed as `&[[f64; 3]]` when C-contiguous (no copy) and copied once otherwise.

use std::borrow::Cow;

use fluxcal::model::ParameterMatrix;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The argument `name` as a float64 array: a float64 ndarray as it is (no copy), any other
/// numbers (an int or bool array, nested lists) converted by `numpy.asarray` once; anything else
/// is a `TypeError` naming the argument.
pub fn float64<'py>(
    py: Python<'py>,
    name: &str,
    value: &Bound<'py, PyAny>,
) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    if let Ok(array) = value.extract::<PyReadonlyArrayDyn<'py, f64>>() {
        return Ok(array);
    }
    let refused = |what: String| {
        PyTypeError::new_err(format!(
            "{name}: {what}; give a float64 numpy array of readings"
        ))
    };
    if let Ok(dtype) = value.getattr("dtype") {
        let kind: String = dtype.getattr("kind")?.extract()?;
        if !"biuf".contains(kind.as_str()) {
            return Err(refused(format!("dtype {} is not a number", dtype.str()?)));
        }
    }
    let numpy = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let converted = numpy
        .call_method("asarray", (value,), Some(&kwargs))
        .map_err(|e| {
            refused(format!(
                "{} cannot be read as numbers ({e})",
                value
                    .get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })?;
    converted
        .extract::<PyReadonlyArrayDyn<'py, f64>>()
        .map_err(|e| refused(e.to_string()))
}

/// The (x, y, z) rows of an (N, 3) float64 array `name`, times `factor` (to nT): borrowed when
/// the array is C-contiguous and `factor` is 1, one copy otherwise. An array of another shape,
/// or an empty one, is refused naming `name`.
pub fn vectors<'a>(
    name: &str,
    array: &'a PyReadonlyArrayDyn<'_, f64>,
    factor: f64,
) -> PyResult<Cow<'a, [[f64; 3]]>> {
    let shape = array.shape();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "{name}: shape {}; give an (N, 3) array of x, y, z readings, one row per sample",
            shape_words(shape)
        )));
    }
    if shape[0] == 0 {
        return Err(PyValueError::new_err(format!(
            "{name}: the array is empty; give at least one row of x, y, z readings"
        )));
    }
    // `as_slice` also takes Fortran order, whose memory is not rows of three.
    if factor == 1.0
        && array.is_c_contiguous()
        && let Ok(flat) = array.as_slice()
    {
        let (rows, _) = flat.as_chunks::<3>();
        return Ok(Cow::Borrowed(rows));
    }
    let view = array.as_array();
    Ok(Cow::Owned(
        view.rows()
            .into_iter()
            .map(|r| [r[0] * factor, r[1] * factor, r[2] * factor])
            .collect(),
    ))
}

/// The values of an (N,) float64 array `name` of `expected` entries, times `factor`: borrowed
/// when contiguous and `factor` is 1.
pub fn column<'a>(
    name: &str,
    array: &'a PyReadonlyArrayDyn<'_, f64>,
    expected: usize,
    factor: f64,
) -> PyResult<Cow<'a, [f64]>> {
    let shape = array.shape();
    if shape.len() != 1 || shape[0] != expected {
        return Err(PyValueError::new_err(format!(
            "{name}: shape {}; give an ({expected},) array, one value per row of the readings",
            shape_words(shape)
        )));
    }
    if factor == 1.0
        && let Ok(flat) = array.as_slice()
    {
        return Ok(Cow::Borrowed(flat));
    }
    Ok(Cow::Owned(
        array.as_array().iter().map(|v| v * factor).collect(),
    ))
}

/// `(4, 2)` as numpy prints a shape.
fn shape_words(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        many => format!(
            "({})",
            many.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// An (N, 3) array of rows.
pub fn rows_out<'py>(py: Python<'py>, rows: &[[f64; 3]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = rows.as_flattened().to_vec();
    let array = Array2::from_shape_vec((rows.len(), 3), flat)
        .map_err(|e| PyValueError::new_err(format!("rows: {e}")))?;
    Ok(array.into_pyarray(py))
}

/// An (n, n) array of a square matrix given row by row (the fit's correlation, whatever its size).
pub fn matrix_out<'py>(
    py: Python<'py>,
    matrix: &ParameterMatrix,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = matrix.dim();
    let flat: Vec<f64> = matrix.rows().flat_map(|r| r.iter().copied()).collect();
    let matrix = Array2::from_shape_vec((n, n), flat)
        .map_err(|e| PyValueError::new_err(format!("matrix: {e}")))?;
    Ok(matrix.into_pyarray(py))
}

/// A (3, 3) array from a row-major 3 × 3 matrix (an alignment rotation).
pub fn mat3_out<'py>(py: Python<'py>, m: &[[f64; 3]; 3]) -> Bound<'py, PyArray2<f64>> {
    numpy::ndarray::arr2(m).into_pyarray(py)
}

/// A (3,) array.
pub fn triple_out<'py>(py: Python<'py>, v: &[f64; 3]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}
