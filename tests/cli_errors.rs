//! Bad input through the `tricut` binary (docs/scenes.md, docs/design.md §7): every case exits with the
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
    /// Extra files given as bytes (written after `files`, so they may replace the scene).
    raw: &'a [(&'a str, &'a [u8])],
    /// Sparse files of the given length (no disk blocks), for the file-size limits.
    sparse: &'a [(&'a str, u64)],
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
            raw: &[],
            sparse: &[],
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
    for (path, bytes) in case.raw {
        std::fs::write(dir.join(path), bytes).expect("write raw file");
    }
    for (path, len) in case.sparse {
        let p = dir.join(path);
        std::fs::create_dir_all(p.parent().unwrap()).expect("create parent directory");
        std::fs::File::create(&p)
            .and_then(|f| f.set_len(*len))
            .expect("create sparse file");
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
            parts: &["scene.toml", "shapes[0]", "mesh.obj", "line 6", "\"9\"", "4 vertices"],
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

// ---- Every row of docs/errors.md not backed above (the table names each test). ----

#[test]
fn scene_that_is_a_directory_is_rejected_as_unreadable() {
    check(
        "scene-dir",
        &Case {
            files: &[("scene.toml/inside.txt", "")],
            parts: &["scene.toml", "cannot read the scene file"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_that_is_not_utf8_is_rejected_naming_the_file() {
    check(
        "scene-bytes",
        &Case {
            raw: &[("scene.toml", b"[camera]\n\xff\xfe = 1\n")],
            parts: &["scene.toml", "cannot read the scene file", "UTF-8"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_file_above_size_limit_is_rejected_before_reading() {
    // 65 MiB of holes: the size is refused from the metadata, before any byte is read.
    check(
        "scene-huge",
        &Case {
            sparse: &[("scene.toml", 65 << 20)],
            parts: &["scene.toml", "scene file", "68157440 bytes", "67108864"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_with_value_of_wrong_type_is_rejected_naming_the_line() {
    check(
        "wrong-type",
        &Case {
            scene: Some(base_with("width = 8", "width = \"eight\"")),
            parts: &["scene.toml", "line 2", "\"eight\"", "expected u32"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_with_negative_count_is_rejected_naming_the_line() {
    check(
        "negative-count",
        &Case {
            scene: Some(base_with("count = 8", "count = -8")),
            parts: &["scene.toml", "line 14", "-8", "expected u32"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_without_camera_is_rejected_naming_the_table() {
    let scene = base_with(
        "[camera]\neye = [0.0, 1.0, 4.0]\ntarget = [0.0, 0.5, 0.0]\nup = [0.0, 1.0, 0.0]\nfov = 35.0\n",
        "",
    );
    check(
        "no-camera",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml: scene: missing field `camera`"],
            ..Case::default()
        },
    );
}

#[test]
fn scene_with_duplicate_table_is_rejected_naming_the_line() {
    check(
        "duplicate-table",
        &Case {
            scene: Some(format!("{BASE}\n[render]\nseed = 2\n")),
            parts: &["scene.toml", "line", "duplicate"],
            ..Case::default()
        },
    );
}

#[test]
fn count_above_its_limit_is_rejected_naming_key_value_and_limit() {
    check(
        "count-limit",
        &Case {
            scene: Some(base_with("count = 8", "count = 16777217")),
            parts: &["scene.toml", "vpls.count", "16777217", "[1, 16777216]"],
            ..Case::default()
        },
    );
}

#[test]
fn material_with_unknown_preset_is_rejected_listing_the_presets() {
    check(
        "unknown-preset",
        &Case {
            scene: Some(base_with_wax("preset = \"jade\"")),
            parts: &["scene.toml", "wax", "preset", "\"jade\"", "skin1"],
            ..Case::default()
        },
    );
}

#[test]
fn material_with_duplicate_name_is_rejected_naming_both() {
    let scene = format!("{BASE}\n[[materials]]\nname = \"wax\"\ntype = \"diffuse\"\n");
    check(
        "duplicate-material",
        &Case {
            scene: Some(scene),
            parts: &["scene.toml", "materials[2] \"wax\"", "materials[0]"],
            ..Case::default()
        },
    );
}

#[test]
fn light_with_unknown_type_is_rejected_naming_it() {
    check(
        "light-type",
        &Case {
            scene: Some(base_with("type = \"point\"", "type = \"laser\"")),
            parts: &["scene.toml", "lights[0].type", "\"laser\""],
            ..Case::default()
        },
    );
}

#[test]
fn obj_with_two_index_face_is_rejected_naming_the_line() {
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n";
    check(
        "obj-two-index",
        &Case {
            scene: Some(base_with_obj()),
            files: &[("meshes/mesh.obj", obj)],
            parts: &[
                "scene.toml",
                "shapes[0].obj",
                "mesh.obj",
                "line 5",
                "\"f 1 2\"",
                "has 2",
            ],
            ..Case::default()
        },
    );
}

#[test]
fn obj_with_nan_vertex_is_rejected_naming_the_line() {
    let obj = "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n";
    check(
        "obj-nan",
        &Case {
            scene: Some(base_with_obj()),
            files: &[("meshes/mesh.obj", obj)],
            parts: &["scene.toml", "mesh.obj", "line 2", "NaN"],
            ..Case::default()
        },
    );
}

#[test]
fn obj_with_only_degenerate_triangles_is_rejected_naming_the_shape() {
    let obj = "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n";
    check(
        "obj-degenerate",
        &Case {
            scene: Some(base_with_obj()),
            files: &[("meshes/mesh.obj", obj)],
            parts: &["scene.toml", "shapes[0] (meshes/mesh.obj)", "all 1 are degenerate"],
            ..Case::default()
        },
    );
}

#[test]
fn obj_file_above_size_limit_is_rejected_before_reading() {
    check(
        "obj-huge",
        &Case {
            scene: Some(base_with_obj()),
            sparse: &[("meshes/mesh.obj", (4 << 30) + 1)],
            parts: &["scene.toml", "mesh.obj", "4294967297 bytes", "4294967296"],
            ..Case::default()
        },
    );
}

/// `BASE` with an environment light whose map is `sky.exr`.
fn base_with_env_map() -> String {
    format!("{BASE}\n[[lights]]\ntype = \"environment\"\nmap = \"sky.exr\"\n")
}

#[test]
fn environment_map_missing_is_rejected_naming_it() {
    check(
        "env-missing",
        &Case {
            scene: Some(base_with_env_map()),
            parts: &["scene.toml", "lights[1] (environment): map", "sky.exr"],
            ..Case::default()
        },
    );
}

#[test]
fn environment_map_that_is_not_exr_is_rejected_naming_it() {
    check(
        "env-not-exr",
        &Case {
            scene: Some(base_with_env_map()),
            files: &[("sky.exr", "a text file, not an EXR\n")],
            parts: &["scene.toml", "lights[1] (environment): map", "sky.exr", "EXR"],
            ..Case::default()
        },
    );
}

/// Runs `render scene.toml -q -o OUTPUT` on `BASE` in a fresh directory (`output` relative to
/// it) and returns (exit code, stderr), after checking nothing new appeared in the directory.
fn render_to(name: &str, output: &str, setup: impl FnOnce(&TempDir)) -> (Option<i32>, String) {
    let dir = TempDir::new(&format!("cli-{name}"));
    let scene = dir.write("scene.toml", BASE);
    setup(&dir);
    let before = dir.entries();
    let out = run_tricut([
        "render".as_ref(),
        scene.as_os_str(),
        "-q".as_ref(),
        "-o".as_ref(),
        dir.join(output).as_os_str(),
    ]);
    let err = stderr_of(&out);
    assert!(!err.contains("panicked"), "{name}: {err}");
    assert_eq!(dir.entries(), before, "{name}: files were left behind");
    (out.status.code(), err)
}

#[test]
fn output_that_is_a_directory_is_a_usage_error() {
    let (code, err) = render_to("output-dir", "outdir", |d| {
        std::fs::create_dir(d.join("outdir")).unwrap();
    });
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("tricut: error: --output ") && err.contains("outdir: not a file path"),
        "{err}"
    );
}

#[test]
fn output_in_missing_directory_is_rejected_naming_it() {
    let (code, err) = render_to("output-nodir", "missing/out.exr", |_| {});
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("missing/out.exr: --output: directory ") && err.contains("does not exist"),
        "{err}"
    );
}

#[test]
fn bad_flag_values_are_usage_errors_naming_the_flag() {
    for (i, (args, part)) in [
        (&["--split", "sideways"][..], "--split sideways"),
        (&["--method", "fast"], "--method: unknown method \"fast\""),
        (&["--exposure", "0"], "--exposure 0"),
        (&["--samples", "0"], "--samples 0"),
        (&["--sigma-floor", "nan"], "--sigma-floor NaN"),
        (&["--table-floor", "nan"], "--table-floor NaN"),
        (&["--tile-pixels", "0"], "--tile-pixels"),
    ]
    .into_iter()
    .enumerate()
    {
        check(
            &format!("bad-flag-{i}"),
            &Case {
                scene: Some(BASE.to_string()),
                args,
                code: 2,
                parts: &[part],
                ..Case::default()
            },
        );
    }
}

#[test]
fn flag_value_that_does_not_parse_is_a_usage_error_naming_it() {
    // clap rejects these before tricut runs: its own "error: ..." line, exit 2, nothing written.
    let dir = TempDir::new("cli-clap");
    let scene = dir.write("scene.toml", BASE);
    for (flag, value) in [
        ("--width", "abc"),
        ("--spp", "4294967296"),
        ("--crop", "1,2"),
        ("--seed", "1.5"),
    ] {
        let out = run_tricut([
            "render".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            dir.join("out.exr").as_os_str(),
            flag.as_ref(),
            value.as_ref(),
        ]);
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(err.starts_with("error: "), "{flag} {value}: {err}");
        assert!(err.contains(flag) && err.contains(value), "{flag} {value}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert_eq!(dir.entries(), ["scene.toml"]);
}

#[test]
fn docs_errors_names_only_tests_that_exist() {
    // docs/errors.md backs every row with a test; a renamed or deleted test must not leave the
    // table pointing at nothing.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/errors.md")).unwrap();
    let mut checked = 0;
    for name in doc.split('`').skip(1).step_by(2) {
        let Some((module, func)) = name.rsplit_once("::") else {
            continue;
        };
        if func.is_empty() || func.contains('…') || !func.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            continue;
        }
        let file = match module {
            "cli_errors" | "limits" | "fuzz" | "first_hour" | "bench" | "jensen_buhler" | "mitsuba" | "farm" => {
                root.join("tests").join(format!("{module}.rs"))
            }
            m => {
                let parts: Vec<&str> = m.trim_end_matches("::tests").split("::").collect();
                root.join("src").join(format!("{}.rs", parts.join("/")))
            }
        };
        let text = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{name}: {}: {e}", file.display()));
        assert!(
            text.contains(&format!("fn {func}(")),
            "{name}: no such test in {}",
            file.display()
        );
        checked += 1;
    }
    assert!(checked >= 40, "only {checked} test names found in docs/errors.md");
}
