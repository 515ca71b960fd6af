//! The subsurface sum `Σ_i w_i K(|x_i − x_s|², A_i)` over a column of points (docs/design.md §1),
//! with K the kernel [`Dipole::rd_point`] (R_d, integrated over a point's own area when the
//! shading point is within two spacings of it), in lanes: squared distances and R_d of a block
//! of 16 points are computed as straight-line loops over the block, which rustc vectorises
//! (packed `sqrtps`/`divps`/`mulps` in the R_d kernel); the few lanes inside a point's near
//! field are then recomputed with the near-field kernel, and each block's products are added
//! to f64 accumulators.
//!
//! Figure behind the layout (2026-12-14, 2-core x86-64 VM, marble bunny 128² × 4 spp, 16,384
//! irradiance points): the per-point loop with `Dipole::rd` and f64 products ran the reference's
//! subsurface sums at 46 M R_d/s; this blocked form is measured in `benches/rd.rs`. Per-lane
//! f64 accumulators instead of one running sum per channel: 165.8 → 150.3 µs per sum of 16,384
//! points (criterion medians, `cargo bench --bench rd -- rd_weighted_sum`, 2026-12-18, 2-core
//! AMD EPYC VM, quiet, at c220590); the rest of the time is the six poles' sqrt, divide and exp.

use crate::physics::Dipole;
use crate::physics::dipole::NEAR_FIELD_SPACINGS;

/// Lanes per block.
pub const LANES: usize = 16;

/// `Σ_i w_c[i] K_c(|p_i − xs|², area[i])` per channel `c` ([`Dipole::rd_point`]), f64
/// accumulation block by block in index order (so the result does not depend on threads).
///
/// Compiled also for AVX-512 and AVX2 (the AVX-512 and AVX2 feature sets) and picked at run time by the CPU
/// (`multiversion`): the lanes become 16 or 8 wide instead of SSE's 4. Rust never fuses a
/// multiply and an add by itself, so every version computes the same bits.
#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2+avx+fma+sse4.2+sse4.1+ssse3+sse3",
    "x86_64+avx2+avx+fma+sse4.2+sse4.1+ssse3+sse3"
))]
#[must_use]
pub fn rd_weighted_sum(
    dipole: &Dipole,
    xs: [f32; 3],
    x: &[f32],
    y: &[f32],
    z: &[f32],
    area: &[f32],
    w: [&[f64]; 3],
) -> [f64; 3] {
    weighted_sums(dipole, xs, x, y, z, area, w)
}

/// [`rd_weighted_sum`] over nine weight columns at once, column `q` weighted by channel `q % 3`
/// of the kernel: the sum and two more weightings of it for the discretisation estimate, for
/// one kernel evaluation per point. Each column's sum has the bits `rd_weighted_sum` gives it.
#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2+avx+fma+sse4.2+sse4.1+ssse3+sse3",
    "x86_64+avx2+avx+fma+sse4.2+sse4.1+ssse3+sse3"
))]
#[must_use]
pub fn rd_weighted_sum9(
    dipole: &Dipole,
    xs: [f32; 3],
    x: &[f32],
    y: &[f32],
    z: &[f32],
    area: &[f32],
    w: [&[f64]; 9],
) -> [f64; 9] {
    weighted_sums(dipole, xs, x, y, z, area, w)
}

/// The body of both kernels: `K` weight columns, column `q` by channel `q % 3`.
#[inline(always)]
fn weighted_sums<const K: usize>(
    dipole: &Dipole,
    xs: [f32; 3],
    x: &[f32],
    y: &[f32],
    z: &[f32],
    area: &[f32],
    w: [&[f64]; K],
) -> [f64; K] {
    let n = x.len();
    debug_assert!(y.len() == n && z.len() == n && area.len() == n && w.iter().all(|c| c.len() == n));
    // One f64 accumulator per lane and column: lane j sums points j, j + 16, j + 32, … so the
    // products vectorise (a single running sum per column is a serial chain of f64 adds,
    // which rustc must keep in order).
    let mut lane = [[0.0f64; LANES]; K];
    let mut r2 = [0.0f32; LANES];
    let mut rd = [[0.0f32; LANES]; 3];
    let near = NEAR_FIELD_SPACINGS * NEAR_FIELD_SPACINGS;
    let mut start = 0;
    while start < n {
        let m = LANES.min(n - start);
        let (bx, by, bz) = (&x[start..start + m], &y[start..start + m], &z[start..start + m]);
        let ba = &area[start..start + m];
        let mut any_near = false;
        for j in 0..m {
            let (dx, dy, dz) = (bx[j] - xs[0], by[j] - xs[1], bz[j] - xs[2]);
            r2[j] = dx * dx + dy * dy + dz * dz;
            any_near |= r2[j] < near * ba[j];
        }
        for (c, rd) in rd.iter_mut().enumerate() {
            for j in 0..m {
                rd[j] = dipole.rd_channel(c, r2[j]);
            }
        }
        if any_near {
            for j in 0..m {
                if r2[j] < near * ba[j] {
                    let k = dipole.rd_point(r2[j], ba[j]);
                    for c in 0..3 {
                        rd[c][j] = k[c];
                    }
                }
            }
        }
        for (q, lane) in lane.iter_mut().enumerate() {
            let (rd, wq) = (&rd[q % 3], &w[q][start..start + m]);
            for j in 0..m {
                lane[j] += f64::from(rd[j]) * wq[j];
            }
        }
        start += m;
    }
    // Lanes in index order: a fixed order, so the sum is the same bits on every run.
    lane.map(|l| l.iter().sum())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::find_preset;

    #[test]
    fn rd_weighted_sum_matches_scalar_loop() {
        let d = Dipole::from_preset(find_preset("marble").unwrap(), 1.0).unwrap();
        let n = 37; // not a multiple of the lane count: exercises the tail block
        let x: Vec<f32> = (0..n).map(|i| i as f32 * 0.1).collect();
        let y: Vec<f32> = (0..n).map(|i| (i as f32 * 0.7).sin()).collect();
        let z = vec![0.5f32; n];
        let w: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        // Areas such that some points are in their near field and some are not.
        let a: Vec<f32> = (0..n).map(|i| if i % 3 == 0 { 0.05 } else { 1e-4 }).collect();
        let got = rd_weighted_sum(&d, [0.2, 0.0, 0.1], &x, &y, &z, &a, [&w, &w, &w]);
        for c in 0..3 {
            let want: f64 = (0..n)
                .map(|i| {
                    let r2 = (x[i] - 0.2).powi(2) + y[i].powi(2) + (z[i] - 0.1).powi(2);
                    f64::from(d.rd_point(r2, a[i])[c]) * w[i]
                })
                .sum();
            // Same f32 terms; only the f64 summation order differs (blocks vs one chain).
            assert!((got[c] - want).abs() <= 1e-12 * want.abs());
        }
    }

    #[test]
    fn rd_weighted_sum_of_nothing_is_zero() {
        let d = Dipole::from_preset(find_preset("marble").unwrap(), 1.0).unwrap();
        assert_eq!(
            rd_weighted_sum(&d, [0.0; 3], &[], &[], &[], &[], [&[], &[], &[]]),
            [0.0; 3]
        );
    }
}
