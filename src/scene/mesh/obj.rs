//! Wavefront OBJ meshes, read through tobj, with every bad statement reported by its line.

use std::path::Path;

use glam::DVec3;

use super::{MAX_MESH_BYTES, MAX_TRIANGLES, Mesh, Tri, read_at_most};
use crate::error::{Error, Result};

/// Reads a Wavefront OBJ file (every object and group, polygons fan-triangulated; `.mtl` files
/// are ignored, since materials come from the scene). Errors name `path`.
pub fn read_obj(path: &Path) -> Result<Mesh> {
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
///
/// Normals: an object or group whose every face corner names a `vn` gets those as corner
/// normals; one with corners that lack them shades flat (its corner normals are the geometric
/// normal), since a normal invented for some corners would shade a seam. A non-finite `vn`
/// is an error naming its line.
pub fn parse_obj(bytes: &[u8], path: &Path) -> Result<Mesh> {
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
    let mut normals: Vec<Tri> = Vec::new();
    let mut any_normals = false;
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
        // With `single_index`, tobj lists one normal per position when every corner had one.
        let complete = !m.normals.is_empty() && m.normals.len() == m.positions.len();
        any_normals |= complete;
        if let Some(k) = (0..m.normals.len() / 3).find(|&k| !m.normals[3 * k..3 * k + 3].iter().all(|c| c.is_finite()))
        {
            let n = &m.normals[3 * k..3 * k + 3];
            return Err(Error::input(
                path,
                statement_line(bytes, "vn", k).map_or_else(|| format!("normal {}", k + 1), |l| format!("line {l}")),
                format!("non-finite normal [{}, {}, {}]", n[0], n[1], n[2]),
            ));
        }
        let normal = |i: u32| {
            let i = i as usize;
            DVec3::new(
                f64::from(m.normals[3 * i]),
                f64::from(m.normals[3 * i + 1]),
                f64::from(m.normals[3 * i + 2]),
            )
        };
        for f in m.indices.chunks_exact(3) {
            let t = [vertex(f[0])?, vertex(f[1])?, vertex(f[2])?];
            tris.push(t);
            normals.push(if complete {
                [normal(f[0]), normal(f[1]), normal(f[2])]
            } else {
                [super::tri_cross(&t); 3]
            });
        }
        // Report a bad vertex by its own line, not by the faces that use it.
        if let Some(k) =
            (0..m.positions.len() / 3).find(|&k| !m.positions[3 * k..3 * k + 3].iter().all(|c| c.is_finite()))
        {
            let p = &m.positions[3 * k..3 * k + 3];
            return Err(Error::input(
                path,
                statement_line(bytes, "v", k).map_or_else(|| format!("vertex {}", k + 1), |l| format!("line {l}")),
                format!("non-finite vertex [{}, {}, {}]", p[0], p[1], p[2]),
            ));
        }
    }
    if tris.is_empty() {
        return Err(Error::input(path, "OBJ", "no faces"));
    }
    Ok(Mesh {
        tris,
        normals: any_normals.then_some(normals),
    })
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

/// The 1-based line of the `k`-th (0-based) statement `keyword` (`v` or `vn`). With
/// `single_index` tobj re-indexes per model, so this is exact for single-object files and a
/// best guess for the others; the message still carries the value.
fn statement_line(bytes: &[u8], keyword: &str, k: usize) -> Option<usize> {
    bytes
        .split(|&b| b == b'\n')
        .enumerate()
        .filter(|(_, l)| {
            let l = l.trim_ascii_start();
            l.strip_prefix(keyword.as_bytes())
                .is_some_and(|rest| rest.first().is_some_and(|c| *c == b' ' || *c == b'\t'))
        })
        .nth(k)
        .map(|(i, _)| i + 1)
}

#[cfg(test)]
mod tests {
    use super::super::tests::temp_dir;
    use super::super::{total_area, tri_cross};
    use super::*;

    fn normal(t: &Tri) -> DVec3 {
        tri_cross(t).normalize()
    }

    #[test]
    fn obj_with_quads_and_two_objects_is_triangulated() {
        let text = b"o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\no b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 5/1 6/1 7/1\nmtllib x.mtl\nusemtl y\n";
        let t = parse_obj(text, Path::new("t.obj")).unwrap().tris;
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
        assert_eq!(parse_obj(ok, Path::new("m.obj")).unwrap().tris.len(), 1);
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
    fn obj_file_on_disk_is_read() {
        let d = temp_dir("read");
        let p = d.join("tri.obj");
        std::fs::write(&p, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        let t = read_obj(&p).unwrap();
        assert_eq!(t, Mesh::flat(vec![[DVec3::ZERO, DVec3::X, DVec3::Y]]));
    }

    #[test]
    fn obj_vertex_normals_become_corner_normals_only_where_every_corner_has_one() {
        let with = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0.6 0 0.8\nf 1//1 2//2 3//1\n";
        let m = parse_obj(with, Path::new("n.obj")).unwrap();
        let n = m.normals.unwrap();
        assert_eq!(n[0][1], DVec3::new(0.6f32 as f64, 0.0, 0.8f32 as f64));
        assert_eq!(n[0][0], DVec3::Z);
        // A face with one corner lacking a normal: flat, the geometric normal at every corner.
        let partial = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2 3//1\n";
        if let Ok(m) = parse_obj(partial, Path::new("p.obj")) {
            for c in m.normals.map_or_else(Vec::new, |n| n[0].to_vec()) {
                assert!(c.normalize().dot(DVec3::Z) > 0.999_999, "{c}");
            }
        }
        let none = parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", Path::new("f.obj")).unwrap();
        assert!(none.normals.is_none());
    }

    #[test]
    fn obj_nan_normal_is_rejected_naming_the_line() {
        let e = parse_obj(
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn nan 0 1\nf 1//1 2//2 3//1\n",
            Path::new("n.obj"),
        )
        .unwrap_err();
        assert!(e.message.starts_with("n.obj: line 5: "), "{e}");
        assert!(e.message.contains("non-finite normal"), "{e}");
    }
}
