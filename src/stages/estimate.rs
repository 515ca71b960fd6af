//! Stage `estimate`: `Î_j` and `σ̂_j²` of the round's new triplets from their samples, then
//! each pixel's sums and its stopping test (DESIGN.md §2.3–2.4).
//!
//! `f = R_d(|x_i − x_s|) · H(k, i)` for a translucent sample and `ρ/π · Φ_k/lum(Φ_k) · G · V`
//! for a diffuse one; `Î_j = A_j W_j I_j · mean(f)`; `σ̂_j = max(sample std of the mean,
//! sigma_floor · e_j)` — never the sample variance alone, which lets a pixel whose few samples
//! all missed stop black. Exactly summed triplets have σ = 0. A pixel's `Î_p` and `Σ σ̂_j²`
//! are kept running (children added here, popped parents taken out by `heap`) only to say
//! when to look; they are summed anew from the cut every `RESUM_ROUNDS` rounds and before a
//! stop is accepted, which is when `z_{(1+α)/2} sqrt(Σ σ̂_j²) ≤ max(ε Î_p, floor)` or the heap
//! is empty.
//!
//! Reads: the samples, the round's (k, i, H) values, the diffuse visibility, the trees.
//! Writes: the triplets' `est` and `var`, the pixels' cuts.

use rayon::prelude::*;

use crate::kernels::geometry::geometry_term;
use crate::physics::{luminance_f64, per_unit_luminance};
use crate::scene::{MaterialKind, World};
use crate::tables::cache::SampleValue;
use crate::tables::tree::{IrradianceTrees, LightTrees};
use crate::tables::triplet::{CutEntry, NO_NODE, Pass, PixelCut, SampleTable, Tile, TripletSettings, TripletTable};

/// The stopping rule's constants.
#[derive(Debug, Clone, Copy)]
pub struct StopRule {
    /// `z_{(1+α)/2}`.
    pub z: f64,
    pub epsilon: f64,
    /// Absolute floor of the interval half-width (dark pixels).
    pub floor: f64,
}

/// Runs the stage.
#[allow(clippy::too_many_arguments)]
pub fn run(
    world: &World,
    settings: &TripletSettings,
    lights: &LightTrees,
    irr: &IrradianceTrees,
    tile: &mut Tile,
    new: &[u32],
    samples: &SampleTable,
    values: &[SampleValue],
    diffuse_vis: &[u8],
    c2: f32,
    stop: &StopRule,
    pass: Pass,
) {
    let tile_ref = &*tile;
    let t = &tile_ref.triplets;
    let v = &lights.vpls;
    let results: Vec<([f64; 3], f64)> = new
        .par_iter()
        .enumerate()
        .with_min_len(64)
        .map(|(q, &j)| {
            let j = j as usize;
            let (b, e) = samples.ranges[q];
            if b == e {
                return ([0.0; 3], 0.0);
            }
            let dipole = match (t.i[j] != NO_NODE)
                .then(|| &world.materials[world.objects[t.object[j] as usize].material as usize].kind)
            {
                Some(MaterialKind::Translucent { dipole, .. }) => Some(dipole),
                _ => None,
            };
            let mut sum = [0.0f64; 3];
            let mut lum_sum = 0.0f64;
            let mut lum_sq = 0.0f64;
            for r in b as usize..e as usize {
                let row = samples.s[r] as usize;
                // f in f64: R_d · H scales as 1/length⁴ and left f32 range (∞) for a scene
                // 1e-10 units across (found by tests/stress.rs); each factor is f32-safe.
                let f: [f64; 3] = match (samples.value[r], dipole) {
                    (v, Some(d)) if v != u32::MAX => {
                        let val = values[v as usize];
                        let xi = irr.points.position(val.i as usize);
                        let r2 = xi.distance_squared(tile_ref.shading.position(row));
                        let rd = d.rd_point(r2, irr.points.area[val.i as usize]);
                        std::array::from_fn(|c| f64::from(rd[c]) * f64::from(val.h[c]))
                    }
                    _ => {
                        let ray = samples.ray[r];
                        if ray == u32::MAX || diffuse_vis[ray as usize] == 0 {
                            [0.0; 3]
                        } else {
                            let k = samples.k[r] as usize;
                            let MaterialKind::Diffuse { albedo } =
                                world.materials[tile_ref.shading.material[row] as usize].kind
                            else {
                                continue;
                            };
                            let x = tile_ref.shading.position(row);
                            let n = tile_ref.shading.normal(row);
                            let (g, _, _) =
                                geometry_term(v.kind[k], v.position(k), v.normal(k), v.cos_spot[k], x, n, c2);
                            // Φ/lum Φ in f64 (finite for a subnormal Φ, where g / lum Φ
                            // overflowed), then ρ/π · G.
                            let w = per_unit_luminance(v.phi[k]).unwrap_or([0.0; 3]);
                            let s = g / std::f32::consts::PI;
                            std::array::from_fn(|c| f64::from(albedo[c] * (w[c] * s)))
                        }
                    }
                };
                let fw = if t.exact[j] { samples.exact_weight[r] } else { 1.0 };
                for c in 0..3 {
                    sum[c] += fw * f[c];
                }
                let l = luminance_f64(f);
                lum_sum += l;
                lum_sq += l * l;
            }
            if t.exact[j] {
                return (sum, 0.0);
            }
            let n = f64::from(e - b);
            let w = t.weight[j];
            let mean = sum.map(|s| w * s / n);
            let var_f = if n > 1.0 {
                ((lum_sq - lum_sum * lum_sum / n) / (n - 1.0)).max(0.0)
            } else {
                0.0
            };
            let sd = w * (var_f / n).sqrt();
            let sigma = sd.max(settings.sigma_floor * t.e[j]);
            (mean, sigma * sigma)
        })
        .collect();
    for (&j, (est, var)) in new.iter().zip(results) {
        let j = j as usize;
        tile.triplets.est[j] = est;
        tile.triplets.var[j] = var;
    }
    if pass == Pass::Final {
        // The cut stays as it is; its sums are made anew from the fresh estimates.
        let triplets = &tile.triplets;
        tile.cuts.par_iter_mut().for_each(|cut| {
            let (lum, var) = cut_sums(cut, triplets);
            cut.lum = lum;
            cut.var = var;
        });
        return;
    }
    // Into the cuts, in triplet order; the running sums gain the children (the heap stage
    // took the popped parents out).
    for &j in new {
        let (j, t) = (j as usize, &tile.triplets);
        let cut = &mut tile.cuts[t.pixel[j] as usize];
        if !(t.bound[j] > 0.0) {
            tile.triplets.release(j as u32); // U_j = 0: contributes nothing, dropped
            continue;
        }
        cut.lum += luminance_f64(t.est[j]);
        if t.exact[j] {
            for c in 0..3 {
                cut.exact_sum[c] += t.est[j][c];
            }
            cut.exact_count += 1;
            tile.triplets.release(j as u32); // summed: it has left the heap for good
        } else {
            cut.var += t.var[j];
            cut.heap
                .push(CutEntry::new(t.e[j], t.l[j], t.i[j], t.stream(j), t.kind[j], j as u32));
        }
    }
    // The stopping test. The running sums only say when to look: a stop is accepted only on
    // sums made anew from the cut, which are also made every `RESUM_ROUNDS` rounds so the
    // running ones never drift far (a parent's variance can be 1e14 times the final one).
    let triplets = &tile.triplets;
    tile.cuts.par_iter_mut().for_each(|cut| {
        if cut.done {
            return;
        }
        cut.since_exact += 1;
        let passes = |lum: f64, var: f64| stop.z * var.max(0.0).sqrt() <= (stop.epsilon * lum).max(stop.floor);
        if cut.heap.is_empty() || passes(cut.lum, cut.var) || cut.var < 0.0 || cut.since_exact >= RESUM_ROUNDS {
            let (lum, var) = cut_sums(cut, triplets);
            cut.lum = lum;
            cut.var = var;
            cut.since_exact = 0;
            if cut.heap.is_empty() || passes(lum, var) {
                cut.done = true;
            }
        }
    });
}

/// A pixel's luminance and variance summed anew from its cut, in heap order.
fn cut_sums(cut: &PixelCut, triplets: &TripletTable) -> (f64, f64) {
    let mut lum = luminance_f64(cut.exact_sum);
    let mut var = 0.0;
    for entry in cut.heap.iter() {
        let j = entry.id as usize;
        lum += luminance_f64(triplets.est[j]);
        var += triplets.var[j];
    }
    (lum, var)
}

/// Rounds between sums made anew from a pixel's cut.
pub const RESUM_ROUNDS: u32 = 8;
