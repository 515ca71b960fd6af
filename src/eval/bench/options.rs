//! How to run a benchmark ([`BenchOptions`]), its default sweeps, and the checks of the
//! options before any work.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::scene::Overrides;

/// Default sweep of the triplet's ε, which the calibration table reads (0.005 cost
/// ~2.5× the time of 0.01 on the bench scenes, 2026-12-14, and is left to `--epsilons`).
pub const DEFAULT_EPSILONS: [f64; 4] = [0.01, 0.02, 0.05, 0.1];
/// Default sweep of Jensen–Buhler's `max_error` (the solid-angle criterion `A/d²`). Its
/// relMSE spans ~1e-9 (0.01) to ~1e-4 (0.2) on the bunny, while the triplet's at ε 0.01–0.1
/// spans ~1e-5 to ~1e-3: the large values put the two curves over the same range, where
/// they can be compared at equal error.
pub const DEFAULT_MAX_ERRORS: [f64; 6] = [0.01, 0.05, 0.2, 0.5, 1.0, 2.0];
/// Default sweep of the relative error of jensen-buhler's per-point light cuts (its light-cut
/// variant runs every `max_error` at each). 0.02 is Walter et al.'s 2% (the scene default);
/// 0.005 reaches the low errors of the triplet's small ε. On diffuse points the light cut is
/// the whole cost, so this knob, not `max_error`, moves that variant along its curve: on
/// bunny-skimmilk-256 at `max_error` 0.05 (2026-12-22, 2-core AMD EPYC VM, one render each),
/// 0.02 took 8.2 s for relMSE 1.9e-4, where 0.005 takes about 20 s for 3.7e-5. A curve over
/// `max_error` alone at 0.005 missed the fast end of the variant.
pub const DEFAULT_LIGHTCUT_ERRORS: [f64; 2] = [0.005, 0.02];

/// How to run a benchmark.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub out: PathBuf,
    pub reps: u32,
    pub epsilons: Vec<f64>,
    pub max_errors: Vec<f64>,
    /// The light-cut errors of jensen-buhler's light-cut variant (each `max_error` is run at
    /// each); empty: each scene's own `lightcut_error`.
    pub lightcut_errors: Vec<f64>,
    /// The Markdown report (usually `OUT/BENCHMARKS.md`).
    pub report: PathBuf,
    /// Applied to every scene (the method and ε are set by the sweep and must be `None`).
    pub overrides: Overrides,
    /// The one command that reproduces this run, for the report.
    pub command: String,
    /// Progress lines on stderr.
    pub progress: bool,
    /// Seconds: once a setting's runs add up to this, it gets no further repetition (at
    /// least one run always), so a scene whose one render takes minutes does not take
    /// `reps` times that for every knob value. Each row records the runs it got.
    pub rep_budget: f64,
    /// The resolution sweep (`--sizes`): each scene is rendered at each of these sizes (the
    /// longer side, in pixels; the other keeps the scene's aspect) instead of its own
    /// resolution. Empty: the scene's own resolution only.
    pub sizes: Vec<u32>,
    /// The self-contained HTML report (`--html`), if asked for.
    pub html: Option<PathBuf>,
    /// Also measure each reference's own error (`--discretisation`): against a reference with
    /// [`dense_factor`] times the irradiance points, and against references from
    /// `discretisation_seeds` other seeds.
    pub discretisation: bool,
    pub discretisation_seeds: u32,
}

pub(super) fn check_options(opts: &BenchOptions) -> Result<()> {
    if opts.reps == 0 {
        return Err(Error::usage("--reps 0: must be at least 1"));
    }
    for (flag, list) in [("--epsilons", &opts.epsilons), ("--max-errors", &opts.max_errors)] {
        if list.is_empty() {
            return Err(Error::usage(format!("{flag}: give at least one value")));
        }
        if let Some(v) = list.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return Err(Error::usage(format!("{flag} {v}: every value must be a number > 0")));
        }
    }
    if let Some(v) = opts.epsilons.iter().find(|v| **v >= 1.0) {
        return Err(Error::usage(format!("--epsilons {v}: epsilon must be in (0, 1)")));
    }
    if let Some(v) = opts.lightcut_errors.iter().find(|v| !(**v > 0.0 && **v < 1.0)) {
        return Err(Error::usage(format!(
            "--lightcut-errors {v}: every light-cut error must be in (0, 1)"
        )));
    }
    if opts.overrides.lightcut_error.is_some() {
        return Err(Error::usage(
            "bench sweeps the light-cut error itself: give it as --lightcut-errors",
        ));
    }
    if opts.overrides.method.is_some() || opts.overrides.epsilon.is_some() || opts.overrides.max_error.is_some() {
        return Err(Error::usage(
            "bench sweeps the method and its knobs itself: drop --method, --epsilon and --max-error \
             (use --epsilons and --max-errors)",
        ));
    }
    if opts.overrides.jb_irradiance.is_some() {
        return Err(Error::usage(
            "bench runs both jensen-buhler irradiance variants itself: drop --jb-irradiance",
        ));
    }
    if !(opts.rep_budget.is_finite() && opts.rep_budget >= 0.0) {
        return Err(Error::usage(format!(
            "--rep-budget {}: must be a number of seconds >= 0",
            opts.rep_budget
        )));
    }
    if let Some(v) = opts.sizes.iter().find(|v| **v == 0 || **v > 1 << 14) {
        return Err(Error::usage(format!(
            "--sizes {v}: every size must be in 1..=16384 pixels"
        )));
    }
    if let Some(v) = opts
        .sizes
        .iter()
        .enumerate()
        .find(|(k, v)| opts.sizes[..*k].contains(v))
    {
        return Err(Error::usage(format!("--sizes {}: given twice", v.1)));
    }
    if !opts.sizes.is_empty() && (opts.overrides.width.is_some() || opts.overrides.height.is_some()) {
        return Err(Error::usage(
            "--sizes sets each render's width and height itself: drop --width and --height",
        ));
    }
    if opts.discretisation && opts.discretisation_seeds == 0 {
        return Err(Error::usage("--discretisation-seeds 0: must be at least 1"));
    }
    if let Some(h) = &opts.html {
        let dir = h
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if h.as_os_str().is_empty() || h.is_dir() {
            return Err(Error::usage(format!("--html {}: not a file path", h.display())));
        }
        if !dir.is_dir() && !dir.starts_with(&opts.out) {
            return Err(Error::io(
                h,
                format!("--html: directory {} does not exist", dir.display()),
            ));
        }
    }
    let parent = opts
        .report
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if opts.report.as_os_str().is_empty() || opts.report.is_dir() {
        return Err(Error::usage(format!(
            "--report {}: not a file path",
            opts.report.display()
        )));
    }
    if !parent.is_dir() && !parent.starts_with(&opts.out) {
        return Err(Error::io(
            &opts.report,
            format!("--report: directory {} does not exist", parent.display()),
        ));
    }
    Ok(())
}

pub(super) fn progress(opts: &BenchOptions, msg: impl std::fmt::Display) {
    if opts.progress {
        eprintln!("bench: {msg}");
    }
}
