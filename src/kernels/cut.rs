//! The bound of one triplet or pair (docs/design.md §2.2) from its clusters: `A_j W_j I_j`,
//! `U_j = R_d^u G^u F_t^u` (or `max ρ/π · G^u` for a diffuse pair) and
//! `e_j = A_j W_j I_j U_j / (2 sqrt(n_j))`. The scalar form, used where a single triplet is
//! bounded (the summed-child-bound split rule, tests); the bounds stage runs the batched
//! kernels, which give the same bits.

use crate::kernels::bounds::{ft_bound, pair_bound, rd_bound};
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
    /// Largest `ρ_c/π` over the shading node's diffuse points (pairs only).
    pub rho_max: f32,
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

/// `(A W I, U, e)` of a triplet with `n` samples.
#[must_use]
pub fn triplet_bound(c: &Clusters<'_>, c2: f32, n: u32) -> (f64, f64, f64) {
    let i_l = c.lights.weight[c.l as usize];
    let (weight, u) = match c.irr {
        Some((irr, i, dipole)) => {
            let pb = pair_bound(c.kind, c.lights, c.l, irr, i, c2);
            let rd = rd_bound(dipole, irr, i, c.shading, c.s);
            let u = bound_u([rd, pb.g, ft_bound(dipole.eta, pb.cos_recv)]);
            (irr.weight[i as usize] * c.w * i_l, u)
        }
        None => {
            let pb = pair_bound(c.kind, c.lights, c.l, c.shading, c.s, c2);
            (c.w * i_l, bound_u([c.rho_max, pb.g, 1.0]))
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
