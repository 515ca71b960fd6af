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
    /// User + system CPU seconds of the process while the reference rendered
    /// ([`crate::eval::bench::cpu_seconds`]); absent in cache entries written before it was
    /// recorded.
    #[serde(default)]
    pub cpu_seconds: Option<f64>,
    /// The stage profile of the render (this run's only: not stored in the cache).
    #[serde(skip_deserializing)]
    pub stages: Vec<crate::frame::StageRow>,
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
    /// The relative error of the per-point light cuts, for jensen-buhler's light-cut variant
    /// (its second knob, `--lightcut-errors`); `None` for every other method.
    pub lightcut_error: Option<f64>,
    pub reps: u32,
    pub time_median: f64,
    pub time_min: f64,
    pub time_max: f64,
    /// Median over the reps of the user + system CPU seconds the process spent in the render
    /// (`getrusage(RUSAGE_SELF)` before and after; every worker thread counts). `None` for a
    /// reference reused from a cache entry that did not record it.
    pub cpu_median: Option<f64>,
    /// Pixels of the image (width × height).
    pub pixels: u64,
    /// `time_median / pixels`, in microseconds.
    pub time_per_pixel_us: f64,
    /// The method's samples ([`Row::samples`]) per pixel.
    pub samples_per_pixel: Option<f64>,
    /// `cpu_median / samples`, in microseconds of core time.
    pub core_us_per_sample: Option<f64>,
    /// `shadow_rays / pixels`.
    pub shadow_rays_per_pixel: f64,
    pub relmse: f64,
    pub rmse: f64,
    /// Fraction of lit pixels within the row's own ε (triplet only).
    pub within_own: Option<f64>,
    /// How the pixels' own intervals (the `relerr` layer) hold against the reference
    /// (triplet only): the fraction within them and the rms of error over claimed σ̂.
    pub own_interval: Option<crate::eval::metrics::IntervalCheck>,
    /// Fractions of lit pixels within each ε of [`BenchResults::epsilons`] (the run's
    /// `--epsilons`, which the calibration table reads), in that order.
    pub within: Vec<f64>,
    pub max_rel_error: f64,
    pub bias_rel: f64,
    pub bias_abs: f64,
    pub lit: usize,
    pub shadow_rays: u64,
    /// The method's unit of work: for the triplet method its samples (one (VPL node,
    /// irradiance node) pair evaluated for a pixel); for both jensen-buhler variants the R_d
    /// terms summed over the shading points (hierarchy nodes used plus points summed one by
    /// one); `None` for the reference, whose frame does not count its terms.
    pub samples: Option<u64>,
    /// Triplet figures.
    pub triplets: Option<u64>,
    pub mean_cut: Option<f64>,
    /// Every rep gave the same image, bit for bit.
    pub deterministic: bool,
    /// The stage profile of the first rep (calls, seconds, rows in/out per stage); empty for
    /// the reference row. In `results.json` only.
    pub stages: Vec<crate::frame::StageRow>,
    /// The first rep's image, kept for the HTML report only (not serialised).
    #[serde(skip)]
    pub image: Option<std::sync::Arc<Vec<[f32; 3]>>>,
}

impl Row {
    /// The row's setting in words: `epsilon = 0.02`, `max_error = 0.05, lightcut_error = 0.02`,
    /// or empty for the reference.
    #[must_use]
    pub fn setting(&self) -> String {
        let mut s = match self.knob {
            Some(v) if !self.knob_name.is_empty() => format!("{} = {v}", self.knob_name),
            _ => String::new(),
        };
        if let Some(lc) = self.lightcut_error {
            s.push_str(&format!(", lightcut_error = {lc}"));
        }
        s
    }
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
    /// The size of the resolution sweep (`--sizes`) this entry was rendered at: its longer
    /// side, in pixels; `None` at the scene's own resolution.
    pub sweep_size: Option<u32>,
    pub reference: ReferenceInfo,
    /// The reference's own error (`--discretisation`), else `None`.
    pub discretisation: Option<Discretisation>,
    pub rows: Vec<Row>,
    /// The reference image, kept for the HTML report only (not serialised).
    #[serde(skip)]
    pub reference_image: Option<std::sync::Arc<Vec<[f32; 3]>>>,
}

/// One image's error against another, in the figures the bench tables show.
#[derive(Debug, Clone, Serialize)]
pub struct ErrorSummary {
    pub relmse: f64,
    /// Fractions of lit pixels within each ε of [`BenchResults::epsilons`], in that order.
    pub within: Vec<f64>,
    pub max_rel_error: f64,
    pub bias_rel: f64,
}

/// How far a scene's exact reference is from the picture: against a reference with more
/// irradiance points, and against references from other seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Discretisation {
    /// Irradiance points of the dense reference (generated, before culling), and the factor
    /// over the scene's own count it was asked for.
    pub dense_points: u32,
    pub dense_factor: u32,
    pub dense: ReferenceInfo,
    /// The run's reference judged against the dense one.
    pub against_dense: ErrorSummary,
    /// The other seeds rendered.
    pub seeds: Vec<u64>,
    /// Each other seed's reference judged against the run's reference, averaged over the
    /// seeds (every figure the mean of the per-seed figures; `max_rel_error` the largest).
    pub seed_spread: Option<ErrorSummary>,
    /// The other seeds' references (their times and cache entries), in `seeds` order.
    pub seed_references: Vec<ReferenceInfo>,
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
    /// The resolution sweep's sizes (`--sizes`), empty without one.
    pub sizes: Vec<u32>,
    pub scenes: Vec<SceneResult>,
}
