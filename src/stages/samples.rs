//! Stage `samples`: the sample requests of the round's new triplets (docs/design.md §2.3, §2.5).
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

use rayon::prelude::*;

use crate::kernels::gather::shadow_ray;
use crate::kernels::geometry::geometry_term;
use crate::rng::{Rng, domain, hash_key};
use crate::scene::World;
use crate::tables::bvh::{Bvh, ShadowRays};
use std::hash::BuildHasher;

use crate::tables::cache::{PairCache, SampleKey, SampleValue, WordHasher, WordMap};
use crate::tables::tree::{IrradianceTrees, LightTrees, sample_in_range};
use crate::tables::triplet::{NO_NODE, Pass, SampleTable, Tile, TripletSettings};

/// What the stage produced.
#[derive(Debug, Default)]
pub struct Requests {
    pub samples: SampleTable,
    /// The round's (k, i, H) values, indexed by the sample table's `value` column: cache hits
    /// are filled in here, the entries of `missing` by the visibility stage.
    pub values: Vec<SampleValue>,
    /// Cache keys not yet known, with their slot in `values`, in first-request order.
    pub missing: Vec<(SampleKey, u32)>,
    /// Shadow rays of the diffuse samples.
    pub diffuse_rays: ShadowRays,
}

/// The sample rows of a chunk of triplets before the keys are resolved against the cache;
/// `end[q]` is the end of the q-th triplet's rows (one allocation per chunk, not per
/// triplet: per-triplet vectors made allocation the largest cost of this stage).
#[derive(Default)]
struct Rows {
    end: Vec<u32>,
    s: Vec<u32>,
    key: Vec<Option<SampleKey>>,
    k: Vec<u32>,
    weight: Vec<f64>,
    rays: ShadowRays,
    ray: Vec<u32>,
}

/// A random stream keyed by the seed, a domain and some ids.
#[inline]
fn keyed_stream(seed: u64, domain: u64, ids: [u32; 5]) -> Rng {
    let [a, b, c, d, e] = ids.map(u64::from);
    Rng::from_key(hash_key(&[seed, domain, a, b, c, d, e]))
}

/// The pixel's own random stream for sample `m` of triplet (L, I, t).
#[inline]
#[must_use]
pub fn pixel_stream(seed: u64, pixel: u32, l: u32, i: u32, t: u32, m: u32) -> Rng {
    keyed_stream(seed, domain::TRIPLET, [pixel, l, i, t, m])
}

/// The shared stream of sample `m` of stream `t` of the pair (L, I) (`pixel` = `u32::MAX`
/// when shared).
#[inline]
#[must_use]
pub fn pair_stream(seed: u64, key: &SampleKey) -> Rng {
    match *key {
        SampleKey::Stream { l, i, t, m, pixel } => keyed_stream(seed, domain::PAIR_STREAM, [l, i, t, m, pixel]),
        SampleKey::Exact { k, i } => Rng::new(seed, domain::PAIR_STREAM, u64::from(k) << 32 | u64::from(i)),
    }
}

/// Appends the rows of triplet `j` to `out`.
#[allow(clippy::too_many_arguments)]
fn triplet_rows(
    world: &World,
    settings: &TripletSettings,
    bvh: &Bvh,
    lights: &LightTrees,
    irr: &IrradianceTrees,
    tile: &Tile,
    j: usize,
    c2: f32,
    pass: Pass,
    out: &mut Rows,
) {
    let t = &tile.triplets;
    if !(t.bound[j] > 0.0) {
        out.end.push(out.s.len() as u32);
        return;
    }
    let seed = world.render.seed;
    // The final pass draws samples n.. of the same streams: independent of the refinement's.
    let (m0, n) = match pass {
        Pass::Refine => (0, settings.samples),
        Pass::Final => (settings.samples, settings.final_samples),
    };
    let pixel = tile.shading.first_pixel + t.pixel[j];
    let (l, i, s, tt) = (t.l[j], t.i[j], t.s[j], t.stream(j));
    let (ln, inodes) = (&lights.nodes, &irr.nodes);
    let (lb, le) = (ln.begin[l as usize], ln.end[l as usize]);
    let push = |out: &mut Rows, row: u32, key: Option<SampleKey>, k: u32, w: f64, ray: u32| {
        out.s.push(row);
        out.key.push(key);
        out.k.push(k);
        out.weight.push(w);
        out.ray.push(ray);
    };
    if i != NO_NODE {
        let (ib, ie) = (inodes.begin[i as usize], inodes.end[i as usize]);
        if t.exact[j] {
            for k in lb..le {
                let lum_k = lights.prefix[k as usize + 1] - lights.prefix[k as usize];
                for ip in ib..ie {
                    let a_i = irr.prefix[ip as usize + 1] - irr.prefix[ip as usize];
                    for row in tile.shading_rows(s) {
                        let w = lum_k * a_i * tile.weight[row as usize];
                        if w > 0.0 {
                            push(out, row, Some(SampleKey::Exact { k, i: ip }), k, w, u32::MAX);
                        }
                    }
                }
            }
        } else {
            let shared_pixel = if settings.share { u32::MAX } else { pixel };
            for m in m0..m0 + n {
                let key = SampleKey::Stream {
                    l,
                    i,
                    t: tt,
                    m,
                    pixel: shared_pixel,
                };
                let mut rng = pixel_stream(seed, pixel, l, i, tt, m);
                let row = tile.sample_shading(s, rng.next_f64());
                push(out, row, Some(key), 0, 0.0, u32::MAX);
            }
        }
    } else {
        let v = &lights.vpls;
        let diffuse = |out: &mut Rows, k: u32, row: u32, w: f64| {
            let x = tile.shading.position(row as usize);
            let nrm = tile.shading.normal(row as usize);
            let (y, nk) = (v.position(k as usize), v.normal(k as usize));
            let (g, _, dir) = geometry_term(v.kind[k as usize], y, nk, v.cos_spot[k as usize], x, nrm, c2);
            let ray = if g > 0.0 {
                let (o, d, tmax) = shadow_ray(bvh, v.kind[k as usize], y, nk, x, nrm, dir);
                out.rays.push(o, d, tmax);
                out.rays.len() as u32 - 1
            } else {
                u32::MAX
            };
            out.s.push(row);
            out.key.push(None);
            out.k.push(k);
            out.weight.push(w);
            out.ray.push(ray);
        };
        if t.exact[j] {
            for k in lb..le {
                let lum_k = lights.prefix[k as usize + 1] - lights.prefix[k as usize];
                for row in tile.shading_rows(s) {
                    let w = lum_k * tile.weight[row as usize];
                    if w > 0.0 {
                        diffuse(out, k, row, w);
                    }
                }
            }
        } else {
            for m in m0..m0 + n {
                let mut rng = pixel_stream(seed, pixel, l, NO_NODE, tt, m);
                let k = sample_in_range(&lights.prefix, lb, le, rng.next_f64());
                let row = tile.sample_shading(s, rng.next_f64());
                diffuse(out, k, row, 0.0);
            }
        }
    }
    out.end.push(out.s.len() as u32);
}

/// Runs the stage: rows per triplet in parallel, then the keys resolved against the cache
/// and deduplicated in triplet order (serial: a hash lookup per row).
#[allow(clippy::too_many_arguments)]
pub fn run(
    world: &World,
    settings: &TripletSettings,
    bvh: &Bvh,
    lights: &LightTrees,
    irr: &IrradianceTrees,
    tile: &Tile,
    new: &[u32],
    cache: &mut PairCache,
    c2: f32,
    pass: Pass,
) -> Requests {
    // Chunks of 512 triplets: one allocation set per chunk, enough work per rayon task.
    const CHUNK: usize = 512;
    let chunks: Vec<Rows> = new
        .par_chunks(CHUNK)
        .map(|ids| {
            let mut rows = Rows::default();
            for &j in ids {
                triplet_rows(world, settings, bvh, lights, irr, tile, j as usize, c2, pass, &mut rows);
            }
            rows
        })
        .collect();
    let mut out = Requests::default();
    // Rows of one key share a slot of the round's values. The keys are split into two shards
    // by one bit of their hash, each deduplicated by its own thread (the serial version was
    // the stage's largest cost); a key's slot is its shard's index, the second shard's after
    // the first's. Which slot a key gets does not matter: its value is a function of the key.
    let hasher = std::hash::BuildHasherDefault::<WordHasher>::default();
    let shard_of = |k: &SampleKey| (hasher.hash_one(k) >> 40) & 1;
    let rows_total: usize = chunks.iter().map(|r| r.s.len()).sum();
    let dedup = |shard: u64| {
        let mut round: WordMap<SampleKey, u32> = WordMap::default();
        round.reserve(rows_total / 8);
        let mut uniq: Vec<SampleKey> = Vec::new();
        let mut slots: Vec<u32> = Vec::new();
        for r in &chunks {
            for key in r.key.iter().flatten() {
                if shard_of(key) == shard {
                    slots.push(*round.entry(*key).or_insert_with(|| {
                        uniq.push(*key);
                        uniq.len() as u32 - 1
                    }));
                }
            }
        }
        (uniq, slots)
    };
    let ((mut uniq, slots0), (uniq1, slots1)) = rayon::join(|| dedup(0), || dedup(1));
    let base1 = uniq.len() as u32;
    uniq.extend(uniq1);
    let (mut next0, mut next1) = (slots0.into_iter(), slots1.into_iter());
    let mut ids = new.iter();
    for r in &chunks {
        let ray_base = out.diffuse_rays.len() as u32;
        let mut q = 0usize;
        for &end in &r.end {
            let j = *ids.next().expect("one row range per new triplet");
            let begin = out.samples.len() as u32;
            while q < end as usize {
                // The cache is asked once per distinct key, below.
                let value = match &r.key[q] {
                    None => u32::MAX,
                    Some(key) if shard_of(key) == 0 => next0.next().expect("a slot per shard-0 row"),
                    Some(_) => base1 + next1.next().expect("a slot per shard-1 row"),
                };
                let sm = &mut out.samples;
                sm.triplet.push(j);
                sm.s.push(r.s[q]);
                sm.value.push(value);
                sm.k.push(r.k[q]);
                sm.ray.push(if r.ray[q] == u32::MAX {
                    u32::MAX
                } else {
                    r.ray[q] + ray_base
                });
                sm.exact_weight.push(r.weight[q]);
                q += 1;
            }
            out.samples.ranges.push((begin, out.samples.len() as u32));
        }
        let dr = &mut out.diffuse_rays;
        dr.ox.extend(&r.rays.ox);
        dr.oy.extend(&r.rays.oy);
        dr.oz.extend(&r.rays.oz);
        dr.dx.extend(&r.rays.dx);
        dr.dy.extend(&r.rays.dy);
        dr.dz.extend(&r.rays.dz);
        dr.tmax.extend(&r.rays.tmax);
    }
    // The round's distinct keys against the cache, in the order of their hashes: the probes
    // then walk the cache's table in address order instead of jumping (at millions of
    // entries each random probe missed the CPU caches; this was most of the stage's time).
    let keyed = out.samples.value.iter().filter(|v| **v != u32::MAX).count() as u64;
    cache.hits += keyed - uniq.len() as u64;
    let hasher = std::hash::BuildHasherDefault::<WordHasher>::default();
    let mask = cache.bucket_mask();
    let mut order: Vec<(u64, u32)> = uniq
        .iter()
        .enumerate()
        .map(|(q, k)| (hasher.hash_one(k) & mask, q as u32))
        .collect();
    order.sort_unstable();
    out.values = vec![
        SampleValue {
            k: 0,
            i: 0,
            h: [0.0; 3]
        };
        uniq.len()
    ];
    for (_, q) in order {
        let key = uniq[q as usize];
        match cache.get(&key) {
            Some(v) => out.values[q as usize] = v,
            None => out.missing.push((key, q)),
        }
    }
    out
}
