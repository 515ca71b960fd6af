//! Bad input through the `tricut` binary (SCENES.md, DESIGN.md §7): every case exits with the
//! documented code (1 bad input, 2 usage), prints one line `tricut: error: FILE: ITEM: DETAIL`
//! naming the file and the offending key, material or value, does not panic, and leaves no
//! output behind — neither the `-o`/`--png`/`--stats` targets nor a temporary file beside them.

mod common;

use common::{TempDir, run_tricut, stderr_of};

/// A small valid scene (a translucent sphere on a diffuse floor under a point light) that the
/// cases below break one key at a time. 8×8 pixels, so the valid render takes milliseconds.
const BASE: &str = r#"[render]
width = 8
height = 8
spp = 1
seed = 1

[camera]
eye = [0.0, 1.0, 4.0]
target = [0.0, 0.5, 0.0]
up = [0.0, 1.0, 0.0]
fov = 35.0

[vpls]
count = 8
bounces = 0

[irradiance]
count = 256

[method]
name = "reference"

[[materials]]
name = "wax"
type = "translucent"
preset = "skin1"
mm_per_unit = 10.0

[[materials]]
name = "floor"
type = "diffuse"
albedo = [0.5, 0.5, 0.5]

[[shapes]]
sphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }
material = "wax"

[[shapes]]
quad = { center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [4.0, 4.0] }
material = "floor"

[[lights]]
type = "point"
position = [0.0, 3.0, 1.0]
intensity = [5.0, 5.0, 5.0]
"#;

/// `BASE` with `from` replaced by `to`; panics if `from` is not in it (a case that silently
/// did not change the scene would test nothing).
fn base_with(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "{from:?} is not in the base scene");
    BASE.replacen(from, to, 1)
}

/// The sphere of `BASE` replaced by the OBJ `meshes/mesh.obj`.
fn base_with_obj() -> String {
    base_with(
        "sphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }",
        "obj = \"meshes/mesh.obj\"",
    )
}

/// The `wax` material of `BASE` with its preset replaced by `keys`.
fn base_with_wax(keys: &str) -> String {
    base_with("preset = \"skin1\"", keys)
}

/// One bad-input case.
struct Case<'a> {
    /// The scene text, written to `scene.toml` (None: no scene file is written).
    scene: Option<String>,
    /// Extra files beside the scene.
    files: &'a [(&'a str, &'a str)],
    /// Extra arguments after the output flags.
    args: &'a [&'a str],
    /// The scene file passed on the command line, relative to the scratch directory.
    scene_arg: &'a str,
    code: i32,
    /// Every one must appear in the error line.
    parts: &'a [&'a str],
}

impl Default for Case<'_> {
    fn default() -> Self {
        Self {
            scene: None,
            files: &[],
            args: &[],
            scene_arg: "scene.toml",
            code: 1,
            parts: &[],
        }
    }
}

/// Runs a case in a fresh directory with `-o`, `--png` and `--stats` all pointing into it, and
/// checks the exit code, the one error line, the absence of a panic and of any output file.
/// Returns the error line.
fn check(name: &str, case: &Case<'_>) -> String {
    let dir = TempDir::new(&format!("cli-{name}"));
    if let Some(scene) = &case.scene {
        dir.write("scene.toml", scene);
    }
    for (path, text) in case.files {
        dir.write(path, text);
    }
    let before = dir.entries();
    let (exr, png, stats) = (dir.join("out.exr"), dir.join("out.png"), dir.join("out.json"));
    let mut args: Vec<std::ffi::OsString> = vec![
        "render".into(),
        dir.join(case.scene_arg).into(),
        "-q".into(),
        "-o".into(),
        exr.into(),
        "--png".into(),
        png.into(),
        "--stats".into(),
        stats.into(),
    ];
    args.extend(case.args.iter().map(Into::into));
    let out = run_tricut(&args);
    let err = stderr_of(&out);
    assert!(!err.contains("panicked"), "{name}: tricut panicked:\n{err}");
    assert_eq!(
        out.status.code(),
        Some(case.code),
        "{name}: exit status; stderr:\n{err}"
    );
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("tricut: error: ")).collect();
    assert_eq!(lines.len(), 1, "{name}: expected one error line, stderr:\n{err}");
    let line = lines[0];
    for part in case.parts {
        assert!(
            line.contains(part),
            "{name}: {part:?} missing from the error line:\n{line}"
        );
    }
    // Nothing new in the directory: no output, no `.out.exr.tmp.PID.N` left behind.
    assert_eq!(dir.entries(), before, "{name}: files were left behind");
    line.to_string()
}

#[test]
fn valid_base_scene_renders_and_writes_every_output() {
    // The control for every case below: the unbroken scene succeeds and writes all three files,
    // so a failure below is caused by the one key each case breaks.
    let dir = TempDir::new("cli-valid");
    let scene = dir.write("scene.toml", BASE);
    let out = run_tricut([
        "render".as_ref(),
        scene.as_os_str(),
        "-q".as_ref(),
        "-o".as_ref(),
        dir.join("out.exr").as_os_str(),
        "--png".as_ref(),
        dir.join("out.png").as_os_str(),
        "--stats".as_ref(),
        dir.join("out.json").as_os_str(),
    ]);
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert_eq!(dir.entries(), ["out.exr", "out.json", "out.png", "scene.toml"]);
}

#[test]
fn scene_with_unknown_key_in_render_is_rejected_naming_it() {
    let scene = base_with("[render]\n", "[render]\nwidht = 3\n");
    check(
        "unknown-render-key",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "widht"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_with_unknown_key_in_material_is_rejected_naming_it() {
    let scene = base_with("type = \"diffuse\"\n", "type = \"diffuse\"\ncolour = [1.0, 0.0, 0.0]\n");
    check(
        "unknown-material-key",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "colour"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_with_unknown_key_in_shape_is_rejected_naming_it() {
    let scene = base_with("material = \"wax\"\n", "material = \"wax\"\nrotate_x = 10.0\n");
    check(
        "unknown-shape-key",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "rotate_x"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_with_key_of_another_material_type_is_rejected_naming_it() {
    // `albedo` is a valid key, but not of a translucent material.
    let scene = base_with_wax("preset = \"skin1\"\nalbedo = [0.5, 0.5, 0.5]");
    check(
        "foreign-material-key",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "wax", "albedo"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_with_missing_mesh_file_is_rejected_naming_it() {
    check(
        "missing-mesh",
        &Case {
            scene: Some(base_with_obj()),
            parts: &["scene.toml", "shapes[0]", "mesh.obj"],
            ..Case::default()
        },
    );
}

#[test]
fn obj_with_garbage_lines_is_rejected_naming_the_mesh() {
    let garbage = "this is not an OBJ file\nv 1.0 2.0\nf x y z\n\u{1}\u{2}\u{3}\n";
    check(
        "obj-garbage",
        &Case {
            scene: Some(base_with_obj()),
            files: &[("meshes/mesh.obj", garbage)],
            parts: &["scene.toml", "shapes[0]", "mesh.obj"],
            ..Case::default()
        },
    );
}

#[test]
fn obj_with_face_index_out_of_range_is_rejected_naming_the_mesh() {
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 9\n";
    check(
        "obj-index",
        &Case {
            scene: Some(base_with_obj()),
            files: &[("meshes/mesh.obj", obj)],
            parts: &["scene.toml", "shapes[0]", "mesh.obj"],
            ..Case::default()
        },
    );
}

#[test]
fn obj_without_faces_is_rejected_naming_the_mesh() {
    check(
        "obj-empty",
        &Case {
            scene: Some(base_with_obj()),
            files: &[("meshes/mesh.obj", "# nothing but a comment\nv 0 0 0\n")],
            parts: &["scene.toml", "shapes[0]", "mesh.obj"],
            ..Case::default()
        },
    );
}

#[test]
fn material_with_negative_sigma_a_is_rejected_naming_it() {
    let scene = base_with_wax("sigma_s_prime = [1.0, 1.0, 1.0]\nsigma_a = [-0.1, 0.01, 0.01]");
    check(
        "negative-sigma-a",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "wax", "sigma_a", "-0.1"],
            ..Case::default()
        },
    );
}

#[test]
fn material_with_zero_sigma_s_prime_and_sigma_a_is_rejected_naming_it() {
    let scene = base_with_wax("sigma_s_prime = [0.0, 0.0, 0.0]\nsigma_a = [0.0, 0.0, 0.0]");
    check(
        "zero-sigma-t",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "wax", "sigma_s_prime", "sigma_a"],
            ..Case::default()
        },
    );
}

#[test]
fn material_with_eta_below_one_is_rejected_naming_it() {
    let scene = base_with_wax("preset = \"skin1\"\neta = 0.5");
    check(
        "eta-low",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "wax", "eta", "0.5"],
            ..Case::default()
        },
    );
}

#[test]
fn material_with_eta_above_three_is_rejected_naming_it() {
    let scene = base_with_wax("preset = \"skin1\"\neta = 3.5");
    check(
        "eta-high",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "wax", "eta", "3.5"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_with_width_zero_is_rejected_naming_the_key() {
    let scene = base_with("width = 8", "width = 0");
    check(
        "width-zero-file",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "render.width", "0"],
            ..Case::default()
        },
    );
}

#[test]
fn width_zero_flag_is_a_usage_error_naming_the_flag() {
    // A bad flag is the command line's fault, not the file's: exit 2, and the message names the
    // flag and the value (there is no file item to name).
    check(
        "width-zero-flag",
        &Case {
            scene: Some(BASE.to_string()),
            args: &["--width", "0"],
            code: 2,
            parts: &["--width", "0"],
            ..Case::default()
        },
    );
}

#[test]
fn shape_with_nan_translate_is_rejected_naming_the_key() {
    let scene = base_with(
        "material = \"wax\"\n",
        "material = \"wax\"\ntranslate = [nan, 0.0, 0.0]\n",
    );
    check(
        "nan-translate",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "shapes[0].translate", "NaN"],
            ..Case::default()
        },
    );
}

#[test]
fn shape_with_undefined_material_is_rejected_naming_it() {
    let scene = base_with("material = \"wax\"\n", "material = \"wxa\"\n");
    check(
        "undefined-material",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "shapes[0].material", "wxa"],
            ..Case::default()
        },
    );
}

#[test]
fn missing_scene_file_is_rejected_naming_it() {
    check(
        "missing-scene",
        &Case {
            scene: None,
            scene_arg: "no-such-scene.toml",
            parts: &["no-such-scene.toml"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_that_is_not_toml_is_rejected_naming_the_file() {
    check(
        "not-toml",
        &Case {
            scene: Some("this is ]] not [[ TOML = = \n\u{0}\n".to_string()),
            parts: &["scene.toml", "line"],
            ..Case::default()
        },
    );
}

#[test]
fn crop_outside_the_image_is_a_usage_error_and_writes_nothing() {
    // Rejected only after the scene is loaded and the per-frame stages have run: the outputs
    // must still not appear.
    check(
        "crop-outside",
        &Case {
            scene: Some(BASE.to_string()),
            args: &["--crop", "0,0,9,4"],
            code: 2,
            parts: &["--crop", "0,0,9,4"],
            ..Case::default()
        },
    );
}

#[test]
fn failed_render_leaves_existing_outputs_byte_identical() {
    let dir = TempDir::new("cli-keep");
    let good = dir.write("good.toml", BASE);
    let paths = [dir.join("out.exr"), dir.join("out.png"), dir.join("out.json")];
    let out_args = |scene: &std::path::Path| -> Vec<std::ffi::OsString> {
        vec![
            "render".into(),
            scene.into(),
            "-q".into(),
            "-o".into(),
            paths[0].clone().into(),
            "--png".into(),
            paths[1].clone().into(),
            "--stats".into(),
            paths[2].clone().into(),
        ]
    };
    // Real outputs from a good render, so the files are what a user would have lying around.
    let out = run_tricut(out_args(&good));
    assert!(out.status.success(), "{}", stderr_of(&out));
    let before: Vec<Vec<u8>> = paths.iter().map(|p| std::fs::read(p).unwrap()).collect();
    let entries = dir.entries();

    // A scene that fails at load, and one that fails after the frame's stages (bad crop).
    let bad = dir.write("bad.toml", &base_with_wax("preset = \"skin1\"\neta = 3.5"));
    let entries_with_bad = dir.entries();
    for (scene, extra) in [(&bad, None), (&good, Some(["--crop", "0,0,99,99"]))] {
        let mut args = out_args(scene);
        if let Some(extra) = extra {
            args.extend(extra.iter().map(Into::into));
        }
        let out = run_tricut(&args);
        let err = stderr_of(&out);
        assert!(!out.status.success(), "{}", scene.display());
        assert!(!err.contains("panicked"), "{err}");
        for (p, b) in paths.iter().zip(&before) {
            assert_eq!(&std::fs::read(p).unwrap(), b, "{} changed", p.display());
        }
        assert_eq!(dir.entries(), entries_with_bad, "files were left behind");
    }
    assert_eq!(entries.len() + 1, entries_with_bad.len());
}

#[test]
fn render_with_unwritable_stats_path_fails_and_writes_no_output() {
    // An output path that cannot be written (its directory does not exist) is bad input like any
    // other: the render fails, and it must not leave some of its outputs behind.
    for (flag, target) in [("--stats", "missing/stats.json"), ("--png", "missing/preview.png")] {
        let dir = TempDir::new("cli-unwritable");
        let scene = dir.write("scene.toml", BASE);
        let mut args: Vec<std::ffi::OsString> = vec![
            "render".into(),
            scene.into(),
            "-q".into(),
            "-o".into(),
            dir.join("out.exr").into(),
            flag.into(),
            dir.join(target).into(),
        ];
        if flag == "--stats" {
            args.extend(["--png".into(), dir.join("out.png").into()]);
        }
        let out = run_tricut(&args);
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(1), "{flag}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains(target), "{flag}: the message should name {target}: {err}");
        assert_eq!(dir.entries(), ["scene.toml"], "{flag}: outputs were left behind");
    }
}
