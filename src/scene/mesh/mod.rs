//! Shape geometry in f64: meshes ([`obj`], [`ply`]), primitives ([`primitives`]: quads,
//! icospheres, boxes) as triangle soups, the shape transform, degenerate-triangle removal and
//! winding repair ([`winding`]).
//!
//! Everything here stays in f64 (docs/design.md §7): triangles only become f32 after the loader has
//! re-centred the whole scene, so a mesh placed at 10⁶ keeps the precision it has at the origin.
//! A triangle is `[v0, v1, v2]`; its geometric normal is `(v1 − v0) × (v2 − v0)`, the convention
//! of [`crate::tables::triangles::TriangleTable`].

pub mod obj;
pub mod ply;
pub mod primitives;
pub mod winding;

use std::path::Path;

use glam::{DMat3, DVec3};

use crate::error::{Error, Result};

pub use obj::{find_bad_line, parse_obj, read_obj};
pub use ply::{parse_ply, read_ply, write_ply_binary_le};
pub use primitives::{cuboid, disk, icosphere, quad, quad_frame, sphere};
pub use winding::repair_winding;

/// One triangle, counter-clockwise about its geometric normal.
pub type Tri = [DVec3; 3];

/// A mesh as read from a file: triangles and, when the file gives vertex normals (OBJ `vn`,
/// PLY `nx ny nz`), the normal at each corner of each triangle, as written (not necessarily
/// unit). Geometric normals come from the winding alone; these are for shading only.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub tris: Vec<Tri>,
    /// One entry per triangle, corners in the triangle's order; `None`: flat shading.
    pub normals: Option<Vec<Tri>>,
}

impl Mesh {
    /// A mesh without shading normals.
    #[must_use]
    pub fn flat(tris: Vec<Tri>) -> Self {
        Self { tris, normals: None }
    }

    /// Applies `p ↦ linear·p + translate` to the vertices and the inverse transpose of `linear`
    /// to the normals (which stay unnormalised; the table normalises). A mirror (det < 0) would
    /// turn the winding inward, so each triangle's corners 1 and 2 are swapped to keep it.
    pub fn transform(&mut self, linear: DMat3, translate: DVec3) {
        let mirror = linear.determinant() < 0.0;
        for tri in &mut self.tris {
            for v in tri.iter_mut() {
                *v = linear * *v + translate;
            }
            if mirror {
                tri.swap(1, 2);
            }
        }
        if let Some(ns) = &mut self.normals {
            let nm = linear.inverse().transpose();
            for tri in ns {
                for n in tri.iter_mut() {
                    *n = nm * *n;
                }
                if mirror {
                    tri.swap(1, 2);
                }
            }
        }
    }

    /// [`remove_degenerate`] keeping the normals of the triangles kept.
    pub fn remove_degenerate(&mut self) -> usize {
        let Some(ns) = &mut self.normals else {
            return remove_degenerate(&mut self.tris);
        };
        let Some((lo, hi)) = bounds(&self.tris) else {
            let n = self.tris.len();
            self.tris.clear();
            ns.clear();
            return n;
        };
        let min_area = DEGENERATE_AREA * (hi - lo).length_squared();
        let keep: Vec<bool> = self.tris.iter().map(|t| keeps(t, min_area)).collect();
        let before = self.tris.len();
        let mut k = keep.iter();
        self.tris.retain(|_| *k.next().unwrap_or(&false));
        let mut k = keep.iter();
        ns.retain(|_| *k.next().unwrap_or(&false));
        before - self.tris.len()
    }

    /// [`repair_winding`], swapping the corner normals of every flipped triangle with it.
    pub fn repair_winding(&mut self) -> usize {
        let before = self.normals.as_ref().map(|_| self.tris.clone());
        let flipped = repair_winding(&mut self.tris);
        if let (Some(before), Some(ns)) = (before, &mut self.normals) {
            for ((old, new), n) in before.iter().zip(&self.tris).zip(ns.iter_mut()) {
                if old != new {
                    n.swap(1, 2);
                }
            }
        }
        flipped
    }
}

/// Reads a mesh file, OBJ or PLY by its extension (case-insensitive).
///
/// # Errors
/// An input error naming `path` for another extension, else as [`read_obj`] or [`read_ply`].
pub fn read_mesh(path: &Path) -> Result<Mesh> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    match ext.as_str() {
        "obj" => read_obj(path),
        "ply" => read_ply(path),
        _ => Err(Error::input(
            path,
            "mesh",
            format!(
                "unknown mesh format {}; expected a .obj or .ply file",
                if ext.is_empty() {
                    "(no extension)".to_string()
                } else {
                    format!("\".{ext}\"")
                }
            ),
        )),
    }
}

/// Largest mesh file read, bytes (4 GiB): the whole file is held in memory while tobj parses it,
/// and at ~30 bytes per triangle line this is already beyond [`MAX_TRIANGLES`].
pub const MAX_MESH_BYTES: u64 = 1 << 32;

/// Largest number of triangles in one scene (2²⁵ ≈ 33.5 M). Loading holds each triangle as
/// 72 bytes of f64 (144 with corner normals) and the table as 92 bytes of f32 columns
/// (positions, normal, three corner normals, area, object), ~4.9 GB at the limit without
/// normals and ~7.9 GB with them, which leaves the 24 GiB machines room for the BVH and the
/// render.
pub const MAX_TRIANGLES: usize = 1 << 25;

/// Icosphere subdivision level of a `sphere` shape: 20·4⁴ = 5120 triangles. The inscribed
/// icosphere's area is 0.12% below 4πr² at level 4; level 3 (1280 triangles) is 0.48% below,
/// too close to the 0.5% target to leave room, and level 5 (0.03%) costs 4× the triangles.
/// See `sphere_area_is_within_half_a_percent`.
pub const SPHERE_SUBDIVISIONS: u32 = 4;

/// Triangles whose area is below this fraction of their shape's squared bounding-box diagonal
/// are degenerate: a normal computed from them is noise, and in f32 they may collapse to zero.
pub const DEGENERATE_AREA: f64 = 1e-12;

/// Uniform scale, then a rotation about +y, then a translation (docs/scenes.md, `[[shapes]]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub scale: f64,
    /// Degrees, right-handed about +y (so +x turns toward −z).
    pub rotate_y_deg: f64,
    pub translate: DVec3,
}

impl Transform {
    pub const IDENTITY: Self = Self {
        scale: 1.0,
        rotate_y_deg: 0.0,
        translate: DVec3::ZERO,
    };

    /// The rotation with the uniform scale folded in.
    #[must_use]
    pub fn linear(&self) -> DMat3 {
        DMat3::from_rotation_y(self.rotate_y_deg.to_radians()) * self.scale
    }

    /// Applies the transform to one point.
    #[inline]
    #[must_use]
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.linear() * p + self.translate
    }
}

/// Transforms every vertex in place. A positive uniform scale and a rotation keep the winding,
/// so normals stay outward (the loader rejects scale ≤ 0, which would mirror them).
pub fn transform_tris(tris: &mut [Tri], t: &Transform) {
    let m = t.linear();
    for tri in tris {
        for v in tri {
            *v = m * *v + t.translate;
        }
    }
}

/// Twice the area vector of a triangle, `(v1 − v0) × (v2 − v0)`.
#[inline]
#[must_use]
pub fn tri_cross(t: &Tri) -> DVec3 {
    (t[1] - t[0]).cross(t[2] - t[0])
}

/// Area of one triangle.
#[inline]
#[must_use]
pub fn tri_area(t: &Tri) -> f64 {
    0.5 * tri_cross(t).length()
}

/// Total area, summed in f64.
#[must_use]
pub fn total_area(tris: &[Tri]) -> f64 {
    tris.iter().map(tri_area).sum()
}

/// Signed volume enclosed by the triangles, relative to `reference` (divergence theorem:
/// Σ (v0 − r)·((v1 − r) × (v2 − r)) / 6). Positive for a closed mesh with outward normals, for
/// any reference point; for an open one it depends on the reference.
#[must_use]
pub fn signed_volume(tris: &[Tri], reference: DVec3) -> f64 {
    tris.iter()
        .map(|t| {
            let (a, b, c) = (t[0] - reference, t[1] - reference, t[2] - reference);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// Bounding box of the finite vertices, `None` if there are none.
#[must_use]
pub fn bounds(tris: &[Tri]) -> Option<(DVec3, DVec3)> {
    let mut it = tris.iter().flatten().filter(|v| v.is_finite());
    let first = *it.next()?;
    Some(it.fold((first, first), |(lo, hi), v| (lo.min(*v), hi.max(*v))))
}

/// Removes triangles that are non-finite, of zero area, or of area below
/// [`DEGENERATE_AREA`] × the shape's squared bounding-box diagonal; returns how many were removed.
/// The threshold is relative so that it means the same at every scale.
pub fn remove_degenerate(tris: &mut Vec<Tri>) -> usize {
    let Some((lo, hi)) = bounds(tris) else {
        let n = tris.len();
        tris.clear();
        return n;
    };
    let min_area = DEGENERATE_AREA * (hi - lo).length_squared();
    let before = tris.len();
    tris.retain(|t| keeps(t, min_area));
    before - tris.len()
}

/// Whether [`remove_degenerate`] keeps triangle `t`.
fn keeps(t: &Tri, min_area: f64) -> bool {
    let a = tri_area(t);
    t.iter().all(|v| v.is_finite()) && a.is_finite() && a > 0.0 && a >= min_area
}

/// Reads the file `path`, refusing it once it proves longer than `max` bytes (the length in
/// the metadata may be stale, or absent for a pipe).
///
/// # Errors
/// An I/O error naming `path`, or an input error if it holds more than `max` bytes.
pub fn read_at_most(path: &Path, max: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(max + 1).read_to_end(&mut bytes))
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > max {
        return Err(Error::input(
            path,
            "file",
            format!("more than the limit of {max} bytes"),
        ));
    }
    Ok(bytes)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::path::PathBuf;

    /// A fresh directory under the system temp dir, unique per call and process.
    pub(crate) fn temp_dir(tag: &str) -> PathBuf {
        static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let d = std::env::temp_dir().join(format!("tricut-scene-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn transform_scales_then_rotates_then_translates() {
        let t = Transform {
            scale: 2.0,
            rotate_y_deg: 90.0,
            translate: DVec3::new(1.0, 2.0, 3.0),
        };
        // +x scaled to 2, turned right-handed about +y onto −z, then moved.
        let p = t.apply(DVec3::X);
        assert!((p - DVec3::new(1.0, 2.0, 1.0)).length() < 1e-12, "{p}");
        let mut tris = vec![[DVec3::X, DVec3::Y, DVec3::Z]];
        transform_tris(&mut tris, &t);
        assert!((tris[0][0] - p).length() < 1e-12);
        assert!((tris[0][1] - DVec3::new(1.0, 4.0, 3.0)).length() < 1e-12);
        assert!((tris[0][2] - DVec3::new(3.0, 2.0, 3.0)).length() < 1e-12);
    }

    #[test]
    fn degenerate_triangles_are_removed() {
        let mut t = vec![
            [DVec3::ZERO, DVec3::X, DVec3::Y],
            [DVec3::ZERO, DVec3::X, DVec3::X * 2.0],              // collinear
            [DVec3::ZERO, DVec3::X, DVec3::new(0.5, 1e-13, 0.0)], // sliver below threshold
            [DVec3::ZERO, DVec3::X, DVec3::new(f64::NAN, 0.0, 0.0)],
        ];
        assert_eq!(remove_degenerate(&mut t), 3);
        assert_eq!(t.len(), 1);
    }

    #[test]
    fn read_at_most_refuses_a_longer_file() {
        let d = temp_dir("atmost");
        let p = d.join("f");
        std::fs::write(&p, b"12345").unwrap();
        assert_eq!(read_at_most(&p, 5).unwrap(), b"12345");
        let e = read_at_most(&p, 4).unwrap_err();
        assert!(e.message.contains("more than the limit of 4 bytes"), "{e}");
    }
}
