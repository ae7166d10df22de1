//! Writes a report from synthetic data, to look at the figures:
//! `cargo run -p fluxcal-report --example sample_report -- /tmp/fluxcal-report-sample`

use fluxcal_report::{
    GradientSeries, PairSeries, ProbeSeries, ReportInput, SummaryRow, write_report,
};
use std::path::PathBuf;

/// Small deterministic noise source, so the example needs no random-number crate.
struct Lcg(u64);

impl Lcg {
    /// Roughly normal, unit variance (sum of 12 uniforms).
    fn gauss(&mut self) -> f64 {
        (0..12)
            .map(|_| {
                self.0 = self
                    .0
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (self.0 >> 11) as f64 / (1u64 << 53) as f64
            })
            .sum::<f64>()
            - 6.0
    }
}

fn probe(name: &str, n: usize, seed: u64) -> (ProbeSeries, SummaryRow) {
    let mut noise = Lcg(seed);
    let mut probe = ProbeSeries {
        name: name.into(),
        ..ProbeSeries::default()
    };
    for i in 0..n {
        let t = i as f64 / n as f64;
        let az = (t * 7.0 * 360.0) % 360.0 - 180.0;
        let el = 80.0 * (t * 3.0 * std::f64::consts::TAU).sin();
        let (a, e) = (az.to_radians(), el.to_radians());
        let before = 320.0 * a.cos() * e.cos() - 140.0 * e.sin() + 60.0 + 2.0 * noise.gauss();
        let after = 0.4 * (2.0 * a).sin() * e.cos() + 0.8 * noise.gauss();
        probe.before_error_nt.push(before);
        probe.after_error_nt.push(after);
        probe.direction_azimuth_deg.push(az);
        probe.direction_elevation_deg.push(el);
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let max = |v: &[f64]| v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let row = SummaryRow {
        name: name.into(),
        n_samples: n,
        before_rms_nt: rms(&probe.before_error_nt),
        before_max_nt: max(&probe.before_error_nt),
        after_rms_nt: rms(&probe.after_error_nt),
        after_max_nt: max(&probe.after_error_nt),
        sigma_nt: 0.81,
        alignment_angle_rad: None,
        alignment_sigma_rad: None,
        extra: vec![("iterations".into(), "6".into())],
    };
    (probe, row)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/tmp/fluxcal-report-sample"));
    let (p1, r1) = probe("P1", 2400, 1);
    let (p2, mut r2) = probe("P2", 2400, 2);
    r2.alignment_angle_rad = Some(3.1e-3);
    r2.alignment_sigma_rad = Some(0.12e-3);
    let mut noise = Lcg(3);
    let pair = PairSeries {
        name: "P2 − P1".into(),
        before_nt: (0..2400)
            .map(|i| 45.0 + 30.0 * (i as f64 / 140.0).sin() + noise.gauss())
            .collect(),
        after_nt: (0..2400).map(|_| 1.5 + 0.4 * noise.gauss()).collect(),
        ..PairSeries::default()
    };
    let gradient = GradientSeries {
        name: "P2 − P1".into(),
        baseline_m: 0.5,
        before_nt_per_m: pair.before_nt.iter().map(|v| v / 0.5).collect(),
        after_nt_per_m: pair.after_nt.iter().map(|v| v / 0.5).collect(),
        aligned: true,
        ..GradientSeries::default()
    };
    let input = ReportInput {
        title: "Calibration of gradiometer G1 (synthetic)".into(),
        summary: vec![r1, r2],
        probes: vec![p1, p2],
        inter_probe: vec![pair],
        notes: vec![
            "2412 samples read, 12 dropped (malformed rows)".into(),
            "7 attitude plateaus".into(),
        ],
        gradients: vec![gradient],
        ..ReportInput::default()
    };
    let files = write_report(&dir, &input)?;
    println!("{}", files.index.display());
    for f in &files.figures {
        println!("{}", f.display());
    }
    Ok(())
}
