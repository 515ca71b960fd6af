//! The loader itself and the checks every section shares: a finite number, an RGB, a count or
//! a real in range, each failing with a message that names the file (or the flag), the item and
//! the value.

use std::cell::RefCell;
use std::fmt::{self, Display};
use std::path::{Path, PathBuf};

use glam::DVec3;

use crate::error::{Error, Result};

/// Where a value came from, for the message: a key of the file or a command-line flag.
#[derive(Clone, Copy)]
pub(super) enum At<'a> {
    Key(&'a str),
    Flag(&'a str),
}

/// Formats a vector as written in TOML, so the message shows the value the user typed.
pub(super) struct V<'a>(pub(super) &'a [f64]);

impl Display for V<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("[")?;
        for (i, c) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{c}")?;
        }
        f.write_str("]")
    }
}

/// One load in progress: the file's name for messages, the directory its paths are relative
/// to, and what it has gathered so far.
pub(super) struct Loader<'a> {
    pub(super) path: &'a Path,
    pub(super) dir: PathBuf,
    pub(super) warnings: Vec<String>,
    /// Every mesh and map file opened, in order (a `RefCell` because the readers take `&self`).
    pub(super) inputs: RefCell<Vec<PathBuf>>,
}

impl Loader<'_> {
    pub(super) fn err(&self, at: At<'_>, detail: impl Display) -> Error {
        match at {
            At::Key(item) => Error::input(self.path, item, detail),
            At::Flag(flag) => Error::usage(format!("{flag}: {detail}")),
        }
    }

    pub(super) fn warn(&mut self, item: impl Display, detail: impl Display) {
        self.warnings.push(format!("{}: {item}: {detail}", self.path.display()));
    }

    /// A finite number that also fits in f32 (everything ends up in f32 tables).
    pub(super) fn finite(&self, item: &str, v: f64) -> Result<f64> {
        if v.is_finite() && (v as f32).is_finite() {
            Ok(v)
        } else {
            Err(self.err(At::Key(item), format!("{v} is not a finite number in the f32 range")))
        }
    }

    pub(super) fn finite3(&self, item: &str, v: [f64; 3]) -> Result<DVec3> {
        if v.iter().all(|c| c.is_finite() && (*c as f32).is_finite()) {
            Ok(DVec3::from_array(v))
        } else {
            Err(self.err(
                At::Key(item),
                format!("{} is not finite (or beyond the f32 range)", V(&v)),
            ))
        }
    }

    /// A finite RGB with every component ≥ 0 (and ≤ `max` if given).
    pub(super) fn rgb(&self, item: &str, v: [f64; 3], max: Option<f64>) -> Result<[f32; 3]> {
        self.finite3(item, v)?;
        let ok = v.iter().all(|&c| c >= 0.0 && max.is_none_or(|m| c <= m));
        if !ok {
            let range = max.map_or_else(|| ">= 0".to_string(), |m| format!("in [0, {m}]"));
            return Err(self.err(At::Key(item), format!("{}: every component must be {range}", V(&v))));
        }
        Ok(v.map(|c| c as f32))
    }

    /// A count from the file or its flag, in `[min, max]`.
    pub(super) fn count(&self, key: &str, flag: &str, file: u32, over: Option<u32>, min: u32, max: u32) -> Result<u32> {
        let (v, at) = match over {
            Some(v) => (v, At::Flag(flag)),
            None => (file, At::Key(key)),
        };
        if v < min || v > max {
            return Err(self.err(at, format!("{v} must be in [{min}, {max}]")));
        }
        Ok(v)
    }

    /// A real in the open interval `(lo, hi)` (`hi = ∞` for a lower bound only).
    pub(super) fn open(&self, key: &str, flag: &str, file: f64, over: Option<f64>, lo: f64, hi: f64) -> Result<f64> {
        let (v, at) = match over {
            Some(v) => (v, At::Flag(flag)),
            None => (file, At::Key(key)),
        };
        if !(v.is_finite() && v > lo && v < hi) {
            let range = if hi.is_finite() {
                format!("in ({lo}, {hi})")
            } else {
                format!("finite and > {lo}")
            };
            return Err(self.err(at, format!("{v} must be {range}")));
        }
        Ok(v)
    }
}
