//! Streaming output tables (`fluxcal apply`): numeric columns written chunk by chunk, as CSV or
//! Parquet, so an output larger than memory never has to be held.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use polars::prelude::{
    BatchedWriter, Column, DataFrame, IntoColumn, NamedFrom, ParquetWriter, Series,
};

use crate::error::{Result, SessionError};
use crate::read::{Format, parquet_guarded};

/// A table being written: a fixed list of `f64` columns, appended to in chunks.
pub struct TableWriter {
    path: PathBuf,
    names: Vec<String>,
    sink: Sink,
    rows: u64,
}

enum Sink {
    Csv(BufWriter<File>),
    Parquet {
        writer: Box<BatchedWriter<BufWriter<File>>>,
        /// Rows not yet written, one vector per column: fewer than [`ROW_GROUP_ROWS`].
        pending: Vec<Vec<f64>>,
    },
}

/// Rows per Parquet row group, whatever the caller's chunk size: each row group carries its own
/// metadata and statistics, so one per small chunk (`--chunk-rows 1`) would make the file tens of
/// times larger and the writing slow. Memory is bounded by this plus the caller's chunk.
pub const ROW_GROUP_ROWS: usize = 65_536;

impl std::fmt::Debug for TableWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TableWriter")
            .field("path", &self.path)
            .field("rows", &self.rows)
            .finish_non_exhaustive()
    }
}

impl TableWriter {
    /// Starts a table in `file` (already created by the caller, e.g. a temporary file that is
    /// renamed once complete); `path` names the destination, whose extension chooses CSV or
    /// Parquet, and is used in errors.
    pub fn new(file: File, path: &Path, names: &[String]) -> Result<TableWriter> {
        let failed = |message: String| SessionError::write(path, message);
        if names.is_empty() {
            return Err(failed("no columns to write".into()));
        }
        let sink = match Format::from_path(path)? {
            Format::Csv => {
                let mut out = BufWriter::with_capacity(1 << 20, file);
                let header: Vec<String> = names.iter().map(|n| quote(n)).collect();
                writeln!(out, "{}", header.join(",")).map_err(|e| failed(e.to_string()))?;
                Sink::Csv(out)
            }
            Format::Parquet => {
                let empty = frame(path, names, &vec![&[][..]; names.len()])?;
                let writer = parquet_guarded(path, || {
                    ParquetWriter::new(BufWriter::new(file)).batched(empty.schema())
                })?;
                Sink::Parquet {
                    writer: Box::new(writer),
                    pending: vec![Vec::new(); names.len()],
                }
            }
            other => {
                return Err(failed(format!(
                    "cannot write {other:?} tables; name the output *.csv or *.parquet"
                )));
            }
        };
        Ok(TableWriter {
            path: path.to_path_buf(),
            names: names.to_vec(),
            sink,
            rows: 0,
        })
    }

    /// Appends one chunk: one slice per column, all of the same length.
    pub fn write_chunk(&mut self, columns: &[&[f64]]) -> Result<()> {
        let failed = |message: String| SessionError::write(&self.path, message);
        if columns.len() != self.names.len() {
            return Err(failed(format!(
                "{} columns given, {} expected",
                columns.len(),
                self.names.len()
            )));
        }
        let rows = columns.first().map_or(0, |c| c.len());
        if columns.iter().any(|c| c.len() != rows) {
            return Err(failed("columns of a chunk differ in length".into()));
        }
        match &mut self.sink {
            Sink::Csv(out) => {
                let mut buf = ryu::Buffer::new();
                let mut line = Vec::with_capacity(32 * columns.len());
                for r in 0..rows {
                    line.clear();
                    for (c, column) in columns.iter().enumerate() {
                        if c > 0 {
                            line.push(b',');
                        }
                        // In bounds: every column was checked to hold `rows` values.
                        let v = column[r];
                        if v.is_finite() {
                            line.extend_from_slice(buf.format_finite(v).as_bytes());
                        } else {
                            line.extend_from_slice(b"NaN");
                        }
                    }
                    line.push(b'\n');
                    out.write_all(&line).map_err(|e| failed(e.to_string()))?;
                }
            }
            Sink::Parquet { writer, pending } => {
                let mut start = 0;
                while start < rows {
                    let buffered = pending.first().map_or(0, Vec::len);
                    if buffered == 0 && rows - start >= ROW_GROUP_ROWS {
                        // A whole row group straight from the caller's chunk, without a copy.
                        let end = start + ROW_GROUP_ROWS;
                        let group: Vec<&[f64]> = columns.iter().map(|c| &c[start..end]).collect();
                        write_group(&self.path, &self.names, writer, &group)?;
                        start = end;
                        continue;
                    }
                    let end = rows.min(start + ROW_GROUP_ROWS - buffered);
                    for (p, c) in pending.iter_mut().zip(columns) {
                        p.extend_from_slice(&c[start..end]);
                    }
                    start = end;
                    if pending.first().map_or(0, Vec::len) >= ROW_GROUP_ROWS {
                        flush_pending(&self.path, &self.names, writer, pending)?;
                    }
                }
            }
        }
        self.rows += rows as u64;
        Ok(())
    }

    /// Completes the file (Parquet footer, flushed buffers); returns the rows written.
    pub fn finish(self) -> Result<u64> {
        let failed = |message: String| SessionError::write(&self.path, message);
        match self.sink {
            Sink::Csv(mut out) => {
                out.flush().map_err(|e| failed(e.to_string()))?;
                out.get_ref()
                    .sync_all()
                    .map_err(|e| failed(e.to_string()))?;
            }
            Sink::Parquet {
                mut writer,
                mut pending,
            } => {
                flush_pending(&self.path, &self.names, &mut writer, &mut pending)?;
                parquet_guarded(&self.path, || writer.finish())?;
            }
        }
        Ok(self.rows)
    }
}

/// Writes `columns` as one row group.
fn write_group(
    path: &Path,
    names: &[String],
    writer: &mut BatchedWriter<BufWriter<File>>,
    columns: &[&[f64]],
) -> Result<()> {
    let df = frame(path, names, columns)?;
    parquet_guarded(path, || writer.write_batch(&df))
}

/// Writes the buffered rows, if any, as one row group and empties the buffer.
fn flush_pending(
    path: &Path,
    names: &[String],
    writer: &mut BatchedWriter<BufWriter<File>>,
    pending: &mut [Vec<f64>],
) -> Result<()> {
    if pending.first().is_none_or(Vec::is_empty) {
        return Ok(());
    }
    let group: Vec<&[f64]> = pending.iter().map(Vec::as_slice).collect();
    write_group(path, names, writer, &group)?;
    for p in pending.iter_mut() {
        p.clear();
    }
    Ok(())
}

fn frame(path: &Path, names: &[String], columns: &[&[f64]]) -> Result<DataFrame> {
    let rows = columns.first().map_or(0, |c| c.len());
    let series: Vec<Column> = names
        .iter()
        .zip(columns)
        .map(|(name, values)| Series::new(name.as_str().into(), *values).into_column())
        .collect();
    parquet_guarded(path, || DataFrame::new(rows, series))
}

/// CSV-quotes a header name when it needs it.
fn quote(name: &str) -> String {
    if name.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", name.replace('"', "\"\""))
    } else {
        name.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::read_columns;

    #[test]
    fn csv_and_parquet_tables_read_back_the_same_values() {
        let dir = tempfile::tempdir().unwrap();
        let names: Vec<String> = ["t", "a"].iter().map(|s| s.to_string()).collect();
        for ext in ["csv", "parquet"] {
            let path = dir.path().join(format!("out.{ext}"));
            let mut w = TableWriter::new(File::create(&path).unwrap(), &path, &names).unwrap();
            w.write_chunk(&[&[0.0, 0.1], &[1.5e-300, -2.0 / 3.0]])
                .unwrap();
            w.write_chunk(&[&[0.2], &[12345.678]]).unwrap();
            assert_eq!(w.finish().unwrap(), 3);
            let table = read_columns(&path, &["t", "a"], &Default::default()).unwrap();
            assert_eq!(table.column("t").unwrap(), &[0.0, 0.1, 0.2]);
            assert_eq!(
                table.column("a").unwrap(),
                &[1.5e-300, -2.0 / 3.0, 12345.678]
            );
        }
    }

    #[test]
    fn parquet_row_groups_do_not_follow_small_chunks() {
        let dir = tempfile::tempdir().unwrap();
        let names: Vec<String> = ["t", "a"].iter().map(|s| s.to_string()).collect();
        let n = ROW_GROUP_ROWS + ROW_GROUP_ROWS / 2 + 3;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let a: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let mut sizes = Vec::new();
        // One chunk; chunks of 7 rows; a small chunk, then chunks larger than a row group.
        for chunks in [
            vec![n],
            vec![7; n.div_ceil(7)],
            vec![5, ROW_GROUP_ROWS + 9, n],
        ] {
            let path = dir.path().join("out.parquet");
            let mut w = TableWriter::new(File::create(&path).unwrap(), &path, &names).unwrap();
            let mut start = 0;
            for len in chunks {
                let end = n.min(start + len);
                w.write_chunk(&[&t[start..end], &a[start..end]]).unwrap();
                start = end;
            }
            assert_eq!(w.finish().unwrap(), n as u64);
            let table = read_columns(&path, &["t", "a"], &Default::default()).unwrap();
            assert_eq!(table.column("t").unwrap(), &t[..]);
            assert_eq!(table.column("a").unwrap(), &a[..]);
            sizes.push(std::fs::metadata(&path).unwrap().len());
        }
        let smallest = *sizes.iter().min().unwrap() as f64;
        assert!(
            sizes.iter().all(|&s| s as f64 <= 1.2 * smallest),
            "file sizes {sizes:?}"
        );
    }
}
