//! What the binary was built from, recorded by `build.rs` at build time (never by running git
//! at run time, which would name the checkout the binary runs in, not its own source).

/// tricut's version (Cargo.toml).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Short hash of the commit the binary was built from, or "unknown" (built outside a git
/// checkout, or without git).
pub const COMMIT: &str = env!("TRICUT_GIT_COMMIT");

/// "true" when tracked files differed from [`COMMIT`] at build time, "false" when they did not,
/// "unknown" without git.
pub const DIRTY: &str = env!("TRICUT_GIT_DIRTY");

/// The commit as reports print it: `0123abcd4567`, `0123abcd4567-dirty` or `unknown`.
#[must_use]
pub fn commit() -> String {
    match (COMMIT, DIRTY) {
        ("unknown", _) => "unknown".to_string(),
        (c, "true") => format!("{c}-dirty"),
        (c, _) => c.to_string(),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn build_info_commit_is_a_hash_or_unknown() {
        let c = super::commit();
        let hash = c.strip_suffix("-dirty").unwrap_or(&c);
        assert!(
            hash == "unknown" || (hash.len() >= 7 && hash.chars().all(|ch| ch.is_ascii_hexdigit())),
            "{c}"
        );
        assert!(matches!(super::DIRTY, "true" | "false" | "unknown"));
    }
}
