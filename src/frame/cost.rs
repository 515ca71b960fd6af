//! What a frame costs before it is rendered: `auto`'s probe of the triplet method on a grid of
//! pixels, the cost model it chooses a method by ([`Costs`]), and the estimate of every
//! method's cost that `tricut info` prints ([`estimate_costs`]).

use std::time::Instant;

use serde::Serialize;

use super::options::{Counts, FrameOptions};
use super::prepare::{bands, prepare_tables};
use super::triplet::{Limits, TripletSetup, Worker, prepare_shared, prepare_triplet, refine_pixel};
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

/// Core-seconds per unit of work, measured on the quiet 2-core AMD EPYC VM (2026-12-18, release
/// build at 409d888, one thread where it says so):
/// - a candidate (VPL, point) pair of the exact gather, traced or culled by G and F_t, with its
///   share of the ray: 0.13 µs (`render scenes/bunny.toml --width 64 --height 64 --method
///   reference --threads 1 --stats`: the gather stage's 6.61e7 candidates in 8.70 s; Cornell
///   at 96², 4 spp, 16,384 VPLs and 262,144 points: 0.11 µs, from its 366 CPU-s);
/// - one `R_d` term of the reference's subsurface sum with the near-field kernel: 10 ns (the
///   same run: its reference stage, 4.355 s, less its 4.33e6 diffuse candidates, over
///   3.62e8 terms);
/// - one sample of the triplet probe, with its share of the refinement and of the rays at the
///   hit rates of a full render: 0.32 µs on the bunny (128², ε = 0.02: 63.3 CPU-s), 0.45 µs
///   on Cornell (96²), 0.29 µs on bunny-skimmilk-256 (BENCHMARKS.md): 0.4 µs;
/// - one shadow ray of jensen-buhler's per-point light cuts, with the cut's own work:
///   0.62 µs (the bunny at 64², `--method jensen-buhler --threads 1`: 7.53e6 rays in 4.68 s).
///
/// The figures before (0.27 µs a candidate, 12 ns a term, 0.75 µs a sample, measured under
/// load on another VM) put auto's reference 1.7× (bunny) to 2.4× (Cornell) above its real
/// cost.
///
/// - one shadow ray of the shared mode's per-point light cuts (stage `shared`), with the cut's
///   bounds: 0.52 µs (bunny-skimmilk-large at 96², ε = 0.02, 2026-12-18 at ff16c7d with the
///   table's first version: 1.73e7 rays in 4.49 s wall on 2 threads).
pub const CORE_S_PER_RAY: f64 = 0.13e-6;
pub const CORE_S_PER_RD: f64 = 10e-9;
const CORE_S_PER_SAMPLE: f64 = 0.4e-6;
const CORE_S_PER_LIGHTCUT_RAY: f64 = 0.62e-6;
pub(super) const CORE_S_PER_SHARED_RAY: f64 = 0.52e-6;

/// Shadow rays the shared mode's table is expected to take before it is built: one per
/// cluster of each point's cut and estimate, at the full `shared_cut` (a leaf cluster's single
/// ray, shared by the estimates, clusters that cannot light the point and cuts that stop at
/// `shared_cut_min` make it less: on cornell-marble-256, 13.8 M rays against the 21.5 M
/// guessed).
#[must_use]
pub fn shared_rays_guess(irradiance: usize, settings: &crate::tables::triplet::TripletSettings) -> f64 {
    if settings.shared {
        irradiance as f64 * f64::from(settings.shared_cut) * f64::from(settings.shared_streams)
    } else {
        0.0
    }
}

/// Estimated core-seconds of the two methods `auto` chooses from, for the whole frame.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Costs {
    pub reference_rays: f64,
    pub reference_rd_terms: f64,
    pub reference_core_seconds: f64,
    pub triplet_samples: f64,
    /// Shadow rays of the shared mode's irradiance table (0 without it).
    pub triplet_shared_rays: f64,
    pub triplet_core_seconds: f64,
    /// Pixels of the frame the estimate is for.
    pub pixels: u32,
}

impl Costs {
    /// From the frame's counts (the culling pass's shading kinds, VPLs and irradiance points)
    /// and the probe: the reference traces |V|·|I| + |V|·|S_diffuse| rays and sums
    /// |S_translucent|·|I| terms; the triplet draws the probe's samples per pixel, after the
    /// shared table's `shared_rays`.
    #[must_use]
    pub fn estimate(
        counts: &Counts,
        vpls: usize,
        irradiance: usize,
        pixels: u32,
        probe: &Probe,
        group: u32,
        shared_rays: f64,
    ) -> Self {
        let (v, i) = (vpls as f64, irradiance as f64);
        let rays = v * i + v * counts.shading_diffuse as f64;
        let rd = counts.shading_translucent as f64 * i;
        let samples = probe.samples_per_pixel(group) * f64::from(pixels);
        Self {
            reference_rays: rays,
            reference_rd_terms: rd,
            reference_core_seconds: rays * CORE_S_PER_RAY + rd * CORE_S_PER_RD,
            triplet_samples: samples,
            triplet_shared_rays: shared_rays,
            triplet_core_seconds: samples * CORE_S_PER_SAMPLE + shared_rays * CORE_S_PER_SHARED_RAY,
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
        let mode = if costs.triplet_shared_rays > 0.0 {
            format!(
                "shared mode, after its irradiance table's {:.2e} shadow rays",
                costs.triplet_shared_rays
            )
        } else {
            "plain form".to_string()
        };
        let reason = format!(
            "estimated {:.3} core-s for reference ({:.2e} shadow rays, {:.2e} R_d terms) against {:.3} core-s for \
             triplet ({mode}; {:.0} samples per pixel over a probe of {} pixels, {} of them warm-started)",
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
    let mut ts = prepare_triplet(world, opts, &prof, vpls, irr, &pre.vpl_report)?;
    let shared_rays = prepare_shared(world, opts, &prof, &bvh, &mut ts)? as f64;
    let setup = match (cpu0, crate::profile::process_cpu_seconds()) {
        (Some(a), Some(b)) => b - a,
        _ => wall0.elapsed().as_secs_f64(),
    };
    let probe = probe_triplet(world, &bvh, &ts, opts)?;
    let pixels = world.render.width * world.render.height;
    let costs = Costs::estimate(
        counts,
        vpls.len(),
        irr.len(),
        pixels,
        &probe,
        opts.triplet.warm_group,
        shared_rays,
    );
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
    let cut_rays = per_point * irr.len() as f64;
    let diffuse_rays = diffuse_per_point * counts.shading_diffuse as f64;
    let diffuse_cost = if world.method.irradiance == crate::scene::JbIrradiance::Lightcut {
        CORE_S_PER_LIGHTCUT_RAY
    } else {
        CORE_S_PER_RAY
    };
    let jb_rays = cut_rays + diffuse_rays;
    Ok(MethodCosts {
        costs,
        probe,
        jensen_buhler_rays: jb_rays,
        jensen_buhler_core_seconds: cut_rays * CORE_S_PER_LIGHTCUT_RAY + diffuse_rays * diffuse_cost,
        setup_core_seconds: setup,
        threads: rayon::current_num_threads(),
    })
}
