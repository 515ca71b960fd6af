//! Records the git commit the binary is built from, and whether tracked files differed from it,
//! as `TRICUT_GIT_COMMIT` (short hash, or "unknown" without git or outside a checkout) and
//! `TRICUT_GIT_DIRTY` ("true", "false" or "unknown"). Reports, EXR headers and stats read them
//! through `tricut::build_info`, so they name the binary's commit, not whatever checkout the
//! binary happens to run in.

use std::path::Path;
use std::process::{Command, Stdio};

fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .arg("-C")
        .arg(dir)
        .args(args)
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let dir = std::path::PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into()));
    // Re-run when the checkout moves (HEAD, the index, refs) or the sources change, so that
    // the dirty flag follows edits too. A directory is scanned for any modified file.
    for p in ["src", "build.rs", "Cargo.toml", "Cargo.lock"] {
        println!("cargo:rerun-if-changed={p}");
    }
    let (commit, dirty) = match git(&dir, &["rev-parse", "--short=12", "HEAD"]) {
        Some(hash) if !hash.is_empty() => {
            for which in ["--git-dir", "--git-common-dir"] {
                if let Some(g) = git(&dir, &["rev-parse", which]) {
                    let g = dir.join(g);
                    for f in ["HEAD", "index", "packed-refs", "refs/heads"] {
                        if g.join(f).exists() {
                            println!("cargo:rerun-if-changed={}", g.join(f).display());
                        }
                    }
                }
            }
            let dirty = match git(&dir, &["status", "--porcelain", "--untracked-files=no"]) {
                Some(s) => {
                    if s.is_empty() {
                        "false"
                    } else {
                        "true"
                    }
                }
                None => "unknown",
            };
            (hash, dirty)
        }
        _ => ("unknown".to_string(), "unknown"),
    };
    println!("cargo:rustc-env=TRICUT_GIT_COMMIT={commit}");
    println!("cargo:rustc-env=TRICUT_GIT_DIRTY={dirty}");
}
