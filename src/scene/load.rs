//! Scene loading: a `docs/scenes.md` file and the command-line overrides become a validated,
//! re-centred [`World`].
//!
//! Order: parse ([`super::file`]), apply overrides, validate every setting, material, shape
//! and light (every message names the file, the item and the value; docs/design.md §7), build the
//! shapes in f64 ([`super::mesh`]), re-centre on the f64 bounding-box centre, and only then
//! convert to f32. Nothing non-finite reaches a table.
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
//! Limits (the `MAX_*` constants here and in [`super::mesh`]) reject a count before anything
//! is allocated for it, so a typo such as `count = 4000000000` is a message, not an
//! out-of-memory abort hours into a render.

use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt::{self, Display};
use std::path::{Path, PathBuf};

use glam::{DVec3, Vec3};

use super::file::{LightFile, MaterialFile, MethodFile, SceneFile, ShapeFile, SpacingFile, parse_scene_file};
use super::irradiance::{self, SpacingRule};
use super::mesh::{self, Mesh, Transform};
use super::{
    Camera, EnvMap, JbIrradiance, Light, Material, MaterialKind, Method, MethodSettings, Object, Overrides,
    RenderSettings, VplSettings, World,
};
use crate::error::{Error, Result};
use crate::physics::{Dipole, find_preset, preset_names};
use crate::tables::triangles::TriangleTable;

/// Largest scene file read, bytes (64 MiB): scenes are short; meshes live in their own files.
pub const MAX_SCENE_BYTES: u64 = 64 << 20;
/// Largest image side, pixels.
pub const MAX_IMAGE_SIDE: u32 = 1 << 16;
/// Largest `width × height × spp` (2²⁸): the shading table holds one row per sample.
pub const MAX_SHADING_POINTS: u64 = 1 << 28;
/// Largest `vpls.count` (2²⁴).
pub const MAX_VPLS: u32 = 1 << 24;
/// Largest `vpls.bounces`: a cap against typos; 64 bounces at albedo 0.9 leave 0.1% of the flux.
pub const MAX_BOUNCES: u32 = 64;
/// Largest `irradiance.count` (2²⁵).
pub const MAX_IRRADIANCE_POINTS: u32 = 1 << 25;
/// Largest `method.max_cut` (2²⁴ triplets per pixel).
pub const MAX_CUT: u32 = 1 << 24;

/// Index of refraction without a preset (docs/scenes.md).
pub const DEFAULT_ETA: f64 = 1.3;
/// Diffuse albedo when `albedo` is not given (docs/scenes.md gives none): a light grey that still
/// shows interreflection.
pub const DEFAULT_ALBEDO: [f64; 3] = [0.8; 3];
/// Emitter radiance when `radiance` is not given.
pub const DEFAULT_RADIANCE: [f64; 3] = [1.0; 3];
/// A light's power (intensity, irradiance, environment radiance) when not given.
pub const DEFAULT_LIGHT_POWER: [f64; 3] = [1.0; 3];
/// Spot half-angle when not given, degrees.
pub const DEFAULT_SPOT_ANGLE: f64 = 30.0;

const TRANSLUCENT_KEYS: &[&str] = &["preset", "sigma_s_prime", "sigma_a", "eta", "mm_per_unit"];
const DIFFUSE_KEYS: &[&str] = &["albedo"];
const EMITTER_KEYS: &[&str] = &["radiance"];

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

/// Where a value came from, for the message: a key of the file or a command-line flag.
#[derive(Clone, Copy)]
enum At<'a> {
    Key(&'a str),
    Flag(&'a str),
}

/// Formats a vector as written in TOML, so the message shows the value the user typed.
struct V<'a>(&'a [f64]);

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

/// A light whose position is still f64 in file coordinates, until the origin is known.
enum PendingLight {
    Point {
        position: DVec3,
        intensity: [f32; 3],
    },
    Spot {
        position: DVec3,
        direction: Vec3,
        cos_angle: f32,
        intensity: [f32; 3],
    },
    /// Lights without a position.
    Other(Light),
}

/// A shape built in f64, before re-centring.
struct Built {
    name: String,
    material: u32,
    mesh: Mesh,
}

struct Loader<'a> {
    path: &'a Path,
    dir: PathBuf,
    warnings: Vec<String>,
    /// Every mesh and map file opened, in order (a `RefCell` because the readers take `&self`).
    inputs: RefCell<Vec<PathBuf>>,
}

impl Loader<'_> {
    fn err(&self, at: At<'_>, detail: impl Display) -> Error {
        match at {
            At::Key(item) => Error::input(self.path, item, detail),
            At::Flag(flag) => Error::usage(format!("{flag}: {detail}")),
        }
    }

    fn warn(&mut self, item: impl Display, detail: impl Display) {
        self.warnings.push(format!("{}: {item}: {detail}", self.path.display()));
    }

    /// A finite number that also fits in f32 (everything ends up in f32 tables).
    fn finite(&self, item: &str, v: f64) -> Result<f64> {
        if v.is_finite() && (v as f32).is_finite() {
            Ok(v)
        } else {
            Err(self.err(At::Key(item), format!("{v} is not a finite number in the f32 range")))
        }
    }

    fn finite3(&self, item: &str, v: [f64; 3]) -> Result<DVec3> {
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
    fn rgb(&self, item: &str, v: [f64; 3], max: Option<f64>) -> Result<[f32; 3]> {
        self.finite3(item, v)?;
        let ok = v.iter().all(|&c| c >= 0.0 && max.is_none_or(|m| c <= m));
        if !ok {
            let range = max.map_or_else(|| ">= 0".to_string(), |m| format!("in [0, {m}]"));
            return Err(self.err(At::Key(item), format!("{}: every component must be {range}", V(&v))));
        }
        Ok(v.map(|c| c as f32))
    }

    /// A count from the file or its flag, in `[min, max]`.
    fn count(&self, key: &str, flag: &str, file: u32, over: Option<u32>, min: u32, max: u32) -> Result<u32> {
        let (v, at) = match over {
            Some(v) => (v, At::Flag(flag)),
            None => (file, At::Key(key)),
        };
        if v < min || v > max {
            return Err(self.err(at, format!("{v} must be in [{min}, {max}]")));
        }
        Ok(v)
    }

    /// `irradiance.spacing`: absent or `"auto"`, `"<k> zr"`, or a positive number of scene units.
    fn spacing(&self, v: Option<&SpacingFile>) -> Result<SpacingRule> {
        let key = At::Key("irradiance.spacing");
        let positive = |x: f64| x.is_finite() && x > 0.0;
        match v {
            None => Ok(SpacingRule::ZrMultiple {
                factor: irradiance::AUTO_SPACING_ZR,
                auto: true,
            }),
            Some(SpacingFile::Number(x)) if positive(*x) => Ok(SpacingRule::Units(*x)),
            Some(SpacingFile::Number(x)) => Err(self.err(key, format!("{x} must be finite and > 0"))),
            Some(SpacingFile::Text(t)) => {
                let t = t.trim();
                if t == "auto" {
                    return Ok(SpacingRule::ZrMultiple {
                        factor: irradiance::AUTO_SPACING_ZR,
                        auto: true,
                    });
                }
                let k = t.strip_suffix("zr").map(str::trim).and_then(|k| k.parse::<f64>().ok());
                match k {
                    Some(k) if positive(k) => Ok(SpacingRule::ZrMultiple { factor: k, auto: false }),
                    _ => Err(self.err(
                        key,
                        format!("\"{t}\" must be \"auto\", a positive number of scene units, or \"<k> zr\" with k > 0"),
                    )),
                }
            }
        }
    }

    /// A real in the open interval `(lo, hi)` (`hi = ∞` for a lower bound only).
    fn open(&self, key: &str, flag: &str, file: f64, over: Option<f64>, lo: f64, hi: f64) -> Result<f64> {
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

    fn load(mut self, f: &SceneFile, ov: &Overrides) -> Result<World> {
        let render = self.render(f, ov)?;
        let method = self.method(f, ov)?;
        let vpl_count = self.count("vpls.count", "--vpls", f.vpls.count, ov.vpls, 1, MAX_VPLS)?;
        let bounces = self.count("vpls.bounces", "", f.vpls.bounces, None, 0, MAX_BOUNCES)?;
        let clamp = self.finite("vpls.clamp", f.vpls.clamp)?;
        if clamp < 0.0 {
            return Err(self.err(At::Key("vpls.clamp"), format!("{clamp} must be >= 0")));
        }
        let irradiance_override = match ov.irradiance_points {
            Some(n) => Some(self.count("", "--irradiance-points", 0, Some(n), 1, MAX_IRRADIANCE_POINTS)?),
            None => None,
        };
        let irradiance_cap = match f.irradiance.count {
            Some(n) => Some(self.count("irradiance.count", "", n, None, 1, MAX_IRRADIANCE_POINTS)?),
            None => None,
        };
        let spacing_rule = self.spacing(f.irradiance.spacing.as_ref())?;
        let (eye, target, up, fov) = self.camera(f)?;
        let materials = self.materials(&f.materials)?;
        let built = self.shapes(&f.shapes, &materials)?;
        let lights = self.lights(&f.lights)?;

        let has_emitter = built
            .iter()
            .any(|b| matches!(materials[b.material as usize].kind, MaterialKind::Emitter { .. }));
        if lights.is_empty() && !has_emitter {
            self.warn("lights", "no lights and no emitter shapes: the image will be black");
        }

        // Re-centre (docs/design.md §7): the f64 box of every transformed triangle; its centre becomes
        // the origin, so f32 spends its precision where the geometry is.
        let f64_bounds = built
            .iter()
            .filter_map(|b| mesh::bounds(&b.mesh.tris))
            .reduce(|(a0, a1), (b0, b1)| (a0.min(b0), a1.max(b1)));
        let origin = match f64_bounds {
            Some((lo, hi)) => 0.5 * (lo + hi),
            None => target,
        };
        let to_f32 = |p: DVec3| (p - origin).as_vec3();

        let mut tris = TriangleTable::default();
        let mut objects = Vec::with_capacity(built.len());
        for b in built {
            let object = objects.len() as u32;
            let first = tris.len() as u32;
            let mut area = 0.0;
            let mut collapsed = 0usize;
            for (k, t) in b.mesh.tris.iter().enumerate() {
                let [v0, v1, v2] = t.map(to_f32);
                if !(v0.is_finite() && v1.is_finite() && v2.is_finite()) {
                    return Err(self.err(
                        At::Key(&b.name),
                        format!(
                            "vertex {} is beyond the f32 range after re-centring on {}",
                            V(&t[0].to_array()),
                            V(&origin.to_array())
                        ),
                    ));
                }
                // A sliver that survived the f64 test can still collapse in f32; the table
                // promises every triangle a positive area.
                // From the f32 vertices, in f64 (as the table computes it): an f32 |cross|
                // overflows or underflows at scene scales of ~1e9 and ~1e-13.
                let a = (0.5 * crate::tables::triangles::cross_f64(v0, v1, v2).length()) as f32;
                if !(a.is_finite() && a > 0.0) {
                    collapsed += 1;
                    continue;
                }
                tris.push_shaded(v0, v1, v2, b.mesh.normals.as_ref().map(|n| n[k]), object);
                area += mesh::tri_area(t);
            }
            let count = tris.len() as u32 - first;
            if collapsed > 0 {
                self.warn(
                    &b.name,
                    format!("skipped {collapsed} triangles that are degenerate in f32"),
                );
            }
            if count == 0 {
                return Err(self.err(At::Key(&b.name), "no triangles left after removing degenerate ones"));
            }
            objects.push(Object {
                name: b.name,
                material: b.material,
                first_tri: first,
                tri_count: count,
                area,
            });
        }

        let (bounds_min, bounds_max) = if tris.is_empty() {
            (Vec3::splat(-0.5), Vec3::splat(0.5))
        } else {
            // From the f32 vertices themselves, so the box contains them exactly.
            tris.v0
                .iter()
                .chain(&tris.v1)
                .chain(&tris.v2)
                .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(*v), hi.max(*v))
                })
        };
        let diagonal = f64::from((bounds_max - bounds_min).length());
        let clamp = if clamp == 0.0 { 0.01 * diagonal } else { clamp } as f32;
        if !(clamp.is_finite() && clamp > 0.0) {
            return Err(self.err(
                At::Key("vpls.clamp"),
                format!("resolves to {clamp}, which is not a positive f32"),
            ));
        }

        let camera = Camera {
            eye: to_f32(eye),
            target: to_f32(target),
            up: up.normalize().as_vec3(),
            fov_deg: fov as f32,
        };
        if !(camera.eye.is_finite() && camera.target.is_finite()) || camera.eye == camera.target {
            return Err(self.err(
                At::Key("camera"),
                format!(
                    "eye {} and target {} cannot be told apart in f32 after re-centring on {}",
                    V(&eye.to_array()),
                    V(&target.to_array()),
                    V(&origin.to_array())
                ),
            ));
        }
        let lights = lights
            .into_iter()
            .map(|l| match l {
                PendingLight::Point { position, intensity } => Light::Point {
                    position: to_f32(position),
                    intensity,
                },
                PendingLight::Spot {
                    position,
                    direction,
                    cos_angle,
                    intensity,
                } => Light::Spot {
                    position: to_f32(position),
                    direction,
                    cos_angle,
                    intensity,
                },
                PendingLight::Other(light) => light,
            })
            .collect::<Vec<_>>();
        if let Some(i) = lights.iter().position(|l| match l {
            Light::Point { position, .. } | Light::Spot { position, .. } => !position.is_finite(),
            _ => false,
        }) {
            return Err(self.err(
                At::Key(&format!("lights[{i}]: position")),
                "too far from the scene to be represented in f32 after re-centring",
            ));
        }

        let (irradiance, capped) = irradiance::plan(
            spacing_rule,
            irradiance_override,
            irradiance_cap,
            MAX_IRRADIANCE_POINTS,
            &materials,
            &objects,
        );
        if let Some(w) = capped {
            self.warn("irradiance", w);
        }
        // `--irradiance-points N` means N, also where no object is translucent to take them.
        let irradiance_count = match irradiance_override {
            Some(n) if irradiance.total() == 0 => n,
            _ => irradiance.total().min(u64::from(MAX_IRRADIANCE_POINTS)) as u32,
        };
        let world = World {
            source: self.path.to_path_buf(),
            render,
            camera,
            vpls: VplSettings {
                count: vpl_count,
                bounces,
                clamp,
            },
            irradiance_count,
            irradiance,
            method,
            materials,
            objects,
            tris,
            lights,
            origin,
            bounds_min,
            bounds_max,
            warnings: self.warnings,
            inputs: self.inputs.into_inner(),
        };
        debug_assert!(world.tris.validate().is_ok(), "{:?}", world.tris.validate());
        Ok(world)
    }

    fn render(&self, f: &SceneFile, ov: &Overrides) -> Result<RenderSettings> {
        let r = &f.render;
        let width = self.count("render.width", "--width", r.width, ov.width, 1, MAX_IMAGE_SIDE)?;
        let height = self.count("render.height", "--height", r.height, ov.height, 1, MAX_IMAGE_SIDE)?;
        let spp = self.count("render.spp", "--spp", r.spp, ov.spp, 1, u32::MAX)?;
        let samples = u64::from(width) * u64::from(height) * u64::from(spp);
        if samples > MAX_SHADING_POINTS {
            return Err(self.err(
                At::Key("render"),
                format!(
                    "width × height × spp = {width} × {height} × {spp} = {samples} shading points, \
                     more than the limit of {MAX_SHADING_POINTS}"
                ),
            ));
        }
        Ok(RenderSettings {
            width,
            height,
            spp,
            seed: ov.seed.unwrap_or(r.seed),
        })
    }

    fn method(&self, f: &SceneFile, ov: &Overrides) -> Result<MethodSettings> {
        let m = &f.method;
        let (name, at) = match &ov.method {
            Some(n) => (n.as_str(), At::Flag("--method")),
            None => (m.name.as_str(), At::Key("method.name")),
        };
        let method = Method::parse(name).ok_or_else(|| {
            self.err(
                at,
                format!("unknown method \"{name}\"; expected one of auto, triplet, reference, jensen-buhler"),
            )
        })?;
        Ok(MethodSettings {
            method,
            epsilon: self.open("method.epsilon", "--epsilon", m.epsilon, ov.epsilon, 0.0, 1.0)?,
            alpha: self.open("method.alpha", "--alpha", m.alpha, ov.alpha, 0.0, 1.0)?,
            max_error: self.open(
                "method.max_error",
                "--max-error",
                m.max_error,
                ov.max_error,
                0.0,
                f64::INFINITY,
            )?,
            max_cut: self.count("method.max_cut", "--max-cut", m.max_cut, ov.max_cut, 1, MAX_CUT)?,
            irradiance: self.jb_irradiance(m, ov)?,
            lightcut_error: self.open(
                "method.lightcut_error",
                "--lightcut-error",
                m.lightcut_error,
                ov.lightcut_error,
                0.0,
                1.0,
            )?,
        })
    }

    /// `[method] irradiance` or `--jb-irradiance`.
    fn jb_irradiance(&self, m: &MethodFile, ov: &Overrides) -> Result<JbIrradiance> {
        let (name, at) = match &ov.jb_irradiance {
            Some(n) => (n.as_str(), At::Flag("--jb-irradiance")),
            None => (m.irradiance.as_str(), At::Key("method.irradiance")),
        };
        JbIrradiance::parse(name)
            .ok_or_else(|| self.err(at, format!("unknown irradiance \"{name}\"; expected lightcut or exact")))
    }

    /// Eye, target, unit up and fov, in the file's coordinates (re-centred later).
    fn camera(&self, f: &SceneFile) -> Result<(DVec3, DVec3, DVec3, f64)> {
        let c = &f.camera;
        let eye = self.finite3("camera.eye", c.eye)?;
        let target = self.finite3("camera.target", c.target)?;
        let up = self.finite3("camera.up", c.up)?;
        let fov = self.finite("camera.fov", c.fov)?;
        if !(fov > 0.0 && fov < 180.0) {
            return Err(self.err(At::Key("camera.fov"), format!("{fov} must be in (0, 180) degrees")));
        }
        let view = target - eye;
        if view.length_squared() == 0.0 || !view.is_finite() {
            return Err(self.err(At::Key("camera"), format!("eye and target are both {}", V(&c.eye))));
        }
        if up.length_squared() == 0.0 {
            return Err(self.err(At::Key("camera.up"), "[0, 0, 0] has no direction"));
        }
        // sin of the angle between up and the view: below 1e-6 the camera frame is undefined.
        if up.normalize().cross(view.normalize()).length() < 1e-6 {
            return Err(self.err(
                At::Key("camera.up"),
                format!("{} is parallel to the view direction {}", V(&c.up), V(&view.to_array())),
            ));
        }
        Ok((eye, target, up, fov))
    }

    fn materials(&self, list: &[MaterialFile]) -> Result<Vec<Material>> {
        let mut seen: HashMap<&str, usize> = HashMap::new();
        let mut out = Vec::with_capacity(list.len());
        for (i, m) in list.iter().enumerate() {
            let label = match &m.name {
                Some(n) => format!("materials[{i}] \"{n}\""),
                None => format!("materials[{i}]"),
            };
            let name = match m.name.as_deref() {
                None => return Err(self.err(At::Key(&label), "name is required")),
                Some("") => return Err(self.err(At::Key(&label), "name must not be empty")),
                Some(n) => n,
            };
            if let Some(j) = seen.insert(name, i) {
                return Err(self.err(
                    At::Key(&label),
                    format!("name \"{name}\" is already used by materials[{j}]"),
                ));
            }
            let kind = m
                .kind
                .as_deref()
                .ok_or_else(|| self.err(At::Key(&label), "type is required (translucent, diffuse or emitter)"))?;
            let allowed = match kind {
                "translucent" => TRANSLUCENT_KEYS,
                "diffuse" => DIFFUSE_KEYS,
                "emitter" => EMITTER_KEYS,
                other => {
                    return Err(self.err(
                        At::Key(&format!("{label}: type")),
                        format!("unknown type \"{other}\"; expected translucent, diffuse or emitter"),
                    ));
                }
            };
            if let Some(key) = m.present_keys().into_iter().find(|k| !allowed.contains(k)) {
                return Err(self.err(
                    At::Key(&format!("{label}: {key}")),
                    format!(
                        "not a key of a {kind} material (its keys: {}){}",
                        allowed.join(", "),
                        crate::error::did_you_mean(key, allowed)
                    ),
                ));
            }
            let item = |key: &str| format!("{label}: {key}");
            let kind = match kind {
                "translucent" => self.translucent(m, &label)?,
                "diffuse" => MaterialKind::Diffuse {
                    albedo: self.rgb(&item("albedo"), m.albedo.unwrap_or(DEFAULT_ALBEDO), Some(1.0))?,
                },
                _ => MaterialKind::Emitter {
                    radiance: self.rgb(&item("radiance"), m.radiance.unwrap_or(DEFAULT_RADIANCE), None)?,
                },
            };
            out.push(Material {
                name: name.to_string(),
                kind,
            });
        }
        Ok(out)
    }

    /// A preset (case-insensitive) and/or explicit coefficients; explicit keys win.
    fn translucent(&self, m: &MaterialFile, label: &str) -> Result<MaterialKind> {
        let item = |key: &str| format!("{label}: {key}");
        let preset = match &m.preset {
            Some(p) => Some(find_preset(p).ok_or_else(|| {
                self.err(
                    At::Key(&item("preset")),
                    format!("unknown preset \"{p}\"; expected one of {}", preset_names()),
                )
            })?),
            None => None,
        };
        let missing = |key: &str| {
            self.err(
                At::Key(label),
                format!("{key} is required without a preset (give a preset, or both sigma_s_prime and sigma_a)"),
            )
        };
        let s = m
            .sigma_s_prime
            .or(preset.map(|p| p.sigma_s_prime))
            .ok_or_else(|| missing("sigma_s_prime"))?;
        let a = m
            .sigma_a
            .or(preset.map(|p| p.sigma_a))
            .ok_or_else(|| missing("sigma_a"))?;
        self.finite3(&item("sigma_s_prime"), s)?;
        self.finite3(&item("sigma_a"), a)?;
        if a.iter().any(|&c| c < 0.0) {
            return Err(self.err(
                At::Key(&item("sigma_a")),
                format!("{}: every component must be >= 0", V(&a)),
            ));
        }
        if s.iter().any(|&c| c < 0.0) {
            return Err(self.err(
                At::Key(&item("sigma_s_prime")),
                format!("{}: every component must be >= 0", V(&s)),
            ));
        }
        if let Some(c) = (0..3).find(|&c| s[c] + a[c] <= 0.0) {
            return Err(self.err(
                At::Key(label),
                format!(
                    "sigma_s_prime {} + sigma_a {} is 0 in channel {c}: the material must scatter or absorb",
                    V(&s),
                    V(&a)
                ),
            ));
        }
        let eta = self.finite(&item("eta"), m.eta.or(preset.map(|p| p.eta)).unwrap_or(DEFAULT_ETA))?;
        if !(1.0..=3.0).contains(&eta) {
            return Err(self.err(At::Key(&item("eta")), format!("{eta} must be in [1, 3]")));
        }
        let mm = self.finite(&item("mm_per_unit"), m.mm_per_unit.unwrap_or(1.0))?;
        if mm <= 0.0 {
            return Err(self.err(At::Key(&item("mm_per_unit")), format!("{mm} must be > 0")));
        }
        let dipole = Dipole::new(s.map(|c| c * mm), a.map(|c| c * mm), eta).map_err(|e| self.err(At::Key(label), e))?;
        Ok(MaterialKind::Translucent {
            sigma_s_prime_mm: s,
            sigma_a_mm: a,
            eta,
            mm_per_unit: mm,
            dipole,
        })
    }

    fn shapes(&mut self, list: &[ShapeFile], materials: &[Material]) -> Result<Vec<Built>> {
        let index: HashMap<&str, u32> = materials
            .iter()
            .enumerate()
            .map(|(i, m)| (m.name.as_str(), i as u32))
            .collect();
        let mut total = 0usize;
        let mut out = Vec::with_capacity(list.len());
        for (i, s) in list.iter().enumerate() {
            let given: Vec<&str> = [
                ("mesh", s.mesh.is_some()),
                ("obj", s.obj.is_some()),
                ("quad", s.quad.is_some()),
                ("sphere", s.sphere.is_some()),
                ("box", s.cuboid.is_some()),
                ("disk", s.disk.is_some()),
            ]
            .into_iter()
            .filter_map(|(k, p)| p.then_some(k))
            .collect();
            let key = format!("shapes[{i}]");
            if given.len() != 1 {
                return Err(self.err(
                    At::Key(&key),
                    format!(
                        "give exactly one of mesh, obj, quad, sphere, box, disk (found {})",
                        if given.is_empty() {
                            "none".to_string()
                        } else {
                            given.join(", ")
                        }
                    ),
                ));
            }
            let name = match s.mesh.as_ref().or(s.obj.as_ref()) {
                Some(p) => format!("shapes[{i}] ({p})"),
                None => format!("shapes[{i}] ({})", given[0]),
            };
            let mat_name = s
                .material
                .as_deref()
                .ok_or_else(|| self.err(At::Key(&format!("{key}.material")), "missing (required)"))?;
            let material = *index.get(mat_name).ok_or_else(|| {
                let defined: Vec<&str> = materials.iter().map(|m| m.name.as_str()).collect();
                self.err(
                    At::Key(&format!("{key}.material")),
                    format!(
                        "undefined material \"{mat_name}\" (defined: {})",
                        if defined.is_empty() {
                            "none".to_string()
                        } else {
                            defined.join(", ")
                        }
                    ),
                )
            })?;
            let scale = self.finite(&format!("{key}.scale"), s.scale)?;
            if scale <= 0.0 {
                return Err(self.err(
                    At::Key(&format!("{key}.scale")),
                    format!("{scale} must be > 0 (a mirror would turn normals inside out)"),
                ));
            }
            let transform = Transform {
                scale,
                rotate_y_deg: self.finite(&format!("{key}.rotate_y"), s.rotate_y)?,
                translate: self.finite3(&format!("{key}.translate"), s.translate)?,
            };

            let mut shape = self.geometry(s, &key)?;
            if total + shape.tris.len() > mesh::MAX_TRIANGLES {
                return Err(self.err(
                    At::Key(&name),
                    format!("the scene has more than {} triangles", mesh::MAX_TRIANGLES),
                ));
            }
            shape.transform(transform.linear(), transform.translate);
            if let Some(m) = &s.matrix {
                let (linear, translate) = self.matrix(&format!("{key}.matrix"), m)?;
                shape.transform(linear, translate);
            }
            if let Some(v) = shape.tris.iter().flatten().find(|v| !v.is_finite()) {
                return Err(self.err(
                    At::Key(&name),
                    format!("the transform takes a vertex to {}", V(&v.to_array())),
                ));
            }
            let before = shape.tris.len();
            let removed = shape.remove_degenerate();
            if shape.tris.is_empty() {
                return Err(self.err(
                    At::Key(&name),
                    format!("no triangles left: all {before} are degenerate"),
                ));
            }
            if removed > 0 {
                self.warn(&name, format!("skipped {removed} degenerate triangles of {before}"));
            }
            match materials[material as usize].kind {
                MaterialKind::Translucent { .. } => {
                    let flipped = shape.repair_winding();
                    if flipped > 0 {
                        self.warn(
                            &name,
                            format!(
                                "winding repaired: flipped {flipped} of {} triangles to make it consistent and outward",
                                shape.tris.len()
                            ),
                        );
                    }
                }
                MaterialKind::Emitter { .. } => {
                    let area = mesh::total_area(&shape.tris);
                    if !(area.is_finite() && area > 0.0) {
                        return Err(self.err(At::Key(&name), format!("emitter of area {area}")));
                    }
                }
                MaterialKind::Diffuse { .. } => {}
            }
            total += shape.tris.len();
            out.push(Built {
                name,
                material,
                mesh: shape,
            });
        }
        Ok(out)
    }

    /// A `matrix` key: three finite rows `[a, b, c, t]` whose linear part is invertible.
    fn matrix(&self, item: &str, m: &[[f64; 4]; 3]) -> Result<(glam::DMat3, DVec3)> {
        for row in m {
            if !row.iter().all(|c| c.is_finite()) {
                return Err(self.err(At::Key(item), format!("row {} is not finite", V(row))));
            }
        }
        let linear = glam::DMat3::from_cols(
            DVec3::new(m[0][0], m[1][0], m[2][0]),
            DVec3::new(m[0][1], m[1][1], m[2][1]),
            DVec3::new(m[0][2], m[1][2], m[2][2]),
        );
        let det = linear.determinant();
        // Relative to the size of the entries: a matrix that squashes space to a plane (or
        // nearly) has no inverse for its normals and would leave only degenerate triangles.
        let scale = linear.to_cols_array().iter().fold(0.0f64, |a, c| a.max(c.abs()));
        if !(det.is_finite() && det.abs() > 1e-12 * scale.powi(3)) {
            return Err(self.err(
                At::Key(item),
                format!("its 3×3 part has determinant {det}: it flattens the shape"),
            ));
        }
        Ok((linear, DVec3::new(m[0][3], m[1][3], m[2][3])))
    }

    /// The untransformed triangles of one shape.
    fn geometry(&self, s: &ShapeFile, key: &str) -> Result<Mesh> {
        for (file, which) in [(&s.mesh, "mesh"), (&s.obj, "obj")] {
            let Some(file) = file else { continue };
            let item = format!("{key}.{which}");
            if file.is_empty() {
                return Err(self.err(At::Key(&item), "empty path"));
            }
            let full = self.dir.join(file);
            self.inputs.borrow_mut().push(full.clone());
            // `obj =` keeps meaning OBJ whatever the extension; `mesh =` goes by extension.
            let read = if which == "obj" {
                mesh::read_obj(&full)
            } else {
                mesh::read_mesh(&full)
            };
            return read.map_err(|e| self.err(At::Key(&item), e.message));
        }
        if let Some(q) = &s.quad {
            let center = self.finite3(&format!("{key}.quad.center"), q.center)?;
            let normal = self.finite3(&format!("{key}.quad.normal"), q.normal)?;
            if normal.length_squared() == 0.0 {
                return Err(self.err(At::Key(&format!("{key}.quad.normal")), "[0, 0, 0] has no direction"));
            }
            let size = q.size;
            if !size.iter().all(|c| c.is_finite() && *c > 0.0) {
                return Err(self.err(
                    At::Key(&format!("{key}.quad.size")),
                    format!("{}: both sides must be finite and > 0", V(&size)),
                ));
            }
            return Ok(Mesh::flat(mesh::quad(center, normal.normalize(), size)));
        }
        if let Some(sp) = &s.sphere {
            let center = self.finite3(&format!("{key}.sphere.center"), sp.center)?;
            let radius = self.finite(&format!("{key}.sphere.radius"), sp.radius)?;
            if radius <= 0.0 {
                return Err(self.err(
                    At::Key(&format!("{key}.sphere.radius")),
                    format!("{radius} must be > 0"),
                ));
            }
            return Ok(Mesh::flat(mesh::sphere(center, radius)));
        }
        if let Some(b) = &s.cuboid {
            let min = self.finite3(&format!("{key}.box.min"), b.min)?;
            let max = self.finite3(&format!("{key}.box.max"), b.max)?;
            if !min.cmplt(max).all() {
                return Err(self.err(
                    At::Key(&format!("{key}.box")),
                    format!("min {} must be below max {} on every axis", V(&b.min), V(&b.max)),
                ));
            }
            return Ok(Mesh::flat(mesh::cuboid(min, max)));
        }
        if let Some(d) = &s.disk {
            let center = self.finite3(&format!("{key}.disk.center"), d.center)?;
            let normal = self.finite3(&format!("{key}.disk.normal"), d.normal)?;
            if normal.length_squared() == 0.0 {
                return Err(self.err(At::Key(&format!("{key}.disk.normal")), "[0, 0, 0] has no direction"));
            }
            let radius = self.finite(&format!("{key}.disk.radius"), d.radius)?;
            if radius <= 0.0 {
                return Err(self.err(At::Key(&format!("{key}.disk.radius")), format!("{radius} must be > 0")));
            }
            return Ok(Mesh::flat(mesh::disk(center, normal.normalize(), radius)));
        }
        Err(self.err(At::Key(key), "no geometry"))
    }

    /// Validated lights, positions still in file coordinates.
    fn lights(&self, list: &[LightFile]) -> Result<Vec<PendingLight>> {
        let mut out = Vec::with_capacity(list.len());
        for (i, l) in list.iter().enumerate() {
            let kind = l.kind.as_deref().ok_or_else(|| {
                self.err(
                    At::Key(&format!("lights[{i}]")),
                    "type is required (point, spot, directional or environment)",
                )
            })?;
            let label = format!("lights[{i}] ({kind})");
            let allowed: &[&str] = match kind {
                "point" => &["position", "intensity"],
                "spot" => &["position", "direction", "angle", "intensity"],
                "directional" => &["direction", "irradiance"],
                "environment" => &["radiance", "map", "u_offset"],
                other => {
                    return Err(self.err(
                        At::Key(&format!("lights[{i}].type")),
                        format!("unknown type \"{other}\"; expected point, spot, directional or environment"),
                    ));
                }
            };
            if let Some(key) = l.present_keys().into_iter().find(|k| !allowed.contains(k)) {
                return Err(self.err(
                    At::Key(&format!("{label}: {key}")),
                    format!(
                        "not a key of a {kind} light (its keys: {}){}",
                        allowed.join(", "),
                        crate::error::did_you_mean(key, allowed)
                    ),
                ));
            }
            let item = |key: &str| format!("{label}: {key}");
            let position = || self.finite3(&item("position"), l.position.unwrap_or([0.0; 3]));
            let direction = || -> Result<Vec3> {
                let d = l.direction.unwrap_or([0.0, -1.0, 0.0]);
                let v = self.finite3(&item("direction"), d)?;
                if v.length_squared() == 0.0 {
                    return Err(self.err(At::Key(&item("direction")), "[0, 0, 0] has no direction"));
                }
                Ok(v.normalize().as_vec3())
            };
            let power = |key: &str, v: Option<[f64; 3]>| self.rgb(&item(key), v.unwrap_or(DEFAULT_LIGHT_POWER), None);
            let light = match kind {
                "point" => PendingLight::Point {
                    position: position()?,
                    intensity: power("intensity", l.intensity)?,
                },
                "spot" => {
                    let angle = self.finite(&item("angle"), l.angle.unwrap_or(DEFAULT_SPOT_ANGLE))?;
                    if !(angle > 0.0 && angle <= 180.0) {
                        return Err(self.err(At::Key(&item("angle")), format!("{angle} must be in (0, 180] degrees")));
                    }
                    PendingLight::Spot {
                        position: position()?,
                        direction: direction()?,
                        cos_angle: angle.to_radians().cos() as f32,
                        intensity: power("intensity", l.intensity)?,
                    }
                }
                "directional" => PendingLight::Other(Light::Directional {
                    direction: direction()?,
                    irradiance: power("irradiance", l.irradiance)?,
                }),
                _ => PendingLight::Other(Light::Environment {
                    map: self.environment(l, &label)?,
                }),
            };
            out.push(light);
        }
        Ok(out)
    }

    fn environment(&self, l: &LightFile, label: &str) -> Result<EnvMap> {
        match (&l.radiance, &l.map) {
            (Some(_), Some(_)) => Err(self.err(At::Key(label), "give radiance (a constant) or map (an EXR), not both")),
            (_, Some(map)) => {
                let item = format!("{label}: map");
                let full = self.dir.join(map);
                // A device or FIFO could block or never end; a map is always a regular file.
                if full.exists() && !full.is_file() {
                    return Err(self.err(At::Key(&item), format!("{}: not a regular file", full.display())));
                }
                self.inputs.borrow_mut().push(full.clone());
                let img = crate::output::exr::read_exr(&full).map_err(|e| self.err(At::Key(&item), e.message))?;
                if img.width == 0 || img.height == 0 || img.width.checked_mul(img.height) != Some(img.rgb.len()) {
                    return Err(self.err(
                        At::Key(&item),
                        format!(
                            "{}: {}×{} image with {} pixels",
                            full.display(),
                            img.width,
                            img.height,
                            img.rgb.len()
                        ),
                    ));
                }
                if let Some(k) = img
                    .rgb
                    .iter()
                    .position(|p| !p.iter().all(|c| c.is_finite() && *c >= 0.0))
                {
                    let p = img.rgb[k];
                    return Err(self.err(
                        At::Key(&item),
                        format!(
                            "{}: pixel ({}, {}) is [{}, {}, {}]; radiance must be finite and >= 0",
                            full.display(),
                            k % img.width,
                            k / img.width,
                            p[0],
                            p[1],
                            p[2]
                        ),
                    ));
                }
                let mut rgb = img.rgb;
                if let Some(off) = l.u_offset {
                    let off = self.finite(&format!("{label}: u_offset"), off)?;
                    // Whole columns only: a map turned by a fraction of a pixel would have to be
                    // resampled. The nearest column is at most half a pixel off.
                    let w = img.width;
                    let shift = ((off.rem_euclid(1.0) * w as f64).round() as usize) % w;
                    if shift > 0 {
                        for row in rgb.chunks_exact_mut(w) {
                            row.rotate_left(shift);
                        }
                    }
                }
                Ok(EnvMap {
                    width: img.width,
                    height: img.height,
                    rgb,
                })
            }
            (_, None) if l.u_offset.is_some() => {
                Err(self.err(At::Key(label), "u_offset turns a map; this light has none"))
            }
            (radiance, None) => Ok(EnvMap {
                width: 1,
                height: 1,
                rgb: vec![self.rgb(
                    &format!("{label}: radiance"),
                    radiance.unwrap_or(DEFAULT_LIGHT_POWER),
                    None,
                )?],
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::file::tests::EXAMPLE;
    use crate::scene::mesh::tests::temp_dir;

    const CAMERA: &str = "[camera]\neye = [0, 0.5, 3]\ntarget = [0, 0.5, 0]\n";
    const UNIT_CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n";
    /// The cube's faces as quads, counter-clockwise from outside.
    const CUBE_FACES: [[u32; 4]; 6] = [
        [1, 4, 3, 2],
        [5, 6, 7, 8],
        [1, 2, 6, 5],
        [4, 8, 7, 3],
        [1, 5, 8, 4],
        [2, 3, 7, 6],
    ];

    fn cube_obj(flip_every_other: bool) -> String {
        let mut s = UNIT_CUBE_OBJ.to_string();
        for (i, f) in CUBE_FACES.iter().enumerate() {
            let [a, b, c, d] = *f;
            // Triangles, so that exactly half of them can be flipped.
            for (j, t) in [[a, b, c], [a, c, d]].iter().enumerate() {
                let t = if flip_every_other && (2 * i + j) % 2 == 0 {
                    [t[0], t[2], t[1]]
                } else {
                    *t
                };
                s += &format!("f {} {} {}\n", t[0], t[1], t[2]);
            }
        }
        s
    }

    /// [`cube_obj`] as binary PLY.
    fn cube_ply(flip_every_other: bool) -> Vec<u8> {
        let m = mesh::parse_obj(cube_obj(flip_every_other).as_bytes(), Path::new("c.obj")).unwrap();
        mesh::write_ply_binary_le(&m)
    }

    #[test]
    fn shape_mesh_key_reads_obj_and_ply_by_extension_alike() {
        let dir = temp_dir("meshkey");
        std::fs::write(dir.join("c.obj"), cube_obj(false)).unwrap();
        std::fs::write(dir.join("c.PLY"), cube_ply(false)).unwrap();
        std::fs::write(dir.join("c.stl"), cube_obj(false)).unwrap();
        let scene = |key: &str, file: &str| {
            format!(
                "{CAMERA}[[materials]]\nname = \"m\"\ntype = \"diffuse\"\n[[shapes]]\n{key} = \"{file}\"\nmaterial = \"m\"\n"
            )
        };
        let load = |text: String| {
            let p = dir.join("s.toml");
            std::fs::write(&p, text).unwrap();
            load_scene(&p, &Overrides::default())
        };
        let a = load(scene("obj", "c.obj")).unwrap();
        let b = load(scene("mesh", "c.obj")).unwrap();
        let c = load(scene("mesh", "c.PLY")).unwrap();
        assert_eq!(a.tris, b.tris);
        assert_eq!(a.tris, c.tris);
        let e = load(scene("mesh", "c.stl")).unwrap_err();
        assert!(
            e.message.contains("shapes[0].mesh") && e.message.contains("c.stl"),
            "{e}"
        );
        assert!(
            e.message.contains("\".stl\"") && e.message.contains(".obj or .ply"),
            "{e}"
        );
        let e = load(scene("mesh", "")).unwrap_err();
        assert!(e.message.contains("empty path"), "{e}");
        let e = load(format!("{}obj = \"c.obj\"\n", scene("mesh", "c.obj"))).unwrap_err();
        assert!(e.message.contains("found mesh, obj"), "{e}");
    }

    #[test]
    fn shape_matrix_maps_the_shape_and_keeps_a_mirrored_one_outward() {
        let base = format!("{CAMERA}[[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"marble\"\n");
        let shape = |m: &str| {
            format!("{base}[[shapes]]\nbox = {{ min = [0, 0, 0], max = [1, 1, 1] }}\nmaterial = \"m\"\nmatrix = {m}\n")
        };
        // A mirror in x with a stretch in y: volume 2, still outward (no repair warning).
        let w = load_text(&shape("[[-1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0]]")).unwrap();
        let tris: Vec<mesh::Tri> = (0..w.tris.len())
            .map(|t| [w.tris.v0[t], w.tris.v1[t], w.tris.v2[t]].map(|v| v.as_dvec3()))
            .collect();
        assert!((mesh::signed_volume(&tris, DVec3::ZERO) - 2.0).abs() < 1e-5);
        assert!(w.warnings.iter().all(|m| !m.contains("winding")), "{:?}", w.warnings);
        let e = load_text(&shape("[[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0]]")).unwrap_err();
        assert!(
            e.message.contains("shapes[0].matrix") && e.message.contains("determinant"),
            "{e}"
        );
        let e = load_text(&shape("[[1, 0, 0, nan], [0, 1, 0, 0], [0, 0, 1, 0]]")).unwrap_err();
        assert!(e.message.contains("not finite"), "{e}");
    }

    #[test]
    fn shape_disk_is_validated_and_faces_its_normal() {
        let base = format!("{CAMERA}[[materials]]\nname = \"m\"\ntype = \"emitter\"\n");
        let w = load_text(&format!(
            "{base}[[shapes]]\ndisk = {{ normal = [0, -1, 0], radius = 0.5 }}\nmaterial = \"m\"\n"
        ))
        .unwrap();
        assert_eq!(w.tris.len(), mesh::primitives::DISK_SEGMENTS as usize);
        assert!(w.tris.normal.iter().all(|n| n.y < -0.999));
        let e = load_text(&format!(
            "{base}[[shapes]]\ndisk = {{ radius = -1 }}\nmaterial = \"m\"\n"
        ))
        .unwrap_err();
        assert!(e.message.contains("disk.radius"), "{e}");
    }

    #[test]
    fn environment_u_offset_turns_the_map_by_whole_columns() {
        let dir = temp_dir("uoffset");
        let sky: Vec<[f32; 3]> = (0..8).map(|i| [i as f32, 0.0, 0.0]).collect();
        crate::output::exr::write_exr(&dir.join("sky.exr"), 4, 2, &sky, &[]).unwrap();
        let scene = |extra: &str| format!("{CAMERA}[[lights]]\ntype = \"environment\"\n{extra}\n");
        let load = |text: String| {
            let p = dir.join("s.toml");
            std::fs::write(&p, text).unwrap();
            load_scene(&p, &Overrides::default())
        };
        let w = load(scene("map = \"sky.exr\"\nu_offset = 0.25")).unwrap();
        let Light::Environment { map } = &w.lights[0] else {
            panic!()
        };
        // Column c reads the file's column c + 1 (a quarter of 4), wrapping, in every row.
        let red: Vec<f32> = map.rgb.iter().map(|p| p[0]).collect();
        assert_eq!(red, vec![1.0, 2.0, 3.0, 0.0, 5.0, 6.0, 7.0, 4.0]);
        let w = load(scene("map = \"sky.exr\"\nu_offset = -0.75")).unwrap();
        let Light::Environment { map: same } = &w.lights[0] else {
            panic!()
        };
        assert_eq!(same.rgb, map.rgb);
        let e = load(scene("radiance = [1, 1, 1]\nu_offset = 0.5")).unwrap_err();
        assert!(e.message.contains("u_offset turns a map"), "{e}");
    }

    /// Writes `scene` and the given files into a fresh directory and loads it.
    fn load_with(scene: &str, files: &[(&str, &str)]) -> Result<World> {
        let dir = temp_dir("load");
        for (name, text) in files {
            let p = dir.join(name);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        }
        let path = dir.join("scene.toml");
        std::fs::write(&path, scene).unwrap();
        load_scene(&path, &Overrides::default())
    }

    fn load_text(scene: &str) -> Result<World> {
        load_scene_str(scene, Path::new("test.toml"), &Overrides::default())
    }

    /// Asserts `scene` fails with a message naming the file and containing every `part`.
    fn rejects(scene: &str, parts: &[&str]) {
        let e = load_text(scene).expect_err("scene should be rejected");
        assert!(e.message.starts_with("test.toml: "), "{}", e.message);
        for p in parts {
            assert!(e.message.contains(p), "missing {p:?} in: {}", e.message);
        }
    }

    fn diffuse_box(extra_material: &str, shape: &str) -> String {
        format!("{CAMERA}[[materials]]\nname = \"m\"\n{extra_material}\n[[shapes]]\n{shape}\nmaterial = \"m\"\n")
    }

    fn translucent(keys: &str) -> String {
        diffuse_box(
            &format!("type = \"translucent\"\n{keys}"),
            "box = { min = [0, 0, 0], max = [1, 1, 1] }",
        )
    }

    #[test]
    fn scene_example_of_scenes_md_loads_with_every_key() {
        let dir = temp_dir("example");
        std::fs::create_dir_all(dir.join("meshes")).unwrap();
        std::fs::write(dir.join("meshes/bunny.ply"), cube_ply(false)).unwrap();
        let sky: Vec<[f32; 3]> = (0..8).map(|i| [i as f32, 1.0, 0.5]).collect();
        crate::output::exr::write_exr(&dir.join("sky.exr"), 4, 2, &sky, &[]).unwrap();
        let path = dir.join("scene.toml");
        std::fs::write(&path, EXAMPLE).unwrap();
        let w = load_scene(&path, &Overrides::default()).unwrap();
        assert_eq!(
            (w.render.width, w.render.height, w.render.spp, w.render.seed),
            (256, 256, 4, 1)
        );
        assert_eq!((w.vpls.count, w.vpls.bounces), (16384, 1));
        // The example's count caps auto spacing; its small scene needs fewer.
        assert!(
            w.irradiance_count > 0 && w.irradiance_count <= 65536,
            "{}",
            w.irradiance_count
        );
        assert_eq!(u64::from(w.irradiance_count), w.irradiance.total());
        assert_eq!(w.method.method, Method::Auto);
        assert_eq!(
            (w.method.epsilon, w.method.alpha, w.method.max_error),
            (0.02, 0.95, 0.05)
        );
        assert_eq!(w.method.max_cut, 100_000);
        assert_eq!(w.materials.len(), 3);
        assert_eq!(w.objects.len(), 4);
        assert_eq!(w.objects[0].name, "shapes[0] (meshes/bunny.ply)");
        assert_eq!(w.objects[1].name, "shapes[1] (quad)");
        assert_eq!(w.objects[0].tri_count, 12);
        assert_eq!(w.objects[1].tri_count, 2);
        assert_eq!(w.objects[2].tri_count, 5120);
        assert_eq!(w.objects[3].tri_count, 12);
        assert_eq!(w.tris.len(), 12 + 2 + 5120 + 12);
        w.tris.validate().unwrap();
        assert!(matches!(
            w.materials[0].kind,
            MaterialKind::Translucent {
                eta: 1.5,
                mm_per_unit: 1.0,
                ..
            }
        ));
        assert_eq!(w.materials[1].kind, MaterialKind::Diffuse { albedo: [0.6; 3] });
        assert_eq!(w.materials[2].kind, MaterialKind::Emitter { radiance: [20.0; 3] });
        assert_eq!(w.lights.len(), 5);
        assert!(matches!(
            w.lights[0],
            Light::Point {
                intensity: [5.0, 5.0, 5.0],
                ..
            }
        ));
        match &w.lights[1] {
            Light::Spot {
                direction, cos_angle, ..
            } => {
                assert_eq!(*direction, -Vec3::Y);
                assert!((cos_angle - 30f32.to_radians().cos()).abs() < 1e-6);
            }
            l => panic!("{l:?}"),
        }
        match &w.lights[2] {
            Light::Directional { direction, .. } => {
                assert!((direction.length() - 1.0).abs() < 1e-6);
            }
            l => panic!("{l:?}"),
        }
        match &w.lights[3] {
            Light::Environment { map } => assert_eq!(map.rgb, vec![[0.2, 0.2, 0.25]]),
            l => panic!("{l:?}"),
        }
        match &w.lights[4] {
            Light::Environment { map } => {
                assert_eq!((map.width, map.height), (4, 2));
                assert_eq!(map.rgb, sky);
            }
            l => panic!("{l:?}"),
        }
        // Re-centred on the box of the geometry: the box shape [-1, 2] spans it in y.
        assert!((w.origin - DVec3::new(0.0, 1.0, 0.0)).length() < 1e-12, "{}", w.origin);
        assert_eq!(w.bounds_min, Vec3::new(-1.0, -1.0, -1.0));
        assert_eq!(w.bounds_max, Vec3::new(1.0, 1.0, 1.0));
        // clamp = 0 → 1% of the diagonal.
        assert!((w.vpls.clamp - 0.01 * 12f32.sqrt()).abs() < 1e-6);
        assert!((w.camera.eye - Vec3::new(0.0, -0.9, 0.4)).length() < 1e-6);
        match w.lights[0] {
            Light::Point { position, .. } => assert_eq!(position, Vec3::ZERO),
            _ => unreachable!(),
        }
        assert!(w.warnings.is_empty(), "{:?}", w.warnings);
    }

    #[test]
    fn scene_with_unknown_key_is_rejected_naming_file_line_and_key() {
        rejects(
            &format!("{CAMERA}[render]\nwidth = 4\nwidht = 4\n"),
            &["line 6", "`widht`"],
        );
        rejects(
            &format!("{CAMERA}[method]\nname = \"triplet\"\nepsilom = 0.1\n"),
            &["`epsilom`"],
        );
    }

    #[test]
    fn scene_without_camera_is_rejected() {
        rejects("[render]\nwidth = 4\n", &["test.toml: scene: missing field `camera`"]);
    }

    /// Every line of the docs/scenes.md example deleted, and every value replaced by hostile ones
    /// (negative, zero, huge, NaN, ∞, out of u32, wrong type): each must load or fail with a
    /// message naming the file, and none may panic.
    #[test]
    fn scene_mutations_of_the_example_never_panic() {
        let dir = temp_dir("mutations");
        std::fs::create_dir_all(dir.join("meshes")).unwrap();
        std::fs::write(dir.join("meshes/bunny.ply"), cube_ply(true)).unwrap();
        let path = dir.join("s.toml");
        let example = EXAMPLE.replace("[[lights]]\ntype = \"environment\"\nmap = \"sky.exr\"\n", "");
        let lines: Vec<&str> = example.lines().collect();
        let values = [
            "-1",
            "0",
            "1e308",
            "-1e308",
            "nan",
            "inf",
            "4294967296",
            "\"x\"",
            "[]",
            "[0, 0, 0]",
            "[1e30, 1e30, 1e30]",
            "{}",
            "1e-300",
            "[nan, 1, 1]",
        ];
        let check = |text: &str| {
            if let Err(e) = load_scene_str(text, &path, &Overrides::default()) {
                assert!(e.message.contains("s.toml"), "{}", e.message);
            }
        };
        for i in 0..lines.len() {
            let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            v.remove(i);
            check(&v.join("\n"));
            if let Some((key, _)) = lines[i].split_once(" = ") {
                for value in values {
                    let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                    v[i] = format!("{key} = {value}");
                    check(&v.join("\n"));
                }
            }
        }
    }

    #[test]
    fn material_key_of_another_type_is_rejected_naming_it() {
        rejects(
            &diffuse_box("type = \"diffuse\"\neta = 1.3", "sphere = {}"),
            &["materials[0] \"m\": eta", "diffuse"],
        );
        rejects(&translucent("preset = \"marble\"\nradiance = [1, 1, 1]"), &["radiance"]);
        rejects(
            &diffuse_box("type = \"emitter\"\nalbedo = [1, 1, 1]", "sphere = {}"),
            &["albedo", "emitter"],
        );
        rejects(
            &diffuse_box("type = \"glass\"", "sphere = {}"),
            &["glass", "translucent"],
        );
        rejects(&diffuse_box("", "sphere = {}"), &["type is required"]);
    }

    #[test]
    fn light_key_of_another_type_is_rejected_naming_it() {
        rejects(
            &format!("{CAMERA}[[lights]]\ntype = \"point\"\ndirection = [0, -1, 0]\n"),
            &["lights[0] (point): direction"],
        );
        rejects(
            &format!("{CAMERA}[[lights]]\ntype = \"directional\"\nintensity = [1, 1, 1]\n"),
            &["intensity"],
        );
        rejects(
            &format!("{CAMERA}[[lights]]\ntype = \"area\"\n"),
            &["area", "environment"],
        );
        rejects(
            &format!("{CAMERA}[[lights]]\nposition = [0, 1, 0]\n"),
            &["type is required"],
        );
    }

    #[test]
    fn shape_with_missing_mesh_is_rejected_naming_the_file() {
        let e = load_with(&diffuse_box("type = \"diffuse\"", "obj = \"meshes/missing.obj\""), &[]).unwrap_err();
        assert!(e.message.contains("scene.toml: shapes[0].obj"), "{}", e.message);
        assert!(e.message.contains("meshes/missing.obj"), "{}", e.message);
    }

    #[test]
    fn shape_with_malformed_obj_is_rejected_naming_the_file_and_tobj_error() {
        for obj in ["v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n", "garbage\n%%%\n"] {
            let e = load_with(
                &diffuse_box("type = \"diffuse\"", "obj = \"bad.obj\""),
                &[("bad.obj", obj)],
            )
            .unwrap_err();
            assert!(e.message.contains("shapes[0].obj"), "{}", e.message);
            assert!(e.message.contains("bad.obj: "), "{}", e.message);
        }
    }

    #[test]
    fn translucent_with_negative_sigma_a_is_rejected() {
        rejects(
            &translucent("sigma_s_prime = [1, 1, 1]\nsigma_a = [0.1, -0.2, 0.1]"),
            &["materials[0] \"m\": sigma_a", "-0.2"],
        );
    }

    #[test]
    fn translucent_that_neither_scatters_nor_absorbs_is_rejected() {
        rejects(
            &translucent("sigma_s_prime = [0, 0, 0]\nsigma_a = [0, 0, 0]"),
            &["materials[0] \"m\"", "sigma_s_prime", "[0, 0, 0]"],
        );
    }

    #[test]
    fn translucent_eta_outside_one_to_three_is_rejected() {
        for eta in ["0.5", "3.5", "nan"] {
            rejects(
                &translucent(&format!("preset = \"marble\"\neta = {eta}")),
                &["materials[0] \"m\": eta", if eta == "nan" { "NaN" } else { eta }],
            );
        }
    }

    #[test]
    fn translucent_without_preset_needs_both_coefficients() {
        rejects(
            &translucent("sigma_a = [0.1, 0.1, 0.1]"),
            &["sigma_s_prime is required"],
        );
        rejects(&translucent("sigma_s_prime = [1, 1, 1]"), &["sigma_a is required"]);
    }

    #[test]
    fn translucent_unknown_preset_is_rejected_listing_the_names() {
        rejects(
            &translucent("preset = \"granite\""),
            &["granite", "skimmilk", "wholemilk"],
        );
    }

    #[test]
    fn translucent_preset_is_case_insensitive_and_keys_override_it() {
        let w = load_text(&translucent("preset = \"MarBle\"")).unwrap();
        let MaterialKind::Translucent {
            sigma_s_prime_mm,
            sigma_a_mm,
            eta,
            ..
        } = &w.materials[0].kind
        else {
            panic!()
        };
        assert_eq!(*sigma_s_prime_mm, [2.19, 2.62, 3.00]);
        assert_eq!(*sigma_a_mm, [0.0021, 0.0041, 0.0071]);
        assert_eq!(*eta, 1.5);

        let w = load_text(&translucent(
            "preset = \"SKIMMILK\"\nsigma_a = [0.5, 0.5, 0.5]\neta = 1.1\nmm_per_unit = 10",
        ))
        .unwrap();
        let MaterialKind::Translucent {
            sigma_s_prime_mm,
            sigma_a_mm,
            eta,
            mm_per_unit,
            dipole,
        } = &w.materials[0].kind
        else {
            panic!()
        };
        assert_eq!(*sigma_s_prime_mm, [0.70, 1.22, 1.90]);
        assert_eq!(*sigma_a_mm, [0.5; 3]);
        assert_eq!((*eta, *mm_per_unit), (1.1, 10.0));
        // The dipole is in scene units: σ_t' = (0.70 + 0.5) · 10 per unit, z_r = 1/σ_t'.
        let expected = Dipole::new([7.0, 12.2, 19.0], [5.0; 3], 1.1).unwrap();
        assert_eq!(*dipole, expected);
    }

    #[test]
    fn translucent_defaults_eta_and_mm_per_unit() {
        let w = load_text(&translucent("sigma_s_prime = [1, 1, 1]\nsigma_a = [0.1, 0.1, 0.1]")).unwrap();
        assert!(matches!(
            w.materials[0].kind,
            MaterialKind::Translucent {
                eta: 1.3,
                mm_per_unit: 1.0,
                ..
            }
        ));
        let w = load_text(&translucent("preset = \"apple\"")).unwrap();
        assert!(matches!(
            w.materials[0].kind,
            MaterialKind::Translucent { eta: 1.3, .. }
        ));
    }

    #[test]
    fn render_width_zero_is_rejected() {
        rejects(&format!("{CAMERA}[render]\nwidth = 0\n"), &["render.width", "0"]);
        rejects(&format!("{CAMERA}[render]\nspp = 0\n"), &["render.spp"]);
    }

    #[test]
    fn render_too_many_shading_points_is_rejected() {
        rejects(
            &format!("{CAMERA}[render]\nwidth = 65536\nheight = 65536\nspp = 1\n"),
            &["render", "268435456"],
        );
    }

    #[test]
    fn counts_above_the_limits_are_rejected() {
        rejects(&format!("{CAMERA}[vpls]\ncount = 16777217\n"), &["vpls.count"]);
        rejects(&format!("{CAMERA}[vpls]\ncount = 0\n"), &["vpls.count"]);
        rejects(
            &format!("{CAMERA}[irradiance]\ncount = 33554433\n"),
            &["irradiance.count"],
        );
        rejects(&format!("{CAMERA}[method]\nmax_cut = 0\n"), &["method.max_cut"]);
        rejects(&format!("{CAMERA}[vpls]\nbounces = 65\n"), &["vpls.bounces"]);
    }

    #[test]
    fn nan_in_a_vector_is_rejected_naming_the_key() {
        rejects(
            &diffuse_box("type = \"diffuse\"", "sphere = {}\ntranslate = [nan, 0, 0]"),
            &["shapes[0].translate", "[NaN, 0, 0]"],
        );
        rejects(&format!("{CAMERA}fov = inf\n"), &["camera.fov", "inf"]);
        rejects(
            &diffuse_box("type = \"diffuse\"\nalbedo = [0.5, -nan, 0.5]", "sphere = {}"),
            &["albedo", "NaN"],
        );
        rejects(
            &format!("{CAMERA}[[lights]]\ntype = \"point\"\nintensity = [1, inf, 1]\n"),
            &["lights[0] (point): intensity", "inf"],
        );
        rejects(&format!("{CAMERA}[vpls]\nclamp = nan\n"), &["vpls.clamp"]);
        rejects(&format!("{CAMERA}[method]\nepsilon = nan\n"), &["method.epsilon"]);
        rejects(
            &diffuse_box("type = \"diffuse\"", "sphere = { radius = 1e300 }"),
            &["shapes[0].sphere.radius"],
        );
    }

    #[test]
    fn shape_with_undefined_material_is_rejected_naming_it_and_the_shape() {
        let scene = format!(
            "{CAMERA}[[materials]]\nname = \"floor\"\ntype = \"diffuse\"\n[[shapes]]\nsphere = {{}}\nmaterial = \"flor\"\n"
        );
        rejects(&scene, &["shapes[0].material", "\"flor\"", "floor"]);
        rejects(
            &format!("{CAMERA}[[shapes]]\nsphere = {{}}\n"),
            &["shapes[0].material", "required"],
        );
    }

    #[test]
    fn material_duplicate_or_empty_name_is_rejected() {
        let m = "[[materials]]\nname = \"a\"\ntype = \"diffuse\"\n";
        rejects(&format!("{CAMERA}{m}{m}"), &["materials[1] \"a\"", "materials[0]"]);
        rejects(
            &format!("{CAMERA}[[materials]]\nname = \"\"\ntype = \"diffuse\"\n"),
            &["empty"],
        );
        rejects(
            &format!("{CAMERA}[[materials]]\ntype = \"diffuse\"\n"),
            &["name is required"],
        );
    }

    #[test]
    fn diffuse_albedo_defaults_and_is_bounded() {
        let w = load_text(&diffuse_box("type = \"diffuse\"", "sphere = {}")).unwrap();
        assert_eq!(w.materials[0].kind, MaterialKind::Diffuse { albedo: [0.8; 3] });
        rejects(
            &diffuse_box("type = \"diffuse\"\nalbedo = [1.2, 0, 0]", "sphere = {}"),
            &["albedo", "1.2"],
        );
    }

    #[test]
    fn shape_needs_exactly_one_geometry() {
        rejects(
            &diffuse_box("type = \"diffuse\"", "sphere = {}\nbox = {}"),
            &["shapes[0]", "sphere, box"],
        );
        rejects(&diffuse_box("type = \"diffuse\"", "scale = 2.0"), &["found none"]);
    }

    #[test]
    fn shape_parameters_are_validated() {
        let d = "type = \"diffuse\"";
        rejects(
            &diffuse_box(d, "quad = { normal = [0, 0, 0] }"),
            &["shapes[0].quad.normal"],
        );
        rejects(&diffuse_box(d, "quad = { size = [1, 0] }"), &["shapes[0].quad.size"]);
        rejects(
            &diffuse_box(d, "sphere = { radius = -1 }"),
            &["shapes[0].sphere.radius"],
        );
        rejects(
            &diffuse_box(d, "box = { min = [0, 0, 0], max = [1, 0, 1] }"),
            &["shapes[0].box"],
        );
        rejects(&diffuse_box(d, "sphere = {}\nscale = 0"), &["shapes[0].scale"]);
        rejects(
            &diffuse_box(d, "sphere = {}\nscale = 1e200\ntranslate = [1e200, 0, 0]"),
            &["shapes[0]"],
        );
    }

    #[test]
    fn camera_degenerate_views_are_rejected() {
        rejects(
            "[camera]\neye = [1, 2, 3]\ntarget = [1, 2, 3]\n",
            &["camera", "[1, 2, 3]"],
        );
        rejects(
            "[camera]\neye = [0, 5, 0]\ntarget = [0, 0, 0]\n",
            &["camera.up", "parallel"],
        );
        rejects("[camera]\nup = [0, 0, 0]\n", &["camera.up"]);
        rejects("[camera]\nfov = 180\n", &["camera.fov", "180"]);
        rejects("[camera]\nfov = 0\n", &["camera.fov"]);
    }

    #[test]
    fn method_settings_are_validated() {
        rejects(
            &format!("{CAMERA}[method]\nname = \"lightcuts\"\n"),
            &["lightcuts", "jensen-buhler"],
        );
        rejects(&format!("{CAMERA}[method]\nepsilon = 1\n"), &["method.epsilon"]);
        rejects(&format!("{CAMERA}[method]\nalpha = 0\n"), &["method.alpha"]);
        rejects(&format!("{CAMERA}[method]\nmax_error = 0\n"), &["method.max_error"]);
        let w = load_text(&format!("{CAMERA}[method]\nname = \"jensen-buhler\"\nmax_cut = 7\n")).unwrap();
        assert_eq!((w.method.method, w.method.max_cut), (Method::JensenBuhler, 7));
    }

    #[test]
    fn overrides_replace_file_values_and_bad_ones_name_the_flag() {
        let ov = Overrides {
            width: Some(8),
            height: Some(6),
            spp: Some(2),
            seed: Some(9),
            method: Some("reference".into()),
            epsilon: Some(0.1),
            alpha: Some(0.5),
            max_error: Some(0.2),
            vpls: Some(10),
            irradiance_points: Some(20),
            max_cut: Some(30),
            jb_irradiance: Some("exact".into()),
            lightcut_error: Some(0.1),
        };
        let w = load_scene_str(CAMERA, Path::new("t.toml"), &ov).unwrap();
        assert_eq!(
            (w.method.irradiance, w.method.lightcut_error),
            (JbIrradiance::Exact, 0.1)
        );
        assert_eq!(
            (w.render.width, w.render.height, w.render.spp, w.render.seed),
            (8, 6, 2, 9)
        );
        assert_eq!(w.method.method, Method::Reference);
        assert_eq!((w.method.epsilon, w.method.alpha, w.method.max_cut), (0.1, 0.5, 30));
        assert_eq!(w.method.max_error, 0.2);
        assert_eq!((w.vpls.count, w.irradiance_count), (10, 20));

        let bad = Overrides {
            width: Some(0),
            ..Overrides::default()
        };
        let e = load_scene_str(CAMERA, Path::new("t.toml"), &bad).unwrap_err();
        assert_eq!(e.kind, crate::error::ErrorKind::Usage);
        assert!(e.message.contains("--width"), "{}", e.message);
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let bad = Overrides {
                max_error: Some(v),
                ..Overrides::default()
            };
            let e = load_scene_str(CAMERA, Path::new("t.toml"), &bad).unwrap_err();
            assert_eq!(e.kind, crate::error::ErrorKind::Usage);
            assert!(
                e.message.contains("--max-error") && e.message.contains(&v.to_string()),
                "{}",
                e.message
            );
        }
        let bad = Overrides {
            method: Some("fast".into()),
            ..Overrides::default()
        };
        let e = load_scene_str(CAMERA, Path::new("t.toml"), &bad).unwrap_err();
        assert!(
            e.message.contains("--method") && e.message.contains("fast"),
            "{}",
            e.message
        );
    }

    #[test]
    fn lights_are_validated() {
        let l = |body: &str| format!("{CAMERA}[[lights]]\n{body}\n");
        rejects(&l("type = \"spot\"\nangle = 0"), &["lights[0] (spot): angle"]);
        rejects(&l("type = \"spot\"\nangle = 181"), &["angle"]);
        rejects(&l("type = \"directional\"\ndirection = [0, 0, 0]"), &["direction"]);
        rejects(&l("type = \"point\"\nintensity = [-1, 0, 0]"), &["intensity", "-1"]);
        rejects(
            &l("type = \"environment\"\nradiance = [1, 1, 1]\nmap = \"sky.exr\""),
            &["lights[0] (environment)", "not both"],
        );
        rejects(
            &l("type = \"environment\"\nmap = \"missing.exr\""),
            &["lights[0] (environment): map", "missing.exr"],
        );
        let w = load_text(&l("type = \"spot\"\nangle = 180\nposition = [1, 2, 3]")).unwrap();
        match w.lights[0] {
            Light::Spot {
                cos_angle,
                direction,
                position,
                intensity,
            } => {
                assert!((cos_angle + 1.0).abs() < 1e-6);
                assert_eq!(direction, -Vec3::Y);
                assert_eq!(intensity, [1.0; 3]);
                // No shapes: re-centred on the camera target [0, 0.5, 0].
                assert_eq!(position, Vec3::new(1.0, 1.5, 3.0));
            }
            _ => panic!(),
        }
    }

    #[test]
    fn environment_map_with_negative_pixel_is_rejected() {
        let dir = temp_dir("envmap");
        let px = vec![[1.0, 1.0, 1.0], [1.0, -2.0, 1.0]];
        crate::output::exr::write_exr(&dir.join("sky.exr"), 2, 1, &px, &[]).unwrap();
        let path = dir.join("s.toml");
        let scene = format!("{CAMERA}[[lights]]\ntype = \"environment\"\nmap = \"sky.exr\"\n");
        let e = load_scene_str(&scene, &path, &Overrides::default()).unwrap_err();
        assert!(
            e.message.contains("pixel (1, 0)") && e.message.contains("-2"),
            "{}",
            e.message
        );
    }

    #[test]
    fn loaded_world_lists_scene_mesh_and_map_files_as_inputs() {
        let dir = temp_dir("inputs");
        crate::output::exr::write_exr(&dir.join("sky.exr"), 1, 1, &[[0.5; 3]], &[]).unwrap();
        std::fs::write(dir.join("cube.obj"), cube_obj(false)).unwrap();
        let scene = format!(
            "{}[[lights]]\ntype = \"environment\"\nmap = \"sky.exr\"\n",
            diffuse_box("type = \"diffuse\"", "obj = \"cube.obj\"")
        );
        let path = dir.join("s.toml");
        std::fs::write(&path, &scene).unwrap();
        let w = load_scene(&path, &Overrides::default()).unwrap();
        assert_eq!(w.inputs, [path.clone(), dir.join("cube.obj"), dir.join("sky.exr")]);
        // From text, the scene file itself was not read.
        let w = load_scene_str(&scene, &path, &Overrides::default()).unwrap();
        assert_eq!(w.inputs, [dir.join("cube.obj"), dir.join("sky.exr")]);
        // Primitives read no file.
        assert!(load_text(CAMERA).unwrap().inputs.is_empty());
    }

    #[test]
    fn scene_without_shapes_is_an_empty_world_around_the_target() {
        let w = load_text(CAMERA).unwrap();
        assert!(w.tris.is_empty() && w.objects.is_empty());
        assert_eq!(w.origin, DVec3::new(0.0, 0.5, 0.0));
        assert_eq!((w.bounds_min, w.bounds_max), (Vec3::splat(-0.5), Vec3::splat(0.5)));
        assert_eq!(w.camera.target, Vec3::ZERO);
        assert!((w.vpls.clamp - 0.01 * 3f32.sqrt()).abs() < 1e-7);
        assert_eq!(w.warnings.len(), 1, "{:?}", w.warnings);
        assert!(w.warnings[0].contains("black"));
    }

    #[test]
    fn scene_file_that_cannot_be_read_is_an_error_naming_it() {
        let p = temp_dir("unreadable").join("nope.toml");
        let e = load_scene(&p, &Overrides::default()).unwrap_err();
        assert!(e.message.contains("nope.toml"), "{}", e.message);
    }

    #[test]
    fn obj_degenerate_triangle_is_skipped_with_a_warning() {
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n";
        let w = load_with(&diffuse_box("type = \"diffuse\"", "obj = \"t.obj\""), &[("t.obj", obj)]).unwrap();
        assert_eq!(w.tris.len(), 1);
        assert_eq!(w.objects[0].tri_count, 1);
        assert!((w.objects[0].area - 0.5).abs() < 1e-12);
        assert_eq!(w.warnings.len(), 2, "{:?}", w.warnings); // + no lights
        assert!(
            w.warnings[0].contains("scene.toml: shapes[0] (t.obj)"),
            "{}",
            w.warnings[0]
        );
        assert!(w.warnings[0].contains("skipped 1 degenerate"), "{}", w.warnings[0]);
        let obj = "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n";
        let e = load_with(&diffuse_box("type = \"diffuse\"", "obj = \"t.obj\""), &[("t.obj", obj)]).unwrap_err();
        assert!(e.message.contains("no triangles left"), "{}", e.message);
    }

    #[test]
    fn translucent_obj_with_half_flipped_faces_is_repaired_outward() {
        let scene = translucent("preset = \"marble\"")
            .replace("box = { min = [0, 0, 0], max = [1, 1, 1] }", "obj = \"cube.obj\"");
        let clean = load_with(&scene, &[("cube.obj", &cube_obj(false))]).unwrap();
        let broken = load_with(&scene, &[("cube.obj", &cube_obj(true))]).unwrap();
        assert_eq!(clean.tris, broken.tris);
        assert!(
            broken.warnings.iter().any(|w| w.contains("flipped 6 of 12")),
            "{:?}",
            broken.warnings
        );
        // Outward: every normal points away from the centre (the origin after re-centring).
        for t in 0..clean.tris.len() {
            let c = (clean.tris.v0[t] + clean.tris.v1[t] + clean.tris.v2[t]) / 3.0;
            assert!(clean.tris.normal[t].dot(c) > 0.0);
        }
        // The same broken mesh as a diffuse shape is left alone (two-sided).
        let diffuse = scene.replace("type = \"translucent\"\npreset = \"marble\"", "type = \"diffuse\"");
        let d = load_with(&diffuse, &[("cube.obj", &cube_obj(true))]).unwrap();
        assert_ne!(d.tris, clean.tris);
    }

    #[test]
    fn emitter_quad_keeps_its_winding_and_facing() {
        let w = load_text(&diffuse_box(
            "type = \"emitter\"",
            "quad = { center = [0, 2, 0], normal = [0, -1, 0], size = [0.5, 2] }",
        ))
        .unwrap();
        assert_eq!(w.tris.len(), 2);
        for t in 0..2 {
            assert_eq!(w.tris.normal[t], -Vec3::Y);
        }
        assert!((w.objects[0].area - 1.0).abs() < 1e-12);
        assert_eq!(w.materials[0].kind, MaterialKind::Emitter { radiance: [1.0; 3] });
        assert!(w.warnings.is_empty(), "{:?}", w.warnings);
    }

    #[test]
    fn scene_far_from_origin_recentres_to_the_same_vertices() {
        let scene = |offset: f64| {
            format!(
                "[camera]\neye = [{o}, {y}, {z}]\ntarget = [{o}, 0.05, {o}]\n\
                 [[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"skin1\"\n\
                 [[materials]]\nname = \"f\"\ntype = \"diffuse\"\n\
                 [[shapes]]\nsphere = {{ center = [0, 0.05, 0], radius = 0.05 }}\nmaterial = \"m\"\ntranslate = [{o}, 0, {o}]\nrotate_y = 30\n\
                 [[shapes]]\nquad = {{ center = [{o}, 0, {o}], normal = [0, 1, 0], size = [0.4, 0.4] }}\nmaterial = \"f\"\n\
                 [[lights]]\ntype = \"point\"\nposition = [{o}, 1, {o}]\n",
                o = offset,
                y = 0.1,
                z = offset + 0.4
            )
        };
        let near = load_text(&scene(0.0)).unwrap();
        let size = near.diagonal();
        for offset in [1e4, 1e6] {
            let far = load_text(&scene(offset)).unwrap();
            assert_eq!(far.tris.len(), near.tris.len());
            // f64 transforms at 1e6 carry ~1e-10 absolute error, f32 rounding of re-centred
            // coordinates ~6e-8 relative; 1e-6 of the scene size leaves a margin over both and is
            // far inside the 1e-3 asked for (naive f32 at 1e6 would be off by 0.06 = 13% of it).
            let tol = 1e-6 * size;
            let cols = [
                (&near.tris.v0, &far.tris.v0),
                (&near.tris.v1, &far.tris.v1),
                (&near.tris.v2, &far.tris.v2),
            ];
            for (a, b) in cols {
                for (p, q) in a.iter().zip(b.iter()) {
                    assert!((*p - *q).abs().max_element() <= tol, "{offset}: {p} vs {q}");
                }
            }
            assert!((near.camera.eye - far.camera.eye).abs().max_element() <= tol);
            let (Light::Point { position: p, .. }, Light::Point { position: q, .. }) =
                (&near.lights[0], &far.lights[0])
            else {
                panic!()
            };
            assert!((*p - *q).abs().max_element() <= tol);
            assert!((far.origin - near.origin - DVec3::new(offset, 0.0, offset)).length() < 1e-6);
        }
    }
}
