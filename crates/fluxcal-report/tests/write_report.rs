//! End-to-end: reports written from synthetic data, including the awkward cases.

use fluxcal_report::{PairSeries, ProbeSeries, ReportError, ReportInput, SummaryRow, write_report};
use std::path::Path;

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

fn wave(n: usize, amplitude: f64, period: f64) -> Vec<f64> {
    (0..n)
        .map(|i| amplitude * (i as f64 / period).sin())
        .collect()
}

fn probe(name: &str, n: usize) -> ProbeSeries {
    ProbeSeries {
        name: name.into(),
        before_error_nt: wave(n, 300.0, 50.0),
        after_error_nt: wave(n, 0.8, 3.0),
        direction_azimuth_deg: (0..n).map(|i| (i as f64 * 7.3) % 360.0 - 180.0).collect(),
        direction_elevation_deg: wave(n, 80.0, 90.0),
    }
}

fn row(name: &str, n: usize) -> SummaryRow {
    SummaryRow {
        name: name.into(),
        n_samples: n,
        before_rms_nt: 212.0,
        before_max_nt: 300.0,
        after_rms_nt: 0.56,
        after_max_nt: 0.8,
        sigma_nt: 0.5,
        ..SummaryRow::default()
    }
}

fn gradiometer(n: usize) -> ReportInput {
    let mut p2 = row("P2", n);
    p2.alignment_angle_rad = Some(2.5e-3);
    p2.alignment_sigma_rad = Some(1e-4);
    ReportInput {
        title: "Synthetic gradiometer <G1>".into(),
        summary: vec![row("P1", n), p2],
        probes: vec![probe("P1", n), probe("P2", n)],
        inter_probe: vec![PairSeries {
            name: "P2 − P1".into(),
            before_nt: wave(n, 40.0, 30.0).iter().map(|v| v + 50.0).collect(),
            after_nt: wave(n, 1.0, 5.0).iter().map(|v| v + 1.5).collect(),
        }],
        notes: vec!["500 samples read, 3 dropped".into()],
    }
}

/// Every listed file exists and is non-empty; PNGs are PNGs; SVGs carry their axis labels.
fn check_files(dir: &Path, input: &ReportInput) -> Vec<String> {
    let files = write_report(dir, input).expect("report written");
    assert!(files.index.ends_with("index.html"));
    let md = std::fs::read_to_string(dir.join("index.md")).unwrap();
    let html = std::fs::read_to_string(&files.index).unwrap();
    assert!(md.starts_with("# "), "{md}");
    let mut svgs = Vec::new();
    for path in &files.figures {
        let bytes = std::fs::read(path).unwrap();
        assert!(!bytes.is_empty(), "{} is empty", path.display());
        let name = path.file_name().unwrap().to_str().unwrap();
        assert!(
            md.contains(name) || html.contains(name),
            "{name} not in the index"
        );
        match path.extension().and_then(|e| e.to_str()) {
            Some("png") => assert_eq!(bytes[..8], PNG_SIGNATURE, "{}", path.display()),
            Some("svg") => {
                assert!(html.contains(&format!("<img src=\"{name}\"")), "{name}");
                svgs.push(String::from_utf8(bytes).unwrap());
            }
            other => panic!("unexpected figure file type {other:?}"),
        }
    }
    svgs
}

#[test]
fn gradiometer_report_has_every_file_and_label() {
    let dir = tempfile::tempdir().unwrap();
    let input = gradiometer(500);
    let svgs = check_files(dir.path(), &input);
    assert_eq!(svgs.len(), 5, "2 figures per probe + inter-probe");
    let all = svgs.concat();
    for label in [
        "sample index",
        "|Bm| − B0 (nT)",
        "|Bt| − B0 (nT)",
        "field azimuth in probe frame (°)",
        "field elevation in probe frame (°)",
        "epoch index",
        "|B_i − B_ref| (nT)",
    ] {
        // The SVG backend writes text escaped as XML.
        assert!(all.contains(label), "no axis label {label:?}");
    }
    let md = std::fs::read_to_string(dir.path().join("index.md")).unwrap();
    assert!(md.contains("after RMS (nT)") && md.contains("alignment angle (mrad)"));
    assert!(md.contains("500 samples read, 3 dropped"));
    let html = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    assert!(html.contains("Synthetic gradiometer &lt;G1&gt;"));
}

#[test]
fn zero_probes_still_write_an_index() {
    let dir = tempfile::tempdir().unwrap();
    let nested = dir.path().join("not/yet/there");
    let svgs = check_files(&nested, &ReportInput::default());
    assert!(svgs.is_empty());
    let md = std::fs::read_to_string(nested.join("index.md")).unwrap();
    assert!(md.contains("No probes.") && md.contains("No figures."));
}

#[test]
fn empty_nan_constant_and_mismatched_series_do_not_panic() {
    let dir = tempfile::tempdir().unwrap();
    let nan = f64::NAN;
    let input = ReportInput {
        title: String::new(),
        summary: vec![SummaryRow {
            before_rms_nt: nan,
            ..row("", 0)
        }],
        probes: vec![
            ProbeSeries::default(),
            ProbeSeries {
                name: "all NaN".into(),
                before_error_nt: vec![nan; 100],
                after_error_nt: vec![nan; 100],
                direction_azimuth_deg: vec![nan; 100],
                direction_elevation_deg: vec![nan; 100],
            },
            ProbeSeries {
                name: "constant".into(),
                before_error_nt: vec![50_000.0; 100],
                after_error_nt: vec![0.0; 100],
                direction_azimuth_deg: vec![10.0; 100],
                direction_elevation_deg: vec![0.0; 100],
            },
            ProbeSeries {
                name: "one sample, short directions".into(),
                before_error_nt: vec![3.0],
                after_error_nt: vec![0.1, f64::INFINITY, -0.2],
                direction_azimuth_deg: vec![400.0],
                direction_elevation_deg: vec![],
            },
        ],
        inter_probe: vec![
            PairSeries::default(),
            PairSeries {
                name: "P3 − P1".into(),
                before_nt: vec![nan, 1.0, nan],
                after_nt: vec![2.0; 10],
            },
        ],
        notes: vec!["line one\nline two | with a pipe".into()],
    };
    check_files(dir.path(), &input);
}

#[test]
fn a_million_samples_are_decimated() {
    let dir = tempfile::tempdir().unwrap();
    let n = 1_000_000;
    let mut p = probe("long", n);
    p.after_error_nt[654_321] = 40.0; // a spike that must survive decimation
    let input = ReportInput {
        title: "long".into(),
        summary: vec![row("long", n)],
        probes: vec![p],
        inter_probe: vec![],
        notes: vec![],
    };
    check_files(dir.path(), &input);
    let svg = std::fs::read_to_string(dir.path().join("probe1-long-error-vs-index.svg")).unwrap();
    // ~5000 points per series, not a million: the file stays small.
    assert!(svg.len() < 2_000_000, "SVG of {} bytes", svg.len());
}

#[test]
fn unwritable_file_is_named_in_the_error() {
    let dir = tempfile::tempdir().unwrap();
    // A folder where index.md should go makes its write fail.
    std::fs::create_dir(dir.path().join("index.md")).unwrap();
    let err = write_report(dir.path(), &gradiometer(10)).unwrap_err();
    assert!(matches!(err, ReportError::Write { .. }), "{err:?}");
    assert!(err.to_string().contains("index.md"), "{err}");
}
