//! The results of `tricut bench`, one module below the code that measures them
//! ([`super::bench`]) and the code that reports them ([`super::report`], [`super::plot`]), so
//! that neither of those imports the other.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// relMSE below this is drawn at this value in the run-time plot (a near-exact Jensen–Buhler
/// setting reaches ~1e-15 and would squeeze every other curve into a corner); the report says
/// so under the plot.
pub const RELMSE_FLOOR: f64 = 1e-8;

/// The calibration plot's lowest fraction: the axis spans [0.8, 1], where calibrated runs lie;
/// a fraction below it is drawn on the bottom edge, hollow, and the report says so.
pub const CALIBRATION_FLOOR: f64 = 0.8;

/// The machine a run is on.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Machine {
    /// `model name` from /proc/cpuinfo, or "unknown".
    pub cpu: String,
    /// Logical cores (processor entries of /proc/cpuinfo, else what the OS reports).
    pub cores: usize,
}

/// The reference of one scene, as stored beside its EXR in the cache.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReferenceInfo {
    pub seconds: f64,
    pub date: String,
    pub machine: Machine,
    pub threads: usize,
    pub commit: String,
    pub version: String,
    pub shadow_rays: u64,
    /// Whether this run reused it from the cache (not stored).
    #[serde(skip_deserializing)]
    pub cached: bool,
    /// The EXR in the cache.
    #[serde(skip_deserializing)]
    pub exr: PathBuf,
}

/// One setting of one method, measured `reps` times.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub date: String,
    pub scene: String,
    /// `reference`, `triplet`, `jensen-buhler` (E_i from light cuts) or `jensen-buhler-exact`
    /// (`bench::method_name`).
    pub method: &'static str,
    /// `epsilon`, `max_error`, or empty for the reference.
    pub knob_name: &'static str,
    pub knob: Option<f64>,
    pub reps: u32,
    pub time_median: f64,
    pub time_min: f64,
    pub time_max: f64,
    pub relmse: f64,
    pub rmse: f64,
    /// Fraction of lit pixels within the row's own ε (triplet only).
    pub within_own: Option<f64>,
    /// Fractions of lit pixels within each ε of [`BenchResults::epsilons`] (the run's
    /// `--epsilons`, which the calibration table reads), in that order.
    pub within: Vec<f64>,
    pub max_rel_error: f64,
    pub bias_rel: f64,
    pub bias_abs: f64,
    pub lit: usize,
    pub shadow_rays: u64,
    /// Triplet figures.
    pub samples: Option<u64>,
    pub triplets: Option<u64>,
    pub mean_cut: Option<f64>,
    /// Every rep gave the same image, bit for bit.
    pub deterministic: bool,
    /// The stage profile of the first rep (calls, seconds, rows in/out per stage); empty for
    /// the reference row. In `results.json` only.
    pub stages: Vec<crate::frame::StageRow>,
}

/// Everything measured on one scene.
#[derive(Debug, Clone, Serialize)]
pub struct SceneResult {
    pub scene: String,
    /// Short name (file stem) for plots and tables.
    pub name: String,
    pub key: String,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub seed: u64,
    pub vpls: u32,
    pub irradiance_points: u32,
    pub alpha: f64,
    pub reference: ReferenceInfo,
    pub rows: Vec<Row>,
}

/// A whole run.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResults {
    /// Identifies the run in the appended `results.csv` and names `runs/RUN_ID.json`.
    pub run_id: String,
    /// The triplet ε of the run (`--epsilons`): the calibration table's rows, and the ε every
    /// row's [`Row::within`] is measured at.
    pub epsilons: Vec<f64>,
    pub date: String,
    pub machine: Machine,
    pub commit: String,
    pub threads: usize,
    pub version: &'static str,
    pub command: String,
    pub reps: u32,
    pub scenes: Vec<SceneResult>,
}
