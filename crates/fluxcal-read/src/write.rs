//! Writing numeric columns, for tests and the simulator: CSV and Parquet files that the readers
//! of this crate read back to the same `f64` values.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use polars::prelude::{Column, DataFrame, IntoColumn, NamedFrom, ParquetWriter, Series};

use crate::error::{Result, SessionError};
use crate::read::parquet_guarded;

/// Writes `columns` (name, values) as a CSV file with a header line.
///
/// Values are written in Rust's shortest round-trip form (`{:?}`), so reading them back gives
/// the same `f64` bit for bit; names are quoted when they need it.
pub fn write_csv(path: &Path, columns: &[(&str, &[f64])]) -> Result<()> {
    let rows = check_columns(columns)?;
    let failed = |e: &dyn std::fmt::Display| SessionError::write(path, e.to_string());
    let file = File::create(path).map_err(|e| failed(&e))?;
    let mut writer = csv::Writer::from_writer(BufWriter::with_capacity(1 << 16, file));
    writer
        .write_record(columns.iter().map(|(name, _)| *name))
        .map_err(|e| failed(&e))?;
    let mut text = String::new();
    for r in 0..rows {
        for (_, values) in columns {
            text.clear();
            let value = values.get(r).copied().unwrap_or(f64::NAN);
            std::fmt::Write::write_fmt(&mut text, format_args!("{value:?}"))
                .map_err(|e| failed(&e))?;
            writer.write_field(&text).map_err(|e| failed(&e))?;
        }
        writer.write_record(None::<&[u8]>).map_err(|e| failed(&e))?;
    }
    let mut inner = writer
        .into_inner()
        .map_err(|e| failed(&e.error().to_string()))?;
    inner.flush().map_err(|e| failed(&e))
}

/// Writes `columns` (name, values) as a Parquet file of `Float64` columns (polars, zstd).
pub fn write_parquet(path: &Path, columns: &[(&str, &[f64])]) -> Result<()> {
    write_parquet_with_row_groups(path, columns, None)
}

/// [`write_parquet`] with at most `rows_per_group` rows in a row group (polars' default when
/// `None`); small groups exercise the chunked reader.
pub fn write_parquet_with_row_groups(
    path: &Path,
    columns: &[(&str, &[f64])],
    rows_per_group: Option<usize>,
) -> Result<()> {
    let rows = check_columns(columns)?;
    let failed = |e: &dyn std::fmt::Display| SessionError::write(path, e.to_string());
    let series: Vec<Column> = columns
        .iter()
        .map(|(name, values)| Series::new((*name).into(), *values).into_column())
        .collect();
    let file = File::create(path).map_err(|e| failed(&e))?;
    parquet_guarded(path, || {
        let mut frame = DataFrame::new(rows, series)?;
        ParquetWriter::new(BufWriter::new(file))
            .with_row_group_size(rows_per_group.map(|n| n.max(1)))
            .finish(&mut frame)
    })
    .map(|_| ())
}

/// The common length of the columns; refuses none, ragged or repeated names.
fn check_columns(columns: &[(&str, &[f64])]) -> Result<usize> {
    let invalid = |message: String| SessionError::InvalidRequest { message };
    let Some((_, first)) = columns.first() else {
        return Err(invalid("no columns to write".to_owned()));
    };
    for (i, (name, values)) in columns.iter().enumerate() {
        if values.len() != first.len() {
            return Err(invalid(format!(
                "column '{name}' has {} values, the first has {}",
                values.len(),
                first.len()
            )));
        }
        if columns.iter().take(i).any(|(other, _)| other == name) {
            return Err(invalid(format!("column '{name}' is given twice")));
        }
    }
    Ok(first.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ragged_or_repeated_columns_are_refused() {
        let path = Path::new("unused.csv");
        assert!(write_csv(path, &[]).is_err());
        assert!(write_csv(path, &[("a", &[1.0]), ("b", &[])]).is_err());
        assert!(write_parquet(path, &[("a", &[1.0]), ("a", &[2.0])]).is_err());
    }
}
