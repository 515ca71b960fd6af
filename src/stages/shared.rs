//! Stage `shared`: the shared irradiance table of the triplet method's shared mode
//! (docs/design.md §2.8), once per frame, in parallel over the irradiance points.
//!
//! **Why.** In its plain form the triplet method estimates the light reaching a translucent
//! object inside every pixel's own (L, I, S) cut: each pixel pays again, through its own
//! triplets, for the irradiance of points its neighbours have already resolved, and the light
//! cluster's bound `I_L G^u(L, I)` is the loosest factor of `e_j`. In the shared mode the
//! light dimension is integrated once per point, for every pixel, and a pixel refines only
//! (I, S) pairs, whose bound is `W_S Φ_I R_d^u`.
//!
//! **One point's estimates.** The point's light cut is refined from the roots of the light
//! trees by its bounds alone — the cluster with the largest `U_C = I_C G^u F_t^u` (as stage
//! `lightcut` bounds it) is split — until it holds `cut` clusters or only leaves, or, with
//! `early`, once it holds `early.min` clusters and its largest unsplit bound is at most
//! `early.share` of their summed bound; so it is a function of the point and the trees. Each
//! estimate `q` then draws one VPL per cluster,
//! `k ∝ lum(Φ_k)` within it, from the point's stream `q`, and sums
//! `(Σ_{k'∈C} lum Φ_k') · Φ_k/lum(Φ_k) · F_t G V` over the cut (a leaf's term is exact and
//! shared by every estimate): a stratified, unbiased estimate of `E_i`. The estimates are
//! independent of each other. Their mean `Ē_i` sets the point's sampling weight
//! `w_i = A_i lum(Ē_i)`: a pair draws `i ∝ w_i` and one estimate `q` at random, and weighs the
//! sample by `A_i Ê_i^(q) / w_i`, so that given the table its mean is `Σ A_i R_d Ē_i`, whose
//! own mean is the exact sum (the weights may depend on the estimates: a point whose
//! estimates are all 0 contributes 0 either way). The spread of the `q` draws carries the
//! estimates' noise into each pair's sample variance; a sample's `lum(A_i Ê_i^(q) / w_i)` is
//! at most the number of estimates.
//!
//! Reads: the round context's light and irradiance trees, BVH, dipoles and clamp, and the
//! settings' `shared_streams` and `shared_cut`. Writes: the [`SharedIrradiance`] table and a
//! report.

use std::sync::OnceLock;

use rayon::prelude::*;
use serde::Serialize;

use crate::kernels::point_cut::{self, Cluster, CutEstimates, Receiver};
use crate::physics::luminance_f64;
use crate::rng::{Rng, domain, hash_key};
use crate::tables::bvh::Bvh;
use crate::tables::shared::SharedIrradiance;
use crate::tables::tree::{IrradianceTrees, LightTrees};

/// What the stage needs of the frame.
pub struct Inputs<'a> {
    pub seed: u64,
    pub lights: &'a LightTrees,
    pub irr: &'a IrradianceTrees,
    pub bvh: &'a Bvh,
    /// η per object (1 for objects that are not translucent: they have no points).
    pub eta: &'a [f32],
    pub c2: f32,
    /// Estimates per point (≥ 1).
    pub streams: u32,
    /// Clusters per point's cut (≥ 1).
    pub cut: u32,
    /// Where a point's cut may stop before `cut` clusters (`TripletSettings::shared_cut_min`).
    pub early: Option<point_cut::EarlyStop>,
    /// Clusters of the first deep level (0: none; `SharedIrradiance::deep_ladder`).
    pub deep_cut: u32,
}

/// Figures of the stage, for `--stats`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SharedReport {
    pub points: u64,
    pub streams: u32,
    pub cut: u32,
    pub mean_cut: f64,
    pub shadow_rays: u64,
    /// Clusters of each deep level.
    pub deep_cuts: Vec<u32>,
    /// Per deep level, the points whose deep estimate some pixel needed (filled in after the
    /// frame).
    pub deep_points: Vec<u64>,
    /// Points whose exact `E_i` some pixel needed (filled in after the frame).
    pub exact_points: u64,
}

/// Runs the stage.
#[must_use]
pub fn run(inp: &Inputs<'_>) -> (SharedIrradiance, SharedReport) {
    let pts = &inp.irr.points;
    let n = pts.len();
    let s = inp.streams.max(1);
    let per_point: Vec<CutEstimates> = (0..n as u32)
        .into_par_iter()
        .map_init(Vec::new, |scratch, i| estimate_point(inp, i, s, scratch))
        .collect();
    let mut h = Vec::with_capacity(n * s as usize);
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0f64);
    let mut point_chroma = Vec::with_capacity(n);
    let mut report = SharedReport {
        points: n as u64,
        streams: s,
        cut: inp.cut,
        deep_cuts: SharedIrradiance::deep_ladder(inp.deep_cut, inp.lights.vpls.len()),
        ..SharedReport::default()
    };
    let mut cut_total = 0u64;
    let mut m = Vec::with_capacity(n);
    for (i, p) in per_point.iter().enumerate() {
        let area = inp.irr.prefix[i + 1] - inp.irr.prefix[i];
        let mean: [f64; 3] = std::array::from_fn(|c| p.e.iter().map(|e| e[c]).sum::<f64>() / f64::from(s));
        let lum_mean = luminance_f64(mean);
        let w = area * lum_mean;
        let w = if w.is_finite() && w > 0.0 { w } else { 0.0 };
        for q in 0..s as usize {
            let v: [f32; 3] = if w > 0.0 {
                p.e[q].map(|c| (area * c / w) as f32)
            } else {
                [0.0; 3]
            };
            h.push(v.map(|c| if c.is_finite() { c } else { 0.0 }));
        }
        prefix.push(prefix[i] + w);
        // The bound of one estimate's variance, on h's scale, over the streams' mean.
        let scale = if w > 0.0 {
            (area / w) * (area / w) / f64::from(s)
        } else {
            0.0
        };
        m.push(p.m.map(|v| v * scale).map(|v| if v.is_finite() { v } else { f64::MAX }));
        point_chroma.push(if lum_mean > 0.0 {
            mean.map(|c| (c / lum_mean) as f32)
        } else {
            [1.0; 3]
        });
        cut_total += u64::from(p.size);
        report.shadow_rays += p.rays;
    }
    report.mean_cut = cut_total as f64 / n.max(1) as f64;
    // Node colours bottom-up: children have larger ids than their parent.
    let nodes = &inp.irr.nodes;
    let mut chroma = vec![[0.0f32; 3]; nodes.len()];
    for node in (0..nodes.len()).rev() {
        chroma[node] = match nodes.children(node as u32) {
            None => point_chroma[nodes.begin[node] as usize],
            Some((l, r)) => {
                let (a, b) = (chroma[l as usize], chroma[r as usize]);
                [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])]
            }
        };
    }
    let table = SharedIrradiance {
        streams: s,
        h,
        prefix,
        m,
        chroma,
        deep: SharedIrradiance::empty_deep_levels(report.deep_cuts.len()),
        deep_cuts: report.deep_cuts.clone(),
        exact: (0..n).map(|_| OnceLock::new()).collect(),
    };
    (table, report)
}

/// The estimates of point `i` (module docs).
fn estimate_point(inp: &Inputs<'_>, i: u32, s: u32, cut: &mut Vec<Cluster>) -> CutEstimates {
    let eta = inp.eta[inp.irr.points.object[i as usize] as usize];
    let at = Receiver::irradiance_point(inp.irr, i, eta, inp.c2);
    point_cut::refine_until(inp.lights, &at, inp.cut, inp.early, cut);
    let mut rngs: Vec<Rng> = (0..s)
        .map(|q| {
            Rng::from_key(hash_key(&[
                inp.seed,
                domain::SHARED_IRRADIANCE,
                u64::from(i),
                u64::from(q),
            ]))
        })
        .collect();
    point_cut::estimate(inp.lights, inp.bvh, &at, cut, &mut rngs)
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::kernels::gather::gather_at;
    use crate::tables::irradiance::IrradianceTable;
    use crate::tables::tree::{build_irradiance_trees, build_light_trees};

    /// 300 surface VPLs on a ceiling at y = 2 facing down, 40 points on the floor facing up,
    /// and a square occluder at y = 1 that shadows part of the floor from part of the ceiling.
    fn scene(streams: u32, cut: u32) -> (SharedIrradiance, LightTrees, IrradianceTrees, Bvh) {
        let v = point_cut::ceiling_vpls(5, |_, w| [w, 0.7 * w, 0.4 * w]);
        let mut pts = IrradianceTable::default();
        for k in 0..40 {
            let p = Vec3::new(-1.9 + 0.1 * k as f32, 0.0, 0.05 * (k % 7) as f32);
            pts.push(p, Vec3::Y, 0.01, 0);
        }
        pts.ranges = vec![(0, 40), (40, 40)]; // object 0 holds the points, object 1 the occluder
        let bvh = Bvh::build(&point_cut::occluder_square(1), 6.0);
        let lights = build_light_trees(&v);
        let irr = build_irradiance_trees(&pts);
        let eta = [1.3f32, 1.0];
        let inputs = Inputs {
            seed: 9,
            lights: &lights,
            irr: &irr,
            bvh: &bvh,
            eta: &eta,
            c2: 1e-4,
            streams,
            cut,
            early: None,
            deep_cut: 256,
        };
        let (table, report) = run(&inputs);
        table.validate(irr.points.len(), irr.nodes.len()).unwrap();
        assert_eq!(report.points, 40);
        (table, lights, irr, bvh)
    }

    /// The exact gather at point `iu` (η = 1.3, the scene's clamp), as stage `gather` makes it.
    fn exact_at(lights: &LightTrees, irr: &IrradianceTrees, bvh: &Bvh, iu: usize) -> crate::kernels::gather::Gathered {
        gather_at(
            &lights.vpls,
            bvh,
            irr.points.position(iu),
            irr.points.normal(iu),
            Some(1.3),
            1e-4,
        )
    }

    /// `E_i^(q) = h_q w_i / A_i`, RGB.
    fn estimate(t: &SharedIrradiance, irr: &IrradianceTrees, i: u32, q: u32) -> [f64; 3] {
        let area = irr.prefix[i as usize + 1] - irr.prefix[i as usize];
        t.h(i, q).map(|c| f64::from(c) * t.weight(i) / area)
    }

    #[test]
    fn estimates_average_to_the_exact_irradiance_and_a_whole_cut_is_exact() {
        // Unbiased: over 256 independent estimates of a 16-cluster cut, each point's mean is
        // within 4 standard errors of the exact gather (40 points: a fault of a wrong 1/p or a
        // dropped cluster moves the mean by far more than 4 SE, while 40 honest points all pass
        // with probability ~0.997). Shadowed, half-shadowed and lit points are all among them.
        let (t, lights, irr, bvh) = scene(256, 16);
        let mut shadowed = 0;
        for i in 0..40u32 {
            let iu = i as usize;
            let exact = exact_at(&lights, &irr, &bvh, iu);
            let e = luminance_f64(exact.sum);
            let lums: Vec<f64> = (0..256).map(|q| luminance_f64(estimate(&t, &irr, i, q))).collect();
            let mean = lums.iter().sum::<f64>() / 256.0;
            let var = lums.iter().map(|l| (l - mean) * (l - mean)).sum::<f64>() / 255.0;
            let se = (var / 256.0).sqrt();
            assert!(
                (mean - e).abs() <= 4.0 * se + 1e-9 * e,
                "point {i}: mean of the estimates {mean:.6e} against exact {e:.6e} (SE {se:.2e})"
            );
            if var > 0.0 {
                shadowed += 1;
            }
        }
        assert!(
            shadowed > 5,
            "only {shadowed} points have noisy estimates: the occluder is not exercised"
        );
        // A cut as large as the light tree holds only leaves: every estimate is the exact sum.
        let (t, lights, irr, bvh) = scene(2, 1000);
        for i in 0..40u32 {
            let iu = i as usize;
            let exact = exact_at(&lights, &irr, &bvh, iu);
            for q in 0..2 {
                let got = estimate(&t, &irr, i, q);
                for c in 0..3 {
                    // f32 storage of h and the f64 sum in another order: 1e-6 relative.
                    assert!(
                        (got[c] - exact.sum[c]).abs() <= 1e-6 * exact.sum[c].abs() + 1e-12,
                        "point {i} estimate {q} channel {c}: {} against exact {}",
                        got[c],
                        exact.sum[c]
                    );
                }
            }
        }
    }

    #[test]
    fn weights_follow_the_mean_estimate_and_nodes_carry_its_colour() {
        let (t, _, irr, _) = scene(4, 16);
        for i in 0..40u32 {
            let area = irr.prefix[i as usize + 1] - irr.prefix[i as usize];
            let mean: [f64; 3] = std::array::from_fn(|c| (0..4).map(|q| f64::from(t.h(i, q)[c])).sum::<f64>() / 4.0);
            // w_i = A_i lum(Ē_i), so the mean of h = A_i Ē_i / w_i has luminance 1 (or is 0).
            let l = luminance_f64(mean);
            assert!(
                (t.weight(i) == 0.0 && l == 0.0) || (l - 1.0).abs() < 1e-5,
                "point {i}: weight {} area {area}, lum of mean h {l}",
                t.weight(i)
            );
        }
        // The light is reddish (1, 0.7, 0.4): every node's red share is above 1.
        assert!(
            t.chroma.iter().all(|c| c[0] > 1.0 && c[2] < 1.0),
            "{:?}",
            &t.chroma[..3]
        );
    }
}
