//! End-to-end: reports written from synthetic data, including the awkward cases.

use fluxcal_report::{
    GradientSeries, PairSeries, ParameterRow, ProbeSeries, ReferenceNoiseLimit, ReportError,
    ReportInput, SummaryRow, TemperatureResiduals, ThermalRow, write_report,
};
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
        ..ProbeSeries::default()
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
            ..PairSeries::default()
        }],
        notes: vec!["500 samples read, 3 dropped".into()],
        ..ReportInput::default()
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

fn timed(mut input: ReportInput) -> ReportInput {
    let seconds = |n: usize| (0..n).map(|i| 12.0 * i as f64).collect::<Vec<f64>>();
    for p in &mut input.probes {
        p.time_s = seconds(p.before_error_nt.len());
    }
    for p in &mut input.inter_probe {
        p.time_s = seconds(p.before_nt.len());
    }
    input
}

#[test]
fn gradiometer_report_has_every_file_and_label() {
    let dir = tempfile::tempdir().unwrap();
    let input = gradiometer(500);
    let svgs = check_files(dir.path(), &input);
    assert_eq!(svgs.len(), 5, "2 figures per probe + inter-probe");
    let all = svgs.concat();
    for label in [
        "fitted row number",
        "|Bm| − B0 (nT)",
        "|Bt| − B0 (nT)",
        "field azimuth in probe frame (°)",
        "field elevation in probe frame (°)",
        "plateau number",
        "|B_i − B_ref| (nT)",
    ] {
        // The SVG backend writes text escaped as XML.
        assert!(all.contains(label), "no axis label {label:?}");
    }
    assert!(!all.contains("sample index") && !all.contains("time (s)"));
    let md = std::fs::read_to_string(dir.path().join("index.md")).unwrap();
    assert!(md.contains("after RMS (nT)") && md.contains("alignment angle ± σ (mrad)"));
    assert!(md.contains("| 2.50 ± 0.10 |"), "{md}");
    assert!(md.contains("500 samples read, 3 dropped"));
    let html = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    assert!(html.contains("Synthetic gradiometer &lt;G1&gt;"));
    // Neither a calibration table, a gradient figure nor the noise sentence without their data.
    assert!(!html.contains("id=\"parameters\"") && !html.contains("reference-noise"));
    assert!(!dir.path().join("gradient-along-the-bar.svg").exists());
    // Nor a temperature section without temperature terms.
    assert!(!html.contains("Temperature terms") && !html.contains("id=\"thermal\""));
    assert!(!md.contains("Temperature terms") && !md.contains("temperature"));
}

#[test]
fn timed_series_are_drawn_against_time() {
    let dir = tempfile::tempdir().unwrap();
    let svgs = check_files(dir.path(), &timed(gradiometer(50)));
    for svg in &svgs {
        let against_time = svg.contains("time (s)");
        let attitude = svg.contains("field azimuth");
        assert!(
            against_time != attitude,
            "every line figure is against time"
        );
        assert!(!svg.contains("row number") && !svg.contains("plateau number"));
    }
    // The last time, 49 × 12 = 588 s, is on the axis's scale.
    let svg = std::fs::read_to_string(dir.path().join("probe1-p1-error-vs-time.svg")).unwrap();
    assert!(svg.contains("\n500\n"), "a tick at 500 s");
}

#[test]
fn calibration_table_gradient_figure_and_noise_sentence() {
    let dir = tempfile::tempdir().unwrap();
    let mut input = timed(gradiometer(60));
    input.parameters = vec![
        ParameterRow {
            name: "P1".into(),
            model: "full".into(),
            profile: Some("fluxgate".into()),
            scale: [1.0041234, 0.998, 1.0],
            scale_sigma: [0.0000346, 1e-5, 1e-5],
            theta_rad: [0.0012, -0.0005, 0.0],
            theta_sigma_rad: [3.1e-6, 3e-6, 3e-6],
            offset_nt: [120.4567, -40.0, 25.0],
            offset_sigma_nt: [0.0123, 0.01, 0.01],
        },
        ParameterRow {
            name: "P2".into(),
            model: "offsets".into(),
            ..ParameterRow::default()
        },
    ];
    input.gradients = vec![GradientSeries {
        name: "P2 − P1".into(),
        baseline_m: 0.33,
        time_s: (0..60).map(|i| 12.0 * i as f64).collect(),
        before_nt_per_m: wave(60, 400.0, 7.0).iter().map(|v| v + 1500.0).collect(),
        after_nt_per_m: wave(60, 0.02, 3.0).iter().map(|v| v + 0.05).collect(),
        aligned: true,
    }];
    input.reference_noise = Some(ReferenceNoiseLimit {
        reference_noise_nt: 0.1013,
        smallest_correlation: 0.973,
        smallest_ratio: 0.912,
        largest_ratio: 1.137,
    });
    let svgs = check_files(dir.path(), &input);
    assert_eq!(
        svgs.len(),
        6,
        "2 figures per probe + inter-probe + gradient"
    );
    let gradient = std::fs::read_to_string(dir.path().join("gradient-along-the-bar.svg")).unwrap();
    assert!(gradient.contains("(nT/m)") && gradient.contains("P2 − P1 (0.33 m)"));
    assert!(gradient.contains("after calibration and alignment"));
    let png = std::fs::read(dir.path().join("gradient-along-the-bar.png")).unwrap();
    assert!(
        png.len() > 20_000,
        "a drawn PNG, not a blank one: {} bytes",
        png.len()
    );

    let html = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    let table = &html[html.find("<table id=\"parameters\">").expect("table")..];
    let table = &table[..table.find("</table>").unwrap()];
    for cell in [
        "<th>P1</th><th>P2</th>",
        "<td class=\"text\">profile</td><td class=\"text\"></td><td>fluxgate</td><td>—</td>",
        "<td>1.004123 ± 0.000035</td>",
        "<td class=\"text\">θx</td><td class=\"text\">mrad</td><td>1.2000 ± 0.0031</td>",
        "<td>120.457 ± 0.012</td>",
        "<td>offsets</td>",
    ] {
        assert!(table.contains(cell), "no {cell:?} in {table}");
    }
    let sentence = "set by the scalar reference's noise";
    assert!(html.contains(&sentence.replace('\'', "&#39;")) && html.contains("(0.1013 nT)"));
    assert!(html.contains("smallest correlation between two probes 0.97"));
    assert!(html.contains("RMS is 0.91–1.14 times the reference"));
    let md = std::fs::read_to_string(dir.path().join("index.md")).unwrap();
    assert!(md.contains(sentence) && md.contains("## Calibration"));
    assert!(
        md.contains("| θx | mrad | 1.2000 ± 0.0031 | 0.000 ± 0 |"),
        "{md}"
    );
}

/// Width and height of a PNG, from its IHDR chunk.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(bytes[..8], PNG_SIGNATURE);
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (be(16), be(20))
}

fn thermal_row(name: &str, angles: bool) -> ThermalRow {
    ThermalRow {
        name: name.into(),
        t0_c: 20.0,
        span_c: [-4.502927, 40.502048],
        scale_per_c: [2.802468e-5, 1.204388e-5, -3.500860e-5],
        scale_per_c_sigma: [3.1516e-8, 1.3011e-7, 3.0776e-8],
        offset_nt_per_c: [0.2983764, -0.0492987, 0.4496779],
        offset_nt_per_c_sigma: [0.0009875, 0.0018605, 0.0009947],
        theta_rad_per_c: angles.then_some(([1.5e-6, -0.8e-6, 0.0], [2.1e-8, 2.2e-8, 1.9e-8])),
        nine_parameter_rms_nt: 24.8533,
    }
}

#[test]
fn thermal_table_and_residual_against_temperature() {
    let dir = tempfile::tempdir().unwrap();
    let mut input = timed(gradiometer(120));
    input.thermal = vec![thermal_row("P1", true), thermal_row("P2", false)];
    // Four chamber levels; the nine-parameter residual follows the temperature, the thermal one
    // is noise.
    let temperature_c: Vec<f64> = (0..120).map(|i| -5.0 + 15.0 * (i / 30) as f64).collect();
    input.temperature_residuals = ["P1", "P2"]
        .iter()
        .map(|name| TemperatureResiduals {
            name: name.to_string(),
            nine_parameter_nt: temperature_c
                .iter()
                .zip(wave(120, 5.0, 4.0))
                .map(|(t, w)| 0.9 * (t - 20.0) + w)
                .collect(),
            thermal_nt: wave(120, 0.12, 1.3),
            temperature_c: temperature_c.clone(),
        })
        .collect();
    let svgs = check_files(dir.path(), &input);
    assert_eq!(
        svgs.len(),
        7,
        "2 figures per probe + inter-probe + 2 thermal"
    );

    for stem in [
        "probe1-p1-residual-vs-temperature",
        "probe2-p2-residual-vs-temperature",
    ] {
        let png = std::fs::read(dir.path().join(format!("{stem}.png"))).unwrap();
        assert_eq!(png_size(&png), (1000, 600), "{stem}");
        assert!(png.len() > 20_000, "a drawn PNG: {} bytes", png.len());
        let svg = std::fs::read_to_string(dir.path().join(format!("{stem}.svg"))).unwrap();
        for text in [
            "probe temperature (°C)",
            "|Bt| − B0 (nT)",
            "both fits, common scale",
            "thermal fit, own scale",
            "nine-parameter fit: RMS",
            "thermal fit: RMS",
        ] {
            assert!(svg.contains(text), "{stem}: no {text:?}");
        }
        // 120 rows of each fit on top, the thermal fit's again below.
        assert_eq!(svg.matches("<circle").count(), 3 * 120 + 3, "{stem}");
    }

    let html = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    let table = &html[html.find("<table id=\"thermal\">").expect("thermal table")..];
    let table = &table[..table.find("</table>").unwrap()];
    for cell in [
        "<th>term</th><th>unit</th><th>P1</th><th>P2</th>",
        "<td class=\"text\">T0</td><td class=\"text\">°C</td><td>20.00</td><td>20.00</td>",
        "<td>-4.50 – 40.50</td>",
        // α × 1e6 in ppm/°C, σ to two digits.
        "<td class=\"text\">αx</td><td class=\"text\">ppm/°C</td><td>28.025 ± 0.032</td>",
        "<td class=\"text\">αz</td><td class=\"text\">ppm/°C</td><td>-35.009 ± 0.031</td>",
        "<td class=\"text\">βy</td><td class=\"text\">nT/°C</td><td>-0.0493 ± 0.0019</td>",
        // γ × 1e6 in µrad/°C; "—" for the probe whose model has none.
        "<td class=\"text\">γx</td><td class=\"text\">µrad/°C</td><td>1.500 ± 0.021</td><td>—</td>",
        "<td>24.85</td>",
    ] {
        assert!(table.contains(cell), "no {cell:?} in {table}");
    }
    assert!(html.contains("θ(T) = θ + γ ΔT"));
    let md = std::fs::read_to_string(dir.path().join("index.md")).unwrap();
    assert!(md.contains("## Temperature terms"), "{md}");
    assert!(
        md.contains("| βx | nT/°C | 0.29838 ± 0.00099 | 0.29838 ± 0.00099 |"),
        "{md}"
    );
    assert!(md.contains("probe1-p1-residual-vs-temperature.png"));

    // Without angle terms in any probe, no γ rows.
    input.thermal = vec![thermal_row("P1", false)];
    check_files(dir.path(), &input);
    let html = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    assert!(!html.contains("γx") && !html.contains("θ(T)"));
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
                ..ProbeSeries::default()
            },
            ProbeSeries {
                name: "constant".into(),
                before_error_nt: vec![50_000.0; 100],
                after_error_nt: vec![0.0; 100],
                direction_azimuth_deg: vec![10.0; 100],
                direction_elevation_deg: vec![0.0; 100],
                ..ProbeSeries::default()
            },
            ProbeSeries {
                name: "one sample, short directions".into(),
                before_error_nt: vec![3.0],
                after_error_nt: vec![0.1, f64::INFINITY, -0.2],
                direction_azimuth_deg: vec![400.0],
                direction_elevation_deg: vec![],
                time_s: vec![1.0, 2.0],
            },
        ],
        inter_probe: vec![
            PairSeries::default(),
            PairSeries {
                name: "P3 − P1".into(),
                before_nt: vec![nan, 1.0, nan],
                after_nt: vec![2.0; 10],
                time_s: vec![nan; 10],
            },
        ],
        notes: vec!["line one\nline two | with a pipe".into()],
        gradients: vec![
            GradientSeries::default(),
            GradientSeries {
                name: "p2 − p1".into(),
                baseline_m: f64::NAN,
                time_s: vec![5.0],
                before_nt_per_m: vec![3.0],
                after_nt_per_m: vec![nan, f64::INFINITY],
                aligned: false,
            },
        ],
        parameters: vec![ParameterRow::default()],
        reference_noise: Some(ReferenceNoiseLimit {
            reference_noise_nt: nan,
            ..ReferenceNoiseLimit::default()
        }),
        thermal: vec![ThermalRow {
            span_c: [nan, f64::INFINITY],
            ..ThermalRow::default()
        }],
        temperature_residuals: vec![
            TemperatureResiduals::default(),
            TemperatureResiduals {
                name: "short temperatures".into(),
                temperature_c: vec![nan, 20.0],
                nine_parameter_nt: vec![1.0, 2.0, 3.0],
                thermal_nt: vec![nan; 3],
            },
        ],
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
        ..ReportInput::default()
    };
    check_files(dir.path(), &input);
    let svg = std::fs::read_to_string(dir.path().join("probe1-long-error-vs-time.svg")).unwrap();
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
