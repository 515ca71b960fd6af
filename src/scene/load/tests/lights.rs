//! `[[lights]]` and environment maps.

use super::*;

#[test]
fn environment_u_offset_turns_the_map_by_whole_columns() {
    let dir = temp_dir("uoffset");
    let sky: Vec<[f32; 3]> = (0..8).map(|i| [i as f32, 0.0, 0.0]).collect();
    crate::output::exr::write_exr(&dir.join("sky.exr"), 4, 2, &sky, &[]).unwrap();
    let scene = |extra: &str| format!("{CAMERA}[[lights]]\ntype = \"environment\"\n{extra}\n");
    let load = |text: String| {
        let p = dir.join("s.toml");
        std::fs::write(&p, text).unwrap();
        load_scene(&p, &Overrides::default())
    };
    let w = load(scene("map = \"sky.exr\"\nu_offset = 0.25")).unwrap();
    let Light::Environment { map } = &w.lights[0] else {
        panic!()
    };
    // Column c reads the file's column c + 1 (a quarter of 4), wrapping, in every row.
    let red: Vec<f32> = map.rgb.iter().map(|p| p[0]).collect();
    assert_eq!(red, vec![1.0, 2.0, 3.0, 0.0, 5.0, 6.0, 7.0, 4.0]);
    let w = load(scene("map = \"sky.exr\"\nu_offset = -0.75")).unwrap();
    let Light::Environment { map: same } = &w.lights[0] else {
        panic!()
    };
    assert_eq!(same.rgb, map.rgb);
    let e = load(scene("radiance = [1, 1, 1]\nu_offset = 0.5")).unwrap_err();
    assert!(e.message.contains("u_offset turns a map"), "{e}");
}

#[test]
fn light_key_of_another_type_is_rejected_naming_it() {
    rejects(
        &format!("{CAMERA}[[lights]]\ntype = \"point\"\ndirection = [0, -1, 0]\n"),
        &["lights[0] (point): direction"],
    );
    rejects(
        &format!("{CAMERA}[[lights]]\ntype = \"directional\"\nintensity = [1, 1, 1]\n"),
        &["intensity"],
    );
    rejects(
        &format!("{CAMERA}[[lights]]\ntype = \"area\"\n"),
        &["area", "environment"],
    );
    rejects(
        &format!("{CAMERA}[[lights]]\nposition = [0, 1, 0]\n"),
        &["type is required"],
    );
}

#[test]
fn lights_are_validated() {
    let l = |body: &str| format!("{CAMERA}[[lights]]\n{body}\n");
    rejects(&l("type = \"spot\"\nangle = 0"), &["lights[0] (spot): angle"]);
    rejects(&l("type = \"spot\"\nangle = 181"), &["angle"]);
    rejects(&l("type = \"directional\"\ndirection = [0, 0, 0]"), &["direction"]);
    rejects(&l("type = \"point\"\nintensity = [-1, 0, 0]"), &["intensity", "-1"]);
    rejects(
        &l("type = \"environment\"\nradiance = [1, 1, 1]\nmap = \"sky.exr\""),
        &["lights[0] (environment)", "not both"],
    );
    rejects(
        &l("type = \"environment\"\nmap = \"missing.exr\""),
        &["lights[0] (environment): map", "missing.exr"],
    );
    let w = load_text(&l("type = \"spot\"\nangle = 180\nposition = [1, 2, 3]")).unwrap();
    match w.lights[0] {
        Light::Spot {
            cos_angle,
            direction,
            position,
            intensity,
        } => {
            assert!((cos_angle + 1.0).abs() < 1e-6);
            assert_eq!(direction, -Vec3::Y);
            assert_eq!(intensity, [1.0; 3]);
            // No shapes: re-centred on the camera target [0, 0.5, 0].
            assert_eq!(position, Vec3::new(1.0, 1.5, 3.0));
        }
        _ => panic!(),
    }
}

#[test]
fn environment_map_with_negative_pixel_is_rejected() {
    let dir = temp_dir("envmap");
    let px = vec![[1.0, 1.0, 1.0], [1.0, -2.0, 1.0]];
    crate::output::exr::write_exr(&dir.join("sky.exr"), 2, 1, &px, &[]).unwrap();
    let path = dir.join("s.toml");
    let scene = format!("{CAMERA}[[lights]]\ntype = \"environment\"\nmap = \"sky.exr\"\n");
    let e = load_scene_str(&scene, &path, &Overrides::default()).unwrap_err();
    assert!(
        e.message.contains("pixel (1, 0)") && e.message.contains("-2"),
        "{}",
        e.message
    );
}
