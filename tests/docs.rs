//! The repository's text must be readable on its own: no file cites a document that lives
//! outside it, and every `docs/design.md §N` citation names a section that exists.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every text file under the places a reader (or `--help`) sees: README, BENCHMARKS, docs/,
/// src/, benches/, tests/ and Cargo.toml.
fn text_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if matches!(
                p.extension().and_then(|x| x.to_str()),
                Some("md" | "rs" | "toml" | "svg" | "csv" | "json" | "txt")
            ) {
                out.push(p);
            }
        }
    }
    let r = root();
    let mut out = vec![
        r.join("README.md"),
        r.join("BENCHMARKS.md"),
        r.join("Cargo.toml"),
        r.join("build.rs"),
    ];
    out.retain(|p| p.exists());
    for d in ["docs", "src", "benches", "tests"] {
        walk(&r.join(d), &mut out);
    }
    out
}

#[test]
fn repository_text_cites_no_outside_document() {
    // Built from pieces so that this file does not match itself.
    let needles: Vec<String> = ["DESIGN", "SCENES", "STYLE"]
        .iter()
        .flat_map(|n| [format!("{n}.md"), format!("{n} §")])
        .chain([format!("../{}", "shared"), format!("/work/{}", "shared")])
        .collect();
    let files = text_files();
    assert!(files.len() > 20, "found only {} files: wrong root?", files.len());
    let mut hits = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap_or_default();
        for (n, line) in text.lines().enumerate() {
            for needle in &needles {
                if line.contains(needle.as_str()) {
                    hits.push(format!("{}:{}: {needle}", f.display(), n + 1));
                }
            }
        }
    }
    assert!(
        hits.is_empty(),
        "citations of documents outside the repository:\n{}",
        hits.join("\n")
    );
}

#[test]
fn design_citations_name_existing_sections() {
    let design = std::fs::read_to_string(root().join("docs/design.md")).expect("docs/design.md exists");
    let sections: Vec<String> = design
        .lines()
        .filter_map(|l| l.strip_prefix("## ").or_else(|| l.strip_prefix("### ")))
        .filter_map(|h| h.split_whitespace().next())
        .map(|n| n.trim_end_matches('.').to_string())
        .collect();
    assert!(sections.iter().any(|s| s == "6"), "no §6 heading among {sections:?}");
    let mut missing = Vec::new();
    for f in text_files() {
        let text = std::fs::read_to_string(&f).unwrap_or_default();
        for (pos, _) in text.match_indices("design.md §") {
            let rest = &text[pos + "design.md §".len()..];
            let num: String = rest.chars().take_while(|c| c.is_ascii_digit() || *c == '.').collect();
            let num = num.trim_end_matches('.');
            if !num.is_empty() && !sections.iter().any(|s| s == num) {
                missing.push(format!("{}: §{num}", f.display()));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "citations of sections docs/design.md lacks:\n{}",
        missing.join("\n")
    );
}
