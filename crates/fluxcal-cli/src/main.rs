//! `fluxcal`: the command line over the `fluxcal` facade, its only fluxcal dependency. It parses
//! arguments, calls the facade, prints and handles files (staging, overwrite checks, signals);
//! every computation lives in the library, so the CLI must not know any numerics.

mod advice;
mod cmd;
mod collide;
mod interrupt;
mod os_words;
mod output;
mod progress;
mod report;
mod staging;
mod stale;
mod terminal;

use terminal::tell;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Scalar calibration of three-axis fluxgate magnetometers and inline gradiometers.
#[derive(Parser)]
#[command(name = "fluxcal", version, about, long_about = None)]
struct Cli {
    /// Print the numbers behind a refusal (eigenvalues, condition numbers, costs) after its first line.
    #[arg(long, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Calibrate one fluxgate from paired samples (components and reference total field).
    Fit(cmd::fit::FitArgs),
    /// Calibrate every probe of a session (RON description) in parallel, and align them.
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Apply a calibration to a survey session: corrected vectors, total fields, gradients.
    Apply(cmd::apply::ApplyArgs),
    /// Write simulated data: the paper's §4 experiment, or a laboratory gradiometer session.
    Simulate(cmd::simulate::SimulateArgs),
    /// Simulate the embedded laboratory gradiometer session and calibrate it (the main job).
    Demo(cmd::demo::DemoArgs),
    /// Choose the turntable attitudes that minimise the predicted σ of a lab calibration.
    Plan(cmd::plan::PlanArgs),
    /// Compare two calibrations of the same probes: each parameter's change, its σ, whether it
    /// is significant, and the change per day between dated sessions.
    Compare(cmd::compare::CompareArgs),
}

fn main() -> ExitCode {
    restore_default_sigpipe();
    interrupt::install();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return parse_failure(&e),
    };
    let result = match &cli.command {
        Command::Fit(args) => cmd::fit::run(args),
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::Apply(args) => cmd::apply::run(args),
        Command::Simulate(args) => cmd::simulate::run(args),
        Command::Demo(args) => cmd::demo::run(args),
        Command::Plan(args) => cmd::plan::run(args),
        Command::Compare(args) => cmd::compare::run(args),
    };
    match result {
        Ok(()) => {
            if let Some(signal) = interrupt::signal() {
                // Caught in a section that finished its writes: they are complete.
                tell!(
                    "error: interrupted by {}; the outputs were complete and are written",
                    interrupt::signal_name(signal)
                );
                return ExitCode::from(u8::try_from(128 + signal).unwrap_or(2));
            }
            match terminal::late_failure() {
                None => ExitCode::SUCCESS,
                Some(line) => {
                    tell!("{line}");
                    ExitCode::from(2)
                }
            }
        }
        Err(err) => {
            let door = match &cli.command {
                Command::Fit(_) => advice::Door::Fit,
                Command::Calibrate(_) => advice::Door::Calibrate,
                Command::Apply(_) => advice::Door::Apply,
                Command::Simulate(_)
                | Command::Demo(_)
                | Command::Plan(_)
                | Command::Compare(_) => advice::Door::Other,
            };
            let advice = advice::for_error(&err, door);
            tell!("{}", one_line(&err));
            for hint in &advice.hints {
                tell!("hint: {hint}");
            }
            if cli.verbose {
                for detail in &advice.details {
                    tell!("  {detail}");
                }
            }
            match interrupt::signal() {
                // 130 for SIGINT, 143 for SIGTERM, as a shell reports a process the signal ended.
                Some(signal) => ExitCode::from(u8::try_from(128 + signal).unwrap_or(2)),
                None => ExitCode::from(2),
            }
        }
    }
}

/// Prints clap's help, version or usage error; help that cannot reach standard output (a full
/// disk) is an error, not a silent success.
fn parse_failure(e: &clap::Error) -> ExitCode {
    match e.print() {
        Err(io) if !e.use_stderr() => {
            tell!(
                "error: cannot print on standard output ({})",
                os_words::kind_phrase(io.kind())
            );
            ExitCode::from(2)
        }
        _ => ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2)),
    }
}

/// The error, then its causes on the same line; a cause whose text the message already holds
/// (an error that displays its source) is not repeated; OS errors in words ([`os_words`]).
fn one_line(err: &anyhow::Error) -> String {
    let mut message = format!("error: {err}");
    for cause in err.chain().skip(1) {
        if let Some(io) = cause.downcast_ref::<std::io::Error>()
            && os_words::already_said(io.kind(), &message)
        {
            continue;
        }
        let cause = cause.to_string();
        if !message.contains(&cause) {
            message.push_str(": ");
            message.push_str(&cause);
        }
    }
    os_words::rewrite(&message, err)
}

/// `fluxcal calibrate … | head` must end quietly like any Unix tool, not panic in `println!`:
/// Rust ignores SIGPIPE by default, so restore the default action (terminate) at start-up.
fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called once at start-up, before any thread exists; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_disk_keeps_the_path_of_the_file() {
        // ENOSPC, as the operating system reports it, under a context naming the file: the
        // chain (with its path) stays, its OS text said in words (`os_words`).
        let err = anyhow::Error::new(std::io::Error::from_raw_os_error(28)).context("out.csv");
        assert_eq!(
            one_line(&err),
            "error: out.csv: the disk is full: free space and run again"
        );
    }

    #[test]
    fn causes_are_joined_once() {
        let err = anyhow::anyhow!("inner: detail")
            .context("outer: inner: detail")
            .context("session.ron");
        assert_eq!(one_line(&err), "error: session.ron: outer: inner: detail");
        let err = anyhow::anyhow!("cause").context("file");
        assert_eq!(one_line(&err), "error: file: cause");
    }
}
