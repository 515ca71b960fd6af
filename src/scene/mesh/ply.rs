//! Stanford PLY meshes (ASCII, binary little- and big-endian), read through `ply-rs-bw`.
//!
//! The crate parses the header and decodes the payload into the two element types defined
//! here ([`PlyVertex`], [`PlyFace`]); every other element is decoded and dropped. Everything
//! the crate does not check is checked here, with the element and its index in the message:
//! a vertex element with `x`, `y`, `z`; a face element with a `vertex_indices` (or
//! `vertex_index`) list; finite coordinates and normals; indices that name a vertex; at least
//! three vertices per face. Polygons are fan-triangulated from their first vertex, as the OBJ
//! reader's faces are.

use std::io::BufReader;
use std::path::Path;

use glam::DVec3;
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{Encoding, Property, PropertyAccess, PropertyAccessResult, PropertyType};

use super::{MAX_MESH_BYTES, MAX_TRIANGLES, Mesh, Tri, read_at_most};
use crate::error::{Error, Result};

/// Reads a PLY file. Errors name `path`.
///
/// # Errors
/// An I/O error naming `path`, or an input error naming the element and index at fault.
pub fn read_ply(path: &Path) -> Result<Mesh> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    // As for OBJ: a device or FIFO could block or never end; a mesh is a regular file.
    if !meta.is_file() {
        return Err(Error::input(path, "PLY", "not a regular file"));
    }
    if meta.len() > MAX_MESH_BYTES {
        return Err(Error::input(
            path,
            "PLY",
            format!("file is {} bytes, more than the limit of {MAX_MESH_BYTES}", meta.len()),
        ));
    }
    let bytes = read_at_most(path, MAX_MESH_BYTES)?;
    parse_ply(&bytes, path)
}

/// One vertex as decoded: any scalar type is widened to f64.
#[derive(Debug, Clone, Copy, Default)]
pub struct PlyVertex {
    p: [f64; 3],
    n: [f64; 3],
}

/// The scalar value of a property, widened to f64 (`None` for a list).
fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => f64::from(v),
        Property::UChar(v) => f64::from(v),
        Property::Short(v) => f64::from(v),
        Property::UShort(v) => f64::from(v),
        Property::Int(v) => f64::from(v),
        Property::UInt(v) => f64::from(v),
        Property::Float(v) => f64::from(v),
        Property::Double(v) => v,
        _ => return None,
    })
}

impl PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let slot = match name {
            "x" => &mut self.p[0],
            "y" => &mut self.p[1],
            "z" => &mut self.p[2],
            "nx" => &mut self.n[0],
            "ny" => &mut self.n[1],
            "nz" => &mut self.n[2],
            _ => return PropertyAccessResult::Ignored,
        };
        match scalar(&property) {
            Some(v) => {
                *slot = v;
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::UnsupportedType,
        }
    }
}

/// One face as decoded: its vertex indices, widened to i64 (so a negative `int` stays negative
/// and is reported, rather than wrapping to a huge index).
#[derive(Debug, Clone, Default)]
pub struct PlyFace {
    indices: Vec<i64>,
}

impl PropertyAccess for PlyFace {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if name != "vertex_indices" && name != "vertex_index" {
            return PropertyAccessResult::Ignored;
        }
        self.indices = match property {
            Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
            _ => return PropertyAccessResult::UnsupportedType,
        };
        PropertyAccessResult::Set
    }
}

/// Any other element: decoded (the payload must be walked through) and dropped.
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

/// The crate's message on one line (it indents details on further lines), without the
/// grammar's internal dump that follows "Error: ParseError" in a header message.
fn one_line(s: &str) -> String {
    let s = s.split("Error: ParseError").next().unwrap_or(s);
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Parses PLY bytes already in memory; `path` is only for messages.
///
/// Vertex normals (`nx`, `ny`, `nz`, all three) become per-corner normals of the mesh; without
/// them the mesh has none and shades with its geometric normals.
///
/// # Errors
/// An input error naming `path` and the header, or the element (`vertex 12`, `face 3`) at fault.
pub fn parse_ply(bytes: &[u8], path: &Path) -> Result<Mesh> {
    let err = |item: &str, detail: String| Error::input(path, item, detail);
    // The crate is not ours to audit for panics on hostile input; a panic there must still end
    // as a message naming the file, never as a crash of the renderer.
    let guarded = |f: &mut dyn FnMut() -> Result<Mesh>| {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
            .unwrap_or_else(|_| Err(err("PLY", "the PLY parser failed on this file".into())))
    };
    guarded(&mut || {
        let mut reader = Reader::new(BufReader::new(bytes));
        let header = Parser::<Skip>::new().read_header(&mut reader).map_err(|e| {
            err(
                &e.line()
                    .map_or_else(|| "header".to_string(), |l| format!("header line {l}")),
                format!("bad PLY header: {}", one_line(&e.to_string())),
            )
        })?;
        // Every element takes at least one byte in every encoding, or has no properties at all;
        // either way a count beyond the file's length is a lie that would make the parser loop
        // (for empty elements) or reserve for nothing. Checked before anything is read.
        for el in header.elements.values() {
            if el.count > bytes.len() {
                return Err(err(
                    &format!("element {}", el.name),
                    format!(
                        "the header declares {} of them but the file is only {} bytes",
                        el.count,
                        bytes.len()
                    ),
                ));
            }
        }
        let vertex_def = header
            .elements
            .get("vertex")
            .ok_or_else(|| err("header", "no \"vertex\" element".into()))?;
        for axis in ["x", "y", "z"] {
            match vertex_def.properties.get(axis).map(|p| &p.data_type) {
                Some(PropertyType::Scalar(_)) => {}
                Some(PropertyType::List(..)) => {
                    return Err(err(
                        "header",
                        format!("vertex property \"{axis}\" is a list, expected a number"),
                    ));
                }
                None => return Err(err("header", format!("the vertex element has no \"{axis}\" property"))),
            }
        }
        let has_normals = ["nx", "ny", "nz"].iter().all(|k| {
            matches!(
                vertex_def.properties.get(*k).map(|p| &p.data_type),
                Some(PropertyType::Scalar(_))
            )
        });
        let face_def = header
            .elements
            .get("face")
            .ok_or_else(|| err("header", "no \"face\" element (point clouds cannot be rendered)".into()))?;
        if !face_def.properties.contains_key("vertex_indices") && !face_def.properties.contains_key("vertex_index") {
            return Err(err(
                "header",
                "the face element has no \"vertex_indices\" (or \"vertex_index\") list".into(),
            ));
        }
        if face_def.count > MAX_TRIANGLES {
            return Err(err(
                "element face",
                format!(
                    "{} faces, more than the limit of {MAX_TRIANGLES} triangles",
                    face_def.count
                ),
            ));
        }

        let payload_err = |name: &str, e: ply_rs_bw::parser::ParseError| {
            let at = match (header.encoding, e.line()) {
                (Encoding::Ascii, Some(l)) => format!("element {name} (line {l})"),
                _ => format!("element {name}"),
            };
            err(&at, one_line(&e.to_string()))
        };
        let (mut vertices, mut faces) = (Vec::new(), Vec::new());
        for el in header.elements.values() {
            match el.name.as_str() {
                "vertex" => {
                    vertices = Parser::<PlyVertex>::new()
                        .read_payload_for_element(&mut reader, el, &header)
                        .map_err(|e| payload_err("vertex", e))?;
                }
                "face" => {
                    faces = Parser::<PlyFace>::new()
                        .read_payload_for_element(&mut reader, el, &header)
                        .map_err(|e| payload_err("face", e))?;
                }
                other => {
                    Parser::<Skip>::new()
                        .read_payload_for_element(&mut reader, el, &header)
                        .map_err(|e| payload_err(other, e))?;
                }
            }
        }

        if let Some((k, v)) = vertices
            .iter()
            .enumerate()
            .find(|(_, v)| !v.p.iter().all(|c| c.is_finite()))
        {
            return Err(err(
                &format!("vertex {k}"),
                format!("non-finite position [{}, {}, {}]", v.p[0], v.p[1], v.p[2]),
            ));
        }
        if has_normals
            && let Some((k, v)) = vertices
                .iter()
                .enumerate()
                .find(|(_, v)| !v.n.iter().all(|c| c.is_finite()))
        {
            return Err(err(
                &format!("vertex {k}"),
                format!("non-finite normal [{}, {}, {}]", v.n[0], v.n[1], v.n[2]),
            ));
        }

        let nv = vertices.len();
        let mut tris = Vec::new();
        let mut normals = Vec::new();
        for (f, face) in faces.iter().enumerate() {
            if face.indices.len() < 3 {
                return Err(err(
                    &format!("face {f}"),
                    format!(
                        "a face needs at least three vertices, this one has {}",
                        face.indices.len()
                    ),
                ));
            }
            let mut corner = Vec::with_capacity(face.indices.len());
            for &i in &face.indices {
                if i < 0 || i as u64 >= nv as u64 {
                    return Err(err(
                        &format!("face {f}"),
                        format!("vertex index {i} is out of range (the file has {nv} vertices)"),
                    ));
                }
                corner.push(vertices[i as usize]);
            }
            if tris.len() + corner.len() - 2 > MAX_TRIANGLES {
                return Err(err(
                    &format!("face {f}"),
                    format!("more than {MAX_TRIANGLES} triangles"),
                ));
            }
            for k in 1..corner.len() - 1 {
                let c = [corner[0], corner[k], corner[k + 1]];
                tris.push(c.map(|v| DVec3::from_array(v.p)) as Tri);
                if has_normals {
                    normals.push(c.map(|v| DVec3::from_array(v.n)));
                }
            }
        }
        if tris.is_empty() {
            return Err(err("PLY", "no faces".into()));
        }
        Ok(Mesh {
            tris,
            normals: has_normals.then_some(normals),
        })
    })
}

/// Writes a mesh as binary little-endian PLY, coordinates as f32: corners with the same f32
/// position (and normal, when the mesh has normals) become one vertex, in order of first use,
/// and each triangle one three-index face in the mesh's order, so the file reads back into the
/// same triangles, corner for corner. For tests and for converting shipped meshes.
#[must_use]
pub fn write_ply_binary_le(mesh: &Mesh) -> Vec<u8> {
    let mut ids: std::collections::HashMap<[u32; 6], i32> = std::collections::HashMap::new();
    let mut verts: Vec<[f32; 6]> = Vec::new();
    let mut faces: Vec<[i32; 3]> = Vec::with_capacity(mesh.tris.len());
    for (t, tri) in mesh.tris.iter().enumerate() {
        let mut face = [0i32; 3];
        for c in 0..3 {
            let p = tri[c].as_vec3();
            let n = mesh.normals.as_ref().map_or(glam::Vec3::ZERO, |ns| ns[t][c].as_vec3());
            let v = [p.x, p.y, p.z, n.x, n.y, n.z];
            face[c] = *ids.entry(v.map(f32::to_bits)).or_insert_with(|| {
                verts.push(v);
                verts.len() as i32 - 1
            });
        }
        faces.push(face);
    }
    let mut out = Vec::new();
    out.extend_from_slice(b"ply\nformat binary_little_endian 1.0\ncomment written by tricut\n");
    out.extend_from_slice(format!("element vertex {}\n", verts.len()).as_bytes());
    out.extend_from_slice(b"property float x\nproperty float y\nproperty float z\n");
    let with_normals = mesh.normals.is_some();
    if with_normals {
        out.extend_from_slice(b"property float nx\nproperty float ny\nproperty float nz\n");
    }
    out.extend_from_slice(format!("element face {}\n", faces.len()).as_bytes());
    out.extend_from_slice(b"property list uchar int vertex_indices\nend_header\n");
    for v in &verts {
        for x in &v[..if with_normals { 6 } else { 3 }] {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    for f in &faces {
        out.push(3);
        for i in f {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::tests::temp_dir;
    use super::super::total_area;
    use super::*;

    const QUAD_ASCII: &str = "ply\nformat ascii 1.0\ncomment a unit square\nelement vertex 4\n\
        property float x\nproperty float y\nproperty float z\nelement face 1\n\
        property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";

    /// The unit square of [`QUAD_ASCII`] in a binary encoding, `big` choosing the byte order,
    /// with an extra element and property the reader must skip.
    fn quad_binary(big: bool) -> Vec<u8> {
        let mut b = format!(
            "ply\nformat binary_{}_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\n\
             property double z\nproperty uchar red\nelement face 1\nproperty list uchar uint vertex_indices\n\
             element edge 1\nproperty int a\nproperty int b\nend_header\n",
            if big { "big" } else { "little" }
        )
        .into_bytes();
        for p in [[0.0f64, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]] {
            for x in p {
                b.extend_from_slice(&if big { x.to_be_bytes() } else { x.to_le_bytes() });
            }
            b.push(200);
        }
        b.push(4);
        for i in 0u32..4 {
            b.extend_from_slice(&if big { i.to_be_bytes() } else { i.to_le_bytes() });
        }
        for i in 0i32..2 {
            b.extend_from_slice(&if big { i.to_be_bytes() } else { i.to_le_bytes() });
        }
        b
    }

    #[test]
    fn ply_ascii_and_both_binary_orders_give_the_same_triangulated_quad() {
        let a = parse_ply(QUAD_ASCII.as_bytes(), Path::new("q.ply")).unwrap();
        assert_eq!(a.tris.len(), 2);
        assert!(a.normals.is_none());
        // Fan from the first vertex, as the OBJ reader (tobj) triangulates.
        assert_eq!(a.tris[0], [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0)]);
        assert_eq!(a.tris[1], [DVec3::ZERO, DVec3::new(1.0, 1.0, 0.0), DVec3::Y]);
        assert!((total_area(&a.tris) - 1.0).abs() < 1e-12);
        for big in [false, true] {
            let b = parse_ply(&quad_binary(big), Path::new("q.ply")).unwrap();
            assert_eq!(b, a, "big endian: {big}");
        }
    }

    #[test]
    fn ply_vertex_normals_become_corner_normals() {
        let text = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
            property float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 1\n\
            property list uchar int vertex_indices\nend_header\n0 0 0 0 0 1\n1 0 0 0.6 0 0.8\n0 1 0 0 0.6 0.8\n3 0 1 2\n";
        let m = parse_ply(text.as_bytes(), Path::new("n.ply")).unwrap();
        let n = m.normals.unwrap();
        assert_eq!(n.len(), 1);
        assert!((n[0][1] - DVec3::new(0.6, 0.0, 0.8)).length() < 1e-6, "{:?}", n[0]);
    }

    #[test]
    fn ply_written_then_read_gives_the_same_f32_triangles() {
        let m = Mesh {
            tris: vec![[
                DVec3::new(0.1, 0.2, 0.3),
                DVec3::new(1.0, 0.0, 0.0),
                DVec3::new(0.0, 1.0, 0.25),
            ]],
            normals: Some(vec![[DVec3::Z, DVec3::Y, DVec3::X]]),
        };
        let back = parse_ply(&write_ply_binary_le(&m), Path::new("w.ply")).unwrap();
        let f32s = |t: &Tri| t.map(|v| v.as_vec3());
        assert_eq!(f32s(&back.tris[0]), f32s(&m.tris[0]));
        assert_eq!(back.normals.unwrap()[0], [DVec3::Z, DVec3::Y, DVec3::X]);
    }

    #[test]
    fn ply_bad_files_are_rejected_naming_the_file_element_and_index() {
        let header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
            element face 1\nproperty list uchar int vertex_indices\nend_header\n";
        let cases: Vec<(Vec<u8>, &str, &str)> = vec![
            (b"not a ply\n".to_vec(), "header", "bad PLY header"),
            (b"".to_vec(), "header", "bad PLY header"),
            (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n".to_vec(), "header", "\"y\""),
            (
                b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n"
                    .to_vec(),
                "header",
                "no \"face\" element",
            ),
            (
                b"ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n3 0 1 2\n".to_vec(),
                "header",
                "no \"vertex\" element",
            ),
            (format!("{header}0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n").into_bytes(), "face 0", "vertex index 9"),
            (format!("{header}0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n").into_bytes(), "face 0", "vertex index -1"),
            (format!("{header}0 0 0\n1 0 0\n0 1 0\n2 0 1\n").into_bytes(), "face 0", "has 2"),
            // The crate's ASCII grammar has no NaN; the binary encoding does.
            (format!("{header}0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n").into_bytes(), "element vertex (line 11)", "nan"),
            (
                write_ply_binary_le(&Mesh::flat(vec![[DVec3::ZERO, DVec3::new(1.0, f64::NAN, 0.0), DVec3::Y]])),
                "vertex 1",
                "non-finite position [1, NaN, 0]",
            ),
            (
                write_ply_binary_le(&Mesh {
                    tris: vec![[DVec3::ZERO, DVec3::X, DVec3::Y]],
                    normals: Some(vec![[DVec3::Z, DVec3::Z, DVec3::new(0.0, f64::INFINITY, 1.0)]]),
                }),
                "vertex 2",
                "non-finite normal",
            ),
            (format!("{header}0 0 0\n1 0 0\n").into_bytes(), "element vertex", "end of file"),
            (format!("{header}0 0 0\n1 0 0\n0 1 0\n").into_bytes(), "element face", "end of file"),
            (
                header.replace("vertex 3", "vertex 99999999").into_bytes(),
                "element vertex",
                "declares 99999999",
            ),
        ];
        for (bytes, item, part) in cases {
            let e = parse_ply(&bytes, Path::new("bad.ply")).unwrap_err();
            assert!(e.message.starts_with(&format!("bad.ply: {item}")), "{item}: {e}");
            assert!(e.message.contains(part), "{part:?} missing: {e}");
        }
        // Truncated binary: every prefix of a valid file is an error, never a panic.
        let full = quad_binary(false);
        for cut in 0..full.len() {
            assert!(
                parse_ply(&full[..cut], Path::new("cut.ply")).is_err(),
                "prefix of {cut} bytes"
            );
        }
    }

    #[test]
    fn ply_that_is_a_device_or_directory_is_rejected_without_reading() {
        for p in [Path::new("/dev/zero"), &temp_dir("plydir")] {
            if !p.exists() {
                continue;
            }
            let e = read_ply(p).unwrap_err();
            assert!(e.message.contains("not a regular file"), "{e}");
        }
    }
}
