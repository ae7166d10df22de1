//! Writes the report of a session calibration (`--report DIR`); its numbers come from
//! [`fluxcal::report_data`].

use std::path::Path;

use anyhow::Result;
use fluxcal::Session;
use fluxcal::pipeline::SessionCalibration;
use fluxcal::report::write_report;
use fluxcal::report_data::report_input;

use crate::staging::Staging;

/// Writes the report of `result` into a staging directory for `dir`, to be committed by the caller.
/// `session_file` is the session description as the user will find it, named in the report's notes.
pub fn stage(
    dir: &Path,
    session_file: &Path,
    session: &Session,
    result: &SessionCalibration,
    force: bool,
) -> Result<Staging> {
    let input = report_input(session_file, session, result);
    let staging = Staging::new(dir, force)?;
    write_report(staging.path(), &input)?;
    Ok(staging)
}

/// Writes the report of `result` straight into `dir` (itself part of a staging directory).
pub fn write_into(
    dir: &Path,
    session_file: &Path,
    session: &Session,
    result: &SessionCalibration,
) -> Result<()> {
    write_report(dir, &report_input(session_file, session, result))?;
    Ok(())
}

/// Refuses, before any work, a report directory that already holds a report (its `index.html`
/// or figures), unless `force`.
pub fn check_destination(dir: &Path, force: bool) -> Result<()> {
    crate::staging::check_destination(dir)?;
    if force || !dir.is_dir() {
        return Ok(());
    }
    let index = dir.join("index.html");
    let existing = if index.exists() {
        Some(index)
    } else {
        std::fs::read_dir(dir)
            .map_err(|e| anyhow::Error::new(e).context(format!("cannot read {}", dir.display())))?
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .find(|p| {
                let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
                name.starts_with("probe") && (name.ends_with(".svg") || name.ends_with(".png"))
            })
    };
    if let Some(existing) = existing {
        anyhow::bail!(
            "{} exists (an earlier report); pass --force to overwrite it",
            existing.display()
        );
    }
    Ok(())
}
