//! `CalibrationFile::from_text` on any text — garbage, or a valid file with a piece replaced —
//! returns a value or an error naming the file, never panics; whatever it accepts can be applied.

use std::path::Path;

use fluxcal_calfile::{CalibrationFile, Format};
use proptest::prelude::*;

const VALID_JSON: &str = r#"{
  "sensors": [
    {
      "name": "p1",
      "scale": [1.001, 0.999, 1.0],
      "theta": [0.01, -0.002, 0.003],
      "offset": [12.5, -3.0, 40.0],
      "std_error": { "scale": [1e-5, 1e-5, 1e-5], "theta": [1e-5, 1e-5, 1e-5], "offset": [0.1, 0.1, 0.1] },
      "correlation": [[1,0,0,0,0,0,0,0,0],[0,1,0,0,0,0,0,0,0],[0,0,1,0,0,0,0,0,0],[0,0,0,1,0,0,0,0,0],[0,0,0,0,1,0,0,0,0],[0,0,0,0,0,1,0,0,0],[0,0,0,0,0,0,1,0,0],[0,0,0,0,0,0,0,1,0],[0,0,0,0,0,0,0,0,1]],
      "residual": { "rms_nt": 0.1, "max_nt": 0.3 },
      "before": { "rms_nt": 100.0, "max_nt": 300.0 },
      "n_samples": 50,
      "model": "full",
      "alignment": [[1,0,0],[0,1,0],[0,0,1]]
    }
  ],
  "reference_sensor": "p1"
}"#;

/// Replacements that make numbers absurd or break the syntax.
fn piece() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("1e400".to_owned()),
        Just("-1e300".to_owned()),
        Just("NaN".to_owned()),
        Just("0".to_owned()),
        Just("[]".to_owned()),
        Just("null".to_owned()),
        Just("\"".to_owned()),
        Just("18446744073709551616".to_owned()),
        ".{0,8}",
    ]
}

fn check(text: &str, format: Format) {
    let path = Path::new("cal.json");
    match CalibrationFile::from_text(text, format, path) {
        Ok(file) => {
            for s in &file.sensors {
                let c = s
                    .correction()
                    .expect("a loaded entry's alignment is a rotation");
                let _ = c.apply(&[50_000.0, -1e300, f64::NAN]);
            }
        }
        Err(e) => assert!(e.to_string().contains("cal.json"), "{e}"),
    }
}

#[test]
fn the_valid_fixture_parses() {
    assert!(CalibrationFile::from_text(VALID_JSON, Format::Json, Path::new("c.json")).is_ok());
}

/// The correlation matrix is sized by the model: a full model's 9 × 9 (RON files write it as
/// tuples, and read back the same); another size is refused with both sizes and the names.
#[test]
fn the_correlation_follows_the_model() {
    let file = CalibrationFile::from_text(VALID_JSON, Format::Json, Path::new("c.json")).unwrap();
    let s = &file.sensors[0];
    assert_eq!(s.correlation.dim(), s.model.kind().count());
    let ron = file.to_text(Format::Ron).unwrap();
    assert!(ron.contains("correlation: ((1.0, 0.0,"), "{ron}");
    let back = CalibrationFile::from_text(&ron, Format::Ron, Path::new("c.ron")).unwrap();
    assert_eq!(back, file);

    let eight = "[[1,0,0,0,0,0,0,0],[0,1,0,0,0,0,0,0],[0,0,1,0,0,0,0,0],[0,0,0,1,0,0,0,0],\
                 [0,0,0,0,1,0,0,0],[0,0,0,0,0,1,0,0],[0,0,0,0,0,0,1,0],[0,0,0,0,0,0,0,1]]";
    let start = VALID_JSON.find("[[1,0").unwrap();
    let end = start + VALID_JSON[start..].find("]],").unwrap() + 2;
    let text = format!("{}{eight}{}", &VALID_JSON[..start], &VALID_JSON[end..]);
    let e = CalibrationFile::from_text(&text, Format::Json, Path::new("c.json"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("c.json") && e.contains("correlation is 8 × 8"),
        "{e}"
    );
    assert!(
        e.contains("9 × 9 (kx, ky, kz, θx, θy, θz, bx, by, bz)"),
        "{e}"
    );
    let ragged = text.replacen("[0,1,0,0,0,0,0,0]", "[0,1,0]", 1);
    assert!(CalibrationFile::from_text(&ragged, Format::Json, Path::new("c.json")).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn arbitrary_text_never_panics(text in ".{0,200}") {
        check(&text, Format::Json);
        check(&text, Format::Ron);
    }

    #[test]
    fn a_valid_file_with_a_piece_replaced_never_panics(
        start in 0..VALID_JSON.len(),
        len in 0usize..12,
        replacement in piece(),
    ) {
        let start = (0..=start).rev().find(|&i| VALID_JSON.is_char_boundary(i)).unwrap_or(0);
        let end = (start + len..=VALID_JSON.len())
            .find(|&i| VALID_JSON.is_char_boundary(i))
            .unwrap_or(VALID_JSON.len());
        let text = format!("{}{}{}", &VALID_JSON[..start], replacement, &VALID_JSON[end..]);
        check(&text, Format::Json);
    }
}
