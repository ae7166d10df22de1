//! The temperature model through the binary: `simulate lab` of `configs/lab-thermal.ron`,
//! `calibrate` (thermal by default, `--model full` forced), and `apply` to a survey at 2–5 °C.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use fluxcal::calfile::CalibrationFile;
use fluxcal::read::{ReadOptions, read_columns};
use fluxcal::sim::LabConfig;

use crate::common::{fluxcal, listing, shows, stderr, stdout, table};

const LAB_THERMAL: &str = include_str!("../../../../configs/lab-thermal.ron");
/// The chamber program of `configs/lab-thermal.ron`.
const LEVELS: &str = "Levels([-5.0, 10.0, 25.0, 40.0])";

/// The sessions and calibrations every test here reads: simulated and calibrated once.
struct Fixture {
    _dir: tempfile::TempDir,
    dir: PathBuf,
    /// `calibrate` of the chamber session, by default.
    thermal: CalibrationFile,
    thermal_out: String,
    /// `calibrate --model full` of the same session.
    nine: CalibrationFile,
    nine_err: String,
    /// `calibrate` of the same session with the chamber held at 20 °C.
    constant: CalibrationFile,
}

fn run_ok(args: &[&str], dir: &Path) -> (String, String) {
    let o = fluxcal(args, dir);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    (stdout(&o), stderr(&o))
}

/// `configs/lab-thermal.ron` with `replacements` made, written to `dir/name.ron`, simulated into
/// `dir/name/`.
fn simulate(dir: &Path, name: &str, replacements: &[(&str, &str)]) -> PathBuf {
    let mut text = LAB_THERMAL.to_string();
    for (from, to) in replacements {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    std::fs::write(dir.join(format!("{name}.ron")), text).unwrap();
    run_ok(
        &[
            "simulate",
            "lab",
            "--config",
            &format!("{name}.ron"),
            "--out-dir",
            name,
        ],
        dir,
    );
    dir.join(name).join("session.ron")
}

fn calibrate(
    dir: &Path,
    session: &Path,
    out: &str,
    extra: &[&str],
) -> (CalibrationFile, String, String) {
    let mut args = vec!["calibrate", session.to_str().unwrap(), "--out", out];
    args.extend_from_slice(extra);
    let (o, e) = run_ok(&args, dir);
    (CalibrationFile::load(&dir.join(out)).unwrap(), o, e)
}

fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let chamber = simulate(&dir, "chamber", &[]);
        let steady = simulate(
            &dir,
            "steady",
            &[(LEVELS, "Levels([20.0, 20.0, 20.0, 20.0])")],
        );
        let (thermal, thermal_out, _) = calibrate(
            &dir,
            &chamber,
            "thermal.json",
            &["--report", "thermal-report"],
        );
        let (nine, _, nine_err) = calibrate(
            &dir,
            &chamber,
            "nine.json",
            &["--model", "full", "--report", "nine-report"],
        );
        let (constant, _, _) = calibrate(
            &dir,
            &steady,
            "constant.json",
            &["--report", "constant-report"],
        );
        Fixture {
            _dir: tmp,
            dir,
            thermal,
            thermal_out,
            nine,
            nine_err,
            constant,
        }
    })
}

#[test]
fn the_chamber_session_recovers_every_parameter_within_its_sigma() {
    let f = fixture();
    println!("{}", f.thermal_out);
    let config = LabConfig::from_ron_str(LAB_THERMAL).unwrap();
    let thermal = config.thermal.as_ref().unwrap();
    for (i, (entry, probe)) in f.thermal.sensors.iter().zip(&config.probes).enumerate() {
        assert_eq!(entry.model.as_str(), "thermal", "{}", entry.name);
        let t = entry.thermal.as_ref().expect("the thermal block");
        assert!((t.t0_c - thermal.t0_c).abs() < 1e-12, "the declared t0_c");
        let truth = thermal.probe_model(i, probe.model);
        let fitted = entry.thermal_model().unwrap();
        let kind = entry.model.kind();
        let (est, want) = (fitted.to_params(kind), truth.to_params(kind));
        let mut sigma = entry.std_error.to_array().to_vec();
        sigma.extend(t.std_error.scale_per_c);
        sigma.extend(t.std_error.offset_nt_per_c);
        let z: Vec<f64> = (0..15).map(|j| (est[j] - want[j]) / sigma[j]).collect();
        println!("{}: z = {z:+.2?}", entry.name);
        for (j, zj) in z.iter().enumerate() {
            assert!(
                zj.abs() < 4.5,
                "{} {}: z = {zj}",
                entry.name,
                kind.parameters()[j].name
            );
        }
    }
}

#[test]
fn the_thermal_fit_reaches_the_constant_temperature_noise_and_the_nine_parameter_one_does_not() {
    let f = fixture();
    for ((t, n), c) in f
        .thermal
        .sensors
        .iter()
        .zip(&f.nine.sensors)
        .zip(&f.constant.sensors)
    {
        println!(
            "{}: after rms thermal {:.4} nT, nine-parameter {:.4} nT, constant temperature {:.4} nT",
            t.name, t.residual.rms_nt, n.residual.rms_nt, c.residual.rms_nt
        );
        assert_eq!(c.model.as_str(), "full", "one temperature: nine parameters");
        assert_eq!(n.model.as_str(), "full");
        assert!(t.residual.rms_nt <= 1.1 * c.residual.rms_nt, "{}", t.name);
        assert!(n.residual.rms_nt >= 5.0 * t.residual.rms_nt, "{}", t.name);
    }
    // The forced nine-parameter fit says why it is poor, and what to do.
    assert!(
        f.nine_err
            .contains("residual follows the probe temperature")
            && f.nine_err.contains("--model thermal"),
        "{}",
        f.nine_err
    );
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Width and height of a PNG file, from its IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(bytes[..8], [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A]);
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (be(16), be(20))
}

/// The number after `label` in `text`, e.g. the RMS in a figure's legend.
fn number_after<'a>(text: &'a str, label: &str) -> &'a str {
    let rest = &text[text.find(label).unwrap_or_else(|| panic!("no {label:?}")) + label.len()..];
    rest.split_whitespace().next().unwrap()
}

#[test]
fn the_report_shows_the_temperature_terms_and_the_residual_against_temperature() {
    let f = fixture();
    let report = f.dir.join("thermal-report");
    let html = read(&report.join("index.html"));
    let rows = table(&html, "thermal");
    let names: Vec<&str> = f.thermal.sensors.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(rows[0][2..], names[..], "a column per probe");
    let labels: Vec<&str> = rows[1..].iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        labels,
        [
            "T0",
            "temperature span",
            "αx",
            "αy",
            "αz",
            "βx",
            "βy",
            "βz",
            "after RMS, nine-parameter fit"
        ],
        "no γ rows for --model thermal"
    );
    let summary = table(&html, "summary");
    let after_column = summary[0]
        .iter()
        .position(|h| h == "after RMS (nT)")
        .unwrap();
    for (j, ((entry, nine), row)) in f
        .thermal
        .sensors
        .iter()
        .zip(&f.nine.sensors)
        .zip(&summary[1..])
        .enumerate()
    {
        let t = entry.thermal.as_ref().unwrap();
        let cell = |r: usize| rows[r][2 + j].as_str();
        shows(cell(1), t.t0_c);
        let (lo, hi) = cell(2).split_once(" – ").unwrap();
        shows(lo, t.span_c[0]);
        shows(hi, t.span_c[1]);
        let groups = [
            (t.scale_per_c, t.std_error.scale_per_c, 1e6, "ppm/°C"),
            (t.offset_nt_per_c, t.std_error.offset_nt_per_c, 1.0, "nT/°C"),
        ];
        for (g, (value, sigma, factor, unit)) in groups.iter().enumerate() {
            for axis in 0..3 {
                let r = 3 + 3 * g + axis;
                assert_eq!(rows[r][1], *unit);
                shows(cell(r), value[axis] * factor);
                shows(cell(r).split(" ± ").nth(1).unwrap(), sigma[axis] * factor);
            }
        }
        // The nine-parameter start is the `--model full` fit of the same rows; the summary is the
        // thermal calibration's.
        shows(cell(9), nine.residual.rms_nt);
        shows(&row[after_column], entry.residual.rms_nt);

        let stem = format!("probe{}-{}-residual-vs-temperature", j + 1, entry.name);
        assert_eq!(png_size(&report.join(format!("{stem}.png"))), (1000, 600));
        let svg = read(&report.join(format!("{stem}.svg")));
        assert!(svg.contains("probe temperature (°C)"), "{stem}");
        shows(
            number_after(&svg, "nine-parameter fit: RMS "),
            nine.residual.rms_nt,
        );
        shows(
            number_after(&svg, "thermal fit: RMS "),
            entry.residual.rms_nt,
        );
    }
    assert!(read(&report.join("index.md")).contains("## Temperature terms"));

    // The report is not part of the calibration: the same file without it.
    let (_, _, _) = calibrate(
        &f.dir,
        &f.dir.join("chamber/session.ron"),
        "plain.json",
        &[],
    );
    assert_eq!(
        std::fs::read(f.dir.join("plain.json")).unwrap(),
        std::fs::read(f.dir.join("thermal.json")).unwrap()
    );
}

#[test]
fn a_nine_parameter_report_has_no_temperature_section() {
    let f = fixture();
    for name in ["nine-report", "constant-report"] {
        let report = f.dir.join(name);
        let html = read(&report.join("index.html"));
        assert!(
            !html.contains("Temperature terms") && !html.contains("id=\"thermal\""),
            "{name}"
        );
        let files = listing(&report);
        assert_eq!(files.len(), 22, "{name}: {files:?}");
        assert!(
            files
                .iter()
                .all(|p| !p.to_string_lossy().contains("temperature")),
            "{name}: {files:?}"
        );
    }
}

#[test]
fn a_session_at_one_temperature_is_refused_for_the_thermal_model() {
    let f = fixture();
    let o = fluxcal(
        &[
            "calibrate",
            "steady/session.ron",
            "--out",
            "refused.json",
            "--model",
            "thermal",
        ],
        &f.dir,
    );
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("one temperature") && e.contains("--model full"),
        "{e}"
    );
    assert!(!f.dir.join("refused.json").exists());
}

/// RMS over samples and axes of every `grad_*` column of an `apply` output, nT/m.
fn gradient_rms(path: &Path) -> f64 {
    let header = std::fs::read_to_string(path).unwrap();
    let names: Vec<&str> = header
        .lines()
        .next()
        .unwrap()
        .split(',')
        .filter(|c| c.starts_with("grad_"))
        .collect();
    let table = read_columns(path, &names, &ReadOptions::default()).unwrap();
    let (sum, n) = table
        .columns
        .iter()
        .flatten()
        .fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (sum / n as f64).sqrt()
}

#[test]
fn a_survey_at_two_to_five_degrees_keeps_the_noise_floor_with_the_thermal_calibration() {
    let f = fixture();
    // The same probes in a uniform field, 2 → 5 °C, another seed.
    let survey = simulate(
        &f.dir,
        "survey",
        &[
            (LEVELS, "Ramp(from_c: 2.0, to_c: 5.0)"),
            ("seed: 2024", "seed: 77"),
        ],
    );
    let survey = survey.to_str().unwrap();
    run_ok(
        &[
            "apply",
            "thermal.json",
            "--session",
            survey,
            "--out",
            "thermal.csv",
        ],
        &f.dir,
    );
    run_ok(
        &[
            "apply",
            "nine.json",
            "--session",
            survey,
            "--out",
            "nine.csv",
        ],
        &f.dir,
    );
    let thermal = gradient_rms(&f.dir.join("thermal.csv"));
    let nine = gradient_rms(&f.dir.join("nine.csv"));
    // Fluxgate noise alone: √2 · 0.1 nT over the 0.33 m baselines.
    let floor = 2f64.sqrt() * 0.1 / 0.33;
    println!(
        "gradient rms: thermal {thermal:.3} nT/m, nine-parameter {nine:.3} nT/m, noise floor {floor:.3} nT/m"
    );
    assert!(thermal <= 1.25 * floor, "{thermal} nT/m");
    assert!(nine >= 20.0 * thermal, "{nine} vs {thermal} nT/m");
}

#[test]
fn a_thermal_calibration_needs_the_survey_temperature_and_refuses_to_extrapolate() {
    let f = fixture();
    // The chamber session without its temperature columns.
    let text = std::fs::read_to_string(f.dir.join("chamber/session.ron")).unwrap();
    let without: String = text
        .lines()
        .filter(|l| !l.contains("temperature: Some") && !l.contains("temperature:"))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(f.dir.join("chamber/untempered.ron"), without).unwrap();
    let o = fluxcal(
        &[
            "apply",
            "thermal.json",
            "--session",
            "chamber/untempered.ron",
            "--out",
            "untempered.csv",
        ],
        &f.dir,
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--temperature-c"), "{}", stderr(&o));
    assert!(!f.dir.join("untempered.csv").exists());
    run_ok(
        &[
            "apply",
            "thermal.json",
            "--session",
            "chamber/untempered.ron",
            "--out",
            "declared.csv",
            "--temperature-c",
            "20",
        ],
        &f.dir,
    );
    let hot = [
        "apply",
        "thermal.json",
        "--session",
        "chamber/untempered.ron",
        "--out",
        "hot.csv",
        "--temperature-c",
        "60",
    ];
    let o = fluxcal(&hot, &f.dir);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--allow-extrapolation"),
        "{}",
        stderr(&o)
    );
    let mut allowed = hot.to_vec();
    allowed.push("--allow-extrapolation");
    let (out, err) = run_ok(&allowed, &f.dir);
    assert!(format!("{out}{err}").contains("EXTRAPOLATED"), "{out}{err}");
}

#[test]
fn a_temperature_logger_of_its_own_is_interpolated_onto_the_vector_clock() {
    let f = fixture();
    // The chamber's thermometers at 1 Hz in a file of their own (every 25th vector row).
    let vector = std::fs::read_to_string(f.dir.join("chamber/fluxgates.csv")).unwrap();
    let mut lines = vector.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| header[i] == "t" || header[i].ends_with("_T"))
        .collect();
    let pick = |line: &str| -> String {
        let fields: Vec<&str> = line.split(',').collect();
        keep.iter()
            .map(|&i| fields[i])
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut logger = pick(&header.join(","));
    logger.push('\n');
    for line in lines.step_by(25) {
        logger.push_str(&pick(line));
        logger.push('\n');
    }
    std::fs::write(f.dir.join("chamber/temps.csv"), logger).unwrap();
    let session = std::fs::read_to_string(f.dir.join("chamber/session.ron")).unwrap();
    let with_logger = session.replacen(
        "    sensors: [",
        "    temperatures: Some((path: \"temps.csv\", time: \"t\")),\n    sensors: [",
        1,
    );
    std::fs::write(f.dir.join("chamber/logger.ron"), with_logger).unwrap();
    let (logged, _, _) = calibrate(
        &f.dir,
        &f.dir.join("chamber/logger.ron"),
        "logged.json",
        &[],
    );
    for (l, t) in logged.sensors.iter().zip(&f.thermal.sensors) {
        println!(
            "{}: after rms with the logger {:.4} nT, with the vector file's columns {:.4} nT",
            l.name, l.residual.rms_nt, t.residual.rms_nt
        );
        assert_eq!(l.model.as_str(), "thermal");
        assert!(l.residual.rms_nt <= 1.1 * t.residual.rms_nt, "{}", l.name);
    }
}

#[test]
fn a_temperature_outside_what_a_thermometer_reads_is_refused_with_its_place() {
    let f = fixture();
    let vector = std::fs::read_to_string(f.dir.join("chamber/fluxgates.csv")).unwrap();
    let mut lines: Vec<String> = vector.lines().map(str::to_owned).collect();
    // Line 101 of the file: its last field is p4_T.
    let at = lines[100].rfind(',').unwrap();
    lines[100] = format!("{},200.0", &lines[100][..at]);
    std::fs::create_dir_all(f.dir.join("hot")).unwrap();
    std::fs::write(f.dir.join("hot/fluxgates.csv"), lines.join("\n") + "\n").unwrap();
    std::fs::copy(
        f.dir.join("chamber/scalar.csv"),
        f.dir.join("hot/scalar.csv"),
    )
    .unwrap();
    std::fs::copy(
        f.dir.join("chamber/session.ron"),
        f.dir.join("hot/session.ron"),
    )
    .unwrap();
    let o = fluxcal(
        &["calibrate", "hot/session.ron", "--out", "hot.json"],
        &f.dir,
    );
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("fluxgates.csv")
            && e.contains("line 101")
            && e.contains("p4_T")
            && e.contains("°C"),
        "{e}"
    );
    assert!(!f.dir.join("hot.json").exists());
}

#[test]
fn fit_takes_a_temperature_column() {
    let f = fixture();
    let config = LabConfig::from_ron_str(LAB_THERMAL).unwrap();
    let thermal = config.thermal.as_ref().unwrap();
    let model = thermal.probe_model(0, config.probes[0].model);
    // Readings of p1 at 4 temperatures × 26 attitudes, each attitude at every temperature.
    let mut text = String::from("x,y,z,F,T\n");
    let f_nt = 50_000.0;
    for t_c in [-5.0, 10.0, 25.0, 40.0] {
        for k in 0..26 {
            let a1 = (-75.0 + 150.0 * (k as f64 + 0.5) / 26.0).to_radians();
            let a2 = (k as f64 * 137.5).to_radians();
            let bt = [
                f_nt * a1.cos() * a2.cos(),
                f_nt * a1.cos() * a2.sin(),
                f_nt * a1.sin(),
            ];
            let bm = model.measure(&bt, t_c);
            text.push_str(&format!(
                "{:?},{:?},{:?},{f_nt:?},{t_c:?}\n",
                bm[0], bm[1], bm[2]
            ));
        }
    }
    std::fs::write(f.dir.join("paired_t.csv"), text).unwrap();
    let (out, _) = run_ok(
        &[
            "fit",
            "paired_t.csv",
            "--out",
            "fit_t.json",
            "--temperature",
            "T",
        ],
        &f.dir,
    );
    println!("{out}");
    let cal = CalibrationFile::load(&f.dir.join("fit_t.json")).unwrap();
    let entry = &cal.sensors[0];
    assert_eq!(entry.model.as_str(), "thermal");
    let fitted = entry.thermal_model().unwrap();
    // Noise-free readings: the terms are recovered exactly (T0 the median, 17.5 °C here).
    let want = model.at(fitted.t0_c);
    for i in 0..3 {
        assert!((fitted.at_t0.scale[i] - want.scale[i]).abs() < 1e-9);
        assert!((fitted.at_t0.offset[i] - want.offset[i]).abs() < 1e-5);
        assert!((fitted.offset_nt_per_c[i] - model.offset_nt_per_c[i]).abs() < 1e-6);
    }
    // --model full forces nine parameters; --model thermal without --temperature is refused.
    run_ok(
        &[
            "fit",
            "paired_t.csv",
            "--out",
            "fit_9.json",
            "--temperature",
            "T",
            "--model",
            "full",
        ],
        &f.dir,
    );
    let nine = CalibrationFile::load(&f.dir.join("fit_9.json")).unwrap();
    assert_eq!(nine.sensors[0].model.as_str(), "full");
    let o = fluxcal(
        &[
            "fit",
            "paired_t.csv",
            "--out",
            "fit_x.json",
            "--model",
            "thermal",
        ],
        &f.dir,
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--temperature COLUMN"),
        "{}",
        stderr(&o)
    );
}
