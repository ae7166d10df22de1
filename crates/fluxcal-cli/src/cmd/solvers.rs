//! `fluxcal fit --solver NAME` and `--list-solvers`: the methods of the solver registry.

use anyhow::{Result, bail};
use fluxcal::solve::solver::{DEFAULT_SOLVER, Registry};
use fluxcal::solve::{CheckedFitOptions, Samples};

use crate::output::{GnArg, ModelArg, RobustArg, SolverArgs};

/// Prints every method's name and summary, one a line, the default marked.
pub fn list() {
    let registry = Registry::builtin();
    let width = registry.names().iter().map(|n| n.len()).max().unwrap_or(0);
    for solver in registry.iter() {
        let mark = if solver.name() == DEFAULT_SOLVER {
            " (default)"
        } else {
            ""
        };
        println!("{:width$}  {}{mark}", solver.name(), solver.summary());
    }
}

/// Refuses an unknown name (listing the known ones) and flags that another method replaces.
pub fn check(name: &str, flags: &SolverArgs) -> Result<()> {
    let registry = Registry::builtin();
    if registry.get(name).is_none() {
        bail!(
            "--solver {name}: no such solver; the solvers are {}",
            registry.names().join(", ")
        );
    }
    if name == DEFAULT_SOLVER {
        return Ok(());
    }
    let replaced = [
        (!matches!(flags.robust, RobustArg::None), "--robust"),
        (flags.linear_only, "--linear-only"),
        (!matches!(flags.gn, GnArg::Normal), "--gn"),
        (
            !matches!(flags.model, None | Some(ModelArg::Full)),
            "--model",
        ),
    ];
    if let Some((_, flag)) = replaced.iter().find(|(given, _)| *given) {
        bail!(
            "--solver {name} fixes how the full model is fitted: drop {flag}, or use --solver {DEFAULT_SOLVER} with it"
        );
    }
    Ok(())
}

/// The paired fit by the method `name` ([`fluxcal::fit_paired`] for the default).
pub fn fit_paired(
    name: &str,
    sensor: &str,
    axis_names: [&str; 3],
    samples: &Samples,
    options: &CheckedFitOptions,
    units: Option<fluxcal::model::Units>,
) -> Result<fluxcal::PairedFit> {
    let registry = Registry::builtin();
    let fitted = match registry.get(name).filter(|_| name != DEFAULT_SOLVER) {
        Some(solver) => {
            fluxcal::fit_paired_with(solver, sensor, axis_names, samples, options, units)
        }
        None => fluxcal::fit_paired(sensor, axis_names, samples, options, units),
    };
    use fluxcal::solve::SolveError;
    match fitted {
        Ok(fit) => Ok(fit),
        // Another method's estimate that fails the plausibility check is that method's failure on
        // these data (the paper's bias), not outliers or an unusual sensor: say so, and name the
        // way out rather than flags the method does not take.
        Err(fluxcal::Error::Solve(e)) if name != DEFAULT_SOLVER => match e {
            SolveError::PoorFit {
                sigma_nt, percent, ..
            } => bail!(
                "the {name} method's estimate does not fit the data (σ̂ {} nT > {percent} % of the \
                 field): omit --solver, or keep it with --no-plausibility-check",
                fluxcal::prep::significant(sigma_nt, 4)
            ),
            SolveError::Implausible {
                parameter,
                value,
                lower,
                upper,
                ..
            } => bail!(
                "the {name} method's estimate is no sensor's ({parameter} = {}, outside [{lower}, \
                 {upper}]): omit --solver, or keep it with --no-plausibility-check",
                fluxcal::prep::significant(value, 4)
            ),
            e => Err(fluxcal::Error::Solve(e).into()),
        },
        Err(e) => Err(e.into()),
    }
}
