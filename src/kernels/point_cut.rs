//! The irradiance of one point from a light cut made for it alone (docs/design.md §2.8): the
//! cut is refined from the light trees' roots by the point bound `U_C = I_C G^u F_t^u` (as
//! stage `lightcut` bounds it) until it holds `size` clusters or only leaves, so it is a
//! function of the point and the trees. An estimate then draws one VPL per cluster,
//! `k ∝ lum(Φ_k)` within it, and sums `I_C · Φ_k/lum(Φ_k) · F_t G V` over the cut; a leaf's
//! term is exact and common to every estimate. This is a stratified, unbiased estimate of
//! `E_i`, and estimates made from independent streams are independent.
//!
//! **A bound on the estimate's variance.** The term of an inner cluster C has luminance
//! `I_C F_t G V ∈ [0, U_C]` and channel c at most `U_C χ_{C,c}` (χ the light trees' per-node
//! colour, `max Φ_c / lum Φ` over the cluster). So for any weights `R` (the `R_d` of the rows
//! an estimate is used for), `Σ_c L_c R_c T_c` lies in `[0, U_C a_C · R]` with
//! `a_C = L ⊙ χ_C`, L the luminance weights, and by Popoviciu's inequality its variance is at
//! most `(U_C a_C · R)² / 4`. The clusters are drawn independently, so one estimate's
//! `lum(R ⊙ Ê)` has variance at most `Rᵀ M R / 4` with `M = Σ_C U_C² a_C a_Cᵀ` over the
//! inner clusters: a bound from the trees' geometry alone, never from the samples, so it can
//! be trusted where a few estimates that happen to agree cannot.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use glam::Vec3;

use arrayvec::ArrayVec;

use crate::kernels::bounds::{LANES, ft_bound, point_bound, point_bounds_batch};
use crate::kernels::gather::shadow_ray;
use crate::kernels::geometry::geometry_term;
use crate::physics::{LUMINANCE_F64, fresnel_transmittance};
use crate::rng::{Rng, domain, hash_key};
use crate::tables::bvh::{Bvh, NO_HINT};
use crate::tables::shared::DeepEstimate;
use crate::tables::tree::{IrradianceTrees, LightTrees, VplRecord, sample_in_range};
use crate::tables::vpl::VplKind;

/// The point a cut is made for.
#[derive(Debug, Clone, Copy)]
pub struct Receiver {
    pub x: Vec3,
    pub n: Vec3,
    /// η of the point's object (the `F_t` of its surface).
    pub eta: f32,
    pub c2: f32,
}

impl Receiver {
    /// Irradiance point `i` (tree order) of `irr`, on an object of index `eta`.
    #[must_use]
    pub fn irradiance_point(irr: &IrradianceTrees, i: u32, eta: f32, c2: f32) -> Self {
        let iu = i as usize;
        Self {
            x: irr.points.position(iu),
            n: irr.points.normal(iu),
            eta,
            c2,
        }
    }
}

/// One cluster of a point's cut.
#[derive(Debug, Clone, Copy)]
pub struct Cluster {
    node: u32,
    kind: VplKind,
    /// `U_C`, the bound of the cluster's term.
    u: f64,
    live: bool,
}

/// The estimates a cut gave.
#[derive(Debug, Clone, Default)]
pub struct CutEstimates {
    /// One RGB estimate of `E_i` per stream.
    pub e: Vec<[f64; 3]>,
    /// `M = Σ_C U_C² a_C a_Cᵀ` over the inner clusters (module docs), as
    /// `[m00, m11, m22, m01, m02, m12]`: `Rᵀ M R / 4` bounds the variance of one estimate's
    /// `lum(R ⊙ Ê)`.
    pub m: [f64; 6],
    /// Clusters in the cut.
    pub size: u32,
    pub rays: u64,
}

/// Clusters split together in one step of [`refine`]: their children's bounds are one batch
/// of the lane kernel (`kernels::bounds::point_bounds_batch`, two children per split).
pub const SPLITS_PER_STEP: usize = LANES / 2;

/// Clusters in the cut per split of a step of [`refine`]: a step splits at most one cluster
/// per 8 in the cut, so a cut under 16 is strictly greedy and steps of [`SPLITS_PER_STEP`]
/// start at 32 clusters.
const STEP_CUT_PER_SPLIT: usize = 8;

/// Splits the next step of a point's cut makes, for a cut of `live` clusters that may grow by
/// at most `room`: up to [`SPLITS_PER_STEP`], and at most one per [`STEP_CUT_PER_SPLIT`]
/// clusters, so a small cut is refined one split at a time, strictly greedy (a step's pops
/// would be a large part of it: a 4-cluster cut would be the root's four grandchildren,
/// whatever their bounds). Shared by [`refine`] and stage `lightcut`.
#[must_use]
pub fn step_splits(live: usize, room: usize) -> usize {
    room.min(SPLITS_PER_STEP).min((live / STEP_CUT_PER_SPLIT).max(1))
}

/// `U_C = I_C G^u F_t^u` of light node `node` at `at` from its `G^u` and receiver-cosine
/// bound; 0 (the cluster gives nothing) unless that is a finite positive number.
#[must_use]
pub fn cluster_bound(lights: &LightTrees, at: &Receiver, node: u32, g: f32, cos_recv: f32) -> f64 {
    let u = lights.nodes.weight[node as usize] * f64::from(g) * f64::from(ft_bound(at.eta, cos_recv));
    // A NaN or negative bound cannot come from finite node data; treat it as "no light".
    if u.is_finite() && u > 0.0 { u } else { 0.0 }
}

/// `U_C` of the root of each light kind at `at`, in the kinds' order.
pub fn root_bounds(lights: &LightTrees, at: &Receiver, mut visit: impl FnMut(VplKind, u32, f64)) {
    for kind in VplKind::ALL {
        if let Some(root) = lights.roots[kind as usize] {
            let b = point_bound(kind, &lights.nodes, root, at.x.to_array(), at.n.to_array(), at.c2);
            visit(kind, root, cluster_bound(lights, at, root, b.g, b.cos_recv));
        }
    }
}

/// Bounds the two children of every popped inner cluster `(kind, node)` at `at` in lanes: one
/// batch of `point_bounds_batch` per light kind, in the kinds' order and, within a kind, in
/// pop order. Calls `visit(kind, k, child, U)` for the left child, then the right, of
/// `popped[k]`.
pub fn bound_children(
    lights: &LightTrees,
    at: &Receiver,
    popped: &[(VplKind, u32)],
    mut visit: impl FnMut(VplKind, usize, u32, f64),
) {
    assert!(popped.len() <= SPLITS_PER_STEP, "bound_children: {} pops", popped.len());
    let nodes = &lights.nodes;
    let (mut ids, mut from) = ([0u32; LANES], [0usize; LANES]);
    let (mut g, mut cos) = ([0.0f32; LANES], [0.0f32; LANES]);
    for kind in VplKind::ALL {
        let mut m = 0;
        for (k, &(c_kind, node)) in popped.iter().enumerate() {
            if c_kind == kind {
                let (l, r) = nodes.children(node).expect("only inner nodes are split");
                (ids[m], ids[m + 1]) = (l, r);
                (from[m], from[m + 1]) = (k, k);
                m += 2;
            }
        }
        if m == 0 {
            continue;
        }
        let xn = (at.x.to_array(), at.n.to_array());
        point_bounds_batch(kind, nodes, &ids[..m], xn, at.c2, &mut g[..m], &mut cos[..m]);
        for q in 0..m {
            visit(kind, from[q], ids[q], cluster_bound(lights, at, ids[q], g[q], cos[q]));
        }
    }
}

/// Refines the cut of `size` clusters for `at` into `cut` (module docs).
///
/// Each step pops the [`SPLITS_PER_STEP`] clusters of largest `U_C` (or as many as the cut
/// still needs, or fewer while the cut is small: [`STEP_CUT_PER_SPLIT`]) and splits them
/// together, so the bounds of their children run in lanes, at 0.4–0.55 of the scalar kernel's
/// time per bound (`cargo bench --bench bounds`, the `point` rows). The cut is greedy in
/// steps, not cluster by cluster, so it can differ from the strictly greedy cut where a child
/// outranks a cluster popped in the same step; like that one, it is a function of the point
/// and the trees alone.
pub fn refine(lights: &LightTrees, at: &Receiver, size: u32, cut: &mut Vec<Cluster>) {
    refine_until(lights, at, size, None, cut);
}

/// Where a point's cut may stop before its size (the shared table's cuts,
/// `TripletSettings::shared_cut_min`): once it holds `min` clusters and the largest bound left
/// to split is at most `share` of the sum of its clusters' bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EarlyStop {
    pub min: u32,
    pub share: f64,
}

/// [`refine`], stopped early where `early` allows. The test reads only the bounds, so the cut
/// is still a function of the point and the trees alone.
pub fn refine_until(lights: &LightTrees, at: &Receiver, size: u32, early: Option<EarlyStop>, cut: &mut Vec<Cluster>) {
    let nodes = &lights.nodes;
    cut.clear();
    // (U bits, smallest node first on ties, index into `cut`).
    let mut heap: BinaryHeap<(u64, Reverse<u32>, u32)> = BinaryHeap::new();
    // Clusters in the cut (a split removes one and adds up to two).
    let mut live = 0u32;
    // Σ U_C over the live clusters (kept for the early stop).
    let mut sum_u = 0.0f64;
    let add =
        |cut: &mut Vec<Cluster>, heap: &mut BinaryHeap<_>, kind, node: u32, u: f64, live: &mut u32, sum_u: &mut f64| {
            if u == 0.0 {
                return; // every member's G or F_t is 0: the cluster gives exactly nothing
            }
            *sum_u += u;
            let idx = cut.len() as u32;
            cut.push(Cluster {
                node,
                kind,
                u,
                live: true,
            });
            *live += 1;
            if !nodes.is_leaf(node) {
                heap.push((u.to_bits(), Reverse(node), idx));
            }
        };
    root_bounds(lights, at, |kind, root, u| {
        add(cut, &mut heap, kind, root, u, &mut live, &mut sum_u)
    });
    let target = size.max(1);
    let mut popped = ArrayVec::<(VplKind, u32), SPLITS_PER_STEP>::new();
    while live < target {
        if let Some(stop) = early {
            let top = heap.peek().map_or(0.0, |c| f64::from_bits(c.0));
            if live >= stop.min && top <= stop.share * sum_u {
                break;
            }
        }
        // A split adds at most one cluster, so `target − live` splits cannot overshoot.
        let want = step_splits(live as usize, (target - live) as usize);
        popped.clear();
        while popped.len() < want {
            let Some((_, _, idx)) = heap.pop() else { break };
            let c = &mut cut[idx as usize];
            c.live = false;
            live -= 1;
            sum_u -= c.u;
            popped.push((c.kind, c.node));
        }
        if popped.is_empty() {
            break;
        }
        bound_children(lights, at, &popped, |kind, _, child, u| {
            add(cut, &mut heap, kind, child, u, &mut live, &mut sum_u);
        });
    }
}

/// What [`estimate`]'s first pass reads of a live cluster for its last.
#[derive(Debug, Clone, Copy)]
struct LiveCluster {
    /// `lum Φ_C`, the cluster's weight.
    lum: f64,
    /// The cluster is one VPL (summed, not sampled).
    leaf: bool,
    chroma: [f32; 3],
    /// `U_C`.
    u: f64,
}

/// The estimates of `E` at `at` over `cut` (made by [`refine`]), one per stream of `rngs`.
///
/// In three passes over the cut's live clusters: their ranges, weights and draws (a leaf's one
/// VPL, an inner cluster's one VPL per stream, each stream's draws in cluster order), then the
/// drawn VPLs' records (`LightTrees::records`), then the values and shadow rays, summed in
/// cluster order. Each cluster's node, prefix and VPL is a cache miss at paper scale; a pass
/// that only loads lets the misses of many clusters overlap, where a cluster at a time waited
/// on each in turn (docs/tuning.md). The draws, rays and sums are those of one pass, bit for
/// bit.
#[must_use]
pub fn estimate(lights: &LightTrees, bvh: &Bvh, at: &Receiver, cut: &[Cluster], rngs: &mut [Rng]) -> CutEstimates {
    let nodes = &lights.nodes;
    let (x, nrm) = (at.x, at.n);
    let mut clusters: Vec<LiveCluster> = Vec::with_capacity(cut.len());
    let mut draws: Vec<u32> = Vec::with_capacity(cut.len() * rngs.len());
    for c in cut.iter().filter(|c| c.live) {
        let (b, end) = (nodes.begin[c.node as usize], nodes.end[c.node as usize]);
        let lum_c = lights.prefix[end as usize] - lights.prefix[b as usize];
        let leaf = end - b == 1;
        if leaf {
            draws.push(b);
        } else {
            draws.extend(
                rngs.iter_mut()
                    .map(|rng| sample_in_range(&lights.prefix, b, end, rng.next_f64())),
            );
        }
        clusters.push(LiveCluster {
            lum: lum_c,
            leaf,
            chroma: lights.chroma[c.node as usize],
            u: c.u,
        });
    }
    let records: Vec<VplRecord> = draws.iter().map(|&k| lights.records[k as usize]).collect();
    let mut hint = NO_HINT;
    let mut rays = 0u64;
    // G F_t V of a VPL at the point, times Φ_k / lum(Φ_k).
    let mut value = |r: &VplRecord, rays: &mut u64| -> [f64; 3] {
        let (g, cos_r, w) = geometry_term(r.kind, r.y, r.n, r.cos_spot, x, nrm, at.c2);
        let gf = f64::from(g) * f64::from(fresnel_transmittance(at.eta, cos_r));
        let Some(unit) = r.unit_colour().filter(|_| gf > 0.0) else {
            return [0.0; 3];
        };
        let (o, d, tmax) = shadow_ray(bvh, r.kind, r.y, r.n, x, nrm, w);
        *rays += 1;
        if bvh.unoccluded_hinted(o, d, tmax, &mut hint) {
            unit.map(|c| f64::from(c) * gf)
        } else {
            [0.0; 3]
        }
    };
    let mut e = vec![[0.0f64; 3]; rngs.len()];
    let mut m = [0.0f64; 6];
    let mut next = records.iter();
    for &LiveCluster {
        lum: lum_c,
        leaf,
        chroma,
        u,
    } in &clusters
    {
        if leaf {
            let f = value(next.next().expect("one draw per leaf"), &mut rays);
            for eq in &mut e {
                for ch in 0..3 {
                    eq[ch] += lum_c * f[ch];
                }
            }
            continue;
        }
        for eq in e.iter_mut() {
            let f = value(next.next().expect("one draw per stream"), &mut rays);
            for ch in 0..3 {
                eq[ch] += lum_c * f[ch];
            }
        }
        let a: [f64; 3] = std::array::from_fn(|ch| u * LUMINANCE_F64[ch] * f64::from(chroma[ch]));
        m[0] += a[0] * a[0];
        m[1] += a[1] * a[1];
        m[2] += a[2] * a[2];
        m[3] += a[0] * a[1];
        m[4] += a[0] * a[2];
        m[5] += a[1] * a[2];
    }
    let size = clusters.len() as u32;
    CutEstimates { e, m, size, rays }
}

/// The deep estimate of level `level` of point `i` (docs/design.md §2.8): one estimate over a
/// cut of `size` clusters, from its own stream, with the bound on its variance. Made for the
/// points of the leaf pairs that the level before leaves too uncertain, by the first pixel
/// that needs it.
#[allow(clippy::too_many_arguments)]
#[must_use]
pub fn deep_estimate(
    seed: u64,
    lights: &LightTrees,
    irr: &IrradianceTrees,
    bvh: &Bvh,
    eta: f32,
    c2: f32,
    i: u32,
    size: u32,
    level: u8,
) -> (DeepEstimate, u64) {
    let at = Receiver::irradiance_point(irr, i, eta, c2);
    let mut cut = Vec::new();
    refine(lights, &at, size, &mut cut);
    let mut rng = [Rng::from_key(hash_key(&[
        seed,
        domain::SHARED_DEEP,
        u64::from(i),
        u64::from(level),
    ]))];
    let est = estimate(lights, bvh, &at, &cut, &mut rng);
    (DeepEstimate { e: est.e[0], m: est.m }, est.rays)
}

/// 300 surface VPLs on a ceiling at y = 2 facing down, at positions and powers drawn from
/// `Rng::new(seed, 0, 0)`, VPL `k` of power `phi(k, w)` for a drawn `w` in [0.1, 1.1) (the unit
/// tests of this kernel and of stage `shared`).
#[cfg(test)]
pub(crate) fn ceiling_vpls(seed: u64, phi: impl Fn(usize, f32) -> [f32; 3]) -> crate::tables::vpl::VplTable {
    let mut r = Rng::new(seed, 0, 0);
    let mut v = crate::tables::vpl::VplTable::default();
    for k in 0..300 {
        let p = Vec3::new(4.0 * r.next_f32() - 2.0, 2.0, 4.0 * r.next_f32() - 2.0);
        let w = 0.1 + r.next_f32();
        v.push(VplKind::Surface, p, Vec3::NEG_Y, -1.0, phi(k, w));
    }
    v
}

/// A square occluder at y = 1 over x ∈ [−1, 0.5], z ∈ [−1, 1], as two triangles of object
/// `object`: between a ceiling of VPLs at y = 2 and points on the floor it shadows part of the
/// floor from part of the ceiling (the unit tests of this kernel and of stage `shared`).
#[cfg(test)]
pub(crate) fn occluder_square(object: u32) -> crate::tables::triangles::TriangleTable {
    let mut tris = crate::tables::triangles::TriangleTable::default();
    let (a, b, c, d) = (
        Vec3::new(-1.0, 1.0, -1.0),
        Vec3::new(0.5, 1.0, -1.0),
        Vec3::new(0.5, 1.0, 1.0),
        Vec3::new(-1.0, 1.0, 1.0),
    );
    tris.push(a, b, c, object);
    tris.push(a, c, d, object);
    tris
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::gather::gather_at;
    use crate::physics::luminance_f64;
    use crate::tables::shared::quadratic_form;
    use crate::tables::tree::build_light_trees;

    /// 300 surface VPLs of two colours on a ceiling at y = 2 facing down, and a square occluder
    /// at y = 1 that shadows part of the floor from part of the ceiling.
    fn scene() -> (LightTrees, Bvh) {
        let v = ceiling_vpls(11, |k, w| {
            if k % 3 == 0 {
                [0.3 * w, 0.5 * w, w]
            } else {
                [w, 0.7 * w, 0.4 * w]
            }
        });
        (build_light_trees(&v), Bvh::build(&occluder_square(0), 6.0))
    }

    fn floor_point(k: usize) -> Receiver {
        Receiver {
            x: Vec3::new(-1.9 + 0.1 * k as f32, 0.0, 0.05 * (k % 7) as f32),
            n: Vec3::Y,
            eta: 1.3,
            c2: 1e-4,
        }
    }

    fn estimates(lights: &LightTrees, bvh: &Bvh, at: &Receiver, size: u32, streams: u64) -> CutEstimates {
        let mut cut = Vec::new();
        refine(lights, at, size, &mut cut);
        let mut rngs: Vec<Rng> = (0..streams).map(|q| Rng::from_key(hash_key(&[3, q]))).collect();
        estimate(lights, bvh, at, &cut, &mut rngs)
    }

    #[test]
    fn variance_bound_covers_the_spread_of_independent_estimates() {
        // 40 floor points (lit, shadowed and half-shadowed), a 16-cluster cut, 400 independent
        // estimates each; the weights R of a grey, a red-scattering (skin-like) and a blue
        // material. The sample variance of 400 draws has a relative standard error of about
        // sqrt(2/399) ≈ 7% for light tails: 1.3× the bound is 4 such errors. A bound that left
        // out a cluster, its colour or the square of U_C falls below the spread at the
        // half-shadowed points.
        // Cuts of 16 clusters are refined one split at a time; cuts of 48 in steps of several
        // splits (`refine`): the bound must hold for both.
        let (lights, bvh) = scene();
        let mut tight = 0;
        for (k, size) in (0..40).flat_map(|k| [(k, 16), (k, 48)]) {
            let at = floor_point(k);
            let est = estimates(&lights, &bvh, &at, size, 400);
            assert_eq!(est.size, size);
            for r in [[1.0, 1.0, 1.0], [1.0, 0.3, 0.05], [0.05, 0.3, 1.0]] {
                let y: Vec<f64> = est
                    .e
                    .iter()
                    .map(|e| luminance_f64(std::array::from_fn(|c| r[c] * e[c])))
                    .collect();
                let mean = y.iter().sum::<f64>() / y.len() as f64;
                let var = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (y.len() - 1) as f64;
                let bound = quadratic_form(&est.m, r) / 4.0;
                assert!(
                    var <= 1.3 * bound,
                    "point {k}, {size} clusters, R {r:?}: spread {var:.3e} above the bound {bound:.3e}"
                );
                if var > 0.1 * bound {
                    tight += 1;
                }
            }
        }
        // Measured: the bound is 5.0–∞ times the spread (∞ at fully lit or fully shadowed points).
        assert!(
            tight > 0,
            "the bound is never within 10× of the spread: the test shows nothing"
        );
    }

    /// The strictly greedy cut (one split at a time, scalar bounds): the nodes of its live
    /// clusters, sorted.
    fn greedy_nodes(lights: &LightTrees, at: &Receiver, size: u32) -> Vec<u32> {
        let nodes = &lights.nodes;
        let u = |kind, node: u32| {
            let b = point_bound(kind, nodes, node, at.x.to_array(), at.n.to_array(), at.c2);
            let u = nodes.weight[node as usize] * f64::from(b.g) * f64::from(ft_bound(at.eta, b.cos_recv));
            if u.is_finite() && u > 0.0 { u } else { 0.0 }
        };
        let mut live: Vec<(VplKind, u32, f64)> = VplKind::ALL
            .iter()
            .filter_map(|&k| lights.roots[k as usize].map(|r| (k, r, u(k, r))))
            .filter(|c| c.2 > 0.0)
            .collect();
        while (live.len() as u32) < size {
            // The inner cluster of largest bound, the smallest node on ties.
            let Some(p) = (0..live.len())
                .filter(|&c| !nodes.is_leaf(live[c].1))
                .max_by(|&a, &b| live[a].2.total_cmp(&live[b].2).then(live[b].1.cmp(&live[a].1)))
            else {
                break;
            };
            let (kind, node, _) = live.swap_remove(p);
            let (l, r) = nodes.children(node).unwrap();
            live.extend([l, r].into_iter().map(|c| (kind, c, u(kind, c))).filter(|c| c.2 > 0.0));
        }
        let mut v: Vec<u32> = live.iter().map(|c| c.1).collect();
        v.sort_unstable();
        v
    }

    #[test]
    fn stepped_cuts_partition_the_lights_and_small_ones_are_greedy() {
        // Every cut's live clusters are disjoint, hold the asked-for number of clusters (or
        // every leaf), and with the dropped clusters (bound 0) cover every VPL once; below 16
        // clusters the cut is the strictly greedy one.
        let (lights, _) = scene();
        let nodes = &lights.nodes;
        // Floor points, and the same points tilted 80° toward +x, which have part of the
        // ceiling behind them (clusters of bound 0, dropped).
        let tilted = |k| Receiver {
            n: Vec3::new(1.0, 0.18, 0.0).normalize(),
            ..floor_point(k)
        };
        let mut dropped = 0;
        for (k, at) in (0..20).flat_map(|k| [(k, floor_point(k)), (k, tilted(k))]) {
            for size in [1, 2, 3, 5, 8, 15, 16, 17, 40, 64, 200, 299, 300, 1000] {
                let mut cut = Vec::new();
                refine(&lights, &at, size, &mut cut);
                let mut live: Vec<(u32, u32)> = cut
                    .iter()
                    .filter(|c| c.live)
                    .map(|c| (nodes.begin[c.node as usize], nodes.end[c.node as usize]))
                    .collect();
                live.sort_unstable();
                assert!(
                    live.windows(2).all(|w| w[0].1 <= w[1].0),
                    "point {k}, size {size}: overlapping clusters"
                );
                let leaves = live.iter().all(|&(b, e)| e - b == 1);
                assert!(
                    live.len() as u32 == size || (leaves && (live.len() as u32) < size),
                    "point {k}, size {size}: {} clusters",
                    live.len()
                );
                // A VPL outside every live cluster was in a dropped one (bound 0), so it must
                // give the point nothing: no light is lost between the steps.
                let v = &lights.vpls;
                for q in 0..v.len() as u32 {
                    if live.iter().any(|&(b, e)| (b..e).contains(&q)) {
                        continue;
                    }
                    dropped += 1;
                    let qu = q as usize;
                    let (g, cos_r, _) = geometry_term(
                        v.kind[qu],
                        v.position(qu),
                        v.normal(qu),
                        v.cos_spot[qu],
                        at.x,
                        at.n,
                        at.c2,
                    );
                    let f = g * fresnel_transmittance(at.eta, cos_r);
                    assert!(f == 0.0, "point {k}, size {size}: VPL {q} (G F_t {f}) is in no cluster");
                }
                if size < 16 {
                    let mut got: Vec<u32> = cut.iter().filter(|c| c.live).map(|c| c.node).collect();
                    got.sort_unstable();
                    assert_eq!(got, greedy_nodes(&lights, &at, size), "point {k}, size {size}");
                }
            }
        }
        assert!(dropped > 0, "no cluster was dropped: the coverage check shows nothing");
    }

    #[test]
    fn a_cut_of_leaves_is_exact_and_has_no_variance() {
        let (lights, bvh) = scene();
        for k in [0, 13, 27] {
            let at = floor_point(k);
            let est = estimates(&lights, &bvh, &at, 1000, 2);
            assert_eq!(est.m, [0.0; 6], "point {k}: only leaves, yet a variance bound");
            let exact = gather_at(&lights.vpls, &bvh, at.x, at.n, Some(at.eta), at.c2);
            for e in &est.e {
                for c in 0..3 {
                    // The same terms, as `I_k · f32(Φ_k/lum Φ_k) · G F_t` against the gather's
                    // `G F_t · Φ_k`: a few f32 roundings per term, 1e-6 relative.
                    assert!(
                        (e[c] - exact.sum[c]).abs() <= 1e-6 * exact.sum[c].abs() + 1e-15,
                        "point {k} channel {c}: {} against exact {}",
                        e[c],
                        exact.sum[c]
                    );
                }
            }
        }
    }

    /// The live clusters of a cut: (node, U_C, is a leaf).
    fn live(lights: &LightTrees, cut: &[Cluster]) -> Vec<(u32, f64, bool)> {
        cut.iter()
            .filter(|c| c.live)
            .map(|c| (c.node, c.u, lights.nodes.is_leaf(c.node)))
            .collect()
    }

    #[test]
    fn early_stopped_cuts_meet_their_test_and_stay_unbiased() {
        let (lights, bvh) = scene();
        let (size, early) = (48, EarlyStop { min: 12, share: 0.1 });
        let mut stopped = 0;
        for k in 0..40 {
            let at = floor_point(k);
            let (mut full, mut same, mut cut) = (Vec::new(), Vec::new(), Vec::new());
            refine(&lights, &at, size, &mut full);
            // No early stop, or one that cannot come before the size: the cut of `refine`.
            refine_until(&lights, &at, size, Some(EarlyStop { min: size, share: 1.0 }), &mut same);
            assert_eq!(live(&lights, &same), live(&lights, &full), "point {k}");
            refine_until(&lights, &at, size, Some(early), &mut cut);
            let (got, all) = (live(&lights, &cut), live(&lights, &full));
            assert!(
                got.len() >= early.min as usize && got.len() <= all.len(),
                "point {k}: {} clusters",
                got.len()
            );
            if got.len() < all.len() {
                stopped += 1;
                // Stopped early: the largest bound left to split is within its share of the
                // sum (1e-9: the stage keeps the sum running over adds and removals).
                let sum: f64 = got.iter().map(|c| c.1).sum();
                let top = got.iter().filter(|c| !c.2).map(|c| c.1).fold(0.0, f64::max);
                assert!(top <= early.share * sum * (1.0 + 1e-9), "point {k}: top {top} of {sum}");
                // The same refinement, stopped sooner: every cluster of the full cut lies
                // inside one of the early cut's.
                let nodes = &lights.nodes;
                for c in &all {
                    let (b, e) = (nodes.begin[c.0 as usize], nodes.end[c.0 as usize]);
                    assert!(
                        got.iter()
                            .any(|g| nodes.begin[g.0 as usize] <= b && e <= nodes.end[g.0 as usize]),
                        "point {k}: cluster {} of the full cut is in none of the early cut's",
                        c.0
                    );
                }
            }
            // Unbiased over any cut the test picks: the mean of 400 estimates against the
            // exact gather, within 5 standard errors of the mean (the bound `Rᵀ M R / 4` of one
            // estimate's variance, over 400) plus f32 rounding (1e-6).
            let mut rngs: Vec<Rng> = (0..400).map(|q| Rng::from_key(hash_key(&[5, k as u64, q]))).collect();
            let est = estimate(&lights, &bvh, &at, &cut, &mut rngs);
            let exact = gather_at(&lights.vpls, &bvh, at.x, at.n, Some(at.eta), at.c2);
            let y = |e: [f64; 3]| luminance_f64(e);
            let mean = est.e.iter().map(|e| y(*e)).sum::<f64>() / 400.0;
            let sd = (quadratic_form(&est.m, [1.0; 3]) / 4.0 / 400.0).sqrt();
            let want = y(exact.sum);
            assert!(
                (mean - want).abs() <= 5.0 * sd + 1e-6 * want,
                "point {k}: mean {mean} against exact {want} (sd {sd})"
            );
        }
        // The scene's points stop at different sizes: some must stop early for the test to
        // say anything.
        assert!(stopped >= 5, "only {stopped} of 40 points stopped early");
    }
}
