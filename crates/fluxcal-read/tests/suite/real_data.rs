//! The MagNav.jl sample files (real SGL flight data) load; skipped with a note when absent.

use crate::common::magnav_file;
use fluxcal_read::{PairedColumns, ReadOptions, read_columns, read_paired};

#[test]
fn sgl_fluxgate_csv_reads() {
    let Some(path) = magnav_file("sgl_tl_flux_a.csv") else {
        return;
    };
    let columns = PairedColumns {
        x: "flux_a_x".into(),
        y: "flux_a_y".into(),
        z: "flux_a_z".into(),
        reference: Some("mag_1_c".into()),
        temperature: None,
    };
    let table = read_paired(&path, &columns, false).unwrap();
    assert_eq!(table.vector_nt.len(), 1000);
    assert_eq!(table.vector_nt[0], [-38915.713, -19529.142, -18178.048]);
    assert_eq!(table.reference_nt.as_ref().unwrap()[0], 50525.648);
    assert_eq!(table.skipped.total(), 0);

    let options = ReadOptions {
        time_column: Some("t".into()),
        ..ReadOptions::default()
    };
    let times = read_columns(&path, &["t", "mag_1_uc"], &options).unwrap();
    let t = times.column("t").unwrap();
    assert_eq!((t[0], t[1], t.len()), (0.0, 0.1, 1000));
}

#[test]
fn flight_1003_xyz_reads() {
    let Some(path) = magnav_file("Flt1003_sample.xyz") else {
        return;
    };
    let columns = PairedColumns {
        x: "FLUXA_X".into(),
        y: "FLUXA_Y".into(),
        z: "FLUXA_Z".into(),
        reference: Some("UNCOMPMAG1".into()),
        temperature: None,
    };
    let table = read_paired(&path, &columns, false).unwrap();
    assert_eq!(table.vector_nt.len(), 9);
    assert_eq!(table.vector_nt[0], [-5460.864, 46219.785, -21467.076]);
    assert_eq!(table.reference_nt.as_ref().unwrap()[0], 53620.756);

    // TIME jumps between the three survey-line pieces but keeps increasing; DRAPE is `*` on
    // the first three rows, which are dropped.
    let options = ReadOptions {
        time_column: Some("TIME".into()),
        ..ReadOptions::default()
    };
    let table = read_columns(&path, &["TIME", "FLUXD_TOT", "DRAPE"], &options).unwrap();
    assert_eq!(
        table.column("TIME").unwrap()[..4],
        [50713.0, 50713.1, 50713.2, 54497.0]
    );
    assert_eq!(table.rows(), 6);
    assert_eq!(table.skipped.missing_value.first_lines, vec![4, 5, 6]);

    // OGS_MAG is missing on the first survey-line piece only.
    let ogs = read_columns(&path, &["OGS_MAG"], &ReadOptions::default()).unwrap();
    assert_eq!((ogs.rows(), ogs.skipped.missing_value.rows), (6, 3));
    // An unknown channel lists the real ones.
    let e = read_columns(&path, &["FLUXE_X"], &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("'FLUXA_X'"), "{e}");
}

#[test]
fn sgl_csv_as_a_session_with_one_file_for_both_streams() {
    let Some(path) = magnav_file("sgl_tl_flux_a.csv") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let data = path.display().to_string().replace('\\', "/");
    let ron = format!(
        r#"(
    vector: (path: "{data}", time: "t"),
    scalar: (path: "{data}", time: "t", field: "mag_1_c"),
    sensors: [(name: "flux_a", x: "flux_a_x", y: "flux_a_y", z: "flux_a_z")],
)"#
    );
    let spec = dir.path().join("sgl.ron");
    std::fs::write(&spec, ron).unwrap();
    let session = fluxcal_read::load_session(&spec).unwrap();
    assert_eq!(session.vector.time_s.len(), 1000);
    assert_eq!(
        session.vector.probes[0].field_nt[0],
        [-38915.713, -19529.142, -18178.048]
    );
    assert_eq!(session.reference.unwrap().field_nt[0], 50525.648);
}
