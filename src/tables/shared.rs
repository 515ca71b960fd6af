//! The shared irradiance table of the triplet method's shared mode (docs/design.md §2.8): per
//! irradiance point, a few independent estimates of its irradiance `E_i` made once for the
//! whole frame, the weights that the pixels' triplets (I, S) draw points by, and the exact
//! `E_i` of the few points a pixel needs exactly, made when first asked for.
//!
//! Every entry is a pure function of the point, the scene and the seed, so pixels that read it
//! in any order, on any thread, get the same values: sharing changes cost, never the image.

use std::sync::OnceLock;

use crate::physics::luminance_f64;

/// `Rᵀ M R` of a packed symmetric `M`, `[m00, m11, m22, m01, m02, m12]`: the layout in which
/// the cuts of `kernels::point_cut` give `M` and [`DeepEstimate::m`] and
/// [`SharedIrradiance::m`] store it.
#[inline]
#[must_use]
pub fn quadratic_form(m: &[f64; 6], r: [f64; 3]) -> f64 {
    let q = m[0] * r[0] * r[0]
        + m[1] * r[1] * r[1]
        + m[2] * r[2] * r[2]
        + 2.0 * (m[3] * r[0] * r[1] + m[4] * r[0] * r[2] + m[5] * r[1] * r[2]);
    q.max(0.0)
}

/// The table (tree order of the irradiance trees).
#[derive(Debug, Default)]
pub struct SharedIrradiance {
    /// Estimates per point (`streams` ≥ 1).
    pub streams: u32,
    /// `h[i · streams + q] = A_i Ê_i^(q) / w_i`, RGB: estimate `q` of point `i`'s irradiance
    /// times its area, over its sampling weight (so a sample of a triplet (I, S) is
    /// `W_S Φ_I · R_d · h`, with `Φ_I = Σ_{i∈I} w_i`).
    pub h: Vec<[f32; 3]>,
    /// `prefix[i] = Σ_{j<i} w_j`, `len = points + 1`: the sampling weights
    /// `w_i = A_i · lum(Ē_i)`, `Ē_i` the mean of the point's estimates.
    pub prefix: Vec<f64>,
    /// Per point, the bound of the variance of the mean of its estimates, on the scale of
    /// `h`: `Rᵀ m_i R / 4` bounds the variance of `lum(R ⊙ h̄_i)`, `h̄_i` the mean of the
    /// point's `h` (`M` of its cut, `kernels::point_cut`, times `(A_i/w_i)²/streams`;
    /// packed like `M`).
    pub m: Vec<[f64; 6]>,
    /// Per irradiance-tree node, the largest `Ē_c / lum(Ē)` per channel over its points
    /// (`[1, 1, 1]` for a point that saw no light): the colour weighting of the node's
    /// luminance bound, as the light trees' `chroma` is for VPL clusters.
    pub chroma: Vec<[f32; 3]>,
    /// Clusters in the cut of each level of deep estimates, ascending ([`Self::deep_ladder`];
    /// empty: a leaf pair goes straight to the exact `E_i`).
    pub deep_cuts: Vec<u32>,
    /// Per level, per point, the deep estimate of `E_i`
    /// (`kernels::point_cut::deep_estimate`), made when a pixel first needs it. A level's
    /// slots are allocated when a pixel first needs one of them, and each estimate is boxed:
    /// with levels that double there can be a dozen or more, most slots stay empty, and an
    /// empty slot costs 16 bytes instead of the estimate's 80 (a million points over 17
    /// levels would otherwise hold 1.4 GB of empty slots).
    pub deep: Vec<DeepLevel>,
    /// `E_i` summed over every VPL (with visibility), made when a pixel first needs it.
    pub exact: Vec<OnceLock<[f64; 3]>>,
}

/// One level of deep estimates: a slot per point, allocated on first use.
pub type DeepLevel = OnceLock<Vec<OnceLock<Box<DeepEstimate>>>>;

/// One estimate of a point's irradiance over a deep cut, and the bound of its variance
/// (`kernels::point_cut`, module docs).
#[derive(Debug, Clone, Copy, Default)]
pub struct DeepEstimate {
    /// `Ê_i`, RGB.
    pub e: [f64; 3],
    /// `M`, packed: `Rᵀ M R / 4` bounds the variance of `lum(R ⊙ Ê_i)`.
    pub m: [f64; 6],
}

impl SharedIrradiance {
    /// The cuts of the deep levels for a first cut of `first` clusters and `vpls` VPLs: `first`,
    /// then twice the last while that is at most `vpls / 8` (a deep estimate costs up to one
    /// ray and one refinement step per cluster, an exact gather one ray per VPL the point
    /// faces). Empty for `first = 0`. A point climbs only as far as its pairs need, so small
    /// steps waste little: a point that needs 600 clusters stops at 1,024, where steps of 16
    /// sent it from 256 to the exact gather.
    ///
    /// Measured 2026-12-22 (2-core AMD EPYC VM, `farm-bench -n 3`, A/B in turn, ε = 0.02,
    /// medians): cornell-marble-256 took 0.816× the CPU time with steps of 2 (levels 256 to
    /// 2,048) as with steps of 16 (one level, 5,960 exact gathers; rays per pixel 1,640 →
    /// 1,068, within ε 0.990 both ways); room-skin-256 1.02× (0.95–1.04 over the pairs). Before
    /// that, one run each on cornell-marble-256: steps of 16 under a quarter of the VPLs (levels
    /// 256 and 4,096) took 58.6 CPU s against 58.1, the 4,096 cuts' refinement eating what
    /// the rays saved; steps of 4 (256 and 1,024) 50.5 against 59.5.
    #[must_use]
    pub fn deep_ladder(first: u32, vpls: usize) -> Vec<u32> {
        let mut cuts = Vec::new();
        if first == 0 {
            return cuts;
        }
        cuts.push(first);
        while let Some(next) = cuts.last().and_then(|c| c.checked_mul(2)) {
            if next as usize > vpls / 8 {
                break;
            }
            cuts.push(next);
        }
        cuts
    }

    /// Points in the table.
    #[must_use]
    pub fn len(&self) -> usize {
        self.exact.len()
    }

    /// Empty slots for the deep levels of [`Self::deep_cuts`] (none allocated yet).
    #[must_use]
    pub fn empty_deep_levels(levels: usize) -> Vec<DeepLevel> {
        (0..levels).map(|_| OnceLock::new()).collect()
    }

    /// The slot of point `i`'s deep estimate at `level` (allocating the level's slots the first
    /// time any is asked for).
    ///
    /// # Panics
    /// If `level` or `i` is out of range.
    #[must_use]
    pub fn deep_slot(&self, level: usize, i: usize) -> &OnceLock<Box<DeepEstimate>> {
        let n = self.len();
        &self.deep[level].get_or_init(|| (0..n).map(|_| OnceLock::new()).collect())[i]
    }

    /// Point `i`'s deep estimate at `level`, if a pixel has made it.
    #[must_use]
    pub fn deep_estimate(&self, level: usize, i: usize) -> Option<&DeepEstimate> {
        self.deep.get(level)?.get()?.get(i)?.get().map(|b| &**b)
    }

    /// Deep estimates made per level.
    #[must_use]
    pub fn deep_made(&self) -> Vec<u64> {
        self.deep
            .iter()
            .map(|level| {
                level
                    .get()
                    .map_or(0, |s| s.iter().filter(|e| e.get().is_some()).count() as u64)
            })
            .collect()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.exact.is_empty()
    }

    /// `Φ` of the point range `[begin, end)`: the sum of its sampling weights.
    #[inline]
    #[must_use]
    pub fn phi(&self, begin: u32, end: u32) -> f64 {
        self.prefix[end as usize] - self.prefix[begin as usize]
    }

    /// Sampling weight `w_i` of point `i`.
    #[inline]
    #[must_use]
    pub fn weight(&self, i: u32) -> f64 {
        self.phi(i, i + 1)
    }

    /// `h` of estimate `q` of point `i`.
    #[inline]
    #[must_use]
    pub fn h(&self, i: u32, q: u32) -> [f32; 3] {
        self.h[(i * self.streams + q) as usize]
    }

    /// `V_i` at the pair's `R_d` `r` (docs/design.md §2.8; point `i`'s table noise adds
    /// `W_S² w_i² V_i` to a sampled shared pair over it): the variance of
    /// `lum(r ⊙ h̄_i)` over the table's randomness, estimated from the spread of the point's
    /// estimates (unbiased; 0 with one estimate), but at least `floor²` times its bound
    /// `rᵀ m_i r / 4`, which also covers bright VPLs that none of the estimates drew.
    #[inline]
    #[must_use]
    pub fn table_variance(&self, i: u32, r: [f32; 3], floor: f64) -> f64 {
        let q = self.streams as usize;
        let r = r.map(f64::from);
        let bound = if floor > 0.0 {
            floor * floor * quadratic_form(&self.m[i as usize], r) / 4.0
        } else {
            0.0
        };
        if q < 2 {
            return bound;
        }
        let (mut sum, mut sq) = (0.0f64, 0.0f64);
        for h in &self.h[i as usize * q..(i as usize + 1) * q] {
            let y = luminance_f64(std::array::from_fn(|c| r[c] * f64::from(h[c])));
            sum += y;
            sq += y * y;
        }
        let qf = q as f64;
        let spread = ((sq - sum * sum / qf) / (qf - 1.0)).max(0.0) / qf;
        spread.max(bound)
    }

    /// Checks the lengths and that every value is finite and ≥ 0.
    pub fn validate(&self, points: usize, nodes: usize) -> Result<(), String> {
        let n = self.len();
        if n != points || self.h.len() != n * self.streams as usize || self.prefix.len() != n + 1 {
            return Err(format!(
                "shared irradiance: {n} points, {} estimates at {} streams, {} prefix entries for {points} points",
                self.h.len(),
                self.streams,
                self.prefix.len()
            ));
        }
        let level_len = |d: &DeepLevel| d.get().map_or(n, Vec::len);
        if self.deep.len() != self.deep_cuts.len() || self.deep.iter().any(|d| level_len(d) != n) {
            return Err(format!(
                "shared irradiance: {} deep levels of {:?} entries for {} cuts and {n} points",
                self.deep.len(),
                self.deep.iter().map(level_len).collect::<Vec<_>>(),
                self.deep_cuts.len()
            ));
        }
        if self.m.len() != n {
            return Err(format!(
                "shared irradiance: {} variance bounds for {n} points",
                self.m.len()
            ));
        }
        if let Some(i) = self
            .m
            .iter()
            .position(|m| !m.iter().all(|v| v.is_finite()) || m[..3].iter().any(|v| *v < 0.0))
        {
            return Err(format!(
                "shared irradiance: variance bound of point {i} is {:?}",
                self.m[i]
            ));
        }
        if self.chroma.len() != nodes {
            return Err(format!(
                "shared irradiance: {} node colours for {nodes} nodes",
                self.chroma.len()
            ));
        }
        if let Some(q) = self
            .h
            .iter()
            .position(|h| !h.iter().all(|v| v.is_finite() && *v >= 0.0))
        {
            return Err(format!("shared irradiance: estimate {q} is {:?}", self.h[q]));
        }
        if let Some(i) = self
            .prefix
            .windows(2)
            .position(|w| !(w[1] >= w[0]) || !w[1].is_finite())
        {
            return Err(format!(
                "shared irradiance: weight prefix {} → {} at point {i} is not finite and non-decreasing",
                self.prefix[i],
                self.prefix[i + 1]
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::SharedIrradiance;

    /// The spread term is the unbiased variance of the mean of the point's estimates, the
    /// bound term `floor² rᵀ m r / 4`, and the larger of the two counts.
    #[test]
    fn table_variance_is_the_spread_of_the_mean_or_the_floor_of_its_bound() {
        let lum = |v: [f64; 3]| crate::physics::luminance_f64(v);
        let table = SharedIrradiance {
            streams: 2,
            h: vec![[1.0, 2.0, 3.0], [3.0, 2.0, 1.0], [0.5, 0.5, 0.5], [0.5, 0.5, 0.5]],
            prefix: vec![0.0, 1.0, 2.0],
            m: vec![[4.0, 0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]],
            ..SharedIrradiance::default()
        };
        let r = [1.0f32, 0.5, 0.25];
        // Point 0: y = lum(r ⊙ h) per estimate; the mean of two has variance (y0 − y1)²/4.
        let y0 = lum([1.0, 1.0, 0.75]);
        let y1 = lum([3.0, 1.0, 0.25]);
        let spread = (y0 - y1) * (y0 - y1) / 4.0;
        assert!((table.table_variance(0, r, 0.0) - spread).abs() <= 1e-12 * spread);
        // The bound at floor 1: rᵀ m r / 4 = 4 · 1 / 4 = 1, above the spread (0.09).
        assert!(spread < 1.0);
        assert!((table.table_variance(0, r, 1.0) - 1.0).abs() < 1e-12);
        // Equal estimates: no spread, only the floor's share of the bound.
        assert_eq!(table.table_variance(1, r, 0.0), 0.0);
        let b = 0.01 * (1.0 + 0.25 + 0.0625) / 4.0;
        assert!((table.table_variance(1, r, 0.1) - b).abs() < 1e-15);
    }

    #[test]
    fn deep_ladder_doubles_up_to_an_eighth_of_the_vpls() {
        assert!(SharedIrradiance::deep_ladder(0, 1 << 20).is_empty());
        assert_eq!(SharedIrradiance::deep_ladder(256, 16_384), vec![256, 512, 1024, 2048]);
        assert_eq!(SharedIrradiance::deep_ladder(256, 16_383), vec![256, 512, 1024]);
        assert_eq!(
            SharedIrradiance::deep_ladder(256, 131_072),
            vec![256, 512, 1024, 2048, 4096, 8192, 16_384]
        );
        assert_eq!(SharedIrradiance::deep_ladder(256, 10_000_000).last(), Some(&1_048_576));
        // The first level is kept even above an eighth of the VPLs (the user asked for it).
        assert_eq!(SharedIrradiance::deep_ladder(256, 100), vec![256]);
        // No overflow at the top of u32.
        assert_eq!(SharedIrradiance::deep_ladder(1 << 31, usize::MAX), vec![1 << 31]);
    }
}
