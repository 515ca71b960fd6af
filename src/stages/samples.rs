//! Stage `samples`: the sample rows of a round's new triplets (docs/design.md §2.3, §2.5).
//!
//! A sampled translucent triplet (L, I, S) takes its `n_j` (k, i) samples as one block of the
//! shared streams of its (L, I) pair: block (L, I, t, m0) — t the position of S in its pixel's
//! shading tree — is a pure function of its key, so pixels whose cuts hold the same pair and
//! stream reuse one cache entry, found with one probe. Its shading samples `s ∝ w_s F_t,s`
//! are its own, drawn from the pixel's stream. An exactly summed triplet asks for every
//! (k, i) of its clusters. Diffuse pairs (L, S) have nothing to share (the shadow ray starts at
//! the shading point): their (k, s) samples come from the pixel's stream, their value
//! `ρ/π · Φ_k/lum(Φ_k) · G` is computed here once, and their rays go into the round's batch.
//! Diffuse and shared pairs draw `stratum_samples` from each child of their light (or
//! irradiance) cluster where it has two (`RoundContext::pair_strata`, §2.3).
//!
//! Reads: the round context, the tile, the pixel's new triplets, the cache. Writes: the round
//! table's sample rows and ranges, the blocks the cache did not have, the diffuse rays, and
//! the diffuse and shared draws (scratch).

use crate::kernels::gather::{gather_at, shadow_ray};
use crate::kernels::geometry::geometry_term;
use crate::kernels::point_cut::deep_estimate;
use crate::tables::cache::{BlockKey, PairCache, SampleValue, pixel_stream};
use crate::tables::round::{DRAWN, Missing, NO_RAY, PixelState, RAY_VISIBLE, RoundContext, RoundTable};
use crate::tables::tree::sample_in_range;
use crate::tables::triplet::{NO_NODE, Pass, Tile, Via};

/// Runs the stage for the new triplets of pixel `px`. `albedo` is each material's diffuse
/// albedo (0 for other materials).
pub fn run(
    ctx: &RoundContext<'_>,
    tile: &Tile,
    albedo: &[[f32; 3]],
    px: &PixelState,
    cache: &PairCache,
    round: &mut RoundTable,
    pass: Pass,
) {
    let settings = ctx.settings;
    let seed = ctx.seed;
    // The final pass draws samples n.. of the same streams: independent of the refinement's.
    let (m0, n) = match pass {
        Pass::Refine => (0, settings.samples),
        Pass::Final => (settings.samples, settings.final_samples),
    };
    let (lights, irr) = (ctx.lights, ctx.irr);
    let t = &px.triplets;
    let pixel = px.pixel;
    let shared_pixel = if settings.share { u32::MAX } else { pixel };
    let mut got = std::mem::take(&mut round.got);
    round.draws.clear();
    round.shared_draws.clear();
    let mut reused_total = 0u64;
    let new = std::mem::take(&mut round.new);
    for &j in &new {
        let j = j as usize;
        let begin = round.rows.len() as u32;
        if !(t.bound[j] > 0.0) {
            round.ranges.push((begin, begin));
            continue;
        }
        let (l, i, s, tt) = (t.l[j], t.i[j], t.s[j], t.stream(j));
        if t.via[j] != Via::Lights {
            shared_rows(ctx, tile, t.via[j], pixel, i, s, tt, (m0, n), pass, round);
            round.ranges.push((begin, round.rows.len() as u32));
            continue;
        }
        let (lb, le) = (lights.nodes.begin[l as usize], lights.nodes.end[l as usize]);
        if i != NO_NODE {
            let (ib, ie) = (irr.nodes.begin[i as usize], irr.nodes.end[i as usize]);
            if t.exact[j] {
                for k in lb..le {
                    let lum_k = lights.prefix[k as usize + 1] - lights.prefix[k as usize];
                    for ip in ib..ie {
                        let a_i = irr.prefix[ip as usize + 1] - irr.prefix[ip as usize];
                        let key = BlockKey::exact(k, ip);
                        got.clear();
                        let hit = cache.get_into(&key, 1, &mut got);
                        let value = got.first().copied().unwrap_or_default();
                        let row0 = round.rows.len() as u32;
                        let mut reps = 0;
                        for row in tile.shading_rows(s) {
                            let w = lum_k * a_i * tile.weight[row as usize];
                            if w > 0.0 {
                                round.rows.push_row(row, value, NO_RAY, w);
                                reps += 1;
                            }
                        }
                        if !hit && reps > 0 {
                            round.missing.push(Missing {
                                key,
                                row: row0,
                                n: 1,
                                reps,
                            });
                        }
                    }
                }
            } else {
                let key = BlockKey::stream(l, i, tt, m0, shared_pixel);
                got.clear();
                let hit = cache.get_into(&key, n, &mut got);
                let row0 = round.rows.len() as u32;
                let mut rng = pixel_stream(seed, pixel, l, i, tt, m0);
                for m in 0..n as usize {
                    let row = tile.sample_shading(s, rng.next_f64());
                    let value = if hit { got[m] } else { SampleValue::default() };
                    round.rows.push_row(row, value, NO_RAY, 0.0);
                }
                if !hit {
                    round.missing.push(Missing {
                        key,
                        row: row0,
                        n,
                        reps: 1,
                    });
                }
            }
        } else {
            // The rows are pushed now, in their places; their values and rays are made by
            // `complete_diffuse` once the round's draws are all known.
            let diffuse = |round: &mut RoundTable, k: u32, end: u32, u: f64, row: u32, w: f64| {
                let id = round.rows.push_row(row, SampleValue::default(), NO_RAY, w);
                round.draws.push_row(id, k, end, u);
            };
            if t.exact[j] {
                for k in lb..le {
                    let lum_k = lights.prefix[k as usize + 1] - lights.prefix[k as usize];
                    for row in tile.shading_rows(s) {
                        let w = lum_k * tile.weight[row as usize];
                        if w > 0.0 {
                            diffuse(round, k, DRAWN, 0.0, row, w);
                        }
                    }
                }
            } else {
                // The parent's refinement samples that fall in this pair are samples of it
                // too; only the rest are drawn fresh. Stratified, each child of the light
                // cluster gets half of them: its reused ones first, then fresh draws from it.
                let strata = ctx.pair_strata(Via::Lights, l, NO_NODE, pass);
                let (mid, per) = strata.map_or((le, n), |(mid, _, per)| (mid, per));
                let reuse = pass == Pass::Refine && settings.reuse_samples;
                let reused = if reuse {
                    reuse_parent_samples(px, j, tile, (lb, le), mid, per, round)
                } else {
                    [0, 0]
                };
                reused_total += u64::from(reused[0] + reused[1]);
                let mut rng = pixel_stream(seed, pixel, l, NO_NODE, tt, m0);
                let ranges = [(lb, mid), (mid, le)];
                for (c, &(cb, ce)) in ranges.iter().enumerate() {
                    if cb == ce {
                        continue;
                    }
                    for _ in reused[c]..per {
                        let u = rng.next_f64();
                        let row = tile.sample_shading(s, rng.next_f64());
                        diffuse(round, cb, ce, u, row, 0.0);
                    }
                }
            }
        }
        round.ranges.push((begin, round.rows.len() as u32));
    }
    complete_diffuse(ctx, tile, albedo, round);
    complete_shared(ctx, round);
    // Reused samples cost no new work: only fresh ones are counted.
    round.samples += round.rows.len() as u64 - reused_total;
    round.new = new;
    round.got = got;
}

/// Completes the round's diffuse sample rows (`RoundTable::draws`) in three passes: the VPL
/// searches, the loads of the drawn VPLs, then each sample's value `ρ/π · Φ_k/lum(Φ_k) · G`
/// and shadow ray. The same draws and rays, in the same order, as completing each sample
/// where it is drawn; only the loads are grouped so that their cache misses overlap.
fn complete_diffuse(ctx: &RoundContext<'_>, tile: &Tile, albedo: &[[f32; 3]], round: &mut RoundTable) {
    let lights = ctx.lights;
    let d = &mut round.draws;
    for q in 0..d.row.len() {
        if d.end[q] != DRAWN {
            d.k[q] = sample_in_range(&lights.prefix, d.k[q], d.end[q], d.u[q]);
        }
    }
    d.vpl.clear();
    d.vpl.extend(d.k.iter().map(|&k| lights.records[k as usize]));
    for q in 0..d.row.len() {
        let (id, vpl) = (d.row[q] as usize, &d.vpl[q]);
        let r = round.rows.s[id] as usize;
        let x = tile.shading.position(r);
        let nrm = tile.shading.normal(r);
        let (g, _, dir) = geometry_term(vpl.kind, vpl.y, vpl.n, vpl.cos_spot, x, nrm, ctx.c2);
        let rho = albedo[tile.shading.material[r] as usize];
        // Φ/lum Φ (computed in f64 once per VPL: finite for a subnormal Φ, where g / lum Φ
        // overflowed), then ρ/π · G.
        let sg = g / std::f32::consts::PI;
        let h: [f32; 3] = std::array::from_fn(|c| rho[c] * (vpl.unit[c] * sg));
        let ray = if g > 0.0 && h.iter().any(|c| *c > 0.0) {
            let (o, dd, tmax) = shadow_ray(ctx.bvh, vpl.kind, vpl.y, vpl.n, x, nrm, dir);
            round.rays.push(o, dd, tmax);
            round.rays.len() as u32 - 1
        } else {
            NO_RAY
        };
        let h = if ray == NO_RAY { [0.0; 3] } else { h };
        // `i` holds the VPL, so that a child can tell whether the sample falls in it.
        round.rows.value[id] = SampleValue {
            i: d.k[q],
            h,
            vpl_half: vpl.half,
        };
        round.rows.ray[id] = ray;
    }
}

/// Pushes the kept refinement samples of diffuse pair `j`'s parent that fall in `j` (VPL in
/// `[lb, le)` after a light split, shading row in `j`'s node after a shading split) as rows
/// of `j`, with their visibility, at most `per` of them in each stratum (VPL below `mid` or
/// not; `mid = le` for an unstratified pair), and returns how many per stratum.
///
/// **Why this is honest.** The parent drew each sample as a VPL `k ∝ lum Φ_k` over its light
/// cluster (or over one child of it, stratified) and a row `s ∝ w_s` over its shading cluster.
/// Given that it fell in `j`'s stratum, it is distributed as that stratum's own draw: the
/// parent's strata are children of its light node, and `j`'s light node and strata lie inside
/// one of them or equal them. Samples in different strata of `j` are independent. Which child
/// split off is decided by the bounds, and which reused samples are kept by their order,
/// never by their values. So a stratum's reused and fresh samples together are independent
/// draws of its own distribution, its mean and sample variance keep their meaning, and about
/// half of a split's new samples and shadow rays are saved.
fn reuse_parent_samples(
    px: &PixelState,
    j: usize,
    tile: &Tile,
    (lb, le): (u32, u32),
    mid: u32,
    per: u32,
    round: &mut RoundTable,
) -> [u32; 2] {
    let t = &px.triplets;
    let p = t.parent[j];
    let Some(&(b, e)) = px.kept_range.get(p as usize) else {
        return [0, 0];
    };
    let light_split = t.s[p as usize] == t.s[j];
    let mut n = [0, 0];
    for ks in &px.kept[b as usize..e as usize] {
        let inside = if light_split {
            (lb..le).contains(&ks.k)
        } else {
            tile.shading_rows(t.s[j]).any(|row| row == ks.row)
        };
        let c = usize::from(ks.k >= mid);
        if inside && n[c] < per {
            let ray = if ks.visible { RAY_VISIBLE } else { NO_RAY };
            round.rows.push_row(ks.row, ks.value, ray, 0.0);
            n[c] += 1;
        }
    }
    n
}

/// The sample rows of a shared pair (I, S) of pixel `pixel` (docs/design.md §2.8): `n` samples
/// from the pixel's stream, each a shading row `s ∝ w_s`, a point `i ∝ w_i` of I and one of
/// the point's shared estimates at random; or, for [`Via::SharedDeep`] (of a level) and
/// [`Via::SharedExact`], every (i, s) combination with the point's deep estimate or exact
/// `E_i` (made by the first pixel that needs it, with its shadow rays counted in that pixel's
/// round).
#[allow(clippy::too_many_arguments)]
fn shared_rows(
    ctx: &RoundContext<'_>,
    tile: &Tile,
    via: Via,
    pixel: u32,
    i: u32,
    s: u32,
    tt: u32,
    (m0, n): (u32, u32),
    pass: Pass,
    round: &mut RoundTable,
) {
    let Some(table) = ctx.shared else { return };
    let irr = ctx.irr;
    let (ib, ie) = (irr.nodes.begin[i as usize], irr.nodes.end[i as usize]);
    if matches!(via, Via::SharedExact | Via::SharedDeep(_)) {
        for ip in ib..ie {
            let a_i = irr.prefix[ip as usize + 1] - irr.prefix[ip as usize];
            let mut traced = 0;
            let pts = &irr.points;
            let iu = ip as usize;
            let eta = || ctx.dipole(pts.object[iu]).map_or(1.0, |d| d.eta);
            let e = if let Via::SharedDeep(level) = via {
                let l = usize::from(level);
                table
                    .deep_slot(l, iu)
                    .get_or_init(|| {
                        let size = table.deep_cuts[l];
                        let (d, rays) =
                            deep_estimate(ctx.seed, ctx.lights, irr, ctx.bvh, eta(), ctx.c2, ip, size, level);
                        traced = rays;
                        Box::new(d)
                    })
                    .e
            } else {
                *table.exact[iu].get_or_init(|| {
                    let g = gather_at(
                        &ctx.lights.vpls,
                        ctx.bvh,
                        pts.position(iu),
                        pts.normal(iu),
                        Some(eta()),
                        ctx.c2,
                    );
                    traced = g.rays;
                    g.sum
                })
            };
            round.rays_traced += traced;
            let value = SampleValue {
                i: ip,
                h: e.map(|c| c as f32),
                vpl_half: 0,
            };
            for row in tile.shading_rows(s) {
                let w = a_i * tile.weight[row as usize];
                if w > 0.0 {
                    round.rows.push_row(row, value, NO_RAY, w);
                }
            }
        }
        return;
    }
    if !(table.phi(ib, ie) > 0.0) {
        return;
    }
    let streams = table.streams;
    let mut rng = pixel_stream(ctx.seed, pixel, NO_NODE, i, tt, m0);
    // Stratified: `per` draws from each child of I (`RoundContext::pair_strata`).
    let (mid, per) = ctx
        .pair_strata(Via::Shared, NO_NODE, i, pass)
        .map_or((ie, n), |(mid, _, per)| (mid, per));
    for (cb, ce) in [(ib, mid), (mid, ie)] {
        if cb == ce {
            continue;
        }
        for _ in 0..per {
            // The row is pushed now, in its place; `complete_shared` draws its point and
            // loads the estimate once the round's draws are all known.
            let row = tile.sample_shading(s, rng.next_f64());
            let u = rng.next_f64();
            let q = ((rng.next_f64() * f64::from(streams)) as u32).min(streams - 1);
            let id = round.rows.push_row(row, SampleValue::default(), NO_RAY, 0.0);
            round.shared_draws.push_row(id, cb, ce, u, q);
        }
    }
}

/// Completes the round's sampled shared rows (`RoundTable::shared_draws`) in two passes: the
/// point searches, then the loads of each drawn point's estimate. The same draws, in the same
/// order, as completing each sample where it is drawn; only the loads are grouped so that
/// their cache misses overlap.
fn complete_shared(ctx: &RoundContext<'_>, round: &mut RoundTable) {
    let Some(table) = ctx.shared else { return };
    let d = &mut round.shared_draws;
    for q in 0..d.row.len() {
        d.i[q] = sample_in_range(&table.prefix, d.i[q], d.end[q], d.u[q]);
    }
    for q in 0..d.row.len() {
        round.rows.value[d.row[q] as usize] = SampleValue {
            i: d.i[q],
            h: table.h(d.i[q], d.q[q]),
            vpl_half: 0,
        };
    }
}
