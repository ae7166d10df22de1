//! The three formats give the same session; times, chunks and round trips.

use std::path::Path;

use crate::common::{Fixture, write_any};
use fluxcal_read::{
    PairedColumns, ReadOptions, SessionError, load_session, load_session_with_progress,
    load_session_with_report, read_columns, read_paired, vector_chunks_from_file, write_csv,
    write_parquet,
};
use polars::prelude::{
    DataFrame, Int64Chunked, IntoColumn, IntoSeries, NamedFrom, ParquetWriter, Series, TimeUnit,
};

#[test]
fn csv_parquet_and_xyz_give_the_same_session() {
    let dir = tempfile::tempdir().unwrap();
    let fixture = Fixture::new(500);
    let sessions: Vec<_> = ["csv", "parquet", "xyz"]
        .iter()
        .map(|ext| load_session(&fixture.write_session(dir.path(), ext)).unwrap())
        .collect();
    let first = &sessions[0];
    assert_eq!(first.vector.time_s, fixture.time);
    assert_eq!(first.vector.probes.len(), 2);
    assert_eq!(first.vector.probes[1].name, "P2");
    assert_eq!(first.vector.probes[1].position_m, [0.5, 0.0, 0.0]);
    assert_eq!(
        first.vector.probes[1].field_nt[7],
        [
            fixture.probes[3][7],
            fixture.probes[4][7],
            fixture.probes[5][7]
        ]
    );
    let reference = first.reference.as_ref().unwrap();
    assert_eq!(
        (reference.time_s.as_slice(), reference.field_nt.as_slice()),
        (&fixture.ref_time[..], &fixture.field[..])
    );
    for other in &sessions[1..] {
        assert_eq!(other.vector, first.vector);
        assert_eq!(other.reference, first.reference);
        assert_eq!(other.spec.sensors, first.spec.sensors);
    }
}

#[test]
fn progress_reaches_the_total() {
    let dir = tempfile::tempdir().unwrap();
    let spec = Fixture::new(200_000).write_session(dir.path(), "csv");
    let mut calls = Vec::new();
    load_session_with_progress(&spec, &mut |done, total| calls.push((done, total))).unwrap();
    assert!(calls.len() > 2, "{calls:?}");
    let (done, total) = *calls.last().unwrap();
    assert_eq!(done, total);
    assert!(
        calls.windows(2).all(|w| w[0].0 <= w[1].0),
        "progress never goes back"
    );
}

#[test]
fn chunks_concatenate_to_the_whole_stream() {
    let dir = tempfile::tempdir().unwrap();
    let fixture = Fixture::new(1000);
    for ext in ["csv", "parquet", "xyz"] {
        let spec = fixture.write_session(dir.path(), ext);
        let whole = load_session(&spec).unwrap();
        let mut time = Vec::new();
        let mut p2 = Vec::new();
        let mut sizes = Vec::new();
        for chunk in vector_chunks_from_file(&spec, 128).unwrap() {
            let chunk = chunk.unwrap();
            assert_eq!(chunk.first_sample as usize, time.len());
            sizes.push(chunk.time_s.len());
            time.extend(chunk.time_s);
            p2.extend(chunk.field_nt[1].iter().copied());
        }
        assert!(
            sizes.iter().all(|&n| n <= 128) && sizes.len() == 8,
            "{ext}: {sizes:?}"
        );
        assert_eq!(time, whole.vector.time_s, "{ext}");
        assert_eq!(p2, whole.vector.probes[1].field_nt, "{ext}");
    }
}

#[test]
fn csv_round_trips_through_parquet() {
    let dir = tempfile::tempdir().unwrap();
    let values: Vec<f64> = (0..300)
        .map(|i| (i as f64 * 0.731).sin() * 1e5 / 7.0)
        .collect();
    let tiny: Vec<f64> = (0..300).map(|i| (i as f64 + 0.5) * 1e-300).collect();
    let csv = dir.path().join("a.csv");
    write_csv(&csv, &[("v", &values), ("tiny", &tiny)]).unwrap();
    let from_csv = read_columns(&csv, &["v", "tiny"], &ReadOptions::default()).unwrap();
    let parquet = dir.path().join("a.parquet");
    let columns: Vec<(&str, &[f64])> = from_csv
        .names
        .iter()
        .map(String::as_str)
        .zip(from_csv.columns.iter().map(Vec::as_slice))
        .collect();
    write_parquet(&parquet, &columns).unwrap();
    let from_parquet = read_columns(&parquet, &["v", "tiny"], &ReadOptions::default()).unwrap();
    assert_eq!(from_csv.column("v").unwrap(), values.as_slice());
    assert_eq!(from_csv.column("tiny").unwrap(), tiny.as_slice());
    assert_eq!(from_parquet, from_csv);
}

#[test]
fn iso_times_in_csv() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("iso.csv");
    std::fs::write(
        &path,
        "\"time stamp\",\"F\"\n2026-03-01T12:00:00.250Z,50000\n2026-03-01T12:00:00.750,50001\n\"2026-03-01T13:00:01+01:00\",50002\n",
    )
    .unwrap();
    let options = ReadOptions {
        time_column: Some("time stamp".into()),
        ..ReadOptions::default()
    };
    let table = read_columns(&path, &["time stamp", "F"], &options).unwrap();
    let base = 1_772_366_400.0;
    assert_eq!(
        table.column("time stamp").unwrap(),
        &[base + 0.25, base + 0.75, base + 1.0]
    );
}

#[test]
fn parquet_datetime_and_string_times() {
    let dir = tempfile::tempdir().unwrap();
    let base_ms = 1_772_366_400_000i64;
    let ticks = Int64Chunked::from_vec(
        "t".into(),
        vec![base_ms + 250, base_ms + 500, base_ms + 1250],
    );
    let datetime = ticks
        .into_datetime(TimeUnit::Milliseconds, None)
        .into_series()
        .into_column();
    let text = Series::new(
        "iso".into(),
        &[
            "2026-03-01T12:00:00.250Z",
            "2026-03-01T12:00:00.500Z",
            "2026-03-01T12:00:01.250Z",
        ],
    )
    .into_column();
    let field = Series::new("F".into(), &[50_000.0f32, 50_001.0, 50_002.0]).into_column();
    let count = Series::new("n".into(), &[1i64, 2, 3]).into_column();
    let mut frame = DataFrame::new(3, vec![datetime, text, field, count]).unwrap();
    let path = dir.path().join("times.parquet");
    ParquetWriter::new(std::fs::File::create(&path).unwrap())
        .finish(&mut frame)
        .unwrap();

    let base = 1_772_366_400.0;
    let expected = [base + 0.25, base + 0.5, base + 1.25];
    for time in ["t", "iso"] {
        let options = ReadOptions {
            time_column: Some(time.into()),
            ..ReadOptions::default()
        };
        let table = read_columns(&path, &[time, "F", "n"], &options).unwrap();
        assert_eq!(table.column(time).unwrap(), &expected);
        assert_eq!(table.column("F").unwrap(), &[50_000.0, 50_001.0, 50_002.0]);
        assert_eq!(table.column("n").unwrap(), &[1.0, 2.0, 3.0]);
    }
    // A string column is not a number.
    let e = read_columns(&path, &["iso"], &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(e, SessionError::UnsupportedColumnType { ref column, .. } if column == "iso"),
        "{e}"
    );
}

#[test]
fn xyz_missing_values_drop_rows_and_are_counted() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("line.xyz");
    std::fs::write(
        &path,
        "/ survey\n/   TIME   MAGX   MAGY  MAGZ   F  DEM\nLine 1001\n 1.0 10 20 30 50000 *\n 1.1 * 20 30 50000 5\n\n 1.2 11 21 31 50001 *\nTie 9\n 1.3 12 22 32 * 7\n",
    )
    .unwrap();
    let columns = PairedColumns {
        x: "MAGX".into(),
        y: "MAGY".into(),
        z: "MAGZ".into(),
        reference: Some("F".into()),
        temperature: None,
    };
    let table = read_paired(&path, &columns, false).unwrap();
    assert_eq!(
        table.vector_nt,
        vec![[10.0, 20.0, 30.0], [11.0, 21.0, 31.0]]
    );
    assert_eq!(table.reference_nt, Some(vec![50_000.0, 50_001.0]));
    assert_eq!(table.skipped.missing_value.rows, 2);
    assert_eq!(table.skipped.missing_value.first_lines, vec![5, 9]);
    // DEM is `*` in rows that are kept: it is not asked for.
    let columns = PairedColumns {
        reference: None,
        temperature: None,
        ..columns
    };
    assert_eq!(
        read_paired(&path, &columns, false).unwrap().vector_nt.len(),
        3
    );
}

#[test]
fn xyz_plain_header_and_csv_bom_and_quotes() {
    let dir = tempfile::tempdir().unwrap();
    let xyz = dir.path().join("plain.xyz");
    std::fs::write(&xyz, "x y z\n1 2 3\n4 5 6\n").unwrap();
    let columns = PairedColumns {
        reference: None,
        temperature: None,
        ..PairedColumns::default()
    };
    assert_eq!(
        read_paired(&xyz, &columns, false).unwrap().vector_nt,
        vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    );
    let csv = dir.path().join("bom.csv");
    std::fs::write(
        &csv,
        "\u{feff}\"x\", \"y\" ,\"z\",\"F, total\"\r\n1,2,3,4\r\n",
    )
    .unwrap();
    let columns = PairedColumns {
        reference: Some("F, total".into()),
        temperature: None,
        ..PairedColumns::default()
    };
    let table = read_paired(&csv, &columns, false).unwrap();
    assert_eq!(table.vector_nt, vec![[1.0, 2.0, 3.0]]);
    assert_eq!(table.reference_nt, Some(vec![4.0]));
}

#[test]
fn skip_invalid_drops_and_counts_by_reason() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("paired.csv");
    std::fs::write(
        &path,
        "x,y,z,F\n1,2,3,50000\n1,2,3\n1,abc,3,50000\n1,2,NaN,50000\n1,2,3,-1\n4,5,6,50001\n",
    )
    .unwrap();
    let table = read_paired(&path, &PairedColumns::default(), true).unwrap();
    assert_eq!(table.vector_nt, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    let s = &table.skipped;
    assert_eq!(
        (
            s.wrong_field_count.rows,
            s.unparsable.rows,
            s.non_finite.rows,
            s.not_positive.rows
        ),
        (1, 1, 1, 1)
    );
    assert_eq!(s.unparsable.first_lines, vec![4]);
    assert_eq!(s.total(), 4);
    assert!(s.to_string().contains("1 unparsable (line 4)"), "{s}");
}

#[test]
fn a_survey_without_a_scalar_file_loads() {
    let dir = tempfile::tempdir().unwrap();
    let fixture = Fixture::new(50);
    write_any(&dir.path().join("v.parquet"), &fixture.vector_columns());
    let ron = "(vector: (path: \"v.parquet\", time: \"t\"), sensors: [(name: \"A\", x: \"p2_x\", y: \"p2_y\", z: \"p2_z\")])";
    let spec = dir.path().join("survey.ron");
    std::fs::write(&spec, ron).unwrap();
    let (session, report) = load_session_with_report(&spec, &mut |_, _| {}).unwrap();
    assert!(session.reference.is_none());
    assert_eq!(session.vector.probes[0].field_nt.len(), 50);
    assert_eq!(session.vector.probes[0].position_m, [0.0; 3]);
    assert_eq!(report.vector_skipped.total(), 0);
    assert_eq!(session.base_dir, Path::new(dir.path()));
}
