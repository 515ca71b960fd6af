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
            let cos_r = (-n.dot(y)).max(0.0);
            (cos_r, cos_r, -y)
        }
        VplKind::Surface | VplKind::Point => {
            let v = x - y;
            let d2 = v.length_squared();
            if !(d2 > 0.0) {
                // Coincident points: the direction is undefined and both cosines are taken
                // as zero (the clamp keeps G finite; the set of such pairs has measure zero).
                return (0.0, 0.0, Vec3::ZERO);
            }
            let d = d2.sqrt();
            let w = v / d;
            let cos_r = (-n.dot(w)).max(0.0);
            let emit = if kind == VplKind::Surface {
                n_k.dot(w).max(0.0)
            } else if cos_spot <= -1.0 || n_k.dot(w) >= cos_spot {
                1.0
            } else {
                0.0
            };
            (emit * cos_r / d2.max(c2), cos_r, -w)
        }
    }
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
