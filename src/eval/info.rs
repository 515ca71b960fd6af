//! `tricut info`: what a scene holds and what rendering it will cost, as text.
//!
//! Numbers print in plain decimal (at most six decimals, trailing zeros dropped), vectors as
//! `[x, y, z]`, and positions in the scene file's coordinates (the loader re-centres the
//! scene, docs/design.md §7; `info` adds the origin back).

use std::fmt::Write;

use glam::{DVec3, Vec3};

use crate::frame::FrameOptions;
use crate::scene::{Method, World};
use crate::stages;
use crate::tables::bvh::Bvh;
use crate::tables::shading::ShadingKind;

/// `x` in plain decimal with at most six decimals and no trailing zeros: `0.717137`, `1000000`,
/// `-2.5`. Values too small or too large for that read in scientific notation (`1.5e-9`).
#[must_use]
pub fn num(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() || x.abs() < 1e-4 || x.abs() >= 1e12 {
        return format!("{x:.4e}");
    }
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// `[x, y, z]` with [`num`] entries.
#[must_use]
pub fn vec3(v: DVec3) -> String {
    format!("[{}, {}, {}]", num(v.x), num(v.y), num(v.z))
}

/// `x` rounded to three significant digits (estimates are not more precise than that).
fn sig(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let k = 10f64.powi(2 - x.abs().log10().floor() as i32);
    (x * k).round() / k
}

/// An RGB triple as `[r, g, b]`.
#[must_use]
pub fn rgb(c: [f32; 3]) -> String {
    format!(
        "[{}, {}, {}]",
        num(f64::from(c[0])),
        num(f64::from(c[1])),
        num(f64::from(c[2]))
    )
}

fn rgb64(c: [f64; 3]) -> String {
    format!("[{}, {}, {}]", num(c[0]), num(c[1]), num(c[2]))
}

/// A re-centred position in the scene file's coordinates.
fn scene_point(world: &World, p: Vec3) -> String {
    vec3(p.as_dvec3() + world.origin)
}

/// The text of `tricut info`: what the scene holds, and what a render will cost, estimated
/// from a probe of at most 64×64 camera rays (1 per pixel of a scaled-down image).
#[must_use]
pub fn describe(world: &World) -> String {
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
        "bounds       {} .. {} (re-centred: add {} for the scene file's coordinates)",
        vec3(world.bounds_min.as_dvec3()),
        vec3(world.bounds_max.as_dvec3()),
        vec3(world.origin)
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
                "translucent sigma_s'={}/mm sigma_a={}/mm eta={} mm_per_unit={}; Rd_total={}, tail radius {} units",
                rgb64(*sigma_s_prime_mm),
                rgb64(*sigma_a_mm),
                num(*eta),
                num(*mm_per_unit),
                rgb64(dipole.total_reflectance()),
                num(dipole.tail_radius(stages::irradiance::TAIL_FRACTION))
            ),
            crate::scene::MaterialKind::Diffuse { albedo } => format!("diffuse albedo={}", rgb(*albedo)),
            crate::scene::MaterialKind::Emitter { radiance } => format!("emitter radiance={}", rgb(*radiance)),
        };
        let _ = writeln!(s, "material     {}: {d}", m.name);
    }
    for l in &world.lights {
        let d = match l {
            crate::scene::Light::Point { position, intensity } => format!(
                "point at {} intensity={}",
                scene_point(world, *position),
                rgb(*intensity)
            ),
            crate::scene::Light::Spot {
                position,
                direction,
                intensity,
                cos_angle,
            } => format!(
                "spot at {} toward {} intensity={} half-angle={:.2} deg",
                scene_point(world, *position),
                vec3(direction.as_dvec3()),
                rgb(*intensity),
                cos_angle.acos().to_degrees()
            ),
            crate::scene::Light::Directional { irradiance, direction } => {
                format!(
                    "directional irradiance={} direction={}",
                    rgb(*irradiance),
                    vec3(direction.as_dvec3())
                )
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
    let _ = writeln!(
        s,
        "shading      {total:.0} points: ~{:.0}% translucent, ~{:.0}% diffuse, ~{:.0}% emitter, ~{:.0}% background",
        100.0 * frac(ShadingKind::Translucent),
        100.0 * frac(ShadingKind::Diffuse),
        100.0 * frac(ShadingKind::Emitter),
        100.0 * frac(ShadingKind::Background)
    );
    // Time per method: the cost model `auto` uses (frame::estimate_costs), which does the
    // setup every method does (so its counts are the render's, not a scaled-down guess) and
    // probes the rest.
    match crate::frame::estimate_costs(world, &FrameOptions::default()) {
        Ok(m) => {
            let c = &m.costs;
            let threads = m.threads.max(1) as f64;
            let line = |s: &mut String, name: &str, core: f64, what: String| {
                let _ = writeln!(
                    s,
                    "{name:<12} ~{} s on {} threads ({} core-s): {what}",
                    num(sig(core / threads)),
                    m.threads,
                    num(sig(core))
                );
            };
            line(
                &mut s,
                "reference",
                m.core_seconds(Method::Reference),
                format!(
                    "{:.3e} shadow rays, {:.3e} R_d terms",
                    c.reference_rays, c.reference_rd_terms
                ),
            );
            line(
                &mut s,
                "triplet",
                m.core_seconds(Method::Triplet),
                format!(
                    "{:.0} samples per pixel (probe of {} pixels)",
                    c.triplet_samples / f64::from(c.pixels.max(1)),
                    m.probe.pixels + m.probe.warm_pixels
                ),
            );
            line(
                &mut s,
                "jensen-buhler",
                m.core_seconds(Method::JensenBuhler),
                format!(
                    "{:.3e} shadow rays (light cuts and the diffuse gather; a lower bound: its hierarchical gather is not in the model)",
                    m.jensen_buhler_rays
                ),
            );
            let _ = writeln!(
                s,
                "auto         would choose {} (setup, counted in each: {} core-s)",
                c.choose().name(),
                num(sig(m.setup_core_seconds))
            );
        }
        Err(e) => {
            let _ = writeln!(s, "estimate     none: the setup failed: {e}");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn num_prints_plain_decimals_without_trailing_zeros() {
        assert_eq!(num(0.717_137_16), "0.717137");
        assert_eq!(num(1_000_000.0), "1000000");
        assert_eq!(num(-2.5), "-2.5");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(1.5e-9), "1.5000e-9");
        assert_eq!(vec3(DVec3::new(1.0, 0.25, -3.0)), "[1, 0.25, -3]");
    }
}
