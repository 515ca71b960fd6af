//! The triplet method's part of the schedule (docs/design.md §4): the frame's trees and round
//! context (stage `trees`), then per tile the shading points and trees (stages `shading`,
//! `trees`) and every pixel refined by its rounds of heap → bounds → samples → visibility →
//! estimate, and the tile's film rows.

use std::time::{Duration, Instant};

use rayon::prelude::*;
use serde::Serialize;

use super::options::{FrameOptions, check, progress_bar};
use crate::error::{Error, Result};
use crate::interrupt::check as interrupted;
use crate::kernels::normal::normal_quantile;
use crate::profile::{LocalProfile, Profiler};
use crate::scene::World;
use crate::stages;
use crate::tables::bvh::Bvh;
use crate::tables::cache::PairCache;
use crate::tables::film::{Film, Halves, Window};
use crate::tables::round::{PixelState, RoundContext, RoundTable, StopRule};
use crate::tables::shared::SharedIrradiance;
use crate::tables::tree::{IrradianceTrees, LightTrees};
use crate::tables::triplet::{Pass, SplitRule, Tile, TripletSettings};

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
    /// Shadow rays of the frame: the pixels' and, in the shared mode, the irradiance table's.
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
    pub diffuse_floor: f64,
    pub exact_bound: u32,
    pub split: &'static str,
    pub sharing: bool,
    /// The shared mode's irradiance estimates (`TripletSettings::shared`), when it ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shared: Option<stages::shared::SharedReport>,
}

/// What the triplet method needs before its first pixel: the frame's trees and the scene
/// facts its round stages read.
pub(super) struct TripletSetup {
    pub(super) lights: LightTrees,
    irr_trees: IrradianceTrees,
    dipoles: Vec<Option<crate::physics::Dipole>>,
    pub(super) albedo: Vec<[f32; 3]>,
    stop: StopRule,
    /// The shared mode's table and its figures (stage `shared`); `None` renders the plain form.
    pub(super) shared: Option<(SharedIrradiance, stages::shared::SharedReport)>,
}

impl TripletSetup {
    pub(super) fn context<'a>(
        &'a self,
        world: &World,
        settings: &'a TripletSettings,
        bvh: &'a Bvh,
    ) -> RoundContext<'a> {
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
            halves: false,
            shared: self.shared.as_ref().map(|s| &s.0),
        }
    }
}

/// Builds the frame-level trees and the round context's tables (stage `trees`).
pub(super) fn prepare_triplet(
    world: &World,
    opts: &FrameOptions,
    prof: &Profiler,
    vpls: &crate::tables::vpl::VplTable,
    irr: &crate::tables::irradiance::IrradianceTable,
    vpl_report: &stages::vpls::VplReport,
) -> Result<TripletSetup> {
    let settings = &opts.triplet;
    let depths = 1..=stages::heap::MAX_SPLIT_DEPTH;
    if settings.samples == 0
        || !(settings.sigma_floor >= 0.0)
        || !(settings.diffuse_floor >= 0.0)
        || settings.tile_pixels == 0
        || !depths.contains(&settings.split_depth)
    {
        return Err(Error::usage(format!(
            "triplet settings: samples = {} must be >= 1, sigma_floor = {} and diffuse_floor = {} >= 0, tile_pixels = {} >= 1, split_depth = {} in 1..={}",
            settings.samples,
            settings.sigma_floor,
            settings.diffuse_floor,
            settings.tile_pixels,
            settings.split_depth,
            stages::heap::MAX_SPLIT_DEPTH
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
        shared: None,
    })
}

/// Builds the shared mode's irradiance table into `ts` (stage `shared`), when the settings ask
/// for the shared mode and the frame has irradiance points; returns its shadow rays.
pub(super) fn prepare_shared(
    world: &World,
    opts: &FrameOptions,
    prof: &Profiler,
    bvh: &Bvh,
    ts: &mut TripletSetup,
) -> Result<u64> {
    let settings = &opts.triplet;
    if !settings.shared || ts.irr_trees.points.is_empty() {
        return Ok(0);
    }
    let eta: Vec<f32> = ts.dipoles.iter().map(|d| d.as_ref().map_or(1.0, |d| d.eta)).collect();
    let inputs = stages::shared::Inputs {
        seed: world.render.seed,
        lights: &ts.lights,
        irr: &ts.irr_trees,
        bvh,
        eta: &eta,
        c2: world.vpls.clamp * world.vpls.clamp,
        streams: settings.shared_streams,
        cut: settings.shared_cut,
        // A `shared_cut_min` at or above `shared_cut` never stops a cut early (the refinement
        // reaches its size first), so it needs no case of its own.
        early: Some(crate::kernels::point_cut::EarlyStop {
            min: settings.shared_cut_min,
            share: settings.shared_cut_share,
        }),
        deep_cut: settings.shared_deep_cut,
    };
    let r = prof.stage("shared", ts.irr_trees.points.len(), || {
        let r = stages::shared::run(&inputs);
        let n = r.0.h.len();
        (r, n)
    });
    if opts.validate {
        check(
            true,
            "shared irradiance",
            r.0.validate(ts.irr_trees.points.len(), ts.irr_trees.nodes.len()),
        )?;
    }
    let rays = r.1.shadow_rays;
    ts.shared = Some(r);
    Ok(rays)
}

/// The triplet method (docs/design.md): per tile, every pixel refined by its rounds of
/// heap → bounds → samples → visibility → estimate until it is done.
#[allow(clippy::too_many_arguments)]
pub(super) fn render_triplet(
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
        diffuse_floor: settings.diffuse_floor,
        exact_bound: settings.exact_bound,
        split: match settings.split {
            SplitRule::Diagonal => "diagonal",
            SplitRule::ChildBound => "child-bound",
        },
        sharing: settings.share,
        cache_capacity: settings.cache_capacity,
        ..TripletReport::default()
    };
    let ctx = RoundContext {
        halves: opts.halves,
        ..ts.context(world, settings, bvh)
    };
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
                if let Some(h) = film.halves.get_mut(gp) {
                    *h = r.halves;
                }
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
    if let Some((table, r)) = &ts.shared {
        let mut r = r.clone();
        r.exact_points = table.exact.iter().filter(|e| e.get().is_some()).count() as u64;
        r.deep_points = table.deep_made();
        // The frame's rays: the pixels' and the table's.
        report.shadow_rays += r.shadow_rays;
        report.shared = Some(r);
    }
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
pub(super) struct Worker {
    pub(super) px: PixelState,
    round: RoundTable,
    bounds: stages::bounds::Scratch,
    visibility: stages::visibility::Scratch,
    profile: LocalProfile,
}

/// The checks a pixel's refinement runs as it goes.
pub(super) struct Limits<'a> {
    /// Check every table's invariants after its stage.
    pub(super) validate: bool,
    /// The memory check of a pixel's triplet rows (run as the table doubles past 64 k rows).
    pub(super) check_rows: &'a (dyn Fn(usize) -> Result<()> + Sync),
}

/// What one refined pixel gives the film and the report.
pub(super) struct PixelResult {
    pixel: u32,
    rgb: [f64; 3],
    halves: Halves,
    relerr: f32,
    cut: u64,
    at_limit: bool,
    refined: u32,
    exact_count: u32,
    pub(super) created: u64,
    pub(super) samples: u64,
    pub(super) rays: u64,
    rounds: u32,
}

/// One round in this many is timed by [`RoundClock`]. A 256² frame runs ~10⁷ rounds of
/// about a microsecond each, and reading the clock seven times a round took 3.6% of a
/// room-skin-256 frame (`perf`, 2026-12-22). With one round in 8 timed, a stage's total is
/// an estimate from ~10⁶ timed rounds; its calls and rows are still exact counts.
const TIME_EVERY: u32 = 8;

/// The clock of a pixel's rounds: reads the time only in the rounds it times, and then counts
/// each lap `TIME_EVERY` times over, so that the stage totals estimate the whole frame.
struct RoundClock {
    /// Rounds until the next timed one (0: this round is timed).
    left: u32,
}

impl RoundClock {
    fn new(pixel: u32) -> Self {
        Self {
            left: pixel % TIME_EVERY,
        }
    }

    /// The time now if this round is timed.
    #[inline]
    fn start(&self) -> Option<Instant> {
        (self.left == 0).then(Instant::now)
    }

    /// The time now and the lap since `from`, scaled to stand for the untimed rounds; zero in
    /// an untimed round.
    #[inline]
    fn lap(&self, from: Option<Instant>) -> (Option<Instant>, Duration) {
        match from {
            Some(t) => {
                let now = Instant::now();
                (Some(now), (now - t) * TIME_EVERY)
            }
            None => (None, Duration::ZERO),
        }
    }

    fn next_round(&mut self) {
        self.left = self.left.checked_sub(1).unwrap_or(TIME_EVERY - 1);
    }
}

/// The rounds of one pixel: heap → bounds → samples → visibility → estimate until its
/// stopping test passes (then the optional final pass), each stage counted into the worker's
/// totals and timed in one round of [`TIME_EVERY`]. Pixel `p` of the tile that starts at
/// image pixel `first`.
#[allow(clippy::too_many_arguments)]
pub(super) fn refine_pixel(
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
    // Rounds are timed one in `TIME_EVERY` (module docs of `profile`): which ones are offset by
    // the pixel, so that no round index (the seeding round, say) is favoured over the frame.
    let mut clock = RoundClock::new(px.pixel);
    loop {
        round.clear();
        let t0 = clock.start();
        match pass {
            Pass::Refine => {
                stages::heap::run(ctx, tile, px, round);
                let t1 = clock.lap(t0);
                profile.add("heap", t1.1, px.cut.heap.len(), round.new.len());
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
                    stages::bounds::run(ctx, tile, &mut px.triplets, &mut px.exact_g, &round.new, bounds);
                    profile.add("bounds", clock.lap(t1.0).1, round.new.len(), round.new.len());
                }
            }
            Pass::Final => break,
        }
        let t2 = clock.start();
        stages::samples::run(ctx, tile, albedo, px, cache, round, pass);
        let t3 = clock.lap(t2);
        profile.add("samples", t3.1, round.new.len(), round.rows.len());
        stages::visibility::run(ctx, cache, round, visibility);
        let t4 = clock.lap(t3.0);
        profile.add("visibility", t4.1, round.missing.len(), round.rays.len());
        if validate {
            check(true, "round", round.validate())?;
        }
        stages::estimate::run(ctx, tile, px, round, pass);
        profile.add("estimate", clock.lap(t4.0).1, round.rows.len(), round.new.len());
        clock.next_round();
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
    let mut halves = Halves {
        d: cut.exact_halves,
        var: [0.0; 2],
    };
    for entry in cut.heap.iter() {
        let est = px.triplets.est[entry.id as usize];
        for c in 0..3 {
            rgb[c] += est[c];
        }
        if let Some(h) = px.halves.get(entry.id as usize) {
            for q in 0..2 {
                halves.d[q] += h.d[q];
                halves.var[q] += h.var[q];
            }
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
        halves,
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
