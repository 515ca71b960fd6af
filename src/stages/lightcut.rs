//! Stage `lightcut`: the incident irradiance `E_i = Σ_k Φ_k F_t(η, cos θ_ik) G V` at every
//! irradiance point from a per-point light cut (Walter et al., "Lightcuts: A Scalable
//! Approach to Illumination", SIGGRAPH 2005) instead of the exact sum of stage `gather`; the
//! `jensen-buhler` baseline's "lightcut" irradiance.
//!
//! **The cut.** For one point `x` (unit normal `n`, its object's index η) the cut starts at the
//! roots of the light trees (one per VPL kind, never mixed). A cluster `C` is estimated by its
//! representative VPL `r(C)`: `Ê_C = (Σ_{k∈C} Φ_k) · G(r, x) F_t(η, cos θ_rx) V(r, x)` (Walter's
//! estimate, with the §1 integrand's per-VPL F_t of the representative). Its error bound is
//! the bound on the cluster's contribution in luminance,
//! `U_C = I_C · G^u(C, x) · F_t^u(η, cos^u)`, with `I_C = Σ lum(Φ_k)` the node weight and
//! `G^u`, `cos^u` from `kernels::bounds::point_bound` (the cluster bounds of `kernels::bounds` against the
//! point as a zero-size receiver with a one-normal cone). A leaf is exact (error 0). The
//! clusters with the largest `U_C` are replaced by their children, in steps of up to four
//! whose children's bounds run in one batch of the lane kernel (`Point::cut`), until every
//! `U_C ≤ ε · lum(Ê)`,
//! `Ê` the current total (Walter's relative criterion; ε = `LightcutSettings::error`, 0.02 by
//! default), or the cut holds `max_cut` clusters (1000 by default, the point is then counted
//! in [`LightcutReport::points_at_max_cut`]). A cluster with `U_C = 0` contributes exactly 0
//! (every member's G or F_t is 0) and is dropped from the cut. With ε = 0 every cluster with a
//! nonzero bound is refined to its leaves and `E_i` is the exact sum, reordered.
//!
//! **Representatives** ([`representatives`]): chosen bottom-up as in Walter 2005 §4.1 — a
//! leaf's is its VPL, an inner node takes its left child's with probability `I_l / (I_l + I_r)`
//! and else its right child's, with the uniform number drawn from a fixed key per node id
//! ([`REP_KEY`]), so the choice is a function of the tree alone and the marginal probability of
//! VPL k is `lum(Φ_k) / I_C`. One child of a refined cluster then shares its parent's
//! representative, whose `G F_t V` is reused: one shadow ray per new representative with
//! `G F_t > 0`.
//!
//! **Determinism.** Each point's cut is sequential (heap ties broken by node id) and `E_i` is
//! summed in f64 over the final cut in the order its clusters entered it; points run in
//! parallel with rayon and are collected in row order, so the table does not depend on the
//! thread count.
//!
//! Reads: the light trees (VPLs in tree order, node boxes, cones, weights, RGB sums), the
//! irradiance points, the BVH, the world (η per object, clamp). Writes: one RGB column of E_i
//! per irradiance row (original order, f64 sums, stored f64, as stage `gather` writes it), the
//! shadow-ray count, and a report.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rayon::prelude::*;
use serde::Serialize;

use arrayvec::ArrayVec;

use crate::kernels::gather::shadow_ray;
use crate::kernels::geometry::geometry_term;
use crate::kernels::point_cut::{Receiver, SPLITS_PER_STEP, bound_children, root_bounds, step_splits};
use crate::physics::{fresnel_transmittance, luminance_f64};
use crate::rng::{Rng, hash_key};
use crate::scene::{MaterialKind, World};
use crate::tables::bvh::Bvh;
use crate::tables::irradiance::IrradianceTable;
use crate::tables::tree::LightTrees;
use crate::tables::vpl::VplKind;

/// Default largest cut per irradiance point (Walter et al. 2005 cap their cuts at 1000).
pub const DEFAULT_MAX_CUT: u32 = 1000;

/// Key of the per-node uniform numbers that pick representatives ([`representatives`]).
pub const REP_KEY: u64 = 0x6c69_6768_7463_7574; // "lightcut"

/// How the cuts are refined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightcutSettings {
    /// Relative error ε of Walter's criterion: refine while some cluster's bound exceeds
    /// `ε · lum(Ê)`. 0 refines every cluster with a nonzero bound to its leaves.
    pub error: f64,
    /// Largest cut per point (≥ 1).
    pub max_cut: u32,
}

impl Default for LightcutSettings {
    fn default() -> Self {
        Self {
            error: 0.02,
            max_cut: DEFAULT_MAX_CUT,
        }
    }
}

/// Figures of the light cuts, for `--stats` (the `lightcut` block of `jensen_buhler`).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LightcutReport {
    pub error: f64,
    pub max_cut: u32,
    /// Irradiance points cut.
    pub points: u64,
    /// Mean number of clusters in a point's final cut (clusters of bound 0 not counted).
    pub mean_cut: f64,
    /// Largest final cut.
    pub largest_cut: u32,
    /// Points whose refinement stopped at `max_cut` with the criterion still unmet.
    pub points_at_max_cut: u64,
    /// Shadow rays traced (one per representative with `G F_t > 0`).
    pub shadow_rays: u64,
    /// Cluster bounds evaluated.
    pub bounds: u64,
}

/// The representative VPL (a row of `lights.vpls`, tree order) of every light-tree node
/// (module docs): bottom-up, a leaf's own VPL, an inner node's left or right child's with
/// probability proportional to the children's weights, drawn from `(REP_KEY, node id)`.
#[must_use]
pub fn representatives(lights: &LightTrees) -> Vec<u32> {
    let nodes = &lights.nodes;
    let mut rep = vec![0u32; nodes.len()];
    // Pre-order: children have larger ids than their parent.
    for n in (0..nodes.len()).rev() {
        rep[n] = match nodes.children(n as u32) {
            None => nodes.begin[n],
            Some((l, r)) => {
                let (wl, wr) = (nodes.weight[l as usize], nodes.weight[r as usize]);
                let u = Rng::from_key(hash_key(&[REP_KEY, n as u64])).next_f64();
                let total = wl + wr;
                // Both weights 0 (all-black VPLs): the left one; its estimate is 0 anyway.
                if !(total > 0.0) || u * total < wl {
                    rep[l as usize]
                } else {
                    rep[r as usize]
                }
            }
        };
    }
    rep
}

/// One cluster of a point's cut.
#[derive(Debug, Clone, Copy)]
struct Cluster {
    node: u32,
    kind: VplKind,
    /// `G F_t V` of the node's representative at the point.
    f: f64,
    /// `lum(Σ Φ_k) · f`: the cluster's estimate in luminance.
    lum: f64,
    /// Still in the cut (refined clusters stay in the list, dead).
    live: bool,
}

/// Per-task scratch, reused from point to point.
#[derive(Default)]
struct Scratch {
    cut: Vec<Cluster>,
    /// `(U_C bits, Reverse(node), index into cut)`: the largest bound first, then the smallest
    /// node id. `U_C ≥ 0` is finite, so its bits order like the value.
    heap: BinaryHeap<(u64, Reverse<u32>, u32)>,
}

/// What one point's cut gives.
#[derive(Debug, Clone, Copy, Default)]
struct PointCut {
    e: [f64; 3],
    rays: u64,
    bounds: u64,
    size: u32,
    capped: bool,
}

/// The context of one point.
struct Point<'a> {
    lights: &'a LightTrees,
    reps: &'a [u32],
    bvh: &'a Bvh,
    x: glam::Vec3,
    n: glam::Vec3,
    eta: f32,
    c2: f32,
    /// The last shadow ray's occluder, tried first on the next (`Bvh::unoccluded_hinted`).
    hint: std::cell::Cell<u32>,
}

impl Point<'_> {
    /// `G F_t V` of VPL `k` (tree order) at the point; `rays` counts a traced shadow ray.
    fn value(&self, k: u32, rays: &mut u64) -> f64 {
        let v = &self.lights.vpls;
        let k = k as usize;
        let kind = v.kind[k];
        let y = v.position(k);
        let (g, cos_r, w) = geometry_term(kind, y, v.normal(k), v.cos_spot[k], self.x, self.n, self.c2);
        if !(g > 0.0) {
            return 0.0;
        }
        let ft = fresnel_transmittance(self.eta, cos_r);
        if !(ft > 0.0) {
            return 0.0;
        }
        let (o, d, tmax) = shadow_ray(self.bvh, kind, y, v.normal(k), self.x, self.n, w);
        *rays += 1;
        let mut hint = self.hint.get();
        let visible = self.bvh.unoccluded_hinted(o, d, tmax, &mut hint);
        self.hint.set(hint);
        if visible { f64::from(g * ft) } else { 0.0 }
    }

    /// Adds `node` of bound `u` to the cut if `u` is nonzero; `parent` is the refined
    /// cluster's `(representative, f)`, reused when the node shares it.
    fn add(&self, s: &mut Scratch, out: &mut PointCut, kind: VplKind, node: u32, u: f64, parent: Option<(u32, f64)>) {
        out.bounds += 1;
        if u == 0.0 {
            return;
        }
        let rep = self.reps[node as usize];
        let f = match parent {
            Some((r, f)) if r == rep => f,
            _ => self.value(rep, &mut out.rays),
        };
        let nodes = &self.lights.nodes;
        let lum = luminance_f64(nodes.rgb[node as usize]) * f;
        let idx = s.cut.len() as u32;
        s.cut.push(Cluster {
            node,
            kind,
            f,
            lum,
            live: true,
        });
        out.size += 1;
        // A leaf is exact: never refined, so it never enters the heap.
        if !nodes.is_leaf(node) {
            s.heap.push((u.to_bits(), Reverse(node), idx));
        }
    }

    /// The point's cut (module docs), refined in steps: a step pops up to
    /// [`SPLITS_PER_STEP`] clusters whose bound fails the criterion against the total before
    /// the step (fewer while the cut is small, `point_cut::step_splits`, so that a cut under
    /// 16 clusters is strictly greedy), and bounds their children in one batch of the lane
    /// kernel per light kind (`point_cut::bound_children`).
    fn cut(&self, s: &mut Scratch, settings: &LightcutSettings) -> PointCut {
        s.cut.clear();
        s.heap.clear();
        let mut out = PointCut::default();
        let at = Receiver {
            x: self.x,
            n: self.n,
            eta: self.eta,
            c2: self.c2,
        };
        let nodes = &self.lights.nodes;
        root_bounds(self.lights, &at, |kind, root, u| {
            self.add(s, &mut out, kind, root, u, None)
        });
        let mut total: f64 = s.cut.iter().map(|c| c.lum).sum();
        let mut popped = ArrayVec::<(VplKind, u32), SPLITS_PER_STEP>::new();
        let mut parents = ArrayVec::<(u32, f64), SPLITS_PER_STEP>::new();
        loop {
            // Walter's criterion, against the total before the step (rounding of the running
            // total can leave it a hair below 0; the clamp keeps the test meaningful).
            let limit = settings.error * total.max(0.0);
            let Some(&(bits, _, _)) = s.heap.peek() else { break };
            if f64::from_bits(bits) <= limit {
                break;
            }
            // Refining replaces one cluster by at most two.
            if out.size >= settings.max_cut {
                out.capped = true;
                break;
            }
            let want = step_splits(out.size as usize, (settings.max_cut - out.size) as usize);
            popped.clear();
            parents.clear();
            while popped.len() < want {
                match s.heap.peek() {
                    Some(&(bits, _, idx)) if f64::from_bits(bits) > limit => {
                        s.heap.pop();
                        let c = &mut s.cut[idx as usize];
                        c.live = false;
                        out.size -= 1;
                        total -= c.lum;
                        popped.push((c.kind, c.node));
                        parents.push((self.reps[c.node as usize], c.f));
                    }
                    _ => break,
                }
            }
            let before = s.cut.len();
            bound_children(self.lights, &at, &popped, |kind, k, child, u| {
                self.add(s, &mut out, kind, child, u, Some(parents[k]));
            });
            total += s.cut[before..].iter().map(|c| c.lum).sum::<f64>();
        }
        for c in s.cut.iter().filter(|c| c.live) {
            let rgb = nodes.rgb[c.node as usize];
            for (e, v) in out.e.iter_mut().zip(rgb) {
                *e += v * c.f;
            }
        }
        out
    }
}

/// Light cuts at diffuse shading points, for the `jensen-buhler` baseline's diffuse pixels: the
/// cut of an irradiance point with `F_t = 1` (η = 1), so its estimate is of `Σ_k Φ_k G V`, the
/// sum the exact diffuse gather (`kernels::gather::gather_at`) computes, with the same trees,
/// representatives, bounds and criterion as the irradiance points' cuts.
pub struct DiffuseCuts<'a> {
    lights: &'a LightTrees,
    reps: Vec<u32>,
    bvh: &'a Bvh,
    c2: f32,
    settings: LightcutSettings,
}

impl<'a> DiffuseCuts<'a> {
    #[must_use]
    pub fn new(world: &World, bvh: &'a Bvh, lights: &'a LightTrees, settings: LightcutSettings) -> Self {
        Self {
            lights,
            reps: representatives(lights),
            bvh,
            c2: world.vpls.clamp * world.vpls.clamp,
            settings,
        }
    }

    /// `Σ_k Φ_k G V` at the point `x` with unit normal `n` from its light cut, and the shadow
    /// rays it traced.
    #[must_use]
    pub fn at(&self, x: glam::Vec3, n: glam::Vec3) -> ([f64; 3], u64) {
        let p = Point {
            lights: self.lights,
            reps: &self.reps,
            bvh: self.bvh,
            x,
            n,
            eta: 1.0,
            c2: self.c2,
            hint: std::cell::Cell::new(crate::tables::bvh::NO_HINT),
        };
        let cut = SCRATCH.with(|s| p.cut(&mut s.borrow_mut(), &self.settings));
        (cut.e, cut.rays)
    }
}

thread_local! {
    /// [`DiffuseCuts::at`]'s scratch, one per worker thread (its vectors keep their capacity
    /// from point to point).
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// Runs the stage; `tick(n)` is called as points finish (progress display). Returns E_i per
/// irradiance row, the shadow rays and the report.
#[must_use]
pub fn run(
    world: &World,
    bvh: &Bvh,
    lights: &LightTrees,
    irr: &IrradianceTable,
    settings: &LightcutSettings,
    tick: &(dyn Fn(u64) + Sync),
) -> (Vec<[f64; 3]>, u64, LightcutReport) {
    assert!(
        settings.error >= 0.0 && settings.max_cut >= 1,
        "lightcut: settings {settings:?} out of range (error ≥ 0, max_cut ≥ 1)"
    );
    let c2 = world.vpls.clamp * world.vpls.clamp;
    let reps = representatives(lights);
    // Chunks of 64 points: enough per task for rayon, fine enough for the progress bar.
    let cuts: Vec<PointCut> = (0..irr.len())
        .into_par_iter()
        .with_min_len(64)
        .map_init(Scratch::default, |s, i| {
            // Ctrl-C: skip the remaining points; the frame discards the result.
            if crate::interrupt::requested() {
                return PointCut::default();
            }
            let o = irr.object[i] as usize;
            let eta = match &world.materials[world.objects[o].material as usize].kind {
                MaterialKind::Translucent { dipole, .. } => dipole.eta,
                _ => 1.0,
            };
            let p = Point {
                lights,
                reps: &reps,
                bvh,
                x: irr.position(i),
                n: irr.normal(i),
                eta,
                c2,
                hint: std::cell::Cell::new(crate::tables::bvh::NO_HINT),
            };
            let r = p.cut(s, settings);
            tick(1);
            r
        })
        .collect();
    let rays = cuts.iter().map(|c| c.rays).sum();
    let sizes: u64 = cuts.iter().map(|c| u64::from(c.size)).sum();
    let report = LightcutReport {
        error: settings.error,
        max_cut: settings.max_cut,
        points: cuts.len() as u64,
        mean_cut: sizes as f64 / cuts.len().max(1) as f64,
        largest_cut: cuts.iter().map(|c| c.size).max().unwrap_or(0),
        points_at_max_cut: cuts.iter().filter(|c| c.capped).count() as u64,
        shadow_rays: rays,
        bounds: cuts.iter().map(|c| c.bounds).sum(),
    };
    (cuts.into_iter().map(|c| c.e).collect(), rays, report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::tree::build_light_trees;
    use crate::tables::vpl::VplTable;
    use glam::Vec3;

    fn trees(n: usize) -> LightTrees {
        let mut v = VplTable::default();
        let mut r = Rng::new(3, 0, 0);
        for _ in 0..n {
            let p = Vec3::new(r.next_f32(), 2.0 + r.next_f32(), r.next_f32());
            let w = 0.1 + r.next_f32();
            v.push(VplKind::Surface, p, Vec3::NEG_Y, -1.0, [w, 0.5 * w, 2.0 * w]);
        }
        build_light_trees(&v)
    }

    #[test]
    fn representatives_lie_in_their_node_and_one_child_shares_it() {
        let t = trees(37);
        let reps = representatives(&t);
        for n in 0..t.nodes.len() {
            let (b, e) = (t.nodes.begin[n], t.nodes.end[n]);
            assert!((b..e).contains(&reps[n]), "node {n}: rep {} outside {b}..{e}", reps[n]);
            if let Some((l, r)) = t.nodes.children(n as u32) {
                assert!(reps[n] == reps[l as usize] || reps[n] == reps[r as usize]);
            }
        }
        // A function of the tree alone.
        assert_eq!(reps, representatives(&t));
    }

    #[test]
    fn representatives_are_drawn_in_proportion_to_luminance() {
        // Two point VPLs of luminance weights 1 and 3 under one root. The draw is keyed by
        // node id, so each trial moves that root to another id by putting t + 1 black surface
        // VPLs (a tree of 2t + 1 nodes) in front: 2000 independent draws, of which the heavier
        // VPL should win 3/4; 3σ of a binomial(2000, 0.75) fraction is 0.029.
        let mut heavy = 0;
        let trials = 2000;
        for t in 0..trials {
            let mut v = VplTable::default();
            for k in 0..=t {
                v.push(VplKind::Surface, Vec3::new(k as f32, 0.0, 0.0), Vec3::Y, -1.0, [0.0; 3]);
            }
            v.push(VplKind::Point, Vec3::ZERO, Vec3::Y, -1.0, [1.0; 3]);
            v.push(VplKind::Point, Vec3::X, Vec3::Y, -1.0, [3.0; 3]);
            let lt = build_light_trees(&v);
            let root = lt.roots[VplKind::Point as usize].unwrap() as usize;
            let rep = representatives(&lt)[root] as usize;
            heavy += usize::from(lt.vpls.phi[rep][0] == 3.0);
        }
        let frac = heavy as f64 / f64::from(trials);
        assert!((frac - 0.75).abs() < 0.03, "heavier VPL chosen {frac}");
    }
}
