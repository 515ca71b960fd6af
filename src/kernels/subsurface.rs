//! The subsurface sum `Σ_i w_i R_d(|x_i − x_s|)` over a column of points (docs/design.md §1), in
//! lanes: squared distances and R_d of a block of 16 points are computed as straight-line
//! loops over the block, which rustc vectorises (packed `sqrtps`/`divps`/`mulps` in the R_d
//! kernel), and each block's products are added to f64 accumulators.
//!
//! Figure behind the layout (2026-12-14, 2-core x86-64 VM, marble bunny 128² × 4 spp, 16,384
//! irradiance points): the per-point loop with `Dipole::rd` and f64 products ran the reference's
//! subsurface sums at 46 M R_d/s; this blocked form is measured in `benches/`.

use crate::physics::Dipole;

/// Lanes per block.
pub const LANES: usize = 16;

/// `Σ_i w_c[i] R_d,c(|p_i − xs|)` per channel `c`, f64 accumulation block by block in index
/// order (so the result does not depend on threads).
#[must_use]
pub fn rd_weighted_sum(dipole: &Dipole, xs: [f32; 3], x: &[f32], y: &[f32], z: &[f32], w: [&[f64]; 3]) -> [f64; 3] {
    let n = x.len();
    debug_assert!(y.len() == n && z.len() == n && w.iter().all(|c| c.len() == n));
    let mut acc = [0.0f64; 3];
    let mut r2 = [0.0f32; LANES];
    let mut rd = [0.0f32; LANES];
    let mut start = 0;
    while start < n {
        let m = LANES.min(n - start);
        let (bx, by, bz) = (&x[start..start + m], &y[start..start + m], &z[start..start + m]);
        for j in 0..m {
            let (dx, dy, dz) = (bx[j] - xs[0], by[j] - xs[1], bz[j] - xs[2]);
            r2[j] = dx * dx + dy * dy + dz * dz;
        }
        for c in 0..3 {
            for j in 0..m {
                rd[j] = dipole.rd_channel(c, r2[j]);
            }
            let wc = &w[c][start..start + m];
            let mut s = 0.0f64;
            for j in 0..m {
                s += f64::from(rd[j]) * wc[j];
            }
            acc[c] += s;
        }
        start += m;
    }
    acc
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
        let got = rd_weighted_sum(&d, [0.2, 0.0, 0.1], &x, &y, &z, [&w, &w, &w]);
        for c in 0..3 {
            let want: f64 = (0..n)
                .map(|i| {
                    let r2 = (x[i] - 0.2).powi(2) + y[i].powi(2) + (z[i] - 0.1).powi(2);
                    f64::from(d.rd_channel(c, r2)) * w[i]
                })
                .sum();
            // Same f32 terms; only the f64 summation order differs (blocks vs one chain).
            assert!((got[c] - want).abs() <= 1e-12 * want.abs());
        }
    }

    #[test]
    fn rd_weighted_sum_of_nothing_is_zero() {
        let d = Dipole::from_preset(find_preset("marble").unwrap(), 1.0).unwrap();
        assert_eq!(rd_weighted_sum(&d, [0.0; 3], &[], &[], &[], [&[], &[], &[]]), [0.0; 3]);
    }
}
