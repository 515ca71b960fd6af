//! Helpers shared by the integration tests: scratch directories, running the `tricut` binary,
//! the shipped scenes, and the small overrides that keep a render of one of them in the tens
//! of milliseconds.
//!
//! Each test crate uses a different subset of these.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicU64, Ordering};

use tricut::frame::{Frame, FrameOptions, render};
use tricut::scene::{Overrides, World, load_scene, load_scene_str};
use tricut::tables::film::Window;

/// The shipped scene names (`scenes/NAME.toml`).
pub const SHIPPED_SCENES: [&str; 3] = ["bunny", "slab", "cornell"];

/// A directory `tricut-it-NAME-PID-N` under [`std::env::temp_dir`], removed with its contents
/// when dropped (also when the test panics, so a failing test leaves nothing behind).
pub struct TempDir(PathBuf);

impl TempDir {
    #[must_use]
    pub fn new(name: &str) -> Self {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("tricut-it-{name}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create scratch directory");
        Self(dir)
    }

    #[must_use]
    pub fn path(&self) -> &Path {
        &self.0
    }

    /// `self.path().join(name)`.
    #[must_use]
    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// Writes `text` to `name` (creating parent directories) and returns its path.
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).expect("create parent directory");
        }
        std::fs::write(&p, text).expect("write scratch file");
        p
    }

    /// The names of the entries of the directory (not recursive, hidden files included), sorted.
    #[must_use]
    pub fn entries(&self) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(&self.0)
            .expect("list scratch directory")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// `scenes/NAME.toml` of the crate.
#[must_use]
pub fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(format!("{name}.toml"))
}

/// The text of a shipped scene.
#[must_use]
pub fn scene_text(name: &str) -> String {
    std::fs::read_to_string(scene_path(name)).expect("read shipped scene")
}

/// Small overrides (24×24, 1 spp, 64 VPLs, 2048 irradiance points, reference method): a shipped
/// scene renders in well under a second with them.
#[must_use]
pub fn small_overrides() -> Overrides {
    Overrides {
        width: Some(24),
        height: Some(24),
        spp: Some(1),
        vpls: Some(64),
        irradiance_points: Some(2048),
        method: Some("reference".into()),
        ..Overrides::default()
    }
}

/// The command-line form of [`small_overrides`].
pub const SMALL_ARGS: [&str; 12] = [
    "--width",
    "24",
    "--height",
    "24",
    "--spp",
    "1",
    "--vpls",
    "64",
    "--irradiance-points",
    "2048",
    "--method",
    "reference",
];

/// Loads a shipped scene with `overrides`.
#[must_use]
pub fn load_shipped(name: &str, overrides: &Overrides) -> World {
    load_scene(&scene_path(name), overrides).unwrap_or_else(|e| panic!("load {name}: {e}"))
}

/// Loads scene text as if it were the shipped scene `as_scene` (so its mesh paths resolve).
#[must_use]
pub fn load_text_as(text: &str, as_scene: &str, overrides: &Overrides) -> World {
    load_scene_str(text, &scene_path(as_scene), overrides).unwrap_or_else(|e| panic!("load text: {e}\n{text}"))
}

/// Renders through the library with invariant checks on.
#[must_use]
pub fn render_world(world: &World) -> Frame {
    render(
        world,
        &FrameOptions {
            validate: true,
            ..FrameOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("render: {e}"))
}

/// Runs the `tricut` binary with `args` (stdin closed) and returns its output.
#[must_use]
pub fn run_tricut<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    run_tricut_env(args, &[])
}

/// The words of a quick `tricut bench SCENE --out OUT` run: one run per setting on two
/// threads, the triplet's ε sweep and jensen-buhler's `max_error` sweep as given
/// (comma-separated), then `extra`.
#[must_use]
pub fn bench_args(scene: &Path, out: &Path, (epsilons, max_errors): (&str, &str), extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = vec!["bench".into(), scene.display().to_string(), "--out".into()];
    v.push(out.display().to_string());
    let sweeps = [
        "--reps",
        "1",
        "--epsilons",
        epsilons,
        "--max-errors",
        max_errors,
        "--threads",
        "2",
    ];
    v.extend(sweeps.iter().chain(extra).map(|a| (*a).to_string()));
    // One light-cut error (the scene default) unless `extra` gives its own list, so that each
    // jensen-buhler variant has one row per max_error.
    if !extra.contains(&"--lightcut-errors") {
        v.extend(["--lightcut-errors".to_string(), "0.02".to_string()]);
    }
    v
}

/// Like [`run_tricut`], with extra environment variables.
#[must_use]
pub fn run_tricut_env<I, S>(args: I, env: &[(&str, &str)]) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tricut"));
    cmd.args(args).stdin(std::process::Stdio::null());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("run the tricut binary")
}

/// stderr as text.
#[must_use]
pub fn stderr_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// stdout as text.
#[must_use]
pub fn stdout_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Relative difference `|a − b| / max(|a|, |b|)`, 0 when both are 0.
#[must_use]
pub fn rel_diff(a: f64, b: f64) -> f64 {
    let m = a.abs().max(b.abs());
    if m == 0.0 { 0.0 } else { (a - b).abs() / m }
}

/// Bit patterns of a film's beauty, for exact comparisons.
#[must_use]
pub fn film_bits(rgb: &[[f64; 3]]) -> Vec<[u64; 3]> {
    rgb.iter().map(|p| p.map(f64::to_bits)).collect()
}

// ---------------------------------------------------------------------------------------------
// Metrics of docs/design.md §6, written apart from `tricut::eval::metrics` so that the tests of
// the methods do not lean on the code they would also have to catch.

/// Rec. 709 luminance.
pub fn lum(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// `relMSE = mean over pixels and channels of (Î − I)² / (I² + δ²)`, `δ = 0.1 ×` the channel's
/// mean reference value.
pub fn rel_mse(img: &[[f64; 3]], reference: &[[f64; 3]]) -> f64 {
    assert_eq!(img.len(), reference.len());
    let n = reference.len() as f64;
    let mut total = 0.0;
    for c in 0..3 {
        let delta = 0.1 * reference.iter().map(|p| p[c]).sum::<f64>() / n;
        for (a, r) in img.iter().zip(reference) {
            let den = r[c] * r[c] + delta * delta;
            if den > 0.0 {
                total += (a[c] - r[c]).powi(2) / den;
            } else {
                // A channel that is 0 everywhere in the reference: any deviation is infinite.
                total += if a[c] == r[c] { 0.0 } else { f64::INFINITY };
            }
        }
    }
    total / (3.0 * n)
}

/// Lit pixels: reference luminance ≥ 10⁻³ × its 99th percentile (nearest-rank percentile),
/// none when that percentile is 0.
pub fn lit_mask(reference: &[[f64; 3]]) -> Vec<bool> {
    let mut l: Vec<f64> = reference.iter().map(|p| lum(*p)).collect();
    l.sort_by(f64::total_cmp);
    let rank = ((0.99 * l.len() as f64).ceil() as usize).clamp(1, l.len());
    let p99 = l[rank - 1];
    reference.iter().map(|p| p99 > 0.0 && lum(*p) >= 1e-3 * p99).collect()
}

/// `(lit pixels within ε, lit pixels)`: within ε is `|lum Î − lum I| ≤ ε lum I`.
pub fn within_epsilon(img: &[[f64; 3]], reference: &[[f64; 3]], epsilon: f64) -> (usize, usize) {
    let lit = lit_mask(reference);
    let ok = img
        .iter()
        .zip(reference)
        .zip(&lit)
        .filter(|((a, r), lit)| **lit && (lum(**a) - lum(**r)).abs() <= epsilon * lum(**r))
        .count();
    (ok, lit.iter().filter(|l| **l).count())
}

/// Renders `world` once per window (docs/design.md §8) and merges the windows' pixels into one
/// image. Asserts that every pixel outside a window stays 0 and is marked not converged.
///
/// # Panics
/// If a render fails or a pixel outside its window is not 0.
#[must_use]
pub fn render_windows_merged(world: &World, windows: &[Window], validate: bool) -> Vec<[f64; 3]> {
    let w = world.render.width;
    let mut merged = vec![[f64::NAN; 3]; (w * world.render.height) as usize];
    for win in windows {
        let opts = FrameOptions {
            crop: Some(*win),
            validate,
            ..FrameOptions::default()
        };
        let part = render(world, &opts).unwrap().film;
        for p in 0..part.rgb.len() as u32 {
            if win.contains(p, w) {
                merged[p as usize] = part.rgb[p as usize];
            } else {
                assert_eq!(part.rgb[p as usize], [0.0; 3], "outside the window stays 0");
                assert_eq!(part.converged[p as usize], 0.0);
            }
        }
    }
    merged
}
