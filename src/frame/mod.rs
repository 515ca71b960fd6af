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
//!
//! **Files.** The schedule of [`render`] is here; `options.rs` holds what a frame is handed,
//! `prepare.rs` the stages every method runs first, `triplet.rs` the triplet method's tiles
//! and rounds, and `cost.rs` `auto`'s probe and the cost estimates.

mod cost;
mod options;
mod prepare;
mod triplet;

use serde::Serialize;

pub use self::cost::{AutoReport, CORE_S_PER_RAY, CORE_S_PER_RD, Costs, MethodCosts, Probe, estimate_costs};
pub use self::options::{Counts, FrameOptions, Prepared, PreparedIrradiance};
pub use self::prepare::{irradiance_rule, prepare};
pub use self::triplet::TripletReport;

use self::cost::{PROBE_PIXELS, probe_triplet};
use self::options::{check, progress_bar};
use self::prepare::{bands, exact_irradiance, prepare_tables, window_sees_translucent};
use self::triplet::{prepare_shared, prepare_triplet, render_triplet};
use crate::error::{Error, Result};
use crate::interrupt::check as interrupted;
use crate::profile::{Profiler, StageStats};
use crate::scene::{JbIrradiance, Method, World};
use crate::stages;
use crate::stages::jensen_buhler::JensenBuhlerReport;
use crate::tables::bvh::Bvh;
use crate::tables::film::{Film, Window};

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
    /// The half-set estimate of the discretisation's own error (with `FrameOptions::halves`).
    pub discretisation: Option<stages::discretisation::DiscretisationReport>,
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
    if opts.halves {
        film.measure_halves();
    }
    // The points' half-set weights are in the table when the frame made it with `halves`, or
    // when the prepared file that holds it was made so (otherwise they are 0).
    let points_halves = opts.halves && (irr.is_empty() || irr.half.iter().any(|h| *h != 0.0));
    // The triplet method's shared table serves translucent pixels only: a window without one
    // skips it (the image is the same bit for bit).
    let needs_table = || {
        if window == Window::full(w, h) {
            counts.shading_translucent > 0
        } else {
            window_sees_translucent(world, &bvh, &window)
        }
    };
    let mut triplet_report = None;
    let mut jb_report = None;
    let mut setup = None;
    let mut auto = None;
    let method = match world.method.method {
        Method::Auto => {
            let mut ts = prepare_triplet(world, opts, &prof, vpls, irr, &vpl_report)?;
            let group = opts.triplet.warm_group;
            let probe = |ts: &triplet::TripletSetup| {
                prof.stage("probe", PROBE_PIXELS, || {
                    let p = probe_triplet(world, &bvh, ts, opts);
                    let n = p.as_ref().map_or(0, |p| p.pixels);
                    (p, n)
                })
            };
            // The triplet method's plain form first: its probe needs no table.
            let plain_probe = probe(&ts)?;
            interrupted()?;
            let plain = Costs::estimate(&counts, vpls.len(), irr.len(), pixels, &plain_probe, group, 0.0);
            // The shared table is paid before its probe can say what the pixels cost: it is
            // built only when it alone is expected to cost less than the cheaper of the
            // reference and the plain form (on Cornell, 262k points for 16k pixels, it is not).
            let guess = cost::shared_rays_guess(irr.len(), &opts.triplet) * cost::CORE_S_PER_SHARED_RAY;
            let mut best = (plain, plain_probe);
            if guess > 0.0 && guess < plain.triplet_core_seconds.min(plain.reference_core_seconds) && needs_table() {
                let rays = prepare_shared(world, opts, &prof, &bvh, &mut ts)? as f64;
                let p = probe(&ts)?;
                interrupted()?;
                let c = Costs::estimate(&counts, vpls.len(), irr.len(), pixels, &p, group, rays);
                if c.triplet_core_seconds < plain.triplet_core_seconds {
                    best = (c, p);
                } else {
                    ts.shared = None; // the plain form is expected to be cheaper
                }
            }
            let (costs, probe) = best;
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
            // One set of light trees for both uses of the light cuts: E_i (unless a prepared
            // file holds it) and jensen-buhler's diffuse points.
            let lights = match lightcut {
                Some(_) => Some(prepare::light_trees(opts, &prof, vpls)?),
                None => None,
            };
            let mut lightcut_report = None;
            let made_e;
            let (e, e_half, rays) = match pre.irradiance_for(lightcut.as_ref()) {
                // A prepared file holds E_i, not its VPL halves.
                Some(e) => (e, None, 0),
                None => {
                    let (g, report) = exact_irradiance(
                        world,
                        &prof,
                        &bvh,
                        vpls,
                        irr,
                        lightcut.as_ref().zip(lights.as_ref()),
                        &tick,
                    )?;
                    lightcut_report = report;
                    let rays = g.rays;
                    made_e = g;
                    (made_e.e.as_slice(), made_e.half.as_deref(), rays)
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
                // The light-cut variant cuts the diffuse points' lights too, as a practitioner's
                // renderer would; the exact variant gathers every VPL there, as the reference.
                let cuts = lights
                    .as_ref()
                    .zip(lightcut)
                    .map(|(t, s)| stages::lightcut::DiffuseCuts::new(world, &bvh, t, s));
                let (r, report) = prof.stage("jensen_buhler", shading.len(), || {
                    let r = stages::jensen_buhler::run(
                        world,
                        &bvh,
                        vpls,
                        &trees,
                        e,
                        &shading,
                        &window,
                        &mut film,
                        &tick,
                        cuts.as_ref(),
                    );
                    (r, pixels as usize)
                });
                counts.shadow_rays += r;
                jb_report = Some(JensenBuhlerReport {
                    lightcut: lightcut_report,
                    ..report
                });
            } else {
                counts.shadow_rays += prof.stage("reference", shading.len(), || {
                    let r = stages::reference::run(
                        world,
                        &bvh,
                        vpls,
                        irr,
                        e,
                        e_half,
                        opts.halves,
                        &shading,
                        &window,
                        &mut film,
                        &tick,
                    );
                    (r, pixels as usize)
                });
                // Diffuse points gather every VPL: their VPL halves are measured whenever the
                // translucent ones' are (or when there are no irradiance points to need E_i's).
                film.halves_measured = [points_halves, opts.halves && (e_half.is_some() || irr.is_empty())];
            }
            bar.finish_and_clear();
            interrupted()?;
        }
        Method::Triplet | Method::Auto => {
            let ts = match setup {
                Some(ts) => ts,
                None => {
                    let mut ts = prepare_triplet(world, opts, &prof, vpls, irr, &vpl_report)?;
                    if needs_table() {
                        prepare_shared(world, opts, &prof, &bvh, &mut ts)?;
                    }
                    ts
                }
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
            // The shared mode's estimates sum many VPLs into one value, so its translucent
            // samples carry no VPL half: the VPL split is then not measured.
            let vpl_split = report.shared.is_none();
            triplet_report = Some(report);
            film.halves_measured = [points_halves, opts.halves && vpl_split];
        }
    }
    check(opts.validate, "film", film.validate())?;
    let discretisation = opts.halves.then(|| {
        prof.stage("discretisation", pixels as usize, || {
            (stages::discretisation::run(&film, &window), window.pixels() as usize)
        })
    });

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
        discretisation,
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

/// The stats as pretty-printed JSON.
pub fn stats_json(stats: &FrameStats) -> std::result::Result<String, serde_json::Error> {
    serde_json::to_string_pretty(stats)
}
