//! Stage `samples`: the sample requests of the round's new triplets (DESIGN.md §2.3, §2.5).
//!
//! A sampled translucent triplet (L, I, S) takes its `n_j` (k, i) samples from the shared
//! streams of its (L, I) pair: sample m of stream t (t = the position of S in its pixel's
//! shading tree) is a pure function of (L, I, t, m), so pixels whose cuts hold the same pair
//! and stream reuse one cache entry. Its shading sample `s ∝ w_s F_t,s` is its own, drawn
//! from the pixel's stream. An exactly summed triplet requests every (k, i) of its clusters.
//! Diffuse pairs (L, S) have nothing to share (the shadow ray starts at the shading point):
//! their (k, s) samples come from the pixel's stream and their rays go into the round's batch.
//!
//! Reads: the new triplets, the trees, the cache (lookups count hits). Writes: the sample
//! table, the list of cache keys to compute this round (deduplicated across every pixel of
//! the tile), and the diffuse shadow rays.

use std::collections::HashSet;
use std::ops::Range;

use crate::kernels::gather::shadow_ray;
use crate::kernels::geometry::geometry_term;
use crate::rng::{Rng, domain, hash_key};
use crate::scene::World;
use crate::tables::bvh::{Bvh, ShadowRays};
use crate::tables::cache::{PairCache, SampleKey};
use crate::tables::tree::{IrradianceTrees, LightTrees, sample_in_range};
use crate::tables::triplet::{NO_NODE, SampleTable, Tile, TripletSettings};

/// What the stage produced.
#[derive(Debug, Default)]
pub struct Requests {
    pub samples: SampleTable,
    /// Cache keys not yet known, in first-request order.
    pub missing: Vec<SampleKey>,
    /// Shadow rays of the diffuse samples.
    pub diffuse_rays: ShadowRays,
}

/// The pixel's own random stream for sample `m` of triplet (L, I, t).
#[inline]
#[must_use]
pub fn pixel_stream(seed: u64, pixel: u32, l: u32, i: u32, t: u32, m: u32) -> Rng {
    Rng::from_key(hash_key(&[
        seed,
        domain::TRIPLET,
        u64::from(pixel),
        u64::from(l),
        u64::from(i),
        u64::from(t),
        u64::from(m),
    ]))
}

/// The shared stream of sample `m` of stream `t` of the pair (L, I) (`pixel` = `u32::MAX`
/// when shared).
#[inline]
#[must_use]
pub fn pair_stream(seed: u64, key: &SampleKey) -> Rng {
    match *key {
        SampleKey::Stream { l, i, t, m, pixel } => Rng::from_key(hash_key(&[
            seed,
            domain::PAIR_STREAM,
            u64::from(l),
            u64::from(i),
            u64::from(t),
            u64::from(m),
            u64::from(pixel),
        ])),
        SampleKey::Exact { k, i } => Rng::new(seed, domain::PAIR_STREAM, u64::from(k) << 32 | u64::from(i)),
    }
}

/// Runs the stage.
#[allow(clippy::too_many_arguments)]
pub fn run(
    world: &World,
    settings: &TripletSettings,
    bvh: &Bvh,
    lights: &LightTrees,
    irr: &IrradianceTrees,
    tile: &Tile,
    new: Range<usize>,
    cache: &mut PairCache,
    c2: f32,
) -> Requests {
    let seed = world.render.seed;
    let n = settings.samples;
    let mut out = Requests::default();
    let mut asked: HashSet<SampleKey> = HashSet::new();
    let t = &tile.triplets;
    let first_pixel = tile.shading.first_pixel;
    let (ln, inodes) = (&lights.nodes, &irr.nodes);
    let mut want = |key: SampleKey, out: &mut Requests| {
        if cache.get(&key).is_none() && asked.insert(key) {
            out.missing.push(key);
        }
    };
    for j in new {
        let begin = out.samples.len() as u32;
        if t.bound[j] > 0.0 {
            let pixel = first_pixel + t.pixel[j];
            let (l, i, s, tt) = (t.l[j], t.i[j], t.s[j], t.stream(j));
            let (lb, le) = (ln.begin[l as usize], ln.end[l as usize]);
            if t.i[j] != NO_NODE {
                let (ib, ie) = (inodes.begin[i as usize], inodes.end[i as usize]);
                if t.exact[j] {
                    for k in lb..le {
                        let lum_k = lights.prefix[k as usize + 1] - lights.prefix[k as usize];
                        for ip in ib..ie {
                            let a_i = irr.prefix[ip as usize + 1] - irr.prefix[ip as usize];
                            for row in tile.shading_rows(s) {
                                let w = lum_k * a_i * tile.weight[row as usize];
                                if w > 0.0 {
                                    let key = SampleKey::Exact { k, i: ip };
                                    want(key, &mut out);
                                    push_row(&mut out.samples, j, row, Some(key), k, u32::MAX, w);
                                }
                            }
                        }
                    }
                } else {
                    for m in 0..n {
                        let key = SampleKey::Stream {
                            l,
                            i,
                            t: tt,
                            m,
                            pixel: if settings.share { u32::MAX } else { pixel },
                        };
                        let mut rng = pixel_stream(seed, pixel, l, i, tt, m);
                        let row = tile.sample_shading(s, rng.next_f64());
                        want(key, &mut out);
                        push_row(&mut out.samples, j, row, Some(key), 0, u32::MAX, 0.0);
                    }
                }
            } else {
                let diffuse = |k: u32, row: u32, w: f64, out: &mut Requests| {
                    let x = tile.shading.position(row as usize);
                    let nrm = tile.shading.normal(row as usize);
                    let v = &lights.vpls;
                    let (y, nk) = (v.position(k as usize), v.normal(k as usize));
                    let (g, _, dir) = geometry_term(v.kind[k as usize], y, nk, v.cos_spot[k as usize], x, nrm, c2);
                    let ray = if g > 0.0 {
                        let (o, d, tmax) = shadow_ray(bvh, v.kind[k as usize], y, nk, x, nrm, dir);
                        out.diffuse_rays.push(o, d, tmax);
                        out.diffuse_rays.len() as u32 - 1
                    } else {
                        u32::MAX
                    };
                    push_row(&mut out.samples, j, row, None, k, ray, w);
                };
                if t.exact[j] {
                    for k in lb..le {
                        let lum_k = lights.prefix[k as usize + 1] - lights.prefix[k as usize];
                        for row in tile.shading_rows(s) {
                            let w = lum_k * tile.weight[row as usize];
                            if w > 0.0 {
                                diffuse(k, row, w, &mut out);
                            }
                        }
                    }
                } else {
                    for m in 0..n {
                        let mut rng = pixel_stream(seed, pixel, l, NO_NODE, tt, m);
                        let k = sample_in_range(&lights.prefix, lb, le, rng.next_f64());
                        let row = tile.sample_shading(s, rng.next_f64());
                        diffuse(k, row, 0.0, &mut out);
                    }
                }
            }
        }
        out.samples.ranges.push((begin, out.samples.len() as u32));
    }
    out
}

#[inline]
fn push_row(s: &mut SampleTable, j: usize, row: u32, key: Option<SampleKey>, k: u32, ray: u32, w: f64) {
    s.triplet.push(j as u32);
    s.s.push(row);
    s.key.push(key);
    s.k.push(k);
    s.ray.push(ray);
    s.exact_weight.push(w);
}
