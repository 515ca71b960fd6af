//! The triplet tables of one tile (docs/design.md §2.3–2.4): every triplet (light cluster,
//! irradiance cluster, shading cluster) or diffuse pair (light cluster, shading cluster) ever
//! created for the tile's pixels, and each pixel's cut.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::tables::vpl::VplKind;

/// Irradiance node id of a diffuse pair (which has no irradiance cluster).
pub const NO_NODE: u32 = u32::MAX;

/// How a triplet's light reaches its irradiance cluster (docs/design.md §2.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Via {
    /// Through its own light cluster `l`: the paper's (L, I, S) triplet, or a diffuse pair.
    #[default]
    Lights,
    /// Through the frame's shared irradiance estimates (`tables::shared`): an (I, S) pair of
    /// the shared mode, whose `l` is [`NO_NODE`].
    Shared,
    /// Through the deep estimate of level `l` of its point's `E_i`
    /// (`tables::shared::DeepEstimate`): a shared pair whose clusters are both leaves (one
    /// point, one shading row), so that it cannot be split, and that was still too uncertain
    /// (at level 0) or still too uncertain through level `l − 1`. Its variance is the deep
    /// estimate's bound, not a sample variance.
    SharedDeep(u8),
    /// Through the exact `E_i` of its point: a leaf pair still too uncertain through its
    /// deep estimate (or at once, without deep estimates).
    SharedExact,
}

columns! {
    /// The triplets of one pixel as columns: every triplet or diffuse pair created while its
    /// cut was refined. Ids are row indices; rows are only appended (a split parent stays in
    /// the table but leaves the cut). One pixel's table lives in its worker's scratch while
    /// the pixel is refined, so it stays in the CPU caches (a tile-wide table of 2.8 M rows
    /// did not: popping and sampling waited on memory, 2026-12-16 profile of
    /// bunny-skimmilk-large).
    pub struct TripletTable {
        pub kind: VplKind,
        pub via: Via,
        /// Light node ([`NO_NODE`] unless `via` is [`Via::Lights`]).
        pub l: u32,
        /// Irradiance node, [`NO_NODE`] for a diffuse pair.
        pub i: u32,
        /// Shading node (tile-local shading tree).
        pub s: u32,
        /// Root of the shading tree that `s` belongs to; `s − s_root` is the sample stream `t`.
        pub s_root: u32,
        /// Translucent object, or `u32::MAX` for a diffuse pair.
        pub object: u32,
        /// `A_j W_j I_j` (W_j, A_j, I_j the clusters' weights; A_j = 1 for pairs).
        pub weight: f64,
        /// `U_j`: every sample value's luminance lies in [0, U_j]. f64: `R_d^u G^u` scales as
        /// 1/length⁴, which leaves f32 range for scenes below ~1e-10 or above ~1e10 units.
        pub bound: f64,
        /// `e_j = A_j W_j I_j U_j / (2 sqrt(n_j))`.
        pub e: f64,
        /// Summed exactly (σ = 0) rather than sampled.
        pub exact: bool,
        /// Split by the heap stage (a parent: no longer in the cut).
        pub split: bool,
        /// The triplet this one was split from (`u32::MAX` for a seed).
        pub parent: u32,
        /// `Î_j`, RGB.
        pub est: [f64; 3],
        /// `σ̂_j²` on luminance.
        pub var: f64,
    }
}

impl TripletTable {
    /// Appends a triplet with its bound and estimate fields zeroed (the bounds and estimate
    /// stages fill them).
    pub fn push(&mut self, kind: VplKind, l: u32, i: u32, s: u32, s_root: u32, object: u32) -> u32 {
        self.push_child(kind, Via::Lights, l, i, s, s_root, object, u32::MAX)
    }

    /// [`TripletTable::push`] for a child of triplet `parent` (`u32::MAX` for a seed), by way
    /// of `via`.
    #[allow(clippy::too_many_arguments)]
    pub fn push_child(
        &mut self,
        kind: VplKind,
        via: Via,
        l: u32,
        i: u32,
        s: u32,
        s_root: u32,
        object: u32,
        parent: u32,
    ) -> u32 {
        self.push_row(
            kind, via, l, i, s, s_root, object, 0.0, 0.0, 0.0, false, false, parent, [0.0; 3], 0.0,
        )
    }

    /// Sample stream `t` of triplet `j`: the position of its shading node in its pixel's tree.
    #[inline]
    #[must_use]
    pub fn stream(&self, j: usize) -> u32 {
        self.s[j] - self.s_root[j]
    }

    /// Checks one length for all columns and that every value is finite and non-negative.
    pub fn validate(&self) -> Result<(), String> {
        self.check_columns()?;
        for j in 0..self.len() {
            let ok = self.weight[j].is_finite()
                && self.weight[j] >= 0.0
                && self.bound[j].is_finite()
                && self.bound[j] >= 0.0
                && self.e[j].is_finite()
                && self.e[j] >= 0.0
                && self.var[j].is_finite()
                && self.var[j] >= 0.0
                && self.est[j].iter().all(|v| v.is_finite() && *v >= 0.0);
            if !ok {
                return Err(format!(
                    "triplet {j}: weight {} bound {} e {} est {:?} var {} must be finite and >= 0",
                    self.weight[j], self.bound[j], self.e[j], self.est[j], self.var[j]
                ));
            }
            if self.s[j] < self.s_root[j] {
                return Err(format!(
                    "triplet {j}: shading node {} below its root {}",
                    self.s[j], self.s_root[j]
                ));
            }
        }
        Ok(())
    }
}

/// A heap entry: a triplet of the cut keyed by its bound `e_j`. Ties are broken by a 32-bit
/// hash of the triplet's clusters and stream, which are the same whatever tile the pixel is
/// in (ids are not), so a pixel's cut does not depend on the tiling. 16 bytes: the heaps of a
/// tile are the refinement's largest working set (popping was memory-bound at 32 bytes).
#[derive(Debug, Clone, Copy)]
pub struct CutEntry {
    pub e: f64,
    pub tie: u32,
    pub id: u32,
}

impl CutEntry {
    /// The entry of triplet `id` with bound `e` and clusters `(l, i, t, kind)`.
    #[inline]
    #[must_use]
    pub fn new(e: f64, l: u32, i: u32, t: u32, kind: VplKind, id: u32) -> Self {
        let tie = crate::rng::hash_key(&[u64::from(l), u64::from(i), u64::from(t), kind as u64]) as u32;
        Self { e, tie, id }
    }
}

impl PartialEq for CutEntry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for CutEntry {}
impl PartialOrd for CutEntry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for CutEntry {
    fn cmp(&self, other: &Self) -> Ordering {
        self.e.total_cmp(&other.e).then(self.tie.cmp(&other.tie))
    }
}

/// One pixel's state during refinement.
#[derive(Debug, Clone, Default)]
pub struct PixelCut {
    /// The sampled triplets of the cut, a max-heap on `e_j`.
    pub heap: BinaryHeap<CutEntry>,
    /// Σ Î_j of the triplets summed exactly (they left the heap with σ = 0).
    pub exact_sum: [f64; 3],
    /// Number of exactly summed triplets in the cut.
    pub exact_count: u32,
    /// Σ of their half-set differences (`[points, VPLs]`, luminance), when measured.
    pub exact_halves: [f64; 2],
    /// Î_p and Σ σ̂_j² (luminance), recomputed from the cut after each round.
    pub lum: f64,
    pub var: f64,
    /// Refinement stopped: converged, or at the cut limit.
    pub done: bool,
    /// Stopped because the cut reached its limit, not its error.
    pub at_limit: bool,
    /// Rounds since `lum` and `var` were last summed anew from the cut (between those
    /// sums they are kept up to date by adding children and subtracting popped parents).
    pub since_exact: u32,
    /// Triplets split so far.
    pub refined: u32,
}

impl PixelCut {
    /// Cut size: sampled plus exactly summed triplets.
    #[must_use]
    pub fn size(&self) -> usize {
        self.heap.len() + self.exact_count as usize
    }
}

/// How the heap stage chooses which cluster of a popped triplet to split (docs/design.md §2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitRule {
    /// The cluster whose box diagonal is largest relative to its distance to the other
    /// clusters (the Multidimensional Lightcuts heuristic): the default.
    Diagonal,
    /// The split whose two children have the smallest `Σ e_child²` (measured worse in the
    /// prototype; kept for the benchmark).
    ChildBound,
}

/// Which samples a round draws: the refinement's (samples `0..n` of each stream) or the
/// final estimate's (the next `final_samples`, drawn once a pixel's cut is fixed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pass {
    Refine,
    Final,
}

/// Settings of the triplet method that are not scene keys.
#[derive(Debug, Clone, PartialEq)]
pub struct TripletSettings {
    /// Samples per triplet, `n_j`.
    pub samples: u32,
    /// `σ̂_j = max(sample std, sigma_floor · e_j)` (docs/design.md §2.3, third policy). 0.2, not
    /// the prototype's 0.1: measured 2026-12-14 at ε = 0.05 on the slab (16², 2 spp, seeds
    /// 1–10) the fraction of lit pixels within ε is 0.896 / 0.945 / 0.979 for 0.1 / 0.2 / 0.3,
    /// with mean signed error −1.3% / −1.0% / −0.7% (4 samples miss a peaked R_d and stop
    /// early); on the bunny (64², ε = 0.02) 0.2 costs 1.2× the time and 1.35× the rays of 0.1
    /// for 0.992 instead of 0.966 within ε, and 0.3 costs 2.3× the time.
    pub sigma_floor: f64,
    /// Once a pixel's cut holds more than this many triplets, the floor of its new triplets
    /// shrinks as `sigma_floor · sqrt(floor_cut / cut size)` (0: a constant floor). The floor
    /// guards against a few samples that all missed; in a cut of thousands of triplets the
    /// sum of their sample variances is itself a good estimate, and the constant floor made
    /// 93% of a bunny pixel's final cut sit on it (median bound 53× the estimate). Measured
    /// 2026-12-16 (calibration sweep of the bench scenes at their own sizes, ε = 0.05): 64
    /// takes samples per pixel −29% on bunny-marble-area, −14% on room-skin, −7% on the slab,
    /// −18% on the spheres and −40% on bunny-skimmilk-large (32², 4096 VPLs) with 0.957–0.991
    /// of lit pixels within ε (0.963–0.996 with the constant floor); 256 keeps 0.962–0.993.
    /// 256 since 2026-12-25: at 64, room-skin-sun-env's pixels at ε = 0.02 lay within their own
    /// claimed intervals for only 0.930 / 0.937 / 0.954 of them (seeds 1–3), below α; at 256,
    /// 0.948 / 0.952 / 0.976, for 2–12% more samples and 9–20% less error (docs/tuning.md).
    pub floor_cut: u32,
    /// `sigma_floor` of the sampled diffuse pairs small enough for an exact `G^u`
    /// (`exact_bound`, off by default, so this applies only where that is set): a tighter
    /// bound needs a larger share of it to guard as much. Measured
    /// 2026-12-25 (docs/tuning.md, "Exact bounds of small diffuse pairs"): with the exact
    /// bounds and 0.2, room-skin-sun-env's pixels at ε = 0.02 lay within their own intervals
    /// for 0.946 / 0.950 / 0.951 of them (seeds 1–3; 0.948 / 0.952 / 0.976 with box bounds);
    /// 0.3 gives 0.978 / 0.968 / 0.978, with 15–40% fewer samples than the box bounds and no
    /// more error at ε ≤ 0.05.
    pub diffuse_floor: f64,
    /// Largest VPL × shading-row combinations of a sampled diffuse pair whose `G^u` is the
    /// exact maximum over them (`kernels::bounds::exact_geometry_bound`) where that is below
    /// the box bound; 0 (the default) keeps the box bounds everywhere. The first such pair of
    /// a lineage evaluates `G` for each of its combinations; its descendants reuse the values
    /// (`tables::round::ExactGMemo`). Off by default: measured 2026-12-25 at 256 with
    /// `diffuse_floor` 0.3 (docs/tuning.md, "Exact bounds of small diffuse pairs"), it took
    /// 11% fewer samples on the small bench scenes and held their pixels' own intervals at α,
    /// but the bench run 20261225T125810Z-2484 put room-skin-256's at ε = 0.05 at 93.5%
    /// (97.4% with box bounds), and the frames were no faster (the rays do not move).
    pub exact_bound: u32,
    pub split: SplitRule,
    /// Share (L, I) sample streams across pixels (docs/design.md §2.5); off gives every pixel
    /// its own streams (the same estimator, without the sharing).
    pub share: bool,
    /// Cache capacity in entries.
    pub cache_capacity: usize,
    /// Pixels per tile (tiles are bands of whole rows, at least one row). 1024: on the bunny
    /// (128², ε = 0.02, 2026-12-14) the same time as 4096 (78.6 s vs 77.4 s median) at half the
    /// peak RSS (1.08 GB vs 2.03 GB), with the image bit for bit the same.
    pub tile_pixels: u32,
    /// Each round pops `max(1, cut size / pop_divisor)` triplets per pixel.
    pub pop_divisor: u32,
    /// Absolute floor of the stopping test, as a fraction of the scene's radiance scale
    /// (docs/design.md §2.4 "an absolute floor for dark pixels").
    pub dark_floor: f64,
    /// Fresh samples per triplet drawn for the final estimate once a pixel's cut is final
    /// (0: keep the refinement's estimates). The refinement stops when its own samples say
    /// the interval is tight, so those samples are biased toward a tight, low estimate
    /// (optional stopping, docs/design.md §2.4); samples drawn after the cut is fixed are
    /// independent of that choice, so the final estimate is unbiased for the cut.
    ///
    /// Off by default: measured 2026-12-14 (2-core Xeon VM, `tests/triplet.rs` sizes; slab
    /// 16² 2 spp seeds 1–12, bunny 16² 4 spp and Cornell 20² 1 spp seeds 1–3, σ floor 0.2) it
    /// takes the bunny's mean signed error from +0.036 ε to +0.009 ε (ε = 0.05) and +0.036 ε
    /// to −0.002 ε (ε = 0.02), but costs 1.2–1.6× the shadow rays and up to 2× the time,
    /// while the fraction within ε is ≥ 0.977 either way (0.980 → 0.988 bunny, 0.982 → 0.980
    /// slab at ε = 0.05). At σ floor 0.1 it lifts the slab from 0.912 to 0.937, still below
    /// the 0.2 floor without it at a similar cost.
    pub final_samples: u32,
    /// Pixels per warm-start group: the image's rows are cut into groups of this many
    /// pixels (aligned to x = 0, so the groups do not depend on a crop window); the first
    /// pixel of a group starts its cut from the root triplets, every other one from the final
    /// cut of the pixel before it, when their shading trees have the same shape (1: every
    /// pixel starts from the roots).
    ///
    /// Off by default: measured 2026-12-16 (calibration sweep of the bench scenes at their
    /// own sizes, ε = 0.05, machine loaded by other builds, CPU seconds) groups of 16 with
    /// the whole neighbour's cut grew the mean cut 1.8–2.5× along a group (every pixel
    /// inherited every refinement before it) and raised samples per pixel by up to 37%; with
    /// the cut less its last level (what `WarmStart::capture` keeps) the cut still grew
    /// 1.6–1.8× and samples per pixel moved −3% (slab) to +19% (bunny-skimmilk-large, 32²,
    /// 4096 VPLs), with 0.969–0.997 of lit pixels within ε against 0.959–0.989 from the roots.
    /// A seeded pixel stops as soon as its test passes, so it keeps whatever its seed held
    /// beyond its own needs. At bunny-skimmilk-large 128², ε = 0.02, the whole-cut variant
    /// took 113 CPU-s against 107 from the roots.
    pub warm_group: u32,
    /// Levels a diffuse pair's split descends at once (1 to
    /// [`MAX_SPLIT_DEPTH`](crate::stages::heap::MAX_SPLIT_DEPTH), 1 being the binary split):
    /// the popped pair is replaced by its `2^d` descendants in the split dimension, each
    /// drawing on the samples of the popped pair that fall in it. A round's pops then make
    /// several times the children, so a pixel needs fewer rounds, and every round has a fixed
    /// cost in the heap, bounds and estimate stages (about 0.9 µs on the stage timers); the
    /// price is that a pair whose children would have stopped is cut finer than it needed,
    /// which costs samples and lowers the error. Measured 2026-12-22 (2-core AMD EPYC VM,
    /// ε = 0.02, `farm-bench -n 3`/`-n 5` A/B of CPU time, 3 against 1): room-skin-256 0.875
    /// (0.866–0.910), relMSE 1.14e-4 → 1.02e-4, within ε 0.960 → 0.969; cornell-marble-256
    /// 1.00 (0.97–1.17), rounds 6.4 M → 1.8 M, fresh samples +51%; bunny-skimmilk-256 0.95
    /// (0.81–1.10). Depth 2 gave 0.93 on room-skin-256; 4 made 45% more triplets than 3 on its
    /// top rows. Translucent and shared pairs keep the binary split.
    pub split_depth: u32,
    /// The shared mode (docs/design.md §2.8), on by default: the light reaching translucent
    /// objects is estimated once per irradiance point for the whole frame (stage `shared`),
    /// and each pixel refines (I, S) pairs over those estimates instead of (L, I, S) triplets.
    /// Diffuse pairs are the same in both modes. Measured 2026-12-18 (2-core AMD EPYC VM,
    /// BENCHMARKS.md, ε = 0.02): bunny-skimmilk-256 32.8 s wall against 68.4 s without it, with
    /// the same relMSE; room-skin-256 36.8 against 51.7; cornell-marble-256 56.4 against 31.5
    /// (slower: a large table and many exact gathers, which deep estimates later cut: 29.8 s in
    /// the 2026-12-21 run). Calibration on every bench scene at ε = 0.02 / 0.05 / 0.1:
    /// 0.955–0.997 (docs/tuning.md).
    pub shared: bool,
    /// Independent irradiance estimates per point in the shared mode (a sample of a pair draws
    /// one of them at random). 2, not the first value 4: the table's rays halve, and measured
    /// 2026-12-22 (2-core AMD EPYC VM, one render each, CPU seconds, fraction of lit pixels
    /// within ε) cornell-marble-256 at ε = 0.02 took 51.6 s against 58.6 with 0.990 within ε
    /// both ways, room-skin-256 51.3 against 52–54 with 0.960 against 0.961, and the four
    /// small bench scenes (seeds 1 and 2, ε = 0.02 / 0.05 / 0.1) 10–30% less CPU time with
    /// the fraction within ε moving by at most 0.003 (0.955 lowest, both ways) (docs/tuning.md).
    pub shared_streams: u32,
    /// Clusters in each point's light cut in the shared mode (one shadow ray per cluster and
    /// estimate).
    pub shared_cut: u32,
    /// Where a point's light cut in the shared mode may stop before `shared_cut` clusters: at
    /// `shared_cut_min` clusters or more, once its largest unsplit cluster bound `U_C` is at
    /// most `shared_cut_share` of the sum of its clusters' bounds (`shared_cut_min ≥
    /// shared_cut`: every cut has `shared_cut` clusters). A point lit evenly by many clusters
    /// stops early; one where a cluster's bound still stands out (a bright bounce near the
    /// point) refines on to `shared_cut`. The test reads only the bounds, so each point's cut
    /// is still a function of the point and the trees, and its estimates stay unbiased; the
    /// variance a smaller cut leaves is carried into the pairs by `table_variance`.
    ///
    /// Measured 2026-12-25 (2-core AMD EPYC VM, ε = 0.02, docs/tuning.md): 32 and 1/24 take
    /// cornell-marble-256's table from 17.7 M to 13.8 M rays (mean cut 51.6) with every
    /// measured scene's error and calibration as before; 1/16 (9.6 M rays) raised the error of
    /// scenes/bunny.toml by 35%, and 16 with 1/8 dropped room-skin-256 to 0.895 of lit pixels
    /// within ε.
    pub shared_cut_min: u32,
    /// See `shared_cut_min`.
    pub shared_cut_share: f64,
    /// `sigma_floor` of the shared pairs (their bound is much tighter than a triplet's, so a
    /// floor at the same share of it guards less).
    pub shared_floor: f64,
    /// Clusters in the cut of a point's first deep estimate, which a leaf shared pair goes to
    /// before the exact `E_i`; each further level has twice as many clusters, as long as
    /// that is at most an eighth of the VPLs (`SharedIrradiance::deep_ladder`). 0: straight
    /// to the exact `E_i`.
    pub shared_deep_cut: u32,
    /// A diffuse pair's children keep the parent's refinement samples that fall in them and
    /// draw only the rest fresh (docs/design.md §2.3); off: every child draws all its samples.
    pub reuse_samples: bool,
    /// A sampled shared pair's variance carries the table's own noise (docs/design.md §2.8):
    /// the noise of the points' estimates, which every pixel reading them shares and which no
    /// pair's sample spread shows. Off: the pair's variance is its sample variance alone.
    pub table_variance: bool,
    /// The least share of the table noise's bound (as a standard deviation) that the table
    /// term of `table_variance` counts, as `shared_floor` is for a pair's sample spread: it
    /// covers a bright VPL that none of a point's estimates drew.
    pub table_floor: f64,
    /// Samples a sampled diffuse pair draws from each child of its light cluster in the
    /// refinement (stratified, docs/design.md §2.3), instead of `samples` from the whole
    /// cluster; 0 turns it off. The final pass stratifies its `final_samples` in halves.
    pub stratum_samples: u32,
}

impl Default for TripletSettings {
    fn default() -> Self {
        Self {
            samples: 4,
            sigma_floor: 0.2,
            floor_cut: 256,
            diffuse_floor: 0.3,
            exact_bound: 0,
            split: SplitRule::Diagonal,
            share: true,
            cache_capacity: 1 << 22,
            tile_pixels: 1024,
            pop_divisor: 32,
            dark_floor: 1e-3,
            final_samples: 0,
            warm_group: 1,
            split_depth: 3,
            shared: true,
            shared_streams: 2,
            shared_cut: 64,
            shared_cut_min: 32,
            shared_cut_share: 1.0 / 24.0,
            shared_floor: 0.4,
            shared_deep_cut: 256,
            reuse_samples: true,
            table_variance: true,
            table_floor: 0.1,
            stratum_samples: 3,
        }
    }
}

/// One tile in flight: its shading points and trees. Only the tile in flight holds these, so
/// memory is bounded by the tile size.
#[derive(Debug, Clone, Default)]
pub struct Tile {
    pub shading: crate::tables::shading::ShadingTable,
    pub trees: crate::tables::tree::ShadingTrees,
    /// Sampling weight per shading row (see `stages::trees::run_tile`).
    pub weight: Vec<f64>,
    /// `ρ_c/π` per shading row: diffuse rows' albedo, 0 for the rest (the `ρ/π` factor of a
    /// diffuse pair's bound, read from the materials once per tile).
    pub rho: Vec<[f32; 3]>,
}

impl Tile {
    /// `W` of shading node `n`: the sum of its rows' weights, summed here in row order
    /// rather than read from the tile-wide prefix, whose rounding depends on where the pixel
    /// sits in the tile (the image must not depend on the tiling).
    #[must_use]
    pub fn shading_weight(&self, n: u32) -> f64 {
        let (b, e) = (self.trees.nodes.begin[n as usize], self.trees.nodes.end[n as usize]);
        (b..e).map(|j| self.weight[self.trees.order[j as usize] as usize]).sum()
    }

    /// Draws a shading row of node `n` with probability `weight / W` from uniform `u`, by
    /// a scan in row order (a node holds at most the pixel's `spp` rows).
    #[must_use]
    pub fn sample_shading(&self, n: u32, u: f64) -> u32 {
        let (b, e) = (self.trees.nodes.begin[n as usize], self.trees.nodes.end[n as usize]);
        let target = u * self.shading_weight(n);
        let mut acc = 0.0;
        let mut last = self.trees.order[b as usize];
        for j in b..e {
            let row = self.trees.order[j as usize];
            let w = self.weight[row as usize];
            if w > 0.0 {
                last = row;
                acc += w;
                if target < acc {
                    return row;
                }
            }
        }
        last
    }

    /// Per channel, the largest `ρ_c/π` over the diffuse rows of shading node `n` (the `ρ/π`
    /// factor of a diffuse pair's bound).
    #[must_use]
    pub fn rho_max(&self, n: u32) -> [f32; 3] {
        self.shading_rows(n).fold([0.0; 3], |m, row| {
            let r = self.rho[row as usize];
            [m[0].max(r[0]), m[1].max(r[1]), m[2].max(r[2])]
        })
    }

    /// The shading rows of node `n`.
    pub fn shading_rows(&self, n: u32) -> impl Iterator<Item = u32> + '_ {
        let (b, e) = (self.trees.nodes.begin[n as usize], self.trees.nodes.end[n as usize]);
        (b..e).map(move |j| self.trees.order[j as usize])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplet_table_push_fills_every_column() {
        let mut t = TripletTable::default();
        assert!(t.is_empty());
        let id = t.push(VplKind::Surface, 3, NO_NODE, 5, 4, u32::MAX);
        assert_eq!((id, t.len(), t.stream(0)), (0, 1, 1));
        t.validate().unwrap();
        t.est.push([0.0; 3]);
        assert!(t.validate().is_err(), "a column of another length is caught");
    }

    #[test]
    fn cut_entries_order_by_bound_then_tie() {
        let a = CutEntry::new(1.0, 1, 2, 0, VplKind::Surface, 0);
        let b = CutEntry::new(2.0, 1, 2, 0, VplKind::Surface, 1);
        let mut h = BinaryHeap::from(vec![a, b]);
        assert_eq!(h.pop().map(|e| e.id), Some(1));
    }
}
