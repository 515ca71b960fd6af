//! Mesh formats end to end: the shipped bunny as binary PLY renders the image of the OBJ, and
//! vertex normals make a coarse icosphere shade like the sphere it approximates.

mod common;

use std::path::Path;

use common::TempDir;
use tricut::frame::{FrameOptions, render};
use tricut::scene::mesh::{Mesh, parse_obj, parse_ply, write_ply_binary_le};
use tricut::scene::{Overrides, load_scene};

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// `scenes/meshes/bunny.ply` is `scenes/meshes/bunny.obj` converted by
/// [`write_ply_binary_le`]. With `TRICUT_WRITE_BUNNY_PLY=1` the test writes the file instead
/// of comparing (how the shipped file was made).
#[test]
fn shipped_bunny_ply_is_the_obj_converted() {
    let obj = std::fs::read(manifest().join("scenes/meshes/bunny.obj")).unwrap();
    let mesh = parse_obj(&obj, Path::new("bunny.obj")).unwrap();
    let bytes = write_ply_binary_le(&mesh);
    let target = manifest().join("scenes/meshes/bunny.ply");
    if std::env::var_os("TRICUT_WRITE_BUNNY_PLY").is_some() {
        std::fs::write(&target, &bytes).unwrap();
    }
    let shipped = std::fs::read(&target).unwrap();
    assert!(
        shipped == bytes,
        "scenes/meshes/bunny.ply is stale: rerun with TRICUT_WRITE_BUNNY_PLY=1"
    );
    let back = parse_ply(&shipped, Path::new("bunny.ply")).unwrap();
    // The OBJ is read as f32 by tobj, so f32 coordinates round-trip exactly.
    assert_eq!(back, Mesh { normals: None, ..mesh });
}

/// The bunny scene with `mesh = "meshes/bunny.ply"` and with `obj = "meshes/bunny.obj"`:
/// the same triangles in the same order, hence the same image bit for bit.
#[test]
fn bunny_from_binary_ply_renders_the_image_of_the_obj() {
    let dir = TempDir::new("bunny-ply");
    let text = std::fs::read_to_string(manifest().join("scenes/bunny.toml")).unwrap();
    assert!(text.contains("obj = \"meshes/bunny.obj\""));
    let meshes = manifest().join("scenes/meshes");
    let obj_scene = text.replace("\"meshes/bunny.obj\"", &format!("{:?}", meshes.join("bunny.obj")));
    let ply_scene = text.replace(
        "obj = \"meshes/bunny.obj\"",
        &format!("mesh = {:?}", meshes.join("bunny.ply")),
    );
    let ov = Overrides {
        width: Some(48),
        height: Some(48),
        spp: Some(1),
        vpls: Some(256),
        irradiance_points: Some(4096),
        ..Overrides::default()
    };
    let a = load_scene(&dir.write("obj.toml", &obj_scene), &ov).unwrap();
    let b = load_scene(&dir.write("ply.toml", &ply_scene), &ov).unwrap();
    assert_eq!(a.tris, b.tris);
    let opts = FrameOptions::default();
    let (fa, fb) = (render(&a, &opts).unwrap(), render(&b, &opts).unwrap());
    assert!(fa.film.rgb.iter().flatten().any(|c| *c > 0.0), "black image");
    assert_eq!(fa.film.rgb, fb.film.rgb);
}

/// An icosphere of `levels` subdivisions as OBJ text, with radial `vn` (the analytic sphere's
/// normals at the vertices) or without.
fn icosphere_obj(levels: u32, normals: bool) -> String {
    use std::fmt::Write as _;
    let tris = tricut::scene::mesh::icosphere(glam::DVec3::ZERO, 1.0, levels);
    let mut s = String::new();
    for (k, t) in tris.iter().enumerate() {
        for v in t {
            let _ = writeln!(s, "v {} {} {}", v.x, v.y, v.z);
            if normals {
                // The icosphere's vertices lie on the unit sphere: the position is the normal.
                let _ = writeln!(s, "vn {} {} {}", v.x, v.y, v.z);
            }
        }
        let b = 3 * k + 1;
        if normals {
            let _ = writeln!(s, "f {b}//{b} {}//{} {}//{}", b + 1, b + 1, b + 2, b + 2);
        } else {
            let _ = writeln!(s, "f {b} {} {}", b + 1, b + 2);
        }
    }
    s
}

/// Renders a diffuse unit sphere (the given OBJ) under a sun, direct light only, exactly
/// (the reference method), so the only error is the mesh's.
fn render_sphere(dir: &TempDir, name: &str, obj: &str) -> Vec<[f64; 3]> {
    dir.write(&format!("{name}.obj"), obj);
    let scene = format!(
        "[render]\nwidth = 40\nheight = 40\nspp = 4\n[camera]\neye = [0.0, 0.0, 4.0]\ntarget = [0.0, 0.0, 0.0]\n\
         fov = 34.0\n[vpls]\ncount = 1\nbounces = 0\n[method]\nname = \"reference\"\n\
         [[materials]]\nname = \"d\"\ntype = \"diffuse\"\nalbedo = [0.8, 0.8, 0.8]\n\
         [[shapes]]\nmesh = \"{name}.obj\"\nmaterial = \"d\"\n\
         [[lights]]\ntype = \"directional\"\ndirection = [-0.5, -0.3, -1.0]\nirradiance = [3.0, 3.0, 3.0]\n"
    );
    let w = load_scene(&dir.write(&format!("{name}.toml"), &scene), &Overrides::default()).unwrap();
    render(&w, &FrameOptions::default()).unwrap().film.rgb
}

/// RMS difference of luminance over the sphere's interior, relative to the reference's mean
/// there. The interior is the disc of 0.8 of the sphere's image radius (the sphere of radius 1
/// seen from 4 with a 34° fov spans asin(1/4) / tan(17°) · 20 = 16.9 pixels): inside it every
/// mesh covers every pixel, so what differs is the shading normal alone, not the silhouette
/// that vertex normals cannot change.
fn rel_rms(a: &[[f64; 3]], reference: &[[f64; 3]]) -> f64 {
    let radius = 0.8 * (0.25f64.asin().tan() / 17f64.to_radians().tan()) * 20.0;
    let inside: Vec<usize> = (0..a.len())
        .filter(|&p| {
            let (x, y) = ((p % 40) as f64 + 0.5 - 20.0, (p / 40) as f64 + 0.5 - 20.0);
            x.hypot(y) < radius
        })
        .collect();
    let lum = |p: &[f64; 3]| (p[0] + p[1] + p[2]) / 3.0;
    let mean = inside.iter().map(|&p| lum(&reference[p])).sum::<f64>() / inside.len() as f64;
    let mse = inside
        .iter()
        .map(|&p| (lum(&a[p]) - lum(&reference[p])).powi(2))
        .sum::<f64>()
        / inside.len() as f64;
    mse.sqrt() / mean
}

/// Coarse icospheres against a level-6 one with analytic (radial) normals, which stands in for
/// the analytic sphere (its normals are the sphere's at the vertices, and its facets span
/// 1/64 of a level-0 edge). At every level the vertex-normal mesh is closer than the faceted
/// one, and its error falls faster with the level.
#[test]
fn icosphere_with_vertex_normals_converges_faster_than_with_face_normals() {
    let dir = TempDir::new("icosphere");
    let reference = render_sphere(&dir, "ref", &icosphere_obj(6, true));
    let mut errs = Vec::new();
    for level in 1..=3 {
        let smooth = rel_rms(
            &render_sphere(&dir, &format!("s{level}"), &icosphere_obj(level, true)),
            &reference,
        );
        let flat = rel_rms(
            &render_sphere(&dir, &format!("f{level}"), &icosphere_obj(level, false)),
            &reference,
        );
        eprintln!("level {level}: relative RMS error {smooth:.4e} with vertex normals, {flat:.4e} with face normals");
        assert!(smooth < flat, "level {level}: {smooth} vs {flat}");
        errs.push((smooth, flat));
    }
    // A facet's normal error is its angle, which halves per level: the flat error falls ~2×
    // per level (measured 2.5×, 1.0e-1 → 1.7e-2 over levels 1 → 3). Interpolated normals err
    // by the square of it, ~4× per level (measured 4.1×, 3.0e-2 → 1.7e-3). Over two levels
    // that is 16× against 4×; demanding twice the flat drop leaves room for the noise of 40²
    // pixels while failing if the normals were not interpolated (then both drop alike).
    let (s_drop, f_drop) = (errs[0].0 / errs[2].0, errs[0].1 / errs[2].1);
    assert!(
        s_drop > 2.0 * f_drop,
        "smooth falls {s_drop:.2}x, flat {f_drop:.2}x from level 1 to 3"
    );
}
