//! The tables of one refinement round of one pixel (docs/design.md §2.4): what the
//! round's stages read in common ([`RoundContext`]), the pixel's own state ([`PixelState`]),
//! and the rows the round's stages hand each other ([`RoundTable`]): the heap stage writes
//! the new triplet ids, the samples stage one row per sample (from the cache where it can)
//! and the blocks still missing, the visibility stage fills the missing rows and the
//! visibility of every shadow ray, and the estimate stage reads the rows back.
//!
//! A pixel is refined from its first round to its last by one worker, so its tables stay in
//! that worker's caches; pixels share work only through the (L, I) sample cache, whose
//! entries are pure functions of their keys, so the image does not depend on which worker or
//! in which order pixels ran.

use crate::physics::Dipole;
use crate::tables::bvh::{Bvh, ShadowRays};
use crate::tables::cache::{BlockKey, SampleValue};
use crate::tables::film::Halves;
use crate::tables::shared::SharedIrradiance;
use crate::tables::tree::{IrradianceTrees, LightTrees, node_strata};
use crate::tables::tree::{NodeId, ShadingTrees, VplRecord};
use crate::tables::triplet::{NO_NODE, Pass, PixelCut, TripletSettings, TripletTable, Via};
use crate::tables::vpl::VplKind;

/// Row marker: no shadow ray (the sample's value needs none, or is 0).
pub const NO_RAY: u32 = u32::MAX;

/// Row marker: a diffuse sample whose shadow ray was traced in an earlier round (a sample of
/// the triplet's parent, reused) and found unoccluded.
pub const RAY_VISIBLE: u32 = u32::MAX - 1;

/// The stopping rule's constants.
#[derive(Debug, Clone, Copy)]
pub struct StopRule {
    /// `z_{(1+α)/2}`.
    pub z: f64,
    pub epsilon: f64,
    /// Absolute floor of the interval half-width (dark pixels).
    pub floor: f64,
}

impl StopRule {
    /// Whether a pixel with luminance `lum` and variance sum `var` has met its error.
    #[inline]
    #[must_use]
    pub fn passes(&self, lum: f64, var: f64) -> bool {
        self.z * var.max(0.0).sqrt() <= (self.epsilon * lum).max(self.floor)
    }
}

/// What every round of a frame reads: the frame-level trees and BVH, the settings, and the
/// few scene facts the round stages need (so they do not take the whole scene).
#[derive(Debug, Clone, Copy)]
pub struct RoundContext<'a> {
    pub seed: u64,
    pub settings: &'a TripletSettings,
    pub bvh: &'a Bvh,
    pub lights: &'a LightTrees,
    pub irr: &'a IrradianceTrees,
    /// Per object: its dipole if it is translucent.
    pub dipoles: &'a [Option<Dipole>],
    /// `c²` of the geometry term's clamp (`vpls.clamp` squared).
    pub c2: f32,
    /// Largest cut per pixel (`method.max_cut`).
    pub max_cut: usize,
    /// Distance floor of the split heuristic (a millionth of the scene diagonal).
    pub split_floor: f32,
    pub stop: StopRule,
    /// Estimate each triplet's half-set differences too (`FrameOptions::halves`).
    pub halves: bool,
    /// The shared irradiance estimates, in the shared mode (`TripletSettings::shared`).
    pub shared: Option<&'a SharedIrradiance>,
}

impl RoundContext<'_> {
    /// The dipole of translucent object `o` (`None` for a diffuse pair's `u32::MAX`).
    #[inline]
    #[must_use]
    pub fn dipole(&self, o: u32) -> Option<&Dipole> {
        self.dipoles.get(o as usize).and_then(Option::as_ref)
    }

    /// The strata of a sampled pair in `pass`, as `(mid, q0, per)`, `per` samples from each
    /// child of one of its clusters (`tables::tree::node_strata`): a diffuse pair's light
    /// cluster (VPLs by `lum Φ`), a shared pair's irradiance cluster (points by the table's
    /// weights). In the refinement `per` is `TripletSettings::stratum_samples`, in the final
    /// pass half of `final_samples`. `None` — a translucent triplet, a leaf, or `per` below 2,
    /// which leaves no sample variance per stratum — draws the pass's samples from the whole
    /// cluster.
    #[inline]
    #[must_use]
    pub fn pair_strata(&self, via: Via, l: u32, i: u32, pass: Pass) -> Option<(u32, f64, u32)> {
        let per = match pass {
            Pass::Refine => self.settings.stratum_samples,
            Pass::Final => self.settings.final_samples / 2,
        };
        if per < 2 {
            return None;
        }
        let (mid, q0) = match via {
            Via::Lights if i == NO_NODE => node_strata(&self.lights.nodes, &self.lights.prefix, l)?,
            Via::Shared => node_strata(&self.irr.nodes, &self.shared?.prefix, i)?,
            _ => return None,
        };
        Some((mid, q0, per))
    }
}

/// One pixel's triplets and cut while it is refined.
#[derive(Debug, Clone, Default)]
pub struct PixelState {
    /// The image pixel.
    pub pixel: u32,
    /// Its index in the tile.
    pub local: u32,
    pub triplets: TripletTable,
    pub cut: PixelCut,
    /// Per triplet (by id), its half-set differences and their variance, when the round
    /// context asks for them (empty otherwise).
    pub halves: Vec<Halves>,
    /// Rounds run.
    pub rounds: u32,
    /// The refinement samples of the pixel's sampled diffuse pairs, with their visibility, so
    /// that a pair's children can reuse those that fall in them (`stages::samples`).
    pub kept: Vec<KeptSample>,
    /// Per triplet (by id), its range in `kept` (`(0, 0)` if none).
    pub kept_range: Vec<(u32, u32)>,
    /// The `G` values behind the exact bounds of the pixel's small diffuse pairs
    /// (`stages::bounds`).
    pub exact_g: ExactGMemo,
    /// The final cut of the pixel refined before this one in its warm-start group, which
    /// the heap stage seeds this pixel's cut from when the shading trees have its shape
    /// (empty: seed from the roots).
    pub warm: WarmStart,
}

impl PixelState {
    /// Empties the state for pixel `pixel` (tile-local `local`), keeping the allocations
    /// and the warm start.
    pub fn reset(&mut self, pixel: u32, local: u32) {
        self.pixel = pixel;
        self.local = local;
        self.triplets.clear();
        self.halves.clear();
        self.kept.clear();
        self.kept_range.clear();
        self.exact_g.clear();
        self.cut = PixelCut::default();
        self.rounds = 0;
    }
}

/// One pixel's `G` values of the VPLs of its small diffuse pairs at their one shading row
/// (`kernels::bounds::geometry_values`), so that a pair's descendants take their exact bound
/// (`TripletSettings::exact_bound`) from the stored values of their VPLs instead of
/// evaluating `G` again: a light split's children partition their parent's VPLs, and the
/// largest of some stored values is bit for bit the largest of the same values computed anew.
#[derive(Debug, Clone, Default)]
pub struct ExactGMemo {
    /// Per stored range: its first VPL and its end (tree order), the shading row, and its
    /// offset in `values`.
    pub ranges: Vec<(u32, u32, u32, u32)>,
    /// `G` per VPL of each stored range, in order.
    pub values: Vec<f32>,
    /// Per triplet (by id), the stored range its bound was taken from (`u32::MAX`: none).
    pub of: Vec<u32>,
}

impl ExactGMemo {
    /// Empties it for another pixel, keeping the allocations.
    pub fn clear(&mut self) {
        self.ranges.clear();
        self.values.clear();
        self.of.clear();
    }
}

/// One refinement sample of a diffuse pair, kept for its children.
#[derive(Debug, Clone, Copy, Default)]
pub struct KeptSample {
    /// The VPL drawn (tree order).
    pub k: u32,
    /// The shading row drawn.
    pub row: u32,
    /// `ρ/π · Φ/lum(Φ) · G` and the VPL's half.
    pub value: SampleValue,
    /// Its shadow ray was unoccluded.
    pub visible: bool,
}

/// One pixel's final cut, written so that a neighbour can start from it: every triplet of the
/// cut (sampled, summed exactly, or dropped for a zero bound — together they partition the
/// pixel's light × irradiance × shading space) by its clusters, with the shading node given
/// relative to its root and the root by its position among the pixel's roots, and the shape
/// of the pixel's shading trees, which a neighbour's must match for the same triplets to
/// partition its own space.
#[derive(Debug, Clone, Default)]
pub struct WarmStart {
    /// `(kind, via, l, i, t, root)`: root = position among the pixel's roots, t = s − s_root.
    pub entries: Vec<(VplKind, Via, u32, u32, u32, u32)>,
    /// [`tree_shape`] of the pixel the entries came from.
    pub shape: Vec<u32>,
    /// Scratch for the shape of the pixel being seeded.
    scratch: Vec<u32>,
    /// Scratch of [`WarmStart::capture`]: children in the cut per triplet.
    kids: Vec<u8>,
}

impl WarmStart {
    /// Forgets the cut (the next pixel starts from the roots).
    pub fn clear(&mut self) {
        self.entries.clear();
        self.shape.clear();
    }

    /// Takes the final cut of `px` (tile-local pixel `px.local` of `trees`) less its last
    /// level of refinement: every triplet that was not split, except that two siblings that
    /// both stayed in the cut are replaced by their parent. A neighbour starting from the
    /// whole cut would inherit every refinement of every pixel before it in the group (the
    /// cut doubled along a group of 16, 2026-12-16 calibration sweep); from one level less it
    /// keeps what it needs by refining again, and what only its neighbour needed fades out.
    pub fn capture(&mut self, trees: &ShadingTrees, px: &PixelState) {
        self.clear();
        let (b, e) = trees.pixel_roots[px.local as usize];
        tree_shape(trees, b, e, &mut self.shape);
        let t = &px.triplets;
        // Per triplet: how many of its children are in the cut (0, 1 or 2).
        let mut kids = std::mem::take(&mut self.kids);
        kids.clear();
        kids.resize(t.len(), 0);
        for j in 0..t.len() {
            if !t.split[j] && t.parent[j] != u32::MAX {
                kids[t.parent[j] as usize] += 1;
            }
        }
        for j in 0..t.len() {
            if t.split[j] {
                continue;
            }
            let p = t.parent[j];
            let row = match p {
                u32::MAX => j,
                p if kids[p as usize] == 2 => {
                    kids[p as usize] = 3; // the parent is taken once, at its first child
                    p as usize
                }
                p if kids[p as usize] == 3 => continue,
                _ => j,
            };
            let Some(root) = (b..e).position(|r| trees.roots[r as usize].node == t.s_root[row]) else {
                // Not one of the pixel's roots (cannot happen): start the neighbour afresh.
                self.clear();
                self.kids = kids;
                return;
            };
            self.entries
                .push((t.kind[row], t.via[row], t.l[row], t.i[row], t.stream(row), root as u32));
        }
        self.kids = kids;
    }

    /// Whether the cut can seed tile-local pixel `local` of `trees`: there is one, and the
    /// pixel's shading trees have the shape of those it came from.
    pub fn fits(&mut self, trees: &ShadingTrees, local: u32) -> bool {
        if self.entries.is_empty() {
            return false;
        }
        let (b, e) = trees.pixel_roots[local as usize];
        let mut shape = std::mem::take(&mut self.scratch);
        tree_shape(trees, b, e, &mut shape);
        let same = shape == self.shape;
        self.scratch = shape;
        same
    }
}

/// The shape of a pixel's shading trees (roots `b..e`): per root its object, then per node
/// in depth-first order its children's ids relative to the root and its point count. Two
/// pixels with the same shape number their nodes alike, so a triplet's (root, s − s_root)
/// means the same cluster position in both.
pub fn tree_shape(trees: &ShadingTrees, b: u32, e: u32, out: &mut Vec<u32>) {
    out.clear();
    let nodes = &trees.nodes;
    for r in b..e {
        let root = trees.roots[r as usize];
        out.push(root.object);
        let mut stack = vec![root.node];
        while let Some(n) = stack.pop() {
            // A child as its id relative to the root; none stays u32::MAX.
            let rel = |c: NodeId| c.get().map_or(u32::MAX, |c| c.wrapping_sub(root.node));
            let (l, rt) = (nodes.left[n as usize], nodes.right[n as usize]);
            out.extend([rel(l), rel(rt), nodes.count(n)]);
            if let Some((l, rt)) = nodes.children(n) {
                stack.push(rt);
                stack.push(l);
            }
        }
    }
}

/// A block the cache did not have: its samples go to rows `row + m·reps + r` for
/// `m < n, r < reps` (`reps` > 1 for an exact combination shared by several shading rows).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Missing {
    pub key: BlockKey,
    pub row: u32,
    pub n: u32,
    pub reps: u32,
}

columns! {
    /// The sample rows of one round: row `r` is a sample of the round's `q`-th new triplet
    /// for `r` in `ranges[q]`. A translucent sample holds the irradiance point and `H` of its
    /// (L, I) block; a diffuse one its VPL's `ρ/π · Φ/lum(Φ) · G` (computed once, by the
    /// samples stage) and its shadow ray, whose visibility multiplies it.
    pub struct SampleRows {
        /// Shading row.
        pub s: u32,
        /// The cached part: irradiance point and `H` (translucent), or `i = 0` and the diffuse
        /// value before visibility.
        pub value: SampleValue,
        /// Shadow ray of a diffuse sample in the round's batch, or [`NO_RAY`].
        pub ray: u32,
        /// For exactly summed triplets: the combination's weight `w_s A_i lum(Φ_k)`; 0 for
        /// sampled rows.
        pub exact_weight: f64,
    }
}

/// The round's tables (a worker's scratch, reused from round to round).
#[derive(Debug, Clone, Default)]
pub struct RoundTable {
    /// The triplets the heap stage created this round (ids in the pixel's table).
    pub new: Vec<u32>,
    pub rows: SampleRows,
    /// `[begin, end)` rows per new triplet, in the order of `new`.
    pub ranges: Vec<(u32, u32)>,
    /// Blocks to compute this round.
    pub missing: Vec<Missing>,
    /// Shadow rays of the round: the diffuse samples' (pushed by the samples stage), then the
    /// missing blocks' (pushed by the visibility stage).
    pub rays: ShadowRays,
    /// Visibility per ray, 1 = unoccluded.
    pub visible: Vec<u8>,
    /// Counters of the round, for the report.
    pub samples: u64,
    pub rays_traced: u64,
    /// The samples stage's buffer for one cache block (kept so that a round allocates nothing).
    pub got: Vec<SampleValue>,
    /// The samples stage's diffuse draws of the round, completed after all are drawn
    /// (`stages::samples`; kept so that a round allocates nothing).
    pub draws: DiffuseDraws,
    /// The samples stage's sampled shared draws of the round, completed after all are drawn
    /// (`stages::samples`; kept so that a round allocates nothing).
    pub shared_draws: SharedDraws,
    /// The estimate stage's per-row `R_d` and table variance of the round's translucent rows,
    /// made in passes before the sums (`stages::estimate`; kept so that a round allocates
    /// nothing).
    pub point_terms: PointTerms,
}

/// Per sample row of a round, what the estimate stage reads of the row's irradiance point,
/// made in passes over the whole round before the triplets' sums: the point's position and
/// kernel area (loads only), then `R_d` (arithmetic), then the table variance. A point drawn
/// at random from a large cluster is a cache miss; a pass that only loads lets those misses
/// overlap, where a sum that loads, evaluates and adds one row at a time waits on each.
#[derive(Debug, Clone, Default)]
pub struct PointTerms {
    /// The point's position and kernel area (translucent rows with a value to weigh).
    pub at: Vec<(glam::Vec3, f32)>,
    /// `R_d(|x_i − x_s|)` with the near-field kernel; 0 where the row needs none.
    pub rd: Vec<[f32; 3]>,
    /// `w_i V_i(R_d)` of a sampled shared row (`SharedIrradiance::table_variance`), else 0.
    pub tv: Vec<f64>,
}

columns! {
    /// The diffuse samples of one round, drawn first and completed afterwards
    /// (`stages::samples::complete_diffuse`), each pass over the whole list: the VPL
    /// searches, the loads of the drawn VPLs' records, then the values and rays. A VPL drawn
    /// at random from a large light tree is a cache miss; a pass that does nothing but load
    /// lets many of those misses overlap, where one sample's search, load and geometry in a
    /// row wait on each miss in turn (docs/tuning.md, "Kept: the same draws for less work").
    pub struct DiffuseDraws in "diffuse draws" {
        /// The drawn VPLs' records, one per row once the load pass has run.
        pub vpl: Vec<VplRecord>,
        rows {
            /// The sample row to complete.
            pub row: u32,
            /// The drawn VPL (tree order); before the search pass, the first VPL of the range
            /// it is drawn from.
            pub k: u32,
            /// The end of that range, or [`DRAWN`] when `k` is already the VPL (a sample of an
            /// exactly summed pair).
            pub end: u32,
            /// The uniform that draws `k` from its range (`sample_in_range`).
            pub u: f64,
        }
    }
}

columns! {
    /// The sampled shared pairs' samples of one round (docs/design.md §2.8), drawn first and
    /// completed afterwards (`stages::samples::complete_shared`) like [`DiffuseDraws`]: the
    /// point searches over the table's weights in one pass, the loads of the drawn points'
    /// estimates in the next, so that their cache misses overlap.
    pub struct SharedDraws in "shared draws" {
        rows {
            /// The sample row to complete.
            pub row: u32,
            /// The first point of the range the point is drawn from; the drawn point (tree
            /// order) after the search pass.
            pub i: u32,
            /// The end of that range.
            pub end: u32,
            /// The uniform that draws the point from its range (`sample_in_range`).
            pub u: f64,
            /// Which of the point's estimates the sample takes.
            pub q: u32,
        }
    }
}

/// [`DiffuseDraws::end`] of a draw whose VPL is already known.
pub const DRAWN: u32 = u32::MAX;

impl RoundTable {
    /// Empties the round, keeping the allocations.
    pub fn clear(&mut self) {
        self.new.clear();
        self.rows.clear();
        self.ranges.clear();
        self.missing.clear();
        self.rays.clear();
        self.visible.clear();
    }

    /// Checks the round's invariants: one length per column, one range per new triplet
    /// tiling the rows, rays in range.
    pub fn validate(&self) -> Result<(), String> {
        self.rows.check_columns()?;
        super::check_len("round", "ranges", self.ranges.len(), self.new.len())?;
        let mut at = 0;
        for (q, &(b, e)) in self.ranges.iter().enumerate() {
            if b != at || e < b {
                return Err(format!("round: range {q} is {b}..{e}, expected to start at {at}"));
            }
            at = e;
        }
        if at as usize != self.rows.len() {
            return Err(format!("round: ranges end at {at}, rows are {}", self.rows.len()));
        }
        if let Some(r) = self
            .rows
            .ray
            .iter()
            .find(|&&r| r != NO_RAY && r != RAY_VISIBLE && r as usize >= self.rays.len())
        {
            return Err(format!("round: ray {r} beyond the {} rays", self.rays.len()));
        }
        Ok(())
    }
}
