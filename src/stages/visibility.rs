//! Stage `visibility`: computes the cache entries the round asked for and the diffuse
//! samples' visibility, with every shadow ray of the round in one batch (docs/design.md §2.5,
//! §4 "visibility batches").
//!
//! For each missing key it derives (k, i) — from the pair's shared stream, or as given for an
//! exact pair — evaluates `G`, `F_t(η, cos θ_ik)` and, where they are non-zero, queues the
//! shadow ray; the diffuse rays of the `samples` stage join the same batch, which the BVH's
//! batched occlusion query traces in parallel. Then `H = Φ_k/lum(Φ_k) · F_t · G · V`.
//!
//! Reads: the missing keys, the diffuse rays, the trees, the BVH. Writes: one value per key
//! (for the cache), one visibility byte per diffuse ray, and the count of rays traced.

use rayon::prelude::*;

use crate::kernels::gather::shadow_ray;
use crate::kernels::geometry::geometry_term;
use crate::physics::{fresnel_transmittance, per_unit_luminance};
use crate::scene::{MaterialKind, World};
use crate::stages::samples::pair_stream;
use crate::tables::bvh::{Bvh, ShadowRays};
use crate::tables::cache::{SampleKey, SampleValue};
use crate::tables::tree::{IrradianceTrees, LightTrees, sample_in_range};

/// What the stage produced.
#[derive(Debug, Default)]
pub struct Visibility {
    pub values: Vec<SampleValue>,
    pub diffuse: Vec<u8>,
    pub rays: u64,
}

/// A key's (k, i), its `H` before visibility, and its shadow ray if `H` is non-zero.
type Prepared = (u32, u32, [f32; 3], Option<(glam::Vec3, glam::Vec3, f32)>);

/// Runs the stage.
#[allow(clippy::too_many_arguments)]
pub fn run(
    world: &World,
    bvh: &Bvh,
    lights: &LightTrees,
    irr: &IrradianceTrees,
    missing: &[(SampleKey, u32)],
    diffuse_rays: &ShadowRays,
    c2: f32,
) -> Visibility {
    let seed = world.render.seed;
    let v = &lights.vpls;
    let pts = &irr.points;
    // (k, i, H without V, ray) per key.
    let prepared: Vec<Prepared> = missing
        .par_iter()
        .with_min_len(256)
        .map(|(key, _)| {
            let (k, i) = match *key {
                SampleKey::Exact { k, i } => (k, i),
                SampleKey::Stream { l, i, .. } => {
                    let mut rng = pair_stream(seed, key);
                    let (ln, inodes) = (&lights.nodes, &irr.nodes);
                    let k = sample_in_range(&lights.prefix, ln.begin[l as usize], ln.end[l as usize], rng.next_f64());
                    let ip = sample_in_range(
                        &irr.prefix,
                        inodes.begin[i as usize],
                        inodes.end[i as usize],
                        rng.next_f64(),
                    );
                    (k, ip)
                }
            };
            let (ku, iu) = (k as usize, i as usize);
            let eta = match &world.materials[world.objects[pts.object[iu] as usize].material as usize].kind {
                MaterialKind::Translucent { dipole, .. } => dipole.eta,
                _ => 1.0,
            };
            let (x, n) = (pts.position(iu), pts.normal(iu));
            let (y, nk) = (v.position(ku), v.normal(ku));
            let (g, cos_r, w) = geometry_term(v.kind[ku], y, nk, v.cos_spot[ku], x, n, c2);
            let ft = fresnel_transmittance(eta, cos_r);
            // Φ/lum Φ first (f64 inside, finite for any Φ), then times G F_t: the f32
            // `Φ · (G F_t / lum Φ)` overflowed for a subnormal lum Φ (physics::per_unit_luminance).
            let gf = g * ft;
            let unit = per_unit_luminance(v.phi[ku]);
            let Some(unit) = unit.filter(|_| gf > 0.0) else {
                return (k, i, [0.0; 3], None);
            };
            (
                k,
                i,
                unit.map(|c| c * gf),
                Some(shadow_ray(bvh, v.kind[ku], y, nk, x, n, w)),
            )
        })
        .collect();
    let mut rays = ShadowRays::default();
    let mut ray_of = Vec::with_capacity(prepared.len());
    for p in &prepared {
        match p.3 {
            Some((o, d, t)) => {
                ray_of.push(rays.len() as u32);
                rays.push(o, d, t);
            }
            None => ray_of.push(u32::MAX),
        }
    }
    let key_rays = rays.len();
    for r in 0..diffuse_rays.len() {
        rays.ox.push(diffuse_rays.ox[r]);
        rays.oy.push(diffuse_rays.oy[r]);
        rays.oz.push(diffuse_rays.oz[r]);
        rays.dx.push(diffuse_rays.dx[r]);
        rays.dy.push(diffuse_rays.dy[r]);
        rays.dz.push(diffuse_rays.dz[r]);
        rays.tmax.push(diffuse_rays.tmax[r]);
    }
    let mut vis = vec![0u8; rays.len()];
    bvh.visibility_batch(&rays, &mut vis);
    let values = prepared
        .iter()
        .zip(&ray_of)
        .map(|(p, &r)| {
            let visible = r != u32::MAX && vis[r as usize] == 1;
            SampleValue {
                k: p.0,
                i: p.1,
                h: if visible { p.2 } else { [0.0; 3] },
            }
        })
        .collect();
    Visibility {
        values,
        diffuse: vis[key_rays..].to_vec(),
        rays: rays.len() as u64,
    }
}
