//! `fluxcal fit` refuses nonsense (exit 2, one line naming the parameter, value, range and advice,
//! nothing written); `--no-plausibility-check` restores the old answer; `--robust huber` fits an
//! outlier-ridden paper session within plausibility.

use std::path::Path;

use crate::common::{fluxcal, refused, stderr, tmp};
/// A fixed-seed uniform generator in [−1, 1) (splitmix64; no rand dependency for the CLI).
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    2.0 * (z >> 11) as f64 / (1u64 << 53) as f64 - 1.0
}

/// `n` rows of random vectors, uniform in ±1e5 nT, with F = 50 000 nT.
fn random_csv(path: &Path, n: usize, seed: u64) {
    let mut state = seed;
    let mut text = String::from("x,y,z,F\n");
    for _ in 0..n {
        let v: [f64; 3] = std::array::from_fn(|_| 1e5 * splitmix(&mut state));
        text.push_str(&format!("{:?},{:?},{:?},50000\n", v[0], v[1], v[2]));
    }
    std::fs::write(path, text).unwrap();
}

/// `fluxcal simulate paper` into `dir/p`, then one reference row (the fifth) set to 2500 nT.
fn paper_with_outlier(dir: &Path, noise: &[&str]) -> &'static str {
    let mut args = vec!["simulate", "paper", "--out-dir", "p"];
    args.extend_from_slice(noise);
    let o = fluxcal(&args, dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.join("p/paper.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut row: Vec<&str> = lines[5].split(',').collect();
    row[3] = "2500.0";
    lines[5] = row.join(",");
    std::fs::write(dir.join("bad.csv"), lines.join("\n") + "\n").unwrap();
    "bad.csv"
}

#[test]
fn random_vectors_are_refused() {
    let (_d, dir) = tmp();
    for n in [30, 200] {
        // The first seed whose random file the old code answered (some are not even ellipsoids).
        let answered = (1..20).find(|&seed| {
            random_csv(&dir.join("r.csv"), n, seed);
            let o = fluxcal(
                &[
                    "fit",
                    "r.csv",
                    "--out",
                    "old.json",
                    "--force",
                    "--no-plausibility-check",
                ],
                &dir,
            );
            o.status.success()
        });
        assert!(answered.is_some(), "{n}: no seed gives an answer");
        let msg = refused(
            &["fit", "r.csv", "--out", "c.json"],
            &dir,
            &["belong together", "hint: --no-plausibility-check"],
        );
        assert!(
            msg.contains("implausible fit: k") && msg.contains("[0.5, 2]")
                || msg.contains("the model does not describe the data (σ̂"),
            "{n}: {msg}"
        );
        assert!(dir.join("old.json").exists());
        std::fs::remove_file(dir.join("old.json")).unwrap();
    }
}

#[test]
fn an_outlier_is_refused_and_huber_fits_it() {
    let (_d, dir) = tmp();
    let bad = paper_with_outlier(&dir, &[]);
    refused(
        &["fit", bad, "--out", "c.json"],
        &dir,
        &["does not describe", "heavy-tailed", "--robust huber"],
    );
    let o = fluxcal(
        &["fit", bad, "--out", "c.json", "--no-plausibility-check"],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));

    // With the sensor noise of a real session, Huber recovers the sensor within plausibility.
    let (_d, dir) = tmp();
    let noise = [
        "--vector-noise-nt",
        "0.5",
        "--reference-noise-nt",
        "0.3",
        "--seed",
        "7",
    ];
    let bad = paper_with_outlier(&dir, &noise);
    refused(&["fit", bad, "--out", "c.json"], &dir, &["huber"]);
    let o = fluxcal(&["fit", bad, "--out", "c.json", "--robust", "huber"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = crate::common::stdout(&o);
    assert!(out.contains("kz        1.00"), "{out}");
}

#[test]
fn a_wrong_field_is_refused() {
    let (_d, dir) = tmp();
    let o = fluxcal(&["simulate", "paper", "--out-dir", "p"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    refused(
        &["fit", "p/paper.csv", "--field", "50000", "--out", "c.json"],
        &dir,
        &[
            "kx = 0.1006",
            "[0.5, 2]",
            "about 0.1003",
            "hint: check --field",
        ],
    );
    let o = fluxcal(
        &[
            "fit",
            "p/paper.csv",
            "--field",
            "50000",
            "--out",
            "c.json",
            "--no-plausibility-check",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(crate::common::stdout(&o).contains("kx        0.1005"));
}

#[test]
fn too_few_iterations_are_refused() {
    let (_d, dir) = tmp();
    random_csv(&dir.join("r.csv"), 200, 3);
    refused(
        &["fit", "r.csv", "--out", "c.json", "--max-iterations", "2"],
        &dir,
        &[
            "did not converge",
            "in 2 iterations",
            "hint: raise --max-iterations",
        ],
    );
}

/// The solver checks its options ([`fluxcal::solve::FitOptions::check`]); the CLI names the flag.
#[test]
fn solver_options_out_of_range_name_the_flag() {
    let (_d, dir) = tmp();
    random_csv(&dir.join("r.csv"), 200, 3);
    refused(
        &[
            "fit",
            "r.csv",
            "--out",
            "c.json",
            "--robust",
            "huber",
            "--huber-k=-1",
        ],
        &dir,
        &["--huber-k -1", "positive"],
    );
    refused(
        &["fit", "r.csv", "--out", "c.json", "--max-iterations", "0"],
        &dir,
        &["--max-iterations 0", "--linear-only"],
    );
}
