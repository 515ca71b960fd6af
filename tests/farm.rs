//! The farm commands (docs/farm.md): windows rendered apart and merged equal one render bit for
//! bit; merge refuses parts that do not belong together; a prepared file that does not fit is
//! refused; plan's windows tile the image; the Slurm scripts, run by hand as the array's tasks.

mod common;

use std::path::{Path, PathBuf};

use common::{SMALL_ARGS, TempDir, run_tricut, scene_path, stderr_of, stdout_of};
use tricut::output::exr::{Aov, HeaderValue, read_exr, read_exr_with_header, write_exr_with_header};
use tricut::tables::film::Window;

/// The small settings with `method` instead of the reference.
fn args(method: &str) -> Vec<String> {
    let mut a: Vec<String> = SMALL_ARGS.iter().map(|s| (*s).to_string()).collect();
    let k = a.iter().position(|s| s == "--method").unwrap();
    a[k + 1] = method.to_string();
    a
}

fn render(scene: &Path, extra: &[String], out: &Path, more: &[&str]) {
    let mut a: Vec<String> = vec!["render".into(), scene.display().to_string()];
    a.extend(extra.iter().cloned());
    a.extend(["-q".into(), "-o".into(), out.display().to_string()]);
    a.extend(more.iter().map(|s| (*s).to_string()));
    let o = run_tricut(&a);
    assert!(o.status.success(), "tricut {a:?}: {}", stderr_of(&o));
}

fn crop(w: &Window) -> String {
    format!("{},{},{},{}", w.x0, w.y0, w.x1, w.y1)
}

/// Every bit of the beauty and of every layer of two EXRs.
fn assert_same_pixels(a: &Path, b: &Path) {
    let (x, y) = (read_exr(a).unwrap(), read_exr(b).unwrap());
    assert_eq!((x.width, x.height), (y.width, y.height));
    let bits = |v: &[[f32; 3]]| v.iter().map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
    let diff = bits(&x.rgb).iter().zip(bits(&y.rgb)).filter(|(p, q)| **p != *q).count();
    assert_eq!(diff, 0, "{} and {}: {diff} pixels differ", a.display(), b.display());
    let names = |i: &tricut::output::exr::ExrImage| i.channels.iter().map(|c| c.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&x), names(&y));
    for ((n, u), (_, v)) in x.channels.iter().zip(&y.channels) {
        let same = u.iter().zip(v).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same, "layer {n} differs between {} and {}", a.display(), b.display());
    }
}

/// Windows of the 24×24 image of uneven sizes: 2, 4 and 7 of them, tiling it.
fn window_sets() -> Vec<Vec<Window>> {
    let w = |x0, y0, x1, y1| Window { x0, y0, x1, y1 };
    vec![
        vec![w(0, 0, 24, 9), w(0, 9, 24, 24)],
        vec![w(0, 0, 5, 17), w(5, 0, 24, 17), w(0, 17, 13, 24), w(13, 17, 24, 24)],
        vec![
            w(0, 0, 24, 1),
            w(0, 1, 3, 20),
            w(3, 1, 11, 20),
            w(11, 1, 24, 6),
            w(11, 6, 24, 20),
            w(0, 20, 23, 24),
            w(23, 20, 24, 24),
        ],
    ]
}

/// Renders `scene` whole and as each window set (every other window with `--prepared`, the
/// others computing the tables themselves, at other thread counts), merges, and checks the bits.
fn merged_equals_one_render(method: &str) {
    let dir = TempDir::new(&format!("farm-merge-{method}"));
    let scene = scene_path("cornell");
    let a = args(method);
    let full = dir.join("full.exr");
    render(&scene, &a, &full, &["--threads", "2"]);
    let prep = dir.join("prep.bin");
    let mut p: Vec<String> = vec!["prepare".into(), scene.display().to_string()];
    p.extend(a.iter().cloned());
    p.extend(["-q".into(), "-o".into(), prep.display().to_string()]);
    let o = run_tricut(&p);
    assert!(o.status.success(), "{}", stderr_of(&o));
    for set in window_sets() {
        let mut parts = Vec::new();
        for (k, w) in set.iter().enumerate() {
            let part = dir.join(&format!("w{}-{k}.exr", set.len()));
            let c = crop(w);
            let prep_s = prep.display().to_string();
            let mut more = vec!["--crop", &c, "--threads", "1"];
            if k % 2 == 0 {
                more.extend(["--prepared", &prep_s]);
            }
            render(&scene, &a, &part, &more);
            parts.push(part.display().to_string());
        }
        let merged = dir.join(&format!("merged-{}.exr", set.len()));
        let mut m = vec!["merge".to_string(), "-o".into(), merged.display().to_string()];
        m.extend(parts);
        let o = run_tricut(&m);
        assert!(o.status.success(), "{}", stderr_of(&o));
        assert_same_pixels(&merged, &full);
    }
}

#[test]
fn merge_of_2_4_7_uneven_windows_triplet_equals_one_render_bit_for_bit() {
    merged_equals_one_render("triplet");
}

#[test]
fn merge_of_2_4_7_uneven_windows_reference_equals_one_render_bit_for_bit() {
    merged_equals_one_render("reference");
}

/// Renders two windows of `scene` (with `extra` for the second) and merges them; returns the
/// merge's output.
fn merge_two(dir: &TempDir, first: (&str, Window, &[&str]), second: (&str, Window, &[&str])) -> std::process::Output {
    let a = args("reference");
    let mut parts = Vec::new();
    for (k, (scene, w, extra)) in [first, second].into_iter().enumerate() {
        let part = dir.join(&format!("part{k}.exr"));
        let c = crop(&w);
        let mut more = vec!["--crop", c.as_str()];
        more.extend_from_slice(extra);
        render(&scene_path(scene), &a, &part, &more);
        parts.push(part);
    }
    let merged = dir.join("merged.exr");
    let o = run_tricut([
        "merge".as_ref(),
        "-o".as_ref(),
        merged.as_os_str(),
        parts[0].as_os_str(),
        parts[1].as_os_str(),
    ]);
    assert!(
        !merged.exists() || o.status.success(),
        "a refused merge left its output"
    );
    o
}

const TOP: Window = Window {
    x0: 0,
    y0: 0,
    x1: 24,
    y1: 12,
};
const BOTTOM: Window = Window {
    x0: 0,
    y0: 12,
    x1: 24,
    y1: 24,
};

#[test]
fn merge_overlapping_windows_is_refused_naming_both_parts() {
    let dir = TempDir::new("farm-overlap");
    let lower = Window { y0: 10, ..BOTTOM };
    let o = merge_two(&dir, ("cornell", TOP, &[]), ("cornell", lower, &[]));
    let e = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("overlaps") && e.contains("part0.exr") && e.contains("part1.exr"),
        "{e}"
    );
    assert!(e.contains("0,10,24,12"), "the message names the overlap: {e}");
}

#[test]
fn merge_with_a_hole_is_refused_and_allow_holes_marks_it_in_a_layer() {
    let dir = TempDir::new("farm-hole");
    let lower = Window { y0: 14, ..BOTTOM };
    let o = merge_two(&dir, ("cornell", TOP, &[]), ("cornell", lower, &[]));
    let e = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("48 of 576 pixels uncovered") && e.contains("(0, 12)"), "{e}");
    assert!(e.contains("part0.exr") && e.contains("part1.exr"), "{e}");
    let merged = dir.join("merged.exr");
    let o = run_tricut([
        "merge".as_ref(),
        "--allow-holes".as_ref(),
        "-o".as_ref(),
        merged.as_os_str(),
        dir.join("part0.exr").as_os_str(),
        dir.join("part1.exr").as_os_str(),
    ]);
    assert!(o.status.success(), "{}", stderr_of(&o));
    let img = read_exr(&merged).unwrap();
    let hole = &img.channels.iter().find(|c| c.0 == "hole").expect("a hole layer").1;
    for (p, v) in hole.iter().enumerate() {
        let y = p / 24;
        assert_eq!(*v, if (12..14).contains(&y) { 1.0 } else { 0.0 }, "pixel {p}");
        if *v == 1.0 {
            assert_eq!(img.rgb[p], [0.0; 3], "a hole's beauty is 0");
        }
    }
}

#[test]
fn merge_parts_of_different_scenes_are_refused() {
    let dir = TempDir::new("farm-scenes");
    let o = merge_two(&dir, ("cornell", TOP, &[]), ("bunny", BOTTOM, &[]));
    let e = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("tricut.sceneHash") && e.contains("different scenes") && e.contains("part0.exr"),
        "{e}"
    );
}

#[test]
fn merge_parts_of_different_settings_are_refused_naming_the_setting() {
    let dir = TempDir::new("farm-settings");
    let o = merge_two(&dir, ("cornell", TOP, &[]), ("cornell", BOTTOM, &["--seed", "7"]));
    let e = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("different settings") && e.contains("tricut.seed"), "{e}");
}

#[test]
fn merge_parts_of_different_commits_are_refused() {
    let dir = TempDir::new("farm-commit");
    let o = merge_two(&dir, ("cornell", TOP, &[]), ("cornell", BOTTOM, &[]));
    assert!(o.status.success(), "{}", stderr_of(&o));
    // The second part as another build of tricut would have written it.
    let part = dir.join("part1.exr");
    let (img, mut header) = read_exr_with_header(&part).unwrap();
    for (n, v) in &mut header {
        if n == "tricut.commit" {
            *v = HeaderValue::Text("0123456789ab".into());
        }
    }
    let aovs: Vec<Aov> = img.channels.iter().map(|(n, v)| Aov { name: n, values: v }).collect();
    write_exr_with_header(&part, img.width, img.height, &img.rgb, &aovs, &header).unwrap();
    let merged = dir.join("again.exr");
    let o = run_tricut([
        "merge".as_ref(),
        "-o".as_ref(),
        merged.as_os_str(),
        dir.join("part0.exr").as_os_str(),
        part.as_os_str(),
    ]);
    let e = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("tricut.commit") && e.contains("0123456789ab") && e.contains("different tricut commits"),
        "{e}"
    );
    assert!(!merged.exists());
}

#[test]
fn merge_stats_add_shadow_rays_and_stage_times_and_keep_frame_counts() {
    let dir = TempDir::new("farm-stats");
    let scene = scene_path("cornell");
    let a = args("reference");
    let mut parts = Vec::new();
    let mut stats = Vec::new();
    for (k, w) in [TOP, BOTTOM].iter().enumerate() {
        let (p, s) = (dir.join(&format!("p{k}.exr")), dir.join(&format!("p{k}.json")));
        render(
            &scene,
            &a,
            &p,
            &["--crop", &crop(w), "--stats", &s.display().to_string()],
        );
        parts.push(p);
        stats.push(s);
    }
    let (out, out_stats) = (dir.join("m.exr"), dir.join("m.json"));
    let o = run_tricut([
        "merge".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
        "--stats".as_ref(),
        out_stats.as_os_str(),
        parts[0].as_os_str(),
        parts[1].as_os_str(),
        stats[0].as_os_str(),
        stats[1].as_os_str(),
    ]);
    assert!(o.status.success(), "{}", stderr_of(&o));
    let read =
        |p: &PathBuf| -> serde_json::Value { serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap() };
    let (s0, s1, m) = (read(&stats[0]), read(&stats[1]), read(&out_stats));
    let rays = |v: &serde_json::Value| v["counts"]["shadow_rays"].as_u64().unwrap();
    assert_eq!(rays(&m), rays(&s0) + rays(&s1));
    assert_eq!(
        m["counts"]["vpls"], s0["counts"]["vpls"],
        "a frame-wide count is kept, not doubled"
    );
    let stage = |v: &serde_json::Value, name: &str| {
        v["stages"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["name"] == name)
            .unwrap()["seconds"]
            .as_f64()
            .unwrap()
    };
    // Seconds add exactly up to the rounding of one f64 addition (relative 1e-15).
    let sum = stage(&s0, "reference") + stage(&s1, "reference");
    assert!((stage(&m, "reference") - sum).abs() <= 1e-15 * sum, "{m}");
    let secs = s0["seconds"].as_f64().unwrap() + s1["seconds"].as_f64().unwrap();
    assert!((m["seconds"].as_f64().unwrap() - secs).abs() <= 1e-15 * secs);
}

// --- The prepared file ---------------------------------------------------------------------

/// A prepared file of cornell with the small settings, in `dir`.
fn prepared(dir: &TempDir, scene: &str) -> PathBuf {
    let prep = dir.join(&format!("{scene}.bin"));
    let mut p: Vec<String> = vec!["prepare".into(), scene_path(scene).display().to_string()];
    p.extend(args("reference"));
    p.extend(["-q".into(), "-o".into(), prep.display().to_string()]);
    let o = run_tricut(&p);
    assert!(o.status.success(), "{}", stderr_of(&o));
    prep
}

/// Renders cornell with `prep` and returns the refusal's message (the render must fail with
/// exit 1 and write nothing).
fn refused(dir: &TempDir, prep: &Path, extra: &[&str]) -> String {
    refused_by(dir, prep, "reference", extra)
}

fn refused_by(dir: &TempDir, prep: &Path, method: &str, extra: &[&str]) -> String {
    let out = dir.join("refused.exr");
    let mut a: Vec<String> = vec!["render".into(), scene_path("cornell").display().to_string()];
    a.extend(args(method));
    a.extend(extra.iter().map(|s| (*s).to_string()));
    a.extend([
        "-q".into(),
        "--prepared".into(),
        prep.display().to_string(),
        "-o".into(),
        out.display().to_string(),
    ]);
    let o = run_tricut(&a);
    let e = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(
        e.contains(&prep.display().to_string()),
        "the message names the file: {e}"
    );
    assert!(!out.exists());
    e
}

#[test]
fn prepared_file_truncated_is_refused_at_every_length() {
    let dir = TempDir::new("farm-prep-truncated");
    let prep = prepared(&dir, "cornell");
    let bytes = std::fs::read(&prep).unwrap();
    let cut = dir.join("cut.bin");
    // The header, a row boundary, mid-row and one byte short of the whole file.
    for len in [0, 7, 60, 112, 112 + 44 * 3 + 5, bytes.len() - 1] {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        let e = refused(&dir, &cut, &[]);
        assert!(
            e.contains("truncated") || e.contains("not a tricut prepared file"),
            "length {len}: {e}"
        );
    }
}

#[test]
fn prepared_file_of_another_scene_is_refused() {
    let dir = TempDir::new("farm-prep-scene");
    let prep = prepared(&dir, "bunny");
    let e = refused(&dir, &prep, &[]);
    assert!(e.contains("scene hash") && e.contains("another scene"), "{e}");
}

#[test]
fn prepared_file_of_another_version_is_refused() {
    let dir = TempDir::new("farm-prep-version");
    let prep = prepared(&dir, "cornell");
    let mut bytes = std::fs::read(&prep).unwrap();
    let (ours, other) = (tricut::farm::prepare::VERSION, tricut::farm::prepare::VERSION + 1);
    bytes[8..12].copy_from_slice(&other.to_le_bytes());
    std::fs::write(&prep, &bytes).unwrap();
    let e = refused(&dir, &prep, &[]);
    assert!(
        e.contains(&format!("version: {other}")) && e.contains(&format!("reads version {ours}")),
        "{e}"
    );
}

#[test]
fn prepared_file_with_other_settings_or_damage_is_refused() {
    let dir = TempDir::new("farm-prep-settings");
    let prep = prepared(&dir, "cornell");
    let e = refused(&dir, &prep, &["--seed", "9"]);
    assert!(e.contains("settings") && e.contains("seed: 9"), "{e}");
    let mut bytes = std::fs::read(&prep).unwrap();
    let last = bytes.len() - 40;
    bytes[last] ^= 1;
    std::fs::write(&prep, &bytes).unwrap();
    let e = refused(&dir, &prep, &[]);
    assert!(e.contains("checksum"), "{e}");
}

#[test]
fn prepared_file_for_exact_irradiance_is_refused_by_lightcut_jensen_buhler() {
    let dir = TempDir::new("farm-prep-rule");
    let prep = prepared(&dir, "cornell");
    let e = refused_by(&dir, &prep, "jensen-buhler", &[]);
    assert!(e.contains("E_i") && e.contains("light cuts"), "{e}");
}

// --- plan ----------------------------------------------------------------------------------

fn assert_tiles(windows: &[Window], w: u32, h: u32) {
    let mut count = vec![0u32; (w * h) as usize];
    for win in windows {
        assert!(
            win.x0 < win.x1 && win.y0 < win.y1 && win.x1 <= w && win.y1 <= h,
            "{win:?}"
        );
        for y in win.y0..win.y1 {
            for x in win.x0..win.x1 {
                count[(y * w + x) as usize] += 1;
            }
        }
    }
    assert!(
        count.iter().all(|c| *c == 1),
        "windows {windows:?} do not tile {w}x{h} exactly"
    );
}

#[test]
fn plan_windows_tile_the_image_exactly() {
    for (scene, w, h) in [("cornell", 24, 24), ("bunny", 37, 13), ("slab", 5, 9)] {
        let world = common::load_shipped(
            scene,
            &tricut::scene::Overrides {
                width: Some(w),
                height: Some(h),
                ..common::small_overrides()
            },
        );
        for n in 1..=h.min(9) {
            let windows = tricut::farm::plan::windows(&world, n).unwrap();
            assert_eq!(windows.len(), n as usize);
            assert_tiles(&windows, w, h);
        }
        assert!(
            tricut::farm::plan::windows(&world, h + 1).is_err(),
            "more windows than rows"
        );
    }
    // The binary prints the same windows as lines.
    let mut a: Vec<String> = vec![
        "plan".into(),
        scene_path("cornell").display().to_string(),
        "--windows".into(),
        "5".into(),
    ];
    a.extend(args("reference"));
    let o = run_tricut(&a);
    assert!(o.status.success(), "{}", stderr_of(&o));
    let windows: Vec<Window> = stdout_of(&o)
        .lines()
        .map(|l| tricut::farm::parse_window(l).unwrap())
        .collect();
    assert_eq!(windows.len(), 5);
    assert_tiles(&windows, 24, 24);
}

#[test]
fn plan_split_balances_cost_not_area() {
    // Rows 0..8 cost 1 each, rows 8..10 cost 8 each: total 24, two windows of 12.
    let mut costs = vec![1.0; 8];
    costs.extend([8.0, 8.0]);
    let w = tricut::farm::plan::split_rows(&costs, 4, 2).unwrap();
    assert_eq!((w[0].y0, w[0].y1, w[1].y0, w[1].y1), (0, 9, 9, 10));
    // All rows free: split by rows; every window keeps at least one row.
    let w = tricut::farm::plan::split_rows(&[0.0; 7], 3, 3).unwrap();
    assert_eq!(w.iter().map(|w| w.y1 - w.y0).collect::<Vec<_>>(), [2, 3, 2]);
    let w = tricut::farm::plan::split_rows(&[0.0, 0.0, 0.0, 100.0], 3, 4).unwrap();
    assert_eq!(w.iter().map(|w| w.y1 - w.y0).collect::<Vec<_>>(), [1, 1, 1, 1]);
}

/// The scripts of `plan --slurm`, run by hand as Slurm would run them (the array's tasks one
/// after another with SLURM_ARRAY_TASK_ID set), merge into the single-process render. The real
/// Slurm run is `.ci/slurm-test.sh`.
#[test]
fn slurm_scripts_run_by_hand_merge_into_the_single_render() {
    let dir = TempDir::new("farm-slurm-hand");
    let scene = scene_path("cornell");
    let a = args("reference");
    let full = dir.join("full.exr");
    render(&scene, &a, &full, &[]);
    let jobs = dir.join("jobs");
    let mut p: Vec<String> = vec![
        "plan".into(),
        scene.display().to_string(),
        "--windows".into(),
        "4".into(),
    ];
    p.extend(a.iter().cloned());
    p.extend([
        "--slurm".into(),
        jobs.display().to_string(),
        "--tricut".into(),
        env!("CARGO_BIN_EXE_tricut").into(),
    ]);
    let o = run_tricut(&p);
    assert!(o.status.success(), "{}", stderr_of(&o));
    let bash = |script: &str, task: Option<u32>| {
        let mut c = std::process::Command::new("bash");
        c.arg(jobs.join(script));
        if let Some(t) = task {
            c.env("SLURM_ARRAY_TASK_ID", t.to_string());
        }
        let o = c.output().expect("run bash");
        assert!(
            o.status.success(),
            "{script} {task:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    bash("prepare.sbatch", None);
    for t in 0..4 {
        bash("render.sbatch", Some(t));
    }
    bash("merge.sbatch", None);
    assert_same_pixels(&jobs.join("cornell.exr"), &full);
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(jobs.join("cornell.json")).unwrap()).unwrap();
    assert_eq!(stats["parts"].as_array().unwrap().len(), 5, "prepare and four windows");
    // A task without a line of the plan fails clearly.
    let o = std::process::Command::new("bash")
        .arg(jobs.join("render.sbatch"))
        .env("SLURM_ARRAY_TASK_ID", "4")
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("task 4 has no line"));
}
