//! The `tricut` command line: `render`, `info`, `compare`, `bench`. Only argument handling
//! lives here; the work is in the library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

use tricut::error::{Error, Result};
use tricut::frame::{self, FrameOptions};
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
    /// Compare an image against a reference (DESIGN.md §6): relMSE, RMSE, fraction of lit
    /// pixels within ε, largest relative error, bias; optionally a false-colour heat map.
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
}

#[derive(Args)]
struct BenchArgs {
    /// Scene files (TOML).
    #[arg(required = true)]
    scenes: Vec<PathBuf>,
    /// Output directory (results, plots, the reference cache in OUT/cache).
    #[arg(long, default_value = "bench-results")]
    out: PathBuf,
    /// Runs per setting (the median time is reported).
    #[arg(long, default_value_t = 3)]
    reps: u32,
    /// Seconds: a setting whose runs add up to this gets no further repetition (at least
    /// one run; the row says how many it got).
    #[arg(long, default_value_t = 60.0)]
    rep_budget: f64,
    /// Triplet ε sweep, comma-separated [default: 0.01,0.02,0.05,0.1].
    #[arg(long, value_delimiter = ',')]
    epsilons: Vec<f64>,
    /// Jensen–Buhler max_error sweep, comma-separated [default: 0.01,0.05,0.2,0.5,1,2].
    #[arg(long, value_delimiter = ',')]
    max_errors: Vec<f64>,
    /// Worker threads (default: every core).
    #[arg(long)]
    threads: Option<usize>,
    /// The Markdown report [default: OUT/BENCHMARKS.md].
    #[arg(long)]
    report: Option<PathBuf>,
    #[command(flatten)]
    overrides: OverrideArgs,
}

/// Values that override the scene file.
#[derive(Args, Clone, Default)]
struct OverrideArgs {
    /// Image width in pixels.
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels.
    #[arg(long)]
    height: Option<u32>,
    /// Shading points per pixel.
    #[arg(long)]
    spp: Option<u32>,
    /// Seed of every random choice.
    #[arg(long)]
    seed: Option<u64>,
    /// triplet | reference | jensen-buhler.
    #[arg(long)]
    method: Option<String>,
    /// Relative error bound ε (triplet).
    #[arg(long)]
    epsilon: Option<f64>,
    /// Confidence level α (triplet).
    #[arg(long)]
    alpha: Option<f64>,
    /// Solid-angle criterion A/d² of the irradiance hierarchy (jensen-buhler).
    #[arg(long)]
    max_error: Option<f64>,
    /// Maximum cut size per pixel (triplet).
    #[arg(long)]
    max_cut: Option<u32>,
    /// VPLs in total.
    #[arg(long)]
    vpls: Option<u32>,
    /// Irradiance points before culling.
    #[arg(long)]
    irradiance_points: Option<u32>,
}

impl OverrideArgs {
    fn overrides(&self) -> Overrides {
        Overrides {
            width: self.width,
            height: self.height,
            spp: self.spp,
            seed: self.seed,
            method: self.method.clone(),
            epsilon: self.epsilon,
            alpha: self.alpha,
            max_error: self.max_error,
            vpls: self.vpls,
            irradiance_points: self.irradiance_points,
            max_cut: self.max_cut,
        }
    }
}

#[derive(Args)]
struct RenderArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    /// Output EXR (default: the scene's name with .exr, in the current directory).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Also write a tone-mapped sRGB PNG preview here.
    #[arg(long)]
    png: Option<PathBuf>,
    /// PNG exposure multiplier (default: chosen from the image).
    #[arg(long)]
    exposure: Option<f32>,
    /// Write counts, culling figures and per-stage times as JSON here.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Write one span per stage call in the Chrome trace-event format here (open it in
    /// Perfetto or chrome://tracing).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Render only the window X0,Y0,X1,Y1 (pixels, half-open); the rest of the image stays 0.
    #[arg(long, value_parser = parse_crop)]
    crop: Option<tricut::tables::film::Window>,
    /// No progress bar and no stage table.
    #[arg(short, long)]
    quiet: bool,
    /// Refuse a render whose tables are estimated to need more memory than this (e.g. 8GiB,
    /// 512MiB, 2GB; default: TRICUT_MEMORY_LIMIT, else 75% of physical memory).
    #[arg(long)]
    memory_limit: Option<String>,
    #[command(flatten)]
    overrides: OverrideArgs,
    #[command(flatten)]
    triplet: TripletArgs,
}

/// Settings of the triplet method that are not scene keys.
#[derive(Args, Clone)]
struct TripletArgs {
    /// Samples per triplet n_j.
    #[arg(long, default_value_t = TripletSettings::default().samples)]
    samples: u32,
    /// sigma_j = max(sample std, SIGMA_FLOOR * e_j).
    #[arg(long, default_value_t = TripletSettings::default().sigma_floor)]
    sigma_floor: f64,
    /// Split rule: diagonal (Multidimensional Lightcuts) or child-bound (smallest sum of the
    /// children's squared bounds).
    #[arg(long, default_value = "diagonal")]
    split: String,
    /// Give every pixel its own (L, I) sample streams instead of sharing them.
    #[arg(long)]
    no_share: bool,
    /// (L, I) sample cache capacity, entries.
    #[arg(long, default_value_t = TripletSettings::default().cache_capacity)]
    cache_capacity: usize,
    /// Pixels per tile (bands of whole rows).
    #[arg(long, default_value_t = TripletSettings::default().tile_pixels)]
    tile_pixels: u32,
    /// Each round pops max(1, cut size / POP_DIVISOR) triplets per pixel.
    #[arg(long, default_value_t = TripletSettings::default().pop_divisor)]
    pop_divisor: u32,
    /// Absolute floor of the stopping test, as a fraction of the scene's radiance scale.
    #[arg(long, default_value_t = TripletSettings::default().dark_floor)]
    dark_floor: f64,
    /// Fresh samples per triplet for the final estimate of each pixel's fixed cut (0: keep
    /// the refinement's estimates, which optional stopping biases low).
    #[arg(long, default_value_t = TripletSettings::default().final_samples)]
    final_samples: u32,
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
        if !(self.dark_floor.is_finite() && self.dark_floor >= 0.0) {
            return Err(Error::usage(format!(
                "--dark-floor {}: must be a number >= 0",
                self.dark_floor
            )));
        }
        if self.tile_pixels == 0 || self.pop_divisor == 0 {
            return Err(Error::usage("--tile-pixels and --pop-divisor must be at least 1"));
        }
        Ok(TripletSettings {
            samples: self.samples,
            sigma_floor: self.sigma_floor,
            split,
            share: !self.no_share,
            cache_capacity: self.cache_capacity,
            tile_pixels: self.tile_pixels,
            pop_divisor: self.pop_divisor,
            dark_floor: self.dark_floor,
            final_samples: self.final_samples,
        })
    }
}

#[derive(Args)]
struct InfoArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    /// As for `render`: the limit the memory estimate is compared with.
    #[arg(long)]
    memory_limit: Option<String>,
    #[command(flatten)]
    overrides: OverrideArgs,
    #[command(flatten)]
    triplet: TripletArgs,
}

fn parse_crop(s: &str) -> std::result::Result<tricut::tables::film::Window, String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|t| t.trim().parse::<u32>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| format!("{s:?}: {e}; expected X0,Y0,X1,Y1"))?;
    match v[..] {
        [x0, y0, x1, y1] => Ok(tricut::tables::film::Window { x0, y0, x1, y1 }),
        _ => Err(format!("{s:?}: expected four numbers X0,Y0,X1,Y1")),
    }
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

fn render(args: &RenderArgs) -> Result<()> {
    // Only `render` catches Ctrl-C (it has outputs to protect); `info` writes nothing and
    // keeps the default action, so Ctrl-C ends it at once.
    tricut::interrupt::install()?;
    let world = scene::load_scene(&args.scene, &args.overrides.overrides())?;
    let output = args.output.clone().unwrap_or_else(|| default_output(&args.scene));
    check_output_path(&output, "--output")?;
    if let Some(p) = &args.png {
        check_output_path(p, "--png")?;
    }
    if let Some(p) = &args.stats {
        check_output_path(p, "--stats")?;
    }
    if let Some(p) = &args.trace {
        check_output_path(p, "--trace")?;
    }
    if let Some(e) = args.exposure
        && !(e.is_finite() && e > 0.0)
    {
        return Err(Error::usage(format!("--exposure {e}: must be a positive number")));
    }
    let memory_limit = tricut::budget::memory_limit(args.memory_limit.as_deref())?;
    for w in &world.warnings {
        eprintln!("warning: {w}");
    }
    let frame = frame::render(
        &world,
        &FrameOptions {
            progress: !args.quiet,
            validate: cfg!(debug_assertions),
            crop: args.crop,
            triplet: args.triplet.settings()?,
            memory_limit: Some(memory_limit),
        },
    )?;
    // A Ctrl-C at the very end of the render: nothing is staged yet.
    tricut::interrupt::check()?;
    let outputs = FilmOutputs {
        exr: Some(output.clone()),
        png: args.png.clone(),
        exposure: args.exposure,
    };
    // Every output is staged first and all are renamed together: a failure on any of them
    // leaves none behind and every earlier file untouched.
    let mut staged = tricut::output::Staged::new();
    tricut::stages::film::run(&frame.film, &outputs, &mut staged)?;
    if let Some(p) = &args.stats {
        let text = frame::stats_json(&frame.stats).map_err(|e| Error::io(p, e))?;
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
    if !args.quiet {
        eprint!("{}", frame.profiler.table(frame.stats.seconds));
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
    let world = scene::load_scene(&args.scene, &args.overrides.overrides())?;
    print!("{}", tricut::frame::describe(&world));
    let settings = args.triplet.settings()?;
    let estimate = tricut::budget::estimate(&world, &settings);
    let limit = tricut::budget::memory_limit(args.memory_limit.as_deref())?;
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
    }
    let image = tricut::output::exr::read_exr(&args.image)?;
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
    if let Some(p) = &args.heatmap {
        let errors = metrics::relative_luminance_errors(&iv, &rv)?;
        let h = heatmap::draw(image.width, image.height, &errors);
        tricut::output::png::write_png_rgb8(p, h.width, h.height, &h.rgb8)?;
    }
    if args.json {
        let text = serde_json::to_string_pretty(&m).map_err(|e| Error::usage(format!("JSON: {e}")))?;
        println!("{text}");
    } else {
        print!("{}", metrics::describe(&m, &iname, &rname));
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
    let report = args.report.clone().unwrap_or_else(|| args.out.join("BENCHMARKS.md"));
    let overrides = args.overrides.overrides();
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
    ]);
    if let Some(t) = args.threads {
        words.extend(["--threads".into(), t.to_string()]);
    }
    words.extend(["--report".into(), report.display().to_string()]);
    let o = &args.overrides;
    for (flag, v) in [
        ("--width", o.width.map(|v| v.to_string())),
        ("--height", o.height.map(|v| v.to_string())),
        ("--spp", o.spp.map(|v| v.to_string())),
        ("--seed", o.seed.map(|v| v.to_string())),
        ("--method", o.method.clone()),
        ("--epsilon", o.epsilon.map(|v| v.to_string())),
        ("--max-error", o.max_error.map(|v| v.to_string())),
        ("--alpha", o.alpha.map(|v| v.to_string())),
        ("--max-cut", o.max_cut.map(|v| v.to_string())),
        ("--vpls", o.vpls.map(|v| v.to_string())),
        ("--irradiance-points", o.irradiance_points.map(|v| v.to_string())),
    ] {
        if let Some(v) = v {
            words.extend([flag.to_string(), v]);
        }
    }
    let opts = BenchOptions {
        out: args.out.clone(),
        reps: args.reps,
        epsilons,
        max_errors,
        report,
        overrides,
        command: words.iter().map(|w| shell_word(w)).collect::<Vec<_>>().join(" "),
        progress: true,
        rep_budget: args.rep_budget,
    };
    match args.threads {
        Some(0) => Err(Error::usage("--threads 0: must be at least 1")),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| Error::usage(format!("--threads {n}: {e}")))?;
            pool.install(|| bench::run(&args.scenes, &opts)).map(|_| ())
        }
        None => bench::run(&args.scenes, &opts).map(|_| ()),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => render(a),
        Command::Info(a) => info(a),
        Command::Compare(a) => compare(a),
        Command::Bench(a) => bench(a),
        Command::Export { scene, output, .. } => tricut::scene::mitsuba::export(scene, output),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tricut: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
