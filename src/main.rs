//! The `tricut` command line: `render`, `info`. Only argument handling lives here; the work
//! is in the library.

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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => render(a),
        Command::Info(a) => info(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tricut: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
