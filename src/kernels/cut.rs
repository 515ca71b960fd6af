//! The bound of one triplet or pair (docs/design.md §2.2) from its clusters: `A_j W_j I_j`,
//! `U_j = R_d^u G^u F_t^u` weighted by colour (or `ρ/π · G^u` for a diffuse pair, see
//! [`bound_u_rgb`]) and
//! `e_j = A_j W_j I_j U_j / (2 sqrt(n_j))`. The scalar form, used where a single triplet is
//! bounded (the summed-child-bound split rule, tests); the bounds stage runs the batched
//! kernels, which give the same bits.

use crate::kernels::bounds::{ft_bound, pair_bound, rd_bound_rgb};
use crate::physics::Dipole;
use crate::tables::tree::NodeTable;
use crate::tables::vpl::VplKind;

/// What a triplet's clusters are.
#[derive(Debug, Clone, Copy)]
pub struct Clusters<'a> {
    pub kind: VplKind,
    pub lights: &'a NodeTable,
    pub l: u32,
    /// Irradiance nodes and node with the object's dipole, or `None` for a diffuse pair.
    pub irr: Option<(&'a NodeTable, u32, &'a Dipole)>,
    pub shading: &'a NodeTable,
    pub s: u32,
    /// `W` of the shading node (summed by the tile, see `Tile::shading_weight`).
    pub w: f64,
    /// Per channel, the largest `ρ_c/π` over the shading node's diffuse points (pairs only).
    pub rho_max: [f32; 3],
    /// Per channel, the largest `Φ_c/lum(Φ)` over the light node's VPLs
    /// (`LightTrees::chroma`).
    pub chroma: [f32; 3],
}

/// `U_j = R_d^u · G^u · F_t^u` (or `ρ_max/π · G^u`) from its f32 factors, multiplied in f64.
/// Each factor scales at most as 1/length², which f32 holds for scenes of 1e-19..1e19 units,
/// but the product scales as 1/length⁴: in f32 it overflowed (and was clamped to f32::MAX,
/// no longer a bound) for a scene 1e-10 units across, and underflowed to 0 (the triplet
/// dropped, the pixel black) at 1e12 (found by tests/stress.rs). A non-finite factor (a
/// user clamp whose square underflows) still gives f64::MAX: no sample is above it.
#[inline]
#[must_use]
pub fn bound_u(factors: [f32; 3]) -> f64 {
    let u = factors.iter().map(|&f| f64::from(f)).product::<f64>();
    if u.is_finite() { u } else { f64::MAX }
}

/// Luminance weights in f64, as `physics::luminance_f64` applies them.
const LUM: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// `U_j` weighted by colour: a sample's `lum f = Σ_c w_c a_c Φ_c/lum(Φ) · x` with `a_c` the
/// per-channel factor (`R_d` or `ρ/π`) and `x` the grey ones (`G F_t V`), so
/// `lum f ≤ Σ_c w_c a^u_c χ_c · Π x^u` with `χ_c` the light cluster's largest `Φ_c/lum(Φ)`.
/// For a white cluster (χ = 1) this is the luminance of `a^u`, never above its largest
/// channel, which was the bound before (docs/design.md §2.2's `max_c`); multiplied in f64 like
/// [`bound_u`].
#[inline]
#[must_use]
pub fn bound_u_rgb(per_channel: [f32; 3], chroma: [f32; 3], grey: [f32; 2]) -> f64 {
    let weighted: f64 = (0..3)
        .map(|c| LUM[c] * f64::from(per_channel[c]) * f64::from(chroma[c]))
        .sum();
    let u = weighted * f64::from(grey[0]) * f64::from(grey[1]);
    if u.is_finite() { u } else { f64::MAX }
}

/// `(A W I, U, e)` of a triplet with `n` samples.
#[must_use]
pub fn triplet_bound(c: &Clusters<'_>, c2: f32, n: u32) -> (f64, f64, f64) {
    let i_l = c.lights.weight[c.l as usize];
    let (weight, u) = match c.irr {
        Some((irr, i, dipole)) => {
            let pb = pair_bound(c.kind, c.lights, c.l, irr, i, c2);
            let rd = rd_bound_rgb(dipole, irr, i, c.shading, c.s);
            let u = bound_u_rgb(rd, c.chroma, [pb.g, ft_bound(dipole.eta, pb.cos_recv)]);
            (irr.weight[i as usize] * c.w * i_l, u)
        }
        None => {
            let pb = pair_bound(c.kind, c.lights, c.l, c.shading, c.s, c2);
            (c.w * i_l, bound_u_rgb(c.rho_max, c.chroma, [pb.g, 1.0]))
        }
    };
    (weight, u, bound_e(weight, u, n))
}

/// `e_j = A W I U / (2 sqrt(n))` (Popoviciu's inequality on values in [0, U]), finite (a
/// product beyond f64 range, which needs a bound of ~1e300, becomes f64::MAX).
#[inline]
#[must_use]
pub fn bound_e(weight: f64, u: f64, n: u32) -> f64 {
    let e = weight * u / (2.0 * f64::from(n.max(1)).sqrt());
    if e.is_finite() { e } else { f64::MAX }
}

/// `e_j` of a stratified pair (`RoundContext::pair_strata`): `per` samples from each of two
/// strata holding shares `q0` and `1 − q0` of the weight, every value in [0, U], so the
/// estimate `A W I Σ_c q_c mean_c` has a standard deviation of at most
/// `A W I U/2 · sqrt((q0² + q1²) / per)` (Popoviciu per stratum). For `q0 = 1/2` that is
/// [`bound_e`] of `2 per` samples; finite like it.
#[inline]
#[must_use]
pub fn bound_e_strata(weight: f64, u: f64, q0: f64, per: u32) -> f64 {
    let q1 = 1.0 - q0;
    let e = weight * u / 2.0 * ((q0 * q0 + q1 * q1) / f64::from(per.max(1))).sqrt();
    if e.is_finite() { e } else { f64::MAX }
}

#[cfg(test)]
mod tests {
    use super::{bound_e, bound_e_strata};

    /// Two strata of equal weight with `per` samples each are `2 per` samples for the bound,
    /// and an empty or single-valued share leaves one stratum of `per` samples.
    #[test]
    fn stratified_bound_of_equal_halves_is_the_bound_of_all_their_samples() {
        for per in [2, 3, 5] {
            let (a, b) = (bound_e_strata(3.0, 0.7, 0.5, per), bound_e(3.0, 0.7, 2 * per));
            assert!((a - b).abs() <= 1e-15 * b, "per {per}: {a} against {b}");
            let one = bound_e_strata(3.0, 0.7, 1.0, per);
            assert!((one - bound_e(3.0, 0.7, per)).abs() <= 1e-15 * one);
        }
        assert_eq!(bound_e_strata(1e300, 1e300, 0.5, 3), f64::MAX);
    }

    /// The stratified estimate `Σ_c q_c mean_c` of values in [0, U] has a standard deviation
    /// no larger than the bound, with equality for the worst case, 0 or U at even odds in
    /// each stratum: checked over a grid of shares and two-point distributions (the extreme
    /// ones for a bounded variance), with the variance in closed form.
    #[test]
    fn stratified_bound_holds_for_every_two_point_distribution() {
        let (u, per) = (2.0, 3);
        for q0 in [0.01, 0.2, 0.5, 0.77, 0.99] {
            let bound = bound_e_strata(1.0, u, q0, per);
            let mut worst = 0.0f64;
            for p0 in (0..=10).map(|k| f64::from(k) / 10.0) {
                for p1 in (0..=10).map(|k| f64::from(k) / 10.0) {
                    let q1 = 1.0 - q0;
                    let var = (q0 * q0 * u * u * p0 * (1.0 - p0) + q1 * q1 * u * u * p1 * (1.0 - p1)) / f64::from(per);
                    assert!(var.sqrt() <= bound * (1.0 + 1e-12), "q0 {q0}, p {p0} {p1}");
                    worst = worst.max(var.sqrt());
                }
            }
            assert!(
                (worst - bound).abs() <= 1e-12 * bound,
                "q0 {q0}: worst {worst}, bound {bound}"
            );
        }
    }
}
