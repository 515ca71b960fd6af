//! The geometry term `G(y_k, x)` of docs/design.md §1 for the three VPL kinds.

use glam::Vec3;

use crate::tables::vpl::VplKind;

/// `G` and the receiver cosine `max(0, −n·ω)` for a VPL of `kind` at `y` (normal or spot
/// axis `n_k`, spot cosine `cos_spot`, −1 for omni) lighting point `x` with normal `n`.
/// For a directional VPL `y` is the unit travel direction. `c2` is the squared clamping
/// distance. Returns `(G, cos_receiver, w)` with `w` the unit direction from `x` toward the
/// light (for the shadow ray).
#[inline]
#[must_use]
pub fn geometry_term(kind: VplKind, y: Vec3, n_k: Vec3, cos_spot: f32, x: Vec3, n: Vec3, c2: f32) -> (f32, f32, Vec3) {
    match kind {
        VplKind::Directional => {
            let cos_r = directional_cos(n.to_array(), y.to_array());
            (cos_r, cos_r, -y)
        }
        VplKind::Surface | VplKind::Point => {
            let (d2, w, cos_r) = toward(x.to_array(), n.to_array(), y.to_array());
            if !(d2 > 0.0) {
                // Coincident points: the direction is undefined and both cosines are taken
                // as zero (the clamp keeps G finite; the set of such pairs has measure zero).
                return (0.0, 0.0, Vec3::ZERO);
            }
            let emit = emitted(kind, n_k.to_array(), cos_spot, w);
            (local_g(d2, emit, cos_r, c2), cos_r, -Vec3::from_array(w))
        }
    }
}

// The steps of `geometry_term` on arrays, shared with the lanes of
// `kernels::bounds::geometry_values`, so that a bound over many VPLs computes each VPL's `G`
// bit for bit as a sample does.

/// `a · b` in glam's order of operations (`Vec3::dot`).
#[inline(always)]
#[must_use]
pub fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] * b[0]) + (a[1] * b[1]) + (a[2] * b[2])
}

/// A directional VPL's `G` (the receiver cosine) at a receiver of normal `n`, `y` the
/// direction its light travels.
#[inline(always)]
#[must_use]
pub fn directional_cos(n: [f32; 3], y: [f32; 3]) -> f32 {
    (-dot3(n, y)).max(0.0)
}

/// From receiver `x` (normal `n`) toward a VPL at `y`: `|x − y|²`, the unit `(x − y) / |x − y|`
/// and the receiver cosine (NaN direction for coincident points, which `local_g` maps to 0).
#[inline(always)]
#[must_use]
pub fn toward(x: [f32; 3], n: [f32; 3], y: [f32; 3]) -> (f32, [f32; 3], f32) {
    let v = [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
    let d2 = dot3(v, v);
    let d = d2.sqrt();
    let w = [v[0] / d, v[1] / d, v[2] / d];
    (d2, w, (-dot3(n, w)).max(0.0))
}

/// The emission factor of a surface VPL (its cosine) or a point VPL (1 inside its spot cone
/// of cosine `cos_spot`, −1 for omni, else 0) toward `w`, the unit direction from it to the
/// receiver.
#[inline(always)]
#[must_use]
pub fn emitted(kind: VplKind, n_k: [f32; 3], cos_spot: f32, w: [f32; 3]) -> f32 {
    let c = dot3(n_k, w);
    if kind == VplKind::Surface {
        c.max(0.0)
    } else if cos_spot <= -1.0 || c >= cos_spot {
        1.0
    } else {
        0.0
    }
}

/// A surface or point VPL's `G` from [`toward`]'s values and its emission factor; 0 for
/// coincident points.
#[inline(always)]
#[must_use]
pub fn local_g(d2: f32, emit: f32, cos_r: f32, c2: f32) -> f32 {
    let g = emit * cos_r / d2.max(c2);
    if d2 > 0.0 { g } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_surface_facing_pair_is_inverse_square() {
        let (g, c, w) = geometry_term(
            VplKind::Surface,
            Vec3::new(0.0, 2.0, 0.0),
            Vec3::NEG_Y,
            -1.0,
            Vec3::ZERO,
            Vec3::Y,
            0.0,
        );
        assert!((g - 0.25).abs() < 1e-7);
        assert_eq!(c, 1.0);
        assert!((w - Vec3::Y).length() < 1e-7);
    }

    #[test]
    fn geometry_clamp_bounds_close_pairs() {
        let (g, _, _) = geometry_term(
            VplKind::Point,
            Vec3::new(0.0, 1e-3, 0.0),
            Vec3::ZERO,
            -1.0,
            Vec3::ZERO,
            Vec3::Y,
            0.01,
        );
        assert!((g - 100.0).abs() < 1e-3);
    }

    #[test]
    fn geometry_spot_outside_cone_is_zero() {
        let axis = Vec3::NEG_Y;
        let cos30 = 30f32.to_radians().cos();
        let inside = geometry_term(
            VplKind::Point,
            Vec3::Y,
            axis,
            cos30,
            Vec3::new(0.1, 0.0, 0.0),
            Vec3::Y,
            0.0,
        )
        .0;
        let outside = geometry_term(
            VplKind::Point,
            Vec3::Y,
            axis,
            cos30,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::Y,
            0.0,
        )
        .0;
        assert!(inside > 0.0);
        assert_eq!(outside, 0.0);
    }

    #[test]
    fn geometry_directional_is_receiver_cosine() {
        let dir = Vec3::new(0.0, -1.0, 0.0);
        let (g, _, w) = geometry_term(VplKind::Directional, dir, Vec3::ZERO, -1.0, Vec3::ZERO, Vec3::Y, 1.0);
        assert_eq!(g, 1.0);
        assert_eq!(w, Vec3::Y);
        let back = geometry_term(
            VplKind::Directional,
            dir,
            Vec3::ZERO,
            -1.0,
            Vec3::ZERO,
            Vec3::NEG_Y,
            1.0,
        )
        .0;
        assert_eq!(back, 0.0);
    }
}
