//! The schedule: the stages of a frame in order, each through the profiler (docs/design.md §4).
//!
//! ```text
//! load ─► bvh ─► vpls ─► shading (culling pass) ─► irradiance ─┬─► gather ─► reference (or trees ─► jensen_buhler) ─► film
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
use crate::scene::{Method, World};
use crate::stages;
use crate::tables::bvh::Bvh;
use crate::tables::cache::PairCache;
use crate::tables::film::{Film, Window};
use crate::tables::shading::{ShadingKind, ShadingTable, VisiblePoints};
use crate::tables::tree::{IrradianceTrees, LightTrees};
use crate::tables::triplet::{Pass, PixelCut, SplitRule, Tile, TripletSettings, TripletTable};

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
}

/// Counts of a frame, for `--stats`.
#[derive(Debug, Clone, Default, Serialize)]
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
    pub method: &'static str,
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
    let (vpls, vpl_report) = prof.stage("vpls", world.lights.len(), || {
        let r = stages::vpls::run(world, &bvh);
        let n = r.0.len();
        (r, n)
    });
    check(opts.validate, "vpls", vpls.validate())?;
    interrupted()?;

    // Culling needs the translucent points of the whole view (never of one window, so that
    // windows merge into the same image), gathered band by band.
    let bands = bands(world, opts.triplet.tile_pixels);
    let mut visible = VisiblePoints::default();
    let mut counts = Counts::default();
    for &(first, count) in &bands {
        let t = prof.stage("shading", count as usize, || {
            let t = stages::shading::run(world, &bvh, first, count);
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

    let mut film = Film::new(w as usize, h as usize);
    let mut triplet_report = None;
    let mut jb_report = None;
    match world.method.method {
        Method::Reference | Method::JensenBuhler => {
            let shading = stages::shading::run(world, &bvh, 0, pixels);
            let bar = progress_bar(
                opts.progress,
                (irr.len() + shading.len()) as u64,
                world.method.method.name(),
            );
            let tick = |n: u64| bar.inc(n);
            let (e, rays) = prof.stage("gather", irr.len(), || {
                let r = stages::gather::run(world, &bvh, &vpls, &irr, &tick);
                let n = r.0.len();
                (r, n)
            });
            counts.shadow_rays += rays;
            interrupted()?;
            if world.method.method == Method::JensenBuhler {
                let trees = prof.stage("trees", irr.len(), || {
                    let t = crate::tables::tree::build_irradiance_trees(&irr);
                    let n = t.nodes.len();
                    (t, n)
                });
                check(opts.validate, "irradiance trees", trees.validate())?;
                let (r, report) = prof.stage("jensen_buhler", shading.len(), || {
                    let r =
                        stages::jensen_buhler::run(world, &bvh, &vpls, &trees, &e, &shading, &window, &mut film, &tick);
                    (r, pixels as usize)
                });
                counts.shadow_rays += r;
                jb_report = Some(report);
            } else {
                counts.shadow_rays += prof.stage("reference", shading.len(), || {
                    let r = stages::reference::run(world, &bvh, &vpls, &irr, &e, &shading, &window, &mut film, &tick);
                    (r, pixels as usize)
                });
            }
            bar.finish_and_clear();
            interrupted()?;
        }
        Method::Triplet => {
            let report = render_triplet(
                world,
                opts,
                &prof,
                &bvh,
                &vpls,
                &irr,
                &vpl_report,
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
        method: world.method.method.name(),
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

/// The triplet method (docs/design.md §2, §4): trees for the frame, then per tile, rounds of
/// heap → bounds → samples → visibility → estimate until every pixel is done.
#[allow(clippy::too_many_arguments)]
fn render_triplet(
    world: &World,
    opts: &FrameOptions,
    prof: &Profiler,
    bvh: &Bvh,
    vpls: &crate::tables::vpl::VplTable,
    irr: &crate::tables::irradiance::IrradianceTable,
    vpl_report: &stages::vpls::VplReport,
    bands: &[(u32, u32)],
    window: &Window,
    film: &mut Film,
    budget: u64,
) -> Result<TripletReport> {
    let settings = &opts.triplet;
    if settings.samples == 0 || !(settings.sigma_floor >= 0.0) || settings.tile_pixels == 0 {
        return Err(Error::usage(format!(
            "triplet settings: samples = {} must be >= 1, sigma_floor = {} >= 0, tile_pixels = {} >= 1",
            settings.samples, settings.sigma_floor, settings.tile_pixels
        )));
    }
    let c2 = world.vpls.clamp * world.vpls.clamp;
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
    let stop = stages::estimate::StopRule {
        z: normal_quantile(0.5 * (1.0 + world.method.alpha)),
        epsilon: world.method.epsilon,
        floor: world.method.epsilon * settings.dark_floor * scale,
    };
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
    let round = Round {
        world,
        settings,
        prof,
        bvh,
        lights: &lights,
        irr_trees: &irr_trees,
        c2,
        stop,
    };
    let mut cache = PairCache::new(settings.cache_capacity);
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
        let (trees, mut weight) = prof.stage("trees", shading.len(), || {
            // Rows of pixels outside the window get no tree, hence no triplets.
            let (_, mut weight) = stages::trees::run_tile(world, &shading);
            for p in 0..shading.pixels() {
                if !window.contains(first + p as u32, width) {
                    for s in shading.pixel_rows(p) {
                        weight[s] = 0.0;
                    }
                }
            }
            let trees = crate::tables::tree::build_shading_trees(&shading, &weight);
            let n = trees.nodes.len();
            ((trees, weight), n)
        });
        let pixel_count = shading.pixels();
        let mut tile = Tile {
            shading,
            trees,
            weight: std::mem::take(&mut weight),
            triplets: TripletTable::default(),
            cuts: vec![PixelCut::default(); pixel_count],
        };
        if opts.validate {
            check(true, "shading trees", tile.trees.validate(&tile.shading, &tile.weight))?;
        }
        loop {
            interrupted()?;
            crate::budget::check_triplet_rows(world, budget, tile.triplets.len(), opts.memory_limit.as_ref())?;
            // Reclaim dead rows once they are the majority: the table stays within twice the
            // live cut, and compaction costs O(rows) at most every other doubling.
            if tile.triplets.dead_count > 4096 && 2 * tile.triplets.dead_count > tile.triplets.len() {
                prof.stage("compact", tile.triplets.len(), || {
                    tile.triplets.compact(&mut tile.cuts);
                    ((), tile.triplets.len())
                });
            }
            let new = prof.stage("heap", tile.cuts.len(), || {
                let r = stages::heap::run(world, settings, &lights, &irr_trees, &mut tile, c2);
                let n = r.len();
                (r, n)
            });
            if new.is_empty() {
                break;
            }
            report.rounds += 1;
            cache.tick();
            prof.stage("bounds", new.len(), || {
                stages::bounds::run(world, settings, &lights, &irr_trees, &mut tile, &new, c2);
                ((), new.len())
            });
            round.sample_and_estimate(&mut tile, &mut cache, &mut report, &new, Pass::Refine);
        }
        if settings.final_samples > 0 {
            // Every triplet left in a cut is estimated anew from samples drawn after the cut
            // was fixed (the stage order of a round, without the heap).
            let ids: Vec<u32> = tile.cuts.iter().flat_map(|c| c.heap.iter().map(|e| e.id)).collect();
            if !ids.is_empty() {
                round.sample_and_estimate(&mut tile, &mut cache, &mut report, &ids, Pass::Final);
            }
        }
        if opts.validate {
            check(true, "triplets", tile.triplets.validate())?;
        }
        // Film: direct radiance, exact sums and the cut's estimates.
        for p in 0..tile.shading.pixels() {
            let gp = first as usize + p;
            if !window.contains(gp as u32, width) {
                film.converged[gp] = 0.0;
                continue;
            }
            let cut = &tile.cuts[p];
            let mut rgb = cut.exact_sum;
            for s in tile.shading.pixel_rows(p) {
                let wt = f64::from(tile.shading.weight[s]);
                for c in 0..3 {
                    rgb[c] += wt * f64::from(tile.shading.direct[s][c]);
                }
            }
            for entry in cut.heap.iter() {
                let est = tile.triplets.est[entry.id as usize];
                for c in 0..3 {
                    rgb[c] += est[c];
                }
            }
            film.rgb[gp] = rgb;
            let half = stop.z * cut.var.sqrt();
            film.relerr[gp] = if half == 0.0 {
                0.0
            } else if cut.lum > 0.0 {
                (half / cut.lum).min(1e30) as f32
            } else {
                1e30
            };
            film.cut[gp] = cut.size() as f32;
            film.converged[gp] = if cut.at_limit { 0.0 } else { 1.0 };
            cut_total += cut.size() as u64;
            report.max_cut = report.max_cut.max(cut.size() as u64);
            if cut.size() > 0 {
                report.pixels_refined += 1;
            }
            report.pixels_converged += u64::from(!cut.at_limit);
            report.pixels_at_cut_limit += u64::from(cut.at_limit);
            report.triplets_refined += u64::from(cut.refined);
            report.exact_sums += u64::from(cut.exact_count);
        }
        report.triplets_created += tile.triplets.created;
        report.peak_triplet_rows = report.peak_triplet_rows.max(tile.triplets.len() as u64);
        bar.inc(window.pixels().min(u64::from(count)));
    }
    bar.finish_and_clear();
    report.mean_cut = cut_total as f64 / window.pixels().max(1) as f64;
    report.cache_entries_peak = cache.peak;
    report.cache_hits = cache.hits;
    report.cache_misses = cache.misses;
    report.cache_evictions = cache.evictions;
    report.cache_hit_rate = cache.hits as f64 / (cache.hits + cache.misses).max(1) as f64;
    Ok(report)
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

/// What every sampling round of a frame reads.
struct Round<'a> {
    world: &'a World,
    settings: &'a TripletSettings,
    prof: &'a Profiler,
    bvh: &'a Bvh,
    lights: &'a LightTrees,
    irr_trees: &'a IrradianceTrees,
    c2: f32,
    stop: stages::estimate::StopRule,
}

impl Round<'_> {
    /// Samples, visibility, cache and estimate for triplets `new` of `tile`.
    fn sample_and_estimate(
        &self,
        tile: &mut Tile,
        cache: &mut PairCache,
        report: &mut TripletReport,
        new: &[u32],
        pass: Pass,
    ) {
        let (world, settings, prof, bvh, c2) = (self.world, self.settings, self.prof, self.bvh, self.c2);
        let (lights, irr_trees) = (self.lights, self.irr_trees);
        let req = prof.stage("samples", new.len(), || {
            let r = stages::samples::run(world, settings, bvh, lights, irr_trees, tile, new, cache, c2, pass);
            let n = r.samples.len();
            (r, n)
        });
        let vis = prof.stage("visibility", req.missing.len() + req.diffuse_rays.len(), || {
            let v = stages::visibility::run(world, bvh, lights, irr_trees, &req.missing, &req.diffuse_rays, c2);
            let n = v.rays as usize;
            (v, n)
        });
        report.samples += req.samples.len() as u64;
        report.shadow_rays += vis.rays;
        let mut req = req;
        prof.stage("cache", req.missing.len(), || {
            for ((key, slot), value) in req.missing.iter().zip(&vis.values) {
                cache.insert(*key, *value);
                req.values[*slot as usize] = *value;
            }
            ((), cache.len())
        });
        prof.stage("estimate", new.len(), || {
            stages::estimate::run(
                world,
                settings,
                lights,
                irr_trees,
                tile,
                new,
                &req.samples,
                &req.values,
                &vis.diffuse,
                c2,
                &self.stop,
                pass,
            );
            ((), new.len())
        });
        prof.stage("cache", cache.len(), || {
            cache.evict();
            ((), cache.len())
        });
    }
}

/// The stats as pretty-printed JSON.
pub fn stats_json(stats: &FrameStats) -> std::result::Result<String, serde_json::Error> {
    serde_json::to_string_pretty(stats)
}
