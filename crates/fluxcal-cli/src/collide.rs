//! Outputs that would land on each other: `calibrate --out r/cal.json --report r/cal.json` would
//! run the whole calibration, then fail. Two outputs are compared by what they name (absolute,
//! `.` and `..` resolved, links of the part that exists followed), before any work.

use std::path::{Component, Path, PathBuf};

use anyhow::{Result, bail};

/// Where `path` lands: absolute, its deepest existing ancestor canonicalized (links followed),
/// the rest with `.` and `..` resolved by name.
pub fn identity(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut lexical = PathBuf::new();
    for component in absolute.components() {
        match component {
            Component::CurDir => {}
            Component::ParentDir => {
                lexical.pop();
            }
            other => lexical.push(other),
        }
    }
    let mut existing = lexical.as_path();
    let mut rest = Vec::new();
    while !existing.exists() {
        let (Some(parent), Some(name)) = (existing.parent(), existing.file_name()) else {
            return lexical;
        };
        rest.push(name.to_os_string());
        existing = parent;
    }
    let mut out = existing
        .canonicalize()
        .unwrap_or_else(|_| existing.to_path_buf());
    out.extend(rest.iter().rev());
    out
}

/// Refuses two outputs (`flag`, path) that name the same place, before any work.
pub fn refuse_same_outputs(outputs: &[(&str, &Path)]) -> Result<()> {
    for (i, (flag_a, a)) in outputs.iter().enumerate() {
        for (flag_b, b) in &outputs[i + 1..] {
            if identity(a) == identity(b) {
                bail!(
                    "{flag_a} {} and {flag_b} {} name the same place; give each its own name",
                    a.display(),
                    b.display()
                );
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_place_under_two_spellings_is_one() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("r/cal.json");
        let b = dir.path().join("r/./x/../cal.json");
        assert_eq!(identity(&a), identity(&b));
        assert!(refuse_same_outputs(&[("--out", &a), ("--report", &b)]).is_err());
        let c = dir.path().join("r/other.json");
        assert!(refuse_same_outputs(&[("--out", &a), ("--report", &c)]).is_ok());
    }
}
