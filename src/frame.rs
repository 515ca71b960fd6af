//! The schedule: the stages of a frame in order, each through the profiler (DESIGN.md §4).
//!
//!     load ─► bvh ─► vpls ─► shading ─► irradiance ─► gather ─► reference ─► film
//!
//! No stage calls another; this file is the only place that knows their order.

use std::path::Path;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::profile::{Profiler, StageStats};
use crate::scene::{Method, World};
use crate::stages;
use crate::tables::bvh::Bvh;
use crate::tables::film::{Film, Window};
use crate::tables::shading::{ShadingKind, ShadingTable};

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
    pub counts: Counts,
    pub vpl: stages::vpls::VplReport,
    pub irradiance: stages::irradiance::IrradianceReport,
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
}

/// A rendered frame.
#[derive(Debug)]
pub struct Frame {
    pub film: Film,
    pub stats: FrameStats,
    pub profiler: Profiler,
}

fn progress_bar(enabled: bool, len: u64, what: &str) -> ProgressBar {
    if !enabled {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template("{msg:>10} [{bar:40}] {percent:>3}% {elapsed}<{eta}") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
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

/// Renders `world` with its method.
pub fn render(world: &World, opts: &FrameOptions) -> Result<Frame> {
    let prof = Profiler::new();
    let (w, h) = (world.render.width, world.render.height);
    let pixels = w * h;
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
    let shading: ShadingTable = prof.stage("shading", pixels as usize, || {
        let t = stages::shading::run(world, &bvh, 0, pixels);
        let n = t.len();
        (t, n)
    });
    check(opts.validate, "shading", shading.validate())?;
    let (irr, irr_report) = prof.stage("irradiance", shading.len(), || {
        let r = stages::irradiance::run(world, std::slice::from_ref(&shading));
        let n = r.0.len();
        (r, n)
    });
    check(opts.validate, "irradiance", irr.validate())?;

    let window = opts.crop.unwrap_or(Window::full(w, h));
    if window.x0 >= window.x1 || window.y0 >= window.y1 || window.x1 > w || window.y1 > h {
        return Err(Error::usage(format!(
            "--crop {},{},{},{}: must be a non-empty window inside the {w}x{h} image",
            window.x0, window.y0, window.x1, window.y1
        )));
    }
    let mut film = Film::new(w as usize, h as usize);
    let mut shadow_rays = 0u64;
    match world.method.method {
        Method::Reference | Method::Triplet | Method::JensenBuhler => {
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
            shadow_rays += rays;
            shadow_rays += prof.stage("reference", shading.len(), || {
                let r = stages::reference::run(world, &bvh, &vpls, &irr, &e, &shading, &window, &mut film, &tick);
                (r, pixels as usize)
            });
            bar.finish_and_clear();
        }
    }
    check(opts.validate, "film", film.validate())?;

    let kinds = vpls.count_by_kind();
    let count_kind = |k: ShadingKind| shading.kind.iter().filter(|s| **s == k).count();
    let counts = Counts {
        triangles: world.tris.len(),
        vpls: vpls.len(),
        vpls_surface: kinds[0],
        vpls_point: kinds[1],
        vpls_directional: kinds[2],
        irradiance_points_generated: irr_report.generated,
        irradiance_points: irr.len(),
        shading_points: shading.len(),
        shading_translucent: count_kind(ShadingKind::Translucent),
        shading_diffuse: count_kind(ShadingKind::Diffuse),
        shading_emitter: count_kind(ShadingKind::Emitter),
        shading_background: count_kind(ShadingKind::Background),
        shadow_rays,
    };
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
        counts,
        vpl: vpl_report,
        irradiance: irr_report,
        warnings: world.warnings.clone(),
        stages: prof
            .stages()
            .into_iter()
            .map(|(name, stats)| StageRow { name, stats })
            .collect(),
        seconds,
    };
    Ok(Frame {
        film,
        stats,
        profiler: prof,
    })
}

/// Writes the stats JSON atomically.
pub fn write_stats(path: &Path, stats: &FrameStats) -> Result<()> {
    let text = serde_json::to_string_pretty(stats).map_err(|e| Error::io(path, e))?;
    crate::output::write_atomic_bytes(path, text.as_bytes())
}

/// The text of `tricut info`: what the scene holds, and what a render will cost, estimated
/// from a probe of at most 64×64 camera rays (1 per pixel of a scaled-down image).
#[must_use]
pub fn describe(world: &World) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let r = &world.render;
    let _ = writeln!(s, "scene        {}", world.source.display());
    let _ = writeln!(
        s,
        "image        {}x{}, {} spp, seed {}",
        r.width, r.height, r.spp, r.seed
    );
    let _ = writeln!(
        s,
        "method       {} (epsilon {}, alpha {}, max_error {}, max_cut {})",
        world.method.method.name(),
        world.method.epsilon,
        world.method.alpha,
        world.method.max_error,
        world.method.max_cut
    );
    let _ = writeln!(s, "triangles    {} in {} shapes", world.tris.len(), world.objects.len());
    let _ = writeln!(
        s,
        "bounds       [{:.4}, {:.4}, {:.4}] .. [{:.4}, {:.4}, {:.4}] (re-centred; origin was [{}, {}, {}])",
        world.bounds_min.x,
        world.bounds_min.y,
        world.bounds_min.z,
        world.bounds_max.x,
        world.bounds_max.y,
        world.bounds_max.z,
        world.origin.x,
        world.origin.y,
        world.origin.z
    );
    for m in &world.materials {
        let d = match &m.kind {
            crate::scene::MaterialKind::Translucent {
                sigma_s_prime_mm,
                sigma_a_mm,
                eta,
                mm_per_unit,
                dipole,
            } => format!(
                "translucent sigma_s'={sigma_s_prime_mm:?}/mm sigma_a={sigma_a_mm:?}/mm eta={eta} mm_per_unit={mm_per_unit}; Rd_total={:.4?}, tail radius {:.4} units",
                dipole.total_reflectance(),
                dipole.tail_radius(stages::irradiance::TAIL_FRACTION)
            ),
            crate::scene::MaterialKind::Diffuse { albedo } => format!("diffuse albedo={albedo:?}"),
            crate::scene::MaterialKind::Emitter { radiance } => format!("emitter radiance={radiance:?}"),
        };
        let _ = writeln!(s, "material     {}: {d}", m.name);
    }
    for l in &world.lights {
        let d = match l {
            crate::scene::Light::Point { intensity, .. } => format!("point intensity={intensity:?}"),
            crate::scene::Light::Spot {
                intensity, cos_angle, ..
            } => format!(
                "spot intensity={intensity:?} half-angle={:.2} deg",
                cos_angle.acos().to_degrees()
            ),
            crate::scene::Light::Directional { irradiance, direction } => {
                format!("directional irradiance={irradiance:?} direction={direction:?}")
            }
            crate::scene::Light::Environment { map } => format!("environment {}x{}", map.width, map.height),
        };
        let _ = writeln!(s, "light        {d}");
    }
    let emitters = world
        .objects
        .iter()
        .filter(|o| {
            matches!(
                world.materials[o.material as usize].kind,
                crate::scene::MaterialKind::Emitter { .. }
            )
        })
        .count();
    let _ = writeln!(s, "area lights  {emitters} emitter shapes");
    let _ = writeln!(
        s,
        "vpls         {} requested, {} bounces, clamp {:.5}",
        world.vpls.count, world.vpls.bounces, world.vpls.clamp
    );
    let _ = writeln!(
        s,
        "irradiance   {} points before culling{}",
        world.irradiance_count,
        if world.has_translucent() {
            ""
        } else {
            " (no translucent material: none are made)"
        }
    );

    // Probe: classify a scaled-down image to estimate the point counts.
    let scale = (64.0 / r.width.max(r.height) as f64).min(1.0);
    let mut probe = world.clone();
    probe.render.width = ((r.width as f64 * scale).round() as u32).max(1);
    probe.render.height = ((r.height as f64 * scale).round() as u32).max(1);
    probe.render.spp = 1;
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let t = stages::shading::run(&probe, &bvh, 0, probe.render.width * probe.render.height);
    let frac = |k: ShadingKind| t.kind.iter().filter(|s| **s == k).count() as f64 / t.len().max(1) as f64;
    let total = f64::from(r.width) * f64::from(r.height) * f64::from(r.spp);
    let (nt, nd) = (
        frac(ShadingKind::Translucent) * total,
        frac(ShadingKind::Diffuse) * total,
    );
    let _ = writeln!(
        s,
        "shading      {total:.0} points: ~{:.0}% translucent, ~{:.0}% diffuse, ~{:.0}% emitter, ~{:.0}% background",
        100.0 * frac(ShadingKind::Translucent),
        100.0 * frac(ShadingKind::Diffuse),
        100.0 * frac(ShadingKind::Emitter),
        100.0 * frac(ShadingKind::Background)
    );
    let nv = f64::from(world.vpls.count);
    let ni = if world.has_translucent() && nt > 0.0 {
        f64::from(world.irradiance_count)
    } else {
        0.0
    };
    let _ = writeln!(
        s,
        "reference    <= {:.3e} shadow rays ({:.3e} for irradiance, {:.3e} for diffuse points), <= {:.3e} R_d evaluations",
        ni * nv + nd * nv,
        ni * nv,
        nd * nv,
        nt * ni
    );
    s
}
