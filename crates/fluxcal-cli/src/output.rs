//! What the subcommands share: solver options, output checks and the terminal tables.

use crate::terminal::{say, tell};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use fluxcal::prep::plural;
use fluxcal::solve::{
    CheckedFitOptions, Fit, FitOption, FitOptions, GnSolver, ModelKind, Robust, SensorProfile,
    SolveError,
};

/// Which parameters to estimate.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ModelArg {
    /// All nine: scale factors, non-orthogonality, offsets.
    Full,
    /// Offsets only (K = 1, θ = 0 held fixed): for data with too little attitude spread.
    Offsets,
    /// The nine at T0, and scale factors and offsets linear in the probe temperature (15).
    Thermal,
    /// As thermal, and the angles too (18).
    ThermalFull,
}

/// The class of sensor (sets the plausibility limits, docs/solver.md "Sensor profiles").
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SensorArg {
    /// Laboratory or survey fluxgate: offsets below the field, σ below 1 % of it.
    Fluxgate,
    /// MEMS or IMU magnetometer: offsets up to 20× the field, σ up to 5 % of it.
    Mems,
}

impl From<SensorArg> for SensorProfile {
    fn from(s: SensorArg) -> Self {
        match s {
            SensorArg::Fluxgate => SensorProfile::Fluxgate,
            SensorArg::Mems => SensorProfile::Mems,
        }
    }
}

/// Re-weighting of outliers.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum RobustArg {
    /// Plain least squares.
    None,
    /// Huber weights (IRLS).
    Huber,
}

/// The linear algebra of the Gauss-Newton step.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum GnArg {
    /// Normal equations accumulated in one pass (fast).
    Normal,
    /// Householder QR of the Jacobian (slower, for comparison).
    Qr,
}

/// The Huber threshold without --huber-k: 95 % efficiency for Gaussian residuals.
const DEFAULT_HUBER_K: f64 = 1.345;

/// Solver options shared by `fit` and `calibrate`.
#[derive(Args, Debug)]
pub struct SolverArgs {
    /// Parameters to estimate (default: thermal when the session gives the probes' temperatures
    /// and they determine it, else full).
    #[arg(long, value_enum)]
    pub model: Option<ModelArg>,
    /// Outlier handling.
    #[arg(long, value_enum, default_value = "none")]
    pub robust: RobustArg,
    /// Huber threshold in units of the robust residual scale (with --robust huber; default 1.345).
    #[arg(long, allow_negative_numbers = true)]
    pub huber_k: Option<f64>,
    /// Stop after the linear (quadric) step; no Gauss-Newton refinement.
    #[arg(long)]
    pub linear_only: bool,
    /// Most Gauss-Newton iterations.
    #[arg(long, default_value_t = 50)]
    pub max_iterations: usize,
    /// Linear algebra of the Gauss-Newton step.
    #[arg(long, value_enum, default_value = "normal")]
    pub gn: GnArg,
    /// Class of sensor: its plausibility limits (fluxgate: |b| up to the field, σ up to 1 % of
    /// it; mems: |b| up to 20× the field, σ up to 5 %; both: scale factors in [0.5, 2],
    /// |θ| ≤ 0.3 rad). Default fluxgate (for `calibrate`: the session's `sensor`).
    #[arg(long, value_enum)]
    pub sensor: Option<SensorArg>,
    /// Accept a fit that did not converge or whose parameters are outside the sensor profile's
    /// limits.
    #[arg(long)]
    pub no_plausibility_check: bool,
}

impl SolverArgs {
    /// The sensor profile: `--sensor`, else `default`.
    pub fn profile(&self, default: SensorProfile) -> SensorProfile {
        self.sensor.map_or(default, SensorProfile::from)
    }

    /// The profile written into the calibration file: none when the check was switched off.
    pub fn checked_profile(&self, default: SensorProfile) -> Option<SensorProfile> {
        (!self.no_plausibility_check).then(|| self.profile(default))
    }

    /// The solver's options with the limits of `--sensor` (or the fluxgate profile), checked by
    /// the solver ([`FitOptions::check`]); a refusal names the flag.
    pub fn options(&self) -> Result<CheckedFitOptions> {
        self.options_for(SensorProfile::Fluxgate)
    }

    /// [`SolverArgs::options`] with the limits of `--sensor`, else of `default`.
    pub fn options_for(&self, default: SensorProfile) -> Result<CheckedFitOptions> {
        if let (Some(k), RobustArg::None) = (self.huber_k, self.robust) {
            bail!("--huber-k {k} is used only by a robust fit: add --robust huber, or drop it");
        }
        let huber_k = self.huber_k.unwrap_or(DEFAULT_HUBER_K);
        let options = FitOptions {
            max_iterations: self.max_iterations,
            refine: !self.linear_only,
            robust: match self.robust {
                RobustArg::None => None,
                RobustArg::Huber => Some(Robust::Huber { k: huber_k }),
            },
            model: match self.model {
                None | Some(ModelArg::Full) => ModelKind::Full,
                Some(ModelArg::Offsets) => ModelKind::OffsetsOnly,
                Some(ModelArg::Thermal) => ModelKind::Thermal,
                Some(ModelArg::ThermalFull) => ModelKind::ThermalFull,
            },
            gn_solver: match self.gn {
                GnArg::Normal => GnSolver::NormalEquations,
                GnArg::Qr => GnSolver::Qr,
            },
            plausibility: self
                .checked_profile(default)
                .map(SensorProfile::plausibility),
            ..FitOptions::default()
        };
        options.check().map_err(|e| match e {
            SolveError::InvalidOption {
                option: FitOption::HuberK,
                ..
            } => anyhow!("--huber-k {huber_k}: must be a positive number; 1.345 is typical"),
            SolveError::InvalidOption {
                option: FitOption::MaxIterations,
                ..
            } => anyhow!("--max-iterations 0: give at least 1, or --linear-only"),
            other => anyhow!(other),
        })
    }
}

/// Refuses early (before any work) an output that exists without `--force`, or whose directory
/// does not exist, so a run that would fail at the end writes nothing and wastes no time.
pub fn check_output(path: &Path, force: bool) -> Result<()> {
    check_output_named(path, force, ".json or .ron")
}

/// [`check_output`] for a calibration file, also refusing an extension other than .json/.ron.
pub fn check_calibration_output(path: &Path, force: bool) -> Result<()> {
    check_output(path, force)?;
    fluxcal::calfile::Format::from_path(path)?;
    Ok(())
}

/// [`check_output`] for a table (`apply`): the extension must be .csv or .parquet.
pub fn check_table_output(path: &Path, force: bool) -> Result<()> {
    check_output_named(path, force, ".csv or .parquet")?;
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(extension.as_deref(), Some("csv" | "parquet")) {
        bail!(
            "{}: unknown output format; name the output *.csv or *.parquet",
            path.display()
        );
    }
    Ok(())
}

fn check_output_named(path: &Path, force: bool, endings: &str) -> Result<()> {
    if path.is_dir() {
        bail!(
            "{} is a directory; give a file name ending in {endings}",
            path.display()
        );
    }
    if path.exists() && !force {
        bail!("{} exists; pass --force to overwrite it", path.display());
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
        && !dir.is_dir()
    {
        bail!(
            "{}: directory {} does not exist",
            path.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Checks, before any work, that a file can be created beside `path` (by creating and removing a
/// temporary there), and removes the temporaries a killed run left in that directory.
pub fn check_writable(flag: &str, path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    check_writable_dir(flag, path, dir)
}

/// [`check_writable`] for the directory `dir` that will receive `output`.
pub fn check_writable_dir(flag: &str, output: &Path, dir: &Path) -> Result<()> {
    crate::stale::remove_stale(dir);
    let probe = dir.join("probe");
    if let Err(e) = fluxcal::calfile::temp_file_beside(&probe) {
        let cause = match &e {
            fluxcal::calfile::CalfileError::Io { source, .. } => source.to_string(),
            other => other.to_string(),
        };
        bail!(
            "{flag} {}: cannot write in {} ({cause}); name a writable directory",
            output.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Refuses an output (`flag PATH`) that is one of the run's inputs (the same file, also through a
/// link), which writing would destroy. A path that does not exist yet is no input.
pub fn refuse_input(flag: &str, output: &Path, inputs: &[PathBuf]) -> Result<()> {
    let Ok(target) = std::fs::metadata(output) else {
        return Ok(());
    };
    let canonical = output.canonicalize().ok();
    for input in inputs {
        let Ok(meta) = std::fs::metadata(input) else {
            continue;
        };
        if same_file(&target, &meta)
            || (canonical.is_some() && input.canonicalize().ok() == canonical)
        {
            bail!(
                "{flag} {} is an input of this run ({}); name another output",
                output.display(),
                input.display()
            );
        }
    }
    Ok(())
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    false
}

/// The files a session description brings into a run: itself and its data files.
pub fn session_inputs(session: &Path, spec: &fluxcal::prep::SessionSpec) -> Vec<PathBuf> {
    let base_dir = session.parent().map(PathBuf::from).unwrap_or_default();
    let mut inputs = vec![session.to_path_buf(), base_dir.join(&spec.vector.path)];
    inputs.extend(spec.scalar.iter().map(|s| base_dir.join(&s.path)));
    inputs
}

/// One probe's table: each parameter ± σ, the total-field error before and after, iterations.
/// `field_unit` is what the offsets and field errors are in: nT, or `counts` for a sensor fitted
/// in raw counts (`--units counts`).
pub fn print_fit(name: &str, fit: &Fit, field_unit: &str) {
    say!(
        "sensor {name}: {}, --model {}",
        plural(fit.n_samples, "sample"),
        crate::advice::model_name(fit.model_kind)
    );
    say!("  {:<4} {:>16} {:>12}  unit", "", "estimate", "± σ");
    let value = fit.model.to_params();
    let sigma = fit.std_error.to_array();
    for ((parameter, value), sigma) in fit.model_kind.parameters().iter().zip(value).zip(sigma) {
        say!(
            "  {:<4} {:>16.9} {:>12.3e}  {}",
            parameter.name,
            value,
            sigma,
            parameter.unit.replace("nT", field_unit)
        );
    }
    let u = field_unit;
    say!(
        "  total-field error  before: rms {:.3} {u}, max {:.3} {u}   after: rms {:.4} {u}, max {:.4} {u}",
        fit.before.rms_nt,
        fit.before.max_nt,
        fit.after.rms_nt,
        fit.after.max_nt
    );
    say!(
        "  residual σ {:.4} {u}; {}: {}",
        fit.sigma_nt,
        plural(fit.convergence.iterations, "Gauss-Newton iteration"),
        fit.convergence.stop
    );
    if let Some(r) = &fit.robust {
        say!(
            "  robust: {:.2} % of samples down-weighted",
            100.0 * r.downweighted_fraction
        );
    }
    for warning in crate::advice::fit_warnings(name, fit) {
        tell!("{warning}");
    }
}

/// Says how many rows were dropped (missing values; malformed ones with `--skip-invalid`), and why.
pub fn report_skipped(skipped: &fluxcal::read::SkipReport) {
    if skipped.total() > 0 {
        tell!(
            "skipped {}: {skipped}",
            plural(skipped.total(), "invalid row")
        );
    }
}

/// [`report_skipped`] for one file of a session.
pub fn report_skipped_in(file: &Path, skipped: &fluxcal::read::SkipReport) {
    if skipped.total() > 0 {
        tell!(
            "skipped {} of {}: {skipped}",
            plural(skipped.total(), "row"),
            file.display()
        );
    }
}

/// Writes `bytes` into a temporary file beside `path`, on disk (synced), so only its rename by
/// [`commit_files`] remains: the `wrote` line can then be printed before it.
pub fn stage_file(path: &Path, bytes: &[u8]) -> Result<tempfile::NamedTempFile> {
    use std::io::Write;
    let mut tmp = fluxcal::calfile::temp_file_beside(path)?;
    tmp.write_all(bytes)
        .with_context(|| format!("cannot write {}", path.display()))?;
    sync_staged(&tmp, path)?;
    Ok(tmp)
}

/// Syncs a temporary filled by a writer (a disk that fills only at the sync fails here).
pub fn sync_staged(tmp: &tempfile::NamedTempFile, path: &Path) -> Result<()> {
    tmp.as_file()
        .sync_all()
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Renames staged temporaries into place, once the summary reached standard output
/// ([`crate::terminal::printed`]) and no signal arrived; otherwise nothing is renamed and the
/// temporaries are removed.
pub fn commit_files(files: Vec<(tempfile::NamedTempFile, &Path)>, force: bool) -> Result<()> {
    crate::terminal::printed()?;
    crate::interrupt::check()?;
    for (tmp, path) in files {
        fluxcal::calfile::persist(tmp, path, force)?;
    }
    Ok(())
}
