//! Reading by extension, and atomic writing (a temporary file in the same directory, then rename).

use std::io::Write;
use std::path::Path;

use crate::error::{CalfileError, Result};
use crate::parse_words::{ron_error_words, serde_words};
use crate::schema::CalibrationFile;

/// The schema's types by their place in the file, for parser messages.
const CALFILE_SECTIONS: &[(&str, &str)] = &[
    ("CalibrationFile", "the calibration file"),
    ("SensorCalibration", "a sensor entry"),
    ("ParameterSigma", "std_error"),
    ("ErrorStats", "residual or before"),
    ("ConvergenceEntry", "convergence"),
    ("ModelName", "model"),
    ("AlignmentEntry", "alignment"),
    ("Units", "units"),
];

/// A calibration file's serialisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// JSON (`.json`).
    Json,
    /// RON (`.ron`).
    Ron,
}

impl Format {
    /// The format named by the file's extension.
    pub fn from_path(path: &Path) -> Result<Format> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("json") => Ok(Format::Json),
            Some("ron") => Ok(Format::Ron),
            _ => Err(CalfileError::UnknownFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

impl CalibrationFile {
    /// Serialises to text in `format` (byte-identical for identical values).
    pub fn to_text(&self, format: Format) -> Result<String> {
        let mut text = match format {
            Format::Json => serde_json::to_string_pretty(self)
                .map_err(|e| CalfileError::Serialise(e.to_string()))?,
            Format::Ron => ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
                .map_err(|e| CalfileError::Serialise(e.to_string()))?,
        };
        text.push('\n');
        Ok(text)
    }

    /// Parses text in `format`; `path` only names the source in errors.
    pub fn from_text(text: &str, format: Format, path: &Path) -> Result<CalibrationFile> {
        // A byte-order mark, as some Windows editors write, is not part of the text.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let parsed: CalibrationFile = match format {
            Format::Json => serde_json::from_str(text).map_err(|e| CalfileError::Parse {
                path: path.to_path_buf(),
                reason: serde_words(&e.to_string(), CALFILE_SECTIONS),
            })?,
            Format::Ron => {
                ron::from_str(text).map_err(|e: ron::error::SpannedError| CalfileError::Parse {
                    path: path.to_path_buf(),
                    reason: format!(
                        "line {}, column {}: {}",
                        e.span.start.line,
                        e.span.start.col,
                        ron_error_words(&e.code, CALFILE_SECTIONS)
                    ),
                })?
            }
        };
        parsed.validate(path)?;
        Ok(parsed)
    }

    /// Reads a calibration file (JSON or RON by extension) and checks every entry.
    pub fn load(path: &Path) -> Result<CalibrationFile> {
        let format = Format::from_path(path)?;
        let bytes = std::fs::read(path).map_err(|source| CalfileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let text = String::from_utf8(bytes).map_err(|_| CalfileError::Parse {
            path: path.to_path_buf(),
            reason: "the file is not UTF-8 text".into(),
        })?;
        Self::from_text(&text, format, path)
    }

    /// Writes the file atomically in the format its extension names. An existing file is replaced
    /// only when `overwrite` is true; on any error nothing is left behind.
    pub fn save(&self, path: &Path, overwrite: bool) -> Result<()> {
        let text = self.to_text(Format::from_path(path)?)?;
        write_atomically(path, text.as_bytes(), overwrite)
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename, so a
/// reader never sees a partial file and a failed run leaves nothing behind.
pub fn write_atomically(path: &Path, bytes: &[u8], overwrite: bool) -> Result<()> {
    let io_err = |source| CalfileError::Io {
        path: path.to_path_buf(),
        source,
    };
    if !overwrite && path.exists() {
        return Err(CalfileError::Exists {
            path: path.to_path_buf(),
        });
    }
    let mut tmp = temp_file_beside(path)?;
    tmp.write_all(bytes).map_err(io_err)?;
    persist(tmp, path, overwrite)
}

/// A temporary file in the directory of `path` (readable like a normally created file), named
/// `.fluxcal-<pid>-<random>.tmp`, to be filled and then [`persist`]ed; dropped unpersisted, it is
/// removed.
pub fn temp_file_beside(path: &Path) -> Result<tempfile::NamedTempFile> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    // The owner's pid in the name lets a later run recognise the leftovers of a killed one.
    let prefix = format!(".fluxcal-{}-", std::process::id());
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o644));
    }
    builder.tempfile_in(dir).map_err(|source| CalfileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Syncs `tmp` and renames it to `path`. An existing `path` is replaced only when `overwrite`;
/// otherwise a file that appeared meanwhile is not replaced either.
pub fn persist(tmp: tempfile::NamedTempFile, path: &Path, overwrite: bool) -> Result<()> {
    let io_err = |source| CalfileError::Io {
        path: path.to_path_buf(),
        source,
    };
    tmp.as_file().sync_all().map_err(io_err)?;
    if overwrite {
        tmp.persist(path).map_err(|e| io_err(e.error))?;
    } else {
        tmp.persist_noclobber(path).map_err(|e| {
            if e.error.kind() == std::io::ErrorKind::AlreadyExists {
                CalfileError::Exists {
                    path: path.to_path_buf(),
                }
            } else {
                io_err(e.error)
            }
        })?;
    }
    Ok(())
}
