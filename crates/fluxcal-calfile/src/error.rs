use std::path::PathBuf;

/// What went wrong with a calibration file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalfileError {
    /// The extension is neither `.json` nor `.ron`.
    #[error("{path}: unknown calibration format; name the file *.json or *.ron")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// The file could not be read or written.
    #[error("{path}: {}", io_words(source))]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The output exists and overwriting was not asked for.
    #[error("{path} exists and overwriting it was not asked for")]
    Exists {
        /// The file.
        path: PathBuf,
    },
    /// The file is not a valid calibration file.
    #[error("{path}: not a valid calibration file: {reason}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        reason: String,
    },
    /// The file parsed, but an entry is not usable.
    #[error("{path}: sensor {sensor:?}: {reason}")]
    InvalidSensor {
        /// The file (empty when not read from a file).
        path: PathBuf,
        /// The probe's name.
        sensor: String,
        /// What is wrong and what to do.
        reason: String,
    },
    /// A probe asked for is not in the calibration file.
    #[error(
        "{path}: no calibration for sensor {sensor:?} (the file has: {available}); calibrate it first"
    )]
    MissingSensor {
        /// The file.
        path: PathBuf,
        /// The probe asked for.
        sensor: String,
        /// The probes the file has, comma separated.
        available: String,
    },
    /// Two calibration files that `fluxcal compare` cannot compare.
    #[error("cannot compare {old} with {new}: {reason}")]
    Incomparable {
        /// The older file.
        old: PathBuf,
        /// The newer file.
        new: PathBuf,
        /// Why, and what to do.
        reason: String,
    },
    /// Serialising failed (non-finite number and the like).
    #[error("cannot serialise the calibration: {0}")]
    Serialise(String),
}

/// Result with [`CalfileError`].
pub type Result<T> = std::result::Result<T, CalfileError>;

/// An I/O error in the user's words where the system's are cryptic.
fn io_words(source: &std::io::Error) -> String {
    match source.kind() {
        std::io::ErrorKind::NotFound => {
            "no such file; check the path (a relative path starts at the current directory)".into()
        }
        std::io::ErrorKind::PermissionDenied => {
            "permission denied; check the file's permissions".into()
        }
        _ => source.to_string(),
    }
}
