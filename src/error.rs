//! One error type for the whole crate: every failure a user can cause is a message that names
//! the file, the item and the value, and maps to an exit code.

use std::fmt;
use std::path::Path;

/// What went wrong, classified by who has to act.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ErrorKind {
    /// Bad input: a scene, mesh or map that cannot be rendered as written (exit 1).
    Input,
    /// The command line asked for something that cannot be done (exit 2).
    Usage,
    /// The operating system refused a read or write (exit 1).
    Io,
    /// The user interrupted the render (exit 130).
    Interrupted,
}

/// An error with a one-line message for the user.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    pub kind: ErrorKind,
    pub message: String,
}

impl Error {
    /// Bad input in `file`: `item` names what is wrong (a key, a material, a face), `detail` the value.
    #[must_use]
    pub fn input(file: &Path, item: impl fmt::Display, detail: impl fmt::Display) -> Self {
        Self {
            kind: ErrorKind::Input,
            message: format!("{}: {item}: {detail}", file.display()),
        }
    }

    /// Bad input without a file (e.g. a command-line value).
    #[must_use]
    pub fn usage(message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::Usage,
            message: message.into(),
        }
    }

    /// An I/O failure on `file`.
    #[must_use]
    pub fn io(file: &Path, err: impl fmt::Display) -> Self {
        Self {
            kind: ErrorKind::Io,
            message: format!("{}: {err}", file.display()),
        }
    }

    #[must_use]
    pub fn interrupted() -> Self {
        Self {
            kind: ErrorKind::Interrupted,
            message: "interrupted; no output was written".into(),
        }
    }

    /// The process exit code for this error.
    #[must_use]
    pub fn exit_code(&self) -> i32 {
        match self.kind {
            ErrorKind::Input | ErrorKind::Io => 1,
            ErrorKind::Usage => 2,
            ErrorKind::Interrupted => 130,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;

/// Levenshtein distance between `a` and `b` (insertions, deletions and substitutions of
/// characters, each costing 1).
#[must_use]
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let up = row[j + 1];
            row[j + 1] = (diag + usize::from(ca != *cb)).min(row[j] + 1).min(up + 1);
            diag = up;
        }
    }
    row[b.len()]
}

/// The candidate closest to `word` by [`edit_distance`], if it is close enough to be a typo:
/// at most a third of the longer word's length (at least 2, so a swapped pair counts), or `word` is a prefix of it or it
/// of `word` (`sigma_a` for `sigma_a_mm`). Ties go to the earlier candidate.
#[must_use]
pub fn closest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    candidates
        .iter()
        .map(|c| (edit_distance(word, c), *c))
        .filter(|(d, c)| {
            let longer = word.chars().count().max(c.chars().count());
            *d <= (longer / 3).max(2) || (!c.is_empty() && (word.starts_with(c) || c.starts_with(word)))
        })
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// `"; did you mean `x`?"` for the [`closest`] candidate, or an empty string.
#[must_use]
pub fn did_you_mean(word: &str, candidates: &[&str]) -> String {
    closest(word, candidates).map_or_else(String::new, |c| format!("; did you mean `{c}`?"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_of_known_pairs() {
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("widht", "width"), 2);
        assert_eq!(edit_distance("same", "same"), 0);
    }

    #[test]
    fn closest_suggests_typos_and_nothing_for_unrelated_words() {
        let keys = ["width", "height", "spp", "seed"];
        assert_eq!(closest("widht", &keys), Some("width"));
        assert_eq!(closest("sed", &keys), Some("seed"));
        assert_eq!(closest("camera", &keys), None);
        assert_eq!(
            closest("sigma_a_mm", &["preset", "sigma_s_prime", "sigma_a"]),
            Some("sigma_a")
        );
        assert_eq!(did_you_mean("xyz", &keys), "");
    }
}
