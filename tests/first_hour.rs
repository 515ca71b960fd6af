//! What a new user meets first, through the `tricut` binary: grouped help, `--threads`,
//! output formats by extension, EXR header attributes, refusal of outputs that are inputs,
//! the closing summary, per-worker trace tracks, `info` formatting and "did you mean".

mod common;

use std::path::Path;

use common::{SMALL_ARGS, TempDir, run_tricut, run_tricut_env, scene_path, scene_text, stderr_of, stdout_of};
use exr::prelude::{AttributeValue, FlatSamples, ReadChannels, ReadLayers};

/// `render SCENE` with the small counts of [`SMALL_ARGS`] (the reference, 24×24) and `extra`.
fn render_args(scene: &Path, extra: &[&str]) -> Vec<String> {
    let mut v = vec!["render".to_string(), scene.display().to_string(), "-q".to_string()];
    v.extend(SMALL_ARGS.iter().chain(extra).map(|s| (*s).to_string()));
    v
}

/// An EXR's channels as (name, f32 bits).
type Channels = Vec<(String, Vec<u32>)>;
/// An EXR header's custom attributes, sorted by name.
type Header = Vec<(String, AttributeValue)>;

/// Every channel of an EXR, and its header's custom attributes.
fn read_exr_full(path: &Path) -> (Channels, Header) {
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let layer = image.layer_data;
    let channels = layer
        .channel_data
        .list
        .iter()
        .map(|c| {
            let bits = match &c.sample_data {
                FlatSamples::F32(v) => v.iter().map(|x| x.to_bits()).collect(),
                other => panic!("channel {} is not f32: {other:?}", c.name),
            };
            (c.name.to_string(), bits)
        })
        .collect();
    let mut attrs: Vec<(String, AttributeValue)> = layer
        .attributes
        .other
        .iter()
        .chain(image.attributes.other.iter())
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    attrs.sort_by(|a, b| a.0.cmp(&b.0));
    (channels, attrs)
}

#[test]
fn help_short_groups_flags_and_hides_internals() {
    let short = stdout_of(&run_tricut(["render", "-h"]));
    for heading in ["Output:", "Image:", "Method:", "Triplet tuning:", "Limits:"] {
        assert!(short.contains(heading), "no {heading} in -h:\n{short}");
    }
    for internal in ["--pop-divisor", "--tile-pixels", "--cache-capacity", "--dark-floor"] {
        assert!(!short.contains(internal), "{internal} in -h:\n{short}");
    }
    let long = stdout_of(&run_tricut(["render", "--help"]));
    for internal in ["--pop-divisor", "--tile-pixels", "--cache-capacity", "--dark-floor"] {
        assert!(long.contains(internal), "{internal} missing from --help");
    }
    let info = stdout_of(&run_tricut(["info", "-h"]));
    assert!(info.contains("--threads") && info.contains("Limits:"), "{info}");
}

#[test]
fn bench_help_lists_no_flag_it_rejects() {
    let help = stdout_of(&run_tricut(["bench", "--help"]));
    for rejected in ["--method ", "--epsilon ", "--max-error "] {
        assert!(!help.contains(rejected), "bench --help lists {rejected}:\n{help}");
    }
    assert!(help.contains("--epsilons") && help.contains("--max-errors"), "{help}");
}

#[test]
fn render_threads_one_and_two_give_bit_identical_images() {
    let dir = TempDir::new("threads");
    let scene = scene_path("slab");
    let (a, b) = (dir.join("one.exr"), dir.join("two.exr"));
    let triplet = [
        "--method",
        "triplet",
        "--width",
        "16",
        "--height",
        "16",
        "--vpls",
        "64",
        "--irradiance-points",
        "2048",
    ];
    let mut args1: Vec<String> = vec!["render".into(), scene.display().to_string(), "-q".into(), "-o".into()];
    args1.push(a.display().to_string());
    args1.extend(triplet.iter().chain(&["--threads", "1"]).map(|s| (*s).to_string()));
    let mut args2: Vec<String> = vec!["render".into(), scene.display().to_string(), "-q".into(), "-o".into()];
    args2.push(b.display().to_string());
    args2.extend(triplet.iter().map(|s| (*s).to_string()));
    let one = run_tricut(&args1);
    assert!(one.status.success(), "{}", stderr_of(&one));
    let two = run_tricut_env(&args2, &[("RAYON_NUM_THREADS", "2")]);
    assert!(two.status.success(), "{}", stderr_of(&two));
    let (c1, h1) = read_exr_full(&a);
    let (c2, h2) = read_exr_full(&b);
    // Every channel (beauty, relerr, cut, converged) bit for bit; the headers differ only in
    // what they should: the thread count and the render time.
    assert_eq!(c1, c2);
    let threads = |h: &[(String, AttributeValue)]| h.iter().find(|a| a.0 == "tricut.threads").map(|a| a.1.clone());
    assert_eq!(threads(&h1), Some(AttributeValue::I32(1)));
    assert_eq!(threads(&h2), Some(AttributeValue::I32(2)));
}

#[test]
fn render_exr_header_records_settings_counts_and_commit() {
    let dir = TempDir::new("header");
    let out = dir.join("r.exr");
    let stats = dir.join("s.json");
    let mut args = render_args(&scene_path("slab"), &["--seed", "7", "-o"]);
    args.push(out.display().to_string());
    args.push("--stats".into());
    args.push(stats.display().to_string());
    let run = run_tricut(&args);
    assert!(run.status.success(), "{}", stderr_of(&run));
    let (channels, attrs) = read_exr_full(&out);
    let names: Vec<&str> = channels.iter().map(|c| c.0.as_str()).collect();
    for n in ["R", "G", "B", "relerr", "cut", "converged"] {
        assert!(names.contains(&n), "{names:?}");
    }
    let get = |k: &str| {
        attrs
            .iter()
            .find(|a| a.0 == k)
            .map(|a| a.1.clone())
            .unwrap_or_else(|| panic!("no {k} in {attrs:?}"))
    };
    let text = |k: &str| match get(k) {
        AttributeValue::Text(t) => t.to_string(),
        other => panic!("{k}: {other:?}"),
    };
    assert_eq!(text("tricut.method"), "reference");
    assert_eq!(text("tricut.seed"), "7");
    assert_eq!(text("tricut.version"), env!("CARGO_PKG_VERSION"));
    let commit = text("tricut.commit");
    assert!(!commit.is_empty(), "commit attribute empty");
    // The stats carry the same build-time commit.
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["tricut_commit"].as_str(), Some(commit.as_str()));
    assert_eq!(get("tricut.width"), AttributeValue::I32(24));
    assert_eq!(get("tricut.height"), AttributeValue::I32(24));
    assert_eq!(get("tricut.spp"), AttributeValue::I32(1));
    assert!(matches!(get("tricut.vpls"), AttributeValue::I32(n) if n > 0));
    assert!(matches!(get("tricut.irradiancePoints"), AttributeValue::I32(n) if n > 0));
    assert!(matches!(get("tricut.epsilon"), AttributeValue::F64(e) if e > 0.0));
    assert!(matches!(get("tricut.alpha"), AttributeValue::F64(a) if a > 0.0 && a < 1.0));
    assert!(matches!(get("renderTimeSeconds"), AttributeValue::F64(t) if t > 0.0));
}

#[test]
fn render_png_extension_writes_a_png_and_other_extensions_are_refused() {
    let dir = TempDir::new("ext");
    let png = dir.join("r.png");
    let mut args = render_args(&scene_path("slab"), &["-o"]);
    args.push(png.display().to_string());
    let run = run_tricut(&args);
    assert!(run.status.success(), "{}", stderr_of(&run));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    for bad in ["r.txt", "r", "r.EXR.bak"] {
        let mut args = render_args(&scene_path("slab"), &["-o"]);
        args.push(dir.join(bad).display().to_string());
        let run = run_tricut(&args);
        assert_eq!(run.status.code(), Some(1), "{bad}: {}", stderr_of(&run));
        assert!(
            stderr_of(&run).contains(".exr") && stderr_of(&run).contains(".png"),
            "{}",
            stderr_of(&run)
        );
        assert!(!dir.join(bad).exists(), "{bad} written");
    }
    // Upper case is the same format.
    let mut args = render_args(&scene_path("slab"), &["-o"]);
    args.push(dir.join("R.EXR").display().to_string());
    assert!(run_tricut(&args).status.success());
}

#[test]
fn render_output_that_is_an_input_is_refused_and_the_input_kept() {
    let dir = TempDir::new("clobber");
    let scene = dir.write("s.toml", &scene_text("slab"));
    let original = std::fs::read(&scene).unwrap();
    let link = dir.join("link.toml");
    std::os::unix::fs::symlink(&scene, &link).unwrap();
    let out = dir.join("o.exr").display().to_string();
    let s = scene.display().to_string();
    let l = link.display().to_string();
    let other = dir.join("sub/../o.exr").display().to_string();
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    for (scene_arg, extra) in [
        (&s, vec!["--stats", s.as_str(), "-o", out.as_str()]),
        (&s, vec!["--trace", l.as_str(), "-o", out.as_str()]),
        (&l, vec!["--stats", s.as_str(), "-o", out.as_str()]),
        (&s, vec!["--png", s.as_str(), "-o", out.as_str()]),
        (&s, vec!["--stats", other.as_str(), "-o", out.as_str()]),
    ] {
        let run = run_tricut(render_args(Path::new(scene_arg), &extra));
        assert_eq!(run.status.code(), Some(1), "{extra:?}: {}", stderr_of(&run));
        assert!(stderr_of(&run).contains("same file"), "{}", stderr_of(&run));
        assert_eq!(std::fs::read(&scene).unwrap(), original, "{extra:?} changed the scene");
        assert!(!dir.join("o.exr").exists(), "{extra:?} wrote an output");
    }
}

#[test]
fn render_prints_what_it_achieved() {
    let dir = TempDir::new("summary");
    let out = dir.join("r.exr").display().to_string();
    let mut args = vec![
        "render".to_string(),
        scene_path("slab").display().to_string(),
        "-o".into(),
        out,
    ];
    args.extend(
        [
            "--method",
            "triplet",
            "--width",
            "16",
            "--height",
            "16",
            "--vpls",
            "64",
            "--irradiance-points",
            "2048",
        ]
        .iter()
        .map(|s| (*s).to_string()),
    );
    let run = run_tricut(&args);
    assert!(run.status.success(), "{}", stderr_of(&run));
    let err = stderr_of(&run);
    let line = err
        .lines()
        .find(|l| l.contains("pixels converged"))
        .unwrap_or_else(|| panic!("no summary in:\n{err}"));
    assert!(
        line.starts_with("triplet: ") && line.contains("/256 pixels converged"),
        "{line}"
    );
    assert!(line.contains("mean") && line.contains("p95"), "{line}");
}

#[test]
fn trace_of_two_thread_render_has_spans_on_two_tracks() {
    let dir = TempDir::new("trace");
    let trace = dir.join("t.json");
    let out = dir.join("r.exr");
    let mut args = render_args(&scene_path("bunny"), &["--threads", "2", "-o"]);
    args.push(out.display().to_string());
    args.push("--trace".into());
    args.push(trace.display().to_string());
    let run = run_tricut(&args);
    assert!(run.status.success(), "{}", stderr_of(&run));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&trace).unwrap()).unwrap();
    let events = v["traceEvents"].as_array().unwrap();
    let mut tids: Vec<u64> = events
        .iter()
        .filter(|e| e["ph"] == "X")
        .map(|e| e["tid"].as_u64().unwrap())
        .collect();
    tids.sort_unstable();
    tids.dedup();
    assert!(tids.len() >= 2, "spans on tracks {tids:?}");
    // Every track is named, and the per-stage spans are still there.
    let named = events.iter().filter(|e| e["name"] == "thread_name").count();
    assert_eq!(named, tids.len());
    assert!(events.iter().any(|e| e["cat"] == "stage" && e["name"] == "gather"));
}

#[test]
fn info_prints_no_debug_format_and_point_light_positions() {
    let mut args = vec!["info".to_string(), scene_path("bunny").display().to_string()];
    args.extend(SMALL_ARGS.iter().map(|s| (*s).to_string()));
    let run = run_tricut(&args);
    assert!(run.status.success(), "{}", stderr_of(&run));
    let out = stdout_of(&run);
    assert!(!out.contains("Vec3") && !out.contains("DVec3"), "{out}");
    let point = out
        .lines()
        .find(|l| l.starts_with("light") && l.contains("point"))
        .unwrap_or_else(|| panic!("no point light in:\n{out}"));
    assert!(point.contains("point at ["), "{point}");
    // No number prints with more than six decimals.
    for word in out.split(|c: char| c.is_whitespace() || "[],=();".contains(c)) {
        if let Some((_, frac)) = word.split_once('.')
            && word
                .trim_start_matches('-')
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_digit())
            && !word.contains('e')
        {
            let digits = frac.chars().take_while(char::is_ascii_digit).count();
            assert!(digits <= 6, "{word} in:\n{out}");
        }
    }
}

#[test]
fn unknown_key_suggests_the_closest_key_of_that_table() {
    let dir = TempDir::new("typo");
    let text = scene_text("slab");
    for (from, to, want) in [
        ("width", "widht", "did you mean `width`?"),
        ("preset", "presett", "did you mean `preset`?"),
    ] {
        let scene = dir.write("s.toml", &text.replacen(&format!("\n{from} "), &format!("\n{to} "), 1));
        let run = run_tricut(["info", scene.to_str().unwrap()]);
        assert_eq!(run.status.code(), Some(1), "{to}");
        assert!(stderr_of(&run).contains(want), "{to}: {}", stderr_of(&run));
    }
    // A diffuse material's typo suggests a diffuse key, never a translucent one.
    let diffuse = text
        .replacen("type = \"translucent\"", "type = \"diffuse\"", 1)
        .replacen("preset = \"skimmilk\"", "albedoo = [0.5, 0.5, 0.5]", 1)
        .replacen("mm_per_unit = 1.0\n", "", 1);
    let scene = dir.write("d.toml", &diffuse);
    let run = run_tricut(["info", scene.to_str().unwrap()]);
    let err = stderr_of(&run);
    assert!(err.contains("did you mean `albedo`?"), "{err}");
    assert!(!err.contains("sigma_a"), "lists another type's keys: {err}");
}

#[test]
fn threads_zero_is_a_usage_error_before_any_work() {
    let dir = TempDir::new("threads0");
    let out = dir.join("r.exr");
    let mut args = render_args(&scene_path("slab"), &["--threads", "0", "-o"]);
    args.push(out.display().to_string());
    let run = run_tricut(&args);
    assert_eq!(run.status.code(), Some(2), "{}", stderr_of(&run));
    assert!(stderr_of(&run).contains("--threads 0"), "{}", stderr_of(&run));
    assert!(!out.exists());
}
