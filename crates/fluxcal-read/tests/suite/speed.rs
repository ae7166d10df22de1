//! Parse speed on a million rows. Run in release:
//! `cargo test --release -p fluxcal-read --test suite speed:: -- --ignored --nocapture`

use std::time::Instant;

use crate::common::write_xyz;
use fluxcal_read::{
    PairedColumns, ReadOptions, read_columns, read_paired, write_csv, write_parquet,
};

const ROWS: usize = 1_000_000;

#[test]
#[ignore = "timing: run in release with --ignored --nocapture"]
fn million_rows() {
    let dir = tempfile::tempdir().unwrap();
    let wave = |k: f64| -> Vec<f64> {
        (0..ROWS)
            .map(|i| 30_000.0 * (i as f64 * 1e-3 + k).sin() + 0.123)
            .collect()
    };
    let (x, y, z) = (wave(0.0), wave(1.0), wave(2.0));
    let f: Vec<f64> = (0..ROWS)
        .map(|i| 50_000.0 + (i as f64 * 1e-4).cos())
        .collect();
    let t: Vec<f64> = (0..ROWS).map(|i| i as f64 * 0.01).collect();
    let columns: [(&str, &[f64]); 4] = [("x", &x), ("y", &y), ("z", &z), ("F", &f)];
    let time_columns: [(&str, &[f64]); 5] = [("t", &t), ("x", &x), ("y", &y), ("z", &z), ("F", &f)];
    let csv = dir.path().join("m.csv");
    let parquet = dir.path().join("m.parquet");
    let xyz = dir.path().join("m.xyz");
    let csv_t = dir.path().join("mt.csv");
    write_csv(&csv, &columns).unwrap();
    write_csv(&csv_t, &time_columns).unwrap();
    write_parquet(&parquet, &columns).unwrap();
    write_xyz(&xyz, &columns);

    // As real loggers write them (MagNav's CSV: three decimals, ~10 significant digits).
    let csv_short = dir.path().join("m3.csv");
    let mut text = String::from("x,y,z,F\n");
    for r in 0..ROWS {
        use std::fmt::Write as _;
        writeln!(text, "{:.3},{:.3},{:.3},{:.3}", x[r], y[r], z[r], f[r]).unwrap();
    }
    std::fs::write(&csv_short, text).unwrap();

    for path in [&csv, &csv_short, &parquet, &xyz] {
        let mb = std::fs::metadata(path).unwrap().len() as f64 / 1e6;
        let best = (0..3)
            .map(|_| {
                let start = Instant::now();
                let table = read_paired(path, &PairedColumns::default(), false).unwrap();
                assert_eq!(table.vector_nt.len(), ROWS);
                start.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        let name = path.file_name().unwrap().to_string_lossy();
        println!(
            "read_paired {name}: {ROWS} rows x 4 columns, {mb:.1} MB: {:.3} s (best of 3)",
            best
        );
    }
    let options = ReadOptions {
        time_column: Some("t".into()),
        ..ReadOptions::default()
    };
    let start = Instant::now();
    let table = read_columns(&csv_t, &["t", "x", "y", "z", "F"], &options).unwrap();
    assert_eq!(table.rows(), ROWS);
    println!(
        "read_columns with time check, 5 columns CSV: {:.3} s",
        start.elapsed().as_secs_f64()
    );
}
