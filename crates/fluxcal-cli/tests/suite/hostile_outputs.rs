//! Hostile cases of the outputs, through the binary: a standard output that cannot take the
//! summary (`> /dev/full`), outputs that land on each other or on an input, the order in which
//! the calibration and its report take their names, and signals during the work.

use std::path::Path;
use std::process::{Command, Output, Stdio};

use crate::common::{fluxcal, grid, listing, paired_csv, refused, stderr, tmp};

/// Runs the binary in `dir` with standard output on `/dev/full` (every write fails: no space).
fn with_full_stdout(args: &[&str], dir: &Path) -> Output {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full exists on Linux");
    Command::new(env!("CARGO_BIN_EXE_fluxcal"))
        .args(args)
        .current_dir(dir)
        .env("CI", "1")
        .env_remove("RUST_BACKTRACE")
        .stdout(Stdio::from(full))
        .output()
        .expect("the binary runs")
}

/// The command fails as any refusal does (exit 2, one error line, no panic) and writes nothing.
fn fails_on_full_stdout(args: &[&str], dir: &Path) {
    let before = listing(dir);
    let o = with_full_stdout(args, dir);
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {msg}");
    assert!(
        !msg.contains("panicked") && !msg.contains("RUST_BACKTRACE"),
        "{args:?}: {msg}"
    );
    assert!(
        msg.contains("cannot print the summary on standard output (the disk is full)")
            && msg.contains("nothing was written"),
        "{args:?}: {msg}"
    );
    let after = listing(dir);
    let new: Vec<_> = after.difference(&before).collect();
    assert!(new.is_empty(), "{args:?} left {new:?}");
}

#[test]
fn a_full_standard_output_stops_every_command_before_it_writes() {
    let (_g, dir) = tmp();
    paired_csv(&dir.join("paired.csv"), &grid(), 50_000.0);
    fails_on_full_stdout(&["simulate", "paper", "--out-dir", "p"], &dir);
    fails_on_full_stdout(&["simulate", "lab", "--out-dir", "lab"], &dir);
    fails_on_full_stdout(&["fit", "paired.csv", "--out", "cal.json"], &dir);
    let config = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/lab-gradiometer.ron"
    );
    fails_on_full_stdout(
        &[
            "plan",
            config,
            "--attitudes",
            "24",
            "--out",
            "plan.ron",
            "--prediction",
            "pred.json",
        ],
        &dir,
    );
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    fails_on_full_stdout(
        &[
            "calibrate",
            "session.ron",
            "--out",
            "c.json",
            "--report",
            "R",
        ],
        &lab,
    );
    let o = fluxcal(&["calibrate", "session.ron", "--out", "c.json"], &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    fails_on_full_stdout(
        &[
            "apply",
            "c.json",
            "--session",
            "session.ron",
            "--out",
            "o.csv",
        ],
        &lab,
    );
}

#[test]
fn outputs_that_land_on_each_other_or_on_an_input_are_refused_before_any_work() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::create_dir(dir.join("r")).unwrap();
    // The same place, spelled two ways: refused at once, no directory named cal.json left.
    refused(
        &[
            "calibrate",
            "lab/session.ron",
            "--out",
            "r/cal.json",
            "--report",
            "./r/x/../cal.json",
        ],
        &dir,
        &["--out r/cal.json and --report", "name the same place"],
    );
    // A plan written over the configuration it is planned from, even with --force.
    let config = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/lab-gradiometer.ron"
    );
    std::fs::copy(config, dir.join("cfg.ron")).unwrap();
    refused(
        &[
            "plan",
            "cfg.ron",
            "--attitudes",
            "24",
            "--out",
            "cfg.ron",
            "--force",
        ],
        &dir,
        &["--out cfg.ron is an input of this run"],
    );
    // A simulation whose --out-dir would replace its own --config.
    std::fs::copy(config, dir.join("lab/session.ron")).unwrap();
    refused(
        &[
            "simulate",
            "lab",
            "--config",
            "lab/session.ron",
            "--out-dir",
            "lab",
            "--force",
        ],
        &dir,
        &["--out-dir lab/session.ron is an input of this run"],
    );
}

#[test]
fn the_calibration_takes_its_name_before_the_report() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    // A report that cannot take its place (its index.html is a directory): the calibration,
    // renamed first, is there and complete; the report is not, and no staging is left.
    std::fs::create_dir_all(lab.join("R/index.html")).unwrap();
    let o = fluxcal(
        &[
            "calibrate",
            "session.ron",
            "--no-align",
            "--out",
            "c.json",
            "--report",
            "R",
            "--force",
        ],
        &lab,
    );
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("c.json is written, the report in R is not"),
        "{msg}"
    );
    assert!(!msg.contains("os error"), "{msg}");
    fluxcal::CalibrationFile::load(&lab.join("c.json")).expect("a complete calibration");
    let left: Vec<_> = listing(&lab)
        .into_iter()
        .filter(|p| p.to_string_lossy().contains(".fluxcal-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_new_output_directory_gets_the_permissions_of_mkdir() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "paper", "--out-dir", "p"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::create_dir(dir.join("made")).unwrap();
    use std::os::unix::fs::PermissionsExt;
    let mode = |p: &str| std::fs::metadata(dir.join(p)).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode("p"), mode("made"));
}

/// `calibrate` stopped by `signal` while it reads and fits: it says so and what was left.
fn interrupted_calibrate(signal: i32, code: i32, name: &str) {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    // How long an uninterrupted run takes here (outside `lab`), so the signal lands in its
    // first third, inside the reading and fitting, whatever the build and the machine.
    let started = std::time::Instant::now();
    let o = fluxcal(
        &["calibrate", "session.ron", "--out", "../timing.json"],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let whole_run = started.elapsed();
    let before = listing(&lab);
    let child = Command::new(env!("CARGO_BIN_EXE_fluxcal"))
        .args([
            "calibrate",
            "session.ron",
            "--out",
            "c.json",
            "--report",
            "R",
        ])
        .current_dir(&lab)
        .env("CI", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(whole_run / 3);
    let pid = i32::try_from(child.id()).unwrap();
    // SAFETY: `pid` is our own child, not yet waited for.
    assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
    let o = child.wait_with_output().unwrap();
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(code), "{msg}");
    assert_eq!(
        msg.trim_end(),
        format!("error: interrupted by {name}; nothing was written"),
        "{msg}"
    );
    assert_eq!(listing(&lab), before, "left files behind");
}

#[test]
fn sigterm_during_calibrate_says_nothing_was_written() {
    interrupted_calibrate(libc::SIGTERM, 143, "SIGTERM");
}

#[test]
fn sigint_during_calibrate_says_nothing_was_written() {
    interrupted_calibrate(libc::SIGINT, 130, "SIGINT");
}
