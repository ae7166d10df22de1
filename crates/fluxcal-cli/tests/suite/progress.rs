//! Progress bars go to a terminal only: with stderr piped (as here, in CI logs and in scripts) a
//! run draws none, even with the delay before a bar set to zero.

use std::process::Command;

#[test]
fn piped_stderr_gets_no_progress_bar() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let out = dir.path().join("demo");
    let output = Command::new(env!("CARGO_BIN_EXE_fluxcal"))
        .args(["demo", "--out-dir"])
        .arg(&out)
        .env_remove("CI")
        .env("FLUXCAL_PROGRESS_AFTER_MS", "0")
        .output()
        .expect("the binary runs");
    assert!(output.status.success(), "{output:?}");
    let stderr = String::from_utf8_lossy(&output.stderr);
    // A bar redraws its line with a carriage return or terminal escapes, and shows its label.
    for mark in [
        "\r",
        "\u{1b}[",
        "preparing",
        "fitting",
        "aligning",
        "alignment σ",
        "simulating",
        "writing",
        "reading",
    ] {
        assert!(!stderr.contains(mark), "stderr has {mark:?}: {stderr:?}");
    }
    assert!(out.join("calibration.json").is_file());
}
