//! `[render]`, `[method]`, `[vpls]`, `[irradiance]`, `[camera]` and the command-line overrides.

use super::*;

#[test]
fn render_width_zero_is_rejected() {
    rejects(&format!("{CAMERA}[render]\nwidth = 0\n"), &["render.width", "0"]);
    rejects(&format!("{CAMERA}[render]\nspp = 0\n"), &["render.spp"]);
}

#[test]
fn render_too_many_shading_points_is_rejected() {
    rejects(
        &format!("{CAMERA}[render]\nwidth = 65536\nheight = 65536\nspp = 1\n"),
        &["render", "268435456"],
    );
}

#[test]
fn counts_above_the_limits_are_rejected() {
    rejects(&format!("{CAMERA}[vpls]\ncount = 16777217\n"), &["vpls.count"]);
    rejects(&format!("{CAMERA}[vpls]\ncount = 0\n"), &["vpls.count"]);
    rejects(
        &format!("{CAMERA}[irradiance]\ncount = 33554433\n"),
        &["irradiance.count"],
    );
    rejects(&format!("{CAMERA}[method]\nmax_cut = 0\n"), &["method.max_cut"]);
    rejects(&format!("{CAMERA}[vpls]\nbounces = 65\n"), &["vpls.bounces"]);
}

#[test]
fn camera_degenerate_views_are_rejected() {
    rejects(
        "[camera]\neye = [1, 2, 3]\ntarget = [1, 2, 3]\n",
        &["camera", "[1, 2, 3]"],
    );
    rejects(
        "[camera]\neye = [0, 5, 0]\ntarget = [0, 0, 0]\n",
        &["camera.up", "parallel"],
    );
    rejects("[camera]\nup = [0, 0, 0]\n", &["camera.up"]);
    rejects("[camera]\nfov = 180\n", &["camera.fov", "180"]);
    rejects("[camera]\nfov = 0\n", &["camera.fov"]);
}

#[test]
fn method_settings_are_validated() {
    rejects(
        &format!("{CAMERA}[method]\nname = \"lightcuts\"\n"),
        &["lightcuts", "jensen-buhler"],
    );
    rejects(&format!("{CAMERA}[method]\nepsilon = 1\n"), &["method.epsilon"]);
    rejects(&format!("{CAMERA}[method]\nalpha = 0\n"), &["method.alpha"]);
    rejects(&format!("{CAMERA}[method]\nmax_error = 0\n"), &["method.max_error"]);
    let w = load_text(&format!("{CAMERA}[method]\nname = \"jensen-buhler\"\nmax_cut = 7\n")).unwrap();
    assert_eq!((w.method.method, w.method.max_cut), (Method::JensenBuhler, 7));
}

#[test]
fn overrides_replace_file_values_and_bad_ones_name_the_flag() {
    let ov = Overrides {
        width: Some(8),
        height: Some(6),
        spp: Some(2),
        seed: Some(9),
        method: Some("reference".into()),
        epsilon: Some(0.1),
        alpha: Some(0.5),
        max_error: Some(0.2),
        vpls: Some(10),
        irradiance_points: Some(20),
        max_cut: Some(30),
        jb_irradiance: Some("exact".into()),
        lightcut_error: Some(0.1),
    };
    let w = load_scene_str(CAMERA, Path::new("t.toml"), &ov).unwrap();
    assert_eq!(
        (w.method.irradiance, w.method.lightcut_error),
        (JbIrradiance::Exact, 0.1)
    );
    assert_eq!(
        (w.render.width, w.render.height, w.render.spp, w.render.seed),
        (8, 6, 2, 9)
    );
    assert_eq!(w.method.method, Method::Reference);
    assert_eq!((w.method.epsilon, w.method.alpha, w.method.max_cut), (0.1, 0.5, 30));
    assert_eq!(w.method.max_error, 0.2);
    assert_eq!((w.vpls.count, w.irradiance_count), (10, 20));

    let bad = Overrides {
        width: Some(0),
        ..Overrides::default()
    };
    let e = load_scene_str(CAMERA, Path::new("t.toml"), &bad).unwrap_err();
    assert_eq!(e.kind, crate::error::ErrorKind::Usage);
    assert!(e.message.contains("--width"), "{}", e.message);
    for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let bad = Overrides {
            max_error: Some(v),
            ..Overrides::default()
        };
        let e = load_scene_str(CAMERA, Path::new("t.toml"), &bad).unwrap_err();
        assert_eq!(e.kind, crate::error::ErrorKind::Usage);
        assert!(
            e.message.contains("--max-error") && e.message.contains(&v.to_string()),
            "{}",
            e.message
        );
    }
    let bad = Overrides {
        method: Some("fast".into()),
        ..Overrides::default()
    };
    let e = load_scene_str(CAMERA, Path::new("t.toml"), &bad).unwrap_err();
    assert!(
        e.message.contains("--method") && e.message.contains("fast"),
        "{}",
        e.message
    );
}
