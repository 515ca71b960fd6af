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
        let c = cross_f64(v0, v1, v2);
        let len = c.length();
        self.v0.push(v0);
        self.v1.push(v1);
        self.v2.push(v2);
        self.normal.push(if len > 0.0 { (c / len).as_vec3() } else { Vec3::Z });
        self.area.push((0.5 * len) as f32);
        self.object.push(object);
    }

    /// The point at barycentric `(u, v)` of triangle `t`.
    #[inline]
    #[must_use]
    pub fn point(&self, t: usize, u: f32, v: f32) -> Vec3 {
        self.v0[t] + u * (self.v1[t] - self.v0[t]) + v * (self.v2[t] - self.v0[t])
    }

    /// Checks that every column has one length and every value is finite.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.len();
        for (name, len) in [
            ("v1", self.v1.len()),
            ("v2", self.v2.len()),
            ("normal", self.normal.len()),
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
            if !(self.area[t].is_finite() && self.area[t] > 0.0) {
                return Err(format!("triangle {t} has area {}", self.area[t]));
            }
        }
        Ok(())
    }
}
