//! The `tricut` command line: `render`, `info`, `compare`, `bench`, `export`, and the farm
//! commands `plan`, `prepare`, `merge` (docs/farm.md). Only argument handling
//! lives here; the work is in the library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

use tricut::error::{Error, Result};
use tricut::frame::{self, FrameOptions};
use tricut::output::exr::HeaderValue;
use tricut::scene::{self, Overrides};
use tricut::stages::film::FilmOutputs;
use tricut::tables::triplet::{SplitRule, TripletSettings};

#[derive(Parser)]
#[command(
    name = "tricut",
    version,
    about = "Many-light rendering of translucent materials with a per-pixel error bound"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene to an EXR (beauty + relerr, cut and converged layers).
    Render(RenderArgs),
    /// Print what a scene holds and what rendering it will cost.
    Info(InfoArgs),
    /// Compare an image against a reference (docs/design.md §6): relMSE, RMSE, fraction of lit
    /// pixels within ε, largest relative error, bias; optionally a false-colour heat map.
    ///
    /// The definitions (relMSE's δ, lit pixels, within ε) are in docs/design.md §6.
    Compare(CompareArgs),
    /// Run time against error for every method against a cached exact reference, the
    /// calibration of the triplet method, and a report.
    Bench(BenchArgs),
    /// Write a scene in another renderer's format: `tricut export --mitsuba SCENE.toml -o
    /// scene.xml` writes Mitsuba 3 XML and, beside it, scene.tricut.toml with tricut's settings.
    Export {
        /// Write Mitsuba 3 XML (the only format so far; required).
        #[arg(long, required = true)]
        mitsuba: bool,
        /// The tricut scene (TOML).
        scene: PathBuf,
        /// The XML file to write.
        #[arg(short = 'o', long)]
        output: PathBuf,
    },
    /// Print the windows of a frame for N workers (`x0,y0,x1,y1` lines, balanced by estimated
    /// cost) and optionally write Slurm job-array scripts for them (docs/farm.md).
    Plan(PlanArgs),
    /// Compute once what every window of a frame shares (VPLs, irradiance points, and E_i for
    /// reference and jensen-buhler) into a file for `render --prepared`.
    Prepare(PrepareArgs),
    /// Join window EXRs (`render --crop`) into the full image, every layer included, and
    /// their `--stats` files into one.
    Merge(MergeArgs),
}

#[derive(Args)]
struct PlanArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    /// Number of windows (bands of whole rows).
    #[arg(long)]
    windows: u32,
    /// Also write prepare.sbatch, render.sbatch (a job array, one task per window),
    /// merge.sbatch, submit.sh and windows.txt into this directory.
    #[arg(long, help_heading = "Slurm")]
    slurm: Option<PathBuf>,
    /// The tricut binary the jobs run when TRICUT is not set in their environment.
    #[arg(long, default_value = "tricut", help_heading = "Slurm")]
    tricut: String,
    /// CPUs per task (--cpus-per-task and tricut's --threads).
    #[arg(long, default_value_t = 1, help_heading = "Slurm")]
    cpus_per_task: u32,
    /// Keep the scene and directory paths as given (relative to the submission directory)
    /// instead of making them absolute.
    #[arg(long, help_heading = "Slurm")]
    relative: bool,
    #[command(flatten)]
    overrides: OverrideArgs,
}

#[derive(Args)]
struct PrepareArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    /// The prepared file to write.
    #[arg(short = 'o', long)]
    output: PathBuf,
    /// Write counts and per-stage times as JSON here (`merge` adds them to the windows').
    #[arg(long)]
    stats: Option<PathBuf>,
    /// No progress report.
    #[arg(short, long)]
    quiet: bool,
    #[command(flatten)]
    overrides: OverrideArgs,
    #[command(flatten)]
    limits: LimitArgs,
}

#[derive(Args)]
struct MergeArgs {
    /// The merged EXR.
    #[arg(short = 'o', long)]
    output: PathBuf,
    /// Merge the parts' stats (the .json inputs) into this file.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Merge even if the windows leave pixels uncovered: they stay 0 and a `hole` layer marks them.
    #[arg(long)]
    allow_holes: bool,
    /// The windows' EXRs, and with --stats their .json stats files.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
}

#[derive(Args)]
struct CompareArgs {
    /// The image to judge (EXR).
    image: PathBuf,
    /// The reference (EXR), e.g. a render with --method reference.
    reference: PathBuf,
    /// Relative error bound(s) for the within-ε fraction; repeat the flag or give a
    /// comma-separated list [default: 0.05].
    #[arg(long, value_delimiter = ',')]
    epsilon: Vec<f64>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Write a false-colour PNG of the relative luminance error (log scale, with a colour bar).
    #[arg(long)]
    heatmap: Option<PathBuf>,
    /// Only check that every bit of the beauty and of every layer is equal (exit 1 if not),
    /// e.g. a merge of windows against one render.
    #[arg(long, conflicts_with_all = ["heatmap", "json", "epsilon"])]
    bits: bool,
}

#[derive(Args)]
struct BenchArgs {
    /// Scene files (TOML).
    #[arg(required = true)]
    scenes: Vec<PathBuf>,
    /// Output directory: each run appends its rows, with its run id, to OUT/results.csv
    /// (a file of an older column layout is kept as OUT/results-before-RUN-ID.csv and its rows
    /// carried over), writes OUT/runs/RUN-ID.json, and replaces OUT/results.json and the
    /// plots; the reference cache is OUT/cache.
    #[arg(long, default_value = "bench-results", help_heading = "Output")]
    out: PathBuf,
    /// Also write one self-contained HTML page: plots, image previews, error heat maps and
    /// stage profiles.
    #[arg(long, help_heading = "Output")]
    html: Option<PathBuf>,
    /// Resolution sweep, comma-separated sizes (e.g. 64,128,256): every scene is rendered with
    /// its longer side at each size (keeping its aspect) instead of its own resolution, and
    /// OUT/time_vs_pixels.svg plots time per pixel and total time against pixel count.
    #[arg(long, value_delimiter = ',', help_heading = "Image")]
    sizes: Vec<u32>,
    /// Also measure each reference's own error: against a reference with 8x the irradiance
    /// points (4x for bunny-skimmilk-paper) and against references from other seeds. Costs
    /// about 8 + N reference renders per scene (cached like the references).
    #[arg(long, help_heading = "Method")]
    discretisation: bool,
    /// Other seeds for --discretisation's seed-to-seed spread.
    #[arg(long, default_value_t = 2, help_heading = "Method")]
    discretisation_seeds: u32,
    /// The Markdown report [default: OUT/BENCHMARKS.md].
    #[arg(long, help_heading = "Output")]
    report: Option<PathBuf>,
    /// Runs per setting (the median time is reported).
    #[arg(long, default_value_t = 3, help_heading = "Method")]
    reps: u32,
    /// Seconds: a setting whose runs add up to this gets no further repetition (at least
    /// one run; the row says how many it got).
    #[arg(long, default_value_t = 60.0, help_heading = "Method")]
    rep_budget: f64,
    /// Triplet ε sweep, comma-separated [default: 0.01,0.02,0.05,0.1]; the calibration table
    /// reads these ε.
    #[arg(long, value_delimiter = ',', help_heading = "Method")]
    epsilons: Vec<f64>,
    /// Jensen–Buhler max_error sweep, comma-separated [default: 0.01,0.05,0.2,0.5,1,2].
    #[arg(long, value_delimiter = ',', help_heading = "Method")]
    max_errors: Vec<f64>,
    #[command(flatten)]
    image: ImageArgs,
    /// Confidence level α (triplet).
    #[arg(long, help_heading = "Method")]
    alpha: Option<f64>,
    #[command(flatten)]
    counts: CountArgs,
    /// Relative error sweep of jensen-buhler's per-point light cuts, comma-separated: its
    /// light-cut variant runs every max_error at each [default: 0.005,0.02].
    #[arg(
        long = "lightcut-errors",
        alias = "lightcut-error",
        value_delimiter = ',',
        help_heading = "Method"
    )]
    lightcut_errors: Vec<f64>,
    /// Worker threads (default: every core).
    #[arg(long, help_heading = "Limits")]
    threads: Option<usize>,
}

/// The image a render makes.
#[derive(Args, Clone, Default)]
struct ImageArgs {
    /// Image width in pixels.
    #[arg(long, help_heading = "Image")]
    width: Option<u32>,
    /// Image height in pixels.
    #[arg(long, help_heading = "Image")]
    height: Option<u32>,
    /// Shading points per pixel.
    #[arg(long, help_heading = "Image")]
    spp: Option<u32>,
    /// Seed of every random choice.
    #[arg(long, help_heading = "Image")]
    seed: Option<u64>,
}

/// Values that override the scene file.
#[derive(Args, Clone, Default)]
struct OverrideArgs {
    #[command(flatten)]
    image: ImageArgs,
    /// auto | triplet | reference | jensen-buhler (auto: the cheaper of reference and triplet
    /// for this scene, from a cost model and a probe of 48 pixels).
    #[arg(long, help_heading = "Method")]
    method: Option<String>,
    /// Relative error bound ε (triplet).
    #[arg(long, help_heading = "Method")]
    epsilon: Option<f64>,
    /// Confidence level α (triplet).
    #[arg(long, help_heading = "Method")]
    alpha: Option<f64>,
    /// Solid-angle criterion A/d² of the irradiance hierarchy (jensen-buhler).
    #[arg(long, help_heading = "Method")]
    max_error: Option<f64>,
    /// Irradiance of jensen-buhler, at irradiance and diffuse points: lightcut (per-point light
    /// cuts, the default) | exact (every VPL, as the reference).
    #[arg(long, help_heading = "Method")]
    jb_irradiance: Option<String>,
    /// Relative error of jensen-buhler's per-point light cuts [scene default: 0.02].
    #[arg(long, help_heading = "Method")]
    lightcut_error: Option<f64>,
    #[command(flatten)]
    counts: CountArgs,
}

/// How many VPLs and irradiance points a frame has, and how large a pixel's cut may grow:
/// the override flags `render` and `bench` share.
#[derive(Args, Clone, Default)]
struct CountArgs {
    /// VPLs in total.
    #[arg(long, help_heading = "Method")]
    vpls: Option<u32>,
    /// Irradiance points before culling.
    #[arg(long, help_heading = "Method")]
    irradiance_points: Option<u32>,
    /// Maximum cut size per pixel (triplet).
    #[arg(long, help_heading = "Limits")]
    max_cut: Option<u32>,
}

impl ImageArgs {
    /// The flags given, as `(flag, value)` for [`flag_words`].
    fn flags(&self) -> [(&'static str, Option<String>); 4] {
        [
            ("--width", self.width.map(|v| v.to_string())),
            ("--height", self.height.map(|v| v.to_string())),
            ("--spp", self.spp.map(|v| v.to_string())),
            ("--seed", self.seed.map(|v| v.to_string())),
        ]
    }
}

impl OverrideArgs {
    fn overrides(&self) -> Overrides {
        let i = &self.image;
        Overrides {
            width: i.width,
            height: i.height,
            spp: i.spp,
            seed: i.seed,
            method: self.method.clone(),
            epsilon: self.epsilon,
            alpha: self.alpha,
            max_error: self.max_error,
            vpls: self.counts.vpls,
            irradiance_points: self.counts.irradiance_points,
            max_cut: self.counts.max_cut,
            jb_irradiance: self.jb_irradiance.clone(),
            lightcut_error: self.lightcut_error,
        }
    }
}

impl BenchArgs {
    /// The overrides of every render of the run: the method and its knobs are the sweep's
    /// (the exact and light-cut variants of jensen-buhler are both rows; the cut's error is a
    /// knob).
    fn overrides(&self) -> Overrides {
        OverrideArgs {
            image: self.image.clone(),
            alpha: self.alpha,
            counts: self.counts.clone(),
            ..OverrideArgs::default()
        }
        .overrides()
    }
}

/// Resource limits of `render` and `info`.
#[derive(Args, Clone, Default)]
struct LimitArgs {
    /// Refuse a render whose tables are estimated to need more memory than this (e.g. 8GiB,
    /// 512MiB, 2GB; default: TRICUT_MEMORY_LIMIT, else 75% of physical memory).
    #[arg(long, help_heading = "Limits")]
    memory_limit: Option<String>,
    /// Worker threads [default: RAYON_NUM_THREADS, else every core]. Images do not depend on
    /// it (docs/design.md §7).
    #[arg(long, help_heading = "Limits")]
    threads: Option<usize>,
}

#[derive(Args)]
struct RenderArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    /// Output image: .exr (beauty and the relerr, cut and converged layers, with the settings
    /// in the header) or .png (the tone-mapped preview only) [default: the scene's name with
    /// .exr, in the current directory].
    #[arg(short, long, help_heading = "Output")]
    output: Option<PathBuf>,
    /// Also write a tone-mapped sRGB PNG preview here.
    #[arg(long, help_heading = "Output")]
    png: Option<PathBuf>,
    /// PNG exposure multiplier (default: chosen from the image).
    #[arg(long, help_heading = "Output")]
    exposure: Option<f32>,
    /// Write counts, culling figures and per-stage times as JSON here.
    #[arg(long, help_heading = "Output")]
    stats: Option<PathBuf>,
    /// Write the stage spans in the Chrome trace-event format here, one track per worker
    /// thread (open it in Perfetto or chrome://tracing).
    #[arg(long, help_heading = "Output")]
    trace: Option<PathBuf>,
    /// No progress report, stage table or summary.
    #[arg(short, long, help_heading = "Output")]
    quiet: bool,
    /// Render only the window X0,Y0,X1,Y1 (pixels, half-open); the rest of the image stays 0.
    #[arg(long, value_parser = parse_crop, help_heading = "Image")]
    crop: Option<tricut::tables::film::Window>,
    /// Read the VPLs, irradiance points and E_i from this file of `tricut prepare` instead of
    /// computing them (it is checked against the scene and settings).
    #[arg(long, help_heading = "Image")]
    prepared: Option<PathBuf>,
    #[command(flatten)]
    frame: FrameArgs,
}

/// What `render` and `info` both take after their own flags: the overrides of the scene, the
/// triplet's tuning and the resource limits (for `info`, the limit the memory estimate is
/// compared with and the threads of the probe render).
#[derive(Args, Clone)]
struct FrameArgs {
    #[command(flatten)]
    overrides: OverrideArgs,
    #[command(flatten)]
    triplet: TripletArgs,
    #[command(flatten)]
    limits: LimitArgs,
}

/// Settings of the triplet method that are not scene keys.
#[derive(Args, Clone)]
struct TripletArgs {
    /// Samples per triplet n_j.
    #[arg(long, default_value_t = TripletSettings::default().samples, help_heading = "Triplet tuning")]
    samples: u32,
    /// sigma_j = max(sample std, SIGMA_FLOOR * e_j).
    #[arg(long, default_value_t = TripletSettings::default().sigma_floor, help_heading = "Triplet tuning")]
    sigma_floor: f64,
    /// The sigma floor of the sampled diffuse pairs.
    #[arg(long, default_value_t = TripletSettings::default().diffuse_floor, help_heading = "Triplet tuning")]
    diffuse_floor: f64,
    /// Largest VPL x shading-row combinations of a diffuse pair whose geometry bound is the
    /// exact largest G over them (0 = box bounds only).
    #[arg(long, default_value_t = TripletSettings::default().exact_bound, help_heading = "Triplet tuning", hide_short_help = true)]
    exact_bound: u32,
    /// Cut size past which the σ floor shrinks as 1/sqrt(cut size) (0: a constant floor).
    #[arg(long, default_value_t = TripletSettings::default().floor_cut, help_heading = "Triplet tuning")]
    floor_cut: u32,
    /// Pixels per warm-start group along a row: each pixel but a group's first starts its cut
    /// from its left neighbour's final cut (1: every pixel starts from the roots).
    #[arg(long, default_value_t = TripletSettings::default().warm_group, help_heading = "Triplet tuning")]
    warm_group: u32,
    /// Split rule: diagonal (Multidimensional Lightcuts) or child-bound (smallest sum of the
    /// children's squared bounds).
    #[arg(long, default_value = "diagonal", help_heading = "Triplet tuning")]
    split: String,
    /// Give every pixel its own (L, I) sample streams instead of sharing them.
    #[arg(long, help_heading = "Triplet tuning")]
    no_share: bool,
    /// (L, I) sample cache capacity, entries (internal: images do not depend on it).
    #[arg(long, default_value_t = TripletSettings::default().cache_capacity, help_heading = "Triplet tuning", hide_short_help = true)]
    cache_capacity: usize,
    /// Pixels per tile (bands of whole rows; internal: bounds memory).
    #[arg(long, default_value_t = TripletSettings::default().tile_pixels, help_heading = "Triplet tuning", hide_short_help = true)]
    tile_pixels: u32,
    /// Levels a diffuse pair's split descends at once (1 = binary, at most 5).
    #[arg(long, default_value_t = TripletSettings::default().split_depth, help_heading = "Triplet tuning", hide_short_help = true)]
    split_depth: u32,
    /// Samples a sampled diffuse (or shared) pair draws from each child of its light (or
    /// irradiance) cluster, instead of --samples from the whole cluster (0 = off).
    #[arg(long, default_value_t = TripletSettings::default().stratum_samples, help_heading = "Triplet tuning", hide_short_help = true)]
    stratum_samples: u32,
    /// Each round pops max(1, cut size / POP_DIVISOR) triplets per pixel (internal).
    #[arg(long, default_value_t = TripletSettings::default().pop_divisor, help_heading = "Triplet tuning", hide_short_help = true)]
    pop_divisor: u32,
    /// Absolute floor of the stopping test, as a fraction of the scene's radiance scale
    /// (internal).
    #[arg(long, default_value_t = TripletSettings::default().dark_floor, help_heading = "Triplet tuning", hide_short_help = true)]
    dark_floor: f64,
    /// Fresh samples per triplet for the final estimate of each pixel's fixed cut (0: keep
    /// the refinement's estimates, which optional stopping biases low).
    #[arg(long, default_value_t = TripletSettings::default().final_samples, help_heading = "Triplet tuning")]
    final_samples: u32,
    /// Turn off the shared mode, in which the light reaching translucent objects is
    /// estimated once per irradiance point for the whole frame and each pixel refines only
    /// (irradiance, shading) pairs: every pixel then refines its own (light, irradiance,
    /// shading) triplets, the paper's form.
    #[arg(long, help_heading = "Triplet tuning")]
    no_shared: bool,
    /// Independent irradiance estimates per point in the shared mode.
    #[arg(long, default_value_t = TripletSettings::default().shared_streams, help_heading = "Triplet tuning")]
    shared_streams: u32,
    /// Light clusters per irradiance point's cut in the shared mode.
    #[arg(long, default_value_t = TripletSettings::default().shared_cut, help_heading = "Triplet tuning")]
    shared_cut: u32,
    /// A point's light cut in the shared mode may stop at this many clusters or more, once its
    /// largest unsplit cluster bound is at most --shared-cut-share of their sum (at or above
    /// --shared-cut: every cut has --shared-cut clusters).
    #[arg(long, default_value_t = TripletSettings::default().shared_cut_min, help_heading = "Triplet tuning")]
    shared_cut_min: u32,
    /// See --shared-cut-min.
    #[arg(long, default_value_t = TripletSettings::default().shared_cut_share, help_heading = "Triplet tuning")]
    shared_cut_share: f64,
    /// The sigma floor of the shared mode's pairs.
    #[arg(long, default_value_t = TripletSettings::default().shared_floor, help_heading = "Triplet tuning")]
    shared_floor: f64,
    /// Light clusters in the cut of a point's deep estimate, which a shared pair of one point
    /// and one shading row goes to before the point's exact irradiance (0: straight to the
    /// exact irradiance).
    #[arg(long, default_value_t = TripletSettings::default().shared_deep_cut, help_heading = "Triplet tuning")]
    shared_deep_cut: u32,
    /// Every child of a diffuse pair draws all its samples fresh, instead of keeping those of
    /// its parent's samples that fall in it.
    #[arg(long, help_heading = "Triplet tuning")]
    no_reuse: bool,
    /// A sampled shared pair's variance leaves out the noise of the shared table's estimates,
    /// which every pixel reading them shares.
    #[arg(long, help_heading = "Triplet tuning")]
    no_table_variance: bool,
    /// The least share of the table noise's bound that a shared pair's variance counts.
    #[arg(long, default_value_t = TripletSettings::default().table_floor, help_heading = "Triplet tuning")]
    table_floor: f64,
}

impl TripletArgs {
    fn settings(&self) -> Result<TripletSettings> {
        let split = match self.split.as_str() {
            "diagonal" => SplitRule::Diagonal,
            "child-bound" => SplitRule::ChildBound,
            other => {
                return Err(Error::usage(format!(
                    "--split {other}: expected diagonal or child-bound"
                )));
            }
        };
        if self.final_samples > 1 << 16 {
            return Err(Error::usage(format!(
                "--final-samples {}: must be in [0, 65536]",
                self.final_samples
            )));
        }
        if self.samples == 0 || self.samples > 1 << 16 {
            return Err(Error::usage(format!(
                "--samples {}: must be in [1, 65536]",
                self.samples
            )));
        }
        if !(self.sigma_floor.is_finite() && self.sigma_floor >= 0.0) {
            return Err(Error::usage(format!(
                "--sigma-floor {}: must be a number >= 0",
                self.sigma_floor
            )));
        }
        if !(self.diffuse_floor.is_finite() && self.diffuse_floor >= 0.0) {
            return Err(Error::usage(format!(
                "--diffuse-floor {}: must be a number >= 0",
                self.diffuse_floor
            )));
        }
        if !(self.shared_floor.is_finite() && self.shared_floor >= 0.0) {
            return Err(Error::usage(format!(
                "--shared-floor {}: must be a number >= 0",
                self.shared_floor
            )));
        }
        if !(self.table_floor.is_finite() && self.table_floor >= 0.0) {
            return Err(Error::usage(format!(
                "--table-floor {}: must be a number >= 0",
                self.table_floor
            )));
        }
        if !(self.dark_floor.is_finite() && self.dark_floor >= 0.0) {
            return Err(Error::usage(format!(
                "--dark-floor {}: must be a number >= 0",
                self.dark_floor
            )));
        }
        if !(1..=1 << 16).contains(&self.shared_streams) || !(1..=1 << 20).contains(&self.shared_cut) {
            return Err(Error::usage(format!(
                "--shared-streams {} and --shared-cut {}: must be in [1, 65536] and [1, 1048576]",
                self.shared_streams, self.shared_cut
            )));
        }
        if !(self.shared_cut_share.is_finite() && (0.0..=1.0).contains(&self.shared_cut_share)) {
            return Err(Error::usage(format!(
                "--shared-cut-share {}: must be in [0, 1]",
                self.shared_cut_share
            )));
        }
        if self.shared_deep_cut > 1 << 20 {
            return Err(Error::usage(format!(
                "--shared-deep-cut {}: must be in [0, 1048576]",
                self.shared_deep_cut
            )));
        }
        if self.tile_pixels == 0 || self.pop_divisor == 0 {
            return Err(Error::usage("--tile-pixels and --pop-divisor must be at least 1"));
        }
        let max_depth = tricut::stages::heap::MAX_SPLIT_DEPTH;
        if !(1..=max_depth).contains(&self.split_depth) {
            return Err(Error::usage(format!(
                "--split-depth {}: must be 1 to {max_depth}",
                self.split_depth
            )));
        }
        Ok(TripletSettings {
            samples: self.samples,
            sigma_floor: self.sigma_floor,
            floor_cut: self.floor_cut,
            diffuse_floor: self.diffuse_floor,
            exact_bound: self.exact_bound,
            warm_group: self.warm_group,
            split,
            share: !self.no_share,
            cache_capacity: self.cache_capacity,
            tile_pixels: self.tile_pixels,
            pop_divisor: self.pop_divisor,
            dark_floor: self.dark_floor,
            final_samples: self.final_samples,
            shared: !self.no_shared,
            shared_streams: self.shared_streams,
            shared_cut: self.shared_cut,
            shared_cut_min: self.shared_cut_min,
            shared_cut_share: self.shared_cut_share,
            shared_floor: self.shared_floor,
            shared_deep_cut: self.shared_deep_cut,
            reuse_samples: !self.no_reuse,
            table_variance: !self.no_table_variance,
            table_floor: self.table_floor,
            split_depth: self.split_depth,
            stratum_samples: self.stratum_samples,
        })
    }
}

#[derive(Args)]
struct InfoArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    #[command(flatten)]
    frame: FrameArgs,
}

fn parse_crop(s: &str) -> std::result::Result<tricut::tables::film::Window, String> {
    tricut::farm::parse_window(s)
}

fn default_output(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or_else(|| "render".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.exr"))
}

/// Checks an output path before any work is done: a render must not run for minutes and
/// then fail on a directory that does not exist.
fn check_output_path(p: &Path, what: &str) -> Result<()> {
    if p.as_os_str().is_empty() || p.is_dir() {
        return Err(Error::usage(format!("{what} {}: not a file path", p.display())));
    }
    let parent = p
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        return Err(Error::io(
            p,
            format!("{what}: directory {} does not exist", parent.display()),
        ));
    }
    Ok(())
}

/// The image format `-o` asks for, by its extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ImageFormat {
    Exr,
    Png,
}

fn output_format(p: &Path) -> Result<ImageFormat> {
    let ext = p.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("exr") => Ok(ImageFormat::Exr),
        Some("png") => Ok(ImageFormat::Png),
        other => Err(Error::io(
            p,
            format!(
                "--output: {} is not an image format tricut writes; name the file .exr (beauty and layers) or .png (preview)",
                other.map_or_else(|| "a name without extension".to_string(), |e| format!("extension .{e}"))
            ),
        )),
    }
}

/// Runs `f` on a pool of `threads` workers, or on rayon's global pool (RAYON_NUM_THREADS, else
/// every core) when `None`.
fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> Result<T> + Send) -> Result<T> {
    match threads {
        None => f(),
        Some(0) => Err(Error::usage("--threads 0: must be at least 1")),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|i| format!("tricut-worker-{i}"))
            .build()
            .map_err(|e| Error::usage(format!("--threads {n}: {e}")))?
            .install(f),
    }
}

/// The EXR header attributes of a render: what made it, so the file says how to reproduce it.
fn exr_header(world: &scene::World, stats: &frame::FrameStats) -> Vec<(String, HeaderValue)> {
    let int = |v: u64| HeaderValue::I32(i32::try_from(v).unwrap_or(i32::MAX));
    let text = |s: String| HeaderValue::Text(s);
    vec![
        ("tricut.version".into(), text(tricut::build_info::VERSION.into())),
        ("tricut.commit".into(), text(tricut::build_info::commit())),
        ("tricut.scene".into(), text(stats.scene.clone())),
        ("tricut.method".into(), text(stats.method.into())),
        ("tricut.epsilon".into(), HeaderValue::F64(stats.epsilon)),
        ("tricut.alpha".into(), HeaderValue::F64(stats.alpha)),
        ("tricut.maxError".into(), HeaderValue::F64(world.method.max_error)),
        ("tricut.seed".into(), text(stats.seed.to_string())),
        ("tricut.width".into(), int(u64::from(stats.width))),
        ("tricut.height".into(), int(u64::from(stats.height))),
        ("tricut.spp".into(), int(u64::from(stats.spp))),
        ("tricut.vpls".into(), int(stats.counts.vpls as u64)),
        (
            "tricut.irradiancePoints".into(),
            int(stats.counts.irradiance_points as u64),
        ),
        (
            "tricut.irradiancePointsGenerated".into(),
            int(stats.counts.irradiance_points_generated as u64),
        ),
        (
            "tricut.shadowRays".into(),
            HeaderValue::F64(stats.counts.shadow_rays as f64),
        ),
        ("tricut.threads".into(), int(stats.threads as u64)),
        // pbrt-v4's name for the same figure.
        ("renderTimeSeconds".into(), HeaderValue::F64(stats.seconds)),
    ]
}

fn render(args: &RenderArgs) -> Result<()> {
    // Only `render` catches Ctrl-C (it has outputs to protect); `info` writes nothing and
    // keeps the default action, so Ctrl-C ends it at once.
    tricut::interrupt::install()?;
    let world = scene::load_scene(&args.scene, &args.frame.overrides.overrides())?;
    let output = args.output.clone().unwrap_or_else(|| default_output(&args.scene));
    check_output_path(&output, "--output")?;
    let format = output_format(&output)?;
    let mut outputs: Vec<(&str, &Path)> = vec![("--output", &output)];
    for (flag, p) in [("--png", &args.png), ("--stats", &args.stats), ("--trace", &args.trace)] {
        if let Some(p) = p {
            check_output_path(p, flag)?;
            outputs.push((flag, p));
        }
    }
    let inputs: Vec<(&str, &Path)> = world
        .inputs
        .iter()
        .enumerate()
        .map(|(k, p)| (if k == 0 { "scene" } else { "input" }, p.as_path()))
        .chain(std::iter::once(("scene", args.scene.as_path())))
        .collect();
    tricut::output::check_distinct(&outputs, &inputs)?;
    if let Some(e) = args.exposure
        && !(e.is_finite() && e > 0.0)
    {
        return Err(Error::usage(format!("--exposure {e}: must be a positive number")));
    }
    let memory_limit = tricut::budget::memory_limit(args.frame.limits.memory_limit.as_deref())?;
    let triplet = args.frame.triplet.settings()?;
    for w in &world.warnings {
        eprintln!("warning: {w}");
    }
    let prepared = match &args.prepared {
        Some(p) => Some(std::sync::Arc::new(tricut::farm::prepare::read(p, &world)?)),
        None => None,
    };
    let window = args.crop.unwrap_or(tricut::tables::film::Window::full(
        world.render.width,
        world.render.height,
    ));
    let mut header_part = tricut::farm::part_header(&world, &triplet, &window)?;
    let frame = frame::render(
        &world,
        &FrameOptions {
            progress: !args.quiet,
            validate: cfg!(debug_assertions),
            crop: args.crop,
            triplet,
            memory_limit: Some(memory_limit),
            prepared,
            // The discretisation estimate is part of what --stats reports.
            halves: args.stats.is_some(),
        },
    )?;
    // A Ctrl-C at the very end of the render: nothing is staged yet.
    tricut::interrupt::check()?;
    let mut png: Vec<PathBuf> = args.png.iter().cloned().collect();
    if format == ImageFormat::Png {
        png.insert(0, output.clone());
    }
    let mut header = exr_header(&world, &frame.stats);
    header.append(&mut header_part);
    let film_outputs = FilmOutputs {
        exr: (format == ImageFormat::Exr).then(|| output.clone()),
        png,
        header,
        exposure: args.exposure,
    };
    // Every output is staged first and all are renamed together: a failure on any of them
    // leaves none behind and every earlier file untouched.
    let mut staged = tricut::output::Staged::new();
    tricut::stages::film::run(&frame.film, &film_outputs, &mut staged)?;
    if let Some(p) = &args.stats {
        // The stats name the commit the binary was built from, beside its version.
        let mut v = serde_json::to_value(&frame.stats).map_err(|e| Error::io(p, e))?;
        if let Some(o) = v.as_object_mut() {
            o.insert("tricut_commit".into(), tricut::build_info::commit().into());
            // What `tricut merge` checks and weighs stats by.
            tricut::farm::stats_fields(
                o,
                &world,
                &args.frame.triplet.settings()?,
                &window,
                args.prepared.as_deref(),
            )?;
        }
        let text = serde_json::to_string_pretty(&v).map_err(|e| Error::io(p, e))?;
        staged.stage(p, |tmp| {
            std::fs::write(tmp, text.as_bytes()).map_err(|e| Error::io(p, e))
        })?;
    }
    if let Some(p) = &args.trace {
        let text = frame
            .profiler
            .trace_json(&format!("tricut render {}", args.scene.display()));
        staged.stage(p, |tmp| {
            std::fs::write(tmp, text.as_bytes()).map_err(|e| Error::io(p, e))
        })?;
    }
    // Staged files are removed when `staged` drops without a commit.
    tricut::interrupt::check()?;
    staged.commit()?;
    if let Some(a) = &frame.stats.auto {
        // Said even with -q: which method produced the image is part of the result.
        eprintln!("auto: chose {}: {}", a.chose, a.reason);
    }
    if !args.quiet {
        eprint!("{}", frame.profiler.table(frame.stats.seconds));
        let inside: Option<Vec<bool>> = args.crop.map(|w| {
            (0..frame.film.width * frame.film.height)
                .map(|p| w.contains(p as u32, frame.film.width as u32))
                .collect()
        });
        let achieved = tricut::progress::achieved(&frame.film, inside.as_deref());
        eprintln!("{}", tricut::progress::summary(frame.stats.method, &achieved));
        if let Some(d) = &frame.stats.discretisation {
            for line in tricut::stages::discretisation::summary(d, frame.stats.epsilon) {
                eprintln!("{line}");
            }
        }
        eprintln!(
            "{}: {}x{} {} spp, {} in {:.2} s, {} shadow rays -> {}",
            args.scene.display(),
            frame.stats.width,
            frame.stats.height,
            frame.stats.spp,
            frame.stats.method,
            frame.stats.seconds,
            frame.stats.counts.shadow_rays,
            output.display()
        );
    }
    Ok(())
}

fn info(args: &InfoArgs) -> Result<()> {
    let world = scene::load_scene(&args.scene, &args.frame.overrides.overrides())?;
    let settings = args.frame.triplet.settings()?;
    let limit = tricut::budget::memory_limit(args.frame.limits.memory_limit.as_deref())?;
    print!("{}", tricut::eval::info::describe(&world));
    let estimate = tricut::budget::estimate(&world, &settings);
    println!(
        "memory       ~{} estimated (largest: {}), limit {} ({})",
        tricut::budget::format_bytes(estimate.total()),
        estimate.largest().map_or("-", |p| p.0.as_str()),
        tricut::budget::format_bytes(limit.bytes),
        limit.source
    );
    for w in &world.warnings {
        println!("warning: {w}");
    }
    Ok(())
}

fn compare(args: &CompareArgs) -> Result<()> {
    use tricut::eval::{heatmap, metrics};
    if args.bits {
        return tricut::farm::merge::same_bits(&args.image, &args.reference);
    }
    let epsilons = if args.epsilon.is_empty() {
        vec![0.05]
    } else {
        args.epsilon.clone()
    };
    if let Some(e) = epsilons.iter().find(|e| !(e.is_finite() && **e > 0.0)) {
        return Err(Error::usage(format!("--epsilon {e}: must be a number > 0")));
    }
    if let Some(p) = &args.heatmap {
        check_output_path(p, "--heatmap")?;
        tricut::output::check_distinct(
            &[("--heatmap", p)],
            &[("image", &args.image), ("reference", &args.reference)],
        )?;
    }
    let (image, header) = tricut::output::exr::read_exr_with_header(&args.image)?;
    let reference = tricut::output::exr::read_exr(&args.reference)?;
    let (iname, rname) = (args.image.display().to_string(), args.reference.display().to_string());
    let iv = metrics::ImageView {
        name: &iname,
        width: image.width,
        height: image.height,
        rgb: &image.rgb,
    };
    let rv = metrics::ImageView {
        name: &rname,
        width: reference.width,
        height: reference.height,
        rgb: &reference.rgb,
    };
    let m = metrics::compare(&iv, &rv, &epsilons)?;
    // A tricut render's own intervals: its relerr layer at the α in its header.
    let relerr = image.channels.iter().find(|(n, _)| n == "relerr").map(|(_, v)| v);
    let alpha = header.iter().find_map(|(n, v)| match v {
        tricut::output::exr::HeaderValue::F64(a) if n == "tricut.alpha" => Some(*a),
        _ => None,
    });
    let interval = match (relerr, alpha) {
        (Some(relerr), Some(alpha)) => metrics::interval_check(&iv, &rv, relerr, alpha)?,
        _ => None,
    };
    if let Some(p) = &args.heatmap {
        let errors = metrics::relative_luminance_errors(&iv, &rv)?;
        let h = heatmap::draw(image.width, image.height, &errors);
        tricut::output::png::write_png_rgb8(p, h.width, h.height, &h.rgb8)?;
    }
    if args.json {
        let mut value = serde_json::to_value(&m).map_err(|e| Error::usage(format!("JSON: {e}")))?;
        if let (Some(c), Some(obj)) = (interval, value.as_object_mut()) {
            let c = serde_json::to_value(c).map_err(|e| Error::usage(format!("JSON: {e}")))?;
            obj.insert("own_interval".into(), c);
        }
        let text = serde_json::to_string_pretty(&value).map_err(|e| Error::usage(format!("JSON: {e}")))?;
        println!("{text}");
    } else {
        print!("{}", metrics::describe(&m, &iname, &rname));
        if let Some(c) = &interval {
            print!("{}", metrics::describe_interval(c));
        }
    }
    Ok(())
}

/// Quotes a word for a POSIX shell when it needs it.
fn shell_word(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

fn bench(args: &BenchArgs) -> Result<()> {
    use tricut::eval::bench::{self, BenchOptions};
    let list = |v: &[f64], default: &[f64]| if v.is_empty() { default.to_vec() } else { v.to_vec() };
    let epsilons = list(&args.epsilons, &bench::DEFAULT_EPSILONS);
    let max_errors = list(&args.max_errors, &bench::DEFAULT_MAX_ERRORS);
    let lightcut_errors = list(&args.lightcut_errors, &bench::DEFAULT_LIGHTCUT_ERRORS);
    let report = args.report.clone().unwrap_or_else(|| args.out.join("BENCHMARKS.md"));
    let overrides = args.overrides();
    // The one command that reproduces the run: every setting spelled out, defaults included.
    let join = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
    let mut words: Vec<String> = vec!["tricut".into(), "bench".into()];
    words.extend(args.scenes.iter().map(|p| p.display().to_string()));
    words.extend([
        "--out".into(),
        args.out.display().to_string(),
        "--reps".into(),
        args.reps.to_string(),
        "--rep-budget".into(),
        args.rep_budget.to_string(),
        "--epsilons".into(),
        join(&epsilons),
        "--max-errors".into(),
        join(&max_errors),
        "--lightcut-errors".into(),
        join(&lightcut_errors),
    ]);
    if let Some(t) = args.threads {
        words.extend(["--threads".into(), t.to_string()]);
    }
    words.extend(["--report".into(), report.display().to_string()]);
    if let Some(h) = &args.html {
        words.extend(["--html".into(), h.display().to_string()]);
    }
    if !args.sizes.is_empty() {
        let sizes: Vec<String> = args.sizes.iter().map(u32::to_string).collect();
        words.extend(["--sizes".into(), sizes.join(",")]);
    }
    if args.discretisation {
        words.extend([
            "--discretisation".into(),
            "--discretisation-seeds".into(),
            args.discretisation_seeds.to_string(),
        ]);
    }
    let c = &args.counts;
    words.extend(flag_words(args.image.flags().into_iter().chain([
        ("--alpha", args.alpha.map(|v| v.to_string())),
        ("--max-cut", c.max_cut.map(|v| v.to_string())),
        ("--vpls", c.vpls.map(|v| v.to_string())),
        ("--irradiance-points", c.irradiance_points.map(|v| v.to_string())),
    ])));
    let opts = BenchOptions {
        out: args.out.clone(),
        reps: args.reps,
        epsilons,
        max_errors,
        lightcut_errors,
        report,
        overrides,
        command: words.iter().map(|w| shell_word(w)).collect::<Vec<_>>().join(" "),
        progress: true,
        rep_budget: args.rep_budget,
        sizes: args.sizes.clone(),
        html: args.html.clone(),
        discretisation: args.discretisation,
        discretisation_seeds: args.discretisation_seeds,
    };
    with_threads(args.threads, || bench::run(&args.scenes, &opts)).map(|_| ())
}

/// `(flag, value)` pairs as command-line words, `--flag value` for each flag with a value.
fn flag_words<'a>(flags: impl IntoIterator<Item = (&'a str, Option<String>)>) -> Vec<String> {
    flags
        .into_iter()
        .filter_map(|(flag, v)| Some([flag.to_string(), v?]))
        .flatten()
        .collect()
}

/// The override flags as command-line words, for the scripts `plan` writes.
fn override_words(o: &OverrideArgs) -> Vec<String> {
    let c = &o.counts;
    flag_words(o.image.flags().into_iter().chain([
        ("--method", o.method.clone()),
        ("--epsilon", o.epsilon.map(|v| v.to_string())),
        ("--alpha", o.alpha.map(|v| v.to_string())),
        ("--max-error", o.max_error.map(|v| v.to_string())),
        ("--jb-irradiance", o.jb_irradiance.clone()),
        ("--lightcut-error", o.lightcut_error.map(|v| v.to_string())),
        ("--vpls", c.vpls.map(|v| v.to_string())),
        ("--irradiance-points", c.irradiance_points.map(|v| v.to_string())),
        ("--max-cut", c.max_cut.map(|v| v.to_string())),
    ]))
}

fn plan(args: &PlanArgs) -> Result<()> {
    let world = scene::load_scene(&args.scene, &args.overrides.overrides())?;
    let slurm = args.slurm.as_ref().map(|dir| tricut::farm::plan::SlurmOptions {
        dir: dir.clone(),
        scene: args.scene.clone(),
        tricut: args.tricut.clone(),
        args: override_words(&args.overrides),
        cpus: args.cpus_per_task,
        output: default_output(&args.scene).display().to_string(),
    });
    tricut::farm::plan::run(&world, args.windows, slurm, !args.relative)
}

fn prepare(args: &PrepareArgs) -> Result<()> {
    tricut::interrupt::install()?;
    let world = scene::load_scene(&args.scene, &args.overrides.overrides())?;
    check_output_path(&args.output, "--output")?;
    if let Some(p) = &args.stats {
        check_output_path(p, "--stats")?;
    }
    let memory_limit = tricut::budget::memory_limit(args.limits.memory_limit.as_deref())?;
    tricut::farm::prepare::run(
        &world,
        &args.output,
        args.stats.as_deref(),
        &FrameOptions {
            progress: !args.quiet,
            validate: cfg!(debug_assertions),
            memory_limit: Some(memory_limit),
            // The points' half-set weights go into the file, so that `render --prepared
            // --stats` can report the discretisation estimate.
            halves: true,
            ..FrameOptions::default()
        },
    )
}

fn merge(args: &MergeArgs) -> Result<()> {
    check_output_path(&args.output, "--output")?;
    if let Some(p) = &args.stats {
        check_output_path(p, "--stats")?;
    }
    tricut::farm::merge::run_cli(&args.parts, &args.output, args.stats.as_deref(), args.allow_holes)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => with_threads(a.frame.limits.threads, || render(a)),
        Command::Info(a) => with_threads(a.frame.limits.threads, || info(a)),
        Command::Compare(a) => compare(a),
        Command::Bench(a) => bench(a),
        Command::Export { scene, output, .. } => tricut::scene::mitsuba::export(scene, output),
        Command::Plan(a) => plan(a),
        Command::Prepare(a) => with_threads(a.limits.threads, || prepare(a)),
        Command::Merge(a) => merge(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tricut: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
