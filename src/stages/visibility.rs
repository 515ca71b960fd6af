//! Stage `visibility`: computes the blocks a round's samples stage did not find in the cache,
//! and the visibility of every shadow ray of the round in one batch (docs/design.md §2.5).
//!
//! For each missing block it derives every sample's (k, i) — from the block's shared stream,
//! or as given for an exact combination — evaluates `G` and `F_t(η, cos θ_ik)` and, where
//! they are non-zero, queues the shadow ray behind the round's diffuse rays; then it traces
//! the batch and writes `H = Φ_k/lum(Φ_k) · F_t · G · V` into the block's rows and the block
//! into the cache.
//!
//! Reads: the round context (trees, BVH, dipoles), the missing blocks and the round's rays.
//! Writes: the missing rows' values, the visibility of every ray, the cache, the ray count.

use crate::kernels::gather::shadow_ray;
use crate::kernels::geometry::geometry_term;
use crate::physics::fresnel_transmittance;
use crate::tables::bvh::NO_HINT;
use crate::tables::cache::{PairCache, SampleValue};
use crate::tables::round::{NO_RAY, RoundContext, RoundTable};
use crate::tables::tree::sample_in_range;

/// Scratch of the stage (a worker's, reused from round to round): per missing sample, its
/// value before visibility and its ray.
#[derive(Debug, Default)]
pub struct Scratch {
    prepared: Vec<(SampleValue, u32)>,
    block: Vec<SampleValue>,
}

/// Runs the stage over `round`.
pub fn run(ctx: &RoundContext<'_>, cache: &PairCache, round: &mut RoundTable, scratch: &mut Scratch) {
    let (lights, irr) = (ctx.lights, ctx.irr);
    let v = &lights.vpls;
    let pts = &irr.points;
    scratch.prepared.clear();
    for miss in &round.missing {
        let key = miss.key;
        let mut rng = key.pair_stream(ctx.seed);
        for _ in 0..miss.n {
            let (k, i) = key.as_exact().unwrap_or_else(|| {
                let (l, i) = (key.l as usize, key.i as usize);
                let k = sample_in_range(
                    &lights.prefix,
                    lights.nodes.begin[l],
                    lights.nodes.end[l],
                    rng.next_f64(),
                );
                let ip = sample_in_range(&irr.prefix, irr.nodes.begin[i], irr.nodes.end[i], rng.next_f64());
                (k, ip)
            });
            let (ku, iu) = (k as usize, i as usize);
            let eta = ctx.dipole(pts.object[iu]).map_or(1.0, |d| d.eta);
            let (x, n) = (pts.position(iu), pts.normal(iu));
            let (y, nk) = (v.position(ku), v.normal(ku));
            let (g, cos_r, w) = geometry_term(v.kind[ku], y, nk, v.cos_spot[ku], x, n, ctx.c2);
            let ft = fresnel_transmittance(eta, cos_r);
            // Φ/lum Φ first (the light trees' column, made in f64: finite for any Φ), then times G F_t: the f32
            // `Φ · (G F_t / lum Φ)` overflowed for a subnormal lum Φ.
            let gf = g * ft;
            let vpl_half = v.half[ku];
            match lights.unit_colour(ku).filter(|_| gf > 0.0) {
                Some(unit) => {
                    let (o, d, t) = shadow_ray(ctx.bvh, v.kind[ku], y, nk, x, n, w);
                    round.rays.push(o, d, t);
                    let h = unit.map(|c| c * gf);
                    let value = SampleValue { i, h, vpl_half };
                    scratch.prepared.push((value, round.rays.len() as u32 - 1));
                }
                None => scratch.prepared.push((
                    SampleValue {
                        i,
                        h: [0.0; 3],
                        vpl_half,
                    },
                    NO_RAY,
                )),
            }
        }
    }
    let rays = &round.rays;
    round.visible.clear();
    // Consecutive rays share a block's (L, I) clusters: the last occluder is tried first.
    let mut hint = NO_HINT;
    round.visible.extend((0..rays.len()).map(|r| {
        let o = glam::Vec3::new(rays.ox[r], rays.oy[r], rays.oz[r]);
        let d = glam::Vec3::new(rays.dx[r], rays.dy[r], rays.dz[r]);
        u8::from(ctx.bvh.unoccluded_hinted(o, d, rays.tmax[r], &mut hint))
    }));
    round.rays_traced += rays.len() as u64;
    let mut next = scratch.prepared.iter();
    for miss in &round.missing {
        scratch.block.clear();
        for m in 0..miss.n {
            let &(mut value, ray) = next.next().expect("one prepared sample per missing sample");
            if ray == NO_RAY || round.visible[ray as usize] == 0 {
                value.h = [0.0; 3];
            }
            scratch.block.push(value);
            for r in 0..miss.reps {
                round.rows.value[(miss.row + m * miss.reps + r) as usize] = value;
            }
        }
        cache.insert(miss.key, &scratch.block);
    }
}
