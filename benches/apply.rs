//! Applying a calibration: `Correction::apply_into` alone (group `apply/correct_into`), the whole in-memory work of
//! `fluxcal apply` on a 4-probe survey (correct, total field, gradients), and streaming a Parquet
//! survey through `vector_chunks` with and without that work, at N = 1e3 … 1e6 epochs.
//!
//! ```sh
//! cargo bench --bench apply                 # about 2 minutes on 2 cores
//! cargo bench --bench apply -- parquet      # the Parquet streaming comparison only
//! ```
//!
//! Everything here is one thread. Throughput counts vector samples: N for `correct_into`, 4 N
//! (four probes) for the others.

mod common;

use std::hint::black_box;
use std::time::Duration;

use common::{SIZES, label, survey, survey_calibration, write_survey};
use criterion::{
    BenchmarkId, Criterion, SamplingMode, Throughput, criterion_group, criterion_main,
};
use fluxcal::Correction;
use fluxcal::align::Baselines;
use fluxcal::model::linalg::norm;
use fluxcal::prep::SessionSpec;
use fluxcal::read::{VectorChunk, read_spec, vector_chunks};

/// Rows per chunk when streaming: the default of `fluxcal apply --chunk-rows`.
const CHUNK_ROWS: usize = 65_536;

fn timing(group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>, n: usize) {
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    if n >= 1_000_000 {
        group.sample_size(20);
    }
}

/// What `fluxcal apply` computes per chunk before writing: corrected vectors, total fields and
/// the gradients of consecutive pairs, into reused buffers.
struct Work {
    correctors: Vec<Correction>,
    baselines: Baselines,
    corrected: Vec<Vec<[f64; 3]>>,
    total: Vec<Vec<f64>>,
    gradients: Vec<Vec<[f64; 3]>>,
}

impl Work {
    fn new() -> Work {
        let cal = survey_calibration();
        let positions: Vec<[f64; 3]> = cal
            .sensors
            .iter()
            .map(|s| s.position.expect("survey calibrations have positions"))
            .collect();
        let probes = cal.sensors.len();
        Work {
            correctors: cal
                .sensors
                .iter()
                .map(|s| s.correction().expect("a rotation"))
                .collect(),
            baselines: Baselines::new(&positions).expect("distinct positions"),
            corrected: vec![Vec::new(); probes],
            total: vec![Vec::new(); probes],
            gradients: vec![Vec::new(); probes - 1],
        }
    }

    fn run(&mut self, raw: &[Vec<[f64; 3]>]) -> f64 {
        let rows = raw.first().map_or(0, Vec::len);
        for (((out, total), readings), c) in self
            .corrected
            .iter_mut()
            .zip(&mut self.total)
            .zip(raw)
            .zip(&self.correctors)
        {
            out.resize(rows, [0.0; 3]);
            c.apply_into(readings, out).expect("buffers of one length");
            total.clear();
            total.extend(out.iter().map(norm));
        }
        for g in &mut self.gradients {
            g.resize(rows, [0.0; 3]);
        }
        let fields: Vec<&[[f64; 3]]> = self.corrected.iter().map(Vec::as_slice).collect();
        let mut outs: Vec<&mut [[f64; 3]]> =
            self.gradients.iter_mut().map(Vec::as_mut_slice).collect();
        self.baselines
            .gradients_into(&fields, &mut outs)
            .expect("buffers of one length");
        self.gradients[0].last().map_or(0.0, |g| g[0])
    }
}

fn bench_in_memory(c: &mut Criterion) {
    let cal = survey_calibration();
    let corrector = cal.sensors[1].correction().expect("a rotation");
    let mut work = Work::new();
    for n in SIZES {
        let data = survey(n);
        let probes = data.probes.len();

        let mut group = c.benchmark_group("apply/correct_into");
        group.throughput(Throughput::Elements(n as u64));
        timing(&mut group, n);
        let mut out = vec![[0.0; 3]; n];
        group.bench_with_input(
            BenchmarkId::from_parameter(label(n)),
            &data.probes[1],
            |b, r| {
                b.iter(|| {
                    corrector
                        .apply_into(black_box(r), &mut out)
                        .expect("buffers of one length");
                    black_box(&out);
                })
            },
        );
        group.finish();

        let mut group = c.benchmark_group("apply/correct_total_gradients");
        group.throughput(Throughput::Elements((n * probes) as u64));
        timing(&mut group, n);
        group.bench_with_input(
            BenchmarkId::from_parameter(label(n)),
            &data.probes,
            |b, raw| b.iter(|| work.run(black_box(raw))),
        );
        group.finish();
    }
}

fn stream(spec: &SessionSpec, dir: &std::path::Path, mut each: impl FnMut(&VectorChunk)) -> usize {
    let mut rows = 0;
    for chunk in vector_chunks(spec, dir, CHUNK_ROWS).expect("the survey opens") {
        let chunk = chunk.expect("the survey decodes");
        rows += chunk.time_s.len();
        each(&chunk);
    }
    rows
}

/// Streaming a Parquet survey: decoding alone against decoding plus the work of `fluxcal apply`
/// (writing the output excluded; `docs/performance.md` times the whole process).
fn bench_parquet_stream(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let mut work = Work::new();
    for n in [100_000, 1_000_000] {
        let sub = dir.path().join(label(n));
        let data = survey(n);
        let probes = data.probes.len();
        let spec_path = write_survey(&sub, &data);
        drop(data);
        let spec = read_spec(&spec_path).expect("the description reads back");
        let mut group = c.benchmark_group("apply/parquet_stream");
        group
            .throughput(Throughput::Elements((n * probes) as u64))
            .sample_size(10)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(if n >= 1_000_000 { 8 } else { 3 }))
            .sampling_mode(SamplingMode::Flat);
        group.bench_function(BenchmarkId::new("decode_only", label(n)), |b| {
            b.iter(|| {
                stream(&spec, &sub, |chunk| {
                    black_box(chunk);
                })
            })
        });
        group.bench_function(
            BenchmarkId::new("decode_correct_gradients", label(n)),
            |b| {
                b.iter(|| {
                    stream(&spec, &sub, |chunk| {
                        black_box(work.run(&chunk.field_nt));
                    })
                })
            },
        );
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = bench_in_memory, bench_parquet_stream
}
criterion_main!(benches);
