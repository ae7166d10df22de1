//! Reading named numeric columns from CSV, Parquet and XYZ files, one chunk of rows at a time.
//!
//! Each format finds a row's fields its own way (`csv.rs`, `xyz.rs`, `parquet.rs`); what happens
//! next — parsing, checking, dropping or refusing bad rows, the time order — is shared (`rows.rs`).

mod csv;
mod csv_bulk;
mod parquet;
mod parquet_checksum;
mod rows;
mod skip;
mod time;
mod xyz;

use std::fs::File;
use std::path::Path;

pub(crate) use parquet::guarded as parquet_guarded;
pub(crate) use rows::{Accumulator, ColumnPlan, ColumnRole, plausible_temperature};
pub use skip::{SkipCount, SkipReason, SkipReport};

use crate::error::{Result, SessionError};

/// Rows per read step: progress is reported between steps, and a Parquet slice is this long.
pub(crate) const STEP_ROWS: usize = 65_536;

/// A data file's format, from its extension (case-insensitive).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `.csv`: comma-separated, one header line of column names.
    Csv,
    /// `.parquet`: columnar; numeric, Datetime or string columns.
    Parquet,
    /// `.xyz`: whitespace-separated airborne survey layout with `/` comments and `*` for missing.
    Xyz,
}

impl Format {
    /// The format of `path` by its extension.
    pub fn from_path(path: &Path) -> Result<Format> {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        match extension.as_str() {
            "csv" => Ok(Format::Csv),
            "parquet" => Ok(Format::Parquet),
            "xyz" => Ok(Format::Xyz),
            _ => Err(SessionError::UnsupportedFormat {
                file: path.to_path_buf(),
                extension,
            }),
        }
    }
}

/// How [`read_columns`] treats the columns it reads.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// The column (one of those asked for) holding time stamps: seconds or ISO-8601 date-times,
    /// read as seconds (since the Unix epoch for date-times), required strictly increasing.
    pub time_column: Option<String>,
    /// Columns (among those asked for) that must be strictly positive, e.g. a total field, nT
    /// (also bounded by ±[`fluxcal_model::MAX_READING_NT`]).
    pub positive_columns: Vec<String>,
    /// Drop malformed rows (wrong field count, unparsable or non-finite numbers, non-positive
    /// values) and count them in [`Table::skipped`], instead of failing at the first.
    pub skip_invalid: bool,
}

/// Columns read from a file, in the order asked for, all of one length.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    /// Column names, as asked for.
    pub names: Vec<String>,
    /// Column values, one `Vec` per name.
    pub columns: Vec<Vec<f64>>,
    /// Rows dropped, by reason.
    pub skipped: SkipReport,
}

impl Table {
    /// The values of the column `name`, if it was read.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        self.columns.get(i).map(Vec::as_slice)
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }
}

/// Reads the named columns of a CSV, Parquet or XYZ file (by extension), and only those.
///
/// Every value must be a finite number (the time column may also hold ISO-8601 date-times);
/// XYZ `*` and Parquet nulls mark missing values, and their rows are dropped and counted.
///
/// ```no_run
/// use fluxcal_read::{read_columns, ReadOptions};
/// let options = ReadOptions { time_column: Some("t".into()), ..ReadOptions::default() };
/// let table = read_columns("flux.csv".as_ref(), &["t", "flux_a_x"], &options)?;
/// println!("{} rows", table.rows());
/// # Ok::<(), fluxcal_read::SessionError>(())
/// ```
pub fn read_columns(path: &Path, columns: &[&str], options: &ReadOptions) -> Result<Table> {
    let plan = plan_for(columns, options)?;
    read_table(path, plan, options.skip_invalid, &mut |_, _| {})
}

/// The column plan of a `read_columns` request, refusing names asked for twice.
fn plan_for(columns: &[&str], options: &ReadOptions) -> Result<ColumnPlan> {
    for (i, name) in columns.iter().enumerate() {
        if columns.get(..i).is_some_and(|before| before.contains(name)) {
            return Err(SessionError::InvalidRequest {
                message: format!("column '{name}' is asked for twice"),
            });
        }
    }
    let mentioned = options.time_column.iter().chain(&options.positive_columns);
    for name in mentioned {
        if !columns.contains(&name.as_str()) {
            return Err(SessionError::InvalidRequest {
                message: format!(
                    "column '{name}' has a role in the read options but is not among the columns asked for"
                ),
            });
        }
    }
    let roles = columns
        .iter()
        .map(|&name| {
            if options.time_column.as_deref() == Some(name) {
                ColumnRole::Time
            } else if options.positive_columns.iter().any(|p| p == name) {
                ColumnRole::Positive
            } else {
                ColumnRole::Number
            }
        })
        .collect();
    Ok(ColumnPlan {
        names: columns.iter().map(|s| (*s).to_owned()).collect(),
        roles,
    })
}

/// Reads a whole file into a table, calling `progress(bytes done, bytes total)` between steps.
pub(crate) fn read_table(
    path: &Path,
    plan: ColumnPlan,
    skip_invalid: bool,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Table> {
    // A whole CSV file is parsed in parallel when every row is plain; otherwise (a bad row, or
    // a row to skip) it is read again row by row, which names the line and column.
    // A Parquet file likewise is taken column by column, a row group at a time.
    let plain = match Format::from_path(path)? {
        Format::Csv => {
            let (file, size) = open_data_file(path)?;
            let source = csv::CsvSource::open(path, file, size, &plan.names)?;
            csv_bulk::read_plain(path, source, &plan, progress)?
        }
        Format::Parquet => {
            let (file, size) = open_data_file(path)?;
            parquet::ParquetSource::open(path, file, size, &plan)?.read_plain(progress)?
        }
        Format::Xyz => None,
    };
    if let Some(columns) = plain {
        return Ok(Table {
            names: plan.names,
            columns,
            skipped: SkipReport::default(),
        });
    }
    read_row_by_row(path, plan, skip_invalid, progress)
}

/// [`read_table`] one row at a time: the reader that names a bad row's line and column.
fn read_row_by_row(
    path: &Path,
    plan: ColumnPlan,
    skip_invalid: bool,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Table> {
    let mut source = open_source(path, &plan)?;
    let total = source.bytes_total();
    let mut acc = Accumulator::new(path, plan, skip_invalid);
    loop {
        let target = acc.rows().saturating_add(STEP_ROWS);
        let more = source.fill(&mut acc, target)?;
        progress(source.bytes_done(), total);
        if !more {
            break;
        }
    }
    acc.check_not_empty(acc.rows() as u64)?;
    let names = acc.plan().names.clone();
    Ok(Table {
        names,
        columns: acc.take_columns(),
        skipped: acc.take_skipped(),
    })
}

/// Whether the time column `column` of `path` holds date-times (ISO-8601 text, or a Parquet
/// Datetime column), judged by its first data row: then its seconds count from the Unix epoch
/// and date the recording. `false` when that row's time is a plain number of seconds, or is not
/// readable as a time.
pub fn time_column_holds_dates(path: &Path, column: &str) -> bool {
    let first_row_reads_as = |role: ColumnRole| -> bool {
        let plan = ColumnPlan {
            names: vec![column.to_owned()],
            roles: vec![role],
        };
        let Ok(mut source) = open_source(path, &plan) else {
            return false;
        };
        let mut acc = Accumulator::new(path, plan, false);
        source.fill(&mut acc, 1).is_ok() && acc.rows() > 0
    };
    first_row_reads_as(ColumnRole::Time) && !first_row_reads_as(ColumnRole::Number)
}

/// A file's rows, offered to an accumulator a step at a time.
pub(crate) trait RowSource {
    /// Offers rows until `acc` holds `max_rows` accepted rows or the file ends; `false` at the end.
    fn fill(&mut self, acc: &mut Accumulator, max_rows: usize) -> Result<bool>;
    /// Bytes consumed so far (for Parquet, estimated from the rows read).
    fn bytes_done(&self) -> u64;
    /// The file's size, bytes.
    fn bytes_total(&self) -> u64;
}

/// Opens `path` by extension and finds the planned columns in its header or schema.
pub(crate) fn open_source(path: &Path, plan: &ColumnPlan) -> Result<Box<dyn RowSource>> {
    let format = Format::from_path(path)?;
    let (file, size) = open_data_file(path)?;
    Ok(match format {
        Format::Csv => Box::new(csv::CsvSource::open(path, file, size, &plan.names)?),
        Format::Xyz => Box::new(xyz::XyzSource::open(path, file, size, &plan.names)?),
        Format::Parquet => Box::new(parquet::ParquetSource::open(path, file, size, plan)?),
    })
}

/// The metadata of a regular file, telling a missing file and a directory apart.
pub(crate) fn regular_file_metadata(path: &Path) -> Result<std::fs::Metadata> {
    let file = path.to_path_buf();
    let metadata = std::fs::metadata(path).map_err(|source| match source.kind() {
        std::io::ErrorKind::NotFound => SessionError::NotFound { file: file.clone() },
        _ => SessionError::Unreadable {
            file: file.clone(),
            source,
        },
    })?;
    if metadata.is_dir() {
        return Err(SessionError::IsDirectory { file });
    }
    if !metadata.is_file() {
        // A pipe, socket or device has no length to read and cannot be read twice.
        return Err(SessionError::NotRegularFile { file });
    }
    Ok(metadata)
}

/// Opens a file for reading, telling a missing file, a directory and an empty file apart.
pub(crate) fn open_data_file(path: &Path) -> Result<(File, u64)> {
    let file = path.to_path_buf();
    let metadata = regular_file_metadata(path)?;
    if metadata.len() == 0 {
        return Err(SessionError::EmptyFile { file });
    }
    let handle = File::open(path).map_err(|source| SessionError::Unreadable { file, source })?;
    Ok((handle, metadata.len()))
}

/// The separator a header of one field is really split by, when splitting it there yields `name`:
/// a `;`- or tab-separated file read as comma-separated.
fn other_separator(header: &[String], name: &str) -> Option<char> {
    let [only] = header else { return None };
    [';', '\t', '|'].into_iter().find(|&sep| {
        only.split(sep)
            .any(|field| field.trim().trim_matches('"') == name)
    })
}

/// Index of each wanted name in `header`, or the error naming the missing or repeated one.
pub(crate) fn find_columns(
    file: &Path,
    header: &[String],
    wanted: &[String],
) -> Result<Vec<usize>> {
    wanted
        .iter()
        .map(|name| {
            let mut hits = header.iter().enumerate().filter(|(_, h)| *h == name);
            let first = hits.next().map(|(i, _)| i);
            let repeats = hits.count();
            match first {
                None if let Some(separator) = other_separator(header, name) => {
                    Err(SessionError::Separator {
                        file: file.to_path_buf(),
                        separator,
                    })
                }
                None => Err(SessionError::MissingColumn {
                    file: file.to_path_buf(),
                    column: name.clone(),
                    available: header.to_vec(),
                }),
                Some(_) if repeats > 0 => Err(SessionError::AmbiguousColumn {
                    file: file.to_path_buf(),
                    column: name.clone(),
                    count: repeats + 1,
                }),
                Some(i) => Ok(i),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_date_time_stamps_date_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let holds_dates = |name: &str, text: &str| {
            let path = dir.path().join(name);
            std::fs::write(&path, text).unwrap();
            time_column_holds_dates(&path, "t")
        };
        assert!(holds_dates(
            "iso.csv",
            "t,x\n2026-03-01T12:00:00Z,1\n2026-03-01T12:00:01Z,2\n"
        ));
        assert!(holds_dates("day.csv", "x,t\n1,2026-03-01\n"));
        assert!(!holds_dates(
            "seconds.csv",
            "t,x\n1772366400,1\n1772366401,2\n"
        ));
        assert!(!holds_dates("relative.csv", "t,x\n0.0,1\n0.04,2\n"));
        assert!(!holds_dates("empty.csv", "t,x\n"));
        assert!(!holds_dates("bad.csv", "t,x\nnoon,1\n2026-03-01,2\n"));
        assert!(!holds_dates("other.csv", "s,x\n2026-03-01,1\n"));
        assert!(holds_dates(
            "iso.xyz",
            "/ t x\n2026-03-01T12:00:00Z 1\n2026-03-01T12:00:01Z 2\n"
        ));
        assert!(!holds_dates("missing.csv.parquet", ""));
    }

    #[test]
    fn format_by_extension() {
        assert_eq!(
            Format::from_path(Path::new("a/b.CSV")).unwrap(),
            Format::Csv
        );
        assert_eq!(
            Format::from_path(Path::new("b.parquet")).unwrap(),
            Format::Parquet
        );
        assert_eq!(Format::from_path(Path::new("b.xyz")).unwrap(), Format::Xyz);
        let e = Format::from_path(Path::new("b.xlsx")).unwrap_err();
        assert!(
            matches!(e, SessionError::UnsupportedFormat { ref extension, .. } if extension == "xlsx")
        );
        assert!(Format::from_path(Path::new("noext")).is_err());
    }

    #[test]
    fn plan_refuses_repeats_and_stray_roles() {
        let options = ReadOptions::default();
        assert!(matches!(
            plan_for(&["a", "a"], &options),
            Err(SessionError::InvalidRequest { .. })
        ));
        let options = ReadOptions {
            time_column: Some("t".into()),
            ..ReadOptions::default()
        };
        assert!(plan_for(&["a"], &options).is_err());
        let plan = plan_for(&["t", "a"], &options).unwrap();
        assert_eq!(plan.roles, vec![ColumnRole::Time, ColumnRole::Number]);
    }

    fn both_readers(text: &[u8], plan: &ColumnPlan) -> (Option<Table>, Result<Table>) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.csv");
        std::fs::write(&path, text).unwrap();
        let (file, size) = open_data_file(&path).unwrap();
        let source = csv::CsvSource::open(&path, file, size, &plan.names).unwrap();
        let bulk = csv_bulk::read_plain(&path, source, plan, &mut |_, _| {})
            .unwrap()
            .map(|columns| Table {
                names: plan.names.clone(),
                columns,
                skipped: SkipReport::default(),
            });
        let rows = read_row_by_row(&path, plan.clone(), false, &mut |_, _| {});
        (bulk, rows)
    }

    #[test]
    fn the_bulk_reader_gives_the_row_reader_s_values() {
        let plan = ColumnPlan {
            names: vec!["t".into(), "F".into(), "x".into()],
            roles: vec![ColumnRole::Time, ColumnRole::Positive, ColumnRole::Number],
        };
        // Many blocks' worth of rows, CRLF, blanks, blank lines, an unused column, ISO times.
        let mut text = String::from("\u{feff}x, skip ,t,F\r\n");
        for i in 0..400_000u32 {
            let x = f64::from(i) * 0.123_456_789_012_345 - 1e4;
            let t = if i % 7 == 0 {
                format!(
                    "1970-01-02T00:00:{:02}.{:06}Z",
                    i / 10_000,
                    i % 10_000 * 100
                )
            } else {
                format!("{}", 86_400.0 + f64::from(i) * 1e-4)
            };
            text.push_str(&format!(" {x:e} ,a b,{t},{}\r\n", 5e4 + x));
            if i % 50_000 == 3 {
                text.push_str("  \r\n\n");
            }
        }
        text.push_str("1e4,,1e6,1"); // last line without a line break
        let (bulk, rows) = both_readers(text.as_bytes(), &plan);
        let rows = rows.unwrap();
        assert_eq!(rows.rows(), 400_001);
        assert_eq!(bulk.as_ref(), Some(&rows));
    }

    #[test]
    fn the_bulk_reader_leaves_bad_and_quoted_rows_to_the_row_reader() {
        let plan = ColumnPlan {
            names: vec!["t".into(), "F".into()],
            roles: vec![ColumnRole::Time, ColumnRole::Positive],
        };
        for text in [
            "t,F\n0,1\n1,-1\n",
            "t,F\n0,1\n1,\"2\"\n",
            "t,F\n0,1\n1,2,3\n",
            "t,F\n0,1\n0,2\n",
            "t,F\n",
            "t,F\n0,NaN\n",
        ] {
            let (bulk, rows) = both_readers(text.as_bytes(), &plan);
            assert_eq!(bulk, None, "{text:?}");
            if text.contains('"') {
                assert_eq!(rows.unwrap().columns, vec![vec![0.0, 1.0], vec![1.0, 2.0]]);
            } else {
                assert!(rows.is_err(), "{text:?}");
            }
        }
    }

    #[test]
    fn find_columns_names_what_exists() {
        let header: Vec<String> = ["t", "x", "x"].iter().map(|s| s.to_string()).collect();
        let f = Path::new("f.csv");
        assert_eq!(find_columns(f, &header, &["t".into()]).unwrap(), vec![0]);
        let e = find_columns(f, &header, &["F".into()]).unwrap_err();
        assert!(e.to_string().contains("'t', 'x', 'x'"));
        assert!(matches!(
            find_columns(f, &header, &["x".into()]),
            Err(SessionError::AmbiguousColumn { count: 2, .. })
        ));
    }
}
