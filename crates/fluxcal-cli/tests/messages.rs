//! Messages in the user's words, through the binary: each named case gives its own message, with
//! a first line of at most 160 characters and no Rust names.

mod common;
use common::*;

#[test]
fn a_semicolon_separated_file_is_named_as_such() {
    let (_t, dir) = tmp();
    let text = paired_text(&grid(), 50_000.0).replace(',', ";");
    std::fs::write(dir.join("s.csv"), text).unwrap();
    refused(
        &["fit", "s.csv", "--out", "c.json"],
        &dir,
        &["semicolons (;)", "not commas"],
    );
    let tabs = paired_text(&grid(), 50_000.0).replace(',', "\t");
    std::fs::write(dir.join("t.csv"), tabs).unwrap();
    refused(&["fit", "t.csv", "--out", "c.json"], &dir, &["tabs"]);
}

#[test]
fn a_dead_channel_is_named() {
    let (_t, dir) = tmp();
    let text: String = paired_text(&grid(), 50_000.0)
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut f: Vec<&str> = l.split(',').collect();
            if i > 0 {
                f[1] = "0";
            }
            f.join(",") + "\n"
        })
        .collect();
    std::fs::write(dir.join("d.csv"), text).unwrap();
    let msg = refused(
        &["fit", "d.csv", "--out", "c.json"],
        &dir,
        &["the y channel", "dead"],
    );
    assert!(!msg.contains("ill-conditioned"), "{msg}");
}

#[test]
fn one_direction_suggests_the_offsets_flag_and_verbose_gives_numbers() {
    let (_t, dir) = tmp();
    let attitudes: Vec<(f64, f64)> = (0..40)
        .map(|k| (10.0 + 0.01 * k as f64, 0.02 * k as f64))
        .collect();
    paired_csv(&dir.join("o.csv"), &attitudes, 50_000.0);
    let msg = refused(
        &["fit", "o.csv", "--out", "c.json"],
        &dir,
        &["one direction", "hint: --model offsets"],
    );
    assert!(!msg.contains("eigenvalues"), "{msg}");
    let o = fluxcal(&["fit", "o.csv", "--out", "c.json", "--verbose"], &dir);
    let verbose = stderr(&o);
    assert!(verbose.contains("eigenvalues"), "{verbose}");
    assert_user_words(&verbose);
}

#[test]
fn one_sample_is_singular() {
    let (_t, dir) = tmp();
    paired_csv(&dir.join("one.csv"), &grid()[..1], 50_000.0);
    let msg = refused(&["fit", "one.csv", "--out", "c.json"], &dir, &["1 sample"]);
    assert!(!msg.contains("1 samples"), "{msg}");
}

#[cfg(unix)]
#[test]
fn a_fifo_is_not_called_empty() {
    let (_t, dir) = tmp();
    let fifo = dir.join("f.csv");
    let status = std::process::Command::new("mkfifo").arg(&fifo).status();
    if !status.is_ok_and(|s| s.success()) {
        return; // no mkfifo on this system
    }
    let msg = refused(
        &["fit", "f.csv", "--out", "c.json"],
        &dir,
        &["not a regular file"],
    );
    assert!(!msg.contains("empty"), "{msg}");
}

#[test]
fn heavy_tailed_residuals_warn_with_the_huber_flag() {
    let (_t, dir) = tmp();
    // 600 noisy samples over the sphere; 2 % of them carry a 300–800 nT spike on the reference.
    let mut attitudes = Vec::new();
    for i in 0..20 {
        for k in 0..30 {
            attitudes.push((-80.0 + 8.0 * i as f64, 12.0 * k as f64));
        }
    }
    let text = paired_text(&attitudes, 50_000.0);
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut state = 12345u64;
    for (n, line) in lines.iter_mut().enumerate().skip(1) {
        let mut f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        for x in f.iter_mut().take(3) {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *x += ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1.0;
        }
        if n % 50 == 0 {
            f[3] += 300.0 + (n % 500) as f64;
        }
        *line = f
            .iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(",");
    }
    std::fs::write(dir.join("h.csv"), lines.join("\n") + "\n").unwrap();
    let o = fluxcal(&["fit", "h.csv", "--out", "c.json"], &dir);
    let msg = stderr(&o);
    assert!(
        msg.lines().any(|l| l.starts_with("warning: ")
            && l.contains("heavy-tailed")
            && l.contains("--robust huber")),
        "{msg}"
    );
    assert_user_words(&msg);
    let o = fluxcal(
        &["fit", "h.csv", "--out", "d.json", "--robust", "huber"],
        &dir,
    );
    assert!(!stderr(&o).contains("heavy-tailed"), "{}", stderr(&o));
}
