//! Applying a calibration to survey data: every vector sample corrected into the common frame,
//! its total field, and the gradients of consecutive probes along the bar.
//!
//! [`SurveyCorrection`] binds a calibration file to the probes of a survey (in order along the
//! bar); it applies to in-memory arrays ([`SurveyCorrection::apply`]) and, with the `session`
//! feature, to a session's vector file in chunks ([`apply_session`], [`CorrectedChunks`]), so a
//! survey larger than memory works. This is what `fluxcal apply` runs.

use std::path::{Path, PathBuf};

use fluxcal_align::{AlignError, Baselines};
use fluxcal_calfile::{CalfileError, CalibrationFile};
use fluxcal_model::linalg::norm;
use fluxcal_model::{Correction, ModelError, Rotation, ThermalModel, Vec3};
use fluxcal_prep::SessionSpec;

use crate::agreement::AgreementCheck;

/// What can stop applying a calibration.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ApplyError {
    /// A probe of the survey is not in the calibration file.
    #[error(transparent)]
    Calibration(#[from] CalfileError),
    /// A probe's calibration entry cannot be applied (its alignment is not a rotation).
    #[error("{}: sensor {sensor:?}", calibration.display())]
    Sensor {
        /// The calibration file.
        calibration: PathBuf,
        /// The probe's name.
        sensor: String,
        /// Why.
        #[source]
        source: ModelError,
    },
    /// The probe positions cannot give gradients (two probes at one place, a non-finite value).
    #[error("{}: sensor positions", session.display())]
    Positions {
        /// The session description (or whatever named the positions).
        session: PathBuf,
        /// Why.
        #[source]
        source: AlignError,
    },
    /// Gradients were asked of probes whose calibration holds no position, and none were given.
    #[error(
        "the calibration holds no position for probe {probe}: gradients need every probe's position; give the positions, m"
    )]
    NoPosition {
        /// The probe without a position.
        probe: String,
    },
    /// A position given for a probe is not the one its calibration holds.
    #[error(
        "probe {probe} is given at {given_m:?} m, its calibration says {calibrated_m:?} m: give the positions the probes were calibrated at"
    )]
    PositionMismatch {
        /// The probe.
        probe: String,
        /// The position given, m.
        given_m: Vec3,
        /// The position in the calibration file, m.
        calibrated_m: Vec3,
    },
    /// Two output columns would share a name (probes `a, b_c, a_b, c` both give
    /// `grad_a_b_c_x`), which no table can hold.
    #[error(
        "{}: {first} and {second} both give the column {column}: rename the probes\n  \
         (sensors[].name, also in the calibration) so no two columns share a name; names \
         without '_' never clash",
        session.display()
    )]
    ColumnClash {
        /// The session description (or whatever named the probes).
        session: PathBuf,
        /// The column both would be named.
        column: String,
        /// What gives it first (`probe a_b` or `the gradient a – b_c`).
        first: String,
        /// What gives it second.
        second: String,
    },
    /// The readings given are not one series per probe of the survey.
    #[error("readings of {given} probes given, the survey has {expected}")]
    Probes {
        /// Series given.
        given: usize,
        /// Probes of the survey.
        expected: usize,
    },
    /// A thermal calibration applied to a survey that gives no probe temperatures.
    #[error(
        "{}: probe {probe} has a thermal calibration, but the survey names no temperature columns: name them (sensors[].temperature) or declare one with --temperature-c VALUE (°C)",
        calibration.display()
    )]
    NoSurveyTemperature {
        /// The calibration file.
        calibration: PathBuf,
        /// The first thermal probe.
        probe: String,
    },
    /// A probe's survey temperature lies more than [`EXTRAPOLATION_LIMIT_C`] outside the span
    /// its thermal calibration was fitted over.
    #[error(
        "probe {probe}: the survey reaches {value_c:.1} °C, its calibration covers {:.1}–{:.1} °C (more than {EXTRAPOLATION_LIMIT_C} °C outside): calibrate over the survey's temperatures, or accept the extrapolation with --allow-extrapolation",
        span_c[0], span_c[1]
    )]
    Extrapolation {
        /// The probe.
        probe: String,
        /// The survey temperature furthest outside, °C.
        value_c: f64,
        /// The calibration's span, °C.
        span_c: [f64; 2],
    },
    /// A probe's readings are not as long as the first probe's.
    #[error(transparent)]
    Correct(ModelError),
    /// The corrected series do not fit the gradient buffers.
    #[error(transparent)]
    Gradient(AlignError),
    /// The survey's vector units are not declared and a probe's corrected field lies outside
    /// 1 000–100 000 nT: the readings are in another unit, or the calibration is not this
    /// survey's (declare `units:` of the vector source, `units: nT` when the field really is
    /// outside the range).
    #[error("{}", units_message(probe, *median_total_nt, *median_reading))]
    Units {
        /// The probe whose field is implausible.
        probe: String,
        /// The median corrected total field of the first chunk, nT.
        median_total_nt: f64,
        /// The median magnitude of the same readings as read, in the file's (undeclared) units.
        median_reading: f64,
    },
    /// Gradients were asked of a calibration whose probes were not aligned
    /// ([`SurveyCorrection::require_aligned`]).
    #[error(
        "{}: {} not aligned, so the gradients would be wrong; calibrate them with alignment",
        calibration.display(),
        probes_are(probes)
    )]
    Unaligned {
        /// The calibration file.
        calibration: PathBuf,
        /// The probes without an alignment.
        probes: Vec<String>,
    },
    /// After calibration and alignment a probe's field disagrees with the reference probe's by far
    /// more than a gradient explains: an axis swapped or inverted in the survey, or a probe that
    /// failed during it (docs/formats.md, "Checks of the survey"). Boxed: it carries the
    /// message's numbers.
    #[error(transparent)]
    Disagreement(Box<Disagreement>),
    /// The session's vector file could not be read.
    #[cfg(feature = "session")]
    #[error(transparent)]
    Read(#[from] fluxcal_read::SessionError),
}

/// The output columns of probes `names` after `t`, each with what gives it (for a clash's message).
fn output_columns<S: AsRef<str>>(names: &[S]) -> Vec<(String, String)> {
    let mut columns = Vec::new();
    for n in names {
        let n = n.as_ref();
        columns.extend(["x", "y", "z", "f"].map(|c| (format!("{n}_{c}"), format!("probe {n}"))));
    }
    for pair in names.windows(2) {
        let (a, b) = (pair[0].as_ref(), pair[1].as_ref());
        columns.extend(["x", "y", "z"].map(|c| {
            (
                format!("grad_{a}_{b}_{c}"),
                format!("the gradient {a} – {b}"),
            )
        }));
    }
    columns
}

/// Refuses probe names whose output columns clash ([`ApplyError::ColumnClash`]), before any work.
fn refuse_column_clash(names: &[&str], session: &Path) -> Result<(), ApplyError> {
    let mut seen: std::collections::HashMap<String, String> = std::collections::HashMap::new();
    seen.insert("t".into(), "the time column".into());
    for (column, source) in output_columns(names) {
        if let Some(first) = seen.get(&column) {
            return Err(ApplyError::ColumnClash {
                session: session.to_path_buf(),
                column,
                first: first.clone(),
                second: source,
            });
        }
        seen.insert(column, source);
    }
    Ok(())
}

fn units_message(probe: &str, median_total_nt: f64, median_reading: f64) -> String {
    match fluxcal_model::Units::guess(median_reading) {
        None => format!(
            "probe {probe}: the calibration takes the median field from {median_reading:.0} to {median_total_nt:.4e} nT (outside 1 000–100 000 nT); it does not fit this survey"
        ),
        Some(fluxcal_model::Units::Counts) => format!(
            "probe {probe}'s corrected field has median {median_total_nt:.4e} nT, outside 1 000–100 000 nT: declare the vector file's units (vector: (…, units: …))"
        ),
        Some(u) => format!(
            "probe {probe}'s corrected field has median {median_total_nt:.4e} nT, outside 1 000–100 000 nT: the vector file looks like {u}; declare units: {u}"
        ),
    }
}

/// A probe whose corrected field disagrees with the reference probe's ([`ApplyError::Disagreement`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", disagreement_message(self))]
pub struct Disagreement {
    /// The probe named.
    pub probe: String,
    /// The probe it was compared with.
    pub reference: String,
    /// Median over the epochs of `|B_probe − B_reference| / |B_reference|`.
    pub median_ratio: f64,
    /// Epochs the median was taken over (the survey's first, or those of `later`).
    pub epochs: usize,
    /// The bar it exceeds ([`crate::agreement::DISAGREEMENT_BAR`]).
    pub bar: f64,
    /// Median of the part of `B_probe − B_reference` across `B_reference`, as a fraction of
    /// |B_reference| (≈ the angle between them, rad).
    pub median_across: f64,
    /// Median of the part along `B_reference` (the magnitudes' relative difference).
    pub median_along: f64,
    /// Refused because the probe's field is turned from the reference's with their magnitudes
    /// agreeing (a wrong alignment), not for the size of the difference.
    pub turned: bool,
    /// The session description the columns come from.
    pub session: PathBuf,
    /// The fault a rewiring undoes, in words ("x and y swapped"), when one does.
    pub fault: Option<String>,
    /// The new columns of the session description that undo it (`x = 'p3_y', y = 'p3_x'`).
    pub mapping: Option<String>,
    /// The median ratio with that rewiring.
    pub fixed_ratio: Option<f64>,
    /// Only two probes compared: either may be the miswired one.
    pub two_probes: bool,
    /// A window after the survey's first, which agreed (a probe or cable that failed during the
    /// survey, not a wiring mistake); `None` for the survey's first window.
    pub later: Option<LaterWindow>,
}

/// Where in the survey a later window's disagreement lies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaterWindow {
    /// The window's first epoch, s.
    pub from_time_s: f64,
    /// The middle epoch of the last window that agreed, s: a fault that persists began after it
    /// (a window fails only when most of its epochs do).
    pub agreed_until_s: f64,
}

fn disagreement_message(e: &Disagreement) -> String {
    let Disagreement {
        probe,
        reference,
        median_ratio,
        epochs,
        bar,
        session,
        fault,
        mapping,
        fixed_ratio,
        two_probes,
        later,
        median_across,
        median_along,
        turned,
    } = e;
    if *turned {
        return turn_message(e, *median_across, *median_along);
    }
    let file = session.file_name().map_or_else(
        || session.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    );
    if let Some(LaterWindow {
        from_time_s,
        agreed_until_s,
    }) = later
    {
        return format!(
            "{probe} disagrees with {reference} by {:.0} % of the field by t = {from_time_s:.2} s: \
             did a probe or its cable fail? end the vector file before t = {agreed_until_s:.2} s\n  \
             (they agreed until t = {agreed_until_s:.2} s at least; median of {epochs} epochs of \
             |B_{probe} − B_{reference}| / |B_{reference}| from t = {from_time_s:.2} s on; refused \
             above {:.0} %)",
            100.0 * median_ratio,
            100.0 * bar
        );
    }
    let fix = match (fault, mapping) {
        (Some(fault), Some(mapping)) => format!("{fault}? map {mapping} in {file}"),
        _ => format!("check {probe}'s columns in {file} (a swapped or inverted axis?)"),
    };
    let head = format!(
        "{probe} disagrees with {reference} by {:.0} % of the field",
        100.0 * median_ratio
    );
    let measured = format!("median of {epochs} epochs; aligned probes agree within 1 %");
    let mut detail = format!(
        "|B_{probe} − B_{reference}| / |B_{reference}| after calibration and alignment; refused above {:.0} %",
        100.0 * bar
    );
    if let Some(r) = fixed_ratio {
        detail.push_str(&format!("; {:.3} % so mapped", 100.0 * r));
    }
    if *two_probes {
        detail.push_str("; with two probes the fault may be the other's");
    }
    // The first line (after "error: ") stays within 160 characters: the measurement moves to the
    // second when long names would push the fix out.
    let first = format!("{head} ({measured}): {fix}");
    if first.chars().count() <= 150 {
        format!("{first}\n  ({detail})")
    } else {
        format!("{head}: {fix}\n  ({measured}; {detail})")
    }
}

/// A probe refused as turned ([`crate::agreement::ProbeAgreement::turned`]).
fn turn_message(e: &Disagreement, across: f64, along: f64) -> String {
    let (probe, reference) = (&e.probe, &e.reference);
    let angle_deg = across.asin().to_degrees();
    let detail = format!(
        "median of {} epochs: across the field {:.3} % of |B_{reference}|, along it {:.4} %; \
         refused above {} rad across and {}× the part along",
        e.epochs,
        100.0 * across,
        100.0 * along,
        crate::agreement::TURN_BAR,
        crate::agreement::TURN_GAIN
    );
    match e.later {
        Some(LaterWindow {
            from_time_s,
            agreed_until_s,
        }) => format!(
            "{probe}'s field turned {angle_deg:.2}° from {reference}'s by t = {from_time_s:.2} s \
             at equal magnitudes: did {probe} move in its mount? end the vector file before \
             t = {agreed_until_s:.2} s\n  (they agreed until t = {agreed_until_s:.2} s at least; \
             {detail})"
        ),
        None => format!(
            "{probe}'s field is turned {angle_deg:.2}° from {reference}'s at equal magnitudes: is \
             {probe}'s alignment in the calibration file transposed, or another mounting's? \
             recalibrate\n  ({detail})"
        ),
    }
}

/// The first probe whose median corrected total field lies outside 1 000–100 000 nT, as an
/// error naming the unit its raw readings look like, or the calibration when they look like nT (docs/formats.md, "Units"). Corrected, not
/// raw, magnitudes are judged: a sensor's offsets can rival the field.
#[cfg_attr(not(feature = "session"), allow(dead_code))]
fn units_error(
    names: &[String],
    raw_nt: &[Vec<Vec3>],
    buffers: &ChunkBuffers,
) -> Option<ApplyError> {
    (0..names.len()).find_map(|probe| {
        let median_total_nt = fluxcal_model::median(&mut buffers.total_nt(probe).to_vec());
        fluxcal_model::Units::guess(median_total_nt)?;
        let mut raw: Vec<f64> = raw_nt
            .get(probe)?
            .iter()
            .map(fluxcal_model::linalg::norm)
            .collect();
        Some(ApplyError::Units {
            probe: names[probe].clone(),
            median_total_nt,
            median_reading: fluxcal_model::median(&mut raw),
        })
    })
}

/// How far outside its calibration's temperature span a probe's survey temperature may go
/// without `--allow-extrapolation`, °C.
pub const EXTRAPOLATION_LIMIT_C: f64 = 5.0;

/// A probe's thermal calibration as applied: the model, then the alignment.
#[derive(Clone, Debug)]
struct ThermalProbe {
    model: ThermalModel,
    rotation: Rotation,
    span_c: [f64; 2],
}

impl ThermalProbe {
    /// The entry's thermal correction, when it has one.
    fn of(entry: &fluxcal_calfile::SensorCalibration) -> Result<Option<ThermalProbe>, ModelError> {
        let (Some(model), Some(t)) = (entry.thermal_model(), entry.thermal.as_ref()) else {
            return Ok(None);
        };
        let rotation = match entry.alignment {
            Some(m) => Rotation::from_matrix(m)?,
            None => Rotation::IDENTITY,
        };
        Ok(Some(ThermalProbe {
            model,
            rotation,
            span_c: t.span_c,
        }))
    }

    /// Corrects `raw` at the temperatures `t_c` (one per reading) into `out`.
    fn correct_into(&self, raw: &[Vec3], t_c: &[f64], out: &mut [Vec3]) {
        for ((bm, &t), o) in raw.iter().zip(t_c).zip(out.iter_mut()) {
            let bt = self.model.correct(bm, t);
            *o = fluxcal_model::rotation::apply(self.rotation.matrix(), &bt);
        }
    }
}

/// A calibration bound to the probes of a survey: one correction (error model, then alignment
/// into the common frame) per probe, and the baselines of consecutive probes when there are
/// several.
#[derive(Clone, Debug)]
pub struct SurveyCorrection {
    names: Vec<String>,
    correctors: Vec<Correction>,
    baselines: Option<Baselines>,
    /// Whether any probe's calibration is in raw counts (then no field in nT is expected).
    in_counts: bool,
    unaligned: Vec<String>,
    /// Doubts found before reading ([`SurveyCorrection::warnings`]).
    warnings: Vec<String>,
    /// The probe the others are compared with: the calibration's reference probe, or the first.
    reference: usize,
    /// Where the probes' columns were named, and the columns (when from a session description).
    session: PathBuf,
    columns: Option<Vec<[String; 3]>>,
    /// Per probe, its thermal correction (thermal calibrations only).
    thermal: Vec<Option<ThermalProbe>>,
    /// The survey temperature declared for every probe without a temperature column, °C.
    declared_temperature_c: Option<f64>,
    /// Temperatures more than [`EXTRAPOLATION_LIMIT_C`] outside a calibration's span are
    /// corrected instead of refused.
    allow_extrapolation: bool,
    calibration_path: PathBuf,
}

impl SurveyCorrection {
    /// The calibration of each probe `names[i]` at `positions_m[i]` (m, common frame, in order
    /// along the bar), taken from `calibration`; `calibration_path` and `positions_source` only
    /// name the files in errors.
    pub fn new(
        calibration: &CalibrationFile,
        calibration_path: &Path,
        names: &[&str],
        positions_m: &[[f64; 3]],
        positions_source: &Path,
    ) -> Result<SurveyCorrection, ApplyError> {
        refuse_column_clash(names, positions_source)?;
        let correctors = names
            .iter()
            .map(|name| {
                let entry = calibration.require(name, calibration_path)?;
                entry.correction().map_err(|source| ApplyError::Sensor {
                    calibration: calibration_path.to_path_buf(),
                    sensor: name.to_string(),
                    source,
                })
            })
            .collect::<Result<Vec<_>, ApplyError>>()?;
        let thermal = names
            .iter()
            .map(|name| {
                let entry = calibration.require(name, calibration_path)?;
                ThermalProbe::of(entry).map_err(|source| ApplyError::Sensor {
                    calibration: calibration_path.to_path_buf(),
                    sensor: name.to_string(),
                    source,
                })
            })
            .collect::<Result<Vec<_>, ApplyError>>()?;
        let baselines = if names.len() > 1 {
            Some(
                Baselines::new(positions_m).map_err(|source| ApplyError::Positions {
                    session: positions_source.to_path_buf(),
                    source,
                })?,
            )
        } else {
            None
        };
        let in_counts = names.iter().any(|name| {
            calibration
                .sensor(name)
                .is_some_and(|e| e.units == Some(fluxcal_model::Units::Counts))
        });
        // Without an alignment each probe stays in its own frame, and a gradient of two frames
        // is off by about |B| × their relative mounting angle / baseline.
        let unaligned = if names.len() > 1 {
            names
                .iter()
                .filter(|n| calibration.sensor(n).is_some_and(|s| s.alignment.is_none()))
                .map(|n| n.to_string())
                .collect()
        } else {
            Vec::new()
        };
        let reference = calibration
            .reference_sensor
            .as_deref()
            .and_then(|r| names.iter().position(|n| *n == r))
            .unwrap_or(0);
        Ok(SurveyCorrection {
            names: names.iter().map(|n| n.to_string()).collect(),
            correctors,
            baselines,
            in_counts,
            unaligned,
            reference,
            session: positions_source.to_path_buf(),
            columns: None,
            warnings: crate::survey_checks::position_warnings(calibration, names, positions_m),
            thermal,
            declared_temperature_c: None,
            allow_extrapolation: false,
            calibration_path: calibration_path.to_path_buf(),
        })
    }

    /// Every probe of `calibration`, in the file's order (along the bar), at the positions the
    /// file holds: a calibration in memory, with no file to name in errors. A probe without a
    /// position is refused when there are several ([`ApplyError::NoPosition`]).
    pub fn from_calibration(calibration: &CalibrationFile) -> Result<SurveyCorrection, ApplyError> {
        let names: Vec<&str> = calibration
            .sensors
            .iter()
            .map(|s| s.name.as_str())
            .collect();
        SurveyCorrection::from_calibration_for(calibration, &names, None)
    }

    /// The probes `names` of `calibration` (in order along the bar), at `positions_m` (m, common
    /// frame) or, when `None`, at the positions the file holds. A position that disagrees with the
    /// file's by more than a nanometre is refused ([`ApplyError::PositionMismatch`]).
    pub fn from_calibration_for(
        calibration: &CalibrationFile,
        names: &[&str],
        positions_m: Option<&[Vec3]>,
    ) -> Result<SurveyCorrection, ApplyError> {
        const SAME_PLACE_M: f64 = 1e-9;
        let source = Path::new(IN_MEMORY);
        if let Some(given) = positions_m
            && given.len() != names.len()
        {
            return Err(ApplyError::Probes {
                given: given.len(),
                expected: names.len(),
            });
        }
        let mut positions = Vec::with_capacity(names.len());
        for (i, name) in names.iter().enumerate() {
            let calibrated = calibration.require(name, source)?.position;
            let position = match (positions_m.map(|p| p[i]), calibrated) {
                (Some(given), Some(calibrated))
                    if (0..3).any(|k| (given[k] - calibrated[k]).abs() > SAME_PLACE_M) =>
                {
                    return Err(ApplyError::PositionMismatch {
                        probe: name.to_string(),
                        given_m: given,
                        calibrated_m: calibrated,
                    });
                }
                (Some(given), _) => given,
                (None, Some(calibrated)) => calibrated,
                (None, None) if names.len() > 1 => {
                    return Err(ApplyError::NoPosition {
                        probe: name.to_string(),
                    });
                }
                (None, None) => [0.0; 3],
            };
            positions.push(position);
        }
        SurveyCorrection::new(calibration, source, names, &positions, source)
    }

    /// Declares the probes' survey temperature, °C, for a thermal calibration applied to a
    /// survey without temperature columns (`apply --temperature-c`).
    pub fn with_declared_temperature(mut self, t_c: Option<f64>) -> Self {
        self.declared_temperature_c = t_c;
        self
    }

    /// Corrects temperatures far outside a calibration's span instead of refusing them
    /// (`apply --allow-extrapolation`).
    pub fn allowing_extrapolation(mut self, allow: bool) -> Self {
        self.allow_extrapolation = allow;
        self
    }

    /// Whether any probe's calibration has temperature terms.
    pub fn is_thermal(&self) -> bool {
        self.thermal.iter().any(Option::is_some)
    }

    /// The thermal probes' temperatures for a chunk of `rows` readings: the survey's columns,
    /// else the declared temperature; refused when there are neither, or (without
    /// `allow_extrapolation`) when a temperature lies too far outside the calibration's span.
    /// Returns the names of the probes whose temperatures lie that far out.
    #[allow(clippy::type_complexity)] // per probe its temperatures, and the probes far out
    fn thermal_temperatures(
        &self,
        rows: usize,
        survey_c: Option<&[Vec<f64>]>,
    ) -> Result<(Vec<Option<Vec<f64>>>, Vec<String>), ApplyError> {
        let mut out = Vec::with_capacity(self.thermal.len());
        let mut outside = Vec::new();
        for (i, probe) in self.thermal.iter().enumerate() {
            let Some(probe) = probe else {
                out.push(None);
                continue;
            };
            let t: Vec<f64> = match (survey_c.and_then(|s| s.get(i)), self.declared_temperature_c) {
                (Some(t), _) => t.clone(),
                (None, Some(d)) => vec![d; rows],
                (None, None) => {
                    return Err(ApplyError::NoSurveyTemperature {
                        calibration: self.calibration_path.clone(),
                        probe: self.names[i].clone(),
                    });
                }
            };
            let [lo, hi] = probe.span_c;
            let worst = t.iter().copied().max_by(|a, b| {
                let out_by = |x: f64| (lo - x).max(x - hi);
                out_by(*a).total_cmp(&out_by(*b))
            });
            if let Some(w) = worst
                && (w < lo - EXTRAPOLATION_LIMIT_C || w > hi + EXTRAPOLATION_LIMIT_C)
            {
                if !self.allow_extrapolation {
                    return Err(ApplyError::Extrapolation {
                        probe: self.names[i].clone(),
                        value_c: w,
                        span_c: probe.span_c,
                    });
                }
                outside.push(self.names[i].clone());
            }
            out.push(Some(t));
        }
        Ok((out, outside))
    }

    /// [`SurveyCorrection::apply_into`] with each probe's survey temperatures (`survey_c[i]`,
    /// one per reading, °C): the thermal probes are corrected at them (or at the declared
    /// temperature). Returns the probes whose temperatures lie more than
    /// [`EXTRAPOLATION_LIMIT_C`] outside their calibration's span (allowed only with
    /// [`SurveyCorrection::allowing_extrapolation`]).
    pub fn apply_at_temperatures<R: AsRef<[Vec3]>>(
        &self,
        field_nt: &[R],
        survey_c: Option<&[Vec<f64>]>,
        buffers: &mut ChunkBuffers,
    ) -> Result<Vec<String>, ApplyError> {
        if !self.is_thermal() {
            self.apply_into(field_nt, buffers)?;
            return Ok(Vec::new());
        }
        let rows = field_nt.first().map_or(0, |r| r.as_ref().len());
        let (temperatures, outside) = self.thermal_temperatures(rows, survey_c)?;
        buffers.fill_with(
            field_nt,
            &self.correctors,
            self.baselines.as_ref(),
            Some((&self.thermal, &temperatures)),
        )?;
        Ok(outside)
    }

    /// Doubts about this survey found before any reading ([`crate::survey_checks`]): probe
    /// positions that disagree with the calibration's.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// [`SurveyCorrection::new`] for the sensors of a session description read from
    /// `session_path`.
    pub fn for_session(
        calibration: &CalibrationFile,
        calibration_path: &Path,
        spec: &SessionSpec,
        session_path: &Path,
    ) -> Result<SurveyCorrection, ApplyError> {
        let names: Vec<&str> = spec.sensors.iter().map(|s| s.name.as_str()).collect();
        let positions: Vec<[f64; 3]> = spec.sensors.iter().map(|s| s.position).collect();
        let mut correction = SurveyCorrection::new(
            calibration,
            calibration_path,
            &names,
            &positions,
            session_path,
        )?;
        correction.columns = Some(
            spec.sensors
                .iter()
                .map(|s| [s.x.clone(), s.y.clone(), s.z.clone()])
                .collect(),
        );
        Ok(correction)
    }

    /// The agreement check of these probes ([`crate::agreement`]): every aligned probe against the
    /// reference probe. `None` for a single probe, or when the reference probe has no alignment
    /// (unaligned frames differ by the mounting angles, which the check would take for a fault).
    pub fn agreement_check(&self) -> Option<AgreementCheck> {
        if self.names.len() < 2 || self.unaligned.contains(&self.names[self.reference]) {
            return None;
        }
        let checked: Vec<usize> = (0..self.names.len())
            .filter(|&i| i != self.reference && !self.unaligned.contains(&self.names[i]))
            .collect();
        (!checked.is_empty())
            .then(|| AgreementCheck::new(self.names.len(), self.reference, checked))
    }

    /// The verdict of a check fed with this survey's chunks: the probe that disagrees, with the
    /// rewiring of its columns that fixes it when one does. `later`: a window after the survey's
    /// first (which agreed); no rewiring is looked for then (the wiring was right).
    pub fn check_agreement(
        &self,
        check: &AgreementCheck,
        later: Option<LaterWindow>,
    ) -> Result<(), ApplyError> {
        let correctors: &[Correction] = if later.is_some() {
            &[]
        } else {
            &self.correctors
        };
        let Some((blame, rewiring)) = check.fault(correctors) else {
            return Ok(());
        };
        let name = |i: usize| self.names.get(i).cloned().unwrap_or_default();
        let mapping = rewiring.and_then(|r| {
            let columns = self.columns.as_ref()?.get(blame.probe)?;
            Some(crate::wiring::mapping(columns, &r.fix))
        });
        Err(ApplyError::Disagreement(Box::new(Disagreement {
            probe: name(blame.probe),
            reference: name(blame.against),
            median_ratio: blame.median_ratio,
            epochs: blame.epochs,
            bar: crate::agreement::DISAGREEMENT_BAR,
            median_across: blame.median_across,
            median_along: blame.median_along,
            turned: blame.turned(),
            session: self.session.clone(),
            fault: rewiring.map(|r| r.fix.fault()),
            fixed_ratio: mapping.as_ref().and(rewiring.map(|r| r.median_ratio)),
            mapping,
            two_probes: self.names.len() == 2,
            later,
        })))
    }

    /// The probes, in order along the bar.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The probes whose calibration has no alignment (`calibrate --no-align`), when there are
    /// gradients (two probes or more): their gradients mix frames.
    pub fn unaligned_probes(&self) -> &[String] {
        &self.unaligned
    }

    /// Refuses gradients from probes without an alignment ([`SurveyCorrection::unaligned_probes`]);
    /// `calibration_path` names the file in the error.
    pub fn require_aligned(&self, calibration_path: &Path) -> Result<(), ApplyError> {
        if self.unaligned.is_empty() {
            Ok(())
        } else {
            Err(ApplyError::Unaligned {
                calibration: calibration_path.to_path_buf(),
                probes: self.unaligned.clone(),
            })
        }
    }

    /// The columns of [`ChunkBuffers::columns`] after the time column `t`, as `fluxcal apply`
    /// names them: per probe `NAME_x, NAME_y, NAME_z` (nT, common frame) and `NAME_f` (total
    /// field, nT), then per consecutive pair `grad_A_B_x, _y, _z` (nT/m).
    pub fn column_names(&self) -> Vec<String> {
        output_columns(&self.names)
            .into_iter()
            .map(|(column, _)| column)
            .collect()
    }

    /// Applies the calibration to in-memory readings: `field_nt[i]` holds probe `i`'s (x, y, z)
    /// readings, nT, all of one length.
    pub fn apply<R: AsRef<[Vec3]>>(&self, field_nt: &[R]) -> Result<ChunkBuffers, ApplyError> {
        let mut buffers = self.buffers();
        buffers.fill(field_nt, &self.correctors, self.baselines.as_ref())?;
        Ok(buffers)
    }

    /// Empty buffers of this survey's shape, for [`SurveyCorrection::apply_into`].
    pub fn buffers(&self) -> ChunkBuffers {
        let probes = self.names.len();
        ChunkBuffers::new(probes, probes.saturating_sub(1))
    }

    /// [`SurveyCorrection::apply`] into reused buffers (from [`SurveyCorrection::buffers`]).
    pub fn apply_into<R: AsRef<[Vec3]>>(
        &self,
        field_nt: &[R],
        buffers: &mut ChunkBuffers,
    ) -> Result<(), ApplyError> {
        if self.is_thermal() {
            return self
                .apply_at_temperatures(field_nt, None, buffers)
                .map(|_| ());
        }
        buffers.fill(field_nt, &self.correctors, self.baselines.as_ref())
    }
}

/// What errors of a calibration in memory name in place of a file.
const IN_MEMORY: &str = "the calibration";

/// "probe p2 is", "probes p1, p2 are" or, for a long list, "probes p1, p2, p3 and 13 more are".
fn probes_are(names: &[String]) -> String {
    const LISTED: usize = 4;
    match names {
        [one] => format!("probe {one} is"),
        few if few.len() <= LISTED => format!("probes {} are", few.join(", ")),
        many => format!(
            "probes {} and {} more are",
            many[..LISTED - 1].join(", "),
            many.len() - (LISTED - 1)
        ),
    }
}

/// Per-chunk buffers, reused: corrected vectors per probe, gradients per pair, and the flat
/// columns written out.
#[derive(Clone, Debug, Default)]
pub struct ChunkBuffers {
    corrected: Vec<Vec<[f64; 3]>>,
    gradients: Vec<Vec<[f64; 3]>>,
    flat: Vec<Vec<f64>>,
}

impl ChunkBuffers {
    fn new(probes: usize, pairs: usize) -> Self {
        ChunkBuffers {
            corrected: vec![Vec::new(); probes],
            gradients: vec![Vec::new(); pairs],
            flat: vec![Vec::new(); 4 * probes + 3 * pairs],
        }
    }

    fn fill<R: AsRef<[Vec3]>>(
        &mut self,
        raw: &[R],
        correctors: &[Correction],
        baselines: Option<&Baselines>,
    ) -> Result<(), ApplyError> {
        self.fill_with(raw, correctors, baselines, None)
    }

    /// [`ChunkBuffers::fill`], the thermal probes corrected at their temperatures.
    #[allow(clippy::type_complexity)] // per probe: its thermal correction, its temperatures
    fn fill_with<R: AsRef<[Vec3]>>(
        &mut self,
        raw: &[R],
        correctors: &[Correction],
        baselines: Option<&Baselines>,
        thermal: Option<(&[Option<ThermalProbe>], &[Option<Vec<f64>>])>,
    ) -> Result<(), ApplyError> {
        if raw.len() != correctors.len() || self.corrected.len() != correctors.len() {
            return Err(ApplyError::Probes {
                given: raw.len(),
                expected: correctors.len(),
            });
        }
        let rows = raw.first().map_or(0, |r| r.as_ref().len());
        for (i, ((out, readings), c)) in self
            .corrected
            .iter_mut()
            .zip(raw)
            .zip(correctors)
            .enumerate()
        {
            out.resize(rows, [0.0; 3]);
            let at_temperature = thermal.and_then(|(probes, temperatures)| {
                Some((probes.get(i)?.as_ref()?, temperatures.get(i)?.as_ref()?))
            });
            match at_temperature {
                Some((probe, t_c)) if readings.as_ref().len() == rows && t_c.len() == rows => {
                    probe.correct_into(readings.as_ref(), t_c, out);
                }
                _ => c
                    .apply_into(readings.as_ref(), out)
                    .map_err(ApplyError::Correct)?,
            }
        }
        if let Some(b) = baselines {
            for g in &mut self.gradients {
                g.resize(rows, [0.0; 3]);
            }
            let fields: Vec<&[[f64; 3]]> = self.corrected.iter().map(Vec::as_slice).collect();
            let mut outs: Vec<&mut [[f64; 3]]> =
                self.gradients.iter_mut().map(Vec::as_mut_slice).collect();
            b.gradients_into(&fields, &mut outs)
                .map_err(ApplyError::Gradient)?;
        }
        // `flat` has 4 columns per probe and 3 per pair (`new`), so `col + k` stays in bounds.
        let mut col = 0;
        for probe in &self.corrected {
            for k in 0..4 {
                let flat = &mut self.flat[col + k];
                flat.clear();
                flat.extend(probe.iter().map(|v| if k < 3 { v[k] } else { norm(v) }));
            }
            col += 4;
        }
        for pair in &self.gradients {
            for k in 0..3 {
                let flat = &mut self.flat[col + k];
                flat.clear();
                flat.extend(pair.iter().map(|v| v[k]));
            }
            col += 3;
        }
        Ok(())
    }

    /// Samples held.
    pub fn rows(&self) -> usize {
        self.corrected.first().map_or(0, Vec::len)
    }

    /// Probe `probe`'s corrected vectors, nT (common frame); empty for a probe out of range.
    pub fn corrected_nt(&self, probe: usize) -> &[[f64; 3]] {
        self.corrected.get(probe).map_or(&[], Vec::as_slice)
    }

    /// Probe `probe`'s total field `|B|`, nT; empty for a probe out of range.
    pub fn total_nt(&self, probe: usize) -> &[f64] {
        if probe >= self.corrected.len() {
            return &[];
        }
        self.flat.get(4 * probe + 3).map_or(&[], Vec::as_slice)
    }

    /// The gradient of the consecutive pair (`pair`, `pair + 1`), nT/m (common frame): the
    /// component differences over the baseline length; empty for a pair out of range.
    pub fn gradient_nt_per_m(&self, pair: usize) -> &[[f64; 3]] {
        self.gradients.get(pair).map_or(&[], Vec::as_slice)
    }

    /// The flat columns, in the order of [`SurveyCorrection::column_names`].
    pub fn columns(&self) -> impl Iterator<Item = &[f64]> {
        self.flat.iter().map(Vec::as_slice)
    }
}

#[cfg(feature = "session")]
pub use session::{CorrectedChunk, CorrectedChunks, apply_session};

#[cfg(feature = "session")]
mod session {
    use std::path::{Path, PathBuf};

    use fluxcal_calfile::CalibrationFile;
    use fluxcal_prep::SessionSpec;
    use fluxcal_read::{SkipReport, VectorChunks, read_spec, vector_chunks};

    use super::{AgreementCheck, ApplyError, ChunkBuffers, LaterWindow, SurveyCorrection};
    use crate::agreement::AGREEMENT_WINDOW;
    use fluxcal_model::Vec3;

    /// One chunk of a session, calibrated.
    #[derive(Clone, Debug, Default)]
    pub struct CorrectedChunk {
        /// Index of the chunk's first sample among the samples kept so far.
        pub first_sample: u64,
        /// Sample times, s.
        pub time_s: Vec<f64>,
        /// Rows dropped while reading this chunk (missing-value markers).
        pub skipped: SkipReport,
        /// The corrected vectors, total fields and gradients.
        pub data: ChunkBuffers,
        /// Per probe, each sample's own temperature, °C, when the survey gives them (`None`: the
        /// survey names no temperature columns).
        pub temperature_c: Option<Vec<Vec<f64>>>,
    }

    /// The vector file of a session, calibrated chunk by chunk; see [`apply_session`]. After an
    /// error it ends.
    #[derive(Debug)]
    pub struct CorrectedChunks {
        correction: SurveyCorrection,
        chunks: VectorChunks,
        /// Whether the first chunk still has to show a field in nT (units not declared).
        check_units: bool,
        /// Whether the first chunk's field is still to be compared with Earth's (nT surveys).
        check_field: bool,
        /// Doubts about the survey's field ([`CorrectedChunks::warnings`]).
        warnings: Vec<String>,
        /// Probes whose survey temperatures lay far outside their calibration's span (allowed
        /// by `--allow-extrapolation`), in the order found.
        extrapolated: Vec<String>,
        /// The agreement of the probes over the current window, until it is judged.
        agreement: Option<AgreementCheck>,
        /// Whether the agreement is checked at all (not with `--allow-disagreement`).
        agreement_enabled: bool,
        /// The current window's first epoch and, once reached, its middle one, s.
        window_from_s: f64,
        window_middle_s: Option<f64>,
        /// After a window agreed, its middle epoch, s: later windows are then judged as such.
        agreed_until_s: Option<f64>,
    }

    /// Applies `calibration` (read from `calibration_path`) to the session described by the RON
    /// file `session_path`, in chunks of `chunk_rows` samples (at least 1).
    ///
    /// ```no_run
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// use std::path::Path;
    /// let cal_path = Path::new("calibration.json");
    /// let calibration = fluxcal::CalibrationFile::load(cal_path)?;
    /// for chunk in fluxcal::apply::apply_session(&calibration, cal_path, Path::new("survey.ron"), 65_536)? {
    ///     let chunk = chunk?;
    ///     println!("{} samples, first gradient {:?} nT/m", chunk.time_s.len(), chunk.data.gradient_nt_per_m(0).first());
    /// }
    /// # Ok(())
    /// # }
    /// ```
    pub fn apply_session(
        calibration: &CalibrationFile,
        calibration_path: &Path,
        session_path: &Path,
        chunk_rows: usize,
    ) -> Result<CorrectedChunks, ApplyError> {
        let spec = read_spec(session_path)?;
        let base_dir = session_path.parent().map(PathBuf::from).unwrap_or_default();
        let correction =
            SurveyCorrection::for_session(calibration, calibration_path, &spec, session_path)?;
        correction.chunks(&spec, &base_dir, chunk_rows)
    }

    impl SurveyCorrection {
        /// Streams the vector file of `spec` (paths relative to `base_dir`) in chunks of
        /// `chunk_rows` samples and calibrates each.
        pub fn chunks(
            self,
            spec: &SessionSpec,
            base_dir: &Path,
            chunk_rows: usize,
        ) -> Result<CorrectedChunks, ApplyError> {
            Ok(CorrectedChunks {
                chunks: vector_chunks(spec, base_dir, chunk_rows)?,
                check_units: spec.vector.units.is_none() && !self.in_counts,
                check_field: !self.in_counts,
                warnings: Vec::new(),
                extrapolated: Vec::new(),
                agreement: self.agreement_check(),
                agreement_enabled: true,
                window_from_s: f64::NAN,
                window_middle_s: None,
                agreed_until_s: None,
                correction: self,
            })
        }
    }

    impl CorrectedChunks {
        /// The calibration applied.
        pub fn correction(&self) -> &SurveyCorrection {
            &self.correction
        }

        /// Doubts about the survey's field, known once the first chunk is read
        /// ([`crate::survey_checks::field_warnings`]).
        pub fn warnings(&self) -> &[String] {
            &self.warnings
        }

        /// Bytes of the vector file read so far and its size, for a progress bar.
        pub fn progress(&self) -> (u64, u64) {
            self.chunks.progress()
        }

        /// Probes corrected at temperatures more than [`super::EXTRAPOLATION_LIMIT_C`] outside
        /// their calibration's span (`--allow-extrapolation`), so far.
        pub fn extrapolated(&self) -> &[String] {
            &self.extrapolated
        }

        /// Leaves out the agreement check (`apply --allow-disagreement`: the probes really see
        /// fields that different).
        pub fn without_agreement_check(mut self) -> Self {
            self.agreement = None;
            self.agreement_enabled = false;
            self
        }

        /// Judges the current window's agreement: it is full, or the survey ended (a later
        /// window is judged then only when it holds a quarter of a window: a short tail where
        /// probes are being unplugged is not the survey).
        fn judge_agreement(&mut self, ended: bool) -> Result<(), ApplyError> {
            let Some(check) = self.agreement.take() else {
                return Ok(());
            };
            let later = self.agreed_until_s.map(|agreed_until_s| LaterWindow {
                from_time_s: self.window_from_s,
                agreed_until_s,
            });
            if ended && later.is_some() && check.epochs() < AGREEMENT_WINDOW / 4 {
                return Ok(());
            }
            self.correction.check_agreement(&check, later)?;
            self.agreed_until_s = Some(self.window_middle_s.unwrap_or(self.window_from_s));
            Ok(())
        }

        /// Feeds one calibrated chunk to the agreement windows, judging each as it fills and
        /// beginning the next within the same chunk, so no epoch goes unchecked.
        fn feed_agreement(
            &mut self,
            time_s: &[f64],
            raw: &[Vec<Vec3>],
            corrected: &[Vec<Vec3>],
        ) -> Result<(), ApplyError> {
            let mut from = 0;
            while from < time_s.len() {
                if self.agreement.is_none() {
                    if !self.agreement_enabled || self.agreed_until_s.is_none() {
                        return Ok(());
                    }
                    self.agreement = self.correction.agreement_check();
                    self.window_from_s = time_s[from];
                    self.window_middle_s = None;
                }
                let Some(check) = self.agreement.as_mut() else {
                    return Ok(());
                };
                let before = check.epochs();
                let took = check.add(raw, corrected, from);
                if took == 0 {
                    return Ok(());
                }
                let middle = AGREEMENT_WINDOW / 2;
                if before <= middle && before + took > middle {
                    self.window_middle_s = time_s.get(from + middle - before).copied();
                }
                from += took;
                if check.is_full() {
                    self.judge_agreement(false)?;
                }
            }
            Ok(())
        }

        /// The next chunk into `chunk`, reusing its buffers; `None` at the end. The probes'
        /// agreement ([`crate::agreement`]) is judged over windows of [`AGREEMENT_WINDOW`]
        /// epochs: the first's refusal (a wiring fault) comes with the chunk that fills it, or in
        /// place of the end when the survey is shorter; each later one, begun where the last
        /// ended, is judged likewise (a probe that failed during the survey).
        pub fn next_into(&mut self, chunk: &mut CorrectedChunk) -> Option<Result<(), ApplyError>> {
            let raw = match self.chunks.next() {
                Some(Ok(raw)) => raw,
                Some(Err(e)) => return Some(Err(e.into())),
                None => return self.judge_agreement(true).err().map(Err),
            };
            if chunk.data.corrected.len() != self.correction.names.len() {
                chunk.data = self.correction.buffers();
            }
            chunk.first_sample = raw.first_sample;
            chunk.skipped = raw.skipped;
            chunk.time_s = raw.time_s;
            chunk.temperature_c = raw.temperature_c;
            match self.correction.apply_at_temperatures(
                &raw.field_nt,
                chunk.temperature_c.as_deref(),
                &mut chunk.data,
            ) {
                Ok(outside) => {
                    for probe in outside {
                        if !self.extrapolated.contains(&probe) {
                            self.extrapolated.push(probe);
                        }
                    }
                }
                Err(e) => return Some(Err(e)),
            }
            if self.check_units && chunk.data.rows() > 0 {
                self.check_units = false;
                if let Some(e) =
                    super::units_error(&self.correction.names, &raw.field_nt, &chunk.data)
                {
                    return Some(Err(e));
                }
            }
            if self.check_field && chunk.data.rows() > 0 {
                self.check_field = false;
                self.warnings =
                    crate::survey_checks::field_warnings(&self.correction.names, &chunk.data);
            }
            if let Err(e) = self.feed_agreement(&chunk.time_s, &raw.field_nt, &chunk.data.corrected)
            {
                return Some(Err(e));
            }
            Some(Ok(()))
        }

        /// Calibrates every chunk into one reused buffer and hands each to `sink`; stops at the
        /// first error (the sink's or the calibration's).
        pub fn for_each_into<E: From<ApplyError>>(
            mut self,
            mut sink: impl FnMut(&CorrectedChunk) -> Result<(), E>,
        ) -> Result<(), E> {
            let mut chunk = CorrectedChunk::default();
            while let Some(filled) = self.next_into(&mut chunk) {
                filled?;
                sink(&chunk)?;
            }
            Ok(())
        }
    }

    impl Iterator for CorrectedChunks {
        type Item = Result<CorrectedChunk, ApplyError>;

        fn next(&mut self) -> Option<Self::Item> {
            let mut chunk = CorrectedChunk::default();
            self.next_into(&mut chunk).map(|r| r.map(|()| chunk))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fluxcal_calfile::{ErrorStats, ModelName, SensorCalibration};
    use fluxcal_model::{ErrorModel, ParameterSigma, Rotation};

    fn entry(name: &str, model: &ErrorModel, rotation: &Rotation) -> SensorCalibration {
        let stats = ErrorStats {
            rms_nt: 0.0,
            max_nt: 0.0,
        };
        let mut e = SensorCalibration::new(
            name,
            model,
            ModelName::Full,
            ParameterSigma::from_array(&[1e-6; ErrorModel::N_PARAMETERS]),
            fluxcal_model::ParameterMatrix::zeros(ModelName::Full.kind().count()),
            40,
            stats,
            stats,
        );
        e.alignment = Some(*rotation.matrix());
        e
    }

    /// Two probes with their own errors and mountings in a field linear over the bar: the
    /// corrected vectors are the field at each probe, the totals its modulus, the gradient `G d̂`.
    #[test]
    fn arrays_recover_the_field_and_its_gradient() {
        let models = [
            ErrorModel {
                scale: [1.004, 0.998, 1.002],
                theta: [0.01, -0.002, 0.004],
                offset: [120.0, -40.0, 25.0],
            },
            ErrorModel {
                scale: [0.997, 1.003, 1.001],
                theta: [-0.006, 0.003, 0.002],
                offset: [-60.0, 15.0, 80.0],
            },
        ];
        let rotations = [
            Rotation::IDENTITY,
            Rotation::from_rotation_vector(&[0.01, -0.02, 0.015]),
        ];
        let positions = [[0.0, 0.0, 0.0], [0.3, 0.0, 1.2]];
        let calibration = CalibrationFile {
            sensors: vec![
                entry("p1", &models[0], &rotations[0]),
                entry("p2", &models[1], &rotations[1]),
            ],
            reference_sensor: Some("p1".into()),
            session_date: None,
        };
        let gradient = [[2.0, -1.0, 0.5], [0.3, 4.0, -2.0], [1.0, 0.0, -3.0]]; // nT/m
        let field_at = |p: &[f64; 3], k: usize| -> [f64; 3] {
            let b0 = [
                18_000.0 + 100.0 * k as f64,
                -4_000.0,
                45_000.0 - 30.0 * k as f64,
            ];
            std::array::from_fn(|a| b0[a] + (0..3).map(|c| gradient[a][c] * p[c]).sum::<f64>())
        };
        let epochs = 5;
        let readings: Vec<Vec<[f64; 3]>> = (0..2)
            .map(|i| {
                (0..epochs)
                    .map(|k| {
                        let in_probe_frame =
                            rotations[i].inverse().apply(&field_at(&positions[i], k));
                        models[i].measure(&in_probe_frame)
                    })
                    .collect()
            })
            .collect();
        let survey = SurveyCorrection::new(
            &calibration,
            Path::new("cal.json"),
            &["p1", "p2"],
            &positions,
            Path::new("s.ron"),
        )
        .unwrap();
        let out = survey.apply(&readings).unwrap();
        assert_eq!(out.rows(), epochs);
        let d = [0.3, 0.0, 1.2];
        let length = norm(&d);
        for k in 0..epochs {
            for (i, p) in positions.iter().enumerate() {
                let want = field_at(p, k);
                let got = out.corrected_nt(i)[k];
                for a in 0..3 {
                    assert!(
                        (got[a] - want[a]).abs() < 1e-7,
                        "probe {i} epoch {k}: {got:?} vs {want:?}"
                    );
                }
                assert!((out.total_nt(i)[k] - norm(&want)).abs() < 1e-7);
            }
            let g = out.gradient_nt_per_m(0)[k];
            for a in 0..3 {
                let want = (0..3).map(|c| gradient[a][c] * d[c]).sum::<f64>() / length;
                assert!((g[a] - want).abs() < 1e-6, "{g:?}");
            }
        }
        assert_eq!(survey.column_names().len(), out.columns().count());
        assert_eq!(survey.column_names()[8], "grad_p1_p2_x");
        assert!(out.gradient_nt_per_m(1).is_empty() && out.total_nt(2).is_empty());
    }

    /// Probes p1 and p2, both ideal and aligned (identity), p1 the reference.
    fn two_ideal_probes() -> CalibrationFile {
        let model = ErrorModel {
            scale: [1.0; 3],
            theta: [0.0; 3],
            offset: [0.0; 3],
        };
        CalibrationFile {
            sensors: vec![
                entry("p1", &model, &Rotation::IDENTITY),
                entry("p2", &model, &Rotation::IDENTITY),
            ],
            reference_sensor: Some("p1".into()),
            session_date: None,
        }
    }

    #[test]
    fn gradients_of_unaligned_probes_are_refused_naming_them() {
        let mut calibration = two_ideal_probes();
        let (cal, session) = (Path::new("cal.json"), Path::new("s.ron"));
        let positions = [[0.0; 3], [1.0, 0.0, 0.0]];
        let aligned =
            SurveyCorrection::new(&calibration, cal, &["p1", "p2"], &positions, session).unwrap();
        assert!(aligned.unaligned_probes().is_empty());
        assert!(aligned.require_aligned(cal).is_ok());
        calibration.sensors[1].alignment = None;
        let unaligned =
            SurveyCorrection::new(&calibration, cal, &["p1", "p2"], &positions, session).unwrap();
        assert_eq!(unaligned.unaligned_probes(), ["p2"]);
        let message = unaligned.require_aligned(cal).unwrap_err().to_string();
        assert!(
            message.starts_with("cal.json: probe p2 is not aligned") && !message.contains("--"),
            "the library names the cause, the CLI the flag: {message}"
        );
        assert!(
            matches!(
                unaligned.require_aligned(cal),
                Err(ApplyError::Unaligned { probes, .. }) if probes == ["p2"]
            ),
            "{message}"
        );
        // One probe has no gradient: nothing to refuse.
        let single =
            SurveyCorrection::new(&calibration, cal, &["p2"], &positions[..1], session).unwrap();
        assert!(single.require_aligned(cal).is_ok());
    }

    #[test]
    fn a_calibration_in_memory_brings_its_positions_and_refuses_others() {
        let mut calibration = two_ideal_probes();
        let missing = SurveyCorrection::from_calibration(&calibration).unwrap_err();
        assert!(
            matches!(&missing, ApplyError::NoPosition { probe } if probe == "p1"),
            "{missing}"
        );
        calibration.sensors[0].position = Some([0.0; 3]);
        calibration.sensors[1].position = Some([0.5, 0.0, 0.0]);
        let survey = SurveyCorrection::from_calibration(&calibration).unwrap();
        let from_paths = SurveyCorrection::new(
            &calibration,
            Path::new("cal.json"),
            &["p1", "p2"],
            &[[0.0; 3], [0.5, 0.0, 0.0]],
            Path::new("s.ron"),
        )
        .unwrap();
        let readings = vec![vec![[1e4, 2e4, 4e4]; 3], vec![[1.1e4, 2e4, 4e4]; 3]];
        let (a, b) = (
            survey.apply(&readings).unwrap(),
            from_paths.apply(&readings).unwrap(),
        );
        assert_eq!(a.gradient_nt_per_m(0), b.gradient_nt_per_m(0));
        assert_eq!(a.gradient_nt_per_m(0)[0][0], 2e3);
        let same = SurveyCorrection::from_calibration_for(
            &calibration,
            &["p1", "p2"],
            Some(&[[0.0; 3], [0.5, 0.0, 0.0]]),
        );
        assert!(same.is_ok());
        let moved = SurveyCorrection::from_calibration_for(
            &calibration,
            &["p1", "p2"],
            Some(&[[0.0; 3], [0.6, 0.0, 0.0]]),
        )
        .unwrap_err();
        assert!(
            matches!(&moved, ApplyError::PositionMismatch { probe, .. } if probe == "p2"),
            "{moved}"
        );
        let unknown = SurveyCorrection::from_calibration_for(&calibration, &["p9"], None)
            .unwrap_err()
            .to_string();
        assert!(unknown.starts_with("the calibration"), "{unknown}");
    }

    #[test]
    fn wrong_shapes_and_names_are_refused() {
        let model = ErrorModel {
            scale: [1.0; 3],
            theta: [0.0; 3],
            offset: [0.0; 3],
        };
        let calibration = CalibrationFile {
            sensors: vec![
                entry("p1", &model, &Rotation::IDENTITY),
                entry("p2", &model, &Rotation::IDENTITY),
            ],
            reference_sensor: None,
            session_date: None,
        };
        let (cal, session) = (Path::new("cal.json"), Path::new("s.ron"));
        let missing = SurveyCorrection::new(
            &calibration,
            cal,
            &["p1", "p9"],
            &[[0.0; 3], [1.0; 3]],
            session,
        );
        assert!(matches!(missing, Err(ApplyError::Calibration(_))));
        let together = SurveyCorrection::new(
            &calibration,
            cal,
            &["p1", "p2"],
            &[[0.0; 3], [0.0; 3]],
            session,
        );
        assert!(matches!(together, Err(ApplyError::Positions { .. })));
        let survey = SurveyCorrection::new(
            &calibration,
            cal,
            &["p1", "p2"],
            &[[0.0; 3], [1.0; 3]],
            session,
        )
        .unwrap();
        let one = vec![vec![[1.0; 3]; 4]];
        assert!(matches!(
            survey.apply(&one),
            Err(ApplyError::Probes {
                given: 1,
                expected: 2
            })
        ));
        let ragged = vec![vec![[1.0; 3]; 4], vec![[1.0; 3]; 3]];
        assert!(matches!(survey.apply(&ragged), Err(ApplyError::Correct(_))));
    }
}
