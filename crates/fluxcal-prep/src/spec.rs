//! The session description (a RON file): which files, which columns, which sensors.
//!
//! Paths inside are relative to the RON file's own directory. Every field beyond the minimal form
//! has a default, documented in `docs/formats.md`.

use fluxcal_model::{SessionDate, Units};
use serde::{Deserialize, Serialize};

/// A synchronous multi-sensor session: one vector stream (all probes, one time column), an optional
/// scalar reference on its own clock, and the probes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionSpec {
    /// The vector logger's file.
    pub vector: VectorSource,
    /// The scalar reference's file; a survey session may omit it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scalar: Option<ScalarSource>,
    /// The probes, in order; the first is the default reference of the aligner.
    pub sensors: Vec<SensorSpec>,
    /// Time alignment of the two streams.
    #[serde(default)]
    pub timing: TimingSpec,
    /// Static-plateau detection and what the fit uses.
    #[serde(default)]
    pub plateaus: PlateauSpec,
    /// The probe whose frame is the common frame of the gradiometer (default: the first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_sensor: Option<String>,
    /// The class of the probes (sets the plausibility limits; default fluxgate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorClass>,
    /// Drop malformed rows of the data files (counted by reason) instead of stopping at the first;
    /// `--skip-invalid` sets it too.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub skip_invalid: bool,
    /// The day the session was recorded (`YYYY-MM-DD`, written to the calibration file as
    /// `session_date`). Read from the description; when it declares none and the vector file's
    /// time stamps are date-times, loading fills in their first one's UTC day.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "date_field"
    )]
    pub date: Option<SessionDate>,
    /// A separate temperature logger on the vector clock: the sensors' `temperature` columns
    /// are read from its file and interpolated linearly onto the vector time stamps (default:
    /// the columns are in the vector file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperatures: Option<TemperatureSource>,
    /// The temperature model's settings (docs/thermal.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<ThermalSpec>,
}

/// The file of a temperature logger that is not part of the vector file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemperatureSource {
    /// File path (CSV, Parquet or XYZ by extension), relative to the RON file.
    pub path: String,
    /// Name of the time column, on the vector clock: seconds (float) or ISO-8601 date-times.
    pub time: String,
}

/// Settings of the temperature model.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThermalSpec {
    /// The reference temperature T0 of the thermal coefficients, °C (default: the median
    /// probe temperature of the fitted rows).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t0_c: Option<f64>,
}

fn date_field<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<SessionDate>, D::Error> {
    fluxcal_model::deserialize_optional_date(d, "date")
}

/// The class of sensor a session's probes are (docs/solver.md, "Sensor profiles").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SensorClass {
    /// Laboratory or survey fluxgates (the default).
    #[serde(rename = "fluxgate")]
    Fluxgate,
    /// MEMS or IMU magnetometers: large offsets, percent-level noise.
    #[serde(rename = "mems")]
    Mems,
}

/// The vector stream: one file, one time column shared by all probes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VectorSource {
    /// File path (CSV, Parquet or XYZ by extension), relative to the RON file.
    pub path: String,
    /// Name of the time column: seconds (float) or ISO-8601 date-times.
    pub time: String,
    /// Units of the component columns (`nT`, `uT`, `G` or `counts`; default nT): converted to nT
    /// where the file is read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<Units>,
}

/// The scalar reference stream.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScalarSource {
    /// File path (CSV, Parquet or XYZ by extension), relative to the RON file.
    pub path: String,
    /// Name of the time column: seconds (float) or ISO-8601 date-times.
    pub time: String,
    /// Name of the total-field column, nT.
    pub field: String,
    /// Units of the total-field column (`nT`, `uT`, `G` or `counts`; default nT): converted to nT
    /// where the file is read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<Units>,
}

/// One probe: its three component columns (nT) and its position on the bar (m). A column written
/// `-name` is read negated (an axis wired inverted).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// The probe's name, used in the calibration file.
    pub name: String,
    /// Column of the x component, nT.
    pub x: String,
    /// Column of the y component, nT.
    pub y: String,
    /// Column of the z component, nT.
    pub z: String,
    /// Position of the probe in the bar frame, m.
    #[serde(default)]
    pub position: [f64; 3],
    /// Column of the probe's own temperature, °C: in the vector file, or in the `temperatures`
    /// file when the session names one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature: Option<String>,
}

/// How the scalar reference is brought to the vector time stamps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingSpec {
    /// Known constant clock offset, s: a reference sample stamped `t_ref` was taken at vector time
    /// `t_ref − clock_offset_s`.
    pub clock_offset_s: f64,
    /// Estimate the clock offset from the data (reported with its uncertainty) instead of using
    /// `clock_offset_s` alone.
    pub estimate_clock_offset: bool,
    /// Vector samples across a reference gap longer than this are dropped, s.
    pub max_reference_gap_s: f64,
    /// The estimate searches `clock_offset_s ± clock_offset_search_s`, s; `None`: five reference
    /// sample periods either side.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clock_offset_search_s: Option<f64>,
    /// Check a declared `clock_offset_s` against the data (refused when another offset fits clearly
    /// better).
    pub check_clock_offset: bool,
}

impl Default for TimingSpec {
    fn default() -> Self {
        TimingSpec {
            clock_offset_s: 0.0,
            estimate_clock_offset: false,
            max_reference_gap_s: 10.0,
            clock_offset_search_s: None,
            check_clock_offset: true,
        }
    }
}

/// Static-plateau (turntable dwell) detection on the vector stream.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlateauSpec {
    /// Length of the moving window, s.
    pub window_s: f64,
    /// A window is static when the standard deviation of every component of every probe is below
    /// this, nT.
    pub max_std_nt: f64,
    /// Shortest plateau kept, s.
    pub min_duration_s: f64,
    /// What the fit uses (default `Auto`).
    pub mode: SampleMode,
    /// Isolated spikes left out of detection, plateau means and fit rows.
    pub spikes: SpikeSpec,
}

impl Default for PlateauSpec {
    fn default() -> Self {
        PlateauSpec {
            window_s: 1.0,
            max_std_nt: 3.0,
            min_duration_s: 2.0,
            mode: SampleMode::Auto,
            spikes: SpikeSpec::default(),
        }
    }
}

/// Rejection of isolated spikes (a Hampel filter, `docs/plateaus.md`): a reading is a spike when it
/// lies further than `max(threshold_sigma · σ̂, min_spike_nt)` from the median of its window, with
/// σ̂ = 1.4826 · MAD of the window. Vector samples are tested per probe and component (a spike in
/// any of them rejects the sample for every probe, so all probes keep the same rows), reference
/// samples on their own.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpikeSpec {
    /// Whether spikes are rejected at all.
    pub enabled: bool,
    /// Window of the vector test, centred on the sample, s.
    pub window_s: f64,
    /// Window of the reference test, centred on the sample, in reference samples (odd).
    pub reference_window_samples: usize,
    /// Threshold in robust standard deviations of the window.
    pub threshold_sigma: f64,
    /// Deviations up to this are never spikes, nT: keeps quantised or very quiet data whole.
    pub min_spike_nt: f64,
}

impl Default for SpikeSpec {
    fn default() -> Self {
        SpikeSpec {
            enabled: true,
            window_s: 1.0,
            reference_window_samples: 9,
            threshold_sigma: 5.0,
            min_spike_nt: 5.0,
        }
    }
}

/// Which samples the fit uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SampleMode {
    /// `Plateaus` when the session has enough static plateaus with a reference
    /// (`AUTO_MIN_PLATEAUS`), otherwise `All` (a session rotated continuously): the default.
    Auto,
    /// One averaged sample per static plateau (the paper's attitude groups).
    Plateaus,
    /// Every vector sample inside a plateau, each with the interpolated reference.
    StaticSamples,
    /// Every vector sample that has a reference.
    All,
}

impl SampleMode {
    /// The mode as the command line's `--mode` spells it (`auto`, `plateaus`, `static`, `all`).
    pub fn name(self) -> &'static str {
        match self {
            SampleMode::Auto => "auto",
            SampleMode::Plateaus => "plateaus",
            SampleMode::StaticSamples => "static",
            SampleMode::All => "all",
        }
    }

    /// What the fitted rows are in this mode, in words (a message's, not a flag's).
    pub fn rows_in_words(self) -> &'static str {
        match self {
            SampleMode::Auto => "chosen by the number of plateaus",
            SampleMode::Plateaus => "plateau means",
            SampleMode::StaticSamples => "every sample inside a plateau",
            SampleMode::All => "every sample that has a reference",
        }
    }
}

#[cfg(test)]
impl SessionSpec {
    /// The description of a session built in memory (the unit tests'): no files, default timing
    /// and plateaus.
    pub(crate) fn in_memory() -> SessionSpec {
        SessionSpec {
            vector: VectorSource {
                path: String::new(),
                time: String::new(),
                units: None,
            },
            scalar: None,
            sensors: vec![],
            timing: TimingSpec::default(),
            plateaus: PlateauSpec::default(),
            reference_sensor: None,
            sensor: None,
            skip_invalid: false,
            date: None,
            temperatures: None,
            thermal: None,
        }
    }
}
