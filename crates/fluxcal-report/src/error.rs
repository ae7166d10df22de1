//! Errors of report writing; each names the file or folder concerned.

use std::path::PathBuf;

/// What can go wrong while writing a report.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// The report folder could not be created.
    #[error("cannot create report folder {path}: {source}")]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file could not be written (permissions, full disk, a folder in the way …).
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A figure could not be drawn or encoded.
    #[error("cannot draw figure {path}: {message}")]
    Draw {
        /// The figure file that was being drawn.
        path: PathBuf,
        /// What plotters or the PNG encoder reported.
        message: String,
    },
    /// The bundled font could not be loaded; a build problem, not a user one.
    #[error("the bundled font DejaVu Sans could not be registered with plotters")]
    Font,
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, ReportError>;
