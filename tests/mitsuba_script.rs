//! scripts/mitsuba_check.py (the comparison with Mitsuba 3, docs/validation.md) without
//! Mitsuba: its TOML writer, coverage mask and statistics pass their self-test on synthetic
//! data, and asked to render it stops with one clear line when Mitsuba is not installed.
//!
//! CI has no Mitsuba and must not install it; these need only Python 3.11 (for `tomllib`).
//! Where no such `python3` is on PATH, each test says so and skips.

use std::path::PathBuf;
use std::process::{Command, Output};

fn script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/mitsuba_check.py")
}

/// `python3` when it is 3.11 or newer, else `None` (with the reason on stderr).
fn python() -> Option<&'static str> {
    let ok = Command::new("python3")
        .args(["-c", "import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!("skipped: no python3 >= 3.11 on PATH to run scripts/mitsuba_check.py");
    }
    ok.then_some("python3")
}

fn run(py: &str, args: &[&str]) -> Output {
    Command::new(py).arg(script()).args(args).output().expect("run python3")
}

#[test]
fn mitsuba_script_self_test_passes() {
    let Some(py) = python() else { return };
    let out = run(py, &["--self-test"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("self-test: ok"),
        "self-test failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn mitsuba_script_without_mitsuba_fails_with_install_hint() {
    let Some(py) = python() else { return };
    let has_mitsuba = Command::new(py)
        .args(["-c", "import mitsuba, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if has_mitsuba {
        eprintln!("skipped: this python3 has mitsuba, so the missing-mitsuba message cannot show");
        return;
    }
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/validation/skimmilk-sphere.toml");
    let out = run(
        py,
        &[
            scene.to_str().unwrap(),
            "--tricut",
            env!("CARGO_BIN_EXE_tricut"),
            "--out",
            std::env::temp_dir()
                .join("tricut-mitsuba-script-test")
                .to_str()
                .unwrap(),
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr:\n{stderr}");
    assert!(
        stderr.starts_with("mitsuba_check: error: ")
            && stderr.contains("not installed")
            && stderr.contains("pip install mitsuba"),
        "unclear message:\n{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "more than one line:\n{stderr}");
}
