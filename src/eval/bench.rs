//! `tricut bench`: run time against error for every method on the same points, against the
//! same exact reference (docs/design.md §3, §6), with the calibration of the triplet method.
//!
//! For each scene: load it, compute the exact reference (method `reference`) or reuse it from
//! `OUT/cache/<key>.exr`, then sweep each method's knob — the triplet's ε, Jensen–Buhler's
//! `max_error` for each of its two irradiance variants (light cuts, then the exact gather:
//! rows `jensen-buhler` and `jensen-buhler-exact`) — with `reps` runs per setting, and compare
//! every image with the reference. The key ([`reference_key`]) is a 64-bit FNV-1a hash of
//! everything that changes the reference image. Results go to `results.csv`, `results.json`, two SVG plots and a Markdown
//! report, written together at the end ([`crate::output::Staged`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::metrics::{self, ImageView, Metrics};
pub use super::results::{BenchResults, Discretisation, ErrorSummary, Machine, ReferenceInfo, Row, SceneResult};
use crate::error::{Error, Result};
use crate::frame::{self, FrameOptions};
use crate::output::{self, Staged};
use crate::scene::{self, JbIrradiance, Method, Overrides, World};

/// Default sweep of the triplet's ε, which the calibration table reads (0.005 cost
/// ~2.5× the time of 0.01 on the bench scenes, 2026-12-14, and is left to `--epsilons`).
pub const DEFAULT_EPSILONS: [f64; 4] = [0.01, 0.02, 0.05, 0.1];
/// Default sweep of Jensen–Buhler's `max_error` (the solid-angle criterion `A/d²`). Its
/// relMSE spans ~1e-9 (0.01) to ~1e-4 (0.2) on the bunny, while the triplet's at ε 0.01–0.1
/// spans ~1e-5 to ~1e-3: the large values put the two curves over the same range, where
/// they can be compared at equal error.
pub const DEFAULT_MAX_ERRORS: [f64; 6] = [0.01, 0.05, 0.2, 0.5, 1.0, 2.0];

/// 64-bit FNV-1a (Fowler, Noll, Vo; offset basis 14695981039346656037, prime 2⁴⁰ + 2⁸ + 0xb3).
/// Not cryptographic: it only has to tell different inputs apart by accident, not by design.
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    pub fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    pub fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }

    /// Length-prefixed, so that ("ab", "c") and ("a", "bc") differ.
    pub fn field(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.bytes(b);
    }

    #[must_use]
    pub fn finish(self) -> u64 {
        self.0
    }
}

/// The cache key of `world`'s exact reference: a hash of tricut's version, the bytes of every
/// file the loader read ([`World::inputs`]: scene, meshes, environment maps — not their paths,
/// so an identical copy elsewhere shares the key), every override except the method and its
/// knobs (the reference ignores them), and the resolved resolution, spp, seed, VPL count,
/// bounces, clamp and irradiance point count.
///
/// A change to tricut's code without a version bump keeps the key: clear `OUT/cache` then.
///
/// # Errors
/// An I/O error naming an input file that can no longer be read.
pub fn reference_key(world: &World, overrides: &Overrides) -> Result<u64> {
    let mut h = Fnv1a::default();
    h.field(b"tricut exact reference, cache format 1");
    h.field(env!("CARGO_PKG_VERSION").as_bytes());
    h.u64(world.inputs.len() as u64);
    for p in &world.inputs {
        let bytes = std::fs::read(p).map_err(|e| Error::io(p, format!("cannot read for the cache key: {e}")))?;
        h.field(&bytes);
    }
    let mut ov = overrides.clone();
    ov.method = None;
    ov.epsilon = None;
    ov.max_error = None;
    ov.jb_irradiance = None;
    ov.lightcut_error = None;
    h.field(format!("{ov:?}").as_bytes());
    let r = &world.render;
    for v in [
        u64::from(r.width),
        u64::from(r.height),
        u64::from(r.spp),
        r.seed,
        u64::from(world.vpls.count),
        u64::from(world.vpls.bounces),
        u64::from(world.vpls.clamp.to_bits()),
        u64::from(world.irradiance_count),
    ] {
        h.u64(v);
    }
    Ok(h.finish())
}

/// Reads the CPU model and logical core count.
#[must_use]
pub fn machine() -> Machine {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let cpu = info
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map_or_else(|| "unknown".to_string(), |(_, v)| v.trim().to_string());
    let listed = info.lines().filter(|l| l.starts_with("processor")).count();
    let cores = if listed > 0 {
        listed
    } else {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    };
    Machine { cpu, cores }
}

/// The commit tricut was built from ([`crate::build_info::commit`]: recorded at build time,
/// `-dirty` when tracked files differed, "unknown" without git).
#[must_use]
pub fn commit() -> String {
    crate::build_info::commit()
}

/// ISO 8601 UTC of a Unix time in seconds, e.g. `2026-12-14T05:53:50Z`.
///
/// The civil date from the day count follows H. Hinnant's `civil_from_days` (the proleptic
/// Gregorian calendar in 400-year eras of 146097 days), written out here.
#[must_use]
pub fn iso_utc(unix_seconds: i64) -> String {
    let days = unix_seconds.div_euclid(86_400);
    let secs = unix_seconds.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

/// The current time as [`iso_utc`].
#[must_use]
pub fn now_utc() -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64);
    iso_utc(s)
}

/// How to run a benchmark.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub out: PathBuf,
    pub reps: u32,
    pub epsilons: Vec<f64>,
    pub max_errors: Vec<f64>,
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

/// Scenes whose dense reference (`--discretisation`) gets 4× the irradiance points instead of
/// 8×: their reference alone takes 10 minutes or more on 2 cores, and the dense one costs about
/// the factor times that.
pub const FOUR_TIMES_DENSE: [&str; 1] = ["bunny-skimmilk-paper"];

/// The factor of irradiance points of `world`'s dense reference: 8, or 4 for the scenes of
/// [`FOUR_TIMES_DENSE`] (by file stem).
#[must_use]
pub fn dense_factor(world: &World) -> u32 {
    let stem = world.source.file_stem().map(|s| s.to_string_lossy().into_owned());
    if stem.is_some_and(|s| FOUR_TIMES_DENSE.contains(&s.as_str())) {
        4
    } else {
        8
    }
}

/// User + system CPU seconds the process has used so far, every thread included
/// (`getrusage(RUSAGE_SELF)`); `None` if the call fails. A render's CPU time is the difference
/// of two readings around it: the bench renders one image at a time in this process, so the
/// difference is that render's (and nothing else's but the few idle wake-ups of the pool).
#[must_use]
pub fn cpu_seconds() -> Option<f64> {
    use nix::sys::resource::{UsageWho, getrusage};
    let u = getrusage(UsageWho::RUSAGE_SELF).ok()?;
    let secs = |t: nix::sys::time::TimeVal| t.tv_sec() as f64 + t.tv_usec() as f64 * 1e-6;
    Some(secs(u.user_time()) + secs(u.system_time()))
}

/// One frame render with its wall and CPU seconds.
fn render_timed(world: &World) -> Result<(frame::Frame, f64, Option<f64>)> {
    let c0 = cpu_seconds();
    let t0 = Instant::now();
    let f = frame::render(world, &FrameOptions::default())?;
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (c0, cpu_seconds()) {
        (Some(a), Some(b)) => Some((b - a).max(0.0)),
        _ => None,
    };
    Ok((f, wall, cpu))
}

/// The method's samples ([`Row::samples`]): the triplet's samples, jensen-buhler's R_d terms,
/// nothing for the reference.
fn samples_of(stats: &frame::FrameStats) -> Option<u64> {
    if let Some(t) = &stats.triplet {
        return Some(t.samples);
    }
    stats
        .jensen_buhler
        .as_ref()
        .map(|j| j.nodes_approximated + j.points_summed)
}

/// The sizes of the sweep entry `size` for a scene of `width` × `height`: the longer side is
/// `size`, the other keeps the aspect (rounded, at least 1).
#[must_use]
pub fn sweep_resolution(width: u32, height: u32, size: u32) -> (u32, u32) {
    let other = |a: u32, b: u32| ((f64::from(size) * f64::from(a) / f64::from(b)).round() as u32).max(1);
    if width >= height {
        (size, other(height, width))
    } else {
        (other(width, height), size)
    }
}

fn check_options(opts: &BenchOptions) -> Result<()> {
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

/// Sorted copy's median (mean of the middle two for an even count), min and max.
fn median_min_max(times: &[f64]) -> (f64, f64, f64) {
    let mut t = times.to_vec();
    t.sort_by(f64::total_cmp);
    let n = t.len();
    let med = if n % 2 == 1 {
        t[n / 2]
    } else {
        0.5 * (t[n / 2 - 1] + t[n / 2])
    };
    (med, t[0], t[n - 1])
}

/// The ε values a row's comparison reports: its own (if any), then the run's.
fn epsilons_for(own: Option<f64>, calibration: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = own.into_iter().collect();
    for &e in calibration {
        if !v.contains(&e) {
            v.push(e);
        }
    }
    v
}

fn progress(opts: &BenchOptions, msg: impl std::fmt::Display) {
    if opts.progress {
        eprintln!("bench: {msg}");
    }
}

/// The reference of `world` from the cache, or rendered now and stored there.
fn reference(
    world: &World,
    key: u64,
    opts: &BenchOptions,
    machine_info: &Machine,
    commit_id: &str,
) -> Result<(Vec<[f32; 3]>, ReferenceInfo)> {
    let cache = opts.out.join("cache");
    let exr = cache.join(format!("{key:016x}.exr"));
    let side = cache.join(format!("{key:016x}.json"));
    let (w, h) = (world.render.width as usize, world.render.height as usize);
    if exr.is_file() && side.is_file() {
        let img = output::exr::read_exr(&exr);
        let info = std::fs::read_to_string(&side)
            .ok()
            .and_then(|t| serde_json::from_str::<ReferenceInfo>(&t).ok());
        match (img, info) {
            (Ok(img), Some(mut info)) if (img.width, img.height) == (w, h) => {
                progress(
                    opts,
                    format_args!(
                        "{}: reference reused from the cache {} (measured {} s on {})",
                        world.source.display(),
                        exr.display(),
                        info.seconds,
                        info.date
                    ),
                );
                info.cached = true;
                info.exr = exr;
                return Ok((img.rgb, info));
            }
            _ => progress(
                opts,
                format_args!(
                    "{}: cache entry {} unreadable; rendering again",
                    world.source.display(),
                    exr.display()
                ),
            ),
        }
    }
    progress(
        opts,
        format_args!(
            "{}: rendering the exact reference (key {key:016x})",
            world.source.display()
        ),
    );
    let mut rw = world.clone();
    rw.method.method = Method::Reference;
    let (f, seconds, cpu_seconds) = render_timed(&rw)?;
    let rgb = f.film.rgb_f32();
    let info = ReferenceInfo {
        seconds,
        date: now_utc(),
        machine: machine_info.clone(),
        threads: rayon::current_num_threads(),
        commit: commit_id.to_string(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        shadow_rays: f.stats.counts.shadow_rays,
        cpu_seconds,
        stages: f.stats.stages.clone(),
        cached: false,
        exr: exr.clone(),
    };
    std::fs::create_dir_all(&cache).map_err(|e| Error::io(&cache, e))?;
    let text = serde_json::to_string_pretty(&info).map_err(|e| Error::io(&side, e))?;
    // The EXR and its sidecar land together: a cache entry is never half there.
    let mut staged = Staged::new();
    staged.stage(&exr, |tmp| output::exr::write_exr(tmp, w, h, &rgb, &[]))?;
    staged.stage(&side, |tmp| {
        std::fs::write(tmp, text.as_bytes()).map_err(|e| Error::io(&side, e))
    })?;
    staged.commit()?;
    progress(
        opts,
        format_args!(
            "{}: reference took {seconds:.3} s -> {}",
            world.source.display(),
            exr.display()
        ),
    );
    Ok((rgb, info))
}

/// The method's name in the rows: `jensen-buhler` is the light-cut variant (the default),
/// `jensen-buhler-exact` the one whose E_i is the exact gather.
#[must_use]
pub fn method_name(world: &World) -> &'static str {
    match (world.method.method, world.method.irradiance) {
        (Method::JensenBuhler, JbIrradiance::Exact) => "jensen-buhler-exact",
        (m, _) => m.name(),
    }
}

/// What the reps of one setting measured, for [`row`].
struct Measured {
    reps: u32,
    /// Median, min and max wall seconds.
    times: (f64, f64, f64),
    cpu_median: Option<f64>,
    shadow_rays: u64,
    samples: Option<u64>,
    triplets: Option<u64>,
    mean_cut: Option<f64>,
    deterministic: bool,
}

/// Runs one method setting `reps` times and compares it with the reference.
fn measure(
    world: &World,
    reference: &ImageView,
    opts: &BenchOptions,
    knob: (&'static str, f64),
    label: &str,
) -> Result<Row> {
    let mut times = Vec::with_capacity(opts.reps as usize);
    let mut cpus = Vec::with_capacity(opts.reps as usize);
    let mut first: Option<(Vec<[f32; 3]>, frame::FrameStats)> = None;
    let mut deterministic = true;
    for rep in 0..opts.reps {
        if rep > 0 && times.iter().sum::<f64>() >= opts.rep_budget {
            break;
        }
        let (f, dt, cpu) = render_timed(world)?;
        times.push(dt);
        cpus.push(cpu);
        progress(
            opts,
            format_args!(
                "{label}: {} {}={} rep {}/{}: {dt:.3} s",
                method_name(world),
                knob.0,
                knob.1,
                rep + 1,
                opts.reps
            ),
        );
        let rgb = f.film.rgb_f32();
        match &first {
            None => first = Some((rgb, f.stats)),
            Some((r0, _)) => {
                deterministic &= r0
                    .iter()
                    .flatten()
                    .map(|v| v.to_bits())
                    .eq(rgb.iter().flatten().map(|v| v.to_bits()));
            }
        }
    }
    let (rgb, stats) = first.expect("reps >= 1");
    let own = (world.method.method == Method::Triplet).then_some(knob.1);
    let eps = epsilons_for(own, &opts.epsilons);
    let img = ImageView {
        name: label,
        width: reference.width,
        height: reference.height,
        rgb: &rgb,
    };
    let m = metrics::compare(&img, reference, &eps)?;
    let cpu_median = cpus
        .iter()
        .copied()
        .collect::<Option<Vec<f64>>>()
        .map(|c| median_min_max(&c).0);
    let t = stats.triplet.as_ref();
    let mut out = row(
        world,
        &m,
        &opts.epsilons,
        (method_name(world), knob.0, Some(knob.1)),
        &Measured {
            reps: times.len() as u32,
            times: median_min_max(&times),
            cpu_median,
            shadow_rays: stats.counts.shadow_rays,
            samples: samples_of(&stats),
            triplets: t.map(|t| t.triplets_created),
            mean_cut: t.map(|t| t.mean_cut),
            deterministic,
        },
    );
    out.stages = stats.stages;
    if opts.html.is_some() {
        out.image = Some(std::sync::Arc::new(rgb));
    }
    Ok(out)
}

fn row(
    world: &World,
    m: &Metrics,
    calibration: &[f64],
    (method, knob_name, knob): (&'static str, &'static str, Option<f64>),
    me: &Measured,
) -> Row {
    let own = if method == "triplet" { knob } else { None };
    let pixels = u64::from(world.render.width) * u64::from(world.render.height);
    let (time_median, time_min, time_max) = me.times;
    let per_pixel = |v: f64| v / pixels.max(1) as f64;
    Row {
        date: now_utc(),
        scene: world.source.display().to_string(),
        method,
        knob_name,
        knob,
        reps: me.reps,
        time_median,
        time_min,
        time_max,
        cpu_median: me.cpu_median,
        pixels,
        time_per_pixel_us: per_pixel(time_median) * 1e6,
        samples_per_pixel: me.samples.map(|n| per_pixel(n as f64)),
        core_us_per_sample: match (me.cpu_median, me.samples) {
            (Some(c), Some(n)) if n > 0 => Some(c / n as f64 * 1e6),
            _ => None,
        },
        shadow_rays_per_pixel: per_pixel(me.shadow_rays as f64),
        relmse: m.relmse,
        rmse: m.rmse,
        within_own: own.and_then(|e| m.within_fraction(e)),
        within: calibration
            .iter()
            .map(|e| m.within_fraction(*e).unwrap_or(f64::NAN))
            .collect(),
        max_rel_error: m.max_rel_error,
        bias_rel: m.bias_rel,
        bias_abs: m.bias_abs,
        lit: m.lit,
        shadow_rays: me.shadow_rays,
        samples: me.samples,
        triplets: me.triplets,
        mean_cut: me.mean_cut,
        deterministic: me.deterministic,
        stages: Vec::new(),
        image: None,
    }
}

/// `image` judged against `reference` in the figures of [`ErrorSummary`].
fn summary(image: &ImageView, reference: &ImageView, epsilons: &[f64]) -> Result<ErrorSummary> {
    let m = metrics::compare(image, reference, epsilons)?;
    Ok(ErrorSummary {
        relmse: m.relmse,
        within: epsilons
            .iter()
            .map(|e| m.within_fraction(*e).unwrap_or(f64::NAN))
            .collect(),
        max_rel_error: m.max_rel_error,
        bias_rel: m.bias_rel,
    })
}

/// The reference's own error (`--discretisation`): a reference with [`dense_factor`] × the
/// irradiance points, and references from the next `opts.discretisation_seeds` seeds, each
/// from the cache or rendered now (and cached) like the run's reference.
fn discretisation(
    world: &World,
    overrides: &Overrides,
    reference: &ImageView,
    opts: &BenchOptions,
    machine_info: &Machine,
    commit_id: &str,
) -> Result<Discretisation> {
    let factor = dense_factor(world);
    let mut ov = overrides.clone();
    ov.irradiance_points = Some(world.irradiance_count.saturating_mul(factor));
    let dense_world = scene::load_scene(&world.source, &ov)?;
    let key = reference_key(&dense_world, &ov)?;
    progress(
        opts,
        format_args!(
            "{}: dense reference, {factor}× the irradiance points ({} of {})",
            world.source.display(),
            dense_world.irradiance_count,
            world.irradiance_count
        ),
    );
    let (dense_rgb, dense) = self::reference(&dense_world, key, opts, machine_info, commit_id)?;
    let dense_view = ImageView {
        name: "the dense reference",
        width: reference.width,
        height: reference.height,
        rgb: &dense_rgb,
    };
    let against_dense = summary(reference, &dense_view, &opts.epsilons)?;
    let mut seeds = Vec::new();
    let mut seed_references = Vec::new();
    let mut spreads = Vec::new();
    for k in 1..=u64::from(opts.discretisation_seeds) {
        let seed = world.render.seed.wrapping_add(k);
        let mut ov = overrides.clone();
        ov.seed = Some(seed);
        let w = scene::load_scene(&world.source, &ov)?;
        let key = reference_key(&w, &ov)?;
        progress(
            opts,
            format_args!("{}: reference at seed {seed}", world.source.display()),
        );
        let (rgb, info) = self::reference(&w, key, opts, machine_info, commit_id)?;
        let view = ImageView {
            name: "another seed's reference",
            width: reference.width,
            height: reference.height,
            rgb: &rgb,
        };
        spreads.push(summary(&view, reference, &opts.epsilons)?);
        seeds.push(seed);
        seed_references.push(info);
    }
    let n = spreads.len() as f64;
    let seed_spread = (!spreads.is_empty()).then(|| ErrorSummary {
        relmse: spreads.iter().map(|s| s.relmse).sum::<f64>() / n,
        within: (0..opts.epsilons.len())
            .map(|i| spreads.iter().map(|s| s.within[i]).sum::<f64>() / n)
            .collect(),
        max_rel_error: spreads.iter().map(|s| s.max_rel_error).fold(0.0, f64::max),
        bias_rel: spreads.iter().map(|s| s.bias_rel).sum::<f64>() / n,
    });
    Ok(Discretisation {
        dense_points: dense_world.irradiance_count,
        dense_factor: factor,
        dense,
        against_dense,
        seeds,
        seed_spread,
        seed_references,
    })
}

/// Everything measured on one scene at one resolution: the reference (cached), every method
/// setting, and with `--discretisation` the reference's own error.
#[allow(clippy::too_many_arguments)]
fn bench_scene(
    world: &World,
    overrides: &Overrides,
    sweep_size: Option<u32>,
    label: &str,
    opts: &BenchOptions,
    machine_info: &Machine,
    commit_id: &str,
) -> Result<SceneResult> {
    let key = reference_key(world, overrides)?;
    let (ref_rgb, ref_info) = reference(world, key, opts, machine_info, commit_id)?;
    let name = world.source.display().to_string();
    let (width, height) = (world.render.width, world.render.height);
    let reference = ImageView {
        name: &name,
        width: width as usize,
        height: height as usize,
        rgb: &ref_rgb,
    };
    let m = metrics::compare(&reference, &reference, &epsilons_for(None, &opts.epsilons))?;
    let mut reference_row = row(
        world,
        &m,
        &opts.epsilons,
        ("reference", "", None),
        &Measured {
            reps: 1,
            times: (ref_info.seconds, ref_info.seconds, ref_info.seconds),
            cpu_median: ref_info.cpu_seconds,
            shadow_rays: ref_info.shadow_rays,
            samples: None,
            triplets: None,
            mean_cut: None,
            deterministic: true,
        },
    );
    reference_row.stages = ref_info.stages.clone();
    let mut rows = vec![reference_row];
    for &eps in &opts.epsilons {
        let mut w = world.clone();
        w.method.method = Method::Triplet;
        w.method.epsilon = eps;
        rows.push(measure(&w, &reference, opts, ("epsilon", eps), label)?);
    }
    // Both irradiance variants of jensen-buhler, each its own method row set.
    for irradiance in [JbIrradiance::Lightcut, JbIrradiance::Exact] {
        for &me in &opts.max_errors {
            let mut w = world.clone();
            w.method.method = Method::JensenBuhler;
            w.method.irradiance = irradiance;
            w.method.max_error = me;
            rows.push(measure(&w, &reference, opts, ("max_error", me), label)?);
        }
    }
    let discretisation = if opts.discretisation {
        Some(self::discretisation(
            world,
            overrides,
            &reference,
            opts,
            machine_info,
            commit_id,
        )?)
    } else {
        None
    };
    let stem = world
        .source
        .file_stem()
        .map_or_else(|| name.clone(), |s| s.to_string_lossy().into_owned());
    Ok(SceneResult {
        scene: name.clone(),
        name: if sweep_size.is_some() {
            format!("{stem} {width}x{height}")
        } else {
            stem
        },
        key: format!("{key:016x}"),
        width,
        height,
        spp: world.render.spp,
        seed: world.render.seed,
        vpls: world.vpls.count,
        irradiance_points: world.irradiance_count,
        alpha: world.method.alpha,
        sweep_size,
        reference: ref_info,
        discretisation,
        rows,
        reference_image: opts.html.is_some().then(|| std::sync::Arc::new(ref_rgb)),
    })
}

/// Runs the benchmark over `scenes` and writes every output (see the module doc).
///
/// Reads: the scene files and what they name; `OUT/cache`; `OUT/results.csv`. Writes:
/// `OUT/cache/<key>.exr` and `.json` for each reference rendered; `OUT/results.csv` (this
/// run's rows appended, with its run id; a file of an older column layout is first kept as
/// `OUT/results-before-RUN_ID.csv` and its rows carried over, see [`Earlier`]),
/// `OUT/results.json` and `OUT/runs/RUN_ID.json`, `OUT/time_vs_relmse.svg`,
/// `OUT/calibration.svg`, with `--sizes` `OUT/time_vs_pixels.svg`, with `--html` the HTML
/// page, and the report, all renamed into place together once every scene is done.
///
/// # Errors
/// A usage error for bad options (before any work), else the first scene, render or write error.
pub fn run(scenes: &[PathBuf], opts: &BenchOptions) -> Result<BenchResults> {
    if scenes.is_empty() {
        return Err(Error::usage("bench: give at least one scene file"));
    }
    check_options(opts)?;
    // Load every scene first (at every size of the sweep): a typo in the last one is found
    // before minutes of rendering.
    let mut entries: Vec<(World, Overrides, Option<u32>)> = Vec::new();
    for s in scenes {
        let w = scene::load_scene(s, &opts.overrides)?;
        for warning in &w.warnings {
            eprintln!("warning: {warning}");
        }
        if opts.sizes.is_empty() {
            entries.push((w, opts.overrides.clone(), None));
            continue;
        }
        for &size in &opts.sizes {
            let (width, height) = sweep_resolution(w.render.width, w.render.height, size);
            let mut ov = opts.overrides.clone();
            ov.width = Some(width);
            ov.height = Some(height);
            let ws = scene::load_scene(s, &ov)?;
            entries.push((ws, ov, Some(size)));
        }
    }
    let date = now_utc();
    let run_id = run_id(&date);
    // Outputs that are inputs or each other are refused before minutes of rendering.
    let outs = output_paths(opts, &run_id);
    let outs: Vec<(&str, &Path)> = outs.iter().map(|(w, p)| (*w, p.as_path())).collect();
    let ins: Vec<(&str, &Path)> = entries
        .iter()
        .flat_map(|(w, _, _)| w.inputs.iter().map(|p| ("input", p.as_path())))
        .collect();
    output::check_distinct(&outs, &ins)?;
    if let Earlier::Older { aside, rows, .. } = earlier_csv(opts, &run_id)? {
        progress(
            opts,
            format_args!(
                "{} has an older column layout: at the end of the run it is kept unchanged as {}{}",
                opts.out.join("results.csv").display(),
                aside.display(),
                if rows.is_some() {
                    ", and its rows are carried into the new results.csv"
                } else {
                    " (its rows cannot be carried over: see that file)"
                }
            ),
        );
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    for file in std::iter::once(&opts.report).chain(&opts.html) {
        if let Some(parent) = file.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
    }
    let machine_info = machine();
    let commit_id = commit();
    let mut results = BenchResults {
        run_id,
        epsilons: opts.epsilons.clone(),
        date,
        machine: machine_info.clone(),
        commit: commit_id.clone(),
        threads: rayon::current_num_threads(),
        version: env!("CARGO_PKG_VERSION"),
        command: opts.command.clone(),
        reps: opts.reps,
        sizes: opts.sizes.clone(),
        scenes: Vec::with_capacity(entries.len()),
    };
    for (k, (world, ov, size)) in entries.iter().enumerate() {
        let label = format!(
            "[{}/{}] {} {}x{}",
            k + 1,
            entries.len(),
            world.source.display(),
            world.render.width,
            world.render.height
        );
        results
            .scenes
            .push(bench_scene(world, ov, *size, &label, opts, &machine_info, &commit_id)?);
    }
    write_outputs(&results, opts)?;
    Ok(results)
}

/// The run id: the UTC start time without separators and the process id, e.g.
/// `20261216T155300Z-4242` (two runs in one second on one machine differ by process).
fn run_id(date: &str) -> String {
    let compact: String = date.chars().filter(|c| !matches!(c, '-' | ':')).collect();
    format!("{compact}-{}", std::process::id())
}

/// The files a run writes: (what, path).
fn output_paths(opts: &BenchOptions, run_id: &str) -> Vec<(&'static str, PathBuf)> {
    let mut v = vec![
        ("results.csv", opts.out.join("results.csv")),
        ("results.json", opts.out.join("results.json")),
        ("the run's JSON", opts.out.join("runs").join(format!("{run_id}.json"))),
        ("time_vs_relmse.svg", opts.out.join("time_vs_relmse.svg")),
        ("calibration.svg", opts.out.join("calibration.svg")),
        ("--report", opts.report.clone()),
    ];
    if !opts.sizes.is_empty() {
        v.push(("time_vs_pixels.svg", opts.out.join("time_vs_pixels.svg")));
    }
    if let Some(h) = &opts.html {
        v.push(("--html", h.clone()));
    }
    v
}

/// What `OUT/results.csv` holds before the run.
#[derive(Debug)]
pub enum Earlier {
    /// No file, or an empty one.
    Nothing,
    /// This layout: its rows (without the header), kept as they are.
    Same(String),
    /// Another (older) column layout. Its bytes are kept unchanged as `aside`
    /// (`OUT/results-before-RUN_ID.csv`); `rows` is its rows in this layout (columns it lacked
    /// left empty, `within_E` columns folded into `within`), or `None` when they cannot be
    /// carried over without loss (a column this layout has no place for, or a ragged row).
    Older {
        aside: PathBuf,
        original: Vec<u8>,
        rows: Option<String>,
    },
}

/// Reads `OUT/results.csv` (see [`Earlier`]).
///
/// # Errors
/// An I/O error naming the file if it exists but cannot be read.
pub fn earlier_csv(opts: &BenchOptions, run_id: &str) -> Result<Earlier> {
    let path = opts.out.join("results.csv");
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Earlier::Nothing),
        Err(e) => return Err(Error::io(&path, e)),
    };
    if bytes.is_empty() {
        return Ok(Earlier::Nothing);
    }
    let text = String::from_utf8_lossy(&bytes).into_owned();
    if let Some((header, rest)) = text.split_once('\n')
        && header.trim_end() == super::report::CSV_HEADER
    {
        return Ok(Earlier::Same(rest.to_string()));
    }
    Ok(Earlier::Older {
        aside: opts.out.join(format!("results-before-{run_id}.csv")),
        rows: super::report::migrate_csv(&text),
        original: bytes,
    })
}

/// Writes the CSV (earlier runs' rows kept, this run's appended), the JSON (latest, and
/// `runs/RUN_ID.json`), the plots, the HTML page and the report together.
fn write_outputs(results: &BenchResults, opts: &BenchOptions) -> Result<()> {
    let paths = output_paths(opts, &results.run_id);
    let path = |what: &str| paths.iter().find(|p| p.0 == what).map(|p| p.1.clone());
    let req = |what: &str| path(what).unwrap_or_default();
    let (csv_path, json_path, run_json, time_svg, cal_svg) = (
        req("results.csv"),
        req("results.json"),
        req("the run's JSON"),
        req("time_vs_relmse.svg"),
        req("calibration.svg"),
    );
    let earlier = earlier_csv(opts, &results.run_id)?;
    let csv = super::report::csv(results);
    let (kept, aside) = match earlier {
        Earlier::Nothing => (String::new(), None),
        Earlier::Same(rows) => (rows, None),
        Earlier::Older { aside, original, rows } => (rows.unwrap_or_default(), Some((aside, original))),
    };
    let csv = match csv.split_once('\n') {
        Some((header, rows)) => format!("{header}\n{kept}{rows}"),
        None => csv,
    };
    let json = serde_json::to_string_pretty(results).map_err(|e| Error::io(&json_path, e))?;
    let plot_time = super::plot::time_vs_relmse(results).map_err(|e| Error::io(&time_svg, e))?;
    let plot_cal = super::plot::calibration(results).map_err(|e| Error::io(&cal_svg, e))?;
    let sweep = match path("time_vs_pixels.svg") {
        Some(p) => Some((super::plot::time_vs_pixels(results).map_err(|e| Error::io(&p, e))?, p)),
        None => None,
    };
    let md = super::report::markdown(
        results,
        &opts.report,
        &time_svg,
        &cal_svg,
        sweep.as_ref().map(|s| s.1.as_path()),
    );
    let html = match &opts.html {
        Some(_) => Some(super::html::page(
            results,
            &plot_time,
            &plot_cal,
            sweep.as_ref().map(|s| s.0.as_str()),
        )?),
        None => None,
    };
    if let Some(d) = run_json.parent() {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    let mut files: Vec<(PathBuf, &[u8])> = vec![
        (csv_path.clone(), csv.as_bytes()),
        (json_path.clone(), json.as_bytes()),
        (run_json.clone(), json.as_bytes()),
        (time_svg.clone(), plot_time.as_bytes()),
        (cal_svg.clone(), plot_cal.as_bytes()),
        (opts.report.clone(), md.as_bytes()),
    ];
    if let Some((svg, p)) = &sweep {
        files.push((p.clone(), svg.as_bytes()));
    }
    if let (Some(p), Some(h)) = (&opts.html, &html) {
        files.push((p.clone(), h.as_bytes()));
    }
    if let Some((p, original)) = &aside {
        files.push((p.clone(), original.as_slice()));
    }
    let mut staged = Staged::new();
    for (path, bytes) in &files {
        staged.stage(path, |tmp| std::fs::write(tmp, bytes).map_err(|e| Error::io(path, e)))?;
    }
    staged.commit()?;
    if let Some((p, _)) = &aside {
        progress(
            opts,
            format_args!(
                "{}: the older layout's file is kept unchanged as {}",
                csv_path.display(),
                p.display()
            ),
        );
    }
    let written: Vec<String> = files.iter().skip(1).map(|f| f.0.display().to_string()).collect();
    progress(
        opts,
        format_args!(
            "run {}: appended to {}; wrote {}",
            results.run_id,
            csv_path.display(),
            written.join(", ")
        ),
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_published_test_vectors() {
        // The FNV authors' test vectors for 64-bit FNV-1a.
        let h = |s: &[u8]| {
            let mut f = Fnv1a::default();
            f.bytes(s);
            f.finish()
        };
        assert_eq!(h(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(h(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(h(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn iso_utc_of_known_instants() {
        assert_eq!(iso_utc(0), "1970-01-01T00:00:00Z");
        // 2000-02-29 (a leap day of a century divisible by 400), 12:34:56.
        assert_eq!(iso_utc(951_827_696), "2000-02-29T12:34:56Z");
        assert_eq!(iso_utc(1_709_251_199), "2024-02-29T23:59:59Z");
        assert_eq!(iso_utc(-1), "1969-12-31T23:59:59Z");
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median_min_max(&[3.0, 1.0, 2.0]), (2.0, 1.0, 3.0));
        assert_eq!(median_min_max(&[4.0, 1.0, 2.0, 3.0]), (2.5, 1.0, 4.0));
        assert_eq!(median_min_max(&[5.0]), (5.0, 5.0, 5.0));
    }
}
