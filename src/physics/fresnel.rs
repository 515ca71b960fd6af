//! Dielectric Fresnel terms for light crossing a smooth boundary from air (index 1) into a
//! material of relative index η, and the diffuse Fresnel reflectance F_dr of the dipole.
//!
//! The exact unpolarised reflectance follows docs/design.md, Appendix "Fresnel" (the usual
//! s/p decomposition written with `s = sqrt(η² − 1 + c²)`, which is `η cos θ_t` by Snell's law):
//!
//! ```text
//! r_s = ((c − s)/(c + s))²     r_p = ((η² c − s)/(η² c + s))²     F_r = (r_s + r_p)/2
//! ```
//!
//! Domain and guards (docs/design.md §1 accepts 1 ≤ η ≤ 3):
//! * the cosine is clamped to [0, 1] first; a NaN cosine is treated as 0 (grazing, so
//!   F_t = 0 and a broken sample contributes nothing instead of a NaN);
//! * η ≤ 1 (and a NaN η) is treated as an index-matched boundary: F_r = 0, F_t = 1 exactly.
//!   At η = 1 the formula is 0/0 at c = 0, and for a tiny c it would lose `c²` to underflow, so
//!   the case is decided before the formula. `Dipole::new` rejects η < 1 anyway.
//!
//! Light leaving the material toward the camera uses the same F_t(η, cos θ_o) by reciprocity,
//! as in Jensen et al. 2001.

/// Unpolarised dielectric Fresnel reflectance, air → index `eta`, incident cosine `cos_i`
/// (clamped to [0, 1]; NaN counts as 0). `eta <= 1` (or NaN) → 0.
#[inline]
#[must_use]
pub fn fresnel_reflectance(eta: f32, cos_i: f32) -> f32 {
    if eta.is_nan() || eta <= 1.0 {
        return 0.0;
    }
    // Not `clamp`, which passes NaN through: here a NaN cosine fails `> 0` and becomes 0.
    let c = if cos_i > 0.0 { cos_i.min(1.0) } else { 0.0 };
    // η² − 1 as (η − 1)(η + 1): exact-ish for η just above 1, where η² − 1 cancels.
    let s = ((eta - 1.0) * (eta + 1.0) + c * c).sqrt();
    // c + s ≥ sqrt(η² − 1) > 0 for η > 1, so neither ratio divides by zero.
    let rs = (c - s) / (c + s);
    let e2c = eta * eta * c;
    let rp = (e2c - s) / (e2c + s);
    0.5 * (rs * rs + rp * rp)
}

/// `1 − fresnel_reflectance(eta, cos_i)`, in [0, 1]. `eta == 1` → exactly 1.0.
#[inline]
#[must_use]
pub fn fresnel_transmittance(eta: f32, cos_i: f32) -> f32 {
    1.0 - fresnel_reflectance(eta, cos_i)
}

/// f64 version of [`fresnel_reflectance`], for references and closed-form checks.
#[inline]
#[must_use]
pub fn fresnel_reflectance_f64(eta: f64, cos_i: f64) -> f64 {
    if eta.is_nan() || eta <= 1.0 {
        return 0.0;
    }
    let c = if cos_i > 0.0 { cos_i.min(1.0) } else { 0.0 };
    let s = ((eta - 1.0) * (eta + 1.0) + c * c).sqrt();
    let rs = (c - s) / (c + s);
    let e2c = eta * eta * c;
    let rp = (e2c - s) / (e2c + s);
    0.5 * (rs * rs + rp * rp)
}

/// f64 version of [`fresnel_transmittance`].
#[inline]
#[must_use]
pub fn fresnel_transmittance_f64(eta: f64, cos_i: f64) -> f64 {
    1.0 - fresnel_reflectance_f64(eta, cos_i)
}

/// Diffuse Fresnel reflectance F_dr: the hemispherically averaged internal reflectance, as the
/// polynomial fit of Egan & Hilgeman (1979) quoted by Jensen et al. 2001 (docs/design.md §1):
/// `F_dr = −1.440/η² + 0.710/η + 0.668 + 0.0636 η`. Meant for 1 ≤ η ≤ 3; note the fit is not 0
/// at η = 1 (it gives 0.0016), which is the fit's error, kept for agreement with the literature.
#[inline]
#[must_use]
pub fn diffuse_fresnel_reflectance(eta: f64) -> f64 {
    -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta
}

#[cfg(test)]
mod tests {
    use super::*;

    /// η grid over the accepted range [1, 3].
    fn etas() -> impl Iterator<Item = f64> {
        (0..=40).map(|i| 1.0 + 0.05 * f64::from(i))
    }

    #[test]
    fn fresnel_transmittance_at_normal_incidence_matches_closed_form() {
        for eta in etas() {
            let want = 1.0 - ((eta - 1.0) / (eta + 1.0)).powi(2);
            // f64: a handful of roundings on O(1) values, so 1e-15 absolute.
            assert!((fresnel_transmittance_f64(eta, 1.0) - want).abs() < 1e-15, "eta {eta}");
            // f32: the same roundings at f32 epsilon (6e-8), a few of them: 1e-6.
            let got = fresnel_transmittance(eta as f32, 1.0);
            assert!((f64::from(got) - want).abs() < 1e-6, "eta {eta}: {got} vs {want}");
        }
    }

    #[test]
    fn fresnel_transmittance_on_grid_is_in_unit_interval_and_monotone_in_cosine() {
        for eta in etas() {
            let mut prev64 = -1.0;
            let mut prev32 = -1.0_f32;
            for j in 0..=1000 {
                let c = f64::from(j) / 1000.0;
                let t64 = fresnel_transmittance_f64(eta, c);
                let t32 = fresnel_transmittance(eta as f32, c as f32);
                assert!((0.0..=1.0).contains(&t64), "eta {eta} c {c}: {t64}");
                assert!((0.0..=1.0).contains(&t32), "eta {eta} c {c}: {t32}");
                // Non-increasing in angle = non-decreasing in cosine. Slack: exact in f64 up to
                // rounding (1e-15); f32 may wobble by a few ulps of 1 (1e-6) between close cosines.
                assert!(t64 >= prev64 - 1e-15, "eta {eta} c {c}: {t64} < {prev64}");
                assert!(t32 >= prev32 - 1e-6, "eta {eta} c {c}: {t32} < {prev32}");
                prev64 = t64;
                prev32 = t32;
            }
        }
    }

    #[test]
    fn fresnel_transmittance_index_matched_is_exactly_one() {
        for c in [0.0, 1e-30, 1e-7, 0.3, 1.0, -0.5, 2.0, f32::NAN] {
            assert_eq!(fresnel_transmittance(1.0, c), 1.0, "c {c}");
            assert_eq!(fresnel_reflectance(1.0, c), 0.0, "c {c}");
            assert_eq!(fresnel_transmittance_f64(1.0, f64::from(c)), 1.0, "c {c}");
        }
    }

    #[test]
    fn fresnel_transmittance_at_grazing_is_zero() {
        for eta in etas().skip(1) {
            // At c = 0: r_s = r_p = (−s/s)² = 1 exactly, so F_t = 0 exactly.
            assert_eq!(fresnel_transmittance_f64(eta, 0.0), 0.0, "eta {eta}");
            assert_eq!(fresnel_transmittance(eta as f32, 0.0), 0.0, "eta {eta}");
        }
    }

    #[test]
    fn fresnel_reflectance_plus_transmittance_is_one() {
        for eta in etas() {
            for j in 0..=20 {
                let c = f64::from(j) / 20.0;
                // One subtraction of values in [0, 1]: the sum is 1 within an ulp of 1.
                let s64 = fresnel_reflectance_f64(eta, c) + fresnel_transmittance_f64(eta, c);
                assert!((s64 - 1.0).abs() <= f64::EPSILON, "eta {eta} c {c}");
                let (e, c) = (eta as f32, c as f32);
                let s32 = fresnel_reflectance(e, c) + fresnel_transmittance(e, c);
                assert!((s32 - 1.0).abs() <= f32::EPSILON, "eta {eta} c {c}");
            }
        }
    }

    #[test]
    fn fresnel_with_out_of_range_cosine_is_clamped_and_finite() {
        let eta = 1.5;
        assert_eq!(fresnel_transmittance(eta, -0.3), fresnel_transmittance(eta, 0.0));
        assert_eq!(fresnel_transmittance(eta, 7.0), fresnel_transmittance(eta, 1.0));
        assert_eq!(fresnel_transmittance(eta, f32::NAN), 0.0);
        assert_eq!(
            fresnel_transmittance(eta, f32::INFINITY),
            fresnel_transmittance(eta, 1.0)
        );
        assert_eq!(fresnel_transmittance(eta, f32::NEG_INFINITY), 0.0);
        assert_eq!(fresnel_transmittance_f64(1.5, f64::NAN), 0.0);
        // A NaN η is treated as index-matched rather than propagated.
        assert_eq!(fresnel_transmittance(f32::NAN, 0.5), 1.0);
    }

    #[test]
    fn diffuse_fresnel_reflectance_of_1_3_matches_jensen_value() {
        let f = diffuse_fresnel_reflectance(1.3);
        let a = (1.0 + f) / (1.0 - f);
        // Check values are quoted to 4 significant digits, so half a unit of the last digit.
        assert!((f - 0.4448).abs() < 5e-5, "F_dr {f}");
        assert!((a - 2.602).abs() < 5e-4, "A {a}");
    }
}
