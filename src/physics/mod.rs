//! Physics of tricut (docs/design.md §1): the dipole diffusion BSSRDF of Jensen, Marschner, Levoy
//! and Hanrahan, "A Practical Model for Subsurface Light Transport", SIGGRAPH 2001
//! ([`dipole`]), the dielectric Fresnel terms it is wrapped in ([`fresnel`]), and the measured
//! materials of that paper ([`presets`]).
//!
//! Units: every coefficient handed to [`Dipole::new`] is already in inverse *scene* units
//! (`σ_mm · mm_per_unit`); R_d comes back in 1/scene-unit². Kernels are f32, references and
//! closed forms f64 (docs/design.md §7).

pub mod dipole;
pub mod fresnel;
pub mod presets;

pub use dipole::Dipole;
pub use fresnel::{
    diffuse_fresnel_reflectance, fresnel_reflectance, fresnel_reflectance_f64, fresnel_transmittance,
    fresnel_transmittance_f64,
};
pub use presets::{PRESETS, Preset, find_preset, preset_names};

/// Rec. 709 / sRGB luminance weights, used everywhere a colour becomes one number
/// (error measures, lit-pixel test, refinement priorities).
pub const LUMINANCE: [f32; 3] = [0.2126, 0.7152, 0.0722];

/// Luminance of a linear RGB triple with [`LUMINANCE`] weights.
#[inline]
#[must_use]
pub fn luminance(rgb: [f32; 3]) -> f32 {
    LUMINANCE[0] * rgb[0] + LUMINANCE[1] * rgb[1] + LUMINANCE[2] * rgb[2]
}

/// f64 version of [`luminance`] (pixel sums and variances are f64). The weights are the f64
/// values of the decimal constants, not widened f32s, so `luminance_f64([1.0; 3])` is 1 within
/// an ulp.
#[inline]
#[must_use]
pub fn luminance_f64(rgb: [f64; 3]) -> f64 {
    LUMINANCE_F64[0] * rgb[0] + LUMINANCE_F64[1] * rgb[1] + LUMINANCE_F64[2] * rgb[2]
}

/// [`LUMINANCE`] as the f64 values of its decimal constants (what [`luminance_f64`] weighs by).
pub const LUMINANCE_F64: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// `rgb / lum(rgb)` per channel: the colour of a VPL's sample weight `Φ_k / lum(Φ_k)`, whose
/// luminance is one (docs/design.md §2.2), or `None` when the luminance is not `> 0`. The
/// luminance and the quotient are f64, with [`luminance_f64`] — the same luminance as the light
/// trees' prefix sums, which the estimate multiplies back — so the result is finite (every
/// channel of a non-negative `rgb` is at most 1/0.0722) and accurate for any finite `rgb`,
/// subnormal f32 included. The f32 form `G F_t / lum Φ` it replaces overflowed to ∞ for a
/// VPL of lum Φ ≈ 1e-40 (found by tests/stress.rs: a 1e-40 W/sr point light gave ∞ triplet
/// estimates), and an f32 luminance of a subnormal keeps only a few bits.
#[inline]
#[must_use]
pub fn per_unit_luminance(rgb: [f32; 3]) -> Option<[f32; 3]> {
    let rgb = rgb.map(f64::from);
    let lum = luminance_f64(rgb);
    (lum > 0.0 && lum.is_finite()).then(|| rgb.map(|c| (c / lum) as f32))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn luminance_of_white_is_one() {
        // Weights sum to 1 in decimal; rounding of three products and two sums: a few ulps.
        assert!((luminance([1.0; 3]) - 1.0).abs() <= 2.0 * f32::EPSILON);
        assert!((luminance_f64([1.0; 3]) - 1.0).abs() <= 2.0 * f64::EPSILON);
    }

    #[test]
    fn luminance_of_black_is_zero() {
        assert_eq!(luminance([0.0; 3]), 0.0);
        assert_eq!(luminance_f64([0.0; 3]), 0.0);
    }

    #[test]
    fn per_unit_luminance_is_finite_with_unit_luminance_down_to_subnormals() {
        for rgb in [
            [0.3_f32, 1.7, 0.05],
            [1e-40, 2e-40, 5e-41],
            [1e-45, 0.0, 0.0],
            [3e38, 3e38, 3e38],
            [0.0, 0.0, 1.0],
        ] {
            let w = per_unit_luminance(rgb).expect("positive luminance");
            assert!(w.iter().all(|c| c.is_finite() && *c >= 0.0), "{rgb:?}: {w:?}");
            // f32 rounding of three quotients, then three products and two sums.
            assert!(
                (f64::from(luminance(w)) - 1.0).abs() < 1e-6,
                "{rgb:?}: lum {}",
                luminance(w)
            );
        }
        assert_eq!(per_unit_luminance([0.0; 3]), None);
    }

    #[test]
    fn luminance_f32_and_f64_agree() {
        let rgb = [0.3_f32, 1.7, 0.05];
        let l64 = luminance_f64(rgb.map(f64::from));
        // f32 weights and arithmetic: relative error a few times 6e-8.
        assert!((f64::from(luminance(rgb)) - l64).abs() < 1e-6 * l64);
    }
}
