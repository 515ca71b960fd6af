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
