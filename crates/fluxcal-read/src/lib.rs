//! Reading synchronous multi-sensor fluxgate sessions: the files in, checked, as plain vectors.
//!
//! This crate reads a session description (RON, see `docs/formats.md`) and the data files it
//! names — CSV, Parquet or XYZ, chosen by extension — into a [`fluxcal_prep::Session`]: one
//! vector stream (every probe on one time base) and an optional scalar reference on its own
//! clock. It also reads paired samples for a single-sensor fit ([`read_paired`]), any named
//! columns ([`read_columns`]), streams a survey's vector file in chunks ([`vector_chunks`]), and
//! writes CSV/Parquet files ([`write_csv`], [`write_parquet`], [`TableWriter`]).
//!
//! Every value is checked once, here at the edge: finite numbers, strictly increasing time stamps,
//! a positive total field. An error names the file, the line (Parquet: the row), the column and
//! what to do; nothing reachable from the public API panics on bad input.
//!
//! What this crate must not know: despiking, plateaus, time alignment or fit samples (that is
//! `fluxcal-prep`, which it feeds), the calibration model or any solver, the command line, how a
//! result is reported. It is the only crate of the workspace that depends on polars.
#![warn(missing_docs)]

mod chunks;
mod error;
mod load;
mod paired;
mod read;
mod sink;
mod temperature;
mod write;

pub use chunks::{VectorChunk, VectorChunks, vector_chunks, vector_chunks_from_file};
pub use error::{Place, Result, SessionError};
pub use load::{
    LoadReport, load_session, load_session_from_spec, load_session_with_progress,
    load_session_with_report, read_spec, spec_from_str,
};
pub use paired::{PairedColumns, PairedTable, read_paired, read_paired_in};
pub use read::{
    Format, ReadOptions, SkipCount, SkipReason, SkipReport, Table, read_columns,
    time_column_holds_dates,
};
pub use sink::{ParquetCodec, ROW_GROUP_ROWS, TableWriter};
pub use write::{write_csv, write_parquet, write_parquet_with_row_groups};
