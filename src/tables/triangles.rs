//! The triangle table: every triangle of the scene, re-centred, as columns.

use glam::{DVec3, Vec3};

/// `(v1 − v0) × (v2 − v0)` of f32 vertices, in f64: the differences of f32 values are exact
/// in f64 and the products cannot overflow or underflow. In f32, `|c|` squares `|c|²` ∝ edge⁴:
/// a triangle with edges of 3·10⁹ units overflowed to an infinite area and one with edges of
/// 10⁻¹³ underflowed to zero, so the loader dropped whole shapes of a scene at those scales as
/// "degenerate" (found by tests/stress.rs).
#[inline]
#[must_use]
pub fn cross_f64(v0: Vec3, v1: Vec3, v2: Vec3) -> DVec3 {
    let (a, b, c) = (v0.as_dvec3(), v1.as_dvec3(), v2.as_dvec3());
    (b - a).cross(c - a)
}

/// All triangles of the world. Triangle ids index every column.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriangleTable {
    pub v0: Vec<Vec3>,
    pub v1: Vec<Vec3>,
    pub v2: Vec<Vec3>,
    /// Unit geometric normal, `(v1 − v0) × (v2 − v0)` normalised (outward on translucent
    /// objects once the loader has repaired the winding).
    pub normal: Vec<Vec3>,
    /// Unit shading normals at the corners v0, v1, v2, on the side of `normal` (equal to
    /// `normal` for a flat triangle). Only for shading: rays and culling use `normal`.
    pub n0: Vec<Vec3>,
    pub n1: Vec<Vec3>,
    pub n2: Vec<Vec3>,
    /// Area, scene units².
    pub area: Vec<f32>,
    /// Index of the [`crate::scene::Object`] the triangle belongs to.
    pub object: Vec<u32>,
}

impl TriangleTable {
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.v0.len()
    }

    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.v0.is_empty()
    }

    /// Appends one triangle; the normal and area are computed here, from the f32 vertices in
    /// f64 ([`cross_f64`]), then rounded.
    pub fn push(&mut self, v0: Vec3, v1: Vec3, v2: Vec3, object: u32) {
        self.push_shaded(v0, v1, v2, None, object);
    }

    /// Appends one triangle with corner normals (`None`: flat). Each corner normal is
    /// normalised in f64; one that is zero or non-finite becomes the geometric normal, and one
    /// on the other side of the triangle than its winding is negated, so the winding alone
    /// decides which side is out (it may have been repaired after the normals were written).
    pub fn push_shaded(&mut self, v0: Vec3, v1: Vec3, v2: Vec3, corners: Option<[DVec3; 3]>, object: u32) {
        let c = cross_f64(v0, v1, v2);
        let len = c.length();
        let normal = if len > 0.0 { (c / len).as_vec3() } else { Vec3::Z };
        let corner = |n: DVec3| -> Vec3 {
            let l = n.length();
            if !(l.is_finite() && l > 0.0) {
                return normal;
            }
            let u = (n / l).as_vec3();
            if u.dot(normal) < 0.0 { -u } else { u }
        };
        let [a, b, d] = corners.map_or([normal; 3], |ns| ns.map(corner));
        self.v0.push(v0);
        self.v1.push(v1);
        self.v2.push(v2);
        self.normal.push(normal);
        self.n0.push(a);
        self.n1.push(b);
        self.n2.push(d);
        self.area.push((0.5 * len) as f32);
        self.object.push(object);
    }

    /// The shading normal at barycentric `(u, v)` of triangle `t`: the corner normals
    /// interpolated and normalised (Phong 1975). A flat triangle returns its geometric normal
    /// bit for bit, so flat meshes shade exactly as they did before corner normals existed.
    #[inline]
    #[must_use]
    pub fn shading_normal(&self, t: usize, u: f32, v: f32) -> Vec3 {
        let (a, b, c) = (self.n0[t], self.n1[t], self.n2[t]);
        if a == b && b == c {
            return a;
        }
        let n = (1.0 - u - v) * a + u * b + v * c;
        let l = n.length();
        if l.is_finite() && l > 1e-6 {
            n / l
        } else {
            self.normal[t]
        }
    }

    /// The point at barycentric `(u, v)` of triangle `t`.
    #[inline]
    #[must_use]
    pub fn point(&self, t: usize, u: f32, v: f32) -> Vec3 {
        self.v0[t] + u * (self.v1[t] - self.v0[t]) + v * (self.v2[t] - self.v0[t])
    }

    /// The shading normal at point `p` on (or next to) triangle `t`: `p`'s barycentrics in the
    /// triangle's plane, clamped to the triangle, then [`Self::shading_normal`]. For a ray hit,
    /// whose barycentrics the BVH does not return.
    #[inline]
    #[must_use]
    pub fn shading_normal_at(&self, t: usize, p: Vec3) -> Vec3 {
        let (a, b, c) = (self.n0[t], self.n1[t], self.n2[t]);
        if a == b && b == c {
            return a;
        }
        // Cramer's rule on the edge vectors (Ericson, Real-Time Collision Detection, §3.4).
        let (e1, e2, d) = (self.v1[t] - self.v0[t], self.v2[t] - self.v0[t], p - self.v0[t]);
        let (d11, d12, d22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
        let (d1p, d2p) = (e1.dot(d), e2.dot(d));
        let den = d11 * d22 - d12 * d12;
        if !(den.is_finite() && den > 0.0) {
            return self.normal[t];
        }
        let u = ((d22 * d1p - d12 * d2p) / den).clamp(0.0, 1.0);
        let v = ((d11 * d2p - d12 * d1p) / den).clamp(0.0, 1.0 - u);
        self.shading_normal(t, u, v)
    }

    /// Checks that every column has one length and every value is finite.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.len();
        for (name, len) in [
            ("v1", self.v1.len()),
            ("v2", self.v2.len()),
            ("normal", self.normal.len()),
            ("n0", self.n0.len()),
            ("n1", self.n1.len()),
            ("n2", self.n2.len()),
            ("area", self.area.len()),
            ("object", self.object.len()),
        ] {
            if len != n {
                return Err(format!("triangle column {name} has {len} rows, expected {n}"));
            }
        }
        for t in 0..n {
            if !(self.v0[t].is_finite() && self.v1[t].is_finite() && self.v2[t].is_finite()) {
                return Err(format!("triangle {t} has a non-finite vertex"));
            }
            if !(self.n0[t].is_finite() && self.n1[t].is_finite() && self.n2[t].is_finite()) {
                return Err(format!("triangle {t} has a non-finite corner normal"));
            }
            if !(self.area[t].is_finite() && self.area[t] > 0.0) {
                return Err(format!("triangle {t} has area {}", self.area[t]));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shading_normal_of_flat_triangle_is_the_geometric_normal_bit_for_bit() {
        let mut t = TriangleTable::default();
        t.push(Vec3::ZERO, Vec3::new(1.0, 0.1, 0.0), Vec3::new(0.2, 1.0, 0.3), 0);
        for (u, v) in [(0.0, 0.0), (0.3, 0.3), (0.9, 0.05)] {
            assert_eq!(t.shading_normal(0, u, v), t.normal[0]);
        }
    }

    #[test]
    fn shading_normal_interpolates_corners_and_faces_the_winding() {
        let mut t = TriangleTable::default();
        let s = 0.6f64;
        // Corner 2's normal is written inward: it is turned to the winding's side.
        let ns = [DVec3::Z, DVec3::new(s, 0.0, 0.8), DVec3::new(0.0, -s, -0.8)];
        t.push_shaded(Vec3::ZERO, Vec3::X, Vec3::Y, Some(ns), 0);
        assert_eq!(t.n2[0], Vec3::new(0.0, 0.6, 0.8));
        assert_eq!(t.shading_normal(0, 0.0, 0.0), Vec3::Z);
        assert!((t.shading_normal(0, 1.0, 0.0) - Vec3::new(0.6, 0.0, 0.8)).length() < 1e-6);
        let mid = t.shading_normal(0, 0.5, 0.0);
        assert!((mid - Vec3::new(0.3, 0.0, 0.9).normalize()).length() < 1e-6, "{mid}");
        assert!(t.validate().is_ok());
        // At a point, through its barycentrics: corner 1 and the edge midpoint.
        assert!((t.shading_normal_at(0, Vec3::X) - Vec3::new(0.6, 0.0, 0.8)).length() < 1e-6);
        assert!((t.shading_normal_at(0, Vec3::new(0.5, 0.0, 0.0)) - mid).length() < 1e-6);
        // A zero corner normal falls back to the geometric one.
        t.push_shaded(Vec3::ZERO, Vec3::X, Vec3::Y, Some([DVec3::ZERO, DVec3::Z, DVec3::Z]), 0);
        assert_eq!(t.n0[1], Vec3::Z);
    }
}
