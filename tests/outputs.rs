//! The files `tricut render` writes (docs/design.md §5) and the `info` and `--help` commands.

mod common;

use common::{
    SHIPPED_SCENES, SMALL_ARGS, TempDir, load_shipped, render_world, run_tricut, scene_path, small_overrides,
    stderr_of, stdout_of,
};
use tricut::output::exr::read_exr;

/// `tricut render SCENE -q -o DIR/out.exr` plus `extra` and the small overrides (with
/// `--width` set to `width`: clap rejects a flag given twice).
fn render_args_width(
    scene: &std::path::Path,
    dir: &TempDir,
    extra: &[std::ffi::OsString],
    width: &str,
) -> Vec<std::ffi::OsString> {
    let mut args: Vec<std::ffi::OsString> = vec![
        "render".into(),
        scene.into(),
        "-q".into(),
        "-o".into(),
        dir.join("out.exr").into(),
    ];
    args.extend(extra.iter().cloned());
    let mut small = SMALL_ARGS;
    assert_eq!(small[0], "--width");
    small[1] = width;
    args.extend(small.iter().map(Into::into));
    args
}

/// [`render_args_width`] at the small overrides' 24 pixels.
fn render_args(scene: &std::path::Path, dir: &TempDir, extra: &[std::ffi::OsString]) -> Vec<std::ffi::OsString> {
    render_args_width(scene, dir, extra, "24")
}

#[test]
fn exr_from_cli_reads_back_equal_to_library_film_with_aovs() {
    let dir = TempDir::new("exr");
    let out = run_tricut(render_args(&scene_path("bunny"), &dir, &[]));
    assert!(out.status.success(), "{}", stderr_of(&out));
    let img = read_exr(&dir.join("out.exr")).unwrap();
    let film = render_world(&load_shipped("bunny", &small_overrides())).film;
    assert_eq!((img.width, img.height), (film.width, film.height));
    // The EXR is lossless f32 (ZIP) and the CLI renders the same scene, seed and counts as the
    // library: every value equals the film's f64 rounded to f32, bit for bit.
    let want = film.rgb_f32();
    let bits = |v: &[[f32; 3]]| v.iter().map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&img.rgb), bits(&want));
    assert!(want.iter().any(|p| p[0] > 0.0), "black image tests nothing");
    for (name, values) in [
        ("relerr", &film.relerr),
        ("cut", &film.cut),
        ("converged", &film.converged),
    ] {
        let (_, got) = img.channels.iter().find(|(n, _)| n == name).unwrap_or_else(|| {
            panic!(
                "no {name} channel in {:?}",
                img.channels.iter().map(|c| &c.0).collect::<Vec<_>>()
            )
        });
        assert_eq!(got, values, "{name}");
    }
    assert_eq!(img.channels.len(), 3, "only the three AOVs besides R, G, B");
    assert_eq!(dir.entries(), ["out.exr"]);
}

#[test]
fn png_preview_is_decodable_and_has_image_size() {
    let dir = TempDir::new("png");
    let png_path = dir.join("preview.png");
    // 20×24: a non-square size catches a swapped width and height.
    let out = run_tricut(render_args_width(
        &scene_path("cornell"),
        &dir,
        &["--png".into(), png_path.clone().into()],
        "20",
    ));
    assert!(out.status.success(), "{}", stderr_of(&out));
    let bytes = std::fs::read(&png_path).unwrap();
    // The signature and the IHDR chunk, read by hand: width and height are big-endian u32 at
    // bytes 16..24.
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    assert_eq!((be(&bytes[16..20]), be(&bytes[20..24])), (20, 24));
    // And a full decode: every chunk's CRC and the zlib stream must be valid.
    let decoder = png::Decoder::new(std::io::Cursor::new(&bytes));
    let mut reader = decoder.read_info().expect("PNG header");
    let mut buf = vec![0u8; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("PNG data");
    assert_eq!((info.width, info.height), (20, 24));
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    let channels = info.color_type.samples();
    assert!(matches!(channels, 3 | 4), "{:?}", info.color_type);
    let data = &buf[..info.buffer_size()];
    assert_eq!(data.len(), 20 * 24 * channels);
    assert!(data.iter().any(|&v| v > 0), "the preview is black");
    let mut names = dir.entries();
    names.sort();
    assert_eq!(names, ["out.exr", "preview.png"]);
}

#[test]
fn stats_json_is_valid_and_has_the_documented_keys() {
    let dir = TempDir::new("stats");
    let stats_path = dir.join("stats.json");
    let out = run_tricut(render_args(
        &scene_path("bunny"),
        &dir,
        &["--stats".into(), stats_path.clone().into()],
    ));
    assert!(out.status.success(), "{}", stderr_of(&out));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats_path).unwrap()).expect("valid JSON");
    let counts = &v["counts"];
    for key in [
        "irradiance_points",
        "irradiance_points_generated",
        "vpls",
        "shadow_rays",
    ] {
        assert!(counts[key].is_u64(), "counts.{key} missing: {counts}");
    }
    assert_eq!(counts["vpls"], 64);
    assert_eq!(counts["irradiance_points_generated"], 2048);
    let kept = counts["irradiance_points"].as_u64().unwrap();
    assert!(kept > 0 && kept <= 2048, "{counts}");
    assert!(counts["shadow_rays"].as_u64().unwrap() > 0);
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64(), v["spp"].as_u64()),
        (Some(24), Some(24), Some(1))
    );

    let stages = v["stages"].as_array().expect("stages[]");
    let names: Vec<&str> = stages.iter().filter_map(|s| s["name"].as_str()).collect();
    assert_eq!(names.len(), stages.len(), "every stage has a name");
    for stage in ["vpls", "shading", "irradiance"] {
        assert!(names.contains(&stage), "no {stage} stage in {names:?}");
    }
    assert!(stages.iter().all(|s| s["seconds"].as_f64().is_some_and(|t| t >= 0.0)));
    for s in stages {
        let (calls, total) = (s["calls"].as_u64().unwrap(), s["seconds"].as_f64().unwrap());
        let mean = s["mean_seconds"].as_f64().expect("mean_seconds");
        assert!((mean * calls as f64 - total).abs() <= 1e-9 * total.max(1.0), "{s}");
        let share = s["share"].as_f64().expect("share");
        assert!((0.0..=1.0 + 1e-9).contains(&share), "{s}");
        assert!(s["rows_in"].is_u64() && s["rows_out"].is_u64(), "{s}");
    }

    let objects = v["irradiance"]["objects"].as_array().expect("irradiance.objects[]");
    assert_eq!(objects.len(), 1, "the bunny is the one translucent object");
    let radius = objects[0]["radius"].as_f64().unwrap();
    assert!(radius > 0.0 && radius.is_finite());
    let tail = objects[0]["tail"].as_array().unwrap();
    assert_eq!(tail.len(), 3);
    assert!(
        tail.iter()
            .all(|t| t.as_f64().is_some_and(|t| t >= 0.0 && t.is_finite()))
    );
}

/// `--trace` writes Chrome trace events: one complete (`"X"`) event per traced stage call, so
/// the events of each name are as many as the spans `--stats` counts for that stage.
#[test]
fn trace_json_has_one_span_per_stage_call() {
    let dir = TempDir::new("trace");
    let (stats_path, trace_path) = (dir.join("stats.json"), dir.join("trace.json"));
    // The triplet method: many calls of each per-round stage, not one.
    let mut args = render_args(
        &scene_path("cornell"),
        &dir,
        &[
            "--stats".into(),
            stats_path.clone().into(),
            "--trace".into(),
            trace_path.clone().into(),
        ],
    );
    let method = args
        .iter()
        .position(|a| a == "reference")
        .expect("small args name the method");
    args[method] = "triplet".into();
    let out = run_tricut(args);
    assert!(out.status.success(), "{}", stderr_of(&out));
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats_path).unwrap()).unwrap();
    let trace: serde_json::Value = serde_json::from_slice(&std::fs::read(&trace_path).unwrap()).expect("valid JSON");
    let events = trace["traceEvents"].as_array().expect("traceEvents[]");
    assert!(
        stats["stages"]
            .as_array()
            .unwrap()
            .iter()
            .any(|s| s["name"] == "estimate" && s["calls"].as_u64() > Some(1))
    );
    for s in stats["stages"].as_array().unwrap() {
        let name = s["name"].as_str().unwrap();
        // Stage spans; the workers' shares of a call ("work", on their own tracks) come beside
        // them. Per-pixel stages are merged worker totals with no span per call
        // (`StageStats::spans`).
        let spans = events
            .iter()
            .filter(|e| e["ph"] == "X" && e["cat"] == "stage" && e["name"] == name)
            .count();
        assert_eq!(spans as u64, s["spans"].as_u64().unwrap(), "stage {name}");
        assert!(s["spans"].as_u64() <= s["calls"].as_u64(), "stage {name}");
    }
    assert!(
        events
            .iter()
            .filter(|e| e["ph"] == "X")
            .all(|e| e["ts"].as_f64().is_some() && e["dur"].as_f64().is_some_and(|d| d >= 0.0))
    );
}

#[test]
fn info_on_each_shipped_scene_prints_its_triangle_count() {
    for name in SHIPPED_SCENES {
        let out = run_tricut(["info".as_ref(), scene_path(name).as_os_str()]);
        assert!(out.status.success(), "{name}: {}", stderr_of(&out));
        let text = stdout_of(&out);
        let tris = load_shipped(name, &small_overrides()).tris.len();
        let line = text
            .lines()
            .find(|l| l.starts_with("triangles"))
            .unwrap_or_else(|| panic!("{name}: no triangles line in\n{text}"));
        let n: usize = line
            .split_whitespace()
            .nth(1)
            .and_then(|t| t.parse().ok())
            .unwrap_or_else(|| panic!("{name}: {line}"));
        assert_eq!(n, tris, "{name}: {line}");
    }
}

#[test]
fn help_of_tricut_and_of_render_exits_zero() {
    for args in [&["--help"][..], &["render", "--help"], &["info", "--help"]] {
        let out = run_tricut(args);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {}", stderr_of(&out));
        let text = stdout_of(&out);
        assert!(text.contains("Usage"), "{args:?}:\n{text}");
    }
    let text = stdout_of(&run_tricut(["render", "--help"]));
    for flag in ["--png", "--stats", "--crop", "--width", "--irradiance-points"] {
        assert!(text.contains(flag), "render --help lacks {flag}:\n{text}");
    }
}

#[test]
fn unknown_subcommand_is_a_usage_error() {
    let out = run_tricut(["paint"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr_of(&out));
}
