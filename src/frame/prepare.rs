//! The tables every method reads before its first pixel, made the same way for every window
//! of a frame: stages `vpls`, the culling pass of `shading` and `irradiance`, and the E_i of
//! the irradiance points for the methods that read them (stages `trees` and `lightcut`, or
//! `gather`).

use super::options::{Counts, FrameOptions, Prepared, PreparedIrradiance, check, progress_bar};
use crate::error::Result;
use crate::interrupt::check as interrupted;
use crate::profile::Profiler;
use crate::scene::{JbIrradiance, Method, World};
use crate::stages;
use crate::tables::bvh::Bvh;
use crate::tables::film::Window;
use crate::tables::shading::{ShadingKind, ShadingTable, VisiblePoints};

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
        let lights = match lightcut {
            Some(_) => Some(light_trees(opts, &prof, &pre.vpls)?),
            None => None,
        };
        let (g, _) = exact_irradiance(
            world,
            &prof,
            &bvh,
            &pre.vpls,
            &pre.irradiance,
            lightcut.as_ref().zip(lights.as_ref()),
            &tick,
        )?;
        bar.finish_and_clear();
        pre.e = Some(PreparedIrradiance {
            lightcut,
            e: g.e,
            rays: g.rays,
        });
    }
    Ok((pre, prof))
}

/// Stages `vpls`, the culling pass of `shading` over the whole view and `irradiance`.
pub(super) fn prepare_tables(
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
        let r = stages::irradiance::run(world, &visible, opts.halves);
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

/// The light trees of the light cuts (stage `trees`), validated with `opts.validate`.
pub(super) fn light_trees(
    opts: &FrameOptions,
    prof: &Profiler,
    vpls: &crate::tables::vpl::VplTable,
) -> Result<crate::tables::tree::LightTrees> {
    let lights = prof.stage("trees", vpls.len(), || {
        let t = crate::tables::tree::build_light_trees(vpls);
        let n = t.nodes.len();
        (t, n)
    });
    check(opts.validate, "light trees", lights.validate())?;
    Ok(lights)
}

/// E_i at every irradiance point: per-point light cuts over the given light trees (stage
/// `lightcut`) or the exact gather over every VPL (stage `gather`). Returns E_i with its VPL
/// half-set difference (exact gather only) and shadow rays, and the light cuts' report.
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
pub(super) fn exact_irradiance(
    world: &World,
    prof: &Profiler,
    bvh: &Bvh,
    vpls: &crate::tables::vpl::VplTable,
    irr: &crate::tables::irradiance::IrradianceTable,
    lightcut: Option<(&stages::lightcut::LightcutSettings, &crate::tables::tree::LightTrees)>,
    tick: &(dyn Fn(u64) + Sync),
) -> Result<(
    stages::gather::GatheredIrradiance,
    Option<stages::lightcut::LightcutReport>,
)> {
    let r = if let Some((settings, lights)) = lightcut {
        let (e, rays, report) = prof.stage("lightcut", irr.len(), || {
            let r = stages::lightcut::run(world, bvh, lights, irr, settings, tick);
            let n = r.0.len();
            (r, n)
        });
        // Light cuts have no VPL halves.
        (stages::gather::GatheredIrradiance { e, half: None, rays }, Some(report))
    } else {
        let g = prof.stage("gather", irr.len(), || {
            let r = stages::gather::run(world, bvh, vpls, irr, tick);
            let n = r.e.len();
            (r, n)
        });
        (g, None)
    };
    interrupted()?;
    Ok(r)
}

/// Tiles: bands of whole rows with about `tile_pixels` pixels, as `(first pixel, count)`.
pub(super) fn bands(world: &World, tile_pixels: u32) -> Vec<(u32, u32)> {
    let (w, h) = (world.render.width, world.render.height);
    let rows = (tile_pixels / w).max(1);
    (0..h.div_ceil(rows))
        .map(|b| (b * rows * w, (rows.min(h - b * rows)) * w))
        .collect()
}

/// Whether a shading point of `window` is translucent: only then does a triplet frame need
/// the shared irradiance table (a window of walls only, as a farm's plan makes them, would
/// pay for the table of every irradiance point and never read it). Stage `shading` over the
/// window's rows, which costs about one ray per shading point.
pub(super) fn window_sees_translucent(world: &World, bvh: &Bvh, window: &Window) -> bool {
    let w = world.render.width;
    let span = window.x1 - window.x0;
    (window.y0..window.y1).any(|y| {
        stages::shading::run(world, bvh, y * w + window.x0, span)
            .kind
            .contains(&ShadingKind::Translucent)
    })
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
