//! The schedule: the stages of a frame in order, each through the profiler (docs/design.md §4).
//!
//! ```text
//! load ─► bvh ─► vpls ─► shading (culling pass) ─► irradiance ─┬─► gather ─► reference (or trees ─► jensen_buhler) ─► film
//!                                                               ├─► trees ─► lightcut ─► trees ─► jensen_buhler ─► film
//!                                                               └─► trees ─► per tile: shading ─► trees
//!                                                                   ─► rounds of heap ─► bounds ─► samples
//!                                                                   ─► visibility ─► cache ─► estimate ─► film
//! ```
//!
//! No stage calls another; this file is the only place that knows their order.

use crate::progress::Progress;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::interrupt::check as interrupted;
use crate::kernels::normal::normal_quantile;
use crate::profile::{Profiler, StageStats};
use crate::scene::{JbIrradiance, Method, World};
use crate::stages;
use crate::stages::jensen_buhler::JensenBuhlerReport;
use crate::tables::bvh::Bvh;
use std::time::Instant;

use rayon::prelude::*;

use crate::profile::LocalProfile;
use crate::tables::cache::PairCache;
use crate::tables::film::{Film, Window};
use crate::tables::round::{PixelState, RoundContext, RoundTable, StopRule};
use crate::tables::shading::{ShadingKind, ShadingTable, VisiblePoints};
use crate::tables::tree::{IrradianceTrees, LightTrees};
use crate::tables::triplet::{Pass, SplitRule, Tile, TripletSettings};

/// How to run a frame.
#[derive(Debug, Clone, Default)]
pub struct FrameOptions {
    /// Draw a progress bar on the terminal (never drawn when stderr is not a TTY).
    pub progress: bool,
    /// Check every table's invariants after its stage (tests and debug runs).
    pub validate: bool,
    /// Render only this window (the VPLs and irradiance points still come from the whole
    /// view, so windows merge into the full image bit for bit).
    pub crop: Option<Window>,
    /// Settings of the triplet method that are not scene keys.
    pub triplet: TripletSettings,
    /// Refuse the render up front if its estimated memory exceeds this, and stop it if the
    /// triplet table outgrows it (`None`: no limit; the CLI always sets one).
    pub memory_limit: Option<crate::budget::MemoryLimit>,
    /// The frame's shared tables, made once by [`prepare`] (`render --prepared`); `None`
    /// makes them here.
    pub prepared: Option<std::sync::Arc<Prepared>>,
}

/// Counts of a frame, for `--stats`.
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct Counts {
    pub triangles: usize,
    pub vpls: usize,
    pub vpls_surface: usize,
    pub vpls_point: usize,
    pub vpls_directional: usize,
    pub irradiance_points_generated: usize,
    pub irradiance_points: usize,
    pub shading_points: usize,
    pub shading_translucent: usize,
    pub shading_diffuse: usize,
    pub shading_emitter: usize,
    pub shading_background: usize,
    pub shadow_rays: u64,
}

/// Everything `--stats` writes.
#[derive(Debug, Clone, Serialize)]
pub struct FrameStats {
    pub tricut_version: &'static str,
    pub scene: String,
    /// The method that ran (for `auto`, the one it chose).
    pub method: &'static str,
    /// What `auto` chose and why (`None` when the method was named).
    pub auto: Option<AutoReport>,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub seed: u64,
    pub threads: usize,
    pub clamp: f32,
    pub epsilon: f64,
    pub alpha: f64,
    pub counts: Counts,
    pub vpl: stages::vpls::VplReport,
    pub irradiance: stages::irradiance::IrradianceReport,
    pub triplet: Option<TripletReport>,
    pub jensen_buhler: Option<stages::jensen_buhler::JensenBuhlerReport>,
    pub warnings: Vec<String>,
    pub stages: Vec<StageRow>,
    pub seconds: f64,
}

/// One stage's row in the stats.
#[derive(Debug, Clone, Serialize)]
pub struct StageRow {
    pub name: &'static str,
    #[serde(flatten)]
    pub stats: StageStats,
    /// Mean wall time of one call, seconds.
    pub mean_seconds: f64,
    /// The stage's share of the frame's wall time (stages may nest, e.g. `trees` within a
    /// tile, so shares need not sum to 1).
    pub share: f64,
}

/// A rendered frame.
#[derive(Debug)]
pub struct Frame {
    pub film: Film,
    pub stats: FrameStats,
    pub profiler: Profiler,
}

/// Pixels for the triplet method (its tiles report the pixels they finish), points for the
/// exact methods (their stages report irradiance and shading points).
fn progress_bar(enabled: bool, len: u64, what: &str) -> Progress {
    Progress::new(enabled, len, what, if what == "triplet" { "px" } else { "points" })
}

fn check(validate: bool, what: &str, r: std::result::Result<(), String>) -> Result<()> {
    match r {
        Err(e) if validate => Err(Error {
            kind: crate::error::ErrorKind::Input,
            message: format!("invariant of {what} violated: {e}"),
        }),
        _ => Ok(()),
    }
}

/// Figures of the triplet method, for `--stats`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct TripletReport {
    pub tiles: usize,
    pub rounds: u64,
    pub triplets_created: u64,
    pub triplets_refined: u64,
    /// Largest triplet table of a tile (rows are reused once their triplet leaves the cut).
    pub peak_triplet_rows: u64,
    pub exact_sums: u64,
    pub samples: u64,
    pub shadow_rays: u64,
    pub cache_entries_peak: usize,
    pub cache_capacity: usize,
    pub cache_hits: u64,
    pub cache_misses: u64,
    pub cache_evictions: u64,
    pub cache_hit_rate: f64,
    pub pixels_refined: u64,
    pub pixels_converged: u64,
    pub pixels_at_cut_limit: u64,
    pub mean_cut: f64,
    pub max_cut: u64,
    pub z: f64,
    pub dark_floor: f64,
    pub samples_per_triplet: u32,
    pub sigma_floor: f64,
    pub split: &'static str,
    pub sharing: bool,
}

/// Renders `world` with its method.
pub fn render(world: &World, opts: &FrameOptions) -> Result<Frame> {
    let prof = Profiler::new();
    let (w, h) = (world.render.width, world.render.height);
    let pixels = w * h;
    let window = opts.crop.unwrap_or(Window::full(w, h));
    if window.x0 >= window.x1 || window.y0 >= window.y1 || window.x1 > w || window.y1 > h {
        return Err(Error::usage(format!(
            "--crop {},{},{},{}: must be a non-empty window inside the {w}x{h} image",
            window.x0, window.y0, window.x1, window.y1
        )));
    }
    let estimate = crate::budget::estimate(world, &opts.triplet);
    if let Some(limit) = &opts.memory_limit {
        crate::budget::check(world, &estimate, limit)?;
    }
    let bvh = prof.stage("bvh", world.tris.len(), || {
        let b = Bvh::build(&world.tris, world.diagonal());
        let n = b.len();
        (b, n)
    });
    let bands = bands(world, opts.triplet.tile_pixels);
    // The tables every window of a frame shares: given (`render --prepared`) or made here.
    let made;
    let pre: &Prepared = match &opts.prepared {
        Some(p) => p,
        None => {
            made = prepare_tables(world, opts, &prof, &bvh, &bands)?;
            &made
        }
    };
    let (vpls, irr) = (&pre.vpls, &pre.irradiance);
    let (vpl_report, irr_report) = (pre.vpl_report.clone(), pre.irradiance_report.clone());
    let mut counts = pre.shading.clone();

    let mut film = Film::new(w as usize, h as usize);
    let mut triplet_report = None;
    let mut jb_report = None;
    let mut setup = None;
    let mut auto = None;
    let method = match world.method.method {
        Method::Auto => {
            let ts = prepare_triplet(world, opts, &prof, vpls, irr, &vpl_report)?;
            let probe = prof.stage("probe", PROBE_PIXELS, || {
                let p = probe_triplet(world, &bvh, &ts, opts);
                let n = p.as_ref().map_or(0, |p| p.pixels);
                (p, n)
            })?;
            interrupted()?;
            let costs = Costs::estimate(&counts, vpls.len(), irr.len(), pixels, &probe, opts.triplet.warm_group);
            let choice = costs.choose();
            if choice == Method::Triplet {
                setup = Some(ts);
            }
            auto = Some(AutoReport::new(choice, &costs, &probe));
            choice
        }
        m => m,
    };
    match method {
        Method::Reference | Method::JensenBuhler => {
            let shading = stages::shading::run(world, &bvh, 0, pixels);
            let bar = progress_bar(opts.progress, (irr.len() + shading.len()) as u64, method.name());
            let tick = |n: u64| bar.inc(n);
            // Jensen–Buhler's default E_i comes from per-point light cuts over the light
            // trees; the reference (and `irradiance = "exact"`) gathers every VPL.
            let lightcut = (world.method.method == Method::JensenBuhler
                && world.method.irradiance == JbIrradiance::Lightcut)
                .then_some(stages::lightcut::LightcutSettings {
                    error: world.method.lightcut_error,
                    max_cut: stages::lightcut::DEFAULT_MAX_CUT,
                });
            let mut lightcut_report = None;
            let made_e;
            let (e, rays): (&[[f64; 3]], u64) = match pre.irradiance_for(lightcut.as_ref()) {
                Some(e) => (e, 0),
                None => {
                    let (e, rays, report) =
                        exact_irradiance(world, opts, &prof, &bvh, vpls, irr, lightcut.as_ref(), &tick)?;
                    lightcut_report = report;
                    made_e = e;
                    (&made_e, rays)
                }
            };
            counts.shadow_rays += rays;
            interrupted()?;
            if method == Method::JensenBuhler {
                let trees = prof.stage("trees", irr.len(), || {
                    let t = crate::tables::tree::build_irradiance_trees(irr);
                    let n = t.nodes.len();
                    (t, n)
                });
                check(opts.validate, "irradiance trees", trees.validate())?;
                let (r, report) = prof.stage("jensen_buhler", shading.len(), || {
                    let r =
                        stages::jensen_buhler::run(world, &bvh, vpls, &trees, e, &shading, &window, &mut film, &tick);
                    (r, pixels as usize)
                });
                counts.shadow_rays += r;
                jb_report = Some(JensenBuhlerReport {
                    lightcut: lightcut_report,
                    ..report
                });
            } else {
                counts.shadow_rays += prof.stage("reference", shading.len(), || {
                    let r = stages::reference::run(world, &bvh, vpls, irr, e, &shading, &window, &mut film, &tick);
                    (r, pixels as usize)
                });
            }
            bar.finish_and_clear();
            interrupted()?;
        }
        Method::Triplet | Method::Auto => {
            let ts = match setup {
                Some(ts) => ts,
                None => prepare_triplet(world, opts, &prof, vpls, irr, &vpl_report)?,
            };
            let report = render_triplet(
                world,
                opts,
                &prof,
                &bvh,
                ts,
                &bands,
                &window,
                &mut film,
                estimate.total(),
            )?;
            counts.shadow_rays += report.shadow_rays;
            triplet_report = Some(report);
        }
    }
    check(opts.validate, "film", film.validate())?;

    let kinds = vpls.count_by_kind();
    counts.triangles = world.tris.len();
    counts.vpls = vpls.len();
    counts.vpls_surface = kinds[0];
    counts.vpls_point = kinds[1];
    counts.vpls_directional = kinds[2];
    counts.irradiance_points_generated = irr_report.generated;
    counts.irradiance_points = irr.len();
    let seconds = prof.elapsed();
    let stats = FrameStats {
        tricut_version: env!("CARGO_PKG_VERSION"),
        scene: world.source.display().to_string(),
        method: method.name(),
        auto,
        width: w,
        height: h,
        spp: world.render.spp,
        seed: world.render.seed,
        threads: rayon::current_num_threads(),
        clamp: world.vpls.clamp,
        epsilon: world.method.epsilon,
        alpha: world.method.alpha,
        counts,
        vpl: vpl_report,
        irradiance: irr_report,
        triplet: triplet_report,
        jensen_buhler: jb_report,
        warnings: world.warnings.clone(),
        stages: prof
            .stages()
            .into_iter()
            .map(|(name, stats)| StageRow {
                name,
                mean_seconds: stats.seconds / stats.calls.max(1) as f64,
                share: if seconds > 0.0 { stats.seconds / seconds } else { 0.0 },
                stats,
            })
            .collect(),
        seconds,
    };
    Ok(Frame {
        film,
        stats,
        profiler: prof,
    })
}

/// What every window of a frame computes the same way, before its first pixel: the VPLs, the
/// irradiance points (culled against the whole view) and, for a method that reads them, the
/// E_i of the irradiance points. [`prepare`] makes it once; `render --prepared` reads it from
/// the file `crate::farm::prepare` writes, and [`render`] then skips those stages.
#[derive(Debug, Clone, Default)]
pub struct Prepared {
    pub vpls: crate::tables::vpl::VplTable,
    pub vpl_report: stages::vpls::VplReport,
    pub irradiance: crate::tables::irradiance::IrradianceTable,
    pub irradiance_report: stages::irradiance::IrradianceReport,
    /// The culling pass's shading counts (the `shading_*` fields; the rest are 0).
    pub shading: Counts,
    /// E_i per irradiance point, for the method the file was prepared for.
    pub e: Option<PreparedIrradiance>,
}

/// E_i of every irradiance point and how it was computed.
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedIrradiance {
    /// `None`: the exact gather over every VPL; `Some`: per-point light cuts with these settings.
    pub lightcut: Option<stages::lightcut::LightcutSettings>,
    pub e: Vec<[f64; 3]>,
    /// Shadow rays the computation traced.
    pub rays: u64,
}

impl Prepared {
    /// The prepared E_i if it was computed the way `lightcut` asks (`None`: exact).
    #[must_use]
    pub fn irradiance_for(&self, lightcut: Option<&stages::lightcut::LightcutSettings>) -> Option<&[[f64; 3]]> {
        self.e
            .as_ref()
            .filter(|p| p.lightcut.as_ref() == lightcut)
            .map(|p| p.e.as_slice())
    }
}

/// How the E_i of `world`'s method is computed: `Some(None)` the exact gather (reference,
/// jensen-buhler with `irradiance = "exact"`), `Some(Some(_))` light cuts (jensen-buhler's
/// default), `None` for the methods that read no E_i (triplet; auto decides per frame).
#[must_use]
pub fn irradiance_rule(world: &World) -> Option<Option<stages::lightcut::LightcutSettings>> {
    match world.method.method {
        Method::Reference => Some(None),
        Method::JensenBuhler => Some((world.method.irradiance == JbIrradiance::Lightcut).then_some(
            stages::lightcut::LightcutSettings {
                error: world.method.lightcut_error,
                max_cut: stages::lightcut::DEFAULT_MAX_CUT,
            },
        )),
        Method::Triplet | Method::Auto => None,
    }
}

/// Makes the frame's shared tables ([`Prepared`]) with the stages `render` runs for them, E_i
/// included when `world`'s method reads it. Returns them with the profiler of those stages.
///
/// # Errors
/// An invariant violation (with `opts.validate`), Ctrl-C.
pub fn prepare(world: &World, opts: &FrameOptions) -> Result<(Prepared, Profiler)> {
    let prof = Profiler::new();
    let bvh = prof.stage("bvh", world.tris.len(), || {
        let b = Bvh::build(&world.tris, world.diagonal());
        let n = b.len();
        (b, n)
    });
    let bands = bands(world, opts.triplet.tile_pixels);
    let mut pre = prepare_tables(world, opts, &prof, &bvh, &bands)?;
    if let Some(lightcut) = irradiance_rule(world) {
        let bar = progress_bar(opts.progress, pre.irradiance.len() as u64, "prepare");
        let tick = |n: u64| bar.inc(n);
        let (e, rays, _) = exact_irradiance(
            world,
            opts,
            &prof,
            &bvh,
            &pre.vpls,
            &pre.irradiance,
            lightcut.as_ref(),
            &tick,
        )?;
        bar.finish_and_clear();
        pre.e = Some(PreparedIrradiance { lightcut, e, rays });
    }
    Ok((pre, prof))
}

/// Stages `vpls`, the culling pass of `shading` over the whole view and `irradiance`.
fn prepare_tables(
    world: &World,
    opts: &FrameOptions,
    prof: &Profiler,
    bvh: &Bvh,
    bands: &[(u32, u32)],
) -> Result<Prepared> {
    let (vpls, vpl_report) = prof.stage("vpls", world.lights.len(), || {
        let r = stages::vpls::run(world, bvh);
        let n = r.0.len();
        (r, n)
    });
    check(opts.validate, "vpls", vpls.validate())?;
    interrupted()?;

    // Culling needs the translucent points of the whole view (never of one window, so that
    // windows merge into the same image), gathered band by band.
    let mut visible = VisiblePoints::default();
    let mut counts = Counts::default();
    for &(first, count) in bands {
        let t = prof.stage("shading", count as usize, || {
            let t = stages::shading::run(world, bvh, first, count);
            let n = t.len();
            (t, n)
        });
        check(opts.validate, "shading", t.validate())?;
        interrupted()?;
        count_shading(&t, &mut counts);
        visible.add(&t);
    }
    let (irr, irr_report) = prof.stage("irradiance", visible.len(), || {
        let r = stages::irradiance::run(world, &visible);
        let n = r.0.len();
        (r, n)
    });
    drop(visible);
    check(opts.validate, "irradiance", irr.validate())?;
    interrupted()?;
    Ok(Prepared {
        vpls,
        vpl_report,
        irradiance: irr,
        irradiance_report: irr_report,
        shading: counts,
        e: None,
    })
}

/// E_i at every irradiance point: per-point light cuts over the light trees (stages `trees`,
/// `lightcut`) or the exact gather over every VPL (stage `gather`). Returns E_i, the shadow
/// rays and the light cuts' report.
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn exact_irradiance(
    world: &World,
    opts: &FrameOptions,
    prof: &Profiler,
    bvh: &Bvh,
    vpls: &crate::tables::vpl::VplTable,
    irr: &crate::tables::irradiance::IrradianceTable,
    lightcut: Option<&stages::lightcut::LightcutSettings>,
    tick: &(dyn Fn(u64) + Sync),
) -> Result<(Vec<[f64; 3]>, u64, Option<stages::lightcut::LightcutReport>)> {
    let r = if let Some(settings) = lightcut {
        let lights = prof.stage("trees", vpls.len(), || {
            let t = crate::tables::tree::build_light_trees(vpls);
            let n = t.nodes.len();
            (t, n)
        });
        check(opts.validate, "light trees", lights.validate())?;
        let (e, rays, report) = prof.stage("lightcut", irr.len(), || {
            let r = stages::lightcut::run(world, bvh, &lights, irr, settings, tick);
            let n = r.0.len();
            (r, n)
        });
        (e, rays, Some(report))
    } else {
        let (e, rays) = prof.stage("gather", irr.len(), || {
            let r = stages::gather::run(world, bvh, vpls, irr, tick);
            let n = r.0.len();
            (r, n)
        });
        (e, rays, None)
    };
    interrupted()?;
    Ok(r)
}

/// Tiles: bands of whole rows with about `tile_pixels` pixels, as `(first pixel, count)`.
fn bands(world: &World, tile_pixels: u32) -> Vec<(u32, u32)> {
    let (w, h) = (world.render.width, world.render.height);
    let rows = (tile_pixels / w).max(1);
    (0..h.div_ceil(rows))
        .map(|b| (b * rows * w, (rows.min(h - b * rows)) * w))
        .collect()
}

fn count_shading(t: &ShadingTable, c: &mut Counts) {
    for k in &t.kind {
        match k {
            ShadingKind::Translucent => c.shading_translucent += 1,
            ShadingKind::Diffuse => c.shading_diffuse += 1,
            ShadingKind::Emitter => c.shading_emitter += 1,
            ShadingKind::Background => c.shading_background += 1,
        }
    }
    c.shading_points += t.len();
}

/// What the triplet method needs before its first pixel: the frame's trees and the scene
/// facts its round stages read.
struct TripletSetup {
    lights: LightTrees,
    irr_trees: IrradianceTrees,
    dipoles: Vec<Option<crate::physics::Dipole>>,
    albedo: Vec<[f32; 3]>,
    stop: StopRule,
}

impl TripletSetup {
    fn context<'a>(&'a self, world: &World, settings: &'a TripletSettings, bvh: &'a Bvh) -> RoundContext<'a> {
        RoundContext {
            seed: world.render.seed,
            settings,
            bvh,
            lights: &self.lights,
            irr: &self.irr_trees,
            dipoles: &self.dipoles,
            c2: world.vpls.clamp * world.vpls.clamp,
            max_cut: world.method.max_cut as usize,
            split_floor: 1e-6 * world.diagonal().max(f32::MIN_POSITIVE),
            stop: self.stop,
        }
    }
}

/// Builds the frame-level trees and the round context's tables (stage `trees`).
fn prepare_triplet(
    world: &World,
    opts: &FrameOptions,
    prof: &Profiler,
    vpls: &crate::tables::vpl::VplTable,
    irr: &crate::tables::irradiance::IrradianceTable,
    vpl_report: &stages::vpls::VplReport,
) -> Result<TripletSetup> {
    let settings = &opts.triplet;
    if settings.samples == 0 || !(settings.sigma_floor >= 0.0) || settings.tile_pixels == 0 {
        return Err(Error::usage(format!(
            "triplet settings: samples = {} must be >= 1, sigma_floor = {} >= 0, tile_pixels = {} >= 1",
            settings.samples, settings.sigma_floor, settings.tile_pixels
        )));
    }
    let (lights, irr_trees) = prof.stage("trees", vpls.len() + irr.len(), || {
        let r = stages::trees::run(vpls, irr);
        let n = r.0.nodes.len() + r.1.nodes.len();
        (r, n)
    });
    if opts.validate {
        check(true, "light trees", lights.validate())?;
        check(true, "irradiance trees", irr_trees.validate())?;
    }
    // Radiance scale of the scene: the lights' power spread over the bounding sphere, seen on
    // a white diffuse surface. The dark-pixel floor is a fraction of it (window-independent).
    let r_s = vpl_report.scene_radius.max(1e-30);
    let scale = vpl_report.light_power / (4.0 * std::f64::consts::PI * std::f64::consts::PI * r_s * r_s)
        * brightest_reflectance(world);
    let stop = StopRule {
        z: normal_quantile(0.5 * (1.0 + world.method.alpha)),
        epsilon: world.method.epsilon,
        floor: world.method.epsilon * settings.dark_floor * scale,
    };
    let dipoles = world.object_dipoles();
    let albedo = world.material_albedo();
    Ok(TripletSetup {
        lights,
        irr_trees,
        dipoles,
        albedo,
        stop,
    })
}

/// Pixels the `auto` probe refines (at most; a grid over the whole image, never over one
/// window, so that every window of a frame makes the same choice); with a warm start, pairs of
/// neighbours, the left one from the roots and the right one warm-started from it.
const PROBE_PIXELS: usize = 48;

/// What the `auto` probe measured: the triplet method's work on a grid of pixel pairs.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Probe {
    /// Pixels refined from the roots, and their samples, rays and triplets.
    pub pixels: usize,
    pub samples: u64,
    pub rays: u64,
    pub triplets: u64,
    /// Pixels warm-started from their left neighbour, and their samples.
    pub warm_pixels: usize,
    pub warm_samples: u64,
}

impl Probe {
    /// Expected samples per pixel of a render whose warm-start groups are `group` pixels:
    /// one cold pixel and `group − 1` warm ones per group.
    #[must_use]
    pub fn samples_per_pixel(&self, group: u32) -> f64 {
        let cold = self.samples as f64 / self.pixels.max(1) as f64;
        if group <= 1 || self.warm_pixels == 0 {
            return cold;
        }
        let warm = self.warm_samples as f64 / self.warm_pixels as f64;
        let g = f64::from(group);
        (cold + (g - 1.0) * warm) / g
    }
}

/// Refines a grid of up to [`PROBE_PIXELS`] pixels of the whole image with the triplet
/// method, one at a time on this thread with a cache of its own, so the counts are a
/// function of the scene alone (no timing, no thread count: the choice is reproducible).
fn probe_triplet(world: &World, bvh: &Bvh, ts: &TripletSetup, opts: &FrameOptions) -> Result<Probe> {
    let (w, h) = (world.render.width, world.render.height);
    let per_cell = if opts.triplet.warm_group > 1 { 2 } else { 1 };
    let side = ((PROBE_PIXELS / per_cell) as f64).sqrt().ceil() as u32;
    let (nx, ny) = (side.min(w), side.min(h));
    let ctx = ts.context(world, &opts.triplet, bvh);
    let cache = PairCache::new(opts.triplet.cache_capacity.min(1 << 20));
    let mut worker = Worker::default();
    let limits = Limits {
        validate: false,
        check_rows: &|_| Ok(()),
    };
    let mut probe = Probe::default();
    for gy in 0..ny {
        for gx in 0..nx {
            interrupted()?;
            // Cell centres of an nx × ny grid, and the pixel right of each when there is one.
            let (x, y) = ((2 * gx + 1) * w / (2 * nx), (2 * gy + 1) * h / (2 * ny));
            let pixel = y * w + x;
            let pair = if x + 1 < w && opts.triplet.warm_group > 1 { 2 } else { 1 };
            let shading = stages::shading::run(world, bvh, pixel, pair);
            let tile = stages::trees::run_tile(world, shading, None);
            worker.px.warm.clear();
            let r = refine_pixel(&ctx, &tile, &ts.albedo, &cache, &mut worker, pixel, 0, &limits)?;
            probe.pixels += 1;
            probe.samples += r.samples;
            probe.rays += r.rays;
            probe.triplets += r.created;
            if pair == 2 {
                let r = refine_pixel(&ctx, &tile, &ts.albedo, &cache, &mut worker, pixel, 1, &limits)?;
                probe.warm_pixels += 1;
                probe.warm_samples += r.samples;
            }
        }
    }
    Ok(probe)
}

/// Core-seconds per unit of work, measured on the 2-core Xeon VM (2026-12-16, release build,
/// medians over the bench scenes, with other processes running, so upper figures): a shadow
/// ray of the exact gather with its G and F_t, ~0.3 µs; one triplet sample with its share of
/// the refinement and of the rays at the hit rates of a full render, ~0.75 µs (0.88 µs at
/// bunny-skimmilk-large 128², ε = 0.02, under load). One `R_d` term of the reference's shading
/// sum with the near-field kernel, ~38 ns: re-measured on the quiet machine (2026-12-16
/// 20:46, one thread, `render scenes/bunny.toml --width 64 --height 64 --method reference
/// --threads 1 --stats`): the gather stage's 3.24e7 rays took 9.65 s (0.30 µs each), and the
/// reference stage 7.99 s for 4.33e6 diffuse rays and 1.776e8 R_d terms, 37.6 ns per term
/// once the rays are taken out. (The 5 ns used before predates the near-field kernel.)
pub const CORE_S_PER_RAY: f64 = 0.3e-6;
pub const CORE_S_PER_RD: f64 = 38e-9;
const CORE_S_PER_SAMPLE: f64 = 0.75e-6;

/// Estimated core-seconds of the two methods `auto` chooses from, for the whole frame.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Costs {
    pub reference_rays: f64,
    pub reference_rd_terms: f64,
    pub reference_core_seconds: f64,
    pub triplet_samples: f64,
    pub triplet_core_seconds: f64,
    /// Pixels of the frame the estimate is for.
    pub pixels: u32,
}

impl Costs {
    /// From the frame's counts (the culling pass's shading kinds, VPLs and irradiance points)
    /// and the probe: the reference traces |V|·|I| + |V|·|S_diffuse| rays and sums
    /// |S_translucent|·|I| terms; the triplet draws the probe's samples per pixel.
    #[must_use]
    pub fn estimate(counts: &Counts, vpls: usize, irradiance: usize, pixels: u32, probe: &Probe, group: u32) -> Self {
        let (v, i) = (vpls as f64, irradiance as f64);
        let rays = v * i + v * counts.shading_diffuse as f64;
        let rd = counts.shading_translucent as f64 * i;
        let samples = probe.samples_per_pixel(group) * f64::from(pixels);
        Self {
            reference_rays: rays,
            reference_rd_terms: rd,
            reference_core_seconds: rays * CORE_S_PER_RAY + rd * CORE_S_PER_RD,
            triplet_samples: samples,
            triplet_core_seconds: samples * CORE_S_PER_SAMPLE,
            pixels,
        }
    }

    /// The cheaper method; the exact one on a tie.
    #[must_use]
    pub fn choose(&self) -> Method {
        if self.triplet_core_seconds < self.reference_core_seconds {
            Method::Triplet
        } else {
            Method::Reference
        }
    }
}

/// `auto`'s choice, for `--stats` and the message on stderr.
#[derive(Debug, Clone, Serialize)]
pub struct AutoReport {
    pub chose: &'static str,
    pub reason: String,
    pub costs: Costs,
    pub probe: Probe,
}

impl AutoReport {
    fn new(chose: Method, costs: &Costs, probe: &Probe) -> Self {
        let reason = format!(
            "estimated {:.3} core-s for reference ({:.2e} shadow rays, {:.2e} R_d terms) against {:.3} core-s for \
             triplet ({:.0} samples per pixel over a probe of {} pixels, {} of them warm-started)",
            costs.reference_core_seconds,
            costs.reference_rays,
            costs.reference_rd_terms,
            costs.triplet_core_seconds,
            costs.triplet_samples / f64::from(costs.pixels.max(1)),
            probe.pixels + probe.warm_pixels,
            probe.warm_pixels
        );
        Self {
            chose: chose.name(),
            reason,
            costs: *costs,
            probe: *probe,
        }
    }
}

/// Irradiance points whose light cuts the cost estimate computes to price jensen-buhler's
/// (an even subsample; their rays per point scale to the whole set).
const LIGHTCUT_PROBE_POINTS: usize = 256;

/// What a render of a scene is expected to cost with each method, on this machine.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MethodCosts {
    /// The cost model `auto` uses (reference and triplet).
    pub costs: Costs,
    pub probe: Probe,
    /// Jensen–Buhler with per-point light cuts: its shadow rays (the probed light cuts'
    /// rays per point times the points, plus the exact gather of the diffuse points) and
    /// their core-seconds — a lower bound: the hierarchical R_d gather per translucent
    /// shading point is not modelled (it was 0.4–9× the rest in tests/info_costs.rs).
    pub jensen_buhler_rays: f64,
    pub jensen_buhler_core_seconds: f64,
    /// CPU seconds of what every method does first (BVH, VPLs, the culling pass, the
    /// irradiance points and the trees), measured while estimating; included in each total.
    pub setup_core_seconds: f64,
    /// Worker threads a render would use.
    pub threads: usize,
}

impl MethodCosts {
    /// Estimated core-seconds of `method` (auto: the one it would choose), setup included.
    #[must_use]
    pub fn core_seconds(&self, method: Method) -> f64 {
        self.setup_core_seconds
            + match method {
                Method::Reference => self.costs.reference_core_seconds,
                Method::Triplet => self.costs.triplet_core_seconds,
                Method::JensenBuhler => self.jensen_buhler_core_seconds,
                Method::Auto => self.costs.reference_core_seconds.min(self.costs.triplet_core_seconds),
            }
    }
}

/// Estimates what rendering `world` costs with each method, by doing the work every method
/// does first and probing the rest: the triplet method on `auto`'s probe pixels, and the
/// light cuts of [`LIGHTCUT_PROBE_POINTS`] irradiance points for jensen-buhler. Its own time
/// is about the setup's plus a probe's, so a second or two where a render takes minutes.
pub fn estimate_costs(world: &World, opts: &FrameOptions) -> Result<MethodCosts> {
    let prof = Profiler::new();
    let (cpu0, wall0) = (crate::profile::process_cpu_seconds(), Instant::now());
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let bands = bands(world, opts.triplet.tile_pixels);
    let pre = prepare_tables(world, opts, &prof, &bvh, &bands)?;
    let (vpls, irr, counts) = (&pre.vpls, &pre.irradiance, &pre.shading);
    let ts = prepare_triplet(world, opts, &prof, vpls, irr, &pre.vpl_report)?;
    let setup = match (cpu0, crate::profile::process_cpu_seconds()) {
        (Some(a), Some(b)) => b - a,
        _ => wall0.elapsed().as_secs_f64(),
    };
    let probe = probe_triplet(world, &bvh, &ts, opts)?;
    let pixels = world.render.width * world.render.height;
    let costs = Costs::estimate(counts, vpls.len(), irr.len(), pixels, &probe, opts.triplet.warm_group);
    // Jensen–Buhler: light cuts on an even subsample of the irradiance points.
    let step = irr.len().div_ceil(LIGHTCUT_PROBE_POINTS).max(1);
    let mut sub = crate::tables::irradiance::IrradianceTable::default();
    for i in (0..irr.len()).step_by(step) {
        sub.push(irr.position(i), irr.normal(i), irr.area[i], irr.object[i]);
    }
    let settings = stages::lightcut::LightcutSettings {
        error: world.method.lightcut_error,
        max_cut: stages::lightcut::DEFAULT_MAX_CUT,
    };
    let lightcut_rays = if sub.is_empty() {
        0.0
    } else {
        let (_, rays, _) = stages::lightcut::run(world, &bvh, &ts.lights, &sub, &settings, &|_| {});
        rays as f64 / sub.len() as f64 * irr.len() as f64
    };
    let jb_rays = lightcut_rays + vpls.len() as f64 * counts.shading_diffuse as f64;
    Ok(MethodCosts {
        costs,
        probe,
        jensen_buhler_rays: jb_rays,
        jensen_buhler_core_seconds: jb_rays * CORE_S_PER_RAY,
        setup_core_seconds: setup,
        threads: rayon::current_num_threads(),
    })
}

/// The triplet method (docs/design.md): per tile, every pixel refined by its rounds of
/// heap → bounds → samples → visibility → estimate until it is done.
#[allow(clippy::too_many_arguments)]
fn render_triplet(
    world: &World,
    opts: &FrameOptions,
    prof: &Profiler,
    bvh: &Bvh,
    ts: TripletSetup,
    bands: &[(u32, u32)],
    window: &Window,
    film: &mut Film,
    budget: u64,
) -> Result<TripletReport> {
    let settings = &opts.triplet;
    let stop = ts.stop;
    let mut report = TripletReport {
        z: stop.z,
        dark_floor: stop.floor,
        samples_per_triplet: settings.samples,
        sigma_floor: settings.sigma_floor,
        split: match settings.split {
            SplitRule::Diagonal => "diagonal",
            SplitRule::ChildBound => "child-bound",
        },
        sharing: settings.share,
        cache_capacity: settings.cache_capacity,
        ..TripletReport::default()
    };
    let ctx = ts.context(world, settings, bvh);
    let albedo = &ts.albedo;
    let cache = PairCache::new(settings.cache_capacity);
    let threads = rayon::current_num_threads();
    let limits = Limits {
        validate: opts.validate,
        check_rows: &|rows: usize| {
            crate::budget::check_triplet_rows(world, budget, rows.saturating_mul(threads), opts.memory_limit.as_ref())
        },
    };
    let width = world.render.width;
    let bar = progress_bar(opts.progress, window.pixels(), "triplet");
    let mut cut_total = 0u64;
    for &(first, count) in bands {
        let (y0, y1) = (first / width, (first + count) / width);
        if !(y1 > window.y0 && y0 < window.y1) {
            continue;
        }
        interrupted()?;
        report.tiles += 1;
        let shading = prof.stage("shading", count as usize, || {
            let t = stages::shading::run(world, bvh, first, count);
            let n = t.len();
            (t, n)
        });
        // Warm-start groups: runs of up to `g` pixels of one row, aligned to x = 0 so that
        // they do not depend on the window. A group the window cuts on its left is refined
        // from its start: the pixels left of the window only seed the ones after them, so
        // they get shading trees too (the extended window) but never reach the film.
        let g = settings.warm_group.max(1);
        let grown = Window {
            x0: window.x0 / g * g,
            ..*window
        };
        let tile = prof.stage("trees", shading.len(), || {
            let t = stages::trees::run_tile(world, shading, Some(&grown));
            let n = t.trees.nodes.len();
            (t, n)
        });
        if opts.validate {
            check(true, "shading trees", tile.trees.validate(&tile.shading, &tile.weight))?;
        }
        let mut groups: Vec<(u32, u32)> = Vec::new();
        for y in y0.max(window.y0)..y1.min(window.y1) {
            let mut x = grown.x0;
            while x < window.x1 {
                let end = (x + g).min(window.x1);
                groups.push((y * width + x - first, y * width + end - first));
                x += g;
            }
        }
        // Every pixel of the tile is refined from its first round to its last by one worker
        // (its heap and triplets stay in that worker's caches), one group per rayon task, in
        // order; pixels share only the cache and, within a group, the warm start.
        let chunks: Vec<Result<(Vec<PixelResult>, LocalProfile)>> = prof.stage("refine", groups.len(), || {
            // One worker's scratch per rayon split, not per group: its tables keep their
            // allocations from group to group (a fresh scratch per chunk of 8 pixels regrew
            // every column, memmove 5% of a bunny-skimmilk-large render, 2026-12-16).
            let r: Vec<_> = groups
                .par_iter()
                .map_init(Worker::default, |worker, &(b, e)| {
                    let mut out = Vec::with_capacity((e - b) as usize);
                    for p in b..e {
                        interrupted()?;
                        if p == b {
                            worker.px.warm.clear(); // a group's first pixel starts from the roots
                        }
                        out.push(refine_pixel(&ctx, &tile, albedo, &cache, worker, first, p, &limits)?);
                    }
                    Ok((out, std::mem::take(&mut worker.profile)))
                })
                .collect();
            (r, groups.len())
        });
        // Film and report, in pixel order.
        for chunk in chunks {
            let (results, profile) = chunk?;
            prof.merge(&profile);
            for r in results {
                report.samples += r.samples;
                report.shadow_rays += r.rays;
                if !window.contains(r.pixel, width) {
                    continue; // a warm-start seed left of the window
                }
                let gp = r.pixel as usize;
                film.rgb[gp] = r.rgb;
                film.relerr[gp] = r.relerr;
                film.cut[gp] = r.cut as f32;
                film.converged[gp] = if r.at_limit { 0.0 } else { 1.0 };
                cut_total += r.cut;
                report.max_cut = report.max_cut.max(r.cut);
                report.pixels_refined += u64::from(r.cut > 0);
                report.pixels_converged += u64::from(!r.at_limit);
                report.pixels_at_cut_limit += u64::from(r.at_limit);
                report.triplets_refined += u64::from(r.refined);
                report.exact_sums += u64::from(r.exact_count);
                report.triplets_created += r.created;
                report.peak_triplet_rows = report.peak_triplet_rows.max(r.created);
                report.rounds += u64::from(r.rounds);
            }
        }
        for p in 0..tile.shading.pixels() as u32 {
            if !window.contains(first + p, width) {
                film.converged[(first + p) as usize] = 0.0;
            }
        }
    }
    bar.finish_and_clear();
    report.mean_cut = cut_total as f64 / window.pixels().max(1) as f64;
    let counts = cache.counts();
    report.cache_entries_peak = counts.peak as usize;
    report.cache_hits = counts.hits;
    report.cache_misses = counts.misses;
    report.cache_evictions = counts.evictions;
    report.cache_hit_rate = counts.hits as f64 / (counts.hits + counts.misses).max(1) as f64;
    Ok(report)
}

/// A worker's scratch: the pixel state, the round table and the stages' own scratch,
/// reused from pixel to pixel, and the worker's stage totals.
#[derive(Default)]
struct Worker {
    px: PixelState,
    round: RoundTable,
    bounds: stages::bounds::Scratch,
    visibility: stages::visibility::Scratch,
    profile: LocalProfile,
}

/// The checks a pixel's refinement runs as it goes.
struct Limits<'a> {
    /// Check every table's invariants after its stage.
    validate: bool,
    /// The memory check of a pixel's triplet rows (run as the table doubles past 64 k rows).
    check_rows: &'a (dyn Fn(usize) -> Result<()> + Sync),
}

/// What one refined pixel gives the film and the report.
struct PixelResult {
    pixel: u32,
    rgb: [f64; 3],
    relerr: f32,
    cut: u64,
    at_limit: bool,
    refined: u32,
    exact_count: u32,
    created: u64,
    samples: u64,
    rays: u64,
    rounds: u32,
}

/// The rounds of one pixel: heap → bounds → samples → visibility → estimate until its
/// stopping test passes (then the optional final pass), each stage timed into the worker's
/// totals. Pixel `p` of the tile that starts at image pixel `first`.
#[allow(clippy::too_many_arguments)]
fn refine_pixel(
    ctx: &RoundContext<'_>,
    tile: &Tile,
    albedo: &[[f32; 3]],
    cache: &PairCache,
    w: &mut Worker,
    first: u32,
    p: u32,
    limits: &Limits<'_>,
) -> Result<PixelResult> {
    let validate = limits.validate;
    let Worker {
        px,
        round,
        bounds,
        visibility,
        profile,
    } = w;
    px.reset(first + p, p);
    round.samples = 0;
    round.rays_traced = 0;
    let mut pass = Pass::Refine;
    let mut next_check = 0;
    loop {
        round.clear();
        let t0 = Instant::now();
        match pass {
            Pass::Refine => {
                stages::heap::run(ctx, tile, px, round);
                let t1 = Instant::now();
                profile.add("heap", t1 - t0, px.cut.heap.len(), round.new.len());
                if round.new.is_empty() {
                    if ctx.settings.final_samples == 0 || px.cut.heap.is_empty() {
                        break;
                    }
                    // Every triplet left in the cut is estimated anew from samples drawn after
                    // the cut was fixed (the stage order of a round, without heap and bounds).
                    pass = Pass::Final;
                    round.new.extend(px.cut.heap.iter().map(|e| e.id));
                } else {
                    px.rounds += 1;
                    stages::bounds::run(ctx, tile, &mut px.triplets, &round.new, bounds);
                    profile.add("bounds", t1.elapsed(), round.new.len(), round.new.len());
                }
            }
            Pass::Final => break,
        }
        let t2 = Instant::now();
        stages::samples::run(ctx, tile, albedo, px, cache, round, pass);
        let t3 = Instant::now();
        profile.add("samples", t3 - t2, round.new.len(), round.rows.len());
        stages::visibility::run(ctx, cache, round, visibility);
        let t4 = Instant::now();
        profile.add("visibility", t4 - t3, round.missing.len(), round.rays.len());
        if validate {
            check(true, "round", round.validate())?;
        }
        stages::estimate::run(ctx, tile, px, round, pass);
        profile.add("estimate", t4.elapsed(), round.rows.len(), round.new.len());
        if validate {
            check(true, "triplets", px.triplets.validate())?;
        }
        let rows = px.triplets.len();
        if rows >= 1 << 16 && rows >= next_check {
            (limits.check_rows)(rows)?;
            next_check = 2 * rows;
        }
    }
    if ctx.settings.warm_group > 1 {
        let mut warm = std::mem::take(&mut px.warm);
        warm.capture(&tile.trees, px);
        px.warm = warm;
    }
    // Film: direct radiance, exact sums and the cut's estimates.
    let cut = &px.cut;
    let mut rgb = cut.exact_sum;
    for s in tile.shading.pixel_rows(p as usize) {
        let wt = f64::from(tile.shading.weight[s]);
        for c in 0..3 {
            rgb[c] += wt * f64::from(tile.shading.direct[s][c]);
        }
    }
    for entry in cut.heap.iter() {
        let est = px.triplets.est[entry.id as usize];
        for c in 0..3 {
            rgb[c] += est[c];
        }
    }
    let half = ctx.stop.z * cut.var.sqrt();
    let relerr = if half == 0.0 {
        0.0
    } else if cut.lum > 0.0 {
        (half / cut.lum).min(1e30) as f32
    } else {
        1e30
    };
    Ok(PixelResult {
        pixel: first + p,
        rgb,
        relerr,
        cut: cut.size() as u64,
        at_limit: cut.at_limit,
        refined: cut.refined,
        exact_count: cut.exact_count,
        created: px.triplets.len() as u64,
        samples: round.samples,
        rays: round.rays_traced,
        rounds: px.rounds,
    })
}

/// The largest fraction of incident light any object of the scene sends back: the largest
/// albedo channel of a diffuse material, the largest total diffuse reflectance `R_d,total`
/// of a translucent one (docs/design.md §1). The dark-pixel floor is relative to a surface this
/// bright, not to a white one: a scene made only of a material of albedo 10⁻⁴ has every
/// pixel below a white surface's floor and would stop at its first triplets (found by
/// `tests/stress.rs`, `dark_material_alone_converges_within_epsilon`).
fn brightest_reflectance(world: &World) -> f64 {
    world
        .objects
        .iter()
        .map(|o| match &world.materials[o.material as usize].kind {
            crate::scene::MaterialKind::Diffuse { albedo } => albedo.iter().map(|a| f64::from(*a)).fold(0.0, f64::max),
            crate::scene::MaterialKind::Translucent { dipole, .. } => {
                dipole.total_reflectance().into_iter().fold(0.0, f64::max)
            }
            crate::scene::MaterialKind::Emitter { .. } => 0.0,
        })
        .fold(0.0, f64::max)
}

/// The stats as pretty-printed JSON.
pub fn stats_json(stats: &FrameStats) -> std::result::Result<String, serde_json::Error> {
    serde_json::to_string_pretty(stats)
}
