//! What a frame costs before it is rendered: `auto`'s probe of the triplet method on a grid of
//! pixels, the cost model it chooses a method by ([`Costs`]), and the estimate of every
//! method's cost that `tricut info` prints ([`estimate_costs`]).

use std::time::Instant;

use serde::Serialize;

use super::options::{Counts, FrameOptions};
use super::prepare::{bands, prepare_tables};
use super::triplet::{Limits, TripletSetup, Worker, prepare_triplet, refine_pixel};
use crate::error::Result;
use crate::interrupt::check as interrupted;
use crate::profile::Profiler;
use crate::scene::{Method, World};
use crate::stages;
use crate::tables::bvh::Bvh;
use crate::tables::cache::PairCache;

/// Pixels the `auto` probe refines (at most; a grid over the whole image, never over one
/// window, so that every window of a frame makes the same choice); with a warm start, pairs of
/// neighbours, the left one from the roots and the right one warm-started from it.
pub(super) const PROBE_PIXELS: usize = 48;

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
pub(super) fn probe_triplet(world: &World, bvh: &Bvh, ts: &TripletSetup, opts: &FrameOptions) -> Result<Probe> {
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
/// Then scaled by two changes measured as ratios in one run each (2026-12-16 evening, machine
/// loaded by builds): the AVX-512/AVX2 subsurface kernel took the bunny reference stage at
/// 16² from 1.71 s to 0.56 s (×0.33: 12 ns per term), and the occluder hint took the
/// gather-bound bunny reference to 0.909× its CPU time (0.27 µs per candidate ray).
pub const CORE_S_PER_RAY: f64 = 0.27e-6;
pub const CORE_S_PER_RD: f64 = 12e-9;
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
    pub(super) fn new(chose: Method, costs: &Costs, probe: &Probe) -> Self {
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
        sub.push_cell(
            irr.position(i),
            irr.normal(i),
            irr.area[i],
            irr.kernel_area[i],
            irr.object[i],
        );
    }
    let settings = stages::lightcut::LightcutSettings {
        error: world.method.lightcut_error,
        max_cut: stages::lightcut::DEFAULT_MAX_CUT,
    };
    let per_point = if sub.is_empty() {
        0.0
    } else {
        let (_, rays, _) = stages::lightcut::run(world, &bvh, &ts.lights, &sub, &settings, &|_| {});
        rays as f64 / sub.len() as f64
    };
    // Diffuse points: the light-cut variant cuts their lights too (taken at the irradiance
    // points' rate, the same trees and criterion); the exact variant gathers every VPL.
    let diffuse_per_point = if world.method.irradiance == crate::scene::JbIrradiance::Lightcut && !sub.is_empty() {
        per_point
    } else {
        vpls.len() as f64
    };
    let jb_rays = per_point * irr.len() as f64 + diffuse_per_point * counts.shading_diffuse as f64;
    Ok(MethodCosts {
        costs,
        probe,
        jensen_buhler_rays: jb_rays,
        jensen_buhler_core_seconds: jb_rays * CORE_S_PER_RAY,
        setup_core_seconds: setup,
        threads: rayon::current_num_threads(),
    })
}
