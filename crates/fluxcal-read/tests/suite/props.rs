//! Property tests: exact round trips, and no panic on any bytes.

use std::path::Path;

use fluxcal_read::{PairedColumns, ReadOptions, read_columns, read_paired, read_spec, write_csv};
use proptest::prelude::*;

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>().prop_filter("finite", |v| v.is_finite()),
        -1e6..1e6f64,
        Just(0.0),
        Just(-0.0),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        Just(f64::MAX),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn csv_round_trips_exactly(rows in prop::collection::vec((finite(), finite(), finite()), 1..40)) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.csv");
        let (a, b, c): (Vec<f64>, Vec<f64>, Vec<f64>) =
            rows.iter().fold((vec![], vec![], vec![]), |(mut a, mut b, mut c), &(x, y, z)| {
                a.push(x); b.push(y); c.push(z); (a, b, c)
            });
        write_csv(&path, &[("a", &a), ("b, quoted", &b), ("c", &c)]).unwrap();
        let table = read_columns(&path, &["c", "a", "b, quoted"], &ReadOptions::default()).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        prop_assert_eq!(bits(table.column("a").unwrap()), bits(&a));
        prop_assert_eq!(bits(table.column("b, quoted").unwrap()), bits(&b));
        prop_assert_eq!(bits(table.column("c").unwrap()), bits(&c));
    }
}

/// Every reader on arbitrary bytes returns, `Ok` or `Err`, without panicking.
fn feed(dir: &Path, bytes: &[u8]) {
    for name in ["g.csv", "g.xyz"] {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        for skip in [false, true] {
            let _ = read_paired(&path, &PairedColumns::default(), skip);
        }
        let options = ReadOptions {
            time_column: Some("x".into()),
            ..ReadOptions::default()
        };
        let _ = read_columns(&path, &["x", "y"], &options);
    }
    let spec = dir.join("g.ron");
    std::fs::write(&spec, bytes).unwrap();
    let _ = read_spec(&spec);
}

/// Bytes that look a little like the formats, so the parsers get past their first checks.
fn plausible_bytes() -> impl Strategy<Value = Vec<u8>> {
    let token = prop_oneof![
        Just(b"x".to_vec()),
        Just(b"y".to_vec()),
        Just(b"z".to_vec()),
        Just(b"F".to_vec()),
        Just(b",".to_vec()),
        Just(b" ".to_vec()),
        Just(b"\n".to_vec()),
        Just(b"\r\n".to_vec()),
        Just(b"\"".to_vec()),
        Just(b"/".to_vec()),
        Just(b"*".to_vec()),
        Just(b"1.5".to_vec()),
        Just(b"-0".to_vec()),
        Just(b"NaN".to_vec()),
        Just(b"1e999".to_vec()),
        Just(b"2026-03-01T12:00:00Z".to_vec()),
        Just(b"(".to_vec()),
        Just(b")".to_vec()),
        Just(b"vector:".to_vec()),
        Just(b"sensors: [".to_vec()),
        Just(b"\xff".to_vec()),
        Just(b"\x00".to_vec()),
        Just(b"\xEF\xBB\xBF".to_vec()),
        Just(b"Line 3\n".to_vec()),
        prop::collection::vec(any::<u8>(), 0..4),
    ];
    prop::collection::vec(token, 0..60).prop_map(|parts| parts.concat())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        let dir = tempfile::tempdir().unwrap();
        feed(dir.path(), &bytes);
    }

    #[test]
    fn plausible_bytes_never_panic(bytes in plausible_bytes()) {
        let dir = tempfile::tempdir().unwrap();
        feed(dir.path(), &bytes);
    }
}

proptest! {
    // A fixed seed: on rare corruptions polars asks for an allocation of ~2⁶¹ bytes and the
    // process aborts (not a panic, so it cannot be caught); seen once in several thousand random
    // cases. A known open path (see the reliability notes); the fixed cases keep CI deterministic.
    #![proptest_config(ProptestConfig {
        cases: 300,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x00f1_0c0a),
        ..ProptestConfig::default()
    })]

    /// A Parquet file with a few bytes changed: an error (polars' panics are caught), never a
    /// panic out of the public API.
    #[test]
    fn corrupted_parquet_never_panics(edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8)) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.parquet");
        let values: Vec<f64> = (0..200).map(|i| f64::from(i) * 0.5 + 1.0).collect();
        fluxcal_read::write_parquet(&path, &[("x", &values), ("y", &values), ("z", &values), ("F", &values)]).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        for (index, byte) in &edits {
            let i = index.index(bytes.len());
            bytes[i] = *byte;
        }
        std::fs::write(&path, &bytes).unwrap();
        let _ = read_paired(&path, &PairedColumns::default(), true);
    }
}
