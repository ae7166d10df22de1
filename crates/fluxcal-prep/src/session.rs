//! A session in memory: the streams as read, before any alignment.

use std::path::PathBuf;

use crate::spec::SessionSpec;

/// A loaded session: the description it came from and its streams, in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct Session {
    /// The description, as read from the RON file.
    pub spec: SessionSpec,
    /// The directory the description's paths are relative to.
    pub base_dir: PathBuf,
    /// The vector logger's stream: one time base for every probe.
    pub vector: VectorStream,
    /// The scalar reference, on its own clock; `None` for a survey session without one.
    pub reference: Option<ReferenceStream>,
}

/// The synchronous vector stream of all probes.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct VectorStream {
    /// Sample times, s (ISO-8601 date-times are converted to seconds since 1970-01-01T00:00:00Z),
    /// strictly increasing.
    pub time_s: Vec<f64>,
    /// One entry per probe, in the order of the session description.
    pub probes: Vec<ProbeStream>,
}

/// One probe's readings.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ProbeStream {
    /// The probe's name.
    pub name: String,
    /// Position on the bar, m.
    pub position_m: [f64; 3],
    /// Raw readings (x, y, z), nT, one per vector time stamp.
    pub field_nt: Vec<[f64; 3]>,
    /// The probe's own temperature, °C, one per vector time stamp; `None` when the session names
    /// no temperature column.
    pub temperature_c: Option<Vec<f64>>,
}

/// The scalar reference stream (e.g. a helium optically pumped magnetometer, ~0.5 Hz).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ReferenceStream {
    /// Sample times on the reference's own clock, s, strictly increasing.
    pub time_s: Vec<f64>,
    /// Total field, nT, positive.
    pub field_nt: Vec<f64>,
}
