//! `tricut bench`: the reference cache key, and a whole run on a tiny scene.

mod common;

use std::path::{Path, PathBuf};

use common::{TempDir, run_tricut, scene_text, stderr_of};
use tricut::eval::bench::reference_key;
use tricut::scene::{Overrides, load_scene};

const CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n";

fn scene_with_obj(albedo: f64) -> String {
    format!(
        "[camera]\neye = [0.5, 0.5, 4]\ntarget = [0.5, 0.5, 0]\n\n[[materials]]\nname = \"m\"\ntype = \"diffuse\"\n\
         albedo = [{albedo}, {albedo}, {albedo}]\n\n[[shapes]]\nobj = \"meshes/cube.obj\"\nmaterial = \"m\"\n\n\
         [[lights]]\ntype = \"point\"\nposition = [0.5, 3, 2]\n"
    )
}

/// Writes the scene and its mesh into `dir` and returns the scene path.
fn write_scene(dir: &TempDir, sub: &str, scene: &str, obj: &str) -> PathBuf {
    dir.write(&format!("{sub}/meshes/cube.obj"), obj);
    dir.write(&format!("{sub}/scene.toml"), scene)
}

fn key(path: &Path, ov: &Overrides) -> u64 {
    let w = load_scene(path, ov).unwrap_or_else(|e| panic!("{e}"));
    reference_key(&w, ov).unwrap()
}

#[test]
fn cache_key_identical_copy_elsewhere_is_the_same() {
    let dir = TempDir::new("key-copy");
    let a = write_scene(&dir, "a", &scene_with_obj(0.8), CUBE_OBJ);
    let b = write_scene(&dir, "b/deeper", &scene_with_obj(0.8), CUBE_OBJ);
    let ov = Overrides::default();
    assert_eq!(key(&a, &ov), key(&b, &ov));
    // And it is a function of its inputs: the same scene twice gives the same key.
    assert_eq!(key(&a, &ov), key(&a, &ov));
}

#[test]
fn cache_key_changes_with_scene_text_mesh_bytes_and_overrides() {
    let dir = TempDir::new("key-change");
    let base = write_scene(&dir, "base", &scene_with_obj(0.8), CUBE_OBJ);
    let ov = Overrides::default();
    let k0 = key(&base, &ov);
    let text = write_scene(&dir, "text", &scene_with_obj(0.7), CUBE_OBJ);
    assert_ne!(key(&text, &ov), k0, "scene text changed");
    let moved = CUBE_OBJ.replace("v 1 1 1\n", "v 1 1 1.5\n");
    let mesh = write_scene(&dir, "mesh", &scene_with_obj(0.8), &moved);
    assert_ne!(key(&mesh, &ov), k0, "mesh bytes changed");
    let width = Overrides {
        width: Some(17),
        ..Overrides::default()
    };
    assert_ne!(key(&base, &width), k0, "override changed");
    let vpls = Overrides {
        vpls: Some(3),
        ..Overrides::default()
    };
    assert_ne!(key(&base, &vpls), k0, "VPL override changed");
    // The method and its ε do not change the reference, so they keep the key.
    let method = Overrides {
        method: Some("triplet".into()),
        epsilon: Some(0.2),
        ..Overrides::default()
    };
    assert_eq!(key(&base, &method), k0);
}

const TINY: [&str; 6] = ["--width", "8", "--height", "8", "--irradiance-points", "2048"];

fn bench_args(scene: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = vec!["bench".into(), scene.display().to_string(), "--out".into()];
    v.push(out.display().to_string());
    for a in [
        "--reps",
        "1",
        "--epsilons",
        "0.02,0.05",
        "--max-errors",
        "0.05,0.2",
        "--threads",
        "2",
    ]
    .iter()
    .chain(&TINY)
    .chain(extra)
    {
        v.push((*a).to_string());
    }
    v
}

#[test]
fn bench_tiny_scene_writes_every_output_and_reuses_the_reference() {
    let dir = TempDir::new("bench-run");
    let scene = dir.write("slab.toml", &scene_text("slab"));
    let out = dir.join("results");
    let run = run_tricut(bench_args(&scene, &out, &[]));
    assert!(run.status.success(), "{}", stderr_of(&run));
    let err = stderr_of(&run);
    assert!(err.contains("rendering the exact reference"), "{err}");

    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    // Header, the reference, two triplet settings and two for each Jensen–Buhler variant.
    assert_eq!(lines.len(), 8, "{csv}");
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let methods: Vec<&str> = lines[1..]
        .iter()
        .map(|l| l.split(',').nth(col("method")).unwrap())
        .collect();
    assert_eq!(
        methods,
        [
            "reference",
            "triplet",
            "triplet",
            "jensen-buhler",
            "jensen-buhler",
            "jensen-buhler-exact",
            "jensen-buhler-exact"
        ]
    );
    for l in &lines[1..] {
        let cells: Vec<&str> = l.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{l}");
        assert_eq!(cells[col("threads")], "2");
        assert_eq!(cells[col("version")], env!("CARGO_PKG_VERSION"));
        assert!(
            cells[col("date")].ends_with('Z') && cells[col("date")].len() == 20,
            "{l}"
        );
        assert!(!cells[col("commit")].is_empty());
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let rows = json["scenes"][0]["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 7);
    // The light-cut variant's rows record its stage; the exact one's the gather.
    for (r, stage) in [(&rows[3], "lightcut"), (&rows[5], "gather")] {
        let stages = r["stages"].as_array().unwrap();
        assert!(stages.iter().any(|s| s["name"] == stage), "{stages:?}");
    }
    // The triplet rows carry their stats and a calibration figure in [0, 1].
    for r in &rows[1..3] {
        assert!(r["samples"].as_u64().unwrap() > 0);
        let w = r["within_own"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&w));
        assert!(r["deterministic"].as_bool().unwrap());
        let stages = r["stages"].as_array().unwrap();
        assert!(stages.iter().any(|s| s["name"] == "estimate"), "{stages:?}");
    }
    for svg in ["time_vs_relmse.svg", "calibration.svg"] {
        let text = std::fs::read_to_string(out.join(svg)).unwrap();
        assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "{svg}");
    }
    let report = std::fs::read_to_string(out.join("BENCHMARKS.md")).unwrap();
    for part in [
        "## How to reproduce",
        "tricut bench",
        "--epsilons 0.02,0.05",
        "](time_vs_relmse.svg)",
        "](calibration.svg)",
        "## Calibration",
        "| slab | 0.02 | 0.95 |",
        "| slab | 0.05 | 0.95 |",
        "## Speed ratios",
        "both measured in this run",
    ] {
        assert!(report.contains(part), "missing {part:?} in:\n{report}");
    }
    // The calibration table reads the run's --epsilons, not a fixed set.
    assert!(!report.contains("| slab | 0.01 |"), "{report}");
    let key = json["scenes"][0]["key"].as_str().unwrap();
    let cached = out.join("cache").join(format!("{key}.exr"));
    let mtime = std::fs::metadata(&cached).unwrap().modified().unwrap();

    // The second run reuses the reference: it says so and leaves the cache file alone.
    let again = run_tricut(bench_args(&scene, &out, &[]));
    assert!(again.status.success(), "{}", stderr_of(&again));
    let err = stderr_of(&again);
    assert!(
        err.contains("reused from the cache") && !err.contains("rendering the exact"),
        "{err}"
    );
    assert_eq!(std::fs::metadata(&cached).unwrap().modified().unwrap(), mtime);
    // The first run's rows are kept, byte for byte, and the second run's appended under the
    // same header with another run id.
    let csv2 = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(csv2.starts_with(&csv), "first run's rows lost:\n{csv2}");
    let lines2: Vec<&str> = csv2.lines().collect();
    // Rows of one run: the reference, the triplet's ε and both jensen-buhler variants' max_error.
    let per_run = csv.lines().count() - 1;
    assert_eq!(lines2.len(), 1 + 2 * per_run, "{csv2}");
    let second = 1 + per_run;
    let cell = |l: &str, name: &str| l.split(',').nth(col(name)).unwrap().to_string();
    assert_ne!(cell(lines2[1], "run_id"), cell(lines2[second], "run_id"));
    assert_eq!(cell(lines2[1], "reference_cached"), "false");
    assert_eq!(cell(lines2[second], "reference_cached"), "true");
    // Same reference, same deterministic renders: the same errors.
    let relmse = |ls: &[&str]| -> Vec<String> { ls.iter().map(|l| cell(l, "relmse")).collect() };
    assert_eq!(relmse(&lines2[1..second]), relmse(&lines2[second..]));
    let runs: Vec<_> = std::fs::read_dir(out.join("runs")).unwrap().collect();
    assert_eq!(runs.len(), 2, "one JSON per run");
    // A reference time from the cache is not from this run: its ratio says so.
    let report2 = std::fs::read_to_string(out.join("BENCHMARKS.md")).unwrap();
    assert!(report2.contains("not from one run"), "{report2}");
}

#[test]
fn bench_report_elsewhere_links_the_plots_relative_to_itself() {
    let dir = TempDir::new("bench-report");
    let scene = dir.write("slab.toml", &scene_text("slab"));
    let out = dir.join("out");
    std::fs::create_dir_all(dir.join("docs/bench")).unwrap();
    let report = dir.join("docs/bench/REPORT.md");
    let report_s = report.display().to_string();
    let run = run_tricut(bench_args(&scene, &out, &["--report", &report_s]));
    assert!(run.status.success(), "{}", stderr_of(&run));
    let text = std::fs::read_to_string(&report).unwrap();
    assert!(text.contains("](../../out/time_vs_relmse.svg)"), "{text}");
    assert!(!out.join("BENCHMARKS.md").exists());
}

#[test]
fn bench_refuses_results_csv_of_another_layout_before_rendering() {
    let dir = TempDir::new("bench-layout");
    let scene = dir.write("slab.toml", &scene_text("slab"));
    let out = dir.join("out");
    let old = "date,machine,scene\n2026-01-01T00:00:00Z,x,slab.toml\n";
    dir.write("out/results.csv", old);
    let run = run_tricut(bench_args(&scene, &out, &[]));
    assert_eq!(run.status.code(), Some(1), "{}", stderr_of(&run));
    assert!(stderr_of(&run).contains("results.csv: header"), "{}", stderr_of(&run));
    assert_eq!(std::fs::read_to_string(out.join("results.csv")).unwrap(), old);
    assert!(!out.join("cache").exists(), "rendered before refusing");
}

#[test]
fn bench_bad_options_fail_before_any_output() {
    let dir = TempDir::new("bench-bad");
    let scene = dir.write("slab.toml", &scene_text("slab"));
    let out = dir.join("never");
    for extra in [
        &["--reps", "0"][..],
        &["--method", "triplet"],
        &["--epsilons", "0.02,-1"],
        &["--max-errors", "0"],
        &["--report", "/nonexistent-dir-of-tricut/r.md"],
    ] {
        let mut args: Vec<String> = vec!["bench".into(), scene.display().to_string(), "--out".into()];
        args.push(out.display().to_string());
        args.extend(TINY.iter().chain(extra).map(|s| (*s).to_string()));
        let run = run_tricut(&args);
        assert_ne!(run.status.code(), Some(0), "{extra:?}");
        assert!(!stderr_of(&run).is_empty());
        assert!(!out.exists(), "{extra:?} created output");
    }
}
