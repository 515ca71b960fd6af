//! Exact gathering of light at one point from every VPL, with visibility (docs/design.md §1):
//! `Σ_k Φ_k F_t(η, cos θ_k) G(y_k, x) V(y_k, x)`, accumulated in f64 in VPL order.

use glam::Vec3;

use crate::kernels::geometry::geometry_term;
use crate::physics::fresnel_transmittance;
use crate::tables::bvh::{Bvh, NO_HINT};
use crate::tables::vpl::{VplKind, VplTable};

/// The shadow ray from receiver `x` (normal `n`) toward VPL `k` of `kind` at `y` (normal
/// `n_k`), `w` the unit direction toward the light (from [`geometry_term`]).
#[inline]
#[must_use]
pub fn shadow_ray(bvh: &Bvh, kind: VplKind, y: Vec3, n_k: Vec3, x: Vec3, n: Vec3, w: Vec3) -> (Vec3, Vec3, f32) {
    match kind {
        VplKind::Directional => bvh.toward(x, n, w),
        VplKind::Surface => bvh.segment(x, n, y, n_k),
        VplKind::Point => bvh.segment(x, n, y, Vec3::ZERO),
    }
}

/// What [`gather_at`] returns.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Gathered {
    /// The RGB sum over every VPL.
    pub sum: [f64; 3],
    /// The same sum with each VPL's term times its half (`VplTable::half`): half the
    /// difference between the two halves' sums at twice their power, for the discretisation
    /// estimate.
    pub half: [f64; 3],
    /// Shadow rays traced.
    pub rays: u64,
}

/// Light gathered at `x` (normal `n`) from every VPL; `eta = Some(η)` weighs each VPL by the
/// Fresnel transmittance of its receiver cosine (translucent receivers), `None` does not
/// (diffuse receivers).
#[must_use]
pub fn gather_at(vpls: &VplTable, bvh: &Bvh, x: Vec3, n: Vec3, eta: Option<f32>, c2: f32) -> Gathered {
    let mut acc = [0.0f64; 3];
    let mut half = [0.0f64; 3];
    let mut rays = 0u64;
    // The last ray's occluder, tried first on the next (Bvh::unoccluded_hinted).
    let mut hint = NO_HINT;
    for k in 0..vpls.len() {
        let kind = vpls.kind[k];
        let y = vpls.position(k);
        let (g, cos_r, w) = geometry_term(kind, y, vpls.normal(k), vpls.cos_spot[k], x, n, c2);
        if !(g > 0.0) {
            continue;
        }
        let ft = eta.map_or(1.0, |e| fresnel_transmittance(e, cos_r));
        if !(ft > 0.0) {
            continue;
        }
        let (o, d, tmax) = shadow_ray(bvh, kind, y, vpls.normal(k), x, n, w);
        rays += 1;
        if bvh.unoccluded_hinted(o, d, tmax, &mut hint) {
            let f = f64::from(g * ft);
            let phi = vpls.phi[k];
            let sign = f64::from(vpls.half[k]);
            for c in 0..3 {
                let t = f * f64::from(phi[c]);
                acc[c] += t;
                half[c] += sign * t;
            }
        }
    }
    Gathered { sum: acc, half, rays }
}
