//! Stage `estimate`: `Î_j` and `σ̂_j²` of a round's new triplets from their samples, then the
//! pixel's sums and its stopping test (docs/design.md §2.3–2.4).
//!
//! `f = R_d(|x_i − x_s|) · H(k, i)` for a translucent sample and `ρ/π · Φ_k/lum(Φ_k) · G · V`
//! for a diffuse one; `Î_j = A_j W_j I_j · mean(f)` (a pair sampled in two strata weighs each
//! stratum's mean by its share, `q₀ mean₀ + q₁ mean₁`, and its variance likewise);
//! `σ̂_j = max(sample std of the mean,
//! floor · e_j)` (floor = sigma_floor, diffuse_floor for a diffuse pair, shared_floor for a
//! shared one, each shrinking as 1/sqrt(cut size) past `floor_cut`) — never the sample
//! variance alone, which lets a pixel whose few samples
//! all missed stop black. Exactly summed triplets have σ = 0. The pixel's `Î_p` and `Σ σ̂_j²`
//! are kept running (children added here, popped parents taken out by `heap`) only to say
//! when to look; they are summed anew from the cut every [`RESUM_ROUNDS`] rounds and before
//! a stop is accepted, which is when `z_{(1+α)/2} sqrt(Σ σ̂_j²) ≤ max(ε Î_p, floor)` or the
//! heap is empty.
//!
//! Reads: the round context, the tile's shading points, the round's sample rows and
//! visibility. Writes: the round's per-row point terms (scratch,
//! [`PointTerms`](crate::tables::round::PointTerms)), the new triplets' `est` and `var`, the
//! pixel's cut.

use crate::physics::luminance_f64;
use crate::tables::film::Halves;
use crate::tables::round::{KeptSample, NO_RAY, PixelState, RAY_VISIBLE, RoundContext, RoundTable};
use crate::tables::shared::quadratic_form;
use crate::tables::triplet::{CutEntry, NO_NODE, Pass, PixelCut, Tile, TripletTable, Via};

/// Runs the stage for pixel `px`'s new triplets.
pub fn run(ctx: &RoundContext<'_>, tile: &Tile, px: &mut PixelState, round: &mut RoundTable, pass: Pass) {
    point_terms(ctx, tile, &px.triplets, round);
    let round = &*round;
    let (pts, terms) = (&ctx.irr.points, &round.point_terms);
    let rows = &round.rows;
    // The σ floor of this round's triplets (TripletSettings::floor_cut): constant until the
    // cut is `floor_cut` triplets, then shrinking as 1/sqrt(cut size).
    let (k_cut, size) = (f64::from(ctx.settings.floor_cut), px.cut.size() as f64);
    let shrink = if k_cut > 0.0 && size > k_cut {
        (k_cut / size).sqrt()
    } else {
        1.0
    };
    let floor = ctx.settings.sigma_floor * shrink;
    let shared_floor = ctx.settings.shared_floor * shrink;
    let diffuse_floor = ctx.settings.diffuse_floor * shrink;
    let exact_limit = u64::from(ctx.settings.exact_bound);
    // Off (0, the default): no pair has the exact bound, and nothing is looked up.
    let exact_bounded = |l: u32, s: u32| {
        exact_limit > 0 && u64::from(ctx.lights.nodes.count(l)) * u64::from(tile.trees.nodes.count(s)) <= exact_limit
    };
    // A diffuse sample's shadow ray was unoccluded: traced this round, or in an earlier one for
    // a reused sample.
    let seen = |ray: u32| ray == RAY_VISIBLE || (ray != NO_RAY && round.visible[ray as usize] != 0);
    let t = &mut px.triplets;
    if ctx.halves {
        px.halves.resize(t.len(), Halves::default());
    }
    for (q, &j) in round.new.iter().enumerate() {
        let j = j as usize;
        let (b, e) = round.ranges[q];
        if b == e {
            t.est[j] = [0.0; 3];
            t.var[j] = 0.0;
            if let Some(h) = px.halves.get_mut(j) {
                *h = Halves::default();
            }
            continue;
        }
        let dipole = if t.i[j] == NO_NODE {
            None
        } else {
            ctx.dipole(t.object[j])
        };
        let exact = t.exact[j];
        // A pair over its point's deep estimate is summed like an exact one; its variance is
        // the estimate's bound `Rᵀ M R / 4` (kernels::point_cut), R the pair's weighted R_d
        // summed per point (each point's estimate is one random draw shared by its rows).
        let deep_level = match t.via[j] {
            Via::SharedDeep(l) => Some(usize::from(l)),
            _ => None,
        };
        let deep = deep_level.is_some();
        let summed = exact || deep;
        let (mut deep_point, mut deep_r, mut deep_var) = (u32::MAX, [0.0f64; 3], 0.0f64);
        let deep_flush = |point: u32, r: &mut [f64; 3], var: &mut f64| {
            if let Some(d) = ctx.shared.and_then(|t| t.deep_estimate(deep_level?, point as usize)) {
                *var += quadratic_form(&d.m, *r) / 4.0;
            }
            *r = [0.0; 3];
        };
        // A stratified pair (stages::samples) sums each child of its stratified cluster
        // apart: stratum 1 holds the VPLs (or points) from `mid` on, with weight 1 − q0.
        let strata = if summed {
            None
        } else {
            ctx.pair_strata(t.via[j], t.l[j], t.i[j], pass)
        };
        let (mid, q) = strata.map_or((u32::MAX, [1.0, 0.0]), |(mid, q0, _)| (mid, [q0, 1.0 - q0]));
        let mut sum = [[0.0f64; 3]; 2];
        let mut count = [0.0f64; 2];
        let mut lum_sum = [0.0f64; 2];
        let mut lum_sq = [0.0f64; 2];
        // Half-set differences (stages::discretisation): per stratum and split, Σ sign·f and
        // Σ (sign·f)².
        let mut half_sum = [[0.0f64; 2]; 2];
        let mut half_sq = [[0.0f64; 2]; 2];
        // A sampled shared pair: per stratum, Σ w_i V_i(R) over its draws, V_i(R) the
        // variance that point i's table noise adds at the sample's R_d
        // (`SharedIrradiance::table_variance`).
        let table_var = match t.via[j] {
            Via::Shared if ctx.settings.table_variance => ctx.shared,
            _ => None,
        };
        let mut tv_sum = [0.0f64; 2];
        for r in b as usize..e as usize {
            let val = rows.value[r];
            let st = usize::from(val.i >= mid);
            count[st] += 1.0;
            let fw = if summed { rows.exact_weight[r] } else { 1.0 };
            // f in f64: R_d · H scales as 1/length⁴ and left f32 range (∞) for a scene
            // 1e-10 units across; each factor is f32-safe.
            let f: [f64; 3] = match dipole {
                Some(_) => {
                    if val.h == [0.0; 3] && !deep {
                        [0.0; 3]
                    } else {
                        // R_d and the table variance, made in passes by `point_terms`.
                        let rd = terms.rd[r];
                        if table_var.is_some() {
                            tv_sum[st] += terms.tv[r];
                        }
                        if deep {
                            if val.i != deep_point {
                                deep_flush(deep_point, &mut deep_r, &mut deep_var);
                                deep_point = val.i;
                            }
                            for c in 0..3 {
                                deep_r[c] += fw * f64::from(rd[c]);
                            }
                        }
                        std::array::from_fn(|c| f64::from(rd[c]) * f64::from(val.h[c]))
                    }
                }
                None => {
                    if seen(rows.ray[r]) {
                        val.h.map(f64::from)
                    } else {
                        [0.0; 3]
                    }
                }
            };
            for c in 0..3 {
                sum[st][c] += fw * f[c];
            }
            let l = luminance_f64(f);
            lum_sum[st] += l;
            lum_sq[st] += l * l;
            if ctx.halves && l != 0.0 {
                // The point's half-set weight, as the reference weighs it; a diffuse sample
                // has no point.
                let point = match dipole {
                    Some(_) => f64::from(pts.half[val.i as usize]),
                    None => 0.0,
                };
                for (s, sign) in [point, f64::from(val.vpl_half)].into_iter().enumerate() {
                    let v = sign * l;
                    half_sum[st][s] += fw * v;
                    half_sq[st][s] += v * v;
                }
            }
        }
        if deep {
            deep_flush(deep_point, &mut deep_r, &mut deep_var);
            // A deep cut of leaves only is the exact sum: it leaves the heap like one.
            t.exact[j] = !(deep_var > 0.0);
            t.e[j] = deep_var.sqrt();
        }
        if pass == Pass::Refine && t.i[j] == NO_NODE && !summed {
            // A sampled diffuse pair keeps its samples for its children (stages::samples).
            let begin = px.kept.len() as u32;
            px.kept.extend((b as usize..e as usize).map(|r| KeptSample {
                k: rows.value[r].i,
                row: rows.s[r],
                value: rows.value[r],
                visible: seen(rows.ray[r]),
            }));
            if px.kept_range.len() <= j {
                px.kept_range.resize(j + 1, (0, 0));
            }
            px.kept_range[j] = (begin, px.kept.len() as u32);
        }
        if summed {
            t.est[j] = sum[0];
            t.var[j] = if deep { deep_var } else { 0.0 };
            if let Some(h) = px.halves.get_mut(j) {
                *h = Halves {
                    d: half_sum[0],
                    var: [0.0; 2],
                };
            }
            continue;
        }
        let w = t.weight[j];
        // Per stratum: the weighted mean, and the variance of its mean from the sample
        // variance (0 from one sample: for the halves the pixel's mean square then keeps that
        // triplet's noise, an overstatement).
        let mean_var = |n: f64, s: f64, sq: f64| {
            if n > 1.0 {
                ((sq - s * s / n) / (n - 1.0)).max(0.0) / n
            } else {
                0.0
            }
        };
        let strata_sum = |f: &dyn Fn(usize) -> f64| (0..2).filter(|&c| count[c] > 0.0).map(f).sum::<f64>();
        if let Some(h) = px.halves.get_mut(j) {
            let d = |s: usize| strata_sum(&|c| w * q[c] * half_sum[c][s] / count[c]);
            let var =
                |s: usize| w * w * strata_sum(&|c| q[c] * q[c] * mean_var(count[c], half_sum[c][s], half_sq[c][s]));
            *h = Halves {
                d: [d(0), d(1)],
                var: [var(0), var(1)],
            };
        }
        t.est[j] = std::array::from_fn(|ch| strata_sum(&|c| w * q[c] * sum[c][ch] / count[c]));
        let var_mean = strata_sum(&|c| q[c] * q[c] * mean_var(count[c], lum_sum[c], lum_sq[c]));
        let sd = w * var_mean.sqrt();
        // The table's noise (docs/design.md §2.8): the pair's mean given the table is
        // Σ_i W_S A_i R_i Ē_i, whose variance over the table, Σ_i W_S² w_i² V_i, no sample
        // spread of this pair shows. Each draw (i ∝ w_i within its stratum, Φ_c = q_c Φ_I)
        // gives the unbiased term W_S² w_i V_i Φ_c, and W_S Φ_I = w.
        let table = table_var.map_or(0.0, |tab| {
            let node = t.i[j] as usize;
            let phi = tab.phi(ctx.irr.nodes.begin[node], ctx.irr.nodes.end[node]);
            w * w * strata_sum(&|c| q[c] * tv_sum[c] / count[c]) / phi
        });
        // A shared pair of one point and one shading row has no R_d to miss: its only noise
        // is the point's estimates', which their spread measures, so no floor.
        // A diffuse pair small enough for the exact bound (TripletSettings::exact_bound) has a
        // floor of its own: its e_j is tighter, so the same share of it guards less.
        let sigma = match t.via[j] {
            Via::Shared => sd.max(shared_floor * t.e[j]),
            Via::Lights if t.i[j] == NO_NODE && exact_bounded(t.l[j], t.s[j]) => sd.max(diffuse_floor * t.e[j]),
            Via::Lights | Via::SharedDeep(_) | Via::SharedExact => sd.max(floor * t.e[j]),
        };
        t.var[j] = sigma * sigma + table;
    }
    let cut = &mut px.cut;
    if pass == Pass::Final {
        // The cut stays as it is; its sums are made anew from the fresh estimates.
        (cut.lum, cut.var) = cut_sums(cut, t);
        return;
    }
    // Into the cut, in triplet order; the running sums gain the children (the heap stage
    // took the popped parents out).
    for &j in &round.new {
        let j = j as usize;
        if !(t.bound[j] > 0.0) {
            continue; // U_j = 0: contributes nothing, dropped
        }
        cut.lum += luminance_f64(t.est[j]);
        if t.exact[j] {
            for c in 0..3 {
                cut.exact_sum[c] += t.est[j][c];
            }
            if let Some(h) = px.halves.get(j) {
                for q in 0..2 {
                    cut.exact_halves[q] += h.d[q];
                }
            }
            cut.exact_count += 1; // summed: it has left the heap for good
        } else {
            cut.var += t.var[j];
            cut.heap
                .push(CutEntry::new(t.e[j], t.l[j], t.i[j], t.stream(j), t.kind[j], j as u32));
        }
    }
    // The stopping test. The running sums only say when to look: a stop is accepted only on
    // sums made anew from the cut, which are also made every `RESUM_ROUNDS` rounds so the
    // running ones never drift far (a parent's variance can be 1e14 times the final one).
    if cut.done {
        return;
    }
    cut.since_exact += 1;
    let stop = &ctx.stop;
    if cut.heap.is_empty() || stop.passes(cut.lum, cut.var) || cut.var < 0.0 || cut.since_exact >= RESUM_ROUNDS {
        let (lum, var) = cut_sums(cut, t);
        cut.lum = lum;
        cut.var = var;
        cut.since_exact = 0;
        if cut.heap.is_empty() || stop.passes(lum, var) {
            cut.done = true;
        }
    }
}

/// Fills `round.point_terms` ([`PointTerms`](crate::tables::round::PointTerms)) for the
/// round's translucent rows that carry a value to weigh (`H ≠ 0`, or a deep pair's every
/// row): the point's position and kernel area, then `R_d(|x_i − x_s|)` with the near-field
/// kernel (R_d integrated over the point's own area within two spacings of it,
/// physics::dipole, as the reference sums it), then a sampled shared row's `w_i V_i(R_d)`
/// when the table variance is on. The same values the sums in [`run`] would make row by
/// row, made in passes so that the points' cache misses overlap (docs/tuning.md, "Kept: the
/// same draws for less work").
fn point_terms(ctx: &RoundContext<'_>, tile: &Tile, t: &TripletTable, round: &mut RoundTable) {
    let pts = &ctx.irr.points;
    let RoundTable {
        rows,
        ranges,
        new,
        point_terms: terms,
        ..
    } = round;
    let (rows, ranges, new) = (&*rows, &*ranges, &*new);
    let n = rows.len();
    terms.at.clear();
    terms.at.resize(n, (glam::Vec3::ZERO, 0.0));
    terms.rd.clear();
    terms.rd.resize(n, [0.0; 3]);
    terms.tv.clear();
    terms.tv.resize(n, 0.0);
    // The triplets with rows to weigh: translucent ones (a dipole), each with its live rows.
    let triplets = || {
        new.iter().zip(ranges.iter()).filter_map(|(&j, &(b, e))| {
            let j = j as usize;
            if t.i[j] == NO_NODE || b == e {
                return None;
            }
            let d = ctx.dipole(t.object[j])?;
            let deep = matches!(t.via[j], Via::SharedDeep(_));
            let live = move |r: &usize| deep || rows.value[*r].h != [0.0; 3];
            Some((j, d, (b as usize..e as usize).filter(live)))
        })
    };
    // The table's rows of a point are loaded here too (and dropped), so that the variance
    // pass below finds them in the cache.
    let table = ctx.shared.filter(|_| ctx.settings.table_variance);
    for (j, _, live) in triplets() {
        let shared = table.filter(|_| t.via[j] == Via::Shared);
        for r in live {
            let i = rows.value[r].i as usize;
            terms.at[r] = (pts.position(i), pts.kernel_area[i]);
            if let Some(tab) = shared {
                std::hint::black_box(tab.m[i][0] + tab.m[i][5]);
            }
        }
    }
    for (_, d, live) in triplets() {
        for r in live {
            let (xi, area) = terms.at[r];
            let r2 = xi.distance_squared(tile.shading.position(rows.s[r] as usize));
            terms.rd[r] = d.rd_point(r2, area);
        }
    }
    let Some(tab) = table else {
        return;
    };
    let floor = ctx.settings.table_floor;
    for (j, _, live) in triplets() {
        if t.via[j] != Via::Shared {
            continue;
        }
        for r in live {
            let i = rows.value[r].i;
            terms.tv[r] = tab.weight(i) * tab.table_variance(i, terms.rd[r], floor);
        }
    }
}

/// A pixel's luminance and variance summed anew from its cut, in heap order.
#[must_use]
pub fn cut_sums(cut: &PixelCut, triplets: &TripletTable) -> (f64, f64) {
    let mut lum = luminance_f64(cut.exact_sum);
    let mut var = 0.0;
    for entry in cut.heap.iter() {
        let j = entry.id as usize;
        lum += luminance_f64(triplets.est[j]);
        var += triplets.var[j];
    }
    (lum, var)
}

/// Rounds between sums made anew from a pixel's cut. Not measured: 8 keeps the running sums
/// from drifting (each resum costs one pass over the cut, so a pixel of cut C pays at most
/// C/8 per round for it).
pub const RESUM_ROUNDS: u32 = 8;
