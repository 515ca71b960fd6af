//! Building the trees: a forest of median-split trees in pre-order, over each point set.

use rayon::prelude::*;

use super::{IrradianceTrees, LightTrees, NodeId, NodeTable, ShadingRoot, ShadingTrees};
use crate::physics::luminance_f64;
use crate::tables::irradiance::IrradianceTable;
use crate::tables::shading::{ShadingKind, ShadingTable};
use crate::tables::vpl::{VplKind, VplTable};

/// Subtrees over at least this many points are built with `rayon::join`; below it the
/// recursion is sequential (the task overhead exceeds the work of a few thousand points).
pub(super) const PAR_THRESHOLD: usize = 4096;

/// A mean normal shorter than this (relative to a unit vector) means the normals cancel
/// (e.g. a closed object's root): the cone is the full sphere (docs/design.md §2.1).
const CANCEL_LEN: f64 = 1e-6;

/// One node while building (rows are turned into columns at the end).
#[derive(Debug, Clone, Copy)]
struct NodeRec {
    min: [f32; 3],
    max: [f32; 3],
    axis: [f32; 3],
    cos_half: f32,
    begin: u32,
    end: u32,
    left: NodeId,
    right: NodeId,
}

const EMPTY_REC: NodeRec = NodeRec {
    min: [0.0; 3],
    max: [0.0; 3],
    axis: [0.0, 0.0, 1.0],
    cos_half: -1.0,
    begin: 0,
    end: 0,
    left: NodeId::NONE,
    right: NodeId::NONE,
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
        left: NodeId::NONE,
        right: NodeId::NONE,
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
        let (left, right) = (id + 1, id + 2 * mid as u32);
        rec.left = NodeId::new(left);
        rec.right = NodeId::new(right);
        let (lp, rp) = (pos, pos + mid as u32);
        if m >= PAR_THRESHOLD {
            rayon::join(
                || build_rec(cols, split, pl, lp, nl, left),
                || build_rec(cols, split, pr, rp, nr, right),
            );
        } else {
            build_rec(cols, split, pl, lp, nl, left);
            build_rec(cols, split, pr, rp, nr, right);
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
pub(super) fn prefix_sum(w: impl Iterator<Item = f64>) -> Vec<f64> {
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
        t.kernel_area.push(0.0);
        t.begin.push(r.begin);
        t.end.push(r.end);
        t.left.push(r.left);
        t.right.push(r.right);
    }
    if let Some(f) = leaf_rgb {
        for i in (0..n).rev() {
            let r = &recs[i];
            t.rgb[i] = if let Some(left) = r.left.get() {
                let (a, b) = (t.rgb[left as usize], t.rgb[r.right.to_bits() as usize]);
                [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
            } else {
                f(r.begin as usize)
            };
        }
    }
    t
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
    let sorted = vpls.gather(&order);
    let prefix = prefix_sum(sorted.phi.iter().map(|c| luminance_f64(c.map(f64::from))));
    let rgb = |k: usize| sorted.phi[k].map(f64::from);
    let nodes = into_table(recs, &prefix, Some(&rgb));
    let unit: Vec<[f32; 3]> = sorted
        .phi
        .iter()
        .map(|p| crate::physics::per_unit_luminance(*p).unwrap_or([0.0; 3]))
        .collect();
    let chroma = node_chroma(&nodes, &unit);
    let records = (0..sorted.len())
        .map(|k| super::VplRecord::of(&sorted, &unit, k))
        .collect();
    LightTrees {
        order,
        vpls: sorted,
        nodes,
        roots: [r[0], r[1], r[2]],
        prefix,
        chroma,
        unit,
        records,
    }
}

/// Per node, the largest `Φ_c/lum(Φ)` per channel over its VPLs, from the same per-VPL
/// `unit` colours the samples use (so no sample's colour exceeds it), over each node's range
/// (O(n log n) for the whole forest).
fn node_chroma(nodes: &NodeTable, unit: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let max3 = |a: [f32; 3], b: [f32; 3]| std::array::from_fn(|c| a[c].max(b[c]));
    (0..nodes.len())
        .map(|n| (nodes.begin[n]..nodes.end[n]).fold([0.0; 3], |m, k| max3(m, unit[k as usize])))
        .collect()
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
    let sorted = points.gather(&order);
    let prefix = prefix_sum(sorted.area.iter().map(|&a| f64::from(a)));
    let mut nodes = into_table(recs, &prefix, None);
    for n in 0..nodes.len() {
        let b = nodes.begin[n] as usize;
        nodes.kernel_area[n] = sorted.kernel_area.get(b).copied().unwrap_or(0.0);
    }
    IrradianceTrees {
        order,
        points: sorted,
        nodes,
        roots,
        prefix,
    }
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
                node: u32::MAX, // set once the forest is built, below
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
