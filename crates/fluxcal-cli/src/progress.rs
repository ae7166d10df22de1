//! Progress on stderr for the stages of a run that take a while (reading, preparing, fitting,
//! aligning, bootstrap, applying, simulating, writing): drawn only when stderr is a terminal and `CI` is not set, and only once a stage has
//! run for [`SHOW_AFTER`], so short runs, piped output and CI logs never see a bar.
//! `FLUXCAL_PROGRESS_AFTER_MS` overrides that delay (tests use 0, to show a bar at once).

use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use fluxcal::Session;
use fluxcal::pipeline::{
    CalibrateOptions, PipelineError, SessionCalibration, Step, calibrate_session_with_steps,
};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A stage that ends sooner than this draws nothing.
pub const SHOW_AFTER: Duration = Duration::from_secs(2);

/// How often a shown stage is redrawn (its spinner and elapsed time move even without updates).
const TICK: Duration = Duration::from_millis(150);

/// What a stage counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unit {
    /// Bytes of a file, with a known total.
    Bytes,
    /// Rows, with no known total.
    Rows,
    /// Nothing: a spinner and the elapsed time.
    Elapsed,
}

/// Whether progress is drawn at all, from the facts it depends on: only on a terminal, never in CI.
pub fn wanted(stderr_is_terminal: bool, ci: bool) -> bool {
    stderr_is_terminal && !ci
}

fn wanted_here() -> bool {
    wanted(
        std::io::stderr().is_terminal(),
        std::env::var_os("CI").is_some(),
    )
}

/// One stage's progress; hidden until it has lasted [`SHOW_AFTER`], cleared when dropped.
pub struct Stage {
    bar: ProgressBar,
    done: Arc<AtomicBool>,
    watcher: Option<JoinHandle<()>>,
}

impl Stage {
    /// A stage labelled `label` (a few words, like "reading fluxgates.parquet") counting `unit`.
    pub fn new(label: &str, unit: Unit) -> Stage {
        Stage::with_terminal(label, unit, wanted_here())
    }

    fn with_terminal(label: &str, unit: Unit, show: bool) -> Stage {
        let delay = std::env::var("FLUXCAL_PROGRESS_AFTER_MS")
            .ok()
            .and_then(|ms| ms.trim().parse().ok())
            .map_or(SHOW_AFTER, Duration::from_millis);
        let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::hidden());
        let template = match unit {
            Unit::Bytes => "{prefix} {bar:40} {bytes}/{total_bytes} {elapsed}",
            Unit::Rows => "{prefix} {spinner} {human_pos} rows, {per_sec} {elapsed}",
            Unit::Elapsed => "{prefix} {spinner} {elapsed}",
        };
        bar.set_style(
            ProgressStyle::with_template(template)
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        bar.set_prefix(label.to_owned());
        let done = Arc::new(AtomicBool::new(false));
        let watcher = show.then(|| {
            let (bar, done) = (bar.clone(), done.clone());
            std::thread::spawn(move || reveal_after(&bar, &done, delay))
        });
        Stage { bar, done, watcher }
    }

    /// `done` of `total` units so far.
    pub fn set(&self, done: u64, total: u64) {
        self.bar.set_length(total);
        self.bar.set_position(done);
    }

    /// `n` more units done.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
    }

    /// Renames the stage (a spinner that moves through the steps of a longer stage).
    pub fn relabel(&self, label: &'static str) {
        self.bar.set_prefix(label);
    }

    /// Whether the bar is being drawn (never, when not on a terminal).
    #[cfg(test)]
    fn is_shown(&self) -> bool {
        !self.bar.is_hidden()
    }
}

impl Drop for Stage {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Release);
        if let Some(watcher) = self.watcher.take() {
            let _ = watcher.join();
        }
        self.bar.finish_and_clear();
    }
}

/// Waits `delay` (in short steps, so a stage that ends returns at once), then draws `bar` on
/// stderr unless the stage has ended.
fn reveal_after(bar: &ProgressBar, done: &AtomicBool, delay: Duration) {
    let start = Instant::now();
    while start.elapsed() < delay {
        if done.load(Ordering::Acquire) {
            return;
        }
        std::thread::sleep(Duration::from_millis(20).min(delay));
    }
    if !done.load(Ordering::Acquire) {
        bar.set_draw_target(ProgressDrawTarget::stderr());
        bar.enable_steady_tick(TICK);
    }
}

/// Runs `work` as a stage with a spinner labelled `label`.
pub fn spin<T>(label: &str, work: impl FnOnce() -> T) -> T {
    let _stage = Stage::new(label, Unit::Elapsed);
    work()
}

/// Calibrates `session` with a spinner naming the step it is in (preparing, fitting, aligning,
/// bootstrap).
pub fn calibrate(
    session: &Session,
    options: &CalibrateOptions,
) -> Result<SessionCalibration, PipelineError> {
    let checked = options.check()?;
    let stage = Stage::new(Step::Preparing.label(), Unit::Elapsed);
    calibrate_session_with_steps(session, &checked, &mut |step| stage.relabel(step.label()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_terminal_outside_ci_gets_progress() {
        assert!(wanted(true, false));
        assert!(!wanted(false, false));
        assert!(!wanted(true, true));
        assert!(!wanted(false, true));
    }

    #[test]
    fn a_stage_off_the_terminal_is_never_drawn() {
        let stage = Stage::with_terminal("reading", Unit::Bytes, false);
        stage.set(10, 100);
        assert!(stage.watcher.is_none());
        assert!(!stage.is_shown());
    }

    #[test]
    fn a_short_stage_ends_before_it_is_drawn() {
        // The watcher stops as soon as the stage ends, long before SHOW_AFTER.
        let start = Instant::now();
        let stage = Stage::with_terminal("fitting", Unit::Elapsed, true);
        drop(stage);
        assert!(start.elapsed() < SHOW_AFTER);
    }
}
