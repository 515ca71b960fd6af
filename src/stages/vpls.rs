//! Stage `vpls`: turns every light of the world into virtual point lights, and traces
//! `vpls.bounces` bounces of light paths over the diffuse surfaces (instant radiosity,
//! Keller 1997; docs/design.md §1 "VPLs" and the appendix "VPLs by light tracing").
//!
//! Reads: the world (lights, emitter and diffuse triangles), the BVH. Writes: the VPL table.
//!
//! Budget: point, spot and directional lights become one VPL each (N coincident VPLs of
//! I/N would only multiply the work). With `bounces = 0` the rest of `vpls.count` goes to the
//! area and environment lights in proportion to their power; otherwise half of it does and
//! the other half is filled with indirect VPLs from light paths (all of it when there is no
//! area or environment light), each path leaving its light with flux
//! `total power / paths started`. The count is a budget: it is exceeded only when there are
//! more point, spot and directional lights than `vpls.count`.

use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::physics::luminance;
use crate::rng::{Rng, domain};
use crate::scene::{Light, MaterialKind, World};
use crate::stages::sampling::{
    EnvDistribution, build_cdf, cone_direction, cosine_direction, frame, sample_cdf, triangle_barycentric,
};
use crate::tables::bvh::{Bvh, EPSILON_REL};
use crate::tables::vpl::{VplKind, VplTable};

/// What the stage made, for `--stats`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct VplReport {
    pub direct: usize,
    pub indirect: usize,
    pub paths: usize,
    /// Total power of the VPL set per kind (luminance, W): πΣΦ surface, 4πΣΦ point,
    /// πR_s²ΣΦ directional — the energy check of docs/design.md's appendix.
    pub power_surface: f64,
    pub power_point: f64,
    pub power_directional: f64,
    /// Power the lights emit (luminance, W), for comparison.
    pub light_power: f64,
    /// Radius R_s of the sphere that bounds the scene.
    pub scene_radius: f64,
}

/// One emitter that light paths can leave from.
enum Emitter<'a> {
    /// All emitter triangles together, chosen by power.
    Area {
        cdf: Vec<f64>,
        tris: Vec<u32>,
        radiance: Vec<[f32; 3]>,
    },
    Point {
        position: Vec3,
        axis: Vec3,
        cos_spot: f32,
        intensity: [f32; 3],
    },
    Directional {
        direction: Vec3,
        irradiance: [f32; 3],
    },
    Environment {
        map: &'a crate::scene::EnvMap,
        dist: EnvDistribution,
    },
}

struct Sources<'a> {
    emitters: Vec<Emitter<'a>>,
    /// Luminance power per emitter.
    power: Vec<f64>,
    center: Vec3,
    radius: f32,
}

fn collect_sources(world: &World) -> Sources<'_> {
    let center = 0.5 * (world.bounds_min + world.bounds_max);
    let radius = (0.5 * world.diagonal()).max(1e-6);
    let disc = std::f64::consts::PI * f64::from(radius) * f64::from(radius);
    let mut emitters = Vec::new();
    let mut power = Vec::new();

    // Area lights: every emitter triangle with non-zero radiance.
    let mut tris = Vec::new();
    let mut radiance = Vec::new();
    let mut weights = Vec::new();
    for t in 0..world.tris.len() {
        if let MaterialKind::Emitter { radiance: le } = world.tri_material(t as u32).kind {
            let a = f64::from(world.tris.area[t]);
            let p = std::f64::consts::PI * a * f64::from(luminance(le));
            if p > 0.0 {
                tris.push(t as u32);
                radiance.push(le);
                weights.push(p);
            }
        }
    }
    if let Some(cdf) = build_cdf(weights.iter().copied()) {
        power.push(weights.iter().sum());
        emitters.push(Emitter::Area { cdf, tris, radiance });
    }
    for light in &world.lights {
        match light {
            Light::Point { position, intensity } => {
                power.push(4.0 * std::f64::consts::PI * f64::from(luminance(*intensity)));
                emitters.push(Emitter::Point {
                    position: *position,
                    axis: Vec3::Z,
                    cos_spot: -1.0,
                    intensity: *intensity,
                });
            }
            Light::Spot {
                position,
                direction,
                cos_angle,
                intensity,
            } => {
                let solid = std::f64::consts::TAU * (1.0 - f64::from(*cos_angle));
                power.push(solid * f64::from(luminance(*intensity)));
                emitters.push(Emitter::Point {
                    position: *position,
                    axis: *direction,
                    cos_spot: *cos_angle,
                    intensity: *intensity,
                });
            }
            Light::Directional { direction, irradiance } => {
                power.push(disc * f64::from(luminance(*irradiance)));
                emitters.push(Emitter::Directional {
                    direction: *direction,
                    irradiance: *irradiance,
                });
            }
            Light::Environment { map } => {
                if let Some(dist) = EnvDistribution::new(map) {
                    power.push(disc * dist.integral_lum);
                    emitters.push(Emitter::Environment { map, dist });
                }
            }
        }
    }
    Sources {
        emitters,
        power,
        center,
        radius,
    }
}

/// Splits `budget` among `weights` in proportion (largest remainders), giving at least one
/// to every positive weight while the budget lasts.
fn apportion(budget: usize, weights: &[f64]) -> Vec<usize> {
    let total: f64 = weights.iter().sum();
    let mut out = vec![0usize; weights.len()];
    if budget == 0 || !(total > 0.0) {
        return out;
    }
    let positive = weights.iter().filter(|w| **w > 0.0).count();
    let mut left = budget;
    if budget >= positive {
        for (o, w) in out.iter_mut().zip(weights) {
            if *w > 0.0 {
                *o = 1;
                left -= 1;
            }
        }
    }
    let exact: Vec<f64> = weights.iter().map(|w| left as f64 * w / total).collect();
    let mut given = 0;
    for (o, e) in out.iter_mut().zip(&exact) {
        let f = e.floor() as usize;
        *o += f;
        given += f;
    }
    let mut rest: Vec<usize> = (0..weights.len()).filter(|&i| weights[i] > 0.0).collect();
    rest.sort_by(|&a, &b| {
        (exact[b] - exact[b].floor())
            .total_cmp(&(exact[a] - exact[a].floor()))
            .then(a.cmp(&b))
    });
    for &i in rest.iter().cycle().take(left - given) {
        out[i] += 1;
    }
    out
}

/// A light path's starting ray and RGB flux (before dividing by the number of paths).
fn emit(src: &Sources<'_>, e: usize, world: &World, rng: &mut Rng) -> (Vec3, Vec3, [f64; 3]) {
    let r = src.radius;
    match &src.emitters[e] {
        Emitter::Area {
            cdf, tris, radiance, ..
        } => {
            let (j, _) = sample_cdf(cdf, rng.next_f64());
            let t = tris[j] as usize;
            let (u, v) = triangle_barycentric(rng.next_f32(), rng.next_f32());
            let n = world.tris.normal[t];
            // Leave the emitter's own surface, which the first ray would otherwise hit at t ≈ 0.
            let p = world.tris.point(t, u, v) + n * (EPSILON_REL * world.diagonal());
            let d = cosine_direction(n, rng.next_f32(), rng.next_f32());
            let pt = cdf[j + 1] - cdf[j];
            let k = std::f64::consts::PI * f64::from(world.tris.area[t]) / pt;
            let le = radiance[j];
            (p, d, [k * f64::from(le[0]), k * f64::from(le[1]), k * f64::from(le[2])])
        }
        Emitter::Point {
            position,
            axis,
            cos_spot,
            intensity,
        } => {
            let d = cone_direction(*axis, *cos_spot, rng.next_f32(), rng.next_f32());
            let solid = std::f64::consts::TAU * (1.0 - f64::from(*cos_spot));
            (*position, d, intensity.map(|i| solid * f64::from(i)))
        }
        Emitter::Directional { direction, irradiance } => {
            let o = disc_origin(src, *direction, rng);
            let disc = std::f64::consts::PI * f64::from(r) * f64::from(r);
            (o, *direction, irradiance.map(|i| disc * f64::from(i)))
        }
        Emitter::Environment { map, dist } => {
            let (w, pdf, l) = dist.sample(map, rng.next_f64(), rng.next_f64());
            let travel = -w;
            let o = disc_origin(src, travel, rng);
            let disc = std::f64::consts::PI * f64::from(r) * f64::from(r);
            (o, travel, l.map(|c| disc * f64::from(c) / pdf))
        }
    }
}

/// A point on the disc of radius R_s facing `travel`, placed outside the scene's sphere.
fn disc_origin(src: &Sources<'_>, travel: Vec3, rng: &mut Rng) -> Vec3 {
    let (t, b) = frame(travel);
    let rad = src.radius * rng.next_f32().sqrt();
    let phi = std::f32::consts::TAU * rng.next_f32();
    src.center - travel * (2.0 * src.radius) + (t * phi.cos() + b * phi.sin()) * rad
}

/// Direct VPLs: one per point, spot and directional light; `n` stratified samples on the
/// area and environment lights.
fn direct_vpls(world: &World, src: &Sources<'_>, counts: &[usize], out: &mut VplTable) {
    let seed = world.render.seed;
    for (e, em) in src.emitters.iter().enumerate() {
        let n = counts[e];
        match em {
            Emitter::Point {
                position,
                axis,
                cos_spot,
                intensity,
            } => {
                out.push(VplKind::Point, *position, *axis, *cos_spot, *intensity);
            }
            Emitter::Directional { direction, irradiance } => {
                out.push(VplKind::Directional, *direction, Vec3::ZERO, -1.0, *irradiance);
            }
            Emitter::Area {
                cdf, tris, radiance, ..
            } if n > 0 => {
                let mut rng = Rng::new(seed, domain::VPL_DIRECT, e as u64);
                let xi = rng.next_f64();
                for j in 0..n {
                    // Systematic sampling of the power CDF: one jitter for all n samples,
                    // so the triangles receive their share of samples to within one.
                    let (k, local) = sample_cdf(cdf, (j as f64 + xi) / n as f64);
                    let t = tris[k] as usize;
                    let (u, v) = triangle_barycentric(local as f32, rng.next_f32());
                    let pk = cdf[k + 1] - cdf[k];
                    let scale = f64::from(world.tris.area[t]) / (pk * n as f64);
                    let phi = radiance[k].map(|l| (f64::from(l) * scale) as f32);
                    out.push_in_half(
                        VplKind::Surface,
                        world.tris.point(t, u, v),
                        world.tris.normal[t],
                        -1.0,
                        phi,
                        alternate(j),
                    );
                }
            }
            Emitter::Environment { map, dist } if n > 0 => {
                let mut rng = Rng::new(seed, domain::VPL_DIRECT, e as u64);
                let xi = rng.next_f64();
                let xv = rng.next_f64();
                for j in 0..n {
                    let u = (j as f64 + xi) / n as f64;
                    // φ from a golden-ratio sequence: with u, a rank-1 lattice over (cos θ, φ).
                    let v = (j as f64 * 0.618_033_988_749_894_9 + xv).fract();
                    let (w, pdf, l) = dist.sample(map, u, v);
                    let phi = l.map(|c| (f64::from(c) / (n as f64 * pdf)) as f32);
                    out.push_in_half(VplKind::Directional, -w, Vec3::ZERO, -1.0, phi, alternate(j));
                }
            }
            _ => {}
        }
    }
}

/// The half of the `j`-th random draw of a light (an area or environment sample, or a light
/// path, whose VPLs go together): alternating, so each half is the same systematic or
/// independent sample at half the count.
fn alternate(j: usize) -> i8 {
    if j.is_multiple_of(2) { 1 } else { -1 }
}

/// One light path: the VPLs it leaves at diffuse hits, with unnormalised flux.
fn trace_path(world: &World, bvh: &Bvh, src: &Sources<'_>, cdf: &[f64], index: u64) -> Vec<(Vec3, Vec3, [f64; 3])> {
    let mut rng = Rng::new(world.render.seed, domain::VPL_PATH, index);
    let (e, _) = sample_cdf(cdf, rng.next_f64());
    let pe = cdf[e + 1] - cdf[e];
    let (mut o, mut d, flux) = emit(src, e, world, &mut rng);
    let mut p = flux.map(|f| f / pe);
    let mut out = Vec::new();
    for bounce in 0..world.vpls.bounces {
        let Some(hit) = bvh.closest_hit(o, d, f32::INFINITY) else {
            break;
        };
        let t = hit.tri as usize;
        let MaterialKind::Diffuse { albedo } = world.tri_material(hit.tri).kind else {
            break;
        };
        let x = o + d * hit.t;
        let mut n = world.tris.normal[t];
        if n.dot(d) > 0.0 {
            // Two-sided: the VPL faces the side the path arrived from.
            n = -n;
        }
        let rho = albedo.map(f64::from);
        let phi = [
            rho[0] * p[0] / std::f64::consts::PI,
            rho[1] * p[1] / std::f64::consts::PI,
            rho[2] * p[2] / std::f64::consts::PI,
        ];
        out.push((x, n, phi));
        if bounce + 1 == world.vpls.bounces {
            break;
        }
        p = [rho[0] * p[0], rho[1] * p[1], rho[2] * p[2]];
        d = cosine_direction(n, rng.next_f32(), rng.next_f32());
        o = x + n * bvh.epsilon;
    }
    out
}

/// Runs the stage.
#[must_use]
pub fn run(world: &World, bvh: &Bvh) -> (VplTable, VplReport) {
    let src = collect_sources(world);
    let mut table = VplTable::default();
    let mut report = VplReport {
        scene_radius: f64::from(src.radius),
        light_power: src.power.iter().sum(),
        ..VplReport::default()
    };
    if src.emitters.is_empty() {
        return (table, report);
    }
    let budget = world.vpls.count as usize;
    let singles = src
        .emitters
        .iter()
        .filter(|e| matches!(e, Emitter::Point { .. } | Emitter::Directional { .. }))
        .count();
    let has_diffuse = world
        .objects
        .iter()
        .any(|o| matches!(world.materials[o.material as usize].kind, MaterialKind::Diffuse { .. }));
    let rest = budget.saturating_sub(singles);
    let sampled_direct = src
        .emitters
        .iter()
        .any(|e| matches!(e, Emitter::Area { .. } | Emitter::Environment { .. }));
    // Without area or environment lights the direct VPLs are fixed (one per point, spot and
    // directional light), so the whole rest of the budget goes to indirect light.
    let indirect_target = match (world.vpls.bounces > 0 && has_diffuse, sampled_direct) {
        (false, _) => 0,
        (true, true) => rest / 2,
        (true, false) => rest,
    };
    let direct_budget = rest - indirect_target;
    let sampled: Vec<f64> = src
        .emitters
        .iter()
        .zip(&src.power)
        .map(|(e, p)| {
            if matches!(e, Emitter::Area { .. } | Emitter::Environment { .. }) {
                *p
            } else {
                0.0
            }
        })
        .collect();
    let counts = apportion(direct_budget, &sampled);
    direct_vpls(world, &src, &counts, &mut table);
    report.direct = table.len();

    if indirect_target > 0
        && let Some(cdf) = build_cdf(src.power.iter().copied())
    {
        {
            // Paths in batches of 4096, each from its own random stream; stop after the
            // batch that fills the target and keep the longest prefix of whole paths that
            // fits, so the count is honoured and every path is kept or dropped whole.
            const BATCH: u64 = 4096;
            let max_paths = 64 * indirect_target as u64 + BATCH;
            let mut paths: Vec<Vec<(Vec3, Vec3, [f64; 3])>> = Vec::new();
            let mut total = 0usize;
            let mut started = 0u64;
            while total < indirect_target && started < max_paths {
                let batch: Vec<_> = (started..started + BATCH)
                    .into_par_iter()
                    .map(|i| trace_path(world, bvh, &src, &cdf, i))
                    .collect();
                started += BATCH;
                total += batch.iter().map(Vec::len).sum::<usize>();
                paths.extend(batch);
            }
            let mut kept = 0usize;
            let mut count = 0usize;
            for p in &paths {
                if count + p.len() > indirect_target {
                    break;
                }
                count += p.len();
                kept += 1;
            }
            if total < indirect_target {
                kept = paths.len();
            }
            let inv = 1.0 / kept.max(1) as f64;
            for (q, p) in paths[..kept].iter().enumerate() {
                for (x, n, phi) in p {
                    let phi = phi.map(|f| (f * inv) as f32);
                    table.push_in_half(VplKind::Surface, *x, *n, -1.0, phi, alternate(q));
                }
            }
            report.paths = kept;
            report.indirect = table.len() - report.direct;
        }
    }

    let disc = std::f64::consts::PI * f64::from(src.radius) * f64::from(src.radius);
    for k in 0..table.len() {
        let l = f64::from(luminance(table.phi[k]));
        match table.kind[k] {
            VplKind::Surface => report.power_surface += std::f64::consts::PI * l,
            VplKind::Point => {
                let solid = if table.cos_spot[k] <= -1.0 {
                    4.0 * std::f64::consts::PI
                } else {
                    std::f64::consts::TAU * (1.0 - f64::from(table.cos_spot[k]))
                };
                report.power_point += solid * l;
            }
            VplKind::Directional => report.power_directional += disc * l,
        }
    }
    (table, report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn apportion_gives_every_positive_weight_one_and_sums_to_budget() {
        let a = apportion(10, &[1.0, 0.0, 100.0]);
        assert_eq!(a.iter().sum::<usize>(), 10);
        assert_eq!(a[1], 0);
        assert!(a[0] >= 1);
        assert_eq!(apportion(0, &[1.0]), vec![0]);
        assert_eq!(apportion(5, &[0.0, 0.0]), vec![0, 0]);
    }
}
