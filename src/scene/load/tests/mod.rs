//! The loader's tests: fixtures and whole-scene tests here, one file per section beside them.

use super::*;
use crate::physics::Dipole;
use crate::scene::file::tests::EXAMPLE;
use crate::scene::mesh::tests::temp_dir;
use crate::scene::{JbIrradiance, Light, MaterialKind, Method};

mod lights;
mod materials;
mod settings;
mod shapes;

const CAMERA: &str = "[camera]\neye = [0, 0.5, 3]\ntarget = [0, 0.5, 0]\n";
const UNIT_CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n";
/// The cube's faces as quads, counter-clockwise from outside.
const CUBE_FACES: [[u32; 4]; 6] = [
    [1, 4, 3, 2],
    [5, 6, 7, 8],
    [1, 2, 6, 5],
    [4, 8, 7, 3],
    [1, 5, 8, 4],
    [2, 3, 7, 6],
];

fn cube_obj(flip_every_other: bool) -> String {
    let mut s = UNIT_CUBE_OBJ.to_string();
    for (i, f) in CUBE_FACES.iter().enumerate() {
        let [a, b, c, d] = *f;
        // Triangles, so that exactly half of them can be flipped.
        for (j, t) in [[a, b, c], [a, c, d]].iter().enumerate() {
            let t = if flip_every_other && (2 * i + j) % 2 == 0 {
                [t[0], t[2], t[1]]
            } else {
                *t
            };
            s += &format!("f {} {} {}\n", t[0], t[1], t[2]);
        }
    }
    s
}

/// [`cube_obj`] as binary PLY.
fn cube_ply(flip_every_other: bool) -> Vec<u8> {
    let m = mesh::parse_obj(cube_obj(flip_every_other).as_bytes(), Path::new("c.obj")).unwrap();
    mesh::write_ply_binary_le(&m)
}

/// Writes `scene` and the given files into a fresh directory and loads it.
fn load_with(scene: &str, files: &[(&str, &str)]) -> Result<World> {
    let dir = temp_dir("load");
    for (name, text) in files {
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    let path = dir.join("scene.toml");
    std::fs::write(&path, scene).unwrap();
    load_scene(&path, &Overrides::default())
}

fn load_text(scene: &str) -> Result<World> {
    load_scene_str(scene, Path::new("test.toml"), &Overrides::default())
}

/// Asserts `scene` fails with a message naming the file and containing every `part`.
fn rejects(scene: &str, parts: &[&str]) {
    let e = load_text(scene).expect_err("scene should be rejected");
    assert!(e.message.starts_with("test.toml: "), "{}", e.message);
    for p in parts {
        assert!(e.message.contains(p), "missing {p:?} in: {}", e.message);
    }
}

fn diffuse_box(extra_material: &str, shape: &str) -> String {
    format!("{CAMERA}[[materials]]\nname = \"m\"\n{extra_material}\n[[shapes]]\n{shape}\nmaterial = \"m\"\n")
}

fn translucent(keys: &str) -> String {
    diffuse_box(
        &format!("type = \"translucent\"\n{keys}"),
        "box = { min = [0, 0, 0], max = [1, 1, 1] }",
    )
}

#[test]
fn scene_example_of_scenes_md_loads_with_every_key() {
    let dir = temp_dir("example");
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::write(dir.join("meshes/bunny.ply"), cube_ply(false)).unwrap();
    let sky: Vec<[f32; 3]> = (0..8).map(|i| [i as f32, 1.0, 0.5]).collect();
    crate::output::exr::write_exr(&dir.join("sky.exr"), 4, 2, &sky, &[]).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(&path, EXAMPLE).unwrap();
    let w = load_scene(&path, &Overrides::default()).unwrap();
    assert_eq!(
        (w.render.width, w.render.height, w.render.spp, w.render.seed),
        (256, 256, 4, 1)
    );
    assert_eq!((w.vpls.count, w.vpls.bounces), (16384, 1));
    // The example's count caps auto spacing; its small scene needs fewer.
    assert!(
        w.irradiance_count > 0 && w.irradiance_count <= 65536,
        "{}",
        w.irradiance_count
    );
    assert_eq!(u64::from(w.irradiance_count), w.irradiance.total());
    assert_eq!(w.method.method, Method::Auto);
    assert_eq!(
        (w.method.epsilon, w.method.alpha, w.method.max_error),
        (0.02, 0.95, 0.05)
    );
    assert_eq!(w.method.max_cut, 100_000);
    assert_eq!(w.materials.len(), 3);
    assert_eq!(w.objects.len(), 4);
    assert_eq!(w.objects[0].name, "shapes[0] (meshes/bunny.ply)");
    assert_eq!(w.objects[1].name, "shapes[1] (quad)");
    assert_eq!(w.objects[0].tri_count, 12);
    assert_eq!(w.objects[1].tri_count, 2);
    assert_eq!(w.objects[2].tri_count, 5120);
    assert_eq!(w.objects[3].tri_count, 12);
    assert_eq!(w.tris.len(), 12 + 2 + 5120 + 12);
    w.tris.validate().unwrap();
    assert!(matches!(
        w.materials[0].kind,
        MaterialKind::Translucent {
            eta: 1.5,
            mm_per_unit: 1.0,
            ..
        }
    ));
    assert_eq!(w.materials[1].kind, MaterialKind::Diffuse { albedo: [0.6; 3] });
    assert_eq!(w.materials[2].kind, MaterialKind::Emitter { radiance: [20.0; 3] });
    assert_eq!(w.lights.len(), 5);
    assert!(matches!(
        w.lights[0],
        Light::Point {
            intensity: [5.0, 5.0, 5.0],
            ..
        }
    ));
    match &w.lights[1] {
        Light::Spot {
            direction, cos_angle, ..
        } => {
            assert_eq!(*direction, -Vec3::Y);
            assert!((cos_angle - 30f32.to_radians().cos()).abs() < 1e-6);
        }
        l => panic!("{l:?}"),
    }
    match &w.lights[2] {
        Light::Directional { direction, .. } => {
            assert!((direction.length() - 1.0).abs() < 1e-6);
        }
        l => panic!("{l:?}"),
    }
    match &w.lights[3] {
        Light::Environment { map } => assert_eq!(map.rgb, vec![[0.2, 0.2, 0.25]]),
        l => panic!("{l:?}"),
    }
    match &w.lights[4] {
        Light::Environment { map } => {
            assert_eq!((map.width, map.height), (4, 2));
            assert_eq!(map.rgb, sky);
        }
        l => panic!("{l:?}"),
    }
    // Re-centred on the box of the geometry: the box shape [-1, 2] spans it in y.
    assert!((w.origin - DVec3::new(0.0, 1.0, 0.0)).length() < 1e-12, "{}", w.origin);
    assert_eq!(w.bounds_min, Vec3::new(-1.0, -1.0, -1.0));
    assert_eq!(w.bounds_max, Vec3::new(1.0, 1.0, 1.0));
    // clamp = 0 → 1% of the diagonal.
    assert!((w.vpls.clamp - 0.01 * 12f32.sqrt()).abs() < 1e-6);
    assert!((w.camera.eye - Vec3::new(0.0, -0.9, 0.4)).length() < 1e-6);
    match w.lights[0] {
        Light::Point { position, .. } => assert_eq!(position, Vec3::ZERO),
        _ => unreachable!(),
    }
    assert!(w.warnings.is_empty(), "{:?}", w.warnings);
}

#[test]
fn scene_with_unknown_key_is_rejected_naming_file_line_and_key() {
    rejects(
        &format!("{CAMERA}[render]\nwidth = 4\nwidht = 4\n"),
        &["line 6", "`widht`"],
    );
    rejects(
        &format!("{CAMERA}[method]\nname = \"triplet\"\nepsilom = 0.1\n"),
        &["`epsilom`"],
    );
}

#[test]
fn scene_without_camera_is_rejected() {
    rejects("[render]\nwidth = 4\n", &["test.toml: scene: missing field `camera`"]);
}

/// Every line of the docs/scenes.md example deleted, and every value replaced by hostile ones
/// (negative, zero, huge, NaN, ∞, out of u32, wrong type): each must load or fail with a
/// message naming the file, and none may panic.
#[test]
fn scene_mutations_of_the_example_never_panic() {
    let dir = temp_dir("mutations");
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::write(dir.join("meshes/bunny.ply"), cube_ply(true)).unwrap();
    let path = dir.join("s.toml");
    let example = EXAMPLE.replace("[[lights]]\ntype = \"environment\"\nmap = \"sky.exr\"\n", "");
    let lines: Vec<&str> = example.lines().collect();
    let values = [
        "-1",
        "0",
        "1e308",
        "-1e308",
        "nan",
        "inf",
        "4294967296",
        "\"x\"",
        "[]",
        "[0, 0, 0]",
        "[1e30, 1e30, 1e30]",
        "{}",
        "1e-300",
        "[nan, 1, 1]",
    ];
    let check = |text: &str| {
        if let Err(e) = load_scene_str(text, &path, &Overrides::default()) {
            assert!(e.message.contains("s.toml"), "{}", e.message);
        }
    };
    for i in 0..lines.len() {
        let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        v.remove(i);
        check(&v.join("\n"));
        if let Some((key, _)) = lines[i].split_once(" = ") {
            for value in values {
                let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                v[i] = format!("{key} = {value}");
                check(&v.join("\n"));
            }
        }
    }
}

#[test]
fn nan_in_a_vector_is_rejected_naming_the_key() {
    rejects(
        &diffuse_box("type = \"diffuse\"", "sphere = {}\ntranslate = [nan, 0, 0]"),
        &["shapes[0].translate", "[NaN, 0, 0]"],
    );
    rejects(&format!("{CAMERA}fov = inf\n"), &["camera.fov", "inf"]);
    rejects(
        &diffuse_box("type = \"diffuse\"\nalbedo = [0.5, -nan, 0.5]", "sphere = {}"),
        &["albedo", "NaN"],
    );
    rejects(
        &format!("{CAMERA}[[lights]]\ntype = \"point\"\nintensity = [1, inf, 1]\n"),
        &["lights[0] (point): intensity", "inf"],
    );
    rejects(&format!("{CAMERA}[vpls]\nclamp = nan\n"), &["vpls.clamp"]);
    rejects(&format!("{CAMERA}[method]\nepsilon = nan\n"), &["method.epsilon"]);
    rejects(
        &diffuse_box("type = \"diffuse\"", "sphere = { radius = 1e300 }"),
        &["shapes[0].sphere.radius"],
    );
}

#[test]
fn loaded_world_lists_scene_mesh_and_map_files_as_inputs() {
    let dir = temp_dir("inputs");
    crate::output::exr::write_exr(&dir.join("sky.exr"), 1, 1, &[[0.5; 3]], &[]).unwrap();
    std::fs::write(dir.join("cube.obj"), cube_obj(false)).unwrap();
    let scene = format!(
        "{}[[lights]]\ntype = \"environment\"\nmap = \"sky.exr\"\n",
        diffuse_box("type = \"diffuse\"", "obj = \"cube.obj\"")
    );
    let path = dir.join("s.toml");
    std::fs::write(&path, &scene).unwrap();
    let w = load_scene(&path, &Overrides::default()).unwrap();
    assert_eq!(w.inputs, [path.clone(), dir.join("cube.obj"), dir.join("sky.exr")]);
    // From text, the scene file itself was not read.
    let w = load_scene_str(&scene, &path, &Overrides::default()).unwrap();
    assert_eq!(w.inputs, [dir.join("cube.obj"), dir.join("sky.exr")]);
    // Primitives read no file.
    assert!(load_text(CAMERA).unwrap().inputs.is_empty());
}

#[test]
fn scene_file_that_cannot_be_read_is_an_error_naming_it() {
    let p = temp_dir("unreadable").join("nope.toml");
    let e = load_scene(&p, &Overrides::default()).unwrap_err();
    assert!(e.message.contains("nope.toml"), "{}", e.message);
}
