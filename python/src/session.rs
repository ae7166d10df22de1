//! Whole sessions from files, as the CLI's commands run them: `calibrate`, `apply_session`,
//! `simulate_lab`, `plan`. Every number comes from the facade; this module reads arguments and
//! writes files.

use std::path::{Path, PathBuf};

use fluxcal::apply::{CorrectedChunk, SurveyCorrection};
use fluxcal::calfile::{persist, temp_file_beside};
use fluxcal::pipeline::{CalibrateOptions, calibrate_session_with_steps};
use fluxcal::prep::{SampleMode, SensorClass};
use fluxcal::read::{ParquetCodec, TableWriter, load_session_from_spec, read_spec};
use fluxcal::sim::{LabConfig, VectorFormat, simulate_lab as simulate, write_lab_session};
use fluxcal::solve::{FitOptions, SensorProfile};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::calibration::Calibration;
use crate::errors::{input_error, to_py};
use crate::fit::parse_sensor;

/// The directory a session description's paths are relative to.
fn base_dir(path: &Path) -> PathBuf {
    path.parent().map(PathBuf::from).unwrap_or_default()
}

fn parse_mode(mode: Option<&str>) -> PyResult<Option<SampleMode>> {
    Ok(Some(match mode {
        None => return Ok(None),
        Some("auto") => SampleMode::Auto,
        Some("plateaus") => SampleMode::Plateaus,
        Some("static") => SampleMode::StaticSamples,
        Some("all") => SampleMode::All,
        Some(other) => {
            return Err(PyValueError::new_err(format!(
                "mode: {other:?} is not a mode; give \"auto\", \"plateaus\", \"static\" or \"all\""
            )));
        }
    }))
}

/// See `fluxcal.calibrate` (python/fluxcal/_fluxcal.pyi).
#[pyfunction]
#[pyo3(signature = (session_path, *, mode = None, no_align = false, report_dir = None, progress = false, sensor = None, skip_invalid = false))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of `fluxcal.calibrate`
pub fn calibrate(
    py: Python<'_>,
    session_path: PathBuf,
    mode: Option<&str>,
    no_align: bool,
    report_dir: Option<PathBuf>,
    progress: bool,
    sensor: Option<&str>,
    skip_invalid: bool,
) -> PyResult<(Calibration, Vec<String>)> {
    let mode = parse_mode(mode)?;
    let sensor = parse_sensor(sensor)?;
    let context = session_path.display().to_string();
    let fail = |e: fluxcal::Error| to_py(py, e, Some(&context));
    let result = py.detach(|| -> Result<_, fluxcal::Error> {
        let mut spec = read_spec(&session_path)?;
        spec.skip_invalid |= skip_invalid;
        let (session, _) = load_session_from_spec(spec, &base_dir(&session_path), &mut |_, _| {})?;
        fluxcal::check_session_units(&session)?;
        let declared = match session.spec.sensor {
            Some(SensorClass::Mems) => SensorProfile::Mems,
            Some(SensorClass::Fluxgate) | None => SensorProfile::Fluxgate,
        };
        let mut options = CalibrateOptions {
            fit: FitOptions {
                plausibility: Some(sensor.unwrap_or(declared).plausibility()),
                ..FitOptions::default()
            },
            no_align,
            ..CalibrateOptions::default()
        };
        if let Some(mode) = mode {
            let mut plateaus = session.spec.plateaus.clone();
            plateaus.mode = mode;
            options.plateaus = Some(plateaus);
        }
        let checked = options.check()?;
        let result = calibrate_session_with_steps(&session, &checked, &mut |step| {
            if progress {
                eprintln!("{}", step.label());
            }
        })?;
        if let Some(dir) = &report_dir {
            let session_file = std::path::absolute(&session_path).unwrap_or(session_path.clone());
            let input = fluxcal::report_data::report_input(&session_file, &session, &result);
            fluxcal::report::write_report(dir, &input)?;
        }
        Ok(result)
    });
    let result = result.map_err(fail)?;
    Ok((Calibration::from_file(py, result.file)?, result.warnings))
}

/// See `fluxcal.apply_session` (python/fluxcal/_fluxcal.pyi).
#[pyfunction]
#[pyo3(signature = (cal, survey_path, out_path, *, chunk_rows = 65_536, allow_unaligned = false, allow_disagreement = false, overwrite = false))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of `fluxcal.apply_session`
pub fn apply_session(
    py: Python<'_>,
    cal: &Calibration,
    survey_path: PathBuf,
    out_path: PathBuf,
    chunk_rows: usize,
    allow_unaligned: bool,
    allow_disagreement: bool,
    overwrite: bool,
) -> PyResult<u64> {
    if chunk_rows == 0 {
        return Err(PyValueError::new_err("chunk_rows: 0; give at least 1"));
    }
    let cal_path = cal.source_path();
    let file = &cal.file;
    let written = py.detach(|| -> Result<u64, fluxcal::Error> {
        let spec = read_spec(&survey_path)?;
        let correction = SurveyCorrection::for_session(file, &cal_path, &spec, &survey_path)?;
        if !allow_unaligned {
            correction.require_aligned(&cal_path)?;
        }
        let mut columns = vec!["t".to_string()];
        columns.extend(correction.column_names());
        let tmp = temp_file_beside(&out_path)?;
        let handle =
            tmp.as_file()
                .try_clone()
                .map_err(|source| fluxcal::calfile::CalfileError::Io {
                    path: out_path.clone(),
                    source,
                })?;
        let mut writer = TableWriter::with_codec(handle, &out_path, &columns, ParquetCodec::Lz4)?;
        let mut chunks = correction.chunks(&spec, &base_dir(&survey_path), chunk_rows)?;
        if allow_disagreement {
            chunks = chunks.without_agreement_check();
        }
        let mut chunk = CorrectedChunk::default();
        while let Some(filled) = chunks.next_into(&mut chunk) {
            filled?;
            let mut cols: Vec<&[f64]> = vec![&chunk.time_s];
            cols.extend(chunk.data.columns());
            writer.write_chunk(&cols)?;
        }
        let rows = writer.finish()?;
        persist(tmp, &out_path, overwrite)?;
        Ok(rows)
    });
    written.map_err(|e| to_py(py, e, None))
}

/// See `fluxcal.simulate_lab` (python/fluxcal/_fluxcal.pyi).
#[pyfunction]
#[pyo3(signature = (config_path, out_dir, *, seed = None))]
pub fn simulate_lab(
    py: Python<'_>,
    config_path: PathBuf,
    out_dir: PathBuf,
    seed: Option<u64>,
) -> PyResult<PathBuf> {
    let written = py.detach(|| -> Result<PathBuf, fluxcal::Error> {
        let mut config = LabConfig::from_ron_file(&config_path)?;
        if let Some(seed) = seed {
            config.seed = seed;
        }
        let simulation = simulate(&config)?;
        Ok(write_lab_session(&out_dir, &simulation, VectorFormat::Csv)?)
    });
    written.map_err(|e| to_py(py, e, None))
}

/// See `fluxcal.plan` (python/fluxcal/_fluxcal.pyi): (the planned configuration as RON, the
/// prediction as the JSON `fluxcal plan --prediction` writes).
#[pyfunction]
#[pyo3(signature = (config_path, attitudes, *, step_deg = 10.0))]
pub fn plan(
    py: Python<'_>,
    config_path: PathBuf,
    attitudes: usize,
    step_deg: f64,
) -> PyResult<(String, String)> {
    let context = config_path.display().to_string();
    let planned = py.detach(|| -> Result<_, fluxcal::Error> {
        let config = LabConfig::from_ron_file(&config_path)?;
        let options = fluxcal::plan::PlanOptions {
            candidate_step_deg: step_deg,
        };
        let planned = fluxcal::plan::plan(&config, attitudes, &options)?;
        Ok((config, planned))
    });
    let (config, planned) = planned.map_err(|e| to_py(py, e, Some(&context)))?;
    let ron = fluxcal::plan::planned_config_ron(&config, &planned, &context)
        .map_err(|e| input_error(py, format!("cannot write the planned configuration: {e}")))?;
    let json = serde_json::to_string_pretty(&planned.prediction.to_file())
        .map_err(|e| input_error(py, format!("cannot write the prediction: {e}")))?;
    Ok((ron, json + "\n"))
}
