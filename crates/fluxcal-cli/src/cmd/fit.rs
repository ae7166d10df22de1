//! `fluxcal fit FILE --out CAL.json`: one probe from paired samples.

use crate::terminal::{say, tell};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::builder::ArgPredicate;
use clap::{Args, ValueEnum};
use fluxcal::model::{PLAUSIBLE_FIELD_NT, Units};
use fluxcal::paired::ReferenceOrigin;
use fluxcal::read::{PairedColumns, read_paired_in};
use fluxcal::solve::{
    FitOptions, ModelKind, Reference, Samples, SolveError, ThermalFit, ThermalOptions, fit_thermal,
};

use crate::output;

/// The unit of the file's field values.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum UnitsArg {
    /// Nanotesla.
    #[value(name = "nT")]
    NanoTesla,
    /// Microtesla (× 1000 to nT).
    #[value(name = "uT")]
    MicroTesla,
    /// Gauss (× 100 000 to nT).
    #[value(name = "G")]
    Gauss,
    /// Raw ADC counts: fitted as they are; the calibration file says `counts`.
    #[value(name = "counts")]
    Counts,
}

impl From<UnitsArg> for Units {
    fn from(u: UnitsArg) -> Self {
        match u {
            UnitsArg::NanoTesla => Units::NanoTesla,
            UnitsArg::MicroTesla => Units::MicroTesla,
            UnitsArg::Gauss => Units::Gauss,
            UnitsArg::Counts => Units::Counts,
        }
    }
}

/// Arguments of `fluxcal fit`.
#[derive(Args, Debug)]
pub struct FitArgs {
    /// Paired samples: CSV (or Parquet, XYZ), one row per sample.
    #[arg(default_value_if("list_solvers", ArgPredicate::IsPresent, "-"))]
    pub file: PathBuf,
    /// Where to write the calibration (.json or .ron).
    #[arg(long, default_value_if("list_solvers", ArgPredicate::IsPresent, "-"))]
    pub out: PathBuf,
    /// Column of the x component.
    #[arg(long, default_value = "x")]
    pub x: String,
    /// Column of the y component.
    #[arg(long, default_value = "y")]
    pub y: String,
    /// Column of the z component.
    #[arg(long, default_value = "z")]
    pub z: String,
    /// Column of the scalar reference (total field).
    #[arg(long, default_value = "F", conflicts_with = "field")]
    pub reference: String,
    /// Known constant total field instead of a reference column, in the file's units (--units).
    #[arg(long, value_name = "FIELD", allow_negative_numbers = true)]
    pub field: Option<f64>,
    /// Units of the file's columns and of --field (default nT); converted to nT as they are read.
    /// Without it, a field outside 1 000–100 000 nT stops the run, naming the unit it looks like.
    #[arg(long, value_enum, ignore_case = true)]
    pub units: Option<UnitsArg>,
    /// Column of the probe's temperature, °C: fits the temperature terms too (the default when
    /// the temperatures determine them; --model full forces nine parameters).
    #[arg(long, value_name = "COLUMN")]
    pub temperature: Option<String>,
    /// Name of the sensor in the calibration file (default: the file stem).
    #[arg(long)]
    pub name: Option<String>,
    /// Drop malformed rows (and report them) instead of stopping at the first.
    #[arg(long)]
    pub skip_invalid: bool,
    #[command(flatten)]
    pub solver: output::SolverArgs,
    /// Calibration method (`--list-solvers` names them); the default is fluxcal's Gauss-Newton fit.
    #[arg(long = "solver", value_name = "NAME", default_value = fluxcal::solve::solver::DEFAULT_SOLVER)]
    pub method: String,
    /// Print the calibration methods --solver takes, and exit.
    #[arg(long, exclusive = true)]
    pub list_solvers: bool,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// Runs `fluxcal fit`.
pub fn run(args: &FitArgs) -> Result<()> {
    if args.list_solvers {
        crate::cmd::solvers::list();
        return Ok(());
    }
    crate::cmd::solvers::check(&args.method, &args.solver)?;
    output::check_calibration_output(&args.out, args.force)?;
    output::refuse_input("--out", &args.out, std::slice::from_ref(&args.file))?;
    output::check_writable("--out", &args.out)?;
    if args.file.is_dir() {
        bail!(
            "{} is a directory; give a CSV, Parquet or XYZ file of paired samples",
            args.file.display()
        );
    }
    if let Some(f) = args.field
        && !(f.is_finite() && f > 0.0 && f <= fluxcal::model::MAX_READING_NT)
    {
        // As typed for everyday values (-50000), in exponent form for huge ones (1e300).
        let shown = if f.abs() < 1e7 {
            f.to_string()
        } else {
            format!("{f:e}")
        };
        bail!("--field {shown}: the total field must be a positive number of nT, at most 1e12");
    }
    if args.name.as_deref().is_some_and(|n| n.trim().is_empty()) {
        bail!(
            "--name: give the sensor a non-empty name (it identifies the sensor in the calibration file)"
        );
    }
    let units = args.units.map(Units::from);
    let columns = PairedColumns {
        x: args.x.clone(),
        y: args.y.clone(),
        z: args.z.clone(),
        reference: args.field.is_none().then(|| args.reference.clone()),
        temperature: args.temperature.clone(),
    };
    let table = crate::progress::spin("reading", || {
        read_paired_in(
            &args.file,
            &columns,
            args.skip_invalid,
            units.unwrap_or_default(),
        )
    })?;
    output::report_skipped(&table.skipped);
    let factor = units.unwrap_or_default().factor_to_nt();
    let reference = match (&table.reference_nt, args.field) {
        (_, Some(f)) => Reference::Constant(f * factor),
        (Some(r), None) => {
            let reference = fluxcal::column_reference(r);
            // A constant column is one known field, and is fitted as such (docs/mems.md).
            if let Reference::Constant(c) = reference {
                say!(
                    "reference column {} is constant ({c} {}): fitting with one known field magnitude",
                    args.reference,
                    units.unwrap_or_default()
                );
            }
            reference
        }
        (None, None) => bail!(
            "{}: no reference column; give --reference NAME or --field VALUE",
            args.file.display()
        ),
    };
    if units.is_none() {
        check_units(&args.file, &reference, args.field.is_some())?;
    }
    let samples = Samples {
        vector_nt: &table.vector_nt,
        reference,
        cluster: None,
        temperature_c: table.temperature_c.as_deref(),
    };
    let asked = args.solver.options()?;
    // The thermal kinds start from the nine-parameter fit.
    let kind = asked.get().model;
    if kind.is_thermal() && args.temperature.is_none() {
        bail!(
            "--model {} needs the probe's temperature: give --temperature COLUMN (°C), or fit with --model full",
            kind.flag_name()
        );
    }
    let options = FitOptions {
        model: if kind.is_thermal() {
            ModelKind::Full
        } else {
            kind
        },
        ..*asked.get()
    }
    .check()?;
    let name = args.name.clone().unwrap_or_else(|| stem(&args.file));
    let paired = crate::progress::spin("fitting", || {
        crate::cmd::solvers::fit_paired(
            &args.method,
            &name,
            [&args.x, &args.y, &args.z],
            &samples,
            &options,
            units,
        )
    })
    .with_context(|| format!("{}", args.file.display()))?;
    if let Some(correlation) = paired.correlation {
        say!("{correlation}");
        if let Some(doubt) = correlation.doubt() {
            tell!("warning: {doubt}");
        }
    }
    let result = paired.fit;
    let field_unit = if units == Some(Units::Counts) {
        "counts"
    } else {
        "nT"
    };
    output::print_fit(&name, &result, field_unit);
    let thermal_kind = match (args.solver.model, &args.temperature) {
        (_, None) => None,
        (None, Some(_)) => Some(ModelKind::Thermal),
        (Some(_), Some(_)) => kind.is_thermal().then_some(kind),
    };
    let thermal = match thermal_kind {
        None => None,
        Some(thermal_kind) => {
            let thermal_options = ThermalOptions {
                kind: thermal_kind,
                t0_c: None,
                fit: *options.get(),
            };
            match fit_thermal(&samples, &thermal_options) {
                Ok(t) => Some(t),
                // The default falls back to nine parameters, saying why.
                Err(SolveError::ThermalUndetermined { reason }) if args.solver.model.is_none() => {
                    tell!("warning: nine parameters fitted: {reason}");
                    None
                }
                Err(e) => {
                    return Err(anyhow::Error::from(e).context(args.file.display().to_string()));
                }
            }
        }
    };
    let file = match &thermal {
        Some(t) => {
            print_thermal_fit(t, field_unit);
            fluxcal::thermal_paired_calibration(name, t, options.get(), units)
        }
        None => fluxcal::paired_calibration(name, &result, options.get(), units),
    };
    let text = file.to_text(fluxcal::calfile::Format::from_path(&args.out)?)?;
    let _graceful = crate::interrupt::Graceful::new();
    let tmp = output::stage_file(&args.out, text.as_bytes())?;
    say!("wrote {}", args.out.display());
    output::commit_files(vec![(tmp, args.out.as_path())], args.force)
}

/// Stops a run whose undeclared units are not nT: the reference field (its median, or the
/// `--field` value) outside 1 000–100 000 nT names the unit it looks like.
fn check_units(file: &Path, reference: &Reference, from_flag: bool) -> Result<()> {
    let Some(guess) = fluxcal::guess_reference_units(reference, from_flag) else {
        return Ok(());
    };
    let what = match guess.origin {
        ReferenceOrigin::Field => "--field",
        ReferenceOrigin::ConstantColumn => "the reference column",
        ReferenceOrigin::ColumnMedian => "the reference column's median",
    };
    let (lo, hi) = PLAUSIBLE_FIELD_NT;
    bail!(
        "{}: {what} {:.4} is outside {lo}–{hi} nT; it looks like {}: add --units {} (or --units nT if it is)",
        file.display(),
        guess.value,
        guess.looks_like_words(),
        guess.looks_like
    )
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sensor".into())
}

/// The temperature terms of a thermal fit, with σ, and its residual.
fn print_thermal_fit(fit: &ThermalFit, u: &str) {
    let [lo, hi] = fit.gate.span_c;
    say!(
        "  --model {}: T0 {:.2} °C, samples at {lo:.1}–{hi:.1} °C; the nine above are the start",
        fit.kind.flag_name(),
        fit.model.t0_c
    );
    let p = fit.model.to_params(fit.kind);
    for (j, parameter) in fit.kind.parameters().iter().enumerate() {
        say!(
            "  {:<4} {:>16.9e} {:>12.3e}  {}",
            parameter.name,
            p[j],
            fit.std_error[j],
            parameter.unit.replace("nT", u)
        );
    }
    say!(
        "  after (thermal): rms {:.4} {u}, max {:.4} {u}; residual σ {:.4} {u}",
        fit.after.rms_nt,
        fit.after.max_nt,
        fit.sigma_nt
    );
}
