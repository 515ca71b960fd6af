//! Scene loading: a `docs/scenes.md` file and the command-line overrides become a validated,
//! re-centred [`World`].
//!
//! Order (`world.rs`): parse ([`super::file`]), apply overrides, validate every setting,
//! material, shape and light (every message names the file, the item and the value;
//! docs/design.md §7), build the shapes in f64 ([`super::mesh`]), re-centre on the f64
//! bounding-box centre, and only then convert to f32. Nothing non-finite reaches a table.
//!
//! Defaults where docs/scenes.md is silent:
//! - diffuse `albedo` = [0.8, 0.8, 0.8] ([`DEFAULT_ALBEDO`]); emitter `radiance` = [1, 1, 1];
//! - `[camera]` keys: the docs/scenes.md example (eye [0, 0.1, 0.4], target [0, 0.05, 0], up +y,
//!   fov 35);
//! - lights: `position` = [0, 0, 0], `direction` = [0, −1, 0] (straight down), spot
//!   `angle` = 30°, `intensity` / `irradiance` = [1, 1, 1]; an environment light with neither
//!   `radiance` nor `map` is a constant radiance of [1, 1, 1]. A light's `type` is required:
//!   it decides which other keys are allowed, so a default would turn a forgotten `type` into a
//!   confusing complaint about the other keys;
//! - shape primitives: quad centre origin, normal +y, size [1, 1]; sphere centre origin,
//!   radius 1; box [−0.5, 0.5]³;
//! - a scene without shapes renders background only; its bounds are the cube of side 1 centred
//!   on the camera target, which is also the origin it is re-centred on.
//!
//! Limits (the `MAX_*` constants of `limits.rs`, [`super::MAX_SCENE_BYTES`] and those of
//! [`super::mesh`]) reject a count before anything is allocated for it, so a typo such as
//! `count = 4000000000` is a message, not an out-of-memory abort hours into a render.
//!
//! One file per section: `settings.rs` (`[render]`, `[method]`, `[vpls]`, `[irradiance]`),
//! `camera.rs`, `materials.rs`, `shapes.rs` (geometry, transforms, re-centring), `lights.rs`
//! (lights and environment maps); `check.rs` holds the loader and the checks they share,
//! `limits.rs` the limits and defaults.

mod camera;
mod check;
mod lights;
mod limits;
mod materials;
mod settings;
mod shapes;
mod world;

#[cfg(test)]
mod tests;

use std::cell::RefCell;
use std::path::Path;

use glam::{DVec3, Vec3};

use self::check::Loader;
pub use self::limits::{
    DEFAULT_ALBEDO, DEFAULT_ETA, DEFAULT_LIGHT_POWER, DEFAULT_RADIANCE, DEFAULT_SPOT_ANGLE, MAX_BOUNCES, MAX_CUT,
    MAX_IMAGE_SIDE, MAX_IRRADIANCE_POINTS, MAX_SHADING_POINTS, MAX_VPLS,
};
use super::file::parse_scene_file;
use super::mesh;
use super::{Overrides, World};
use crate::error::{Error, Result};
// Here too, where it has always been named.
pub use super::MAX_SCENE_BYTES;

/// Reads and loads the scene file `path`; see [`load_scene_str`].
///
/// # Errors
/// An I/O error naming `path` if it cannot be read (or is not UTF-8), else as [`load_scene_str`].
pub fn load_scene(path: &Path, overrides: &Overrides) -> Result<World> {
    // A Mitsuba scene becomes the same scene-file rows, then the same validation.
    if super::mitsuba::is_mitsuba(path) {
        return load_imported(super::mitsuba::import(path)?, path, overrides);
    }
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, format!("cannot read the scene file: {e}")))?;
    if meta.len() > MAX_SCENE_BYTES {
        return Err(Error::input(
            path,
            "scene file",
            format!("{} bytes, more than the limit of {MAX_SCENE_BYTES}", meta.len()),
        ));
    }
    // Bounded: a pipe (`tricut render <(generate)`) has no length in its metadata, and a
    // device such as /dev/zero would otherwise be read until memory ran out.
    let bytes = mesh::read_at_most(path, MAX_SCENE_BYTES).map_err(|e| {
        if e.kind == crate::error::ErrorKind::Io {
            Error::io(
                path,
                format!(
                    "cannot read the scene file: {}",
                    e.message.trim_start_matches(&format!("{}: ", path.display()))
                ),
            )
        } else {
            Error::input(
                path,
                "scene file",
                format!("more than the limit of {MAX_SCENE_BYTES} bytes"),
            )
        }
    })?;
    let text = String::from_utf8(bytes)
        .map_err(|_| Error::io(path, "cannot read the scene file: stream did not contain valid UTF-8"))?;
    let mut world = load_scene_str(&text, path, overrides)?;
    world.inputs.insert(0, path.to_path_buf());
    Ok(world)
}

/// Loads a scene imported from another format (Mitsuba XML) as if it were the file `path`:
/// its rows are validated like a TOML file's, its warnings come first, and its inputs (the XML,
/// its includes, its side file) precede the meshes and maps.
///
/// # Errors
/// As [`load_scene_str`].
pub fn load_imported(imported: super::mitsuba::Imported, path: &Path, overrides: &Overrides) -> Result<World> {
    let mut world = Loader {
        path,
        dir: path.parent().unwrap_or(Path::new("")).to_path_buf(),
        warnings: imported.warnings,
        inputs: RefCell::new(Vec::new()),
    }
    .load(&imported.file, overrides)?;
    let mut inputs = imported.inputs;
    inputs.append(&mut world.inputs);
    world.inputs = inputs;
    Ok(world)
}

/// Loads scene text as if it were the file `path`: mesh and map paths are relative to
/// `path`'s directory, and every message names `path`.
///
/// # Errors
/// An input error naming the file, the item and the value for anything docs/scenes.md or docs/design.md
/// §7 rules out; a usage error naming the flag for an out-of-range override.
pub fn load_scene_str(text: &str, path: &Path, overrides: &Overrides) -> Result<World> {
    let file = parse_scene_file(text).map_err(|e| {
        // A missing required key is reported against the table that lacks it, which for the
        // top level is the whole document: "line 1" would point at the wrong place.
        let item = match e.line {
            Some(l) if !e.message.starts_with("missing field") => format!("line {l}"),
            _ => "scene".to_string(),
        };
        Error::input(path, item, e.message)
    })?;
    Loader {
        path,
        dir: path.parent().unwrap_or(Path::new("")).to_path_buf(),
        warnings: Vec::new(),
        inputs: RefCell::new(Vec::new()),
    }
    .load(&file, overrides)
}

/// A position in file coordinates (f64) re-centred on `origin`, in f32.
fn recentre(p: DVec3, origin: DVec3) -> Vec3 {
    (p - origin).as_vec3()
}
