//! Limits instead of crashes, through the `tricut` binary: a render whose tables would not fit
//! in the memory limit is refused before anything is allocated, with the estimate and the
//! limit in the message; sizes beyond the u32 indices are refused; and Ctrl-C ends a render
//! with exit 130, leaving earlier outputs byte-identical and no temporary file behind.

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{TempDir, run_tricut_env, scene_path, stderr_of};

/// A small scene (a translucent box under a point light) whose size comes from the flags.
const SCENE: &str = r#"[camera]
eye = [0.0, 1.0, 4.0]
target = [0.0, 0.5, 0.0]

[vpls]
count = 8
bounces = 0

[irradiance]
count = 256

[[materials]]
name = "wax"
type = "translucent"
preset = "skin1"

[[shapes]]
box = { min = [-0.5, 0.0, -0.5], max = [0.5, 1.0, 0.5] }
material = "wax"

[[lights]]
type = "point"
position = [0.0, 3.0, 1.0]
"#;

/// Runs `render scene.toml -q -o out.exr ARGS` in a fresh directory with `env`, and returns
/// (exit code, the error line), after checking there was no panic and nothing was written.
fn refused(name: &str, args: &[&str], env: &[(&str, &str)]) -> (Option<i32>, String) {
    let dir = TempDir::new(&format!("limits-{name}"));
    let scene = dir.write("scene.toml", SCENE);
    let mut all: Vec<std::ffi::OsString> = vec![
        "render".into(),
        scene.into(),
        "-q".into(),
        "-o".into(),
        dir.join("out.exr").into(),
    ];
    all.extend(args.iter().map(Into::into));
    let out = run_tricut_env(&all, env);
    let err = stderr_of(&out);
    assert!(!err.contains("panicked"), "{name}: {err}");
    assert_eq!(dir.entries(), ["scene.toml"], "{name}: files were left behind");
    let line = err
        .lines()
        .find(|l| l.starts_with("tricut: error: "))
        .unwrap_or_else(|| panic!("{name}: no error line in:\n{err}"))
        .to_string();
    (out.status.code(), line)
}

#[test]
fn render_above_memory_limit_is_refused_naming_estimate_and_limit() {
    // 4096² × 16 spp = 2²⁸ shading points, the most the loader accepts: the reference's shading
    // table alone is estimated at 2²⁸ × 57 × 3 bytes = 43 GiB, far above 8 GiB. Refused before
    // the BVH is built, so this returns at once instead of allocating.
    let args = [
        "--width",
        "4096",
        "--height",
        "4096",
        "--spp",
        "16",
        "--method",
        "reference",
        "--memory-limit",
        "8GiB",
    ];
    let (code, line) = refused("mem-flag", &args, &[]);
    assert_eq!(code, Some(1), "{line}");
    for part in [
        "scene.toml: memory: ",
        "estimated",
        "shading table of 4096x4096x16 = 268435456 points",
        "limit of 8.00 GiB (8589934592 bytes, set by --memory-limit)",
    ] {
        assert!(line.contains(part), "{part:?} missing from:\n{line}");
    }
}

#[test]
fn memory_limit_from_environment_is_used_and_named() {
    // 512² × 4 spp with a 1 MiB limit: the sample cache of the triplet method alone is larger.
    let args = ["--width", "512", "--height", "512", "--spp", "4"];
    let (code, line) = refused("mem-env", &args, &[("TRICUT_MEMORY_LIMIT", "1MiB")]);
    assert_eq!(code, Some(1), "{line}");
    assert!(line.contains("set by TRICUT_MEMORY_LIMIT"), "{line}");
    assert!(line.contains("1048576 bytes"), "{line}");
    // The flag wins over the variable.
    let args = ["--width", "8", "--height", "8", "--memory-limit", "2KiB"];
    let (_, line) = refused("mem-both", &args, &[("TRICUT_MEMORY_LIMIT", "64GiB")]);
    assert!(line.contains("2048 bytes, set by --memory-limit"), "{line}");
}

#[test]
fn bad_memory_limit_values_are_usage_errors_naming_them() {
    let (code, line) = refused("mem-bad-flag", &["--memory-limit", "lots"], &[]);
    assert_eq!(code, Some(2), "{line}");
    assert!(line.contains("--memory-limit") && line.contains("lots"), "{line}");
    let (code, line) = refused("mem-bad-env", &[], &[("TRICUT_MEMORY_LIMIT", "0")]);
    assert_eq!(code, Some(2), "{line}");
    assert!(line.contains("TRICUT_MEMORY_LIMIT") && line.contains("\"0\""), "{line}");
}

#[test]
fn resolution_beyond_u32_pixel_indices_is_refused_naming_the_flag() {
    // 200000² = 4·10¹⁰ pixels would overflow the u32 pixel indices; the side limit (65536)
    // refuses it as a usage error before anything else happens.
    let (code, line) = refused("huge-res", &["--width", "200000", "--height", "200000"], &[]);
    assert_eq!(code, Some(2), "{line}");
    assert!(line.contains("--width") && line.contains("200000"), "{line}");
    // Each side within the limit but the product over 2²⁸ shading points: the file's keys.
    let (code, line) = refused("huge-product", &["--width", "65536", "--height", "65536"], &[]);
    assert_eq!(code, Some(1), "{line}");
    assert!(line.contains("17179869184"), "{line}");
}

#[test]
fn ctrl_c_during_render_exits_130_and_keeps_earlier_outputs() {
    // The shipped bunny with the triplet method at 64²: tens of seconds of work, so SIGINT
    // after one second always lands mid-render.
    let dir = TempDir::new("limits-ctrl-c");
    let files = [
        ("out.exr", &b"an earlier render"[..]),
        ("out.png", b"an earlier preview"),
        ("out.json", b"{\"earlier\": true}"),
    ];
    for (name, bytes) in files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    let before = dir.entries();
    let mut child = Command::new(env!("CARGO_BIN_EXE_tricut"))
        .arg("render")
        .arg(scene_path("bunny"))
        .args(["-q", "--width", "64", "--height", "64", "-o"])
        .arg(dir.join("out.exr"))
        .arg("--png")
        .arg(dir.join("out.png"))
        .arg("--stats")
        .arg(dir.join("out.json"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn tricut");
    std::thread::sleep(Duration::from_secs(1));
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("run kill");
    assert!(kill.success());
    // A few seconds is generous: the frame polls the flag every round and every stage skips its
    // remaining work once it is set (it exits in tens of milliseconds when the machine is idle).
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait for tricut") {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("tricut did not stop within 10 s of SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(130), "stderr:\n{err}");
    assert!(err.contains("tricut: error: interrupted"), "{err}");
    for (name, bytes) in files {
        assert_eq!(std::fs::read(dir.join(name)).unwrap(), bytes, "{name} changed");
    }
    assert_eq!(dir.entries(), before, "temporary files were left behind");
}
