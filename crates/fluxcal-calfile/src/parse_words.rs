//! Parser errors of the RON and JSON files a user writes (session descriptions, lab
//! configurations, calibration files) in the user's words: the field names of the file and
//! what to write, never the Rust types the file is read into.
//!
//! A caller names its types' places in the file with `sections`, pairs of a type name and the
//! words for it (`("TimingSpec", "timing")`); a type not listed is "this group".

/// What the RON parser found wrong, in the file's words (no type names).
pub fn ron_error_words(code: &ron::Error, sections: &[(&str, &str)]) -> String {
    use ron::Error as E;
    let section = |outer: &Option<String>| match outer.as_deref() {
        Some(name) => format!(" in {}", section_words(name, sections)),
        None => String::new(),
    };
    match code {
        E::NoSuchStructField {
            expected,
            found,
            outer,
        } => format!(
            "unknown field '{found}'{}{}",
            section(outer),
            known(expected)
        ),
        E::MissingStructField { field, outer } => {
            format!("missing field '{field}'{}", section(outer))
        }
        E::DuplicateStructField { field, outer } => {
            format!("field '{field}' given twice{}", section(outer))
        }
        E::NoSuchEnumVariant {
            expected,
            found,
            outer,
        } => format!(
            "unknown value '{found}'{}{}",
            section(outer),
            known(expected)
        ),
        E::ExpectedDifferentStructName { found, .. } => {
            format!("unexpected name '{found}' before '(': write the group as ( … ) without a name")
        }
        E::ExpectedNamedStructLike(_) | E::ExpectedStructLike => {
            "expected '(' opening a group of fields".into()
        }
        E::ExpectedStructName(_) => "expected a group of fields in ( … )".into(),
        E::InvalidValueForType { expected, found } => format!(
            "expected {} but found {found}",
            expected_words(expected, sections)
        ),
        E::ExpectedDifferentLength { expected, found } => format!(
            "expected {} but found {found} value{}",
            expected_words(expected, sections),
            if *found == 1 { "" } else { "s" }
        ),
        E::Message(message) => serde_words(message, sections),
        E::ExpectedFloat => "expected a number".into(),
        E::ExpectedInteger => "expected a whole number".into(),
        E::ExpectedBoolean => "expected true or false".into(),
        E::ExpectedString => "expected a string in double quotes".into(),
        // Most often a quoted value where a name belongs: `units: "uT"` for `units: uT`.
        E::ExpectedIdentifier => {
            "expected a name: values such as uT, nT, mems or Plateaus are written without quotes"
                .into()
        }
        E::ExpectedOption => "expected a value, Some( … ) or None".into(),
        E::Eof => "the file ends early: a closing bracket is missing".into(),
        E::ExceededRecursionLimit => "the groups are nested too deeply".into(),
        other => lower_first(&other.to_string()),
    }
}

/// A serde message (JSON parser, or a custom message through RON) without type names:
/// `expected struct X` and `enum X` become the section's words, `f64` "a number" and so on.
pub fn serde_words(message: &str, sections: &[(&str, &str)]) -> String {
    let mut out = Vec::new();
    let mut words = message.split(' ').peekable();
    while let Some(word) = words.next() {
        match word {
            "struct" | "enum" => {
                if let Some(name) = words.next() {
                    let (name, tail) = split_trailing(name);
                    out.push(format!("{}{tail}", section_words(name, sections)));
                }
            }
            _ => {
                let (core, tail) = split_trailing(word);
                out.push(format!("{}{tail}", scalar_words(core).unwrap_or(core)));
            }
        }
    }
    out.join(" ")
}

/// `expected` of a serde type check in words.
fn expected_words(expected: &str, sections: &[(&str, &str)]) -> String {
    serde_words(expected, sections)
}

/// A Rust scalar type's name in words.
fn scalar_words(name: &str) -> Option<&'static str> {
    Some(match name {
        "f64" | "f32" => "a number",
        "u8" | "u16" | "u32" | "u64" | "usize" => "a whole number at least 0",
        "i8" | "i16" | "i32" | "i64" | "isize" => "a whole number",
        "bool" => "true or false",
        "option" => "a value, Some( … ) or None",
        _ => return None,
    })
}

/// A type's place in the file, or "this group" for a type the caller did not name.
pub fn section_words(name: &str, sections: &[(&str, &str)]) -> String {
    let name = name.trim_matches('`');
    sections
        .iter()
        .find(|(ty, _)| *ty == name)
        .map(|(_, words)| (*words).to_string())
        .unwrap_or_else(|| "this group".into())
}

/// A word and the punctuation after it (`"X,"` → `("X", ",")`).
fn split_trailing(word: &str) -> (&str, &str) {
    let end = word.trim_end_matches([',', '.', ';', ':', ')']).len();
    word.split_at(end)
}

fn lower_first(text: &str) -> String {
    let mut chars = text.chars();
    match chars.next() {
        Some(c) => c.to_lowercase().chain(chars).collect(),
        None => String::new(),
    }
}

/// The names a field or value may have: after the first line, ` (known: …)`, or on a line of
/// its own when they would make the first line long.
fn known(expected: &[&str]) -> String {
    let list = expected.join(", ");
    if list.len() > 60 {
        format!("\n  known: {list}")
    } else {
        format!(" (known: {list})")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SECTIONS: &[(&str, &str)] = &[("SessionSpec", "the session"), ("TimingSpec", "timing")];

    fn no_type_names(text: &str) {
        for word in text.split(|c: char| !c.is_alphanumeric()) {
            let camel = word.starts_with(|c: char| c.is_ascii_uppercase())
                && word.chars().skip(1).any(|c| c.is_ascii_uppercase());
            assert!(!camel, "{word} in {text}");
        }
        assert!(!text.contains("::"), "{text}");
    }

    #[test]
    fn field_errors_name_the_field_and_the_section() {
        let e = ron::Error::NoSuchStructField {
            expected: &["vector", "sensors"],
            found: "sensrs".into(),
            outer: Some("SessionSpec".into()),
        };
        let text = ron_error_words(&e, SECTIONS);
        assert_eq!(
            text,
            "unknown field 'sensrs' in the session (known: vector, sensors)"
        );
        let e = ron::Error::MissingStructField {
            field: "window_s",
            outer: Some("PlateauSpec".into()),
        };
        let text = ron_error_words(&e, SECTIONS);
        assert_eq!(text, "missing field 'window_s' in this group");
        no_type_names(&text);
    }

    #[test]
    fn type_checks_say_what_to_write() {
        let e = ron::Error::InvalidValueForType {
            expected: "struct TimingSpec".into(),
            found: "the string \"x\"".into(),
        };
        let text = ron_error_words(&e, SECTIONS);
        assert_eq!(text, "expected timing but found the string \"x\"");
        let text = serde_words(
            "invalid type: string \"a\", expected f64 at line 3 column 9",
            SECTIONS,
        );
        assert_eq!(
            text,
            "invalid type: string \"a\", expected a number at line 3 column 9"
        );
        let text = serde_words("invalid type: map, expected enum Model", SECTIONS);
        no_type_names(&text);
        no_type_names(&ron_error_words(&ron::Error::ExpectedFloat, SECTIONS));
        let text = ron_error_words(&ron::Error::ExpectedIdentifier, SECTIONS);
        assert!(text.contains("without quotes"), "{text}");
    }
}
