//! Mitsuba 3 XML scenes, both ways: [`import`] reads a scene into the [`SceneFile`] the TOML
//! loader also builds (so both go through one validation), and [`export`] writes a tricut
//! scene as Mitsuba XML. One module owns the mapping in both directions; `docs/mitsuba.md`
//! lists it.
//!
//! The physics of the mapping: a `dielectric` (or `roughdielectric`, or `null`) boundary
//! around a `homogeneous` interior medium is a translucent material. With the medium's
//! extinction σ_t, single-scattering albedo ϖ and Henyey-Greenstein mean cosine g, the
//! similarity relation (Jensen et al. 2001, §2) gives σ_s' = ϖ σ_t (1 − g) and
//! σ_a = (1 − ϖ) σ_t; η = int_ior / ext_ior. The medium's `scale` multiplies its coefficients
//! into inverse scene units, which is what tricut's `mm_per_unit` does, so it becomes that.

mod export;
mod import;
mod xml;

pub use export::{export, export_to_string};
pub use import::{Imported, import, import_str};

use std::path::{Path, PathBuf};

/// The optional side file beside `scene.xml`: `scene.tricut.toml`.
#[must_use]
pub fn side_file_path(xml: &Path) -> PathBuf {
    let stem = xml
        .file_stem()
        .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
    xml.with_file_name(format!("{stem}.tricut.toml"))
}

/// Whether `path` names a Mitsuba scene (extension `.xml`, any case).
#[must_use]
pub fn is_mitsuba(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("xml"))
}
