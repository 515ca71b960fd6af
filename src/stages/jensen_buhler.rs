//! Stage `jensen_buhler`: the hierarchical baseline of docs/design.md §3 (Jensen & Buhler 2002,
//! "A Rapid Hierarchical Rendering Technique for Translucent Materials", SIGGRAPH 2002, §4).
//! Every translucent shading point `x_s` sums its object's irradiance tree top-down: a node
//! whose box does not contain `x_s` and whose solid angle seen from `x_s` is small,
//! `A_node / d² < max_error` with `d` the distance to the node's representative position,
//! contributes `R_d(d) · Σ_{i ∈ node} A_i E_i`; any other node is opened, and a node of at most
//! [`BUCKET`] points that is opened is summed point by point (JB's leaf voxels of up to 8
//! points, here cut from the binary tree). The sum is the §1 integrand
//! `F_t(η, cos θ_o)/π Σ_i A_i R_d(|x_i − x_s|) E_i` with the per-VPL F_t inside E_i (pbrt-v2
//! puts 1 − F_dr there instead, a different quantity). Diffuse, emitter and background points
//! are shaded exactly as in the reference (the shared per-pixel sum of `stages::shade`).
//!
//! A node stores (JB 2002 §4.2) its total area `A = Σ A_i`, the area-weighted average
//! irradiance (kept premultiplied, as `Σ A_i E_i`, the only form the sum reads) and its
//! representative position: the mean of its points weighted by `A_i lum(E_i)` (all points of
//! an object have the same area, so this is JB's irradiance-luminance weighting); a node with
//! no light at all falls back to the area-weighted centroid (its contribution is 0 anyway).
//!
//! Determinism: node values are f64 sums in a fixed bottom-up order, each shading point's
//! traversal order is fixed, and terms are summed in blocks in that order, so the image does
//! not depend on the thread count. With `max_error` so small that no node passes the test, every
//! point is summed exactly and the image equals the reference up to the f64 summation order.
//!
//! Reads: the irradiance trees (points in tree order), E_i per irradiance row (stage `gather`
//! or stage `lightcut`, original order), the shading table, VPLs and the BVH (diffuse points), the world (max_error,
//! materials). Writes: the film's pixel values; returns the shadow rays and a report.

use arrayvec::ArrayVec;
use serde::Serialize;

use crate::kernels::subsurface::{LANES, rd_weighted_sum};
use crate::physics::{Dipole, luminance_f64};
use crate::scene::World;
use crate::stages::lightcut::DiffuseCuts;
use crate::stages::shade::{Work, shade_pixels};
use crate::tables::bvh::Bvh;
use crate::tables::film::{Film, Window};
use crate::tables::shading::ShadingTable;
use crate::tables::tree::IrradianceTrees;
use crate::tables::vpl::VplTable;

/// An opened node of at most this many points is summed point by point instead of descending
/// further (the binary tree's leaves hold one point each).
pub const BUCKET: u32 = 16;

/// Terms (representatives or points) gathered before one blocked R_d sum.
const BATCH: usize = 4 * LANES;

/// Traversal stack depth: the median-split trees over fewer than 2³¹ points are at most 31
/// levels deep, and a depth-first stack holds at most one sibling per level plus one.
const STACK: usize = 64;

/// Figures of the hierarchy, for `--stats`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct JensenBuhlerReport {
    pub max_error: f64,
    pub bucket: u32,
    pub tree_nodes: usize,
    /// Translucent shading points whose object has irradiance points (each one traversal).
    pub traversals: u64,
    pub nodes_visited: u64,
    /// Nodes whose representative stood for their points.
    pub nodes_approximated: u64,
    /// Irradiance points summed one by one.
    pub points_summed: u64,
    /// `(nodes_approximated + points_summed) / traversals`: R_d terms per shading point.
    pub mean_terms: f64,
    /// Figures of the per-point light cuts that gave E_i (stage `lightcut`); absent when E_i
    /// came from the exact gather. Filled in by the frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lightcut: Option<crate::stages::lightcut::LightcutReport>,
}

/// What a traversal reads of every node it visits, packed into one cache line (the columns of
/// the tree's `NodeTable` are eleven separate arrays; a visit touches all of them).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
struct Node {
    min: [f32; 3],
    max: [f32; 3],
    /// Representative position.
    rep: [f32; 3],
    /// `A_node / max_error`: the node is used when this is below `d²`.
    threshold: f32,
    /// The near-field kernel's area of the node's points (one per object): the area it gives a
    /// used node (which is never within its near field unless `max_error` is above 1/4).
    point_area: f32,
    begin: u32,
    end: u32,
    /// Right child (`u32::MAX` for a leaf: the bits of `tree::NodeId::NONE`); the left child
    /// is the next node (pre-order).
    right: u32,
}

/// The hierarchy for one frame: node records (indexed like the tree's nodes), their
/// `Σ A_i E_i` (read only when a node is used), and the points' `A_i E_i` in tree order.
struct Hierarchy<'a> {
    trees: &'a IrradianceTrees,
    nodes: Vec<Node>,
    /// `Σ A_i E_i` per node.
    ae: Vec<[f64; 3]>,
    /// Per point (tree order): `A_i E_i` per channel.
    point_ae: [Vec<f64>; 3],
}

impl<'a> Hierarchy<'a> {
    fn new(trees: &'a IrradianceTrees, e: &[[f64; 3]], max_error: f64) -> Self {
        let pts = &trees.points;
        let point_ae: [Vec<f64>; 3] = std::array::from_fn(|c| {
            (0..pts.len())
                .map(|j| f64::from(pts.area[j]) * e[trees.order[j] as usize][c])
                .collect()
        });
        let nodes = &trees.nodes;
        let len = nodes.len();
        // Bottom-up (children have larger ids than their parent): Σ A E, Σ w p and Σ A p in f64.
        let mut ae = vec![[0.0f64; 3]; len];
        let mut wsum = vec![0.0f64; len];
        let mut wp = vec![[0.0f64; 3]; len];
        let mut ap = vec![[0.0f64; 3]; len];
        for n in (0..len).rev() {
            if let Some((l, r)) = nodes.children(n as u32) {
                debug_assert_eq!(l as usize, n + 1, "pre-order: the left child follows its parent");
                let (l, r) = (l as usize, r as usize);
                for c in 0..3 {
                    ae[n][c] = ae[l][c] + ae[r][c];
                    wp[n][c] = wp[l][c] + wp[r][c];
                    ap[n][c] = ap[l][c] + ap[r][c];
                }
                wsum[n] = wsum[l] + wsum[r];
            } else {
                let j = nodes.begin[n] as usize;
                let p = [pts.x[j], pts.y[j], pts.z[j]].map(f64::from);
                let a = f64::from(pts.area[j]);
                ae[n] = std::array::from_fn(|c| point_ae[c][j]);
                wsum[n] = luminance_f64(ae[n]);
                wp[n] = p.map(|v| wsum[n] * v);
                ap[n] = p.map(|v| a * v);
            }
        }
        let records = (0..len)
            .map(|n| {
                let (min, max) = (nodes.box_min(n as u32), nodes.box_max(n as u32));
                let (w, p) = if wsum[n] > 0.0 {
                    (wsum[n], wp[n])
                } else {
                    (nodes.weight[n], ap[n])
                };
                Node {
                    min,
                    max,
                    // The mean of points inside the box, clamped into it against rounding.
                    rep: std::array::from_fn(|k| ((p[k] / w) as f32).clamp(min[k], max[k])),
                    // f64 quotient, then f32: a tiny max_error gives +inf, which no d² exceeds.
                    threshold: (nodes.weight[n] / max_error) as f32,
                    point_area: nodes.kernel_area[n],
                    begin: nodes.begin[n],
                    end: nodes.end[n],
                    right: nodes.right[n].to_bits(),
                }
            })
            .collect();
        Self {
            trees,
            nodes: records,
            ae,
            point_ae,
        }
    }

    /// `Σ_i A_i R_d(|x_i − x_s|) E_i` over the tree under `root`, hierarchically. Used
    /// representatives are batched for one blocked R_d sum; opened buckets that follow each
    /// other in the point table (siblings, mostly) are merged into one run and summed straight
    /// from the point columns.
    fn sum(&self, root: u32, xs: [f32; 3], dipole: &Dipole, work: &mut Work) -> [f64; 3] {
        let pts = &self.trees.points;
        let mut batch = Batch::default();
        let mut acc = [0.0f64; 3];
        // The pending run of exactly summed points, `[run_begin, run_end)`.
        let (mut run_begin, mut run_end) = (0usize, 0usize);
        let sum_run = |b: usize, e: usize, acc: &mut [f64; 3]| {
            let w = [
                &self.point_ae[0][b..e],
                &self.point_ae[1][b..e],
                &self.point_ae[2][b..e],
            ];
            let s = rd_weighted_sum(
                dipole,
                xs,
                &pts.x[b..e],
                &pts.y[b..e],
                &pts.z[b..e],
                &pts.kernel_area[b..e],
                w,
            );
            for c in 0..3 {
                acc[c] += s[c];
            }
        };
        let mut stack: ArrayVec<u32, STACK> = ArrayVec::new();
        stack.push(root);
        work.traversals += 1;
        while let Some(n) = stack.pop() {
            work.visited += 1;
            let node = &self.nodes[n as usize];
            let inside = (0..3).all(|k| xs[k] >= node.min[k] && xs[k] <= node.max[k]);
            if !inside {
                let (dx, dy, dz) = (node.rep[0] - xs[0], node.rep[1] - xs[1], node.rep[2] - xs[2]);
                if node.threshold < dx * dx + dy * dy + dz * dz {
                    work.approximated += 1;
                    batch.push(node.rep, node.point_area, self.ae[n as usize], dipole, xs, &mut acc);
                    continue;
                }
            }
            let (b, e) = (node.begin as usize, node.end as usize);
            if e - b <= BUCKET as usize {
                work.points += (e - b) as u64;
                if b != run_end {
                    sum_run(run_begin, run_end, &mut acc);
                    run_begin = b;
                }
                run_end = e;
                continue;
            }
            // An inner node (it holds more than BUCKET ≥ 1 points); the left child, the next
            // node, is popped first.
            debug_assert!(stack.len() + 2 <= STACK);
            stack.push(node.right);
            stack.push(n + 1);
        }
        sum_run(run_begin, run_end, &mut acc);
        batch.flush(dipole, xs, &mut acc);
        acc
    }
}

/// Terms waiting for one blocked R_d sum, in the order they were pushed.
struct Batch {
    len: usize,
    x: [f32; BATCH],
    y: [f32; BATCH],
    z: [f32; BATCH],
    area: [f32; BATCH],
    w: [[f64; BATCH]; 3],
}

impl Default for Batch {
    fn default() -> Self {
        Self {
            len: 0,
            x: [0.0; BATCH],
            y: [0.0; BATCH],
            z: [0.0; BATCH],
            area: [0.0; BATCH],
            w: [[0.0; BATCH]; 3],
        }
    }
}

impl Batch {
    #[inline]
    fn push(&mut self, p: [f32; 3], area: f32, w: [f64; 3], dipole: &Dipole, xs: [f32; 3], acc: &mut [f64; 3]) {
        let k = self.len;
        self.area[k] = area;
        self.x[k] = p[0];
        self.y[k] = p[1];
        self.z[k] = p[2];
        for c in 0..3 {
            self.w[c][k] = w[c];
        }
        self.len += 1;
        if self.len == BATCH {
            self.flush(dipole, xs, acc);
        }
    }

    #[inline]
    fn flush(&mut self, dipole: &Dipole, xs: [f32; 3], acc: &mut [f64; 3]) {
        let n = self.len;
        if n == 0 {
            return;
        }
        let s = rd_weighted_sum(
            dipole,
            xs,
            &self.x[..n],
            &self.y[..n],
            &self.z[..n],
            &self.area[..n],
            [&self.w[0][..n], &self.w[1][..n], &self.w[2][..n]],
        );
        for c in 0..3 {
            acc[c] += s[c];
        }
        self.len = 0;
    }
}

/// Runs the stage over a shading table covering pixels `[first_pixel, ..)` of `film`; `e` is
/// E_i per row of the irradiance table the trees were built from. Diffuse points take their
/// light cut from `diffuse_cuts` (the light-cut variant) or gather every VPL (`None`, the exact
/// variant). Returns the shadow rays traced for diffuse points and the report.
#[allow(clippy::too_many_arguments)]
pub fn run(
    world: &World,
    bvh: &Bvh,
    vpls: &VplTable,
    trees: &IrradianceTrees,
    e: &[[f64; 3]],
    shading: &ShadingTable,
    window: &Window,
    film: &mut Film,
    tick: &(dyn Fn(u64) + Sync),
    diffuse_cuts: Option<&DiffuseCuts<'_>>,
) -> (u64, JensenBuhlerReport) {
    let max_error = world.method.max_error;
    let h = Hierarchy::new(trees, e, max_error);
    let (rays, work) = shade_pixels(
        world,
        bvh,
        vpls,
        shading,
        window,
        film,
        tick,
        diffuse_cuts,
        // No half-set differences: the hierarchy's representatives stand for both halves.
        |o, xs, dipole, work| match trees.roots.get(o as usize).copied().flatten() {
            Some(root) => (h.sum(root, xs, dipole, work), [0.0; 2]),
            None => ([0.0; 3], [0.0; 2]),
        },
    );
    (rays, report(max_error, trees.nodes.len(), work))
}

fn report(max_error: f64, tree_nodes: usize, work: Work) -> JensenBuhlerReport {
    JensenBuhlerReport {
        max_error,
        bucket: BUCKET,
        tree_nodes,
        traversals: work.traversals,
        nodes_visited: work.visited,
        nodes_approximated: work.approximated,
        points_summed: work.points,
        mean_terms: (work.approximated + work.points) as f64 / work.traversals.max(1) as f64,
        lightcut: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::find_preset;
    use crate::tables::irradiance::IrradianceTable;
    use crate::tables::tree::build_irradiance_trees;
    use glam::Vec3;

    /// Three points of one object on the x axis, areas 1, 1, 2, with E (per row) of
    /// luminance 1, 3 and 0.
    fn three() -> (IrradianceTrees, Vec<[f64; 3]>) {
        let mut t = IrradianceTable::default();
        for (x, a) in [(0.0, 1.0), (1.0, 1.0), (4.0, 2.0)] {
            t.push(Vec3::new(x, 0.0, 0.0), Vec3::Y, a, 0);
        }
        t.ranges.push((0, 3));
        (build_irradiance_trees(&t), vec![[1.0; 3], [3.0; 3], [0.0; 3]])
    }

    #[test]
    fn hierarchy_root_holds_totals_and_luminance_weighted_position() {
        let (trees, e) = three();
        let h = Hierarchy::new(&trees, &e, 0.5);
        let root = trees.roots[0].unwrap() as usize;
        // Σ A_i E_i = 1·1 + 1·3 + 2·0 per channel, exactly (small integers).
        assert_eq!(h.ae[root], [4.0; 3]);
        // Weights A_i lum(E_i) = 1, 3, 0: position (0·1 + 1·3 + 4·0)/4 = 0.75, exactly.
        assert_eq!(h.nodes[root].rep, [0.75, 0.0, 0.0]);
        // A = 4, max_error 0.5.
        assert_eq!(h.nodes[root].threshold, 8.0);
        // Every leaf's representative is its point.
        for n in 0..trees.nodes.len() {
            if trees.nodes.is_leaf(n as u32) {
                let j = trees.nodes.begin[n] as usize;
                let p = &trees.points;
                assert_eq!(h.nodes[n].rep, [p.x[j], p.y[j], p.z[j]]);
            }
        }
    }

    #[test]
    fn hierarchy_unlit_node_falls_back_to_area_centroid() {
        let (trees, _) = three();
        let h = Hierarchy::new(&trees, &[[0.0; 3]; 3], 0.5);
        let root = trees.roots[0].unwrap() as usize;
        // (0·1 + 1·1 + 4·2)/4 = 2.25.
        assert_eq!(h.nodes[root].rep, [2.25, 0.0, 0.0]);
        assert_eq!(h.ae[root], [0.0; 3]);
    }

    #[test]
    fn hierarchy_far_point_uses_root_and_near_point_sums_exactly() {
        let (trees, e) = three();
        let d = Dipole::from_preset(find_preset("marble").unwrap(), 1.0).unwrap();
        let root = trees.roots[0].unwrap();
        // Far: d² = 100² + 0.75²-ish ≫ A/max_error = 8: the root is one term.
        let h = Hierarchy::new(&trees, &e, 0.5);
        let xs = [0.75, 100.0, 0.0];
        let mut w = Work::default();
        let got = h.sum(root, xs, &d, &mut w);
        let rd = d.rd(100.0 * 100.0);
        for c in 0..3 {
            assert_eq!(got[c], f64::from(rd[c]) * 4.0);
        }
        assert_eq!((w.visited, w.approximated, w.points), (1, 1, 0));
        // Inside the root's box: opened; 3 ≤ BUCKET points are summed one by one.
        let mut w = Work::default();
        let xs = [2.0, 0.0, 0.0];
        let got = h.sum(root, xs, &d, &mut w);
        // Points of area 1 at distances 2 and 1: inside their near fields (2 spacings), so
        // the near-field kernel is what is summed.
        let want: f64 = [(0.0f32, 1.0), (1.0, 3.0)]
            .iter()
            .map(|&(x, ae)| f64::from(d.rd_point((x - 2.0) * (x - 2.0), 1.0)[0]) * ae)
            .sum();
        assert_eq!((w.visited, w.approximated, w.points), (1, 0, 3));
        // Two nonzero terms summed in one block or one chain: rounding only.
        assert!((got[0] - want).abs() <= 1e-15 * want);
    }
}
