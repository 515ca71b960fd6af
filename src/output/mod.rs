//! Image files the film stage writes (docs/design.md §5): the EXR beauty with its AOV layers, the PNG
//! preview and false-colour heat maps, and the EXR reader the comparison against a reference uses.
//!
//! Every file is written atomically ([`write_atomic`]): a render that fails or is interrupted
//! never leaves a half-written image where a previous good one was, and a reader (a viewer, a
//! farm's job checker) never sees a truncated file under the final name.

pub mod exr;
pub mod png;

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// A temporary file that is removed when dropped, unless [`TempFile::keep`] was called.
///
/// Dropping runs on `Err` returns and on panics unwinding through [`write_atomic`], so neither
/// leaves a stray temporary file.
struct TempFile {
    path: PathBuf,
    armed: bool,
}

impl TempFile {
    /// Forgets the file: after a successful rename there is nothing left to remove.
    fn keep(mut self) {
        self.armed = false;
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if self.armed {
            // The writer may have failed before creating the file; a missing file is fine.
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// The temporary path for `path`: a hidden sibling `.NAME.tmp.PID.N` in the same directory, so
/// that the final rename stays on one file system (and is therefore atomic). `N` is a
/// process-wide counter, so two threads writing the same target never share a temporary file.
fn temp_path_for(path: &Path) -> Result<PathBuf> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .ok_or_else(|| Error::io(path, "not a file path (no file name)"))?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut temp_name = std::ffi::OsString::from(".");
    temp_name.push(name);
    temp_name.push(format!(".tmp.{}.{n}", std::process::id()));
    Ok(path.with_file_name(temp_name))
}

/// Writes the file `path` atomically.
///
/// Reads: nothing itself; `write` is called once with a temporary path in the same directory as
/// `path` (a hidden name `.NAME.tmp.PID.N`) and must create the complete file there.
/// Writes: on `Ok`, the temporary file is flushed to disk and renamed onto `path`, replacing any
/// previous file. On `Err` from `write` (or a panic unwinding through this function) the
/// temporary file is removed and `path` is untouched; the error is returned as is.
///
/// # Errors
/// The error of `write`, or an I/O error naming `path` if the flush or the rename fails.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let mut staged = Staged::new();
    staged.stage(path, write)?;
    staged.commit()
}

/// Several files written as one: each is written in full to its temporary name by
/// [`Staged::stage`], and only [`Staged::commit`] renames them all into place, so a render
/// whose last output fails (an unwritable `--stats` path, say) leaves none of its outputs
/// behind and every earlier file untouched. Dropping without committing removes the
/// temporary files.
#[derive(Default)]
pub struct Staged {
    files: Vec<(TempFile, PathBuf)>,
}

impl Staged {
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Writes `path`'s future contents to a temporary file beside it (flushed to disk).
    ///
    /// # Errors
    /// The error of `write`, or an I/O error naming `path`.
    pub fn stage(&mut self, path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
        let temp = TempFile {
            path: temp_path_for(path)?,
            armed: true,
        };
        write(&temp.path)?;
        fs::OpenOptions::new()
            .write(true)
            .open(&temp.path)
            .and_then(|f| f.sync_all())
            .map_err(|e| Error::io(path, format!("cannot flush the written file: {e}")))?;
        self.files.push((temp, path.to_path_buf()));
        Ok(())
    }

    /// Renames every staged file onto its target.
    ///
    /// # Errors
    /// An I/O error naming the file whose rename failed (files renamed before it stay).
    pub fn commit(self) -> Result<()> {
        for (temp, path) in self.files {
            fs::rename(&temp.path, &path)
                .map_err(|e| Error::io(&path, format!("cannot move the written file into place: {e}")))?;
            temp.keep();
        }
        Ok(())
    }
}

/// `path` with symbolic links and `..` resolved, for comparing files: the canonical path if it
/// exists, else the canonical parent directory joined with the file name (an output that does
/// not exist yet), else `path` made absolute.
#[must_use]
pub fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = fs::canonicalize(path) {
        return p;
    }
    let parent = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    match (fs::canonicalize(parent), path.file_name()) {
        (Ok(dir), Some(name)) => dir.join(name),
        _ => std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()),
    }
}

/// Refuses a command whose outputs would overwrite one of its inputs or each other.
///
/// Reads: `outputs` and `inputs` as (what the user called it, e.g. `--png`, path) pairs.
/// Writes: nothing; nothing is created or changed on any path.
///
/// # Errors
/// An I/O error (exit 1) naming the output, the flag and the input or other output it resolves
/// to, compared after resolving symbolic links ([`resolved`]).
pub fn check_distinct(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> Result<()> {
    let ins: Vec<PathBuf> = inputs.iter().map(|(_, p)| resolved(p)).collect();
    let outs: Vec<PathBuf> = outputs.iter().map(|(_, p)| resolved(p)).collect();
    for (k, (flag, path)) in outputs.iter().enumerate() {
        if let Some(j) = ins.iter().position(|i| *i == outs[k]) {
            let (what, input) = inputs[j];
            return Err(Error::io(
                path,
                format!(
                    "{flag} is the same file as the {what} {}; refusing to overwrite an input",
                    input.display()
                ),
            ));
        }
        if let Some(j) = outs[..k].iter().position(|o| *o == outs[k]) {
            let (other, other_path) = outputs[j];
            return Err(Error::io(
                path,
                format!(
                    "{flag} is the same file as {other} {}; every output needs its own path",
                    other_path.display()
                ),
            ));
        }
    }
    Ok(())
}

/// Writes `bytes` to the file `path` atomically (see [`write_atomic`]).
///
/// Reads: `bytes`. Writes: the file `path`, replacing any previous file only on success.
///
/// # Errors
/// An I/O error naming `path`.
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |temp| fs::write(temp, bytes).map_err(|e| Error::io(path, e)))
}

/// Checks a `width` × `height` image size for `path`, and returns the pixel count.
///
/// An empty image is rejected: neither EXR nor PNG can store one, and an empty render is a bug
/// upstream that is better reported than written.
fn pixel_count(path: &Path, width: usize, height: usize) -> Result<usize> {
    if width == 0 || height == 0 {
        return Err(Error::input(
            path,
            "image size",
            format!("{width}x{height}: an image needs at least one pixel"),
        ));
    }
    width
        .checked_mul(height)
        .ok_or_else(|| Error::input(path, "image size", format!("{width}x{height}: too large")))
}

#[cfg(test)]
pub(crate) mod test_dir {
    //! Unique scratch directories under the system temporary directory (no extra crates).

    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicU64, Ordering};

    /// A directory removed (with its contents) when dropped.
    pub(crate) struct TestDir(PathBuf);

    impl TestDir {
        /// Creates `tricut-output-NAME-PID-N` under [`std::env::temp_dir`].
        pub(crate) fn new(name: &str) -> Self {
            static COUNTER: AtomicU64 = AtomicU64::new(0);
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let dir = std::env::temp_dir().join(format!("tricut-output-{name}-{}-{n}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).expect("create test directory");
            Self(dir)
        }

        pub(crate) fn path(&self) -> &Path {
            &self.0
        }

        /// The names of the entries in the directory, sorted.
        pub(crate) fn entries(&self) -> Vec<String> {
            let mut names: Vec<String> = std::fs::read_dir(&self.0)
                .expect("list test directory")
                .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
                .collect();
            names.sort();
            names
        }
    }

    impl Drop for TestDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_dir::TestDir;
    use super::*;

    #[test]
    fn write_atomic_success_leaves_only_target() {
        let dir = TestDir::new("atomic-ok");
        let target = dir.path().join("out.bin");
        write_atomic_bytes(&target, b"first").unwrap();
        write_atomic_bytes(&target, b"second").unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"second");
        assert_eq!(dir.entries(), ["out.bin"]);
    }

    #[test]
    fn write_atomic_temp_path_is_hidden_sibling() {
        let dir = TestDir::new("atomic-name");
        let target = dir.path().join("img.exr");
        let mut seen = None;
        write_atomic(&target, |temp| {
            seen = Some(temp.to_path_buf());
            fs::write(temp, b"x").map_err(|e| Error::io(temp, e))
        })
        .unwrap();
        let temp = seen.unwrap();
        assert_eq!(temp.parent(), target.parent());
        let name = temp.file_name().unwrap().to_str().unwrap();
        let prefix = format!(".img.exr.tmp.{}.", std::process::id());
        assert!(name.starts_with(&prefix), "{name}");
    }

    #[test]
    fn write_atomic_after_err_keeps_previous_and_no_temp() {
        let dir = TestDir::new("atomic-err");
        let target = dir.path().join("out.bin");
        write_atomic_bytes(&target, b"previous").unwrap();
        let err = write_atomic(&target, |temp| {
            fs::write(temp, b"half written").unwrap();
            Err(Error::usage("writer failed"))
        })
        .unwrap_err();
        assert_eq!(err.message, "writer failed");
        assert_eq!(fs::read(&target).unwrap(), b"previous");
        assert_eq!(dir.entries(), ["out.bin"]);
    }

    #[test]
    fn write_atomic_after_panic_keeps_previous_and_no_temp() {
        let dir = TestDir::new("atomic-panic");
        let target = dir.path().join("out.bin");
        write_atomic_bytes(&target, b"previous").unwrap();
        let result = std::panic::catch_unwind(|| {
            write_atomic(&target, |temp| {
                fs::write(temp, b"half written").unwrap();
                panic!("writer panicked");
            })
        });
        assert!(result.is_err());
        assert_eq!(fs::read(&target).unwrap(), b"previous");
        assert_eq!(dir.entries(), ["out.bin"]);
    }

    #[test]
    fn write_atomic_writer_that_writes_nothing_errors_naming_target() {
        let dir = TestDir::new("atomic-nothing");
        let target = dir.path().join("out.bin");
        let err = write_atomic(&target, |_| Ok(())).unwrap_err();
        assert!(err.message.contains("out.bin"), "{}", err.message);
        assert!(dir.entries().is_empty());
    }

    #[test]
    fn write_atomic_into_missing_directory_errors_naming_target() {
        let dir = TestDir::new("atomic-nodir");
        let target = dir.path().join("missing").join("out.bin");
        let err = write_atomic_bytes(&target, b"x").unwrap_err();
        assert!(err.message.contains("out.bin"), "{}", err.message);
        assert!(dir.entries().is_empty());
    }
}
