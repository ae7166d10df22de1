//! `fluxcal compare OLD.json NEW.json [--json CHANGES.json]`: what changed between two
//! calibrations of the same probes (numbers in `fluxcal::calfile::compare`; this prints them).

use crate::terminal::say;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::Args;
use fluxcal::calfile::CalibrationFile;
use fluxcal::calfile::compare::{Comparison, ParameterChange, compare};

use crate::output;

/// Arguments of `fluxcal compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The older calibration (.json or .ron).
    pub old: PathBuf,
    /// The newer calibration (.json or .ron).
    pub new: PathBuf,
    /// Also write the comparison as JSON, for scripts (.json).
    #[arg(long, value_name = "CHANGES.json")]
    pub json: Option<PathBuf>,
    /// Overwrite an existing --json file.
    #[arg(long)]
    pub force: bool,
}

/// Runs `fluxcal compare`.
pub fn run(args: &CompareArgs) -> Result<()> {
    if let Some(path) = &args.json {
        output::check_output(path, args.force)?;
        if !path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            bail!("{}: the comparison is JSON; name it *.json", path.display());
        }
        output::refuse_input("--json", path, &[args.old.clone(), args.new.clone()])?;
        output::check_writable("--json", path)?;
    }
    let old = CalibrationFile::load(&args.old)?;
    let new = CalibrationFile::load(&args.new)?;
    let comparison = compare(&old, &args.old, &new, &args.new)?;
    print_comparison(&comparison, &args.old, &args.new);
    let Some(path) = &args.json else {
        return crate::terminal::printed();
    };
    let json = serde_json::to_string_pretty(&comparison)? + "\n";
    let _graceful = crate::interrupt::Graceful::new();
    let staged = output::stage_file(path, json.as_bytes())?;
    say!("wrote {}", path.display());
    output::commit_files(vec![(staged, path.as_path())], args.force)
}

fn print_comparison(c: &Comparison, old: &Path, new: &Path) {
    let dated = |path: &Path, date: Option<fluxcal::model::SessionDate>| match date {
        Some(d) => format!("{} (session {d})", path.display()),
        None => format!("{} (no session_date)", path.display()),
    };
    let span = match c.days {
        Some(0) => ": the same day, no change per day".to_owned(),
        Some(d) => format!(": {d} days apart"),
        None => ": no change per day without both dates".to_owned(),
    };
    say!(
        "comparing {} with {}{span}",
        dated(old, c.old_session_date),
        dated(new, c.new_session_date)
    );
    say!(
        "a change Δ = new − old is significant when |Δ| > {} σ, σ = √(σ_old² + σ_new²) from the \
         two files' standard errors",
        c.significant_sigmas
    );
    for probe in &c.probes {
        say!("");
        say!("{} ({} → {})", probe.name, probe.old_model, probe.new_model);
        say!(
            "  {:<4} {:>16} {:>16} {:>16} {:>14} {:>7}  {:<12} {}",
            "",
            "old",
            "new",
            "Δ",
            "σ(Δ)",
            "|Δ|/σ",
            "significant",
            "Δ per day"
        );
        for change in &probe.parameters {
            say!("  {}", row(change));
        }
        for (which, names) in [("old", &probe.only_in_old), ("new", &probe.only_in_new)] {
            if !names.is_empty() {
                say!("  only in the {which} file: {}", names.join(", "));
            }
        }
    }
    for (path, names) in [(old, &c.only_in_old), (new, &c.only_in_new)] {
        if !names.is_empty() {
            say!("");
            say!("probes only in {}: {}", path.display(), names.join(", "));
        }
    }
    say!("");
    let compared: usize = c.probes.iter().map(|p| p.parameters.len()).sum();
    let significant: Vec<String> = c
        .significant()
        .map(|(probe, change)| {
            let (unit, factor) = shown_unit(&change.unit);
            format!(
                "{} {} {:+.3} {unit} ({:.1} σ)",
                probe.name,
                change.name,
                change.change * factor,
                change.sigmas().unwrap_or(f64::INFINITY)
            )
        })
        .collect();
    if significant.is_empty() {
        say!("no significant change ({compared} parameters compared)");
    } else {
        say!(
            "{} of {compared} changes significant: {}",
            significant.len(),
            significant.join("; ")
        );
    }
}

/// One parameter's line of the table: values in the file's unit, changes in the unit shown.
fn row(c: &ParameterChange) -> String {
    let (unit, factor) = shown_unit(&c.unit);
    let value = |v: f64| match c.unit.as_str() {
        "" => format!("{v:.7}"),
        "rad" => format!("{v:.8} rad"),
        "nT" => format!("{v:.3} nT"),
        u => format!("{v:.4e} {u}"),
    };
    let sigma = c
        .sigma
        .map_or("no σ".to_owned(), |s| format!("{:.3} {unit}", s * factor));
    let ratio = c.sigmas().map_or("—".to_owned(), |r| format!("{r:.1}"));
    let verdict = match (c.significant, c.old_sigma, c.new_sigma) {
        (Some(true), ..) => "yes",
        (Some(false), ..) => "no",
        (None, None, _) => "old has no σ",
        (None, _, _) => "new has no σ",
    };
    let per_day = match (c.change_per_day, c.sigma_per_day) {
        (Some(d), Some(s)) => format!("{:+.4} ± {:.4} {unit}/day", d * factor, s * factor),
        (Some(d), None) => format!("{:+.4} {unit}/day", d * factor),
        _ => "—".to_owned(),
    };
    format!(
        "{:<4} {:>16} {:>16} {:>16} {:>14} {ratio:>7}  {verdict:<12} {per_day}",
        c.name,
        value(c.old),
        value(c.new),
        format!("{:+.3} {unit}", c.change * factor),
        sigma,
    )
}

/// The unit a change is shown in, and its factor from the file's unit: scale factors and
/// angles are small, so in ppm and µrad.
fn shown_unit(unit: &str) -> (&str, f64) {
    match unit {
        "" => ("ppm", 1e6),
        "rad" => ("µrad", 1e6),
        "1/°C" => ("ppm/°C", 1e6),
        "rad/°C" => ("µrad/°C", 1e6),
        other => (other, 1.0),
    }
}
