//! The dipole diffusion profile R_d(r) of Jensen, Marschner, Levoy and Hanrahan, "A Practical
//! Model for Subsurface Light Transport", SIGGRAPH 2001 (the multiple-scattering term; the
//! single-scattering term is not used by tricut), with the closed-form integrals the renderer
//! needs for checks and for error bounds. Formulas as in docs/design.md §1:
//!
//! ```text
//! σ_t' = σ_s' + σ_a    α' = σ_s'/σ_t'    σ_tr = sqrt(3 σ_a σ_t')
//! F_dr = −1.440/η² + 0.710/η + 0.668 + 0.0636 η    A = (1 + F_dr)/(1 − F_dr)
//! z_r = 1/σ_t'    z_v = z_r (1 + 4A/3)    d_r,v = sqrt(r² + z_r,v²)
//! R_d(r) = α'/(4π) [ z_r (1 + σ_tr d_r) e^{−σ_tr d_r}/d_r³ + z_v (1 + σ_tr d_v) e^{−σ_tr d_v}/d_v³ ]
//! ```
//!
//! Two integrals over the plane have closed forms, because
//! `d/dd [−e^{−σ d}/d] = (1 + σ d) e^{−σ d}/d²` and `r dr = d dd`:
//!
//! ```text
//! ∫_{r>R} R_d dA = (α'/2) [ z_r e^{−σ_tr d_r(R)}/d_r(R) + z_v e^{−σ_tr d_v(R)}/d_v(R) ]     (tail)
//! ∫ R_d dA       = (α'/2) (1 + e^{−(4/3) A sqrt(3(1−α'))}) e^{−sqrt(3(1−α'))}               (total)
//! ```
//!
//! (the second is the first at R = 0, using σ_tr z_r = sqrt(3(1 − α'))); the total is the
//! expression Jensen et al. 2001 use to fit coefficients to a measured diffuse albedo.
//!
//! **Numerics of the f32 kernel** ([`Dipole::rd`]). Coefficients are accepted for
//! σ_t' ∈ [1e-15, 1e15] per scene unit, far beyond the 1e-3..1e10 of real materials in scenes
//! scaled by 1e-3..1e3. Each pole is evaluated as `((z/d)·(1/d)·(1/d))·(1 + x)·e^{−x}`,
//! `x = σ_tr d`: `z/d ≤ 1` and `1/d² ≤ 1/z_r² ≤ 1e30`, so no intermediate overflows f32 (a
//! naive `z/d³` would: `d³` underflows below d ≈ 1e-13). `x` is clamped to 87 with `min`, which
//! also turns the `0·∞` of spectralon (σ_tr = 0) at r² = ∞ into a finite number, and `e^{−x}`
//! at 87 is still a normal f32; `r² = ∞` gives `1/d = 0` and so R_d = 0. Everything stays in
//! f32 and is branch-free: `e^{−x}` is `exp_neg`, a Cephes-style polynomial with bit-level
//! 2ⁿ scaling, because `f32::exp` is a libm call that stops a loop over an r² column from
//! vectorising (about 2× slower, measured; the figure is at `exp_neg`). f64 internally was not
//! needed: the ordering above keeps f32 finite, and f32 agrees with [`Dipole::rd_f64`] to
//! ~1e-5 relative (tested). Bounds that must never be below the true value should widen an
//! f32 R_d by that much.

use super::fresnel::diffuse_fresnel_reflectance;
use super::presets::Preset;
use std::f64::consts::PI;

/// Accepted range of σ_t' = σ_s' + σ_a, per scene unit. Above it R_d(0) ~ σ_t'² leaves f32
/// range; below it z_v² does. Real materials at any sensible scene scale are far inside.
const SIGMA_T_RANGE: (f64, f64) = (1e-15, 1e15);

/// Largest exponent fed to [`exp_neg`]: e^{−87} ≈ 1.6e-38 is still a normal f32.
const X_MAX_F32: f32 = 87.0;
/// Same for f64 references: e^{−700} ≈ 1e-304 is normal; beyond it every R_d term underflows.
const X_MAX_F64: f64 = 700.0;

/// Jensen et al. 2001 dipole, precomputed per colour channel, coefficients already in inverse
/// scene units. Build it with [`Dipole::new`] (or [`Dipole::from_preset`]), which validates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dipole {
    /// Reduced albedo α' = σ_s'/σ_t'.
    pub alpha_prime: [f32; 3],
    /// Effective transport coefficient σ_tr = sqrt(3 σ_a σ_t'), 1/scene unit.
    pub sigma_tr: [f32; 3],
    /// Depth of the real source, z_r = 1/σ_t', scene units.
    pub z_r: [f32; 3],
    /// Height of the virtual source, z_v = z_r (1 + 4A/3), scene units.
    pub z_v: [f32; 3],
    /// Relative index of refraction.
    pub eta: f32,
    /// α'/(4π), the prefactor of R_d.
    pub scale: [f32; 3],

    /// f64 copies, for references and closed forms.
    pub alpha_prime_f64: [f64; 3],
    /// 1 − α' = σ_a/σ_t', computed from σ_a directly (no cancellation when α' ≈ 1).
    pub one_minus_alpha_f64: [f64; 3],
    pub sigma_tr_f64: [f64; 3],
    pub z_r_f64: [f64; 3],
    pub z_v_f64: [f64; 3],
    pub eta_f64: f64,
    /// Diffuse Fresnel reflectance F_dr(η).
    pub f_dr: f64,
    /// Internal-reflection parameter A = (1 + F_dr)/(1 − F_dr).
    pub boundary_a: f64,
}

impl Dipole {
    /// Builds the dipole from σ_s', σ_a in scene units⁻¹ (already multiplied by
    /// `mm_per_unit`) and the relative index η.
    ///
    /// # Errors
    /// A message naming the channel and value if any channel has a non-finite value,
    /// σ_a < 0, σ_s' < 0, σ_t' = σ_s' + σ_a ≤ 0 or outside [1e-15, 1e15] (f32 range of R_d),
    /// or if η is not in [1, 3] (docs/design.md §1: F_t is monotone there).
    pub fn new(sigma_s_prime: [f64; 3], sigma_a: [f64; 3], eta: f64) -> Result<Self, String> {
        for c in 0..3 {
            let (s, a) = (sigma_s_prime[c], sigma_a[c]);
            if !s.is_finite() {
                return Err(format!("sigma_s_prime[{c}] = {s} must be finite"));
            }
            if !a.is_finite() {
                return Err(format!("sigma_a[{c}] = {a} must be finite"));
            }
            if a < 0.0 {
                return Err(format!("sigma_a[{c}] = {a} must be >= 0"));
            }
            if s < 0.0 {
                return Err(format!("sigma_s_prime[{c}] = {s} must be >= 0"));
            }
            let t = s + a;
            if t <= 0.0 {
                return Err(format!("sigma_t'[{c}] = sigma_s_prime + sigma_a = {t} must be > 0"));
            }
            let (lo, hi) = SIGMA_T_RANGE;
            if !(lo..=hi).contains(&t) {
                return Err(format!(
                    "sigma_t'[{c}] = sigma_s_prime + sigma_a = {t} per scene unit must be in \
                     [{lo:e}, {hi:e}] (check mm_per_unit)"
                ));
            }
        }
        if !(1.0..=3.0).contains(&eta) {
            return Err(format!("eta = {eta} must be in [1, 3]"));
        }

        let f_dr = diffuse_fresnel_reflectance(eta);
        let boundary_a = (1.0 + f_dr) / (1.0 - f_dr);
        let mut d = Dipole {
            alpha_prime: [0.0; 3],
            sigma_tr: [0.0; 3],
            z_r: [0.0; 3],
            z_v: [0.0; 3],
            eta: eta as f32,
            scale: [0.0; 3],
            alpha_prime_f64: [0.0; 3],
            one_minus_alpha_f64: [0.0; 3],
            sigma_tr_f64: [0.0; 3],
            z_r_f64: [0.0; 3],
            z_v_f64: [0.0; 3],
            eta_f64: eta,
            f_dr,
            boundary_a,
        };
        for c in 0..3 {
            let (s, a) = (sigma_s_prime[c], sigma_a[c]);
            let t = s + a;
            let alpha = s / t;
            let z_r = 1.0 / t;
            let z_v = z_r * (1.0 + 4.0 * boundary_a / 3.0);
            let sigma_tr = (3.0 * a * t).sqrt();
            d.alpha_prime_f64[c] = alpha;
            d.one_minus_alpha_f64[c] = a / t;
            d.sigma_tr_f64[c] = sigma_tr;
            d.z_r_f64[c] = z_r;
            d.z_v_f64[c] = z_v;
            d.alpha_prime[c] = alpha as f32;
            d.sigma_tr[c] = sigma_tr as f32;
            d.z_r[c] = z_r as f32;
            d.z_v[c] = z_v as f32;
            d.scale[c] = (alpha / (4.0 * PI)) as f32;
        }
        Ok(d)
    }

    /// Builds the dipole of a measured material (coefficients in mm⁻¹) for a scene in which one
    /// unit is `mm_per_unit` millimetres.
    ///
    /// # Errors
    /// As [`Dipole::new`], e.g. when `mm_per_unit` puts σ_t' out of range.
    pub fn from_preset(preset: &Preset, mm_per_unit: f64) -> Result<Self, String> {
        Self::new(
            preset.sigma_s_prime.map(|v| v * mm_per_unit),
            preset.sigma_a.map(|v| v * mm_per_unit),
            preset.eta,
        )
    }

    /// R_d for one channel `c` (0..3) at squared distance `r2` (scene units²); 1/scene unit².
    /// Finite and ≥ 0 for every `r2`: negative and NaN `r2` count as 0 (the largest value, so a
    /// bound stays conservative), `r2 = ∞` gives 0. Agrees with [`Dipole::rd_f64`] to ~1e-5
    /// relative where neither pole has underflowed.
    #[inline]
    #[must_use]
    pub fn rd_channel(&self, c: usize, r2: f32) -> f32 {
        // `max` returns the non-NaN operand: NaN → 0.
        let r2 = r2.max(0.0);
        let tr = self.sigma_tr[c];
        self.scale[c] * (pole_f32(self.z_r[c], tr, r2) + pole_f32(self.z_v[c], tr, r2))
    }

    /// R_d per channel at squared distance `r2`; see [`Dipole::rd_channel`].
    #[inline]
    #[must_use]
    pub fn rd(&self, r2: f32) -> [f32; 3] {
        [self.rd_channel(0, r2), self.rd_channel(1, r2), self.rd_channel(2, r2)]
    }

    /// Largest channel of R_d at `r2` (for error bounds).
    #[inline]
    #[must_use]
    pub fn rd_max(&self, r2: f32) -> f32 {
        let [a, b, c] = self.rd(r2);
        a.max(b).max(c)
    }

    /// f64 reference of [`Dipole::rd`] (libm `exp`, f64 coefficients), same guards.
    #[must_use]
    pub fn rd_f64(&self, r2: f64) -> [f64; 3] {
        let r2 = r2.max(0.0);
        std::array::from_fn(|c| {
            let tr = self.sigma_tr_f64[c];
            let k = self.alpha_prime_f64[c] / (4.0 * PI);
            k * (pole_f64(self.z_r_f64[c], tr, r2) + pole_f64(self.z_v_f64[c], tr, r2))
        })
    }

    /// Closed-form total diffuse reflectance ∫ R_d dA per channel:
    /// `(α'/2)(1 + e^{−(4/3) A sqrt(3(1−α'))}) e^{−sqrt(3(1−α'))}` (docs/design.md §1).
    #[must_use]
    pub fn total_reflectance(&self) -> [f64; 3] {
        let a = self.boundary_a;
        std::array::from_fn(|c| {
            let s = (3.0 * self.one_minus_alpha_f64[c]).sqrt();
            0.5 * self.alpha_prime_f64[c] * (1.0 + (-(4.0 / 3.0) * a * s).exp()) * (-s).exp()
        })
    }

    /// Closed-form tail ∫_{r>R} R_d dA per channel,
    /// `(α'/2)[z_r e^{−σ_tr d_r}/d_r + z_v e^{−σ_tr d_v}/d_v]` with `d = sqrt(R² + z²)`.
    /// `tail(0)` equals [`Dipole::total_reflectance`] up to rounding; negative or NaN radii
    /// count as 0; `tail(∞) = 0`.
    #[must_use]
    pub fn tail(&self, radius: f64) -> [f64; 3] {
        let r = radius.max(0.0);
        let r2 = r * r;
        std::array::from_fn(|c| {
            let tr = self.sigma_tr_f64[c];
            let term = |z: f64| {
                let d = (r2 + z * z).sqrt();
                // min: σ_tr = 0 and d = ∞ would give NaN in the exponent.
                (z / d) * (-(tr * d).min(X_MAX_F64)).exp()
            };
            0.5 * self.alpha_prime_f64[c] * (term(self.z_r_f64[c]) + term(self.z_v_f64[c]))
        })
    }

    /// Smallest radius R (scene units) with `tail(R)[c] <= rel * total_reflectance()[c]` for
    /// every channel, by doubling then bisection on the monotone tail, to 1e-7 relative; the
    /// returned R satisfies the inequality. The renderer uses `rel = 1e-3`.
    ///
    /// # Panics
    /// If `rel` is not finite and > 0.
    #[must_use]
    pub fn tail_radius(&self, rel: f64) -> f64 {
        assert!(
            rel.is_finite() && rel > 0.0,
            "tail_radius: rel = {rel} must be finite and > 0"
        );
        let total = self.total_reflectance();
        let ok = |r: f64| {
            let t = self.tail(r);
            (0..3).all(|c| t[c] <= rel * total[c])
        };
        if ok(0.0) {
            return 0.0;
        }
        let (mut lo, mut hi) = (0.0, self.z_v_f64.iter().copied().fold(0.0, f64::max));
        // tail ≤ (α'/2)(z_r + z_v)/R, so doubling ends after ~log2(1/rel) + a few steps; the
        // cap only guards against a pathological rel.
        for _ in 0..2100 {
            if ok(hi) {
                break;
            }
            lo = hi;
            hi *= 2.0;
        }
        while hi - lo > 1e-7 * hi {
            let mid = 0.5 * (lo + hi);
            if ok(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    }
}

/// Near-field reach of [`Dipole::rd_point`] in units of the point spacing `sqrt(A)`.
pub const NEAR_FIELD_SPACINGS: f32 = 2.0;

impl Dipole {
    /// R_d as seen by an irradiance point of area `area` at squared distance `r2` (both in
    /// scene units): the kernel every method sums, `L_s = F_t/π Σ_i A_i rd_point(r_i², A_i) E_i`.
    ///
    /// Beyond `S = (NEAR_FIELD_SPACINGS · sqrt(A))²` (two point spacings) it is exactly
    /// [`Dipole::rd`]. Inside, where a point-sampled R_d would put the whole peak of width
    /// ~z_r on whichever point happens to lie nearest, it is the quadratic in s = r²
    ///
    /// ```text
    /// K(s) = R_d(S) + R_d'(S)(s − S) + c (1 − s/S)²,   c = 3 [ M − R_d(S) + R_d'(S) S/2 ],
    /// M = (R_d,total − tail(sqrt S)) / (π S)   (the mean of R_d over the disc, closed form)
    /// ```
    ///
    /// (R_d' = dR_d/ds). K has R_d's value and slope at S, so it joins the far field C¹, and
    /// its integral over the disc equals R_d's: the near field spreads each point's share of
    /// the peak smoothly over the disc instead of sampling it, and the plane integral of the
    /// kernel stays R_d,total exactly. Each pole of R_d is completely monotone in s (it is
    /// −2z d/ds of the completely monotone e^{−σ_tr d}/d, d = sqrt(s + z²)), so R_d is convex
    /// in s and lies above its tangent at S; hence c ≥ 0 and K is non-increasing in r. A bound
    /// on K over distances ≥ d is therefore K at d ([`Dipole::rd_point_max`]).
    ///
    /// The near field is evaluated in f64 (only points within two spacings pay for it);
    /// `area ≤ 0` or NaN, or a disc far inside the peak (S < 10⁻⁸ z_r², where K and R_d agree
    /// to ~1e-8), gives plain R_d. Finite and ≥ 0 for every input.
    #[inline]
    #[must_use]
    pub fn rd_point(&self, r2: f32, area: f32) -> [f32; 3] {
        let s_near = NEAR_FIELD_SPACINGS * NEAR_FIELD_SPACINGS * area;
        // `!(a >= b)` also routes a NaN r² (counted as 0 by rd) into the near field check.
        if r2 >= s_near || !(s_near > 0.0) {
            return self.rd(r2);
        }
        self.near_field(f64::from(r2.max(0.0)), f64::from(s_near))
    }

    /// Largest channel of [`Dipole::rd_point`]: since every channel is non-increasing in r, this
    /// at the smallest squared distance `d2` bounds the kernel at every distance ≥ sqrt(d2)
    /// (before f32 padding).
    #[inline]
    #[must_use]
    pub fn rd_point_max(&self, d2: f32, area: f32) -> f32 {
        let [a, b, c] = self.rd_point(d2, area);
        a.max(b).max(c)
    }

    /// The near-field quadratic of [`Dipole::rd_point`] at `s = r2 < big_s`, per channel.
    fn near_field(&self, s: f64, big_s: f64) -> [f32; 3] {
        let total = self.total_reflectance();
        let tail = self.tail(big_s.sqrt());
        let rd_s = self.rd_f64(big_s);
        let slope = self.rd_slope_f64(big_s);
        std::array::from_fn(|c| {
            let zr = self.z_r_f64[c];
            if big_s < 1e-8 * zr * zr {
                return self.rd_channel(c, s as f32);
            }
            let mean = ((total[c] - tail[c]) / (PI * big_s)).max(0.0);
            // Convexity makes the bracket ≥ 0; max only absorbs f64 rounding of a tiny c.
            let k = (3.0 * (mean - rd_s[c] + 0.5 * slope[c] * big_s)).max(0.0);
            let u = 1.0 - s / big_s;
            let v = rd_s[c] - slope[c] * big_s * u + k * u * u;
            if v.is_finite() { v.max(0.0) as f32 } else { 0.0 }
        })
    }

    /// dR_d/ds at `s = r²` per channel, f64: each pole gives `−z e^{−x} (3 + 3x + x²) / (2 d⁵)`,
    /// `x = σ_tr d`.
    #[must_use]
    pub fn rd_slope_f64(&self, r2: f64) -> [f64; 3] {
        let r2 = r2.max(0.0);
        std::array::from_fn(|c| {
            let tr = self.sigma_tr_f64[c];
            let k = self.alpha_prime_f64[c] / (4.0 * PI);
            let pole = |z: f64| {
                let d = (r2 + z * z).sqrt();
                let inv_d = 1.0 / d;
                let x = (tr * d).min(X_MAX_F64);
                let inv_d2 = inv_d * inv_d;
                -0.5 * (z * inv_d) * inv_d2 * inv_d2 * (3.0 + 3.0 * x + x * x) * (-x).exp()
            };
            k * (pole(self.z_r_f64[c]) + pole(self.z_v_f64[c]))
        })
    }
}

/// One pole of R_d without the α'/(4π) prefactor: `z (1 + x) e^{−x} / d³`, `x = σ_tr d`,
/// multiplied in an order that stays inside f32 range (module docs).
#[inline(always)]
fn pole_f32(z: f32, sigma_tr: f32, r2: f32) -> f32 {
    let d = (r2 + z * z).sqrt();
    let inv_d = 1.0 / d;
    // min: 0·∞ (spectralon at r² = ∞) is NaN, and min keeps the non-NaN operand.
    let x = (sigma_tr * d).min(X_MAX_F32);
    ((z * inv_d) * inv_d * inv_d) * ((1.0 + x) * exp_neg(x))
}

#[inline]
fn pole_f64(z: f64, sigma_tr: f64, r2: f64) -> f64 {
    let d = (r2 + z * z).sqrt();
    let inv_d = 1.0 / d;
    let x = (sigma_tr * d).min(X_MAX_F64);
    ((z * inv_d) * inv_d * inv_d) * ((1.0 + x) * (-x).exp())
}

/// `e^{−x}` for `x ∈ [0, 87]` (callers clamp), branch-free and vectorisable: Cody–Waite range
/// reduction `−x = n ln2 + g`, |g| ≤ ln2/2, the degree-7 minimax polynomial of Cephes `expf`
/// for `e^g`, and `2ⁿ` built from the exponent bits. The rounding of `−x·log₂e` to n uses the
/// 1.5·2²³ "magic number" addition, which rounds to nearest in plain SSE2 and leaves n + 127 in
/// the low mantissa bits. Relative error ≤ 2e-7 over the range (tested).
///
/// Measured figure (2-core Xeon VM, release, SSE2 baseline; 2¹⁶ seeded r² values for marble,
/// best of 50): a loop of `Dipole::rd` over the column takes 0.70-0.73 ms and compiles to packed
/// `sqrtps`/`divps`/`minps`/`mulps`; the same kernel with `f32::exp` takes 1.74 ms (scalar
/// libm calls), 1.44 ms on a second run; so about 2× faster.
#[inline(always)]
fn exp_neg(x: f32) -> f32 {
    // 1.5·2²³ + 127: adding it to a value in [−126, 0] rounds that value to an integer n and
    // stores n + 127 (the biased exponent of 2ⁿ) as the integer part of the mantissa.
    const MAGIC: f32 = 12_582_912.0 + 127.0;
    const MAGIC_BITS: u32 = 0x4B40_0000; // bits of 1.5·2²³
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4; // 0.693359375, exact in 9 bits: n·LN2_HI is exact
    const LN2_LO: f32 = -2.121_944_4e-4;
    let t = -x;
    let v = t * LOG2E + MAGIC;
    let n = v - MAGIC;
    let g = t - n * LN2_HI - n * LN2_LO;
    let p = 1.987_569_1e-4_f32;
    let p = p * g + 1.398_199_9e-3;
    let p = p * g + 8.333_452e-3;
    let p = p * g + 4.166_579_6e-2;
    let p = p * g + 1.666_666_5e-1;
    let p = p * g + 0.5; // Cephes 5.0000001201e-1 rounds to 0.5 in f32
    let e_g = p * g * g + g + 1.0;
    let pow2 = f32::from_bits((v.to_bits() - MAGIC_BITS) << 23);
    e_g * pow2
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::presets::{PRESETS, find_preset};

    fn preset(name: &str, mm_per_unit: f64) -> Dipole {
        Dipole::from_preset(find_preset(name).unwrap(), mm_per_unit).unwrap()
    }

    /// Every preset at scene scales 1e-3, 1, 1e3 mm per unit, plus synthetic extremes:
    /// coefficient magnitudes 1e-3..1e6 per unit with σ_s'/σ_a = 1e4 and 1e-4.
    fn materials() -> Vec<(String, Dipole)> {
        let mut v = Vec::new();
        for p in &PRESETS {
            for mm in [1e-3, 1.0, 1e3] {
                v.push((format!("{} @ {mm}", p.name), Dipole::from_preset(p, mm).unwrap()));
            }
        }
        for m in [1e-3, 1.0, 1e3, 1e6] {
            for (s, a) in [(m * 1e4, m), (m, m * 1e4), (m, m / 1e4), (m / 1e4, m)] {
                let d = Dipole::new([s, s, s], [a, a, a], 1.3).unwrap();
                v.push((format!("s'={s:e} a={a:e}"), d));
            }
        }
        v
    }

    /// Composite Simpson of 2π ∫_{r0}^{r1} r R_d(r) dr per channel, in t = ln r (dA = 2π r² dt),
    /// which makes both the 1/r² head and the exponential or 1/r³ tail smooth on one grid.
    fn integrate_rd(d: &Dipole, r0: f64, r1: f64, n: usize) -> [f64; 3] {
        let (t0, t1) = (r0.ln(), r1.ln());
        let h = (t1 - t0) / n as f64;
        let mut acc = [0.0; 3];
        for i in 0..=n {
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let r = (t0 + h * i as f64).exp();
            let rd = d.rd_f64(r * r);
            for c in 0..3 {
                acc[c] += w * 2.0 * PI * r * r * rd[c];
            }
        }
        acc.map(|a| a * h / 3.0)
    }

    /// Integration limits: below z_r·1e-6 the disc holds ≈ (r/z_r)²/4 ≈ 1e-13 of the energy;
    /// above z_v·1e14 the tail is ≤ (z_r + z_v)/R ≈ 1e-14 even with σ_tr = 0.
    fn limits(d: &Dipole) -> (f64, f64) {
        let zr = d.z_r_f64.iter().copied().fold(f64::INFINITY, f64::min);
        let zv = d.z_v_f64.iter().copied().fold(0.0, f64::max);
        (zr * 1e-6, zv * 1e14)
    }

    #[test]
    fn dipole_total_reflectance_of_skim_milk_matches_check_values() {
        let t = preset("skimmilk", 1.0).total_reflectance();
        // Check values have three decimals: half a unit of the last one.
        for (got, want) in t.iter().zip([0.815, 0.813, 0.682]) {
            assert!((got - want).abs() < 5e-4, "{t:?}");
        }
    }

    #[test]
    fn dipole_of_skim_milk_has_jensen_boundary_terms() {
        let d = preset("skimmilk", 1.0);
        // Quoted to four significant digits: half a unit of the last one.
        assert!((d.f_dr - 0.4448).abs() < 5e-5, "{}", d.f_dr);
        assert!((d.boundary_a - 2.602).abs() < 5e-4, "{}", d.boundary_a);
    }

    #[test]
    fn rd_integral_over_plane_matches_total_reflectance() {
        for name in ["skimmilk", "marble", "ketchup", "spectralon"] {
            for mm in [1e-3, 1.0, 1e3] {
                let d = preset(name, mm);
                let (r0, r1) = limits(&d);
                let num = integrate_rd(&d, r0, r1, 40_000);
                let total = d.total_reflectance();
                for c in 0..3 {
                    // Truncation of the limits is ≤ 1e-13 and Simpson's error at h ≈ 1.5e-3
                    // in ln r is far below that for these smooth integrands; 1e-6 leaves room
                    // for neither and would still catch any wrong factor or exponent.
                    let err = (num[c] - total[c]).abs() / total[c];
                    assert!(err < 1e-6, "{name} @ {mm} [{c}]: {} vs {}", num[c], total[c]);
                }
            }
        }
    }

    #[test]
    fn dipole_tail_matches_numerical_integral_from_radius() {
        for name in ["skimmilk", "marble", "ketchup", "spectralon"] {
            let d = preset(name, 1.0);
            let (_, r1) = limits(&d);
            let zv = d.z_v_f64.iter().copied().fold(0.0, f64::max);
            for k in [1e-3, 0.1, 1.0, 10.0, 100.0] {
                let r = k * zv;
                let num = integrate_rd(&d, r, r1, 40_000);
                let tail = d.tail(r);
                let total = d.total_reflectance();
                for c in 0..3 {
                    if tail[c] < 1e-30 * total[c] {
                        continue; // nothing left to compare against
                    }
                    // Same reasoning as for the whole plane: 1e-6 relative.
                    let err = (num[c] - tail[c]).abs() / tail[c];
                    assert!(err < 1e-6, "{name} R={r} [{c}]: {} vs {}", num[c], tail[c]);
                }
            }
        }
    }

    #[test]
    fn dipole_tail_at_zero_equals_total_reflectance() {
        for (name, d) in materials() {
            let (t, total) = (d.tail(0.0), d.total_reflectance());
            for c in 0..3 {
                // Same quantity, algebraically rearranged (e^{−s}·e^{−4As/3} vs e^{−s(1+4A/3)},
                // σ_tr z_r vs sqrt(3(1−α'))): a few ulps.
                assert!((t[c] - total[c]).abs() <= 1e-14 * total[c], "{name} [{c}]");
            }
            assert_eq!(d.tail(f64::INFINITY), [0.0; 3], "{name}");
        }
    }

    #[test]
    fn dipole_tail_radius_satisfies_definition_and_is_tight() {
        for (name, d) in materials() {
            let rel = 1e-3;
            let r = d.tail_radius(rel);
            let total = d.total_reflectance();
            let below = |r: f64| {
                let t = d.tail(r);
                (0..3).all(|c| t[c] <= rel * total[c])
            };
            assert!(r > 0.0 && r.is_finite(), "{name}: {r}");
            assert!(below(r), "{name}: R = {r} does not satisfy the definition");
            // Bisection stops at 1e-7 relative, so 1e-5 smaller must fail.
            assert!(!below(r * (1.0 - 1e-5)), "{name}: R = {r} is not the smallest");
        }
    }

    #[test]
    fn dipole_tail_radius_with_zero_albedo_is_zero() {
        // σ_s' = 0: α' = 0, nothing is reflected, so R = 0 already satisfies the definition.
        let d = Dipole::new([0.0; 3], [1.0; 3], 1.3).unwrap();
        assert_eq!(d.total_reflectance(), [0.0; 3]);
        assert_eq!(d.tail_radius(1e-3), 0.0);
        assert_eq!(d.rd(0.0), [0.0; 3]);
    }

    #[test]
    #[should_panic(expected = "tail_radius: rel = 0 must be finite and > 0")]
    fn dipole_tail_radius_with_zero_rel_panics() {
        let _ = preset("marble", 1.0).tail_radius(0.0);
    }

    #[test]
    fn rd_is_monotone_non_increasing_in_r() {
        for (name, d) in materials() {
            let zr = d.z_r.iter().copied().fold(f32::INFINITY, f32::min);
            let mut prev = d.rd(0.0);
            // Radii from 1e-4 z_r up, ×1.01 per step, to beyond every underflow.
            let mut r = 1e-4 * zr;
            while r.is_finite() {
                let cur = d.rd(r * r);
                for c in 0..3 {
                    // Where r << z_r a 1% step in r changes R_d by only ~(r/z_r)²·2e-2, below
                    // the kernel's few-ulp rounding noise; 1e-6 relative slack (≈ 8 ulps)
                    // absorbs that and still catches any real increase.
                    let slack = prev[c] * 1e-6;
                    assert!(
                        cur[c] <= prev[c] + slack,
                        "{name} r={r} [{c}]: {} > {}",
                        cur[c],
                        prev[c]
                    );
                }
                prev = cur;
                r *= 1.01;
            }
        }
    }

    #[test]
    fn rd_f32_matches_rd_f64_where_not_underflowed() {
        for (name, d) in materials() {
            let zr = d.z_r.iter().copied().fold(f32::INFINITY, f32::min);
            let mut r = 1e-4 * zr;
            while r.is_finite() {
                let r2 = r * r;
                let got = d.rd(r2);
                let want = d.rd_f64(f64::from(r2)); // same input, so only kernel error counts
                for c in 0..3 {
                    let x = d.sigma_tr_f64[c] * (f64::from(r2) + d.z_v_f64[c].powi(2)).sqrt();
                    if x > 30.0 || want[c] < 1e-30 {
                        continue; // far into the exponential tail or near f32 underflow
                    }
                    // f32 rounding of d and of x = σ_tr d (≈ 6e-8 relative each) becomes an
                    // absolute error ≈ x·6e-8 ≤ 2e-6 in the exponent; with exp_neg's 2e-7 and
                    // the products this is a few 1e-6: 1e-5 relative.
                    let err = (f64::from(got[c]) - want[c]).abs() / want[c];
                    assert!(err < 1e-5, "{name} r={r} [{c}]: {} vs {}", got[c], want[c]);
                }
                r *= 1.05;
            }
        }
    }

    #[test]
    fn rd_at_extreme_inputs_is_finite_and_non_negative() {
        let r2s = [
            0.0,
            f32::MIN_POSITIVE,
            1e-30,
            1e-12,
            1e-6,
            1.0,
            1e6,
            1e12,
            1e30,
            f32::MAX,
            f32::INFINITY,
            -1.0,
            f32::NAN,
        ];
        for (name, d) in materials() {
            for r2 in r2s {
                let v = d.rd(r2);
                assert!(v.iter().all(|x| x.is_finite() && *x >= 0.0), "{name} r2={r2}: {v:?}");
                let v = d.rd_f64(f64::from(r2));
                assert!(v.iter().all(|x| x.is_finite() && *x >= 0.0), "{name} r2={r2}: {v:?}");
            }
            assert_eq!(d.rd(f32::INFINITY), [0.0; 3], "{name}");
            assert_eq!(d.rd_f64(f64::INFINITY), [0.0; 3], "{name}");
            // NaN and negative r² count as 0.
            assert_eq!(d.rd(f32::NAN), d.rd(0.0), "{name}");
            assert_eq!(d.rd(-1.0), d.rd(0.0), "{name}");
        }
    }

    #[test]
    fn rd_at_coefficient_limits_is_finite() {
        let (lo, hi) = SIGMA_T_RANGE;
        for t in [lo, hi] {
            for (s, a) in [(t, 0.0), (0.5 * t, 0.5 * t), (1e-4 * t, t * (1.0 - 1e-4))] {
                let d = Dipole::new([s; 3], [a; 3], 1.0).unwrap();
                for r2 in [0.0, 1e-30, 1.0, 1e30, f32::MAX] {
                    let v = d.rd(r2);
                    assert!(v.iter().all(|x| x.is_finite() && *x >= 0.0), "t={t} r2={r2} {v:?}");
                }
            }
        }
    }

    #[test]
    fn rd_channel_and_rd_max_agree_with_rd() {
        let d = preset("ketchup", 1.0);
        for r2 in [0.0, 0.01, 1.0, 10.0] {
            let v = d.rd(r2);
            for (c, vc) in v.iter().enumerate() {
                assert_eq!(d.rd_channel(c, r2), *vc);
            }
            assert_eq!(d.rd_max(r2), v[0].max(v[1]).max(v[2]));
        }
    }

    /// Areas per material for the near-field tests: discs from far inside the peak
    /// (spacing z_r/1000) to far outside it (spacing 30 z_r).
    fn near_areas(d: &Dipole) -> Vec<f32> {
        let zr = d.z_r.iter().copied().fold(f32::INFINITY, f32::min);
        [1e-3f32, 0.1, 0.5, 1.0, 2.0, 5.0, 30.0]
            .iter()
            .map(|k| (k * zr) * (k * zr))
            .collect()
    }

    #[test]
    fn rd_point_beyond_two_spacings_is_rd() {
        for (name, d) in materials() {
            for a in near_areas(&d) {
                let s = NEAR_FIELD_SPACINGS * NEAR_FIELD_SPACINGS * a;
                for r2 in [s, s * 1.0001, 4.0 * s, 1e3 * s, f32::INFINITY] {
                    assert_eq!(d.rd_point(r2, a), d.rd(r2), "{name} A={a} r2={r2}");
                }
            }
            // No area: the point sample.
            assert_eq!(d.rd_point(0.0, 0.0), d.rd(0.0), "{name}");
            assert_eq!(d.rd_point(1.0, f32::NAN), d.rd(1.0), "{name}");
        }
    }

    #[test]
    fn rd_point_disc_integral_equals_rd_disc_integral() {
        for name in ["skimmilk", "marble", "ketchup", "skin1", "spectralon"] {
            let d = preset(name, 1.0);
            let total = d.total_reflectance();
            for a in near_areas(&d) {
                let big_s = f64::from(NEAR_FIELD_SPACINGS * NEAR_FIELD_SPACINGS * a);
                let want = d.tail(0.0);
                let tail = d.tail(big_s.sqrt());
                // Simpson in s over [0, S]: dA = π ds, and the kernel is a quadratic in s
                // there, so Simpson is exact up to the f32 rounding of the values (~1e-7).
                let n = 64;
                let h = big_s / n as f64;
                let mut acc = [0.0f64; 3];
                for i in 0..=n {
                    let w = if i == 0 || i == n {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    let v = d.rd_point((h * i as f64) as f32, a);
                    for c in 0..3 {
                        acc[c] += w * f64::from(v[c]);
                    }
                }
                for c in 0..3 {
                    let got = acc[c] * h / 3.0 * PI;
                    let exact = want[c] - tail[c];
                    // f32 values (1e-7) and the f32 rounding of s (1e-7): 1e-5 of the disc's
                    // energy, or 1e-9 of the total where the disc holds almost nothing.
                    let tol = 1e-5 * exact + 1e-9 * total[c];
                    assert!((got - exact).abs() <= tol, "{name} A={a} [{c}]: {got} vs {exact}");
                }
            }
        }
    }

    #[test]
    fn rd_point_is_non_increasing_and_continuous() {
        for (name, d) in materials() {
            for a in near_areas(&d) {
                let s_near = NEAR_FIELD_SPACINGS * NEAR_FIELD_SPACINGS * a;
                let mut prev = d.rd_point(0.0, a);
                assert!(prev.iter().all(|v| v.is_finite() && *v >= 0.0), "{name} {prev:?}");
                for i in 1..=400 {
                    let r2 = s_near * (i as f32 / 200.0);
                    let cur = d.rd_point(r2, a);
                    for c in 0..3 {
                        // Rounding of an f32 quadratic and of f32 R_d beyond S: 1e-5 relative.
                        assert!(
                            cur[c] <= prev[c] * (1.0 + 1e-5) + 1e-30,
                            "{name} A={a} r2={r2} [{c}]: {} > {}",
                            cur[c],
                            prev[c]
                        );
                    }
                    prev = cur;
                }
                // C¹ at S: one f32 step inside (S − s ≈ 6e-8 S) the quadratic agrees with
                // R_d up to its curvature term c (1 − s/S)² ≤ 4e-15 c, and c ≤ 3 K(0); so
                // 1e-6 of R_d for the f32 result plus 1e-13 of K(0) (which matters only deep
                // in the exponential tail, where R_d(S) is 1e-13 of the disc's mean).
                let s_in = f32::from_bits(s_near.to_bits() - 1);
                let (k, f) = (d.rd_point(s_in, a), d.rd_f64(f64::from(s_in)));
                let k0 = d.rd_point(0.0, a);
                for c in 0..3 {
                    let err = (f64::from(k[c]) - f[c]).abs();
                    let tol = 1e-6 * f[c] + 1e-13 * f64::from(k0[c]) + 1e-37;
                    assert!(err <= tol, "{name} A={a} [{c}]: {} vs {}", k[c], f[c]);
                }
            }
        }
    }

    #[test]
    fn rd_slope_matches_finite_difference() {
        for name in ["skimmilk", "ketchup"] {
            let d = preset(name, 1.0);
            for k in [0.1, 1.0, 3.0, 10.0] {
                let s = k * d.z_r_f64[0] * d.z_r_f64[0];
                let e = 1e-5 * s;
                let (p, m) = (d.rd_f64(s + e), d.rd_f64(s - e));
                let g = d.rd_slope_f64(s);
                for c in 0..3 {
                    let fd = (p[c] - m[c]) / (2.0 * e);
                    // Central difference: O(e²) truncation and 1e-16/1e-5 rounding: 1e-6.
                    assert!(
                        (fd - g[c]).abs() <= 1e-6 * g[c].abs(),
                        "{name} s={s} [{c}]: {fd} vs {}",
                        g[c]
                    );
                }
            }
        }
    }

    /// The reason for the near field: on a square lattice of points of spacing h = 2 z_r
    /// (blue skim milk), `Σ A rd_point` at a random shading point is within 1% of R_d,total,
    /// where the point samples of R_d are off by up to ~17% (measured with the same sums).
    #[test]
    fn rd_point_lattice_sum_at_two_z_r_is_within_one_percent() {
        let d = preset("skimmilk", 1.0);
        let c = 2;
        let h = 2.0 * d.z_r_f64[c];
        let total = d.total_reflectance()[c];
        let reach = 30.0 / d.sigma_tr_f64[c];
        let n = (reach / h) as i64 + 1;
        let mut rng = crate::rng::Rng::new(7, 0, 0);
        let (mut worst_point, mut worst_plain) = (0.0f64, 0.0f64);
        for _ in 0..20 {
            let (ox, oy) = (rng.next_f64() * h, rng.next_f64() * h);
            let (mut sum_point, mut sum_plain) = (0.0, 0.0);
            for i in -n..=n {
                for j in -n..=n {
                    let (x, y) = (i as f64 * h - ox, j as f64 * h - oy);
                    let r2 = x * x + y * y;
                    if r2 > reach * reach {
                        continue;
                    }
                    let a = (h * h) as f32;
                    sum_point += h * h * f64::from(d.rd_point(r2 as f32, a)[c]);
                    sum_plain += h * h * f64::from(d.rd(r2 as f32)[c]);
                }
            }
            let tail = d.tail(reach)[c];
            worst_point = worst_point.max(((sum_point + tail) / total - 1.0).abs());
            worst_plain = worst_plain.max(((sum_plain + tail) / total - 1.0).abs());
        }
        // 1%: the goal the near field is for; the plain sum must be clearly worse (5%), or
        // the test would not show anything.
        assert!(worst_point < 0.01, "near field: {worst_point}");
        assert!(worst_plain > 0.05, "plain: {worst_plain}");
    }

    #[test]
    fn exp_neg_matches_libm_on_its_range() {
        let mut worst = 0.0_f64;
        for i in 0..=870_000 {
            let x = i as f32 * 1e-4;
            let want = (-f64::from(x)).exp();
            let err = (f64::from(exp_neg(x)) - want).abs() / want;
            worst = worst.max(err);
        }
        // Cephes expf is within ~1 ulp (6e-8); 2e-7 allows for the bit-built scaling.
        assert!(worst < 2e-7, "worst relative error {worst}");
    }

    #[test]
    fn dipole_new_rejects_negative_sigma_a_naming_it() {
        let e = Dipole::new([1.0; 3], [0.1, -0.5, 0.1], 1.3).unwrap_err();
        assert_eq!(e, "sigma_a[1] = -0.5 must be >= 0");
    }

    #[test]
    fn dipole_new_rejects_negative_sigma_s_prime_naming_it() {
        let e = Dipole::new([1.0, 1.0, -2.0], [0.1; 3], 1.3).unwrap_err();
        assert_eq!(e, "sigma_s_prime[2] = -2 must be >= 0");
    }

    #[test]
    fn dipole_new_rejects_zero_extinction_naming_it() {
        let e = Dipole::new([1.0, 0.0, 1.0], [0.1, 0.0, 0.1], 1.3).unwrap_err();
        assert_eq!(e, "sigma_t'[1] = sigma_s_prime + sigma_a = 0 must be > 0");
    }

    #[test]
    fn dipole_new_rejects_eta_outside_one_to_three() {
        for (eta, msg) in [
            (0.9, "eta = 0.9 must be in [1, 3]"),
            (3.1, "eta = 3.1 must be in [1, 3]"),
        ] {
            assert_eq!(Dipole::new([1.0; 3], [0.1; 3], eta).unwrap_err(), msg);
        }
        assert!(
            Dipole::new([1.0; 3], [0.1; 3], f64::NAN)
                .unwrap_err()
                .contains("eta = NaN")
        );
        assert!(Dipole::new([1.0; 3], [0.1; 3], 1.0).is_ok());
        assert!(Dipole::new([1.0; 3], [0.1; 3], 3.0).is_ok());
    }

    #[test]
    fn dipole_new_rejects_non_finite_coefficients_naming_them() {
        let e = Dipole::new([1.0, f64::NAN, 1.0], [0.1; 3], 1.3).unwrap_err();
        assert_eq!(e, "sigma_s_prime[1] = NaN must be finite");
        let e = Dipole::new([1.0; 3], [0.1, 0.1, f64::INFINITY], 1.3).unwrap_err();
        assert_eq!(e, "sigma_a[2] = inf must be finite");
    }

    #[test]
    fn dipole_new_rejects_out_of_range_extinction_naming_it() {
        let e = Dipole::new([1e16; 3], [0.0; 3], 1.3).unwrap_err();
        assert!(
            e.starts_with("sigma_t'[0] = sigma_s_prime + sigma_a = 10000000000000000 "),
            "{e}"
        );
        assert!(Dipole::new([1e-16; 3], [0.0; 3], 1.3).is_err());
    }
}
