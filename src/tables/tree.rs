//! Cluster trees over the three point sets of the triplet method (docs/design.md §2.1): VPLs,
//! irradiance points and shading points, each sorted so that every tree node covers a
//! contiguous range of its (permuted) point table, with f64 prefix sums of the sampling
//! weight so that drawing a point inside a node is one binary search.
//!
//! The node data — bounding box, normal cone, weight sum — is what the bounds of
//! [`crate::kernels::bounds`] (docs/design.md §2.2) read: the box and cone follow Walter et al.,
//! "Lightcuts: A Scalable Approach to Illumination", SIGGRAPH 2005, and "Multidimensional
//! Lightcuts", SIGGRAPH 2006; the split-by-normal-first rule for surface VPLs is docs/design.md
//! §2.1's answer to the prototype's longest-axis trees, which mixed floor and area-light VPLs
//! for several levels.
//!
//! **Layout.** All trees of one point set live in one [`NodeTable`] (a forest). Every tree is
//! a full binary tree whose leaves hold exactly one point, so a tree over `m` points has
//! exactly `2m − 1` nodes; nodes are stored in pre-order (a node, then its left subtree, then
//! its right subtree). That layout is fixed by the points alone, so subtrees are built in
//! parallel into disjoint slices of the node array and the result does not depend on the
//! thread count. Child ids are always larger than their parent's.
//!
//! **Determinism.** Every split is a median split (`m/2` points to the left) by a key with
//! ties broken by the point's original row, a strict total order, so the set that goes left
//! is unique and the whole tree is a function of the input alone.
//!
//! **Weights.** A node's `weight` is `prefix[end] − prefix[begin]`, the very difference that
//! [`point_probability`] divides by, so `weight · p(j) = prefix[j+1] − prefix[j]` up to one
//! rounding (docs/design.md §2.1: the probability a point is drawn with is the one the estimate
//! divides by). It equals the plain sum of the points' weights to ~1e-15 relative.

use rayon::prelude::*;

use super::irradiance::IrradianceTable;
use super::shading::{ShadingKind, ShadingTable};
use super::vpl::{VplKind, VplTable};
use crate::physics::luminance_f64;

/// The "no node" id: `left`/`right` of a leaf. Node ids are plain `u32` indices into the
/// columns of a [`NodeTable`].
pub const NONE: u32 = u32::MAX;

/// Subtrees over at least this many points are built with `rayon::join`; below it the
/// recursion is sequential (the task overhead exceeds the work of a few thousand points).
const PAR_THRESHOLD: usize = 4096;

/// A mean normal shorter than this (relative to a unit vector) means the normals cancel
/// (e.g. a closed object's root): the cone is the full sphere (docs/design.md §2.1).
const CANCEL_LEN: f64 = 1e-6;

/// Binary tree nodes as columns. Every node covers the contiguous range `[begin, end)` of
/// its point table (which the builder has permuted into tree order); leaves hold exactly one
/// point (`end − begin == 1`) and have `left == right == NONE`.
///
/// The normal cone is `(axis, cos_half)`: every normal `n` in the node has
/// `axis · n ≥ cos_half` (computed in f32). `cos_half = −1` is the full sphere (then `axis`
/// is `+z` and meaningless). Point/spot light trees have no emitter cone (docs/design.md §2.1: the
/// emitter cosine bound is 1; the spot profile is ≤ 1) and store `cos_half = −1`. For
/// directional lights the box and the cone are over the unit *travel directions*.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeTable {
    pub min_x: Vec<f32>,
    pub min_y: Vec<f32>,
    pub min_z: Vec<f32>,
    pub max_x: Vec<f32>,
    pub max_y: Vec<f32>,
    pub max_z: Vec<f32>,
    pub axis_x: Vec<f32>,
    pub axis_y: Vec<f32>,
    pub axis_z: Vec<f32>,
    pub cos_half: Vec<f32>,
    /// `I = Σ lum(Φ_k)` (lights), `A = Σ A_i` (irradiance), `W = Σ weight` (shading), as
    /// `prefix[end] − prefix[begin]` (module docs).
    pub weight: Vec<f64>,
    /// Lights: `Σ Φ_k` per channel. Other trees: zeros.
    pub rgb: Vec<[f64; 3]>,
    pub begin: Vec<u32>,
    pub end: Vec<u32>,
    pub left: Vec<u32>,
    pub right: Vec<u32>,
}

/// The points a [`NodeTable`] was built over, in tree (permuted) order, for
/// [`NodeTable::validate`]. Empty normal columns mean "no cone" (then every `cos_half` must be
/// −1); an empty `rgb` is not checked.
#[derive(Debug, Clone, Copy)]
pub struct TreePoints<'a> {
    pub x: &'a [f32],
    pub y: &'a [f32],
    pub z: &'a [f32],
    pub nx: &'a [f32],
    pub ny: &'a [f32],
    pub nz: &'a [f32],
    pub weight: &'a [f64],
    pub rgb: &'a [[f32; 3]],
}

impl NodeTable {
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.begin.len()
    }

    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.begin.is_empty()
    }

    #[inline]
    #[must_use]
    pub fn is_leaf(&self, n: u32) -> bool {
        self.left[n as usize] == NONE
    }

    /// Number of points under node `n`.
    #[inline]
    #[must_use]
    pub fn count(&self, n: u32) -> u32 {
        self.end[n as usize] - self.begin[n as usize]
    }

    /// `(left, right)` of an inner node, `None` for a leaf.
    #[inline]
    #[must_use]
    pub fn children(&self, n: u32) -> Option<(u32, u32)> {
        let l = self.left[n as usize];
        (l != NONE).then(|| (l, self.right[n as usize]))
    }

    #[inline]
    #[must_use]
    pub fn box_min(&self, n: u32) -> [f32; 3] {
        let n = n as usize;
        [self.min_x[n], self.min_y[n], self.min_z[n]]
    }

    #[inline]
    #[must_use]
    pub fn box_max(&self, n: u32) -> [f32; 3] {
        let n = n as usize;
        [self.max_x[n], self.max_y[n], self.max_z[n]]
    }

    #[inline]
    #[must_use]
    pub fn axis(&self, n: u32) -> [f32; 3] {
        let n = n as usize;
        [self.axis_x[n], self.axis_y[n], self.axis_z[n]]
    }

    /// Length of the bounding box's diagonal (0 for a leaf).
    #[inline]
    #[must_use]
    pub fn diag(&self, n: u32) -> f32 {
        let (a, b) = (self.box_min(n), self.box_max(n));
        let (dx, dy, dz) = (b[0] - a[0], b[1] - a[1], b[2] - a[2]);
        (dx * dx + dy * dy + dz * dz).sqrt()
    }

    /// Checks the tree invariants against the points in tree order: one length for all
    /// columns; finite values; the roots (nodes nobody points to) tile `[0, points)` in id
    /// order; children tile their parent's range exactly and have larger ids; leaves hold one
    /// point; a node's box contains its children's boxes and every point of its range; its
    /// weight is the sum of its points' weights (relative 1e-9: f64 sums of ≤ 2³² terms in two
    /// different orders differ by ~1e-13 relative); its cone contains every normal of its range
    /// (`axis · n ≥ cos_half − 1e-5`, the tolerance of the f32 dot products and of a
    /// renormalised axis).
    pub fn validate(&self, points: &TreePoints<'_>) -> Result<(), String> {
        let len = self.len();
        let t = "nodes";
        for (c, l) in [
            ("min_x", self.min_x.len()),
            ("min_y", self.min_y.len()),
            ("min_z", self.min_z.len()),
            ("max_x", self.max_x.len()),
            ("max_y", self.max_y.len()),
            ("max_z", self.max_z.len()),
            ("axis_x", self.axis_x.len()),
            ("axis_y", self.axis_y.len()),
            ("axis_z", self.axis_z.len()),
            ("cos_half", self.cos_half.len()),
            ("weight", self.weight.len()),
            ("rgb", self.rgb.len()),
            ("end", self.end.len()),
            ("left", self.left.len()),
            ("right", self.right.len()),
        ] {
            super::check_len(t, c, l, len)?;
        }
        for (c, col) in [
            ("min_x", &self.min_x),
            ("min_y", &self.min_y),
            ("min_z", &self.min_z),
            ("max_x", &self.max_x),
            ("max_y", &self.max_y),
            ("max_z", &self.max_z),
            ("axis_x", &self.axis_x),
            ("axis_y", &self.axis_y),
            ("axis_z", &self.axis_z),
            ("cos_half", &self.cos_half),
        ] {
            super::check_finite(t, c, col)?;
        }
        if let Some(n) = self.weight.iter().position(|w| !w.is_finite()) {
            return Err(format!("nodes.weight[{n}] = {} is not finite", self.weight[n]));
        }
        if let Some(n) = self.rgb.iter().position(|c| c.iter().any(|v| !v.is_finite())) {
            return Err(format!("nodes.rgb[{n}] = {:?} is not finite", self.rgb[n]));
        }
        let np = points.x.len();
        for (c, l) in [
            ("y", points.y.len()),
            ("z", points.z.len()),
            ("weight", points.weight.len()),
        ] {
            super::check_len("tree points", c, l, np)?;
        }
        let has_normals = !points.nx.is_empty();
        if has_normals && (points.nx.len() != np || points.ny.len() != np || points.nz.len() != np) {
            return Err(format!("tree points: normal columns do not have {np} rows"));
        }
        if !points.rgb.is_empty() && points.rgb.len() != np {
            return Err(format!("tree points: rgb has {} rows, expected {np}", points.rgb.len()));
        }

        let mut parents = vec![0u8; len];
        for n in 0..len {
            let (b, e) = (self.begin[n], self.end[n]);
            if b >= e || e as usize > np {
                return Err(format!("node {n}: range {b}..{e} is empty or outside {np} points"));
            }
            let (l, r) = (self.left[n], self.right[n]);
            match (l == NONE, r == NONE) {
                (true, true) => {
                    if e - b != 1 {
                        return Err(format!("leaf {n} holds {} points, expected 1", e - b));
                    }
                }
                (false, false) => {
                    let (lu, ru) = (l as usize, r as usize);
                    if lu >= len || ru >= len || lu <= n || ru <= n {
                        return Err(format!("node {n}: children {l}, {r} are not later nodes of {len}"));
                    }
                    if self.begin[lu] != b || self.end[lu] != self.begin[ru] || self.end[ru] != e {
                        return Err(format!(
                            "node {n} ({b}..{e}): children {}..{} and {}..{} do not tile it",
                            self.begin[lu], self.end[lu], self.begin[ru], self.end[ru]
                        ));
                    }
                    parents[lu] += 1;
                    parents[ru] += 1;
                    for c in [l, r] {
                        if !box_contains(self, n as u32, self.box_min(c), self.box_max(c)) {
                            return Err(format!("node {n}: box does not contain child {c}'s box"));
                        }
                    }
                }
                _ => return Err(format!("node {n}: exactly one of left/right is NONE")),
            }
            let (mut sum, mut sum_abs) = (0.0f64, 0.0f64);
            let mut rgb = [0.0f64; 3];
            let (axis, ch) = (self.axis(n as u32), self.cos_half[n]);
            if !(-1.0..=1.0).contains(&ch) {
                return Err(format!("node {n}: cos_half = {ch} outside [-1, 1]"));
            }
            if !has_normals && ch != -1.0 {
                return Err(format!("node {n}: cos_half = {ch} but the points have no normals"));
            }
            if ch > -1.0 {
                let al = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
                if (al - 1.0).abs() > 1e-5 {
                    return Err(format!("node {n}: cone axis {axis:?} is not unit"));
                }
            }
            for j in b as usize..e as usize {
                let p = [points.x[j], points.y[j], points.z[j]];
                if !box_contains(self, n as u32, p, p) {
                    return Err(format!("node {n}: box does not contain point {j} at {p:?}"));
                }
                if has_normals && ch > -1.0 {
                    let d = axis[0] * points.nx[j] + axis[1] * points.ny[j] + axis[2] * points.nz[j];
                    if d < ch - 1e-5 {
                        return Err(format!("node {n}: cone (cos {ch}) misses normal {j} (dot {d})"));
                    }
                }
                sum += points.weight[j];
                sum_abs += points.weight[j].abs();
                if let Some(c) = points.rgb.get(j) {
                    for (acc, v) in rgb.iter_mut().zip(c) {
                        *acc += f64::from(*v);
                    }
                }
            }
            if (self.weight[n] - sum).abs() > 1e-9 * sum_abs {
                return Err(format!(
                    "node {n}: weight {} but its points sum to {sum}",
                    self.weight[n]
                ));
            }
            if !points.rgb.is_empty() {
                for c in 0..3 {
                    if (self.rgb[n][c] - rgb[c]).abs() > 1e-9 * rgb[c].abs() {
                        return Err(format!("node {n}: rgb {:?} but its points sum to {rgb:?}", self.rgb[n]));
                    }
                }
            }
        }
        if let Some(n) = parents.iter().position(|&p| p > 1) {
            return Err(format!("node {n} has more than one parent"));
        }
        let mut next = 0u32;
        for n in (0..len).filter(|&n| parents[n] == 0) {
            if self.begin[n] != next {
                return Err(format!("root {n} starts at {}, expected {next}", self.begin[n]));
            }
            next = self.end[n];
        }
        if next as usize != np {
            return Err(format!("the roots cover {next} of {np} points"));
        }
        Ok(())
    }
}

fn box_contains(t: &NodeTable, n: u32, lo: [f32; 3], hi: [f32; 3]) -> bool {
    let (a, b) = (t.box_min(n), t.box_max(n));
    (0..3).all(|k| a[k] <= lo[k] && hi[k] <= b[k])
}

// ---------------------------------------------------------------------------------------------
// Builder core: a forest of median-split trees in pre-order.

/// One node while building (rows are turned into columns at the end).
#[derive(Debug, Clone, Copy)]
struct NodeRec {
    min: [f32; 3],
    max: [f32; 3],
    axis: [f32; 3],
    cos_half: f32,
    begin: u32,
    end: u32,
    left: u32,
    right: u32,
}

const EMPTY_REC: NodeRec = NodeRec {
    min: [0.0; 3],
    max: [0.0; 3],
    axis: [0.0, 0.0, 1.0],
    cos_half: -1.0,
    begin: 0,
    end: 0,
    left: NONE,
    right: NONE,
};

/// How a node is split.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Split {
    /// Median on the longest box axis.
    Position,
    /// If the cone is wider than 90° (`cos_half < 0`), median on the normal component with
    /// the largest spread; otherwise as `Position` (docs/design.md §2.1, surface VPLs).
    NormalFirst,
}

/// The columns a tree is built from, indexed by original row: positions and, if the tree
/// has cones, the directions the cone bounds (normals, or the travel directions of
/// directional VPLs).
#[derive(Debug, Clone, Copy)]
struct Cols<'a> {
    p: [&'a [f32]; 3],
    n: Option<[&'a [f32]; 3]>,
}

/// One tree of a forest: the points `perm[begin..end]`.
#[derive(Debug, Clone, Copy)]
struct TreeJob<'a> {
    begin: u32,
    end: u32,
    cols: Cols<'a>,
    split: Split,
}

/// Builds one tree per job. The jobs must tile `perm` in order; `perm` holds original rows
/// and is permuted into tree order within each job. Returns the nodes (pre-order, trees in
/// job order) and each job's root (`None` for an empty job).
fn build_forest(jobs: &[TreeJob<'_>], perm: &mut [u32]) -> (Vec<NodeRec>, Vec<Option<u32>>) {
    assert!(
        perm.len() < (u32::MAX / 2) as usize,
        "tree builder: {} points exceed the u32 node ids",
        perm.len()
    );
    let total: usize = jobs
        .iter()
        .map(|j| (2 * (j.end - j.begin) as usize).saturating_sub(1))
        .sum();
    let mut nodes = vec![EMPTY_REC; total];
    let mut roots = Vec::with_capacity(jobs.len());
    let mut work = Vec::with_capacity(jobs.len());
    let (mut prest, mut nrest) = (perm, nodes.as_mut_slice());
    let (mut pos, mut node) = (0u32, 0u32);
    for job in jobs {
        assert_eq!(job.begin, pos, "tree builder: jobs must tile the permutation in order");
        let m = (job.end - job.begin) as usize;
        let nn = (2 * m).saturating_sub(1);
        let (p, pr) = prest.split_at_mut(m);
        let (nd, nr) = nrest.split_at_mut(nn);
        (prest, nrest) = (pr, nr);
        if m == 0 {
            roots.push(None);
        } else {
            roots.push(Some(node));
            work.push((*job, p, nd, node));
        }
        pos = job.end;
        node += nn as u32;
    }
    assert!(prest.is_empty(), "tree builder: jobs cover {pos} of the points");
    work.into_par_iter().for_each(|(job, p, nd, base)| {
        build_rec(&job.cols, job.split, p, job.begin, nd, base);
    });
    (nodes, roots)
}

/// Builds the subtree over `perm` (points at positions `pos..pos + perm.len()`) into
/// `nodes` (exactly `2m − 1` slots, the first at id `id`).
fn build_rec(cols: &Cols<'_>, split: Split, perm: &mut [u32], pos: u32, nodes: &mut [NodeRec], id: u32) {
    let m = perm.len();
    debug_assert_eq!(nodes.len(), 2 * m - 1);
    let (min, max) = bounding_box(cols.p, perm);
    let (axis, cos_half, spread) = match cols.n {
        Some(n) => normal_cone(n, perm),
        None => ([0.0, 0.0, 1.0], -1.0, [0.0; 3]),
    };
    let mut rec = NodeRec {
        min,
        max,
        axis,
        cos_half,
        begin: pos,
        end: pos + m as u32,
        left: NONE,
        right: NONE,
    };
    let (me, rest) = nodes.split_first_mut().expect("a node slot per subtree");
    if m > 1 {
        let key: &[f32] = match cols.n {
            Some(n) if split == Split::NormalFirst && cos_half < 0.0 => n[argmax3(spread)],
            _ => cols.p[argmax3([max[0] - min[0], max[1] - min[1], max[2] - min[2]])],
        };
        let mid = m / 2;
        perm.select_nth_unstable_by(mid, |&a, &b| {
            key[a as usize].total_cmp(&key[b as usize]).then(a.cmp(&b))
        });
        let (pl, pr) = perm.split_at_mut(mid);
        let (nl, nr) = rest.split_at_mut(2 * mid - 1);
        rec.left = id + 1;
        rec.right = id + 2 * mid as u32;
        let (lp, rp) = (pos, pos + mid as u32);
        if m >= PAR_THRESHOLD {
            rayon::join(
                || build_rec(cols, split, pl, lp, nl, rec.left),
                || build_rec(cols, split, pr, rp, nr, rec.right),
            );
        } else {
            build_rec(cols, split, pl, lp, nl, rec.left);
            build_rec(cols, split, pr, rp, nr, rec.right);
        }
    }
    *me = rec;
}

/// Index of the largest of three values; ties go to the lowest index.
fn argmax3(v: [f32; 3]) -> usize {
    if v[0] >= v[1] && v[0] >= v[2] {
        0
    } else if v[1] >= v[2] {
        1
    } else {
        2
    }
}

fn bounding_box(p: [&[f32]; 3], perm: &[u32]) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for &k in perm {
        for a in 0..3 {
            let v = p[a][k as usize];
            lo[a] = lo[a].min(v);
            hi[a] = hi[a].max(v);
        }
    }
    (lo, hi)
}

/// Normal cone of the rows `perm` of `n`: axis = normalised mean (f64 sum), `cos_half` =
/// the smallest f32 dot with the axis; the full sphere if the normals cancel. Also returns the
/// spread (max − min) of each normal component, for the normal-first split.
fn normal_cone(n: [&[f32]; 3], perm: &[u32]) -> ([f32; 3], f32, [f32; 3]) {
    let mut sum = [0.0f64; 3];
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for &k in perm {
        for a in 0..3 {
            let v = n[a][k as usize];
            sum[a] += f64::from(v);
            lo[a] = lo[a].min(v);
            hi[a] = hi[a].max(v);
        }
    }
    let spread = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let len = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt();
    if len.is_nan() || len <= CANCEL_LEN * perm.len() as f64 {
        return ([0.0, 0.0, 1.0], -1.0, spread);
    }
    let axis = sum.map(|s| (s / len) as f32);
    let mut cos_half = 1.0f32;
    for &k in perm {
        let k = k as usize;
        let d = axis[0] * n[0][k] + axis[1] * n[1][k] + axis[2] * n[2][k];
        cos_half = cos_half.min(d);
    }
    (axis, cos_half.max(-1.0), spread)
}

/// `prefix[k] = Σ_{j<k} w[j]` in f64, `len = w.len() + 1`.
fn prefix_sum(w: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut prefix = vec![0.0];
    let mut acc = 0.0;
    for v in w {
        acc += v;
        prefix.push(acc);
    }
    prefix
}

/// Turns the built rows into columns, with `weight` from the prefix and, if given, `rgb`
/// summed bottom-up from the per-position values (children have larger ids than parents, so
/// one reverse pass suffices).
fn into_table(recs: Vec<NodeRec>, prefix: &[f64], leaf_rgb: Option<&dyn Fn(usize) -> [f64; 3]>) -> NodeTable {
    let n = recs.len();
    let mut t = NodeTable {
        rgb: vec![[0.0; 3]; n],
        ..NodeTable::default()
    };
    for r in &recs {
        t.min_x.push(r.min[0]);
        t.min_y.push(r.min[1]);
        t.min_z.push(r.min[2]);
        t.max_x.push(r.max[0]);
        t.max_y.push(r.max[1]);
        t.max_z.push(r.max[2]);
        t.axis_x.push(r.axis[0]);
        t.axis_y.push(r.axis[1]);
        t.axis_z.push(r.axis[2]);
        t.cos_half.push(r.cos_half);
        t.weight.push(prefix[r.end as usize] - prefix[r.begin as usize]);
        t.begin.push(r.begin);
        t.end.push(r.end);
        t.left.push(r.left);
        t.right.push(r.right);
    }
    if let Some(f) = leaf_rgb {
        for i in (0..n).rev() {
            let r = &recs[i];
            t.rgb[i] = if r.left == NONE {
                f(r.begin as usize)
            } else {
                let (a, b) = (t.rgb[r.left as usize], t.rgb[r.right as usize]);
                [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
            };
        }
    }
    t
}

fn gather<T: Copy>(col: &[T], order: &[u32]) -> Vec<T> {
    order.iter().map(|&k| col[k as usize]).collect()
}

// ---------------------------------------------------------------------------------------------
// Light trees.

/// The three light trees (docs/design.md §2.1), one per [`VplKind`], in one node table.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LightTrees {
    /// Sorted position → original VPL row.
    pub order: Vec<u32>,
    /// The VPL table permuted into tree order; kinds contiguous: Surface, Point, Directional.
    pub vpls: VplTable,
    /// All three trees.
    pub nodes: NodeTable,
    /// Root per kind, indexed by `VplKind as usize`; `None` if the kind has no VPL.
    pub roots: [Option<u32>; 3],
    /// `prefix[k] = Σ_{j<k} lum(Φ_j)` over the permuted table (`lum` = `luminance_f64` of Φ
    /// widened to f64), `len = n + 1`. The sampling weight of VPL `k` is
    /// `prefix[k+1] − prefix[k]`.
    pub prefix: Vec<f64>,
    /// Per node, the largest `Φ_c/lum(Φ)` per channel over its VPLs (the colour weighting of
    /// the luminance bound, `kernels::cut::bound_u_rgb`).
    pub chroma: Vec<[f32; 3]>,
}

/// Builds the light trees (docs/design.md §2.1). Surface VPLs: split by normal first (median on
/// the normal component of largest spread) while a node's cone is wider than 90°, otherwise
/// median on the longest box axis. Point/spot VPLs: position splits only, no cone
/// (`cos_half = −1`). Directional VPLs: built in direction space — the position columns hold
/// the travel directions, so the box is a box of directions, and the cone is the cone of the
/// directions themselves (normalised mean, min dot).
#[must_use]
pub fn build_light_trees(vpls: &VplTable) -> LightTrees {
    let n = vpls.len();
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_by_key(|&k| (vpls.kind[k as usize] as u8, k));
    let counts = vpls.count_by_kind();
    let p = [vpls.px.as_slice(), vpls.py.as_slice(), vpls.pz.as_slice()];
    let nrm = [vpls.nx.as_slice(), vpls.ny.as_slice(), vpls.nz.as_slice()];
    let mut jobs = Vec::with_capacity(3);
    let mut b = 0u32;
    for kind in VplKind::ALL {
        let e = b + counts[kind as usize] as u32;
        let (cols, split) = match kind {
            VplKind::Surface => (Cols { p, n: Some(nrm) }, Split::NormalFirst),
            VplKind::Point => (Cols { p, n: None }, Split::Position),
            VplKind::Directional => (Cols { p, n: Some(p) }, Split::Position),
        };
        jobs.push(TreeJob {
            begin: b,
            end: e,
            cols,
            split,
        });
        b = e;
    }
    let (recs, r) = build_forest(&jobs, &mut order);
    let sorted = VplTable {
        kind: gather(&vpls.kind, &order),
        px: gather(&vpls.px, &order),
        py: gather(&vpls.py, &order),
        pz: gather(&vpls.pz, &order),
        nx: gather(&vpls.nx, &order),
        ny: gather(&vpls.ny, &order),
        nz: gather(&vpls.nz, &order),
        cos_spot: gather(&vpls.cos_spot, &order),
        phi: gather(&vpls.phi, &order),
    };
    let prefix = prefix_sum(sorted.phi.iter().map(|c| luminance_f64(c.map(f64::from))));
    let rgb = |k: usize| sorted.phi[k].map(f64::from);
    let nodes = into_table(recs, &prefix, Some(&rgb));
    let chroma = node_chroma(&nodes, &sorted.phi);
    LightTrees {
        order,
        vpls: sorted,
        nodes,
        roots: [r[0], r[1], r[2]],
        prefix,
        chroma,
    }
}

/// Per node, the largest `Φ_c/lum(Φ)` per channel over its VPLs, from the same
/// `physics::per_unit_luminance` the samples use (so no sample's colour exceeds it), over
/// each node's range (O(n log n) for the whole forest).
fn node_chroma(nodes: &NodeTable, phi: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let unit: Vec<[f32; 3]> = phi
        .iter()
        .map(|p| crate::physics::per_unit_luminance(*p).unwrap_or([0.0; 3]))
        .collect();
    let max3 = |a: [f32; 3], b: [f32; 3]| std::array::from_fn(|c| a[c].max(b[c]));
    (0..nodes.len())
        .map(|n| (nodes.begin[n]..nodes.end[n]).fold([0.0; 3], |m, k| max3(m, unit[k as usize])))
        .collect()
}

impl LightTrees {
    /// Checks the node invariants, the permutation, the prefix, and that kinds are contiguous
    /// and each root covers exactly its kind.
    pub fn validate(&self) -> Result<(), String> {
        let v = &self.vpls;
        let n = v.len();
        check_permutation(&self.order, n)?;
        check_prefix(&self.prefix, n)?;
        if v.kind.windows(2).any(|w| w[0] > w[1]) {
            return Err("light trees: kinds are not contiguous in Surface, Point, Directional order".into());
        }
        let mut b = 0u32;
        for (kind, count) in VplKind::ALL.into_iter().zip(v.count_by_kind()) {
            let e = b + count as u32;
            match self.roots[kind as usize] {
                None if count == 0 => {}
                Some(r)
                    if (r as usize) < self.nodes.len()
                        && self.nodes.begin[r as usize] == b
                        && self.nodes.end[r as usize] == e => {}
                other => {
                    return Err(format!(
                        "light trees: {} root {other:?} does not cover {b}..{e}",
                        kind.name()
                    ));
                }
            }
            b = e;
        }
        let w: Vec<f64> = v.phi.iter().map(|c| luminance_f64(c.map(f64::from))).collect();
        // Cones: surface normals, directional travel directions, none for point lights. Check
        // the surface+directional cones with the matching columns and the point trees apart.
        let c = v.count_by_kind();
        let (s_end, p_end) = (c[0], c[0] + c[1]);
        let cone_x: Vec<f32> = (0..n).map(|k| if k < s_end { v.nx[k] } else { v.px[k] }).collect();
        let cone_y: Vec<f32> = (0..n).map(|k| if k < s_end { v.ny[k] } else { v.py[k] }).collect();
        let cone_z: Vec<f32> = (0..n).map(|k| if k < s_end { v.nz[k] } else { v.pz[k] }).collect();
        self.nodes.validate(&TreePoints {
            x: &v.px,
            y: &v.py,
            z: &v.pz,
            nx: &cone_x,
            ny: &cone_y,
            nz: &cone_z,
            weight: &w,
            rgb: &v.phi,
        })?;
        for node in 0..self.nodes.len() {
            let (b, e) = (self.nodes.begin[node] as usize, self.nodes.end[node] as usize);
            if b >= s_end && e <= p_end && self.nodes.cos_half[node] != -1.0 {
                return Err(format!("light trees: point-light node {node} has a cone"));
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Irradiance trees.

/// One irradiance tree per object (docs/design.md §2.1), in one node table.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IrradianceTrees {
    /// Sorted position → original irradiance row.
    pub order: Vec<u32>,
    /// The table permuted into tree order; still grouped by object with the same `ranges`.
    pub points: IrradianceTable,
    pub nodes: NodeTable,
    /// Root per object id (`None` for objects without points).
    pub roots: Vec<Option<u32>>,
    /// `prefix[i] = Σ_{j<i} A_j` (f64) over the permuted table.
    pub prefix: Vec<f64>,
}

/// Builds one tree per object range of `points`: median split on the longest box axis; the
/// cone of the outward normals is computed for the bounds.
#[must_use]
pub fn build_irradiance_trees(points: &IrradianceTable) -> IrradianceTrees {
    let n = points.len();
    let mut objects: Vec<(u32, u32, usize)> = points.ranges.iter().enumerate().map(|(o, &(b, e))| (b, e, o)).collect();
    objects.sort_unstable();
    let cols = Cols {
        p: [points.x.as_slice(), points.y.as_slice(), points.z.as_slice()],
        n: Some([points.nx.as_slice(), points.ny.as_slice(), points.nz.as_slice()]),
    };
    let jobs: Vec<TreeJob<'_>> = objects
        .iter()
        .map(|&(begin, end, _)| TreeJob {
            begin,
            end,
            cols,
            split: Split::Position,
        })
        .collect();
    let mut order: Vec<u32> = (0..n as u32).collect();
    let (recs, r) = build_forest(&jobs, &mut order);
    let mut roots = vec![None; points.ranges.len()];
    for (&(_, _, o), root) in objects.iter().zip(r) {
        roots[o] = root;
    }
    let sorted = IrradianceTable {
        x: gather(&points.x, &order),
        y: gather(&points.y, &order),
        z: gather(&points.z, &order),
        nx: gather(&points.nx, &order),
        ny: gather(&points.ny, &order),
        nz: gather(&points.nz, &order),
        area: gather(&points.area, &order),
        object: gather(&points.object, &order),
        ranges: points.ranges.clone(),
    };
    let prefix = prefix_sum(sorted.area.iter().map(|&a| f64::from(a)));
    let nodes = into_table(recs, &prefix, None);
    IrradianceTrees {
        order,
        points: sorted,
        nodes,
        roots,
        prefix,
    }
}

impl IrradianceTrees {
    /// Checks the node invariants, the permutation, the prefix and that each object's root
    /// covers exactly its range.
    pub fn validate(&self) -> Result<(), String> {
        let p = &self.points;
        check_permutation(&self.order, p.len())?;
        check_prefix(&self.prefix, p.len())?;
        p.validate()?;
        for (o, &(b, e)) in p.ranges.iter().enumerate() {
            match self.roots.get(o).copied().flatten() {
                None if b == e => {}
                Some(r)
                    if (r as usize) < self.nodes.len()
                        && self.nodes.begin[r as usize] == b
                        && self.nodes.end[r as usize] == e => {}
                other => {
                    return Err(format!(
                        "irradiance trees: root {other:?} of object {o} does not cover {b}..{e}"
                    ));
                }
            }
        }
        let w: Vec<f64> = p.area.iter().map(|&a| f64::from(a)).collect();
        self.nodes.validate(&TreePoints {
            x: &p.x,
            y: &p.y,
            z: &p.z,
            nx: &p.nx,
            ny: &p.ny,
            nz: &p.nz,
            weight: &w,
            rgb: &[],
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Shading trees.

/// The root of one shading tree: the points of one pixel on one translucent object, or all
/// the pixel's diffuse points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShadingRoot {
    /// Table-local pixel index `p` (the image pixel is `first_pixel + p`).
    pub pixel: u32,
    /// Translucent object id, or `u32::MAX` for the diffuse group.
    pub object: u32,
    pub node: u32,
}

/// Shading trees (docs/design.md §2.1): per pixel, one tree per translucent object it sees and one
/// over its diffuse points.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ShadingTrees {
    /// The shading table's `first_pixel`.
    pub first_pixel: u32,
    /// Tree position → shading row, over the included rows only (background, emitter and
    /// zero-weight rows are in no tree). Each node's range is contiguous in it.
    pub order: Vec<u32>,
    pub nodes: NodeTable,
    /// `prefix[j] = Σ_{i<j} weight[order[i]]`, `len = order.len() + 1`.
    pub prefix: Vec<f64>,
    /// Per table-local pixel: the range of its entries in `roots`.
    pub pixel_roots: Vec<(u32, u32)>,
    /// Per pixel, translucent groups by ascending object id, then the diffuse group.
    pub roots: Vec<ShadingRoot>,
}

/// Builds the shading trees. `weight[s]` is row `s`'s sampling weight as the caller computed
/// it (`w_s F_t,s/π` translucent, `w_s` diffuse). Rows of kind background or emitter, and rows
/// whose weight is not `> 0`, get no tree. Split: median on the longest box axis; the normal
/// cone is computed for the bounds.
///
/// # Panics
/// If `weight.len() != shading.len()`.
#[must_use]
pub fn build_shading_trees(shading: &ShadingTable, weight: &[f64]) -> ShadingTrees {
    assert_eq!(
        weight.len(),
        shading.len(),
        "build_shading_trees: {} weights for {} shading rows",
        weight.len(),
        shading.len()
    );
    let cols = Cols {
        p: [shading.x.as_slice(), shading.y.as_slice(), shading.z.as_slice()],
        n: Some([shading.nx.as_slice(), shading.ny.as_slice(), shading.nz.as_slice()]),
    };
    let mut order = Vec::new();
    let mut jobs = Vec::new();
    let mut roots = Vec::new();
    let mut pixel_roots = Vec::with_capacity(shading.pixels());
    let mut group: Vec<(u32, u32)> = Vec::new();
    for p in 0..shading.pixels() {
        group.clear();
        group.extend(shading.pixel_rows(p).filter_map(|s| {
            let key = match shading.kind[s] {
                ShadingKind::Translucent => shading.object[s],
                ShadingKind::Diffuse => u32::MAX,
                ShadingKind::Background | ShadingKind::Emitter => return None,
            };
            (weight[s] > 0.0).then_some((key, s as u32))
        }));
        group.sort_unstable();
        let first_root = roots.len() as u32;
        for run in group.chunk_by(|a, b| a.0 == b.0) {
            let begin = order.len() as u32;
            order.extend(run.iter().map(|&(_, s)| s));
            jobs.push(TreeJob {
                begin,
                end: order.len() as u32,
                cols,
                split: Split::Position,
            });
            roots.push(ShadingRoot {
                pixel: p as u32,
                object: run[0].0,
                node: NONE,
            });
        }
        pixel_roots.push((first_root, roots.len() as u32));
    }
    let (recs, r) = build_forest(&jobs, &mut order);
    for (root, node) in roots.iter_mut().zip(r) {
        root.node = node.expect("every shading group has a point");
    }
    let prefix = prefix_sum(order.iter().map(|&s| weight[s as usize]));
    let nodes = into_table(recs, &prefix, None);
    ShadingTrees {
        first_pixel: shading.first_pixel,
        order,
        nodes,
        prefix,
        pixel_roots,
        roots,
    }
}

impl ShadingTrees {
    /// Checks the node invariants against `shading` and `weight` (the builder's inputs): every
    /// included row appears once, in a tree of its own pixel and group, the prefix, and that
    /// the roots tile `order` pixel by pixel.
    pub fn validate(&self, shading: &ShadingTable, weight: &[f64]) -> Result<(), String> {
        if self.pixel_roots.len() != shading.pixels() {
            return Err(format!(
                "shading trees: {} pixel entries for {} pixels",
                self.pixel_roots.len(),
                shading.pixels()
            ));
        }
        check_prefix(&self.prefix, self.order.len())?;
        let mut seen = vec![false; shading.len()];
        let mut next_root = 0u32;
        for (p, &(rb, re)) in self.pixel_roots.iter().enumerate() {
            if rb != next_root || re < rb || re as usize > self.roots.len() {
                return Err(format!("shading trees: pixel {p} has roots {rb}..{re}"));
            }
            next_root = re;
            for root in &self.roots[rb as usize..re as usize] {
                if root.pixel != p as u32 || root.node as usize >= self.nodes.len() {
                    return Err(format!("shading trees: bad root {root:?} in pixel {p}"));
                }
                let n = root.node as usize;
                for j in self.nodes.begin[n]..self.nodes.end[n] {
                    let s = self.order[j as usize] as usize;
                    let rows = shading.pixel_rows(p);
                    let key = if shading.kind[s] == ShadingKind::Diffuse {
                        u32::MAX
                    } else {
                        shading.object[s]
                    };
                    if !rows.contains(&s) || key != root.object || seen[s] {
                        return Err(format!("shading trees: row {s} does not belong to root {root:?}"));
                    }
                    seen[s] = true;
                }
            }
        }
        if next_root as usize != self.roots.len() {
            return Err("shading trees: roots not covered by pixels".into());
        }
        for s in 0..shading.len() {
            let included =
                matches!(shading.kind[s], ShadingKind::Translucent | ShadingKind::Diffuse) && weight[s] > 0.0;
            if included != seen[s] {
                return Err(format!(
                    "shading trees: row {s} included = {included} but in a tree = {}",
                    seen[s]
                ));
            }
        }
        let g = |c: &[f32]| gather(c, &self.order);
        let (x, y, z, nx, ny, nz) = (
            g(&shading.x),
            g(&shading.y),
            g(&shading.z),
            g(&shading.nx),
            g(&shading.ny),
            g(&shading.nz),
        );
        let w = gather(weight, &self.order);
        self.nodes.validate(&TreePoints {
            x: &x,
            y: &y,
            z: &z,
            nx: &nx,
            ny: &ny,
            nz: &nz,
            weight: &w,
            rgb: &[],
        })
    }
}

fn check_permutation(order: &[u32], n: usize) -> Result<(), String> {
    if order.len() != n {
        return Err(format!("tree order has {} entries for {n} points", order.len()));
    }
    let mut seen = vec![false; n];
    for &k in order {
        if k as usize >= n || std::mem::replace(&mut seen[k as usize], true) {
            return Err(format!("tree order is not a permutation (row {k})"));
        }
    }
    Ok(())
}

fn check_prefix(prefix: &[f64], n: usize) -> Result<(), String> {
    if prefix.len() != n + 1 || prefix[0] != 0.0 {
        return Err(format!(
            "prefix has {} entries (expected {}) or does not start at 0",
            prefix.len(),
            n + 1
        ));
    }
    if prefix.windows(2).any(|w| w[1] < w[0] || !w[1].is_finite()) {
        return Err("prefix is not finite and non-decreasing".into());
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Sampling.

/// Draws the point `j ∈ [begin, end)` with `prefix[j] − prefix[begin] ≤ u·W <
/// prefix[j+1] − prefix[begin]`, `W = prefix[end] − prefix[begin]`, by binary search; points
/// of zero weight are never drawn. `u ∈ [0, 1)`; if rounding makes `u·W` reach `W`, the last
/// point of positive weight is returned. A range of total weight 0 has nothing to draw
/// (its bound is 0 and the triplet is dropped): `begin` is returned.
///
/// # Panics
/// If the range is empty or `end ≥ prefix.len()`.
#[inline]
#[must_use]
pub fn sample_in_range(prefix: &[f64], begin: u32, end: u32, u: f64) -> u32 {
    assert!(
        begin < end && (end as usize) < prefix.len(),
        "sample_in_range: range {begin}..{end} is empty or outside a prefix of {} entries",
        prefix.len()
    );
    debug_assert!((0.0..1.0).contains(&u), "sample_in_range: u = {u} outside [0, 1)");
    let base = prefix[begin as usize];
    let total = prefix[end as usize] - base;
    let t = u * total;
    let tail = &prefix[begin as usize + 1..=end as usize];
    // Number of k in (begin, end] with prefix[k] − base ≤ t: the drawn j is begin + that.
    let c = tail.partition_point(|&p| p - base <= t);
    if c < tail.len() {
        begin + c as u32
    } else {
        // u·W rounded up to W: the first k whose prefix reaches W is j + 1 for the last
        // positive-weight j.
        begin + tail.partition_point(|&p| p - base < total).min(tail.len() - 1) as u32
    }
}

/// The probability [`sample_in_range`] draws `j` with: `(prefix[j+1] − prefix[j]) /
/// (prefix[end] − prefix[begin])`.
#[inline]
#[must_use]
pub fn point_probability(prefix: &[f64], begin: u32, end: u32, j: u32) -> f64 {
    debug_assert!(begin <= j && j < end, "point_probability: {j} outside {begin}..{end}");
    (prefix[j as usize + 1] - prefix[j as usize]) / (prefix[end as usize] - prefix[begin as usize])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use glam::Vec3;

    fn unit(r: &mut Rng) -> Vec3 {
        let z = 2.0 * r.next_f32() - 1.0;
        let phi = std::f32::consts::TAU * r.next_f32();
        let s = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), z).normalize()
    }

    fn random_vpls(seed: u64, n: usize) -> VplTable {
        let mut r = Rng::new(seed, 0, 0);
        let mut v = VplTable::default();
        for _ in 0..n {
            let kind = VplKind::ALL[r.below(3) as usize];
            let p = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 10.0 - 5.0;
            let nrm = unit(&mut r);
            let (p, cos_spot) = match kind {
                VplKind::Directional => (unit(&mut r), -1.0),
                VplKind::Point => (p, if r.next_f32() < 0.5 { -1.0 } else { 0.5 }),
                VplKind::Surface => (p, -1.0),
            };
            let phi = [r.next_f32(), r.next_f32(), r.next_f32() * 3.0];
            v.push(kind, p, nrm, cos_spot, phi);
        }
        v
    }

    fn random_irradiance(seed: u64, per_object: &[usize]) -> IrradianceTable {
        let mut r = Rng::new(seed, 0, 1);
        let mut t = IrradianceTable::default();
        for (o, &m) in per_object.iter().enumerate() {
            let b = t.len() as u32;
            for _ in 0..m {
                let n = unit(&mut r);
                t.push(n * 2.0 + Vec3::splat(o as f32 * 5.0), n, 0.01 + r.next_f32(), o as u32);
            }
            t.ranges.push((b, t.len() as u32));
        }
        t
    }

    fn random_shading(seed: u64, pixels: usize, spp: usize) -> (ShadingTable, Vec<f64>) {
        let mut r = Rng::new(seed, 0, 2);
        let mut t = ShadingTable {
            first_pixel: 7,
            pixel_start: vec![0],
            ..ShadingTable::default()
        };
        for _ in 0..pixels {
            for _ in 0..spp {
                let kind = [
                    ShadingKind::Background,
                    ShadingKind::Translucent,
                    ShadingKind::Translucent,
                    ShadingKind::Diffuse,
                    ShadingKind::Emitter,
                ][r.below(5) as usize];
                let p = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32());
                let object = if kind == ShadingKind::Background {
                    u32::MAX
                } else {
                    r.below(3)
                };
                t.push(kind, p, unit(&mut r), 1.0 / spp as f32, 0.9, object, object, [0.0; 3]);
            }
            t.pixel_start.push(t.len() as u32);
        }
        let w = (0..t.len())
            .map(|s| match t.kind[s] {
                ShadingKind::Translucent => f64::from(t.weight[s] * t.ft_out[s]) / std::f64::consts::PI,
                ShadingKind::Diffuse => f64::from(t.weight[s]),
                _ => 0.0,
            })
            .collect();
        (t, w)
    }

    #[test]
    fn light_trees_random_mixed_kinds_are_valid_and_contiguous() {
        for (seed, n) in [(1, 1), (2, 2), (3, 17), (4, 1000), (5, 10_000)] {
            let v = random_vpls(seed, n);
            let t = build_light_trees(&v);
            t.validate().unwrap();
            assert_eq!(t.vpls.kind.len(), n);
            // Every node's range holds a single kind (the trees never mix kinds).
            for node in 0..t.nodes.len() {
                let (b, e) = (t.nodes.begin[node] as usize, t.nodes.end[node] as usize);
                assert!(t.vpls.kind[b..e].iter().all(|&k| k == t.vpls.kind[b]));
            }
            for (pos, &k) in t.order.iter().enumerate() {
                assert_eq!(t.vpls.position(pos), v.position(k as usize));
            }
        }
    }

    #[test]
    fn light_trees_empty_input_has_no_roots() {
        let t = build_light_trees(&VplTable::default());
        assert_eq!(t.roots, [None; 3]);
        assert!(t.nodes.is_empty());
        assert_eq!(t.prefix, vec![0.0]);
        t.validate().unwrap();
    }

    #[test]
    fn light_trees_one_point_is_one_leaf() {
        let mut v = VplTable::default();
        v.push(VplKind::Point, Vec3::ONE, Vec3::Z, -1.0, [1.0, 2.0, 3.0]);
        let t = build_light_trees(&v);
        t.validate().unwrap();
        assert_eq!(t.roots, [None, Some(0), None]);
        assert_eq!(t.nodes.len(), 1);
        assert!(t.nodes.is_leaf(0));
        assert_eq!(t.nodes.children(0), None);
        assert_eq!(t.nodes.rgb[0], [1.0, 2.0, 3.0]);
        assert_eq!(t.nodes.diag(0), 0.0);
    }

    #[test]
    fn light_trees_opposite_normals_split_by_normal_first() {
        // A floor (normals +y) interleaved in space with a ceiling light (normals −y): the
        // root cone cancels to the full sphere, and the first split must separate them.
        let mut v = VplTable::default();
        let mut r = Rng::new(9, 0, 0);
        for k in 0..200 {
            let p = Vec3::new(r.next_f32() * 10.0, r.next_f32() * 0.1, r.next_f32() * 10.0);
            let n = if k % 2 == 0 { Vec3::Y } else { Vec3::NEG_Y };
            v.push(VplKind::Surface, p, n, -1.0, [1.0; 3]);
        }
        let t = build_light_trees(&v);
        t.validate().unwrap();
        let root = t.roots[0].unwrap();
        assert_eq!(t.nodes.cos_half[root as usize], -1.0);
        let (a, b) = t.nodes.children(root).unwrap();
        for c in [a, b] {
            assert_eq!(t.nodes.cos_half[c as usize], 1.0);
        }
    }

    #[test]
    fn light_trees_build_is_independent_of_thread_count() {
        let v = random_vpls(11, 3 * PAR_THRESHOLD + 5);
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let four = rayon::ThreadPoolBuilder::new().num_threads(4).build().unwrap();
        let a = one.install(|| build_light_trees(&v));
        let b = four.install(|| build_light_trees(&v));
        assert_eq!(a, b);
    }

    #[test]
    fn irradiance_trees_random_objects_are_valid() {
        let p = random_irradiance(3, &[0, 1, 500, 0, 9000, 2]);
        let t = build_irradiance_trees(&p);
        t.validate().unwrap();
        assert_eq!(t.roots[0], None);
        assert_eq!(t.roots[3], None);
        assert!(t.roots[4].is_some());
        // A sphere's points: the root's normals nearly cancel; its cone covers all but a
        // sliver of the sphere (9000 random normals: mean length ~0.01, cos_half ~ −0.9998).
        assert!(t.nodes.cos_half[t.roots[4].unwrap() as usize] < -0.99);
        assert_eq!(build_irradiance_trees(&p), t);
    }

    #[test]
    fn irradiance_trees_empty_input_has_no_roots() {
        let t = build_irradiance_trees(&IrradianceTable::default());
        assert!(t.roots.is_empty() && t.nodes.is_empty());
        t.validate().unwrap();
    }

    #[test]
    fn irradiance_trees_all_points_equal_split_by_index() {
        let mut p = IrradianceTable::default();
        for _ in 0..37 {
            p.push(Vec3::new(1.0, 2.0, 3.0), Vec3::X, 0.5, 0);
        }
        p.ranges.push((0, 37));
        let t = build_irradiance_trees(&p);
        t.validate().unwrap();
        assert_eq!(t.nodes.len(), 2 * 37 - 1);
        // Median split by index: the tree is balanced, depth ⌈log2 37⌉ = 6.
        fn depth(n: &NodeTable, id: u32) -> u32 {
            n.children(id).map_or(0, |(a, b)| 1 + depth(n, a).max(depth(n, b)))
        }
        assert_eq!(depth(&t.nodes, 0), 6);
        // All equal: the order is the identity (ties broken by row).
        assert_eq!(t.order, (0..37).collect::<Vec<u32>>());
    }

    #[test]
    fn shading_trees_random_pixels_are_valid() {
        for (pixels, spp) in [(0, 4), (1, 1), (50, 16), (300, 4)] {
            let (s, w) = random_shading(pixels as u64, pixels, spp);
            let t = build_shading_trees(&s, &w);
            t.validate(&s, &w).unwrap();
            for root in &t.roots {
                let n = root.node as usize;
                let sum: f64 = (t.nodes.begin[n]..t.nodes.end[n])
                    .map(|j| w[t.order[j as usize] as usize])
                    .sum();
                // Same terms, different summation order: ~1e-16 relative.
                assert!((t.nodes.weight[n] - sum).abs() <= 1e-12 * sum);
            }
        }
    }

    #[test]
    fn shading_trees_background_pixel_has_no_roots() {
        let mut s = ShadingTable {
            pixel_start: vec![0],
            ..ShadingTable::default()
        };
        s.push(
            ShadingKind::Background,
            Vec3::ZERO,
            Vec3::Z,
            1.0,
            1.0,
            u32::MAX,
            u32::MAX,
            [0.0; 3],
        );
        s.pixel_start.push(1);
        let t = build_shading_trees(&s, &[0.0]);
        t.validate(&s, &[0.0]).unwrap();
        assert_eq!(t.pixel_roots, vec![(0, 0)]);
        assert!(t.order.is_empty() && t.nodes.is_empty());
    }

    #[test]
    #[should_panic(expected = "build_shading_trees: 0 weights for 1 shading rows")]
    fn shading_trees_weight_length_mismatch_panics() {
        let mut s = ShadingTable {
            pixel_start: vec![0],
            ..ShadingTable::default()
        };
        s.push(ShadingKind::Diffuse, Vec3::ZERO, Vec3::Z, 1.0, 1.0, 0, 0, [0.0; 3]);
        s.pixel_start.push(1);
        let _ = build_shading_trees(&s, &[]);
    }

    #[test]
    fn validate_catches_broken_box() {
        let p = random_irradiance(5, &[50]);
        let mut t = build_irradiance_trees(&p);
        t.nodes.max_x[0] -= 1.0;
        assert!(t.validate().is_err());
    }

    #[test]
    fn sample_in_range_frequencies_match_point_probability() {
        let mut r = Rng::new(21, 0, 0);
        let w: Vec<f64> = (0..40)
            .map(|k| {
                if k % 7 == 3 {
                    0.0
                } else {
                    f64::from(r.next_f32()) + 0.01
                }
            })
            .collect();
        let prefix = prefix_sum(w.iter().copied());
        let (b, e) = (2u32, 37u32);
        let draws = 100_000usize;
        let mut hist = vec![0usize; w.len()];
        for _ in 0..draws {
            let j = sample_in_range(&prefix, b, e, r.next_f64());
            assert!((b..e).contains(&j));
            hist[j as usize] += 1;
        }
        let mut total_p = 0.0;
        for j in b..e {
            let p = point_probability(&prefix, b, e, j);
            total_p += p;
            let expected = p * draws as f64;
            if w[j as usize] == 0.0 {
                assert_eq!(hist[j as usize], 0, "zero-weight point {j} was drawn");
            }
            // Binomial count: 5σ per bin (35 bins, so a false alarm is ~2e-5 likely), +1 for
            // the integer count.
            let sigma = (expected * (1.0 - p)).sqrt();
            assert!(
                (hist[j as usize] as f64 - expected).abs() <= 5.0 * sigma + 1.0,
                "bin {j}: {} draws, expected {expected}",
                hist[j as usize]
            );
        }
        // Sum of 35 ratios with one shared denominator: a few ulps.
        assert!((total_p - 1.0).abs() < 1e-12);
    }

    #[test]
    fn sample_in_range_extreme_u_skips_zero_weights() {
        let prefix = prefix_sum([0.0, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0].into_iter());
        assert_eq!(sample_in_range(&prefix, 0, 7, 0.0), 2);
        assert_eq!(sample_in_range(&prefix, 0, 7, 1.0 - f64::EPSILON / 2.0), 4);
        assert_eq!(sample_in_range(&prefix, 3, 7, 0.0), 4);
        assert_eq!(sample_in_range(&prefix, 4, 5, 0.5), 4);
        assert_eq!(point_probability(&prefix, 0, 7, 4), 2.0 / 3.0);
    }

    #[test]
    #[should_panic(expected = "sample_in_range: range 3..3 is empty")]
    fn sample_in_range_empty_range_panics() {
        let _ = sample_in_range(&[0.0, 1.0, 2.0, 3.0], 3, 3, 0.5);
    }
}
