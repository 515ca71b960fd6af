//! Shape geometry in f64: OBJ meshes, quads, icospheres and boxes as triangle soups, the
//! shape transform, degenerate-triangle removal and winding repair.
//!
//! Everything here stays in f64 (docs/design.md §7): triangles only become f32 after the loader has
//! re-centred the whole scene, so a mesh placed at 10⁶ keeps the precision it has at the origin.
//! A triangle is `[v0, v1, v2]`; its geometric normal is `(v1 − v0) × (v2 − v0)`, the convention
//! of [`crate::tables::triangles::TriangleTable`].

use std::collections::{HashMap, VecDeque};
use std::path::Path;

use glam::{DMat3, DVec3};

use crate::error::{Error, Result};

/// One triangle, counter-clockwise about its geometric normal.
pub type Tri = [DVec3; 3];

/// Largest mesh file read, bytes (4 GiB): the whole file is held in memory while tobj parses it,
/// and at ~30 bytes per triangle line this is already beyond [`MAX_TRIANGLES`].
pub const MAX_MESH_BYTES: u64 = 1 << 32;

/// Largest number of triangles in one scene (2²⁵ ≈ 33.5 M). Loading holds each triangle as
/// 72 bytes of f64 and the table as 56 bytes of f32 columns, ~4.3 GB at the limit, which leaves
/// the 24 GiB machines room for the BVH and the render.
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
    fn linear(&self) -> DMat3 {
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
    tris.retain(|t| {
        let a = tri_area(t);
        t.iter().all(|v| v.is_finite()) && a.is_finite() && a > 0.0 && a >= min_area
    });
    before - tris.len()
}

/// Reads a Wavefront OBJ file (every object and group, polygons fan-triangulated; `.mtl` files
/// are ignored, since materials come from the scene). Errors name `path`.
pub fn read_obj(path: &Path) -> Result<Vec<Tri>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    // A device or FIFO has no length to check: /dev/zero would be read until memory runs out,
    // a terminal or an unconnected FIFO would block forever. A mesh is always a regular file.
    if !meta.is_file() {
        return Err(Error::input(path, "OBJ", "not a regular file"));
    }
    if meta.len() > MAX_MESH_BYTES {
        return Err(Error::input(
            path,
            "OBJ",
            format!("file is {} bytes, more than the limit of {MAX_MESH_BYTES}", meta.len()),
        ));
    }
    let bytes = read_at_most(path, MAX_MESH_BYTES)?;
    parse_obj(&bytes, path)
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

/// Parses OBJ text already in memory; `path` is only for messages.
///
/// A non-finite vertex is an error naming its line (tobj parses `nan` and `inf` as floats);
/// a file without a single face is an error rather than an invisible shape. The statements
/// tobj rejects without saying where (a vertex without three numbers, a face index that is
/// not a number or out of range, text that is not UTF-8) are found first by [`find_bad_line`],
/// so the message names the line. A face with fewer than three vertices (`f 1 2`) is rejected
/// too, naming its line: it is not a polygon (OBJ writes polylines as `l`), tobj would drop it
/// silently, and a file that has one is more likely garbled or from a broken exporter than
/// meant, so rendering the rest would hide the damage.
pub fn parse_obj(bytes: &[u8], path: &Path) -> Result<Vec<Tri>> {
    if let Some((line, detail)) = find_bad_line(bytes) {
        return Err(Error::input(path, format!("line {line}"), detail));
    }
    // `..Default::default()` fills the fields tobj adds under its `merging` and `reordering`
    // features (off here, hence the lint), so enabling them elsewhere keeps this compiling.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    // tobj is not ours to audit for panics on hostile input; a panic there must still end as a
    // message, never as a crash of the renderer.
    let loaded = std::panic::catch_unwind(|| {
        tobj::load_obj_buf(&mut &bytes[..], &options, |_| Ok((Vec::new(), Default::default())))
    })
    .map_err(|_| Error::input(path, "OBJ", "the OBJ parser failed on this file"))?;
    let (models, _materials) = loaded.map_err(|e| Error::input(path, "OBJ", format!("malformed OBJ: {e}")))?;

    let mut tris = Vec::new();
    for model in &models {
        let m = &model.mesh;
        let count = m.indices.len() / 3;
        if tris.len() + count > MAX_TRIANGLES {
            return Err(Error::input(
                path,
                "OBJ",
                format!("more than {MAX_TRIANGLES} triangles"),
            ));
        }
        let vertex = |i: u32| -> Result<DVec3> {
            let i = i as usize;
            let p = m
                .positions
                .get(3 * i..3 * i + 3)
                .ok_or_else(|| Error::input(path, "OBJ", format!("face index {} out of range", i + 1)))?;
            Ok(DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
        };
        for f in m.indices.chunks_exact(3) {
            tris.push([vertex(f[0])?, vertex(f[1])?, vertex(f[2])?]);
        }
        // Report a bad vertex by its own line, not by the faces that use it.
        if let Some(k) =
            (0..m.positions.len() / 3).find(|&k| !m.positions[3 * k..3 * k + 3].iter().all(|c| c.is_finite()))
        {
            let p = &m.positions[3 * k..3 * k + 3];
            return Err(Error::input(
                path,
                vertex_line(bytes, k).map_or_else(|| format!("vertex {}", k + 1), |l| format!("line {l}")),
                format!("non-finite vertex [{}, {}, {}]", p[0], p[1], p[2]),
            ));
        }
    }
    if tris.is_empty() {
        return Err(Error::input(path, "OBJ", "no faces"));
    }
    Ok(tris)
}

/// The first line (1-based) of OBJ text with a statement that cannot be read, and why.
///
/// Checks only what tobj also rejects or what this loader must not drop silently: `v` with
/// fewer than three numbers, `f` with fewer than three vertices, a face index that is not a
/// non-zero integer or points past the vertices defined so far (negative indices count back
/// from the last one), a texture or normal index that is not a non-zero integer, and lines
/// that are not UTF-8. (`#` starts a comment only at the start of a line, as for tobj.)
#[must_use]
pub fn find_bad_line(bytes: &[u8]) -> Option<(usize, String)> {
    let (mut nv, mut nt, mut nn) = (0i64, 0i64, 0i64);
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line_no = i + 1;
        let Ok(text) = std::str::from_utf8(raw) else {
            return Some((line_no, "not UTF-8 text".into()));
        };
        let mut words = text.split_ascii_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        let args: Vec<&str> = words.collect();
        match keyword {
            "v" | "vn" => {
                if args.len() < 3 || args[..3].iter().any(|a| a.parse::<f32>().is_err()) {
                    return Some((
                        line_no,
                        format!("\"{}\": a {keyword} statement needs three numbers", text.trim()),
                    ));
                }
                if keyword == "v" {
                    nv += 1;
                } else {
                    nn += 1;
                }
            }
            "vt" => {
                if args.is_empty() || args[0].parse::<f32>().is_err() {
                    return Some((line_no, format!("\"{}\": a vt statement needs a number", text.trim())));
                }
                nt += 1;
            }
            "f" => {
                if args.len() < 3 {
                    return Some((
                        line_no,
                        format!(
                            "\"{}\": a face needs at least three vertices, this one has {}",
                            text.trim(),
                            args.len()
                        ),
                    ));
                }
                for a in &args {
                    let mut parts = a.split('/');
                    for (k, (what, count)) in [("vertex", nv), ("texture", nt), ("normal", nn)]
                        .into_iter()
                        .enumerate()
                    {
                        let Some(p) = parts.next() else { break };
                        if p.is_empty() && k > 0 {
                            continue;
                        }
                        // tobj accepts texture and normal indices it has no data for (it
                        // ignores them here), so only their syntax is checked.
                        let ok = p
                            .parse::<i64>()
                            .ok()
                            .filter(|&x| x != 0)
                            .map(|x| if x < 0 { count + 1 + x } else { x })
                            .is_some_and(|x| k > 0 || (x >= 1 && x <= count));
                        if !ok {
                            return Some((
                                line_no,
                                if k == 0 {
                                    format!(
                                        "face vertex index \"{p}\" in \"{a}\" does not name one of the {count} vertices defined above this line"
                                    )
                                } else {
                                    format!("face {what} index \"{p}\" in \"{a}\" is not a non-zero integer")
                                },
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    None
}

/// The 1-based line of the `k`-th (0-based) `v` statement. With `single_index` tobj
/// re-indexes positions per model, so this is exact for single-object files and a best guess
/// for the others; the message still carries the value.
fn vertex_line(bytes: &[u8], k: usize) -> Option<usize> {
    bytes
        .split(|&b| b == b'\n')
        .enumerate()
        .filter(|(_, l)| {
            let l = l.trim_ascii_start();
            l.starts_with(b"v ") || l.starts_with(b"v\t")
        })
        .nth(k)
        .map(|(i, _)| i + 1)
}

/// The tangent frame `(u, v)` of a quad with unit normal `n`: right-handed, `u × v = n`.
/// Deterministic and chosen so that size `[w, h]` reads naturally: a floor (normal ±y) has `w`
/// along ±x and `h` along ∓z; a wall has `w` horizontal and `h` vertical.
#[must_use]
pub fn quad_frame(n: DVec3) -> (DVec3, DVec3) {
    let helper = if n.y.abs() > 0.9 { DVec3::Z } else { DVec3::Y };
    let u = n.cross(helper).normalize();
    (u, n.cross(u))
}

/// A rectangle of `size = [w, h]` centred at `center`, facing unit `normal`: two triangles
/// whose geometric normal is `normal` (an emitter quad emits toward it).
#[must_use]
pub fn quad(center: DVec3, normal: DVec3, size: [f64; 2]) -> Vec<Tri> {
    let (u, v) = quad_frame(normal);
    let (hu, hv) = (u * (0.5 * size[0]), v * (0.5 * size[1]));
    let p00 = center - hu - hv;
    let p10 = center + hu - hv;
    let p11 = center + hu + hv;
    let p01 = center - hu + hv;
    vec![[p00, p10, p11], [p00, p11, p01]]
}

/// An icosphere of [`SPHERE_SUBDIVISIONS`] levels inscribed in the sphere, outward. Edge
/// midpoints are shared, so the mesh is watertight with bit-identical shared vertices.
#[must_use]
pub fn sphere(center: DVec3, radius: f64) -> Vec<Tri> {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut verts: Vec<DVec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| DVec3::from_array(*p).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..SPHERE_SUBDIVISIONS {
        let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
        let mut mid = |a: u32, b: u32, verts: &mut Vec<DVec3>| -> u32 {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let m = (verts[a as usize] + verts[b as usize]).normalize();
                verts.push(m);
                (verts.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = mid(a, b, &mut verts);
            let bc = mid(b, c, &mut verts);
            let ca = mid(c, a, &mut verts);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    faces
        .iter()
        .map(|f| f.map(|i| center + radius * verts[i as usize]))
        .collect()
}

/// An axis-aligned box as 12 triangles with outward normals.
#[must_use]
pub fn cuboid(min: DVec3, max: DVec3) -> Vec<Tri> {
    let c = |i: usize| {
        DVec3::new(
            if i & 1 == 0 { min.x } else { max.x },
            if i & 2 == 0 { min.y } else { max.y },
            if i & 4 == 0 { min.z } else { max.z },
        )
    };
    // Each face as a quad counter-clockwise seen from outside.
    const FACES: [[usize; 4]; 6] = [
        [0, 4, 6, 2], // −x
        [1, 3, 7, 5], // +x
        [0, 1, 5, 4], // −y
        [2, 6, 7, 3], // +y
        [0, 2, 3, 1], // −z
        [4, 5, 7, 6], // +z
    ];
    FACES
        .iter()
        .flat_map(|&[a, b, cc, d]| [[c(a), c(b), c(cc)], [c(a), c(cc), c(d)]])
        .collect()
}

/// Bit pattern of a position, with −0 folded into +0, for welding vertices that are the same
/// point (OBJ files with `single_index` duplicate vertices that differ only in normal or uv).
fn weld_key(v: DVec3) -> [u64; 3] {
    v.to_array().map(|c| if c == 0.0 { 0 } else { c.to_bits() })
}

/// Makes the winding of a translucent shape consistent and outward; returns how many
/// triangles were flipped.
///
/// 1. Orientation over edge adjacency: vertices are welded by exact position, and a BFS over
///    shared edges flips every neighbour that runs a shared edge in the same direction as the
///    triangle it was reached from (two consistently wound neighbours run it opposite ways).
///    Non-manifold edges (three or more triangles) link nobody; a conflict around a
///    non-orientable loop keeps the first orientation reached.
/// 2. Outward per connected component: a component whose signed volume about its own centroid
///    is negative is flipped whole. A flat or open component whose volume is negligible
///    (below 1e-9 × its bbox diagonal³) is left as it is, since "outward" means nothing there.
///
/// Only for translucent shapes: an emitter's winding says which way it emits and a diffuse
/// surface is two-sided, so the loader leaves those alone.
pub fn repair_winding(tris: &mut [Tri]) -> usize {
    let n = tris.len();
    if n == 0 {
        return 0;
    }
    // Weld.
    let mut ids: HashMap<[u64; 3], u32> = HashMap::new();
    let tri_ids: Vec<[u32; 3]> = tris
        .iter()
        .map(|t| {
            t.map(|v| {
                let next = ids.len() as u32;
                *ids.entry(weld_key(v)).or_insert(next)
            })
        })
        .collect();
    // Edges sorted by (undirected key, triangle): a deterministic grouping without a map of
    // vectors. `forward` says the triangle runs the edge from the lower id to the higher.
    let mut edges: Vec<(u64, u32, bool)> = Vec::with_capacity(3 * n);
    for (t, ids) in tri_ids.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (ids[k], ids[(k + 1) % 3]);
            if a != b {
                let key = (u64::from(a.min(b)) << 32) | u64::from(a.max(b));
                edges.push((key, t as u32, a < b));
            }
        }
    }
    edges.sort_unstable();
    // Adjacency as CSR: (neighbour, same_direction), over manifold edges only. An edge with
    // three or more users says nothing about which two are the surface's neighbours: linking
    // every user to the first one (as before) let one extra triangle on a cube edge — listed
    // first in the file, a fin or a sliver that collapses in f32 — turn 6 of the cube's 12
    // correctly wound triangles inward (found by tests/stress.rs). Without those links the
    // surface still connects through its other edges, and the extra triangle becomes a
    // component of its own.
    let mut pairs: Vec<(u32, u32, bool)> = Vec::new();
    for group in edges.chunk_by(|x, y| x.0 == y.0) {
        if let [(_, t0, f0), (_, t, f)] = *group
            && t != t0
        {
            pairs.push((t0, t, f0 == f));
            pairs.push((t, t0, f0 == f));
        }
    }
    pairs.sort_unstable();
    let mut start = vec![0usize; n + 1];
    for &(t, _, _) in &pairs {
        start[t as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }

    let mut flip = vec![false; n];
    let mut component = vec![u32::MAX; n];
    let mut members: Vec<Vec<u32>> = Vec::new();
    let mut queue = VecDeque::new();
    for seed in 0..n {
        if component[seed] != u32::MAX {
            continue;
        }
        let c = members.len() as u32;
        let mut list = vec![seed as u32];
        component[seed] = c;
        queue.push_back(seed);
        while let Some(t) = queue.pop_front() {
            for &(_, nb, same) in &pairs[start[t]..start[t + 1]] {
                let nb = nb as usize;
                if component[nb] == u32::MAX {
                    component[nb] = c;
                    flip[nb] = flip[t] ^ same;
                    list.push(nb as u32);
                    queue.push_back(nb);
                }
            }
        }
        members.push(list);
    }

    let oriented = |t: usize, flip: &[bool]| -> Tri {
        let [a, b, c] = tris[t];
        if flip[t] { [a, c, b] } else { [a, b, c] }
    };
    for list in &members {
        let comp: Vec<Tri> = list.iter().map(|&t| oriented(t as usize, &flip)).collect();
        let Some((lo, hi)) = bounds(&comp) else {
            continue;
        };
        let centroid = comp.iter().flatten().sum::<DVec3>() / (3 * comp.len()) as f64;
        let volume = signed_volume(&comp, centroid);
        if volume < -1e-9 * (hi - lo).length().powi(3) {
            for &t in list {
                flip[t as usize] = !flip[t as usize];
            }
        }
    }

    let mut flipped = 0;
    for (t, f) in flip.iter().enumerate() {
        if *f {
            tris[t].swap(1, 2);
            flipped += 1;
        }
    }
    flipped
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::f64::consts::PI;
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

    fn normal(t: &Tri) -> DVec3 {
        tri_cross(t).normalize()
    }

    #[test]
    fn quad_normal_and_area_match_the_request() {
        for n in [
            DVec3::Y,
            -DVec3::Y,
            DVec3::X,
            -DVec3::Z,
            DVec3::new(1.0, 2.0, -3.0).normalize(),
        ] {
            let q = quad(DVec3::new(1.0, 2.0, 3.0), n, [2.0, 0.5]);
            assert_eq!(q.len(), 2);
            for t in &q {
                assert!((normal(t) - n).length() < 1e-12, "{n}: {}", normal(t));
            }
            // Area w·h exactly up to rounding.
            assert!((total_area(&q) - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn quad_frame_floor_is_x_by_z() {
        let (u, v) = quad_frame(DVec3::Y);
        assert_eq!(u, DVec3::X);
        assert_eq!(v.abs(), DVec3::Z);
        assert_eq!(u.cross(v), DVec3::Y);
    }

    #[test]
    fn sphere_area_is_within_half_a_percent() {
        let r = 0.5;
        let s = sphere(DVec3::new(0.0, 0.5, 0.0), r);
        assert_eq!(s.len(), 20 * 4usize.pow(SPHERE_SUBDIVISIONS));
        let rel = total_area(&s) / (4.0 * PI * r * r) - 1.0;
        // Inscribed, so always below; the target is 0.5%, level 4 gives 0.1195%.
        assert!(rel < 0.0 && rel > -0.005, "relative area error {rel}");
        assert!((rel + 0.001195).abs() < 1e-5, "relative area error {rel}");
        assert!(signed_volume(&s, DVec3::ZERO) > 0.0);
        // Watertight and consistent: repair finds nothing to flip.
        let mut s2 = s.clone();
        assert_eq!(repair_winding(&mut s2), 0);
    }

    #[test]
    fn box_normals_point_outward() {
        let lo = DVec3::new(-1.0, 0.0, -1.0);
        let hi = DVec3::new(1.0, 2.0, 1.0);
        let b = cuboid(lo, hi);
        assert_eq!(b.len(), 12);
        let vol = signed_volume(&b, DVec3::new(5.0, -3.0, 2.0));
        assert!((vol - 8.0).abs() < 1e-12, "volume {vol}");
        assert!((total_area(&b) - 2.0 * (4.0 + 4.0 + 4.0)).abs() < 1e-12);
        let centre = (lo + hi) / 2.0;
        for t in &b {
            let c = (t[0] + t[1] + t[2]) / 3.0;
            assert!(normal(t).dot(c - centre) > 0.0);
        }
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
    fn winding_repair_of_half_flipped_cube_restores_the_clean_cube() {
        let clean = cuboid(DVec3::ZERO, DVec3::ONE);
        let mut broken = clean.clone();
        for t in broken.iter_mut().step_by(2) {
            t.swap(1, 2);
        }
        assert_eq!(repair_winding(&mut broken), 6);
        assert_eq!(broken, clean);
        assert!(signed_volume(&broken, DVec3::ZERO) > 0.0);
    }

    #[test]
    fn winding_repair_of_inside_out_cube_flips_every_face() {
        let clean = cuboid(DVec3::ZERO, DVec3::ONE);
        let mut inverted = clean.clone();
        for t in &mut inverted {
            t.swap(1, 2);
        }
        assert_eq!(repair_winding(&mut inverted), 12);
        assert_eq!(inverted, clean);
    }

    #[test]
    fn winding_repair_handles_two_components_separately() {
        let a = cuboid(DVec3::ZERO, DVec3::ONE);
        let mut b = cuboid(DVec3::splat(3.0), DVec3::splat(4.0));
        for t in &mut b {
            t.swap(1, 2);
        }
        let mut both: Vec<Tri> = a.iter().chain(&b).copied().collect();
        assert_eq!(repair_winding(&mut both), 12);
        assert_eq!(&both[..12], &a[..]);
        assert_eq!(&both[12..], &cuboid(DVec3::splat(3.0), DVec3::splat(4.0))[..]);
    }

    #[test]
    fn winding_repair_ignores_a_fin_on_an_edge_listed_first() {
        // A clean cube with one extra triangle on its edge (0,0,0)-(1,0,0), first in the list,
        // wound either way: no cube triangle may flip.
        for fin in [
            [DVec3::ZERO, DVec3::X, DVec3::new(0.5, -0.3, -0.3)],
            [DVec3::X, DVec3::ZERO, DVec3::new(0.5, -0.3, -0.3)],
        ] {
            let clean = cuboid(DVec3::ZERO, DVec3::ONE);
            let mut t = vec![fin];
            t.extend(clean.iter().copied());
            repair_winding(&mut t);
            assert_eq!(&t[1..], &clean[..], "fin {fin:?}");
        }
    }

    #[test]
    fn winding_repair_of_empty_and_single_triangle_is_a_no_op() {
        assert_eq!(repair_winding(&mut []), 0);
        let mut one = vec![[DVec3::ZERO, DVec3::X, DVec3::Y]];
        assert_eq!(repair_winding(&mut one), 0);
        assert_eq!(one[0], [DVec3::ZERO, DVec3::X, DVec3::Y]);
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
    fn obj_with_quads_and_two_objects_is_triangulated() {
        let text = b"o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\no b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 5/1 6/1 7/1\nmtllib x.mtl\nusemtl y\n";
        let t = parse_obj(text, Path::new("t.obj")).unwrap();
        assert_eq!(t.len(), 3);
        assert!((total_area(&t) - 1.5).abs() < 1e-6);
        assert!(normal(&t[0]).dot(DVec3::Z) > 0.99);
    }

    #[test]
    fn obj_face_out_of_range_is_rejected_naming_the_file() {
        let e = parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n", Path::new("bad.obj")).unwrap_err();
        assert!(e.message.starts_with("bad.obj: line 4: "), "{e}");
        assert!(e.message.contains("\"99\""), "{e}");
    }

    #[test]
    fn obj_garbage_is_rejected_naming_the_file() {
        for text in [
            &b"this is not an obj file\n\x00\x01"[..],
            b"v 0 0\nf 1 2 3\n",
            b"v a b c\n",
            b"f 0 0 0\n",
            b"v 0 0 0\nf -7 -9 -2\n",
            b"",
            &[0xff, 0xfe, b'\n'],
        ] {
            let e = parse_obj(text, Path::new("junk.obj")).unwrap_err();
            assert!(e.message.starts_with("junk.obj: "), "{e}");
        }
    }

    #[test]
    fn obj_face_with_two_vertices_is_rejected_naming_the_line() {
        let e = parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n", Path::new("two.obj")).unwrap_err();
        assert!(e.message.starts_with("two.obj: line 5: "), "{e}");
        assert!(e.message.contains("has 2"), "{e}");
    }

    #[test]
    fn obj_errors_name_the_offending_line() {
        for (text, line, part) in [
            (&b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n"[..], 5, "\"9\""),
            (b"# c\nv 0 0\nf 1 2 3\n", 2, "three numbers"),
            (b"v 0 0 0\nv a b c\n", 2, "three numbers"),
            (b"v 0 0 0\nf 0 0 0\n", 2, "\"0\""),
            (b"v 0 0 0\nf -7 -9 -2\n", 2, "\"-7\""),
            (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/x 2/1 3/1\n", 4, "texture"),
            (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 # a comment\n", 4, "\"#\""),
            (
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999999\n",
                4,
                "vertex index",
            ),
            (b"v 0 0 0\n\xff\xfe\n", 2, "UTF-8"),
            (b"v 0 0 0\r\nf x y z\r\n", 2, "\"x\""),
        ] {
            let e = parse_obj(text, Path::new("m.obj")).unwrap_err();
            assert!(e.message.starts_with(&format!("m.obj: line {line}: ")), "{e}");
            assert!(e.message.contains(part), "{part:?} missing: {e}");
        }
        // Negative indices count back from the last vertex; v//n skips the texture.
        let ok = b"# c\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf -3//1 -2//1 -1//1\n";
        assert_eq!(parse_obj(ok, Path::new("m.obj")).unwrap().len(), 1);
    }

    #[test]
    fn obj_nan_vertex_is_rejected_naming_the_line_and_value() {
        let e = parse_obj(b"# c\nv 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", Path::new("nan.obj")).unwrap_err();
        assert!(e.message.contains("line 3"), "{e}");
        assert!(e.message.contains("NaN"), "{e}");
    }

    #[test]
    fn obj_missing_file_is_an_error_naming_it() {
        let d = temp_dir("missing");
        let p = d.join("nope.obj");
        let e = read_obj(&p).unwrap_err();
        assert!(e.message.contains("nope.obj"), "{e}");
    }

    #[test]
    fn obj_that_is_a_device_or_directory_is_rejected_without_reading() {
        // /dev/zero would otherwise be read until memory ran out (found by tests/fuzz.rs).
        for p in [Path::new("/dev/zero"), Path::new("/dev/null"), &temp_dir("objdir")] {
            if !p.exists() {
                continue;
            }
            let e = read_obj(p).unwrap_err();
            assert!(e.message.contains("not a regular file"), "{e}");
        }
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

    #[test]
    fn obj_file_on_disk_is_read() {
        let d = temp_dir("read");
        let p = d.join("tri.obj");
        std::fs::write(&p, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        let t = read_obj(&p).unwrap();
        assert_eq!(t, vec![[DVec3::ZERO, DVec3::X, DVec3::Y]]);
    }
}
