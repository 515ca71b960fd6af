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
//!
//! **Files.** The types are here; `build.rs` builds them, `validate.rs` checks their
//! invariants and `sample.rs` draws a point inside a node.

mod build;
mod sample;
mod validate;

#[cfg(test)]
mod tests;

use super::irradiance::IrradianceTable;
use super::vpl::VplTable;

pub use self::build::{build_irradiance_trees, build_light_trees, build_shading_trees};
pub use self::sample::{node_strata, point_probability, sample_in_range};

/// A child link of a [`NodeTable`]: the id of a node, or [`NodeId::NONE`] (the children of a
/// leaf). Node ids are `u32` indices into the table's columns; a link stores the index itself,
/// with `u32::MAX` for none, so a column of links is laid out as a column of `u32`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(transparent)]
pub struct NodeId(u32);

impl NodeId {
    /// No node: `left` and `right` of a leaf.
    pub const NONE: Self = Self(u32::MAX);

    /// A link to node `index` (never `u32::MAX`, which is [`NodeId::NONE`]).
    #[inline]
    #[must_use]
    pub const fn new(index: u32) -> Self {
        debug_assert!(index != u32::MAX, "u32::MAX is NodeId::NONE");
        Self(index)
    }

    /// The node's index, `None` for [`NodeId::NONE`].
    #[inline]
    #[must_use]
    pub const fn get(self) -> Option<u32> {
        if self.0 == u32::MAX { None } else { Some(self.0) }
    }

    #[inline]
    #[must_use]
    pub const fn is_none(self) -> bool {
        self.0 == u32::MAX
    }

    /// The stored `u32`: the index, or `u32::MAX` for none (for a code that keeps the
    /// sentinel, as [`crate::tables::round::tree_shape`] does).
    #[inline]
    #[must_use]
    pub const fn to_bits(self) -> u32 {
        self.0
    }
}

/// Binary tree nodes as columns. Every node covers the contiguous range `[begin, end)` of
/// its point table (which the builder has permuted into tree order); leaves hold exactly one
/// point (`end − begin == 1`) and have `left == right == NodeId::NONE`.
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
    /// Irradiance trees: the near-field kernel's area of the node's points (`kernel_area` of
    /// the irradiance table, one value per object, and a tree never mixes objects), which the
    /// R_d bound evaluates the kernel with. Other trees: zeros.
    pub kernel_area: Vec<f32>,
    pub begin: Vec<u32>,
    pub end: Vec<u32>,
    pub left: Vec<NodeId>,
    pub right: Vec<NodeId>,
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
        self.left[n as usize].is_none()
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
        // An inner node has both children (`validate`), so `right` is read as it is stored.
        self.left[n as usize]
            .get()
            .map(|l| (l, self.right[n as usize].to_bits()))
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
}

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
    /// Per VPL (tree order), `Φ_c/lum(Φ)` from `physics::per_unit_luminance`, 0 where the
    /// luminance is 0: the colour of a diffuse sample's value, read per sample instead of
    /// three f64 divisions.
    pub unit: Vec<[f32; 3]>,
    /// Per VPL (tree order), what a diffuse sample or a point's light cut reads of it, as one
    /// record: the same values as the `vpls` columns and `unit`, in one or two cache lines
    /// where the columns
    /// take seven (`stages::samples::complete_diffuse` gathers them).
    pub records: Vec<VplRecord>,
}

/// What a diffuse sample reads of its VPL (`LightTrees::records`), copied from the VPL
/// table's columns and [`LightTrees::unit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VplRecord {
    /// Position; for a directional VPL, the unit direction its light travels.
    pub y: glam::Vec3,
    /// Normal (the spot axis of a point light).
    pub n: glam::Vec3,
    /// `Φ_c/lum(Φ)`, as `LightTrees::unit`.
    pub unit: [f32; 3],
    pub cos_spot: f32,
    pub kind: crate::tables::vpl::VplKind,
    /// Its half of the discretisation estimate (`VplTable::half`).
    pub half: i8,
}

impl VplRecord {
    /// Its `Φ_c/lum(Φ)`, `None` where its luminance is 0: what
    /// [`LightTrees::unit_colour`] gives for the same VPL.
    #[inline]
    #[must_use]
    pub fn unit_colour(&self) -> Option<[f32; 3]> {
        (self.unit != [0.0; 3]).then_some(self.unit)
    }

    /// VPL `k`'s record from the table's columns and its `unit` colour.
    #[must_use]
    pub fn of(vpls: &crate::tables::vpl::VplTable, unit: &[[f32; 3]], k: usize) -> Self {
        Self {
            y: vpls.position(k),
            n: vpls.normal(k),
            unit: unit[k],
            cos_spot: vpls.cos_spot[k],
            kind: vpls.kind[k],
            half: vpls.half[k],
        }
    }
}

impl LightTrees {
    /// VPL `k`'s (tree order) `Φ_c/lum(Φ)`, `None` where its luminance is 0: the `unit` column
    /// as `physics::per_unit_luminance` gives it (a positive luminance never gives three
    /// zeros, since the largest channel is at least the luminance).
    #[inline]
    #[must_use]
    pub fn unit_colour(&self, k: usize) -> Option<[f32; 3]> {
        let u = self.unit[k];
        (u != [0.0; 3]).then_some(u)
    }
}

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
