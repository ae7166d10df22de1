//! The vector stream of a session in chunks, for surveys larger than memory: only one chunk's
//! rows (and the reader's buffer) are held at a time.

use std::path::Path;

use fluxcal_prep::SessionSpec;

use crate::error::Result;
use crate::load::{
    check_spec, negate, negated_columns, probe_triples, read_spec, spec_dir, vector_plan,
};
use crate::read::{Accumulator, RowSource, SkipReport, open_source};
use crate::temperature::TemperatureColumns;

/// Consecutive vector samples of every probe.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VectorChunk {
    /// Index of the chunk's first sample among the samples kept so far (0 for the first chunk).
    pub first_sample: u64,
    /// Sample times, s, strictly increasing (also across chunks).
    pub time_s: Vec<f64>,
    /// One entry per probe, in the order of the session description: (x, y, z) readings, nT.
    pub field_nt: Vec<Vec<[f64; 3]>>,
    /// Rows dropped while reading this chunk (missing-value markers).
    pub skipped: SkipReport,
    /// One entry per probe: its own temperature at each sample, °C; `None` when the session
    /// names no temperature columns.
    pub temperature_c: Option<Vec<Vec<f64>>>,
}

/// An iterator over the vector file's chunks; see [`vector_chunks`]. After an error it ends.
pub struct VectorChunks {
    source: Box<dyn RowSource>,
    acc: Accumulator,
    chunk_rows: usize,
    probes: usize,
    /// The vector source's declared units, to nT.
    factor_to_nt: f64,
    /// Columns written `-name` in the description.
    negated: Vec<usize>,
    /// Where the probes' temperatures come from.
    temperatures: TemperatureColumns,
    samples_done: u64,
    finished: bool,
}

impl std::fmt::Debug for VectorChunks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VectorChunks")
            .field("file", &self.acc.file())
            .field("chunk_rows", &self.chunk_rows)
            .field("samples_done", &self.samples_done)
            .finish_non_exhaustive()
    }
}

/// Streams the vector file of a session description (paths relative to `base_dir`) in chunks of
/// `chunk_rows` samples (at least 1; the last chunk may be shorter). The checks are those of
/// [`crate::load_session`]; an invalid row ends the iteration with its error.
pub fn vector_chunks(
    spec: &SessionSpec,
    base_dir: &Path,
    chunk_rows: usize,
) -> Result<VectorChunks> {
    check_spec(spec, base_dir)?;
    let path = base_dir.join(&spec.vector.path);
    let plan = vector_plan(spec);
    let source = open_source(&path, &plan)?;
    Ok(VectorChunks {
        source,
        acc: Accumulator::new(&path, plan, spec.skip_invalid),
        chunk_rows: chunk_rows.max(1),
        probes: spec.sensors.len(),
        factor_to_nt: spec.vector.units.unwrap_or_default().factor_to_nt(),
        negated: negated_columns(spec),
        temperatures: TemperatureColumns::of(spec, base_dir)?,
        samples_done: 0,
        finished: false,
    })
}

/// [`vector_chunks`] of the session described by the RON file `spec_path`.
pub fn vector_chunks_from_file(spec_path: &Path, chunk_rows: usize) -> Result<VectorChunks> {
    let spec = read_spec(spec_path)?;
    vector_chunks(&spec, &spec_dir(spec_path), chunk_rows)
}

impl VectorChunks {
    /// Bytes of the vector file read so far and its size, for a progress bar.
    pub fn progress(&self) -> (u64, u64) {
        (self.source.bytes_done(), self.source.bytes_total())
    }

    fn next_chunk(&mut self) -> Result<Option<VectorChunk>> {
        let more = self.source.fill(&mut self.acc, self.chunk_rows)?;
        if !more {
            self.finished = true;
        }
        if self.acc.rows() == 0 {
            self.acc.check_not_empty(self.samples_done)?;
            // Rows dropped after the last kept sample still get reported, in an empty chunk.
            let skipped = self.acc.take_skipped();
            let empty = vec![Vec::new(); self.probes];
            let tail = VectorChunk {
                first_sample: self.samples_done,
                time_s: Vec::new(),
                field_nt: empty,
                skipped,
                temperature_c: None,
            };
            return Ok((tail.skipped.total() > 0).then_some(tail));
        }
        let mut columns = self.acc.take_columns();
        negate(&mut columns, &self.negated);
        // Units are converted here, as `load_session` does: a survey in µT applies in nT.
        let factor = self.factor_to_nt;
        let field_nt = (0..self.probes)
            .map(|p| {
                let mut triples = probe_triples(&columns, p);
                if factor != 1.0 {
                    triples.iter_mut().for_each(|v| *v = v.map(|x| x * factor));
                }
                triples
            })
            .collect();
        let mut columns = columns.into_iter();
        let time_s = columns.next().unwrap_or_default();
        // The vector file's temperature columns follow every probe's three components.
        let in_vector = columns.skip(3 * self.probes).collect();
        let temperature_c = self.temperatures.per_probe(&time_s, in_vector)?;
        let chunk = VectorChunk {
            first_sample: self.samples_done,
            time_s,
            field_nt,
            skipped: self.acc.take_skipped(),
            temperature_c,
        };
        self.samples_done += chunk.time_s.len() as u64;
        Ok(Some(chunk))
    }
}

impl Iterator for VectorChunks {
    type Item = Result<VectorChunk>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.finished {
            return None;
        }
        match self.next_chunk() {
            Ok(chunk) => chunk.map(Ok),
            Err(e) => {
                self.finished = true;
                Some(Err(e))
            }
        }
    }
}
