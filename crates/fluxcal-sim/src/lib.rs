//! Simulated calibration data for fluxcal: the seed paper's §4 attitude set and laboratory
//! sessions of an inline gradiometer on a two-axis turntable (§5), with the truth that made them.
//!
//! - [`simulate_paper`] turns one sensor with preset errors (Table 1) through the attitudes of
//!   Eq. (18) in a constant field and pairs each reading with the reference magnitude;
//!   [`write_paired_csv`] writes it as `x,y,z,F`.
//! - [`simulate_lab`] produces a [`fluxcal_prep::Session`] — the streams a loader would return —
//!   from a [`LabConfig`]: several probes with their own error models and mounting rotations, a
//!   dwell-and-move turntable schedule, a drifting ambient field, a scalar reference on an offset
//!   clock. [`write_lab_session`] writes it as the files and `session.ron` a user would have.
//!   Instead of the turntable's stop and go the bar may move continuously ([`Motion`]): a tumble
//!   that covers the sphere, or an aircraft's compensation pattern — no dwell, no plateau.
//!
//! Everything is deterministic from the configuration's seed (`StdRng::seed_from_u64`). The
//! forward model is [`fluxcal_model::ErrorModel::measure`]; this crate must not know how a
//! calibration is solved, aligned or reported: no solver, no command line. Configurations are
//! checked before anything is simulated, and a bad one is a [`SimError`], never a panic.
//! The conventions and every configuration field are described in `docs/simulation.md`.
//!
//! ```
//! use fluxcal_sim::{LabConfig, PaperConfig, simulate_lab, simulate_paper};
//!
//! let paper = simulate_paper(&PaperConfig::table1())?;
//! assert_eq!(paper.vector_nt.len(), 32);
//! assert!(paper.max_total_field_error_nt() > 150.0); // before calibration
//!
//! let config = LabConfig::default_gradiometer().with_samples_per_probe(500);
//! let lab = simulate_lab(&config)?;
//! assert_eq!(lab.session.vector.time_s.len(), 500);
//! assert_eq!(lab.truth.dwells.len(), 50);
//! # Ok::<(), fluxcal_sim::SimError>(())
//! ```
#![warn(missing_docs)]

mod error;
mod lab;
mod noise;
mod paper;
mod rotation;
mod schedule;
mod thermal;
mod trajectory;
mod write;

pub use error::{Result, SimError};
pub use lab::{
    AmbientConfig, DriftConfig, DwellWindow, FluxgateConfig, LAB_GRADIOMETER_RON, LabConfig,
    LabSimulation, LabTruth, MountingRotation, ProbeConfig, ProbeTruth, ReferenceConfig,
    SCALAR_FILE, SESSION_FILE, TRUTH_FILE, VECTOR_FILE, simulate_lab,
};
pub use paper::{AttitudeGrid, PAPER_TABLE1_RON, PairedSimulation, PaperConfig, simulate_paper};
pub use schedule::{Attitude, AttitudeSchedule, TurntableConfig};
pub use thermal::{ChamberProgram, ProbeThermalConfig, ThermalConfig, ThermalTruth};
pub use trajectory::{AirborneConfig, LAB_CONTINUOUS_RON, Motion, TumbleConfig};
pub use write::{VectorFormat, write_lab_session, write_paired_csv};
