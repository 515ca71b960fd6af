//! Stage `jensen_buhler`: the hierarchical baseline of DESIGN.md §3 (Jensen & Buhler 2002,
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
//! Reads: the irradiance trees (points in tree order), E_i per irradiance row (stage `gather`,
//! original order), the shading table, VPLs and the BVH (diffuse points), the world (max_error,
//! materials). Writes: the film's pixel values; returns the shadow rays and a report.

use arrayvec::ArrayVec;
use serde::Serialize;

use crate::kernels::subsurface::{LANES, rd_weighted_sum};
use crate::physics::{Dipole, luminance_f64};
use crate::scene::World;
use crate::stages::shade::{Work, shade_pixels};
use crate::tables::bvh::Bvh;
use crate::tables::film::{Film, Window};
use crate::tables::shading::ShadingTable;
use crate::tables::tree::IrradianceTrees;
use crate::tables::vpl::VplTable;

/// An opened node of at most this many points is summed point by point instead of descending
/// further (the binary tree's leaves hold one point each).
pub const BUCKET: u32 = 8;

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
}

/// Node columns of the hierarchy for one frame (indexed like the tree's nodes), and the points'
/// `A_i E_i` in tree order.
struct Hierarchy<'a> {
    trees: &'a IrradianceTrees,
    /// Representative position.
    px: Vec<f32>,
    py: Vec<f32>,
    pz: Vec<f32>,
    /// `A_node / max_error`: the node is used when this is below `d²`.
    threshold: Vec<f32>,
    /// `Σ A_i E_i` per channel.
    ae: [Vec<f64>; 3],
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
        let rep: Vec<[f32; 3]> = (0..len)
            .map(|n| {
                let (w, p) = if wsum[n] > 0.0 {
                    (wsum[n], wp[n])
                } else {
                    (nodes.weight[n], ap[n])
                };
                // The mean of points inside the box, clamped into it against rounding.
                std::array::from_fn(|k| {
                    let v = (p[k] / w) as f32;
                    v.clamp(nodes.box_min(n as u32)[k], nodes.box_max(n as u32)[k])
                })
            })
            .collect();
        Self {
            trees,
            px: rep.iter().map(|p| p[0]).collect(),
            py: rep.iter().map(|p| p[1]).collect(),
            pz: rep.iter().map(|p| p[2]).collect(),
            // f64 quotient, then f32: a tiny max_error gives +inf, which no d² exceeds.
            threshold: nodes.weight.iter().map(|&a| (a / max_error) as f32).collect(),
            ae: std::array::from_fn(|c| ae.iter().map(|v| v[c]).collect()),
            point_ae,
        }
    }

    /// `Σ_i A_i R_d(|x_i − x_s|) E_i` over the tree under `root`, hierarchically.
    fn sum(&self, root: u32, xs: [f32; 3], dipole: &Dipole, work: &mut Work) -> [f64; 3] {
        let nodes = &self.trees.nodes;
        let pts = &self.trees.points;
        let mut batch = Batch::default();
        let mut acc = [0.0f64; 3];
        let mut stack: ArrayVec<u32, STACK> = ArrayVec::new();
        stack.push(root);
        work.traversals += 1;
        while let Some(n) = stack.pop() {
            work.visited += 1;
            let u = n as usize;
            let inside = xs[0] >= nodes.min_x[u]
                && xs[0] <= nodes.max_x[u]
                && xs[1] >= nodes.min_y[u]
                && xs[1] <= nodes.max_y[u]
                && xs[2] >= nodes.min_z[u]
                && xs[2] <= nodes.max_z[u];
            if !inside {
                let (dx, dy, dz) = (self.px[u] - xs[0], self.py[u] - xs[1], self.pz[u] - xs[2]);
                if self.threshold[u] < dx * dx + dy * dy + dz * dz {
                    work.approximated += 1;
                    let p = [self.px[u], self.py[u], self.pz[u]];
                    batch.push(p, [self.ae[0][u], self.ae[1][u], self.ae[2][u]], dipole, xs, &mut acc);
                    continue;
                }
            }
            let (b, e) = (nodes.begin[u], nodes.end[u]);
            if e - b <= BUCKET {
                work.points += u64::from(e - b);
                for j in b as usize..e as usize {
                    let w = [self.point_ae[0][j], self.point_ae[1][j], self.point_ae[2][j]];
                    batch.push([pts.x[j], pts.y[j], pts.z[j]], w, dipole, xs, &mut acc);
                }
                continue;
            }
            // An inner node (it holds more than BUCKET ≥ 1 points); left is popped first.
            debug_assert!(stack.len() + 2 <= STACK);
            stack.push(nodes.right[u]);
            stack.push(nodes.left[u]);
        }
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
    w: [[f64; BATCH]; 3],
}

impl Default for Batch {
    fn default() -> Self {
        Self {
            len: 0,
            x: [0.0; BATCH],
            y: [0.0; BATCH],
            z: [0.0; BATCH],
            w: [[0.0; BATCH]; 3],
        }
    }
}

impl Batch {
    #[inline]
    fn push(&mut self, p: [f32; 3], w: [f64; 3], dipole: &Dipole, xs: [f32; 3], acc: &mut [f64; 3]) {
        let k = self.len;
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
            [&self.w[0][..n], &self.w[1][..n], &self.w[2][..n]],
        );
        for c in 0..3 {
            acc[c] += s[c];
        }
        self.len = 0;
    }
}

/// Runs the stage over a shading table covering pixels `[first_pixel, ..)` of `film`; `e` is
/// E_i per row of the irradiance table the trees were built from. Returns the shadow rays
/// traced for diffuse points and the report.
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
        |o, xs, dipole, work| match trees.roots.get(o as usize).copied().flatten() {
            Some(root) => h.sum(root, xs, dipole, work),
            None => [0.0; 3],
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
    }
}
