//! Streaming output tables (`fluxcal apply`): numeric columns written chunk by chunk, as CSV or
//! Parquet, so an output larger than memory never has to be held.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use polars::prelude::{
    BatchedWriter, Column, DataFrame, IntoColumn, NamedFrom, ParquetCompression, ParquetWriter,
    Series,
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
        /// Row groups on their way to the encoding thread.
        groups: GroupSender,
        /// Rows not yet written, one vector per column: fewer than [`ROW_GROUP_ROWS`].
        pending: Vec<Vec<f64>>,
    },
}

/// How the columns of a Parquet output are compressed. Survey data (noisy `f64`s) compresses
/// little: on the 16-probe lab session as a survey, `zstd` wrote 19 % fewer bytes than `none` and
/// `lz4` 1 % fewer, for about 3× and 1.3× `none`'s encoding time (docs/performance.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ParquetCodec {
    /// LZ4 (Parquet's `LZ4_RAW`): the fastest codec; read by pyarrow, polars, DuckDB and Spark.
    #[default]
    Lz4,
    /// Snappy: what pyarrow and Spark write by default.
    Snappy,
    /// Zstandard, default level: the smallest files, the slowest to write.
    Zstd,
    /// No compression.
    None,
}

impl ParquetCodec {
    fn polars(self) -> ParquetCompression {
        match self {
            ParquetCodec::Lz4 => ParquetCompression::Lz4Raw,
            ParquetCodec::Snappy => ParquetCompression::Snappy,
            ParquetCodec::Zstd => ParquetCompression::Zstd(None),
            ParquetCodec::None => ParquetCompression::Uncompressed,
        }
    }
}

/// Row groups queued for encoding: a thread of its own encodes, compresses and writes them while
/// the caller reads and corrects the next chunk, so `fluxcal apply` keeps two cores busy.
struct GroupSender {
    queue: Option<SyncSender<DataFrame>>,
    worker: Option<JoinHandle<Result<Box<ParquetFileWriter>>>>,
}

type ParquetFileWriter = BatchedWriter<BufWriter<File>>;

/// Row groups in flight at most: each is [`ROW_GROUP_ROWS`] × the columns × 8 bytes.
const GROUPS_IN_FLIGHT: usize = 2;

impl GroupSender {
    fn start(path: &Path, writer: ParquetFileWriter) -> GroupSender {
        let (queue, groups) = sync_channel(GROUPS_IN_FLIGHT);
        let path = path.to_path_buf();
        let worker = std::thread::spawn(move || encode_groups(&path, Box::new(writer), &groups));
        GroupSender {
            queue: Some(queue),
            worker: Some(worker),
        }
    }

    /// Queues one row group; the first error of the encoding thread, if it has stopped.
    fn send(&mut self, path: &Path, group: DataFrame) -> Result<()> {
        let sent = self.queue.as_ref().is_some_and(|q| q.send(group).is_ok());
        if sent {
            return Ok(());
        }
        // The thread stopped early: only on an error, which it returns.
        self.join(path).map(|_| ())
    }

    /// Waits for every queued group to be written; the writer, for its footer.
    fn join(&mut self, path: &Path) -> Result<Box<ParquetFileWriter>> {
        self.queue = None;
        let stopped = || SessionError::write(path, "the Parquet writer stopped".into());
        match self.worker.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) | None => Err(stopped()),
        }
    }
}

/// The encoding thread: writes row groups until the queue closes or a write fails.
fn encode_groups(
    path: &Path,
    mut writer: Box<ParquetFileWriter>,
    groups: &Receiver<DataFrame>,
) -> Result<Box<ParquetFileWriter>> {
    for group in groups {
        parquet_guarded(path, || writer.write_batch(&group))?;
    }
    Ok(writer)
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
        TableWriter::with_codec(file, path, names, ParquetCodec::default())
    }

    /// [`TableWriter::new`] with the Parquet columns compressed by `codec` (ignored for CSV).
    pub fn with_codec(
        file: File,
        path: &Path,
        names: &[String],
        codec: ParquetCodec,
    ) -> Result<TableWriter> {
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
                    ParquetWriter::new(BufWriter::new(file))
                        .with_compression(codec.polars())
                        .batched(empty.schema())
                })?;
                Sink::Parquet {
                    groups: GroupSender::start(path, writer),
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
            Sink::Parquet { groups, pending } => {
                let mut start = 0;
                while start < rows {
                    let buffered = pending.first().map_or(0, Vec::len);
                    if buffered == 0 && rows - start >= ROW_GROUP_ROWS {
                        // A whole row group straight from the caller's chunk, without a copy.
                        let end = start + ROW_GROUP_ROWS;
                        let group: Vec<&[f64]> = columns.iter().map(|c| &c[start..end]).collect();
                        groups.send(&self.path, frame(&self.path, &self.names, &group)?)?;
                        start = end;
                        continue;
                    }
                    let end = rows.min(start + ROW_GROUP_ROWS - buffered);
                    for (p, c) in pending.iter_mut().zip(columns) {
                        p.extend_from_slice(&c[start..end]);
                    }
                    start = end;
                    if pending.first().map_or(0, Vec::len) >= ROW_GROUP_ROWS {
                        flush_pending(&self.path, &self.names, groups, pending)?;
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
                mut groups,
                mut pending,
            } => {
                flush_pending(&self.path, &self.names, &mut groups, &mut pending)?;
                let writer = groups.join(&self.path)?;
                parquet_guarded(&self.path, || writer.finish())?;
            }
        }
        Ok(self.rows)
    }
}

/// Queues the buffered rows, if any, as one row group and empties the buffer.
fn flush_pending(
    path: &Path,
    names: &[String],
    groups: &mut GroupSender,
    pending: &mut [Vec<f64>],
) -> Result<()> {
    if pending.first().is_none_or(Vec::is_empty) {
        return Ok(());
    }
    let group: Vec<&[f64]> = pending.iter().map(Vec::as_slice).collect();
    groups.send(path, frame(path, names, &group)?)?;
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
    fn every_codec_reads_back_the_same_values() {
        let dir = tempfile::tempdir().unwrap();
        let names: Vec<String> = ["t", "a"].iter().map(|s| s.to_string()).collect();
        let n = 2 * ROW_GROUP_ROWS + 17;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.004).collect();
        let a: Vec<f64> = (0..n).map(|i| 5e4 * (i as f64 * 0.37).sin()).collect();
        let mut sizes = Vec::new();
        for codec in [
            ParquetCodec::Lz4,
            ParquetCodec::Snappy,
            ParquetCodec::Zstd,
            ParquetCodec::None,
        ] {
            let path = dir.path().join(format!("{codec:?}.parquet"));
            let file = File::create(&path).unwrap();
            let mut w = TableWriter::with_codec(file, &path, &names, codec).unwrap();
            for part in t.chunks(10_000).zip(a.chunks(10_000)) {
                w.write_chunk(&[part.0, part.1]).unwrap();
            }
            assert_eq!(w.finish().unwrap(), n as u64);
            let table = read_columns(&path, &["t", "a"], &Default::default()).unwrap();
            assert_eq!(table.column("t").unwrap(), &t[..], "{codec:?}");
            assert_eq!(table.column("a").unwrap(), &a[..], "{codec:?}");
            sizes.push(std::fs::metadata(&path).unwrap().len());
        }
        // The codecs differ: uncompressed is the largest of the four.
        assert!(sizes.iter().take(3).all(|&s| s < sizes[3]), "{sizes:?}");
    }

    #[test]
    fn a_failing_disk_is_reported_by_the_writer_not_lost_in_its_thread() {
        let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
            return;
        };
        let names: Vec<String> = ["t"].iter().map(|s| s.to_string()).collect();
        let path = Path::new("out.parquet");
        let column: Vec<f64> = (0..3 * ROW_GROUP_ROWS).map(|i| i as f64).collect();
        let mut w = TableWriter::new(full, path, &names).unwrap();
        let written = column
            .chunks(ROW_GROUP_ROWS)
            .try_for_each(|c| w.write_chunk(&[c]));
        let error = written.and_then(|()| w.finish().map(|_| ())).unwrap_err();
        assert!(matches!(error, SessionError::DiskFull { .. }), "{error:?}");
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
