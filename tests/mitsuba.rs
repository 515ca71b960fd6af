//! Mitsuba 3 XML: a scene and its hand-written TOML twin render alike, every unsupported
//! element is refused naming it and its line, approximations are listed as warnings, and a
//! TOML scene exported to XML and imported back renders the image it started from.

mod common;

use std::path::{Path, PathBuf};

use common::TempDir;
use tricut::frame::{FrameOptions, render};
use tricut::scene::mitsuba::{export, import_str};
use tricut::scene::{Overrides, World, load_imported, load_scene};

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn mitsuba_scene(name: &str) -> PathBuf {
    manifest().join("scenes/mitsuba").join(name)
}

/// Small enough for tens of milliseconds, the same for both sides of every comparison.
fn small() -> Overrides {
    Overrides {
        width: Some(48),
        height: Some(36),
        spp: Some(1),
        vpls: Some(128),
        irradiance_points: Some(2048),
        ..Overrides::default()
    }
}

fn image(w: &World) -> Vec<[f64; 3]> {
    render(w, &FrameOptions::default()).unwrap().film.rgb
}

/// Largest per-pixel difference relative to the brightest pixel of `a`.
fn max_rel_diff(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    assert_eq!(a.len(), b.len());
    let peak = a.iter().flatten().fold(0.0f64, |m, c| m.max(c.abs()));
    assert!(peak > 0.0, "black image");
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs() / peak)
        .fold(0.0, f64::max)
}

#[test]
fn mitsuba_scene_and_its_toml_twin_render_the_same_image() {
    let ov = small();
    let xml = load_scene(&mitsuba_scene("marble-sphere.xml"), &ov).unwrap();
    let toml = load_scene(&mitsuba_scene("marble-sphere-twin.toml"), &ov).unwrap();
    // The side file supplied the seed and the method; the XML the rest.
    assert_eq!(xml.render, toml.render);
    assert_eq!(xml.camera, toml.camera);
    assert_eq!(xml.vpls, toml.vpls);
    assert_eq!(xml.method, toml.method);
    assert_eq!(xml.lights.len(), toml.lights.len());
    for (a, b) in xml.materials.iter().zip(&toml.materials) {
        assert_eq!(a.kind, b.kind, "{} vs {}", a.name, b.name);
    }
    let (ia, ib) = (image(&xml), image(&toml));
    let d = max_rel_diff(&ia, &ib);
    // Within f32 rounding: the floor's rotation matrix has cos 90° = 6e-17 where the twin has 0,
    // which the f32 vertices do not see; anything beyond a few f32 ulps of the peak is a mapping
    // error (a wrong coefficient or fov moves pixels by percents).
    assert!(d <= 1e-6, "largest difference {d:e} of the peak");
    // Only the integrator is reported as approximated.
    assert_eq!(xml.warnings.len(), 1, "{:?}", xml.warnings);
    assert!(
        xml.warnings[0].contains("<integrator type=\"volpath\">"),
        "{:?}",
        xml.warnings
    );
}

/// The parts of a minimal scene around one element under test.
fn scene_with(body: &str) -> String {
    format!(
        "<scene version=\"3.0.0\">\n<sensor type=\"perspective\"><transform name=\"to_world\">\
         <lookat origin=\"0, 0, 3\" target=\"0, 0, 0\" up=\"0, 1, 0\"/></transform></sensor>\n{body}\n\
         <emitter type=\"point\"><point name=\"position\" value=\"0, 2, 2\"/></emitter>\n</scene>\n"
    )
}

#[test]
fn mitsuba_unsupported_elements_are_rejected_naming_element_and_line() {
    let dir = TempDir::new("mitsuba-unsupported");
    let cases: &[(&str, &str)] = &[
        ("<shape type=\"cylinder\"/>", "<shape type=\"cylinder\">"),
        (
            "<shape type=\"serialized\"><string name=\"filename\" value=\"a.serialized\"/></shape>",
            "<shape type=\"serialized\">",
        ),
        (
            "<shape type=\"sphere\"><bsdf type=\"conductor\"/></shape>",
            "<bsdf type=\"conductor\">",
        ),
        (
            "<shape type=\"sphere\"><bsdf type=\"dielectric\"/></shape>",
            "clear glass",
        ),
        (
            "<shape type=\"sphere\"><bsdf type=\"dielectric\"/><medium type=\"heterogeneous\" name=\"interior\"/></shape>",
            "<medium type=\"heterogeneous\">",
        ),
        (
            "<shape type=\"sphere\"><bsdf type=\"diffuse\"><texture name=\"reflectance\" type=\"bitmap\"/></bsdf></shape>",
            "textures",
        ),
        (
            "<shape type=\"sphere\"><bsdf type=\"diffuse\"><spectrum name=\"reflectance\" value=\"400:0.1, 700:0.5\"/></bsdf></shape>",
            "sampled spectrum",
        ),
        ("<emitter type=\"projector\"/>", "<emitter type=\"projector\">"),
        ("<emitter type=\"area\"/>", "inside a <shape>"),
        (
            "<emitter type=\"envmap\"><string name=\"filename\" value=\"sky.hdr\"/></emitter>",
            "EXR",
        ),
        (
            "<shape type=\"sphere\"><float name=\"radius\" value=\"1\"/><boolean name=\"flip_normals\" value=\"true\"/></shape>",
            "flip_normals",
        ),
        (
            "<shape type=\"sphere\"><transform name=\"to_world\"><skew value=\"1\"/></transform></shape>",
            "<skew>",
        ),
        (
            "<shape type=\"sphere\"><float name=\"radius\" value=\"$r\"/></shape>",
            "$r",
        ),
        (
            "<shape type=\"sphere\"><float name=\"colour\" value=\"1\"/></shape>",
            "<float name=\"colour\">",
        ),
        ("<shape type=\"sphere\"><ref id=\"nowhere\"/></shape>", "nowhere"),
        ("<volume type=\"gridvolume\"/>", "<volume type=\"gridvolume\">"),
        (
            "<shape type=\"sphere\"><bsdf type=\"dielectric\"/><medium type=\"homogeneous\" name=\"exterior\"/></shape>",
            "exterior",
        ),
    ];
    for (body, part) in cases {
        let text = scene_with(body);
        let path = dir.join("s.xml");
        let e = import_str(&text, &path)
            .and_then(|imp| load_imported(imp, &path, &Overrides::default()).map(|_| ()))
            .unwrap_err();
        assert!(
            e.message.starts_with(&format!("{}: line ", path.display())),
            "{body}: {e}"
        );
        assert!(e.message.contains(part), "{part:?} missing: {e}");
    }
    // The scene element itself: a wrong version, a wrong root, no sensor, and broken XML.
    for (text, part) in [
        ("<scene version=\"0.6.0\"/>", "Mitsuba 3"),
        ("<world version=\"3.0.0\"/>", "<world>"),
        ("<scene version=\"3.0.0\"/>", "no <sensor>"),
        ("<scene version=\"3.0.0\"><shape>", "not well-formed"),
    ] {
        let e = import_str(text, &dir.join("s.xml")).unwrap_err();
        assert!(e.message.contains(part), "{part:?} missing: {e}");
        assert!(e.message.contains("line "), "{e}");
    }
}

#[test]
fn mitsuba_approximations_are_listed_as_warnings() {
    let dir = TempDir::new("mitsuba-warn");
    let path = dir.join("s.xml");
    let text = scene_with(
        "<shape type=\"sphere\"><bsdf type=\"plastic\"><rgb name=\"diffuse_reflectance\" value=\"0.2, 0.4, 0.6\"/></bsdf></shape>\n\
         <shape type=\"cube\"><bsdf type=\"roughdielectric\"><float name=\"alpha\" value=\"0.3\"/></bsdf>\
         <medium type=\"homogeneous\" name=\"interior\"><rgb name=\"sigma_t\" value=\"1\"/></medium>\
         <transform name=\"to_world\"><translate x=\"3\"/></transform></shape>",
    );
    let w = load_imported(import_str(&text, &path).unwrap(), &path, &Overrides::default()).unwrap();
    let all = w.warnings.join("\n");
    assert!(
        all.contains("line 3: <bsdf type=\"plastic\">: approximated by a diffuse BSDF"),
        "{all}"
    );
    assert!(
        all.contains("<bsdf type=\"roughdielectric\">: the roughness is dropped"),
        "{all}"
    );
    assert!(all.contains("<float name=\"alpha\">: ignored"), "{all}");
    assert!(matches!(
        w.materials[0].kind,
        tricut::scene::MaterialKind::Diffuse { albedo } if albedo == [0.2, 0.4, 0.6]
    ));
}

#[test]
fn mitsuba_fov_axis_x_becomes_the_vertical_fov() {
    let dir = TempDir::new("mitsuba-fov");
    let path = dir.join("s.xml");
    let text = "<scene version=\"3.0.0\"><sensor type=\"perspective\"><float name=\"fov\" value=\"90\"/>\
        <film type=\"hdrfilm\"><integer name=\"width\" value=\"200\"/><integer name=\"height\" value=\"100\"/></film></sensor></scene>";
    let imp = import_str(text, &path).unwrap();
    // tan(v/2) = tan(45°) · 100/200.
    let expect = 2.0 * 0.5f64.atan().to_degrees();
    assert!((imp.file.camera.fov - expect).abs() < 1e-12, "{}", imp.file.camera.fov);
    // Without a to_world the camera sits at the origin looking down +z.
    assert_eq!(imp.file.camera.eye, [0.0; 3]);
    assert_eq!(imp.file.camera.target, [0.0, 0.0, 1.0]);
}

#[test]
fn mitsuba_include_and_defaults_are_resolved() {
    let dir = TempDir::new("mitsuba-include");
    dir.write(
        "parts/sphere.xml",
        "<scene version=\"3.0.0\"><default name=\"r\" value=\"0.25\"/>\
         <shape type=\"sphere\"><float name=\"radius\" value=\"$r\"/></shape></scene>",
    );
    let path = dir.write("s.xml", &scene_with("<include filename=\"parts/sphere.xml\"/>"));
    let w = load_scene(&path, &Overrides::default()).unwrap();
    assert_eq!(w.objects.len(), 1);
    assert!(
        (w.objects[0].area - 4.0 * std::f64::consts::PI * 0.0625).abs() < 0.01 * 0.25,
        "{}",
        w.objects[0].area
    );
    assert!(
        w.inputs.iter().any(|p| p.ends_with("parts/sphere.xml")),
        "{:?}",
        w.inputs
    );
    // An include of itself is a cycle, refused.
    let cyc = dir.write("c.xml", &scene_with("<include filename=\"c.xml\"/>"));
    let e = load_scene(&cyc, &Overrides::default()).unwrap_err();
    assert!(e.message.contains("cycle"), "{e}");
}

/// A tricut scene, exported and imported back, renders its own image: `scenes/bunny.toml`
/// (an OBJ, quads, an emitter) and the twin scene (a translucent sphere, a disk, a spot).
#[test]
fn mitsuba_export_then_import_renders_the_same_image() {
    let dir = TempDir::new("mitsuba-roundtrip");
    for scene in [
        manifest().join("scenes/bunny.toml"),
        mitsuba_scene("marble-sphere-twin.toml"),
    ] {
        let out = dir.join("out.xml");
        export(&scene, &out).unwrap();
        assert!(dir.join("out.tricut.toml").is_file());
        let ov = small();
        let a = load_scene(&scene, &ov).unwrap();
        let b = load_scene(&out, &ov).unwrap();
        assert_eq!(a.render, b.render, "{}", scene.display());
        assert_eq!(a.method, b.method);
        assert_eq!(a.vpls, b.vpls);
        assert_eq!(a.tris.len(), b.tris.len());
        let d = max_rel_diff(&image(&a), &image(&b));
        // The primitives come back as Mitsuba's unit shapes under a matrix: the same
        // triangles up to f64 rounding of the product, invisible in f32 but for a vertex or
        // two one ulp away; the medium's σ_t·albedo returns σ_s' to within an f64 ulp.
        assert!(d <= 1e-5, "{}: largest difference {d:e} of the peak", scene.display());
    }
}

#[test]
fn mitsuba_side_file_sets_tricut_settings_and_refuses_other_tables() {
    let dir = TempDir::new("mitsuba-side");
    let xml = scene_with("<shape type=\"sphere\"/>");
    let path = dir.write("s.xml", &xml);
    // Without a side file: Mitsuba's film default and tricut's defaults.
    let w = load_scene(&path, &Overrides::default()).unwrap();
    assert_eq!((w.render.width, w.render.height), (768, 576));
    assert_eq!(w.vpls.count, 16384);
    dir.write(
        "s.tricut.toml",
        "[render]\nwidth = 32\nseed = 9\n[vpls]\ncount = 64\n[method]\nname = \"reference\"\n",
    );
    let w = load_scene(&path, &Overrides::default()).unwrap();
    assert_eq!((w.render.width, w.render.height, w.render.seed), (32, 576, 9));
    assert_eq!(w.vpls.count, 64);
    assert_eq!(w.method.method, tricut::scene::Method::Reference);
    assert!(w.inputs.iter().any(|p| p.ends_with("s.tricut.toml")), "{:?}", w.inputs);
    // Flags still win over both.
    let w = load_scene(
        &path,
        &Overrides {
            vpls: Some(8),
            ..Overrides::default()
        },
    )
    .unwrap();
    assert_eq!(w.vpls.count, 8);
    for (text, part) in [
        ("[camera]\n", "[camera]: not a table of the side file"),
        ("[vpls]\ncont = 3\n", "[vpls]"),
    ] {
        dir.write("s.tricut.toml", text);
        let e = load_scene(&path, &Overrides::default()).unwrap_err();
        assert!(e.message.contains("s.tricut.toml") && e.message.contains(part), "{e}");
    }
}

/// tricut's diffuse surfaces reflect on both sides, Mitsuba's `diffuse` only on its front: the
/// exporter must wrap every diffuse BSDF in `twosided`, or a wall seen or lit from its back is
/// black in Mitsuba (and the validation against it compares different scenes).
#[test]
fn mitsuba_export_diffuse_is_two_sided() {
    let dir = TempDir::new("mitsuba-twosided");
    let scene = dir.join("s.toml");
    std::fs::write(
        &scene,
        "[camera]\n\
         [[materials]]\nname = \"wall\"\ntype = \"diffuse\"\nalbedo = [0.25, 0.5, 0.75]\n\
         [[materials]]\nname = \"lamp\"\ntype = \"emitter\"\n\
         [[shapes]]\nquad = { normal = [0.0, 0.0, -1.0] }\nmaterial = \"wall\"\n\
         [[shapes]]\nquad = { center = [0.0, 1.0, 0.0], normal = [0.0, -1.0, 0.0] }\nmaterial = \"lamp\"\n",
    )
    .unwrap();
    let (xml, _) = tricut::scene::mitsuba::export_to_string(&scene, dir.path()).unwrap();
    let wall = "<bsdf type=\"twosided\"><bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.25, 0.5, 0.75\"/></bsdf></bsdf>";
    assert!(xml.contains(wall), "the wall is not a two-sided diffuse:\n{xml}");
    // Every diffuse BSDF is two-sided but the emitter's black one (it reflects nothing on
    // either side).
    let black = "<bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0\"/></bsdf>";
    assert_eq!(
        xml.matches("<bsdf type=\"diffuse\"").count() - xml.matches(black).count(),
        xml.matches("<bsdf type=\"twosided\"><bsdf type=\"diffuse\"").count(),
        "a one-sided diffuse BSDF:\n{xml}"
    );
    // And tricut reads it back as the same diffuse material.
    let out = dir.join("s.xml");
    export(&scene, &out).unwrap();
    let w = load_scene(&out, &Overrides::default()).unwrap();
    assert!(
        w.materials
            .iter()
            .any(|m| matches!(m.kind, tricut::scene::MaterialKind::Diffuse { albedo } if albedo == [0.25, 0.5, 0.75])),
        "the wall's albedo did not come back"
    );
}

/// Mitsuba reads `rgb` values as reflectances and refuses a component above 1, so a medium
/// whose σ_t exceeds 1 mm⁻¹ (marble: about 3) must be written with σ_t ≤ 1 and the factor moved
/// into `scale`; σ_t · scale (the coefficient per scene unit) must stay what the scene says.
#[test]
fn mitsuba_export_sigma_t_above_one_moves_into_scale() {
    let dir = TempDir::new("mitsuba-sigma-t");
    let scene = dir.join("s.toml");
    std::fs::write(
        &scene,
        "[camera]\n\
         [[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"marble\"\nmm_per_unit = 20.0\n\
         [[shapes]]\nsphere = {}\nmaterial = \"m\"\n\
         [[lights]]\ntype = \"environment\"\n",
    )
    .unwrap();
    let (xml, _) = tricut::scene::mitsuba::export_to_string(&scene, dir.path()).unwrap();
    let value = |name: &str| -> Vec<f64> {
        let key = format!("name=\"{name}\" value=\"");
        let at = xml.find(&key).unwrap_or_else(|| panic!("no {name} in\n{xml}")) + key.len();
        let end = at + xml[at..].find('"').unwrap();
        xml[at..end].split(',').map(|v| v.trim().parse().unwrap()).collect()
    };
    let (sigma_t, scale) = (value("sigma_t"), value("scale")[0]);
    assert!(
        sigma_t.iter().all(|&s| s > 0.0 && s <= 1.0),
        "sigma_t {sigma_t:?} not in (0, 1]"
    );
    // Marble: σ_s' + σ_a per mm, times 20 mm per unit. The power-of-two split is exact, so
    // the only rounding is the preset sum's own (one ulp).
    let want = [2.19 + 0.0021, 2.62 + 0.0041, 3.00 + 0.0071].map(|s: f64| s * 20.0);
    for (k, w) in want.iter().enumerate() {
        let got = sigma_t[k] * scale;
        assert!((got - w).abs() <= 1e-12 * w, "channel {k}: σ_t·scale = {got}, want {w}");
    }
}
