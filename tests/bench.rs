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

/// [`common::bench_args`] with two values per sweep at the [`TINY`] size, then `extra`.
fn bench_args(scene: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let rest: Vec<&str> = TINY.iter().chain(extra).copied().collect();
    common::bench_args(scene, out, ("0.02,0.05", "0.05,0.2"), &rest)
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
        // The pixels' own intervals, checked against the reference.
        let own = &r["own_interval"];
        assert!(own["pixels"].as_u64().unwrap() > 0, "{own}");
        assert!((0.0..=1.0).contains(&own["within"].as_f64().unwrap()), "{own}");
        assert!(own["rms_ratio"].as_f64().unwrap() > 0.0, "{own}");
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
        "| own interval | error/σ̂ (rms) |",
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

/// The header and first row of `docs/bench/results.csv` as committed before run ids and the
/// per-pixel columns: the layout the first migration has to carry over.
const OLD_LAYOUT: &str = "date,machine,cores,commit,threads,version,scene,key,alpha,width,height,spp,method,\
knob_name,knob,reps,time_median_s,time_min_s,time_max_s,relmse,rmse,within_own_epsilon,within_0.01,within_0.02,\
within_0.05,max_rel_error,bias_rel,bias_abs,lit_pixels,shadow_rays,samples,triplets,mean_cut,deterministic,\
reference_cached\n2026-12-14T07:29:39Z,Intel(R) Xeon(R) Processor,2,2b62850,2,0.1.0,scenes/bench/bunny-marble-area.toml,\
22aa5af034a7900d,0.95,40,40,2,triplet,epsilon,0.01,1,1.5,1.5,1.5,2e-5,0.001,0.97,0.97,0.99,1,0.02,0,0,977,7216922,\
123,45,6.7,true,\n";

/// The one file of `dir` whose name starts with `prefix`.
fn only_file_starting(dir: &Path, prefix: &str) -> PathBuf {
    let found: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with(prefix))
        .collect();
    assert_eq!(found.len(), 1, "{found:?}");
    found[0].clone()
}

#[test]
fn bench_older_results_csv_is_kept_aside_and_its_rows_migrated() {
    let dir = TempDir::new("bench-layout");
    let scene = dir.write("slab.toml", &scene_text("slab"));
    let out = dir.join("out");
    dir.write("out/results.csv", OLD_LAYOUT);
    let run = run_tricut(bench_args(&scene, &out, &[]));
    assert!(run.status.success(), "{}", stderr_of(&run));
    let err = stderr_of(&run);
    assert!(
        err.contains("older column layout") && err.contains("results-before-"),
        "{err}"
    );
    // The old file is kept byte for byte under a name of this run.
    let aside = only_file_starting(&out, "results-before-");
    assert_eq!(std::fs::read_to_string(&aside).unwrap(), OLD_LAYOUT);
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], tricut::eval::report::CSV_HEADER);
    // The migrated row, then this run's seven.
    assert_eq!(lines.len(), 1 + 1 + 7, "{csv}");
    let header: Vec<&str> = lines[0].split(',').collect();
    let cell = |l: &str, name: &str| {
        let i = header.iter().position(|h| *h == name).unwrap();
        l.split(',').nth(i).unwrap().to_string()
    };
    let old = lines[1];
    assert_eq!(old.split(',').count(), header.len(), "{old}");
    assert_eq!(cell(old, "scene"), "scenes/bench/bunny-marble-area.toml");
    assert_eq!(cell(old, "samples"), "123");
    assert_eq!(cell(old, "within"), "0.01=0.97;0.02=0.99;0.05=1");
    // Columns the old layout lacked were not measured: empty, not made up.
    for name in ["run_id", "cpu_median_s", "time_per_pixel_us", "core_us_per_sample"] {
        assert_eq!(cell(old, name), "", "{name}");
    }
    assert!(!cell(lines[2], "run_id").is_empty());

    // A layout whose columns cannot all be carried over: kept aside, its rows not mixed in.
    let dir2 = TempDir::new("bench-layout-unknown");
    let scene2 = dir2.write("slab.toml", &scene_text("slab"));
    let out2 = dir2.join("out");
    let odd = "date,machine,scene,colour\n2026-01-01T00:00:00Z,x,slab.toml,blue\n";
    dir2.write("out/results.csv", odd);
    let run = run_tricut(bench_args(&scene2, &out2, &[]));
    assert!(run.status.success(), "{}", stderr_of(&run));
    assert!(
        stderr_of(&run).contains("cannot be carried over"),
        "{}",
        stderr_of(&run)
    );
    assert_eq!(
        std::fs::read_to_string(only_file_starting(&out2, "results-before-")).unwrap(),
        odd
    );
    let csv2 = std::fs::read_to_string(out2.join("results.csv")).unwrap();
    assert_eq!(csv2.lines().count(), 1 + 7, "{csv2}");
}

#[test]
fn committed_docs_bench_results_csv_migrates_without_loss() {
    // `tricut bench --out docs/bench` must be able to carry the committed file over.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/bench/results.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let rows = tricut::eval::report::migrate_csv(&text).expect("every column has a place");
    let before = tricut::eval::report::parse_csv(&text).unwrap().len() - 1;
    assert_eq!(rows.lines().count(), before);
    let width = tricut::eval::report::CSV_HEADER.split(',').count();
    for r in tricut::eval::report::parse_csv(&rows).unwrap() {
        assert_eq!(r.len(), width, "{r:?}");
    }
}

#[test]
fn bench_sweeps_the_light_cut_error_and_reads_jb_on_its_fastest_curve() {
    // jensen-buhler's light-cut variant has two knobs; the bench runs every max_error at every
    // light-cut error, the exact variant (no light cuts) once per max_error, and the report
    // compares the triplet against the fastest curve through all of them.
    let dir = TempDir::new("bench-lightcut");
    // The bunny, not the slab: the slab has one VPL, whose light cut is exact at any error.
    let scene = common::scene_path("bunny");
    let out = dir.join("out");
    let extra: Vec<&str> = TINY
        .iter()
        .chain(&["--lightcut-errors", "0.1,0.01", "--vpls", "256"])
        .copied()
        .collect();
    let run = run_tricut(common::bench_args(&scene, &out, ("0.05", "0.05,0.2"), &extra));
    assert!(run.status.success(), "{}", stderr_of(&run));
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    let settings = columns3(&lines, ["method", "knob", "lightcut_error"]);
    let s = |m: &str, k: &str, l: &str| (m.to_string(), k.to_string(), l.to_string());
    assert_eq!(
        settings,
        [
            s("reference", "", ""),
            s("triplet", "0.05", ""),
            s("jensen-buhler", "0.05", "0.1"),
            s("jensen-buhler", "0.2", "0.1"),
            s("jensen-buhler", "0.05", "0.01"),
            s("jensen-buhler", "0.2", "0.01"),
            s("jensen-buhler-exact", "0.05", ""),
            s("jensen-buhler-exact", "0.2", ""),
        ]
    );
    // A finer light cut is a different render: it traces more rays and its error differs.
    let (relmse, rays) = (column(&lines, "relmse"), column(&lines, "shadow_rays"));
    assert_ne!(relmse[2], relmse[4], "{csv}");
    assert!(num(&rays[4]) > num(&rays[2]), "{csv}");
    let report = std::fs::read_to_string(out.join("BENCHMARKS.md")).unwrap();
    assert!(report.contains("Jensen–Buhler's fastest curve"), "{report}");
    assert!(report.contains("max_error = 0.05, lightcut_error = 0.01"), "{report}");
    // The command that reproduces the run spells the sweep out.
    assert!(report.contains("--lightcut-errors 0.1,0.01"), "{report}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let rows = json["scenes"][0]["rows"].as_array().unwrap();
    assert_eq!(rows[4]["lightcut_error"].as_f64(), Some(0.01));
    assert!(rows[6]["lightcut_error"].is_null());
}

/// The cells of column `name` in the CSV lines (header first).
fn column(lines: &[&str], name: &str) -> Vec<String> {
    let header: Vec<&str> = lines[0].split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines[1..]
        .iter()
        .map(|l| l.split(',').nth(i).unwrap().to_string())
        .collect()
}

/// The cells of three columns, row by row.
fn columns3(lines: &[&str], [a, b, c]: [&str; 3]) -> Vec<(String, String, String)> {
    column(lines, a)
        .into_iter()
        .zip(column(lines, b))
        .zip(column(lines, c))
        .map(|((x, y), z)| (x, y, z))
        .collect()
}

fn num(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("not a number: {s:?}"))
}

#[test]
fn bench_sizes_plot_draws_each_light_cut_error_as_its_own_line() {
    // With two light-cut errors at one max_error, the time-vs-pixels plot has a line (and a
    // legend entry) for each, not one line zigzagging between them.
    let dir = TempDir::new("bench-sizes-lightcut");
    let out = dir.join("out");
    let extra = [
        "--irradiance-points",
        "2048",
        "--vpls",
        "64",
        "--sizes",
        "6,8",
        "--lightcut-errors",
        "0.1,0.01",
    ];
    let run = run_tricut(common::bench_args(
        &common::scene_path("bunny"),
        &out,
        ("0.1", "0.2"),
        &extra,
    ));
    assert!(run.status.success(), "{}", stderr_of(&run));
    let svg = std::fs::read_to_string(out.join("time_vs_pixels.svg")).unwrap();
    for label in [
        "jensen-buhler 0.2 · lc 0.1",
        "jensen-buhler 0.2 · lc 0.01",
        "jensen-buhler-exact 0.2",
    ] {
        assert!(svg.contains(label), "no legend entry {label:?}");
    }
    // The exact variant has no light cuts: one line, with no light-cut error in its label.
    assert!(!svg.contains("jensen-buhler-exact 0.2 · lc"));
}

#[test]
fn bench_sizes_sweep_renders_each_size_with_per_pixel_columns() {
    let dir = TempDir::new("bench-sizes");
    // 32×16: the sweep keeps the aspect, longer side = the size.
    let text = scene_text("slab").replace("height = 32", "height = 16");
    let scene = dir.write("slab.toml", &text);
    let out = dir.join("out");
    let args = common::bench_args(
        &scene,
        &out,
        ("0.05", "0.2"),
        &["--irradiance-points", "2048", "--sizes", "6,12"],
    );
    let run = run_tricut(&args);
    assert!(run.status.success(), "{}", stderr_of(&run));
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    // Per size: the reference, one triplet ε and one max_error per jensen-buhler variant.
    assert_eq!(lines.len(), 1 + 2 * 4, "{csv}");
    let sizes = columns3(&lines, ["sweep_size", "width", "height"]);
    assert!(
        sizes[..4].iter().all(|s| *s == ("6".into(), "6".into(), "3".into())),
        "{sizes:?}"
    );
    assert!(
        sizes[4..].iter().all(|s| *s == ("12".into(), "12".into(), "6".into())),
        "{sizes:?}"
    );
    let method = column(&lines, "method");
    let pixels = column(&lines, "pixels");
    let time = column(&lines, "time_median_s");
    let per_pixel = column(&lines, "time_per_pixel_us");
    let spp = column(&lines, "samples_per_pixel");
    let samples = column(&lines, "samples");
    let cpu = column(&lines, "cpu_median_s");
    let core = column(&lines, "core_us_per_sample");
    let rays = column(&lines, "shadow_rays");
    let rays_pp = column(&lines, "shadow_rays_per_pixel");
    let mut cpu_total = 0.0;
    for k in 0..method.len() {
        let px = num(&pixels[k]);
        assert_eq!(px, num(&sizes[k].1) * num(&sizes[k].2));
        // Each derived cell is one division of two printed cells: equal to f64 rounding (the
        // printed values round-trip exactly; 1e-12 allows the one division's rounding).
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-300);
        assert!(close(num(&per_pixel[k]), num(&time[k]) * 1e6 / px), "row {k}");
        assert!(close(num(&rays_pp[k]), num(&rays[k]) / px), "row {k}");
        let c = num(&cpu[k]);
        assert!(c.is_finite() && c >= 0.0, "row {k}: cpu {c}");
        cpu_total += c;
        if method[k] == "reference" {
            assert!(
                samples[k].is_empty() && spp[k].is_empty() && core[k].is_empty(),
                "row {k}"
            );
        } else {
            let n = num(&samples[k]);
            assert!(n > 0.0, "row {k}: {} has no samples", method[k]);
            assert!(close(num(&spp[k]), n / px), "row {k}");
            assert!(close(num(&core[k]), c * 1e6 / n), "row {k}");
        }
    }
    // Eight renders of a few milliseconds each: together they used some CPU time.
    assert!(cpu_total > 0.0, "no CPU time measured");
    let svg = std::fs::read_to_string(out.join("time_vs_pixels.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    for label in [
        "Time per pixel against pixel count",
        "slab: triplet ε 0.05",
        "slab: jensen-buhler-exact 0.2",
    ] {
        assert!(svg.contains(label), "missing {label:?}");
    }
    let report = std::fs::read_to_string(out.join("BENCHMARKS.md")).unwrap();
    assert!(
        report.contains("](time_vs_pixels.svg)") && report.contains("--sizes 6,12"),
        "{report}"
    );
}

#[test]
fn bench_discretisation_measures_the_reference_against_denser_and_other_seeds() {
    let dir = TempDir::new("bench-disc");
    let scene = dir.write("slab.toml", &scene_text("slab"));
    // The paper-scale scene's dense reference gets 4× the points, not 8× (by its name).
    let paper = dir.write("bunny-skimmilk-paper.toml", &scene_text("slab"));
    let out = dir.join("out");
    let mut args = bench_args(&scene, &out, &["--discretisation", "--discretisation-seeds", "1"]);
    args.insert(2, paper.display().to_string());
    let run = run_tricut(&args);
    assert!(run.status.success(), "{}", stderr_of(&run));
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 2 * 7, "{csv}");
    let dense = column(&lines, "ref_dense_points");
    assert!(dense[..7].iter().all(|d| d == "16384"), "{dense:?}");
    assert!(dense[7..].iter().all(|d| d == "8192"), "{dense:?}");
    let vs_dense = column(&lines, "ref_vs_dense_relmse");
    let spread = column(&lines, "ref_seed_spread_relmse");
    let seeds = column(&lines, "ref_seeds");
    for k in 0..vs_dense.len() {
        // Other points and other seeds give another image: a reference's error is not 0.
        assert!(num(&vs_dense[k]) > 0.0 && num(&spread[k]) > 0.0, "row {k}");
        assert_eq!(seeds[k], "1");
        // One figure per scene, repeated on each of its rows.
        assert_eq!(vs_dense[k], vs_dense[k / 7 * 7]);
    }
    let within = column(&lines, "ref_vs_dense_within");
    assert!(
        within[0].starts_with("0.02=") && within[0].contains(";0.05="),
        "{}",
        within[0]
    );
    let report = std::fs::read_to_string(out.join("BENCHMARKS.md")).unwrap();
    assert!(report.contains("How far the reference is from the picture"), "{report}");
    assert!(report.contains("| reference | 8× points |") && report.contains("| reference | 4× points |"));

    // Cached like the reference: the second run renders no reference at all.
    let again = run_tricut(&args);
    assert!(again.status.success(), "{}", stderr_of(&again));
    let err = stderr_of(&again);
    assert!(!err.contains("rendering the exact reference"), "{err}");
    let csv2 = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines2: Vec<&str> = csv2.lines().collect();
    let mut second = vec![lines2[0]];
    second.extend(&lines2[15..]);
    assert_eq!(column(&second, "ref_vs_dense_relmse"), vs_dense);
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
        &["--lightcut-errors", "0"],
        &["--lightcut-errors", "0.02,1"],
        &["--report", "/nonexistent-dir-of-tricut/r.md"],
        &["--sizes", "0,8"],
        &["--sizes", "8,8"],
        &["--sizes", "8"],
        &["--html", "/nonexistent-dir-of-tricut/r.html"],
        &["--discretisation", "--discretisation-seeds", "0"],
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
