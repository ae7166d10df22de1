//! Paired samples for a single-sensor fit: three vector components and, optionally, the total
//! field on the same row.

use std::path::Path;

use fluxcal_model::Units;

use crate::error::{Result, SessionError};
use crate::read::{ColumnPlan, ColumnRole, SkipReport, read_table};

/// The columns of a paired-sample file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PairedColumns {
    /// Column of the x component, nT (default `x`).
    pub x: String,
    /// Column of the y component, nT (default `y`).
    pub y: String,
    /// Column of the z component, nT (default `z`).
    pub z: String,
    /// Column of the total field, nT (default `F`); `None` when the field is known otherwise.
    pub reference: Option<String>,
    /// Column of the probe's temperature, °C (default none): finite, within −80…150 °C.
    pub temperature: Option<String>,
}

impl Default for PairedColumns {
    fn default() -> Self {
        PairedColumns {
            x: "x".into(),
            y: "y".into(),
            z: "z".into(),
            reference: Some("F".into()),
            temperature: None,
        }
    }
}

/// Paired samples as read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairedTable {
    /// Vector readings (x, y, z), nT, in file order.
    pub vector_nt: Vec<[f64; 3]>,
    /// Total field per sample, nT, when a reference column was asked for; positive.
    pub reference_nt: Option<Vec<f64>>,
    /// Rows dropped, by reason.
    pub skipped: SkipReport,
    /// The probe's temperature per sample, °C, when a temperature column was asked for.
    pub temperature_c: Option<Vec<f64>>,
}

/// Reads paired samples from a CSV, Parquet or XYZ file (by extension).
///
/// A malformed row — wrong field count, a field that is not a finite number, a total field ≤ 0 —
/// is an error naming file, line and column, unless `skip_invalid`: then it is dropped and
/// counted in [`PairedTable::skipped`]. Rows with a missing-value marker (XYZ `*`, Parquet null)
/// are always dropped and counted.
pub fn read_paired(path: &Path, cols: &PairedColumns, skip_invalid: bool) -> Result<PairedTable> {
    read_paired_in(path, cols, skip_invalid, Units::NanoTesla)
}

/// [`read_paired`] for a file whose vector and total-field columns are in `units`: the values are
/// converted to nT as they are read (counts stay counts).
pub fn read_paired_in(
    path: &Path,
    cols: &PairedColumns,
    skip_invalid: bool,
    units: Units,
) -> Result<PairedTable> {
    let mut roles: Vec<(&str, &str)> = vec![("x", &cols.x), ("y", &cols.y), ("z", &cols.z)];
    if let Some(reference) = &cols.reference {
        roles.push(("reference", reference));
    }
    if let Some(temperature) = &cols.temperature {
        roles.push(("temperature", temperature));
    }
    for (i, (role, column)) in roles.iter().enumerate() {
        if let Some((first, _)) = roles.iter().take(i).find(|(_, c)| c == column) {
            return Err(SessionError::DuplicateColumn {
                file: path.to_path_buf(),
                column: (*column).to_owned(),
                first: format!("the {first} column"),
                second: format!("the {role} column"),
            });
        }
    }
    let mut plan = ColumnPlan {
        names: vec![cols.x.clone(), cols.y.clone(), cols.z.clone()],
        roles: vec![ColumnRole::Reading; 3],
    };
    if let Some(reference) = &cols.reference {
        plan.names.push(reference.clone());
        plan.roles.push(ColumnRole::Positive);
    }
    if let Some(temperature) = &cols.temperature {
        plan.names.push(temperature.clone());
        plan.roles.push(ColumnRole::Temperature);
    }
    let table = read_table(path, plan, skip_invalid, &mut |_, _| {})?;
    let mut columns = table.columns.into_iter();
    let (x, y, z) = (
        columns.next().unwrap_or_default(),
        columns.next().unwrap_or_default(),
        columns.next().unwrap_or_default(),
    );
    let f = units.factor_to_nt();
    let vector_nt = x
        .iter()
        .zip(&y)
        .zip(&z)
        .map(|((&x, &y), &z)| [f * x, f * y, f * z])
        .collect();
    let reference_nt = match cols.reference {
        Some(_) => columns
            .next()
            .map(|r| r.into_iter().map(|v| f * v).collect()),
        None => None,
    };
    Ok(PairedTable {
        vector_nt,
        reference_nt,
        skipped: table.skipped,
        temperature_c: cols.temperature.as_ref().and_then(|_| columns.next()),
    })
}
