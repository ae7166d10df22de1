//! `calibrate_session` of a simulated 4-probe, 50-attitude gradiometer session held in memory
//! (no file reading): time alignment, plateau detection, the four fits in parallel (rayon) and
//! the aligner, at N = 1e3 … 1e6 vector samples per probe.
//!
//! ```sh
//! cargo bench --bench session               # about 2 minutes on 2 cores
//! ```
//!
//! N sets the fluxgate rate (N over the default 796 s schedule: 1.26 Hz … 1256 Hz), so the
//! dwells keep their length in seconds; the plateau detection is the default (1 s window, 2 s
//! shortest plateau, spike rejection on), its window widened to 2.5 sample periods (2 s, 4 s
//! shortest plateau) at 1.26 Hz so that the window holds more than one sample.
//! Two sample modes: `plateaus` (the default: one averaged row per plateau, 50 rows per fit)
//! and `static_samples` (every static sample, about 75 % of N rows per fit, cluster-robust
//! covariance). The throughput counts all vector samples of the four probes (4 N).
//!
//! `calibrate_session_16`: the scale target of issue #12, the 16-probe session of
//! `configs/lab-gradiometer-16.ron` (250 Hz, 50 attitudes of 70 s dwell and 10 s moves,
//! 997 500 samples per probe) in the default mode, alignment bootstrap included:
//!
//! ```sh
//! cargo bench --profile release --bench session -- calibrate_session_16
//! ```

mod common;

use std::hint::black_box;
use std::time::Duration;

use common::{SIZES, label};
use criterion::{
    BenchmarkId, Criterion, SamplingMode, Throughput, criterion_group, criterion_main,
};
use fluxcal::pipeline::{CalibrateOptions, calibrate_session};
use fluxcal::prep::{PlateauSpec, SampleMode, Session};
use fluxcal::sim::{LabConfig, simulate_lab};

/// The default schedule's length: 50 dwells of 12 s and 49 moves of 4 s.
const SCHEDULE_S: f64 = 50.0 * 12.0 + 49.0 * 4.0;

/// The default 4-probe session with `n` vector samples per probe.
fn lab_session(n: usize) -> Session {
    let mut config = LabConfig::default_gradiometer();
    config.fluxgate.rate_hz = n as f64 / SCHEDULE_S;
    simulate_lab(&config)
        .expect("a valid configuration")
        .session
}

/// The default plateau detection, its window widened to hold a few samples at the lowest rate
/// (the 1 s default is shorter than the 0.8 s sample period of N = 1e3).
fn options(mode: SampleMode, n: usize) -> CalibrateOptions {
    let period_s = SCHEDULE_S / n as f64;
    let window_s = (2.5 * period_s).max(1.0);
    CalibrateOptions {
        plateaus: Some(PlateauSpec {
            window_s,
            min_duration_s: (2.0 * window_s).max(2.0),
            mode,
            ..PlateauSpec::default()
        }),
        ..CalibrateOptions::default()
    }
}

fn bench_calibrate_session(c: &mut Criterion) {
    for n in SIZES {
        let session = lab_session(n);
        let probes = session.vector.probes.len();
        let mut group = c.benchmark_group("calibrate_session");
        group.throughput(Throughput::Elements((n * probes) as u64));
        if n >= 100_000 {
            group
                .sample_size(10)
                .warm_up_time(Duration::from_millis(500))
                .measurement_time(Duration::from_secs(if n >= 1_000_000 { 5 } else { 2 }))
                .sampling_mode(SamplingMode::Flat);
        } else {
            group
                .sample_size(20)
                .warm_up_time(Duration::from_millis(500))
                .measurement_time(Duration::from_secs(2));
        }
        for (name, mode) in [
            ("plateaus", SampleMode::Plateaus),
            ("static_samples", SampleMode::StaticSamples),
        ] {
            let opts = options(mode, n);
            let first = calibrate_session(&session, &opts).expect("the session calibrates");
            if n == SIZES[0] || n == 1_000_000 {
                eprintln!(
                    "calibrate_session {name} N = {}: {} rows per fit, {} plateaus",
                    label(n),
                    first.prepare.samples_fitted,
                    first.prepare.plateaus_found
                );
            }
            group.bench_with_input(BenchmarkId::new(name, label(n)), &session, |b, s| {
                b.iter(|| calibrate_session(black_box(s), &opts).expect("the session calibrates"))
            });
        }
        group.finish();
    }
}

fn bench_gradiometer_16(c: &mut Criterion) {
    let config = LabConfig::from_ron_str(include_str!("../configs/lab-gradiometer-16.ron"))
        .expect("the 16-probe configuration parses");
    let session = simulate_lab(&config)
        .expect("a valid configuration")
        .session;
    let n = session.vector.time_s.len();
    let probes = session.vector.probes.len();
    let options = CalibrateOptions::default();
    let first = calibrate_session(&session, &options).expect("the session calibrates");
    eprintln!(
        "calibrate_session_16: {probes} probes × {n} samples, {} plateaus, {} rows per fit",
        first.prepare.plateaus_found, first.prepare.samples_fitted
    );
    let mut group = c.benchmark_group("calibrate_session_16");
    group
        .throughput(Throughput::Elements((n * probes) as u64))
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(10))
        .sampling_mode(SamplingMode::Flat);
    group.bench_function("plateaus/16x1e6", |b| {
        b.iter(|| calibrate_session(black_box(&session), &options).expect("the session calibrates"))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = bench_calibrate_session, bench_gradiometer_16
}
criterion_main!(benches);
