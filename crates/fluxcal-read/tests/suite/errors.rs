//! Every error names the file and, where there is one, the line and column.

use std::path::{Path, PathBuf};

use crate::common::{Fixture, session_ron, write_xyz};
use fluxcal_read::{
    PairedColumns, Place, ReadOptions, SessionError, load_session, read_columns, read_paired,
    vector_chunks_from_file, write_parquet,
};

fn file_with(dir: &Path, name: &str, contents: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, contents).unwrap();
    path
}

fn paired(path: &Path) -> SessionError {
    read_paired(path, &PairedColumns::default(), false).unwrap_err()
}

/// The message names the file (by its name) and every given fragment.
fn says(e: &SessionError, path: &Path, fragments: &[&str]) {
    let text = e.to_string();
    let name = path.file_name().unwrap().to_str().unwrap();
    assert!(text.contains(name), "no file name in: {text}");
    for fragment in fragments {
        assert!(text.contains(fragment), "no '{fragment}' in: {text}");
    }
}

#[test]
fn missing_file_and_directory() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.csv");
    let e = paired(&missing);
    assert!(matches!(e, SessionError::NotFound { .. }));
    says(&e, &missing, &["no such file"]);
    let sub = dir.path().join("data.csv");
    std::fs::create_dir(&sub).unwrap();
    let e = paired(&sub);
    assert!(matches!(e, SessionError::IsDirectory { .. }));
    says(&e, &sub, &["directory"]);
    let e = load_session(&dir.path().join("missing.ron")).unwrap_err();
    assert!(matches!(e, SessionError::NotFound { .. }));
    // A directory given as the session description is named as such.
    let e = load_session(dir.path()).unwrap_err();
    assert!(matches!(e, SessionError::InvalidSpec { .. }));
    says(&e, dir.path(), &["directory", "session description"]);
}

#[test]
fn empty_and_header_only() {
    let dir = tempfile::tempdir().unwrap();
    for (name, contents) in [
        ("empty.csv", &b""[..]),
        ("blank.csv", b"\n\n  \n"),
        ("empty.xyz", b""),
        ("comments.xyz", b"/\n/\n"),
        ("empty.parquet", b""),
    ] {
        let path = file_with(dir.path(), name, contents);
        let e = paired(&path);
        assert!(matches!(e, SessionError::EmptyFile { .. }), "{name}: {e:?}");
        says(&e, &path, &["empty"]);
    }
    for (name, contents) in [
        ("header.csv", &b"x,y,z,F\n"[..]),
        ("header.xyz", b"/ x y z F\n"),
        ("plain.xyz", b"x y z F\n"),
    ] {
        let path = file_with(dir.path(), name, contents);
        let e = paired(&path);
        assert!(
            matches!(e, SessionError::HeaderOnly { .. }),
            "{name}: {e:?}"
        );
        says(&e, &path, &["no data rows"]);
    }
    let path = dir.path().join("header.parquet");
    write_parquet(&path, &[("x", &[]), ("y", &[]), ("z", &[]), ("F", &[])]).unwrap();
    assert!(matches!(paired(&path), SessionError::HeaderOnly { .. }));
}

#[test]
fn every_row_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let path = file_with(dir.path(), "stars.xyz", b"/ x y z F\n1 2 3 *\n* 2 3 4\n");
    let e = paired(&path);
    assert!(
        matches!(e, SessionError::NoValidRows { ref skipped, .. } if skipped.missing_value.rows == 2),
        "{e:?}"
    );
    says(&e, &path, &["2 with a missing value (lines 2, 3)"]);
}

#[test]
fn missing_column_lists_the_columns() {
    let dir = tempfile::tempdir().unwrap();
    let csv = file_with(dir.path(), "a.csv", b"x,y,z,G\n1,2,3,4\n");
    let e = paired(&csv);
    assert!(matches!(e, SessionError::MissingColumn { ref column, .. } if column == "F"));
    says(&e, &csv, &["'F'", "'x', 'y', 'z', 'G'"]);
    let parquet = dir.path().join("a.parquet");
    write_parquet(&parquet, &[("x", &[1.0]), ("y", &[1.0]), ("z", &[1.0])]).unwrap();
    let e = paired(&parquet);
    says(&e, &parquet, &["'F'", "'x', 'y', 'z'"]);
    let xyz = dir.path().join("a.xyz");
    write_xyz(
        &xyz,
        &[("x", &[1.0]), ("y", &[1.0]), ("Z", &[1.0]), ("F", &[1.0])],
    );
    says(&paired(&xyz), &xyz, &["no column 'z'", "'Z'"]);
}

#[test]
fn header_with_a_repeated_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = file_with(dir.path(), "rep.csv", b"x,y,z,F,x\n1,2,3,4,5\n");
    let e = paired(&path);
    assert!(matches!(e, SessionError::AmbiguousColumn { count: 2, .. }));
    says(&e, &path, &["'x'", "2 times"]);
}

#[test]
fn column_named_twice() {
    let dir = tempfile::tempdir().unwrap();
    let spec = file_with(
        dir.path(),
        "s.ron",
        session_ron("v.csv", "s.csv")
            .replace("p2_z", "p1_y")
            .as_bytes(),
    );
    let e = load_session(&spec).unwrap_err();
    assert!(
        matches!(e, SessionError::DuplicateColumn { ref column, .. } if column == "p1_y"),
        "{e:?}"
    );
    says(&e, &spec, &["'p1_y'", "sensor P1 y", "sensor P2 z"]);
    let path = file_with(dir.path(), "a.csv", b"x,y,z\n1,2,3\n");
    let columns = PairedColumns {
        z: "x".into(),
        ..PairedColumns::default()
    };
    let e = read_paired(&path, &columns, false).unwrap_err();
    assert!(matches!(e, SessionError::DuplicateColumn { .. }));
    says(&e, &path, &["'x'"]);
}

#[test]
fn bad_numbers_name_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = file_with(
        dir.path(),
        "bad.csv",
        b"x,y,z,F\n1,2,3,50000\n\"1\",2.5.1,3,50000\n",
    );
    let e = paired(&path);
    assert!(
        matches!(&e, SessionError::Unparsable { at: Place::Line(3), column, text, .. } if column == "y" && text == "2.5.1"),
        "{e:?}"
    );
    says(&e, &path, &["line 3", "'y'", "'2.5.1'", "not a number"]);

    let path = file_with(
        dir.path(),
        "nan.csv",
        b"x,y,z,F\n1,2,3,50000\n\n1,2,inf,50000\n",
    );
    let e = paired(&path);
    assert!(
        matches!(&e, SessionError::NonFinite { at: Place::Line(4), column, .. } if column == "z"),
        "{e:?}"
    );
    says(&e, &path, &["line 4", "'z'", "'inf'", "finite"]);

    let path = file_with(dir.path(), "neg.xyz", b"/ x y z F\n1 2 3 0\n");
    let e = paired(&path);
    assert!(
        matches!(&e, SessionError::NotPositive { at: Place::Line(2), value, .. } if *value == 0.0),
        "{e:?}"
    );
    says(&e, &path, &["line 2", "'F'", "not positive"]);

    let path = file_with(dir.path(), "count.csv", b"x,y,z,F\n1,2,3,4\n1,2,3\n");
    let e = paired(&path);
    assert!(
        matches!(
            e,
            SessionError::FieldCount {
                at: Place::Line(3),
                expected: 4,
                found: 3,
                ..
            }
        ),
        "{e:?}"
    );
    says(&e, &path, &["line 3", "3 fields", "header has 4", "skip"]);

    let path = dir.path().join("nan.parquet");
    write_parquet(
        &path,
        &[
            ("x", &[1.0, 2.0]),
            ("y", &[1.0, f64::NAN]),
            ("z", &[1.0, 1.0]),
            ("F", &[1.0, 1.0]),
        ],
    )
    .unwrap();
    let e = paired(&path);
    assert!(
        matches!(
            e,
            SessionError::NonFinite {
                at: Place::Row(2),
                ..
            }
        ),
        "{e:?}"
    );
    says(&e, &path, &["row 2", "'y'"]);
}

#[test]
fn time_must_increase() {
    let dir = tempfile::tempdir().unwrap();
    let options = ReadOptions {
        time_column: Some("t".into()),
        ..ReadOptions::default()
    };
    let path = file_with(dir.path(), "dup.csv", b"t,v\n0.0,1\n0.1,1\n0.1,1\n");
    let e = read_columns(&path, &["t", "v"], &options).unwrap_err();
    assert!(
        matches!(
            e,
            SessionError::DuplicateTime {
                at: Place::Line(4),
                previous_at: Place::Line(3),
                ..
            }
        ),
        "{e:?}"
    );
    says(
        &e,
        &path,
        &["line 4", "0.1", "line 3", "strictly increasing"],
    );

    let path = file_with(dir.path(), "back.xyz", b"/ t v\n0.0 1\n0.2 1\n0.1 1\n");
    let e = read_columns(&path, &["t", "v"], &options).unwrap_err();
    assert!(
        matches!(
            e,
            SessionError::TimeNotIncreasing {
                at: Place::Line(4),
                ..
            }
        ),
        "{e:?}"
    );
    says(&e, &path, &["line 4", "0.1 s", "0.2 s", "line 3", "sort"]);

    let path = file_with(
        dir.path(),
        "iso.csv",
        b"t,v\n2026-03-01T12:00:01Z,1\n2026-03-01T12:00:00Z,1\n",
    );
    let e = read_columns(&path, &["t", "v"], &options).unwrap_err();
    assert!(
        matches!(
            e,
            SessionError::TimeNotIncreasing {
                at: Place::Line(3),
                ..
            }
        ),
        "{e:?}"
    );

    let path = file_with(dir.path(), "word.csv", b"t,v\nnoon,1\n");
    let e = read_columns(&path, &["t", "v"], &options).unwrap_err();
    says(&e, &path, &["line 2", "'t'", "ISO-8601"]);

    // Through a session and through the chunked reader.
    let fixture = Fixture::new(40);
    let spec = fixture.write_session(dir.path(), "csv");
    let vector = dir.path().join("fluxgates.csv");
    let mut text = std::fs::read_to_string(&vector).unwrap();
    text.push_str("0.5,1,2,3,4,5,6\n");
    std::fs::write(&vector, text).unwrap();
    let e = load_session(&spec).unwrap_err();
    assert!(
        matches!(
            e,
            SessionError::TimeNotIncreasing {
                at: Place::Line(42),
                ..
            }
        ),
        "{e:?}"
    );
    let last = vector_chunks_from_file(&spec, 16).unwrap().last().unwrap();
    assert!(matches!(last, Err(SessionError::TimeNotIncreasing { .. })));
}

#[test]
fn ron_errors() {
    let dir = tempfile::tempdir().unwrap();
    let good = session_ron("v.csv", "s.csv");
    let bad = file_with(
        dir.path(),
        "syntax.ron",
        good.replace("(name: \"P2\"", "(name: \"P2\" oops")
            .as_bytes(),
    );
    let e = load_session(&bad).unwrap_err();
    assert!(matches!(e, SessionError::Ron { line: 6, .. }), "{e:?}");
    assert!(e.to_string().contains("syntax.ron:6:"), "{e}");
    let lacking = file_with(
        dir.path(),
        "lacking.ron",
        good.replace(" time: \"t\"),", "),").as_bytes(),
    );
    let e = load_session(&lacking).unwrap_err();
    assert!(
        matches!(e, SessionError::SpecMissingField { ref field, .. } if field == "time"),
        "{e:?}"
    );
    says(&e, &lacking, &["missing field 'time'"]);
    let unknown = file_with(
        dir.path(),
        "unknown.ron",
        good.replace("time: \"t\"),", "time: \"t\", colour: 1),")
            .as_bytes(),
    );
    let e = load_session(&unknown).unwrap_err();
    assert!(matches!(e, SessionError::Ron { line: 2, .. }), "{e:?}");
    says(&e, &unknown, &["colour"]);
    let binary = file_with(dir.path(), "binary.ron", b"(vector: \xff\xfe\x00)");
    assert!(matches!(
        load_session(&binary).unwrap_err(),
        SessionError::NotText { .. }
    ));
}

#[test]
fn unsupported_extension() {
    let dir = tempfile::tempdir().unwrap();
    let path = file_with(dir.path(), "data.xlsx", b"x");
    let e = paired(&path);
    assert!(
        matches!(e, SessionError::UnsupportedFormat { ref extension, .. } if extension == "xlsx")
    );
    says(&e, &path, &[".csv, .parquet or .xyz"]);
    let spec = file_with(
        dir.path(),
        "s.ron",
        session_ron("v.txt", "s.csv").as_bytes(),
    );
    assert!(matches!(
        load_session(&spec).unwrap_err(),
        SessionError::UnsupportedFormat { .. }
    ));
}

#[test]
fn binary_garbage() {
    let dir = tempfile::tempdir().unwrap();
    let nul = file_with(dir.path(), "nul.csv", b"x,y,z,F\n1,2,3,4\n\x00\x01\x02");
    let e = paired(&nul);
    assert!(
        matches!(
            e,
            SessionError::NotText {
                at: Place::Line(3),
                ..
            }
        ),
        "{e:?}"
    );
    says(&e, &nul, &["line 3", "UTF-8"]);
    let latin1 = file_with(dir.path(), "latin1.csv", b"x,y,z,F\xe9\n1,2,3,4\n");
    assert!(matches!(
        paired(&latin1),
        SessionError::NotText {
            at: Place::Line(1),
            ..
        }
    ));
    let field = file_with(dir.path(), "field.csv", b"x,y,z,F\n1,2,\xff,4\n");
    assert!(matches!(
        paired(&field),
        SessionError::NotText {
            at: Place::Line(2),
            ..
        }
    ));
    let xyz = file_with(dir.path(), "nul.xyz", b"/ x y z F\n1 2 3 4\n\x00\n");
    assert!(matches!(
        paired(&xyz),
        SessionError::NotText {
            at: Place::Line(3),
            ..
        }
    ));
    let parquet = file_with(
        dir.path(),
        "junk.parquet",
        b"PAR1 this is not parquet at all PAR1",
    );
    let e = paired(&parquet);
    assert!(matches!(e, SessionError::Parquet { .. }), "{e:?}");
    says(&e, &parquet, &["Parquet"]);
}

#[test]
fn xyz_data_before_any_names() {
    let dir = tempfile::tempdir().unwrap();
    let path = file_with(dir.path(), "nonames.xyz", b"1 2 3 4\n");
    let e = paired(&path);
    assert!(
        matches!(
            e,
            SessionError::NoHeader {
                at: Place::Line(1),
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn truncated_parquet() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.parquet");
    let values: Vec<f64> = (0..1000).map(f64::from).collect();
    write_parquet(
        &path,
        &[
            ("x", &values),
            ("y", &values),
            ("z", &values),
            ("F", &values),
        ],
    )
    .unwrap();
    let bytes = std::fs::read(&path).unwrap();
    for cut in [8, bytes.len() / 2, bytes.len() - 5] {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        assert!(
            matches!(paired(&path), SessionError::Parquet { .. }),
            "cut at {cut}"
        );
    }
}

#[test]
fn csv_lines_are_editor_lines() {
    let dir = tempfile::tempdir().unwrap();
    // CRLF, blank lines, a quoted field with a line break, no final line break.
    let path = file_with(
        dir.path(),
        "crlf.csv",
        b"\r\nx,y,z,F\r\n1,2,3,4\r\n\r\n\"1\r\n\",2,3,4\r\n1,2,3,x",
    );
    let e = paired(&path);
    assert!(
        matches!(
            e,
            SessionError::Unparsable {
                at: Place::Line(7),
                ..
            }
        ),
        "{e:?}"
    );
    let path = file_with(
        dir.path(),
        "lf.csv",
        b"x,y,z,F\n1,2,3,4\n\n\n\"1\n\",2,3,4\n1,2,3,x\n",
    );
    let e = paired(&path);
    assert!(
        matches!(
            e,
            SessionError::Unparsable {
                at: Place::Line(7),
                ..
            }
        ),
        "{e:?}"
    );
    let path = file_with(
        dir.path(),
        "quoted.csv",
        b"x,y,z,F\n1,2,3,4\n\"a\nb\",2,3,4\n",
    );
    let e = paired(&path);
    assert!(
        matches!(
            e,
            SessionError::Unparsable {
                at: Place::Line(3),
                ..
            }
        ),
        "{e:?}"
    );
}

/// A full disk is said plainly, not as the operating system's error text: /dev/full answers every
/// write with ENOSPC (Linux).
#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_is_named_as_such() {
    let full = Path::new("/dev/full");
    if !full.exists() {
        return;
    }
    let values = vec![1.0; 100_000];
    let err = fluxcal_read::write_csv(full, &[("x", &values)]).unwrap_err();
    assert!(matches!(err, SessionError::DiskFull { .. }), "{err:?}");
    let text = err.to_string();
    assert!(text.starts_with("disk full writing /dev/full"), "{text}");
    assert!(!text.contains("os error"), "{text}");
}

/// A file whose writer stored page CRCs (tests/data/make_checksummed.py): it reads, and a copy
/// with one flipped byte inside the first page of `x` is refused by the checksum, not decoded
/// into a different number.
#[test]
fn parquet_page_checksums_are_checked() {
    let pristine = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/checksummed.parquet");
    let table = read_paired(&pristine, &PairedColumns::default(), false).unwrap();
    assert_eq!(table.vector_nt.len(), 3000);

    let dir = tempfile::tempdir().unwrap();
    let mut bytes = std::fs::read(&pristine).unwrap();
    // "PAR1" and a page header of a few dozen bytes come first: byte 200 is inside x's first
    // page of plain doubles.
    bytes[200] ^= 0x10;
    let damaged = file_with(dir.path(), "damaged.parquet", &bytes);
    let e = paired(&damaged);
    assert!(matches!(e, SessionError::Parquet { .. }), "{e}");
    says(
        &e,
        &damaged,
        &[
            "page 1 of column 'x'",
            "row group 1",
            "checksum",
            "copy it again",
        ],
    );
}
