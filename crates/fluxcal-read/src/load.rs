//! A session from its RON description: parse and check the description once, then read the
//! vector and scalar files into a [`Session`].

use std::path::{Path, PathBuf};

use fluxcal_calfile::parse_words::{ron_error_words, section_words};
use fluxcal_model::SessionDate;
use fluxcal_prep::{ProbeStream, ReferenceStream, Session, SessionSpec, VectorStream};

use crate::error::{Result, SessionError};
use crate::read::{ColumnPlan, ColumnRole, SkipReport, Table, read_table, time_column_holds_dates};
use crate::temperature::{TemperatureColumns, check_temperature_spec};

/// The description's types by their place in the file, for parser messages.
const SESSION_SECTIONS: &[(&str, &str)] = &[
    ("SessionSpec", "the session"),
    ("VectorSource", "vector"),
    ("ScalarSource", "scalar"),
    ("SensorSpec", "a sensor entry"),
    ("TimingSpec", "timing"),
    ("PlateauSpec", "plateaus"),
    ("SpikeSpec", "plateaus.spikes"),
    ("SampleMode", "plateaus.mode"),
    ("SensorClass", "sensor"),
    ("Units", "units"),
    ("TemperatureSource", "temperatures"),
    ("ThermalSpec", "thermal"),
];

/// A session description larger than this is not one (a data file named by mistake).
const MAX_SPEC_BYTES: u64 = 4 << 20;

/// What loading dropped: rows with missing-value markers (XYZ `*`, Parquet null), and malformed
/// rows when the description says `skip_invalid: true`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LoadReport {
    /// Rows dropped from the vector file.
    pub vector_skipped: SkipReport,
    /// Rows dropped from the scalar file.
    pub reference_skipped: SkipReport,
}

/// Loads the session described by the RON file `spec_path` (see `docs/formats.md`).
///
/// Data paths are relative to the RON file's directory. Every value must be a finite number,
/// time stamps strictly increasing, the reference field positive; the first offence is an error
/// naming file, line and column.
pub fn load_session(spec_path: &Path) -> Result<Session> {
    load_session_with_progress(spec_path, &mut |_, _| {})
}

/// [`load_session`], calling `progress(bytes read, bytes total)` over both data files now and
/// then (every 65 536 rows), e.g. to draw a progress bar.
pub fn load_session_with_progress(
    spec_path: &Path,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Session> {
    load_session_with_report(spec_path, progress).map(|(session, _)| session)
}

/// [`load_session_with_progress`], also saying which rows were dropped for missing values.
pub fn load_session_with_report(
    spec_path: &Path,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<(Session, LoadReport)> {
    let spec = read_spec(spec_path)?;
    load_session_from_spec(spec, &spec_dir(spec_path), progress)
}

/// Loads a session from a description already in memory, its paths relative to `base_dir`.
pub fn load_session_from_spec(
    spec: SessionSpec,
    base_dir: &Path,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<(Session, LoadReport)> {
    check_spec(&spec, base_dir)?;
    let vector_path = base_dir.join(&spec.vector.path);
    let scalar_path = spec.scalar.as_ref().map(|s| base_dir.join(&s.path));
    let size = |p: &Path| std::fs::metadata(p).map_or(0, |m| m.len());
    let vector_size = size(&vector_path);
    let total = vector_size + scalar_path.as_deref().map_or(0, size);

    let skip = spec.skip_invalid;
    let mut vector = read_table(&vector_path, vector_plan(&spec), skip, &mut |done, _| {
        progress(done, total)
    })?;
    negate(&mut vector.columns, &negated_columns(&spec));
    let vector_skipped = vector.skipped.clone();
    let mut vector = vector_stream(&spec, vector);
    let mut spec = spec;
    spec.date = session_date(&spec, &vector_path, &vector.time_s)?;
    let temperatures = TemperatureColumns::of(&spec, base_dir)?;
    let in_vector = vector
        .probes
        .iter_mut()
        .map(|p| p.temperature_c.take().unwrap_or_default())
        .collect();
    if let Some(per_probe) = temperatures.per_probe(&vector.time_s, in_vector)? {
        for (probe, t) in vector.probes.iter_mut().zip(per_probe) {
            probe.temperature_c = Some(t);
        }
    }
    // Units are converted once, here: everything downstream is nT (or counts, left as they are).
    let factor = spec.vector.units.unwrap_or_default().factor_to_nt();
    // × 1 changes no value, and the pass over every reading is not free at 10⁷ samples.
    if factor != 1.0 {
        for v in vector.probes.iter_mut().flat_map(|p| p.field_nt.iter_mut()) {
            *v = v.map(|x| x * factor);
        }
    }

    let mut reference_skipped = SkipReport::default();
    let reference = match (&spec.scalar, &scalar_path) {
        (Some(scalar), Some(path)) => {
            let plan = ColumnPlan {
                names: vec![scalar.time.clone(), scalar.field.clone()],
                roles: vec![ColumnRole::Time, ColumnRole::Positive],
            };
            let mut table = read_table(path, plan, skip, &mut |done, _| {
                progress(vector_size + done, total)
            })?;
            reference_skipped = std::mem::take(&mut table.skipped);
            let mut columns = table.columns.into_iter();
            let factor = scalar.units.unwrap_or_default().factor_to_nt();
            Some(ReferenceStream {
                time_s: columns.next().unwrap_or_default(),
                field_nt: columns
                    .next()
                    .unwrap_or_default()
                    .into_iter()
                    .map(|f| f * factor)
                    .collect(),
            })
        }
        _ => None,
    };
    progress(total, total);
    let session = Session {
        spec,
        base_dir: base_dir.to_path_buf(),
        vector,
        reference,
    };
    Ok((
        session,
        LoadReport {
            vector_skipped,
            reference_skipped,
        },
    ))
}

/// The session's date: the declared `date`, which must be a day the vector time stamps cover
/// when they are date-times; else the UTC day of their first one when they are; else none.
fn session_date(
    spec: &SessionSpec,
    vector_path: &Path,
    time_s: &[f64],
) -> Result<Option<SessionDate>> {
    let stamped = match (time_s.first(), time_s.last()) {
        (Some(&first), Some(&last)) if time_column_holds_dates(vector_path, &spec.vector.time) => {
            SessionDate::of_unix_seconds(first).zip(SessionDate::of_unix_seconds(last))
        }
        _ => None,
    };
    match (spec.date, stamped) {
        (Some(declared), Some((first, last))) if !(first..=last).contains(&declared) => {
            let span = if first == last {
                format!("on {first}")
            } else {
                format!("from {first} to {last}")
            };
            Err(SessionError::InvalidSpec {
                file: vector_path.to_path_buf(),
                message: format!(
                    "date {declared}, but column '{}' runs {span} (UTC): correct date or remove it",
                    spec.vector.time
                ),
            })
        }
        (Some(declared), _) => Ok(Some(declared)),
        (None, stamped) => Ok(stamped.map(|(first, _)| first)),
    }
}

/// The directory a session file's paths are relative to.
pub(crate) fn spec_dir(spec_path: &Path) -> PathBuf {
    spec_path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// The vector file's columns: time, then x, y, z of each sensor in order, then each sensor's
/// temperature when the vector file holds them (no separate `temperatures` file).
pub(crate) fn vector_plan(spec: &SessionSpec) -> ColumnPlan {
    let mut names = vec![spec.vector.time.clone()];
    let mut roles = vec![ColumnRole::Time];
    for sensor in &spec.sensors {
        names.extend([&sensor.x, &sensor.y, &sensor.z].map(|c| column_name(c).0.to_owned()));
        roles.extend([ColumnRole::Reading; 3]);
    }
    for column in vector_temperature_columns(spec) {
        names.push(column.to_owned());
        roles.push(ColumnRole::Temperature);
    }
    ColumnPlan { names, roles }
}

/// The sensors' temperature columns that are in the vector file (none when a `temperatures`
/// file holds them, or when any sensor has none: refused by [`check_spec`]).
pub(crate) fn vector_temperature_columns(spec: &SessionSpec) -> Vec<&str> {
    if spec.temperatures.is_some() {
        return Vec::new();
    }
    spec.sensors
        .iter()
        .map(|s| s.temperature.as_deref())
        .collect::<Option<Vec<_>>>()
        .unwrap_or_default()
}

/// A sensor column written `-name` is the column `name` negated: an axis wired inverted is fixed
/// in the session description, not in the data.
pub(crate) fn column_name(spec_column: &str) -> (&str, bool) {
    match spec_column.strip_prefix('-') {
        Some(name) if !name.is_empty() => (name, true),
        _ => (spec_column, false),
    }
}

/// Indices, in the [`vector_plan`] layout, of the columns to negate.
pub(crate) fn negated_columns(spec: &SessionSpec) -> Vec<usize> {
    spec.sensors
        .iter()
        .flat_map(|s| [&s.x, &s.y, &s.z])
        .enumerate()
        .filter(|(_, c)| column_name(c).1)
        .map(|(i, _)| 1 + i)
        .collect()
}

/// Negates the columns `which` (from [`negated_columns`]).
pub(crate) fn negate(columns: &mut [Vec<f64>], which: &[usize]) {
    for &i in which {
        if let Some(column) = columns.get_mut(i) {
            column.iter_mut().for_each(|v| *v = -*v);
        }
    }
}

/// Columns laid out as by [`vector_plan`] into per-probe triples.
pub(crate) fn probe_triples(columns: &[Vec<f64>], probe: usize) -> Vec<[f64; 3]> {
    let component = |k: usize| {
        columns
            .get(1 + 3 * probe + k)
            .map_or(&[][..], Vec::as_slice)
    };
    let (x, y, z) = (component(0), component(1), component(2));
    x.iter()
        .zip(y)
        .zip(z)
        .map(|((&x, &y), &z)| [x, y, z])
        .collect()
}

fn vector_stream(spec: &SessionSpec, table: Table) -> VectorStream {
    // Each probe's three columns are dropped as soon as its triples are built, so the columns
    // and the triples are not held in full at the same time.
    let mut columns = table.columns.into_iter();
    let time_s = columns.next().unwrap_or_default();
    let probes = spec
        .sensors
        .iter()
        .map(|sensor| {
            let (x, y, z) = (
                columns.next().unwrap_or_default(),
                columns.next().unwrap_or_default(),
                columns.next().unwrap_or_default(),
            );
            ProbeStream {
                name: sensor.name.clone(),
                position_m: sensor.position,
                field_nt: x
                    .iter()
                    .zip(&y)
                    .zip(&z)
                    .map(|((&x, &y), &z)| [x, y, z])
                    .collect(),
                temperature_c: None,
            }
        })
        .collect::<Vec<_>>();
    // The vector file's temperature columns follow the components, one per probe in order.
    let mut probes = probes;
    for (probe, column) in probes.iter_mut().zip(columns) {
        probe.temperature_c = Some(column);
    }
    VectorStream { time_s, probes }
}

/// Parses and checks a session description (RON).
pub fn read_spec(spec_path: &Path) -> Result<SessionSpec> {
    let file = spec_path.to_path_buf();
    let metadata = crate::read::regular_file_metadata(spec_path).map_err(|e| match e {
        SessionError::IsDirectory { file } => SessionError::InvalidSpec {
            file,
            message: "is a directory; give the session description (a .ron file, docs/formats.md)"
                .into(),
        },
        other => other,
    })?;
    if metadata.len() > MAX_SPEC_BYTES {
        return Err(SessionError::InvalidSpec {
            file,
            message: format!(
                "{} bytes is too large for a session description; is this a data file?",
                metadata.len()
            ),
        });
    }
    let bytes = std::fs::read(spec_path).map_err(|source| SessionError::Unreadable {
        file: file.clone(),
        source,
    })?;
    let spec = parse_spec(spec_path, &bytes)?;
    check_spec(&spec, spec_path)?;
    Ok(spec)
}

/// Parses and checks a session description held in memory (RON text, as in a file): `origin`
/// names it in errors. Its paths are relative to whatever directory the caller loads it from
/// ([`load_session_from_spec`]).
pub fn spec_from_str(text: &str, origin: &Path) -> Result<SessionSpec> {
    let spec = parse_spec(origin, text.as_bytes())?;
    check_spec(&spec, origin)?;
    Ok(spec)
}

/// RON bytes to a description, errors carrying the line and column.
pub(crate) fn parse_spec(spec_path: &Path, bytes: &[u8]) -> Result<SessionSpec> {
    let file = spec_path.to_path_buf();
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = 1 + bytes
            .get(..e.valid_up_to())
            .unwrap_or_default()
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        SessionError::NotText {
            file: file.clone(),
            at: crate::error::Place::Line(line as u64),
        }
    })?;
    // Editors on some systems start UTF-8 files with a byte-order mark; it is not part of the RON.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text.trim().is_empty() {
        return Err(SessionError::InvalidSpec {
            file,
            message: "the session description is empty; docs/formats.md shows the minimal form"
                .into(),
        });
    }
    // Implicit `Some`: `scalar: (…)` as in the documented minimal form (`Some((…))` also works).
    let options =
        ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    options.from_str::<SessionSpec>(text).map_err(|e| {
        let (line, col) = (e.span.start.line, e.span.start.col);
        match e.code {
            ron::Error::MissingStructField { field, outer } => SessionError::SpecMissingField {
                file,
                line,
                col,
                field: field.to_owned(),
                within: outer.map(|o| section_words(&o, SESSION_SECTIONS)),
            },
            code => SessionError::Ron {
                file,
                line,
                col,
                message: ron_error_words(&code, SESSION_SECTIONS),
            },
        }
    })
}

/// What serde cannot check: sensors present and uniquely named, no column used twice, finite
/// positions, a known reference sensor. `origin` names the description in messages.
pub(crate) fn check_spec(spec: &SessionSpec, origin: &Path) -> Result<()> {
    let invalid = |message: String| SessionError::InvalidSpec {
        file: origin.to_path_buf(),
        message,
    };
    if spec.sensors.is_empty() {
        return Err(invalid(
            "no sensors; list at least one as (name: …, x: …, y: …, z: …)".to_owned(),
        ));
    }
    if spec.vector.path.is_empty() {
        return Err(invalid(
            "vector.path is empty; name the vector logger's file".to_owned(),
        ));
    }
    let mut roles: Vec<(&str, String)> =
        vec![(spec.vector.time.as_str(), "the vector time".to_owned())];
    for (i, sensor) in spec.sensors.iter().enumerate() {
        if sensor.name.trim().is_empty() {
            return Err(invalid(format!("sensor {} has an empty name", i + 1)));
        }
        if spec.sensors.iter().take(i).any(|s| s.name == sensor.name) {
            return Err(invalid(format!(
                "two sensors are named '{}'; give each its own name",
                sensor.name
            )));
        }
        if sensor.position.iter().any(|p| !p.is_finite()) {
            return Err(invalid(format!(
                "sensor '{}': position {:?} is not finite (metres)",
                sensor.name, sensor.position
            )));
        }
        for (axis, column) in [("x", &sensor.x), ("y", &sensor.y), ("z", &sensor.z)] {
            roles.push((
                column_name(column).0,
                format!("sensor {} {axis}", sensor.name),
            ));
        }
    }
    check_temperature_spec(spec).map_err(invalid)?;
    for (sensor, column) in spec.sensors.iter().zip(vector_temperature_columns(spec)) {
        roles.push((column, format!("sensor {} temperature", sensor.name)));
    }
    if let Some(scalar) = &spec.scalar {
        if scalar.path.is_empty() {
            return Err(invalid(
                "scalar.path is empty; name the scalar reference's file".to_owned(),
            ));
        }
        if scalar.time == scalar.field {
            return Err(SessionError::DuplicateColumn {
                file: origin.to_path_buf(),
                column: scalar.time.clone(),
                first: "the scalar time".to_owned(),
                second: "the scalar field".to_owned(),
            });
        }
    }
    for (i, (column, role)) in roles.iter().enumerate() {
        if let Some((_, first)) = roles.iter().take(i).find(|(c, _)| c == column) {
            return Err(SessionError::DuplicateColumn {
                file: origin.to_path_buf(),
                column: (*column).to_owned(),
                first: first.clone(),
                second: role.clone(),
            });
        }
    }
    if let Some(reference) = &spec.reference_sensor
        && !spec.sensors.iter().any(|s| &s.name == reference)
    {
        let names: Vec<String> = spec
            .sensors
            .iter()
            .map(|s| format!("'{}'", s.name))
            .collect();
        return Err(invalid(format!(
            "reference_sensor '{reference}' is not a sensor; the sensors are {}",
            names.join(", ")
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"(
    vector: (path: "fluxgates.csv", time: "t"),
    scalar: (path: "scalar.csv", time: "t", field: "F"),
    sensors: [
        (name: "P1", x: "p1_x", y: "p1_y", z: "p1_z", position: (0.0, 0.0, 0.0)),
        (name: "P2", x: "p2_x", y: "p2_y", z: "p2_z", position: (0.5, 0.0, 0.0)),
    ],
)"#;

    fn parse(text: &str) -> Result<SessionSpec> {
        spec_from_str(text, Path::new("s.ron"))
    }

    #[test]
    fn minimal_form_parses() {
        let spec = parse(MINIMAL).unwrap();
        assert_eq!(spec.sensors.len(), 2);
        assert_eq!(
            vector_plan(&spec).names,
            ["t", "p1_x", "p1_y", "p1_z", "p2_x", "p2_y", "p2_z"]
        );
        let explicit = parse(&MINIMAL.replace(
            "scalar: (path: \"scalar.csv\", time: \"t\", field: \"F\")",
            "scalar: Some((path: \"scalar.csv\", time: \"t\", field: \"F\"))",
        ))
        .unwrap();
        assert_eq!(explicit, spec);
        assert_eq!(spec.timing, fluxcal_prep::TimingSpec::default());
    }

    #[test]
    fn a_column_used_twice_is_refused() {
        let e = parse(&MINIMAL.replace("p2_y", "p1_x")).unwrap_err();
        assert!(
            matches!(&e, SessionError::DuplicateColumn { column, .. } if column == "p1_x"),
            "{e}"
        );
        assert!(
            e.to_string().contains("sensor P1 x") && e.to_string().contains("sensor P2 y"),
            "{e}"
        );
        let e = parse(&MINIMAL.replace("p1_z", "t")).unwrap_err();
        assert!(e.to_string().contains("the vector time"), "{e}");
    }

    #[test]
    fn ron_errors_carry_line_and_column() {
        let e = parse(&MINIMAL.replace("position: (0.5", "position: (0.5 0.1")).unwrap_err();
        assert!(matches!(e, SessionError::Ron { line: 6, .. }), "{e:?}");
        let e = parse(&MINIMAL.replace(", time: \"t\", field", ", field")).unwrap_err();
        assert!(
            matches!(&e, SessionError::SpecMissingField { field, .. } if field == "time"),
            "{e:?}"
        );
        assert!(e.to_string().starts_with("s.ron:3:"), "{e}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]

        /// Any bytes, or the minimal form with a piece replaced: a description or an error, never
        /// a panic.
        #[test]
        fn any_description_never_panics(
            bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..200),
            start in 0..MINIMAL.len(),
            len in 0usize..10,
            piece in "[(),:\\[\\]\"a-z0-9. -]{0,6}",
        ) {
            let _ = parse(&String::from_utf8_lossy(&bytes));
            let _ = parse_spec(Path::new("s.ron"), &bytes);
            let end = (start + len).min(MINIMAL.len());
            let text = format!("{}{}{}", &MINIMAL[..start], piece, &MINIMAL[end..]);
            if let Err(e) = parse(&text) {
                proptest::prop_assert!(e.to_string().contains("s.ron"), "{}", e);
            }
        }
    }

    #[test]
    fn nonsense_specs_are_refused() {
        assert!(matches!(parse(""), Err(SessionError::InvalidSpec { .. })));
        // A byte-order mark is skipped.
        assert!(parse(&format!("\u{feff}{MINIMAL}")).is_ok());
        assert!(matches!(
            parse(&MINIMAL.replace("\"P2\"", "\"P1\"")),
            Err(SessionError::InvalidSpec { .. })
        ));
        let no_sensors = "(vector: (path: \"v.csv\", time: \"t\"), sensors: [])";
        assert!(matches!(
            parse(no_sensors),
            Err(SessionError::InvalidSpec { .. })
        ));
        let e = parse_spec(Path::new("s.ron"), b"(\xff\xfe)").unwrap_err();
        assert!(matches!(e, SessionError::NotText { .. }));
    }
}
