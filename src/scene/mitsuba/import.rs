//! Mitsuba 3 XML → [`SceneFile`]. The subset read, and what is refused, is in `docs/mitsuba.md`.

use std::collections::HashMap;
use std::path::Path;

use glam::{DMat4, DVec3, DVec4};

use super::xml::{El, Reader};
use crate::error::{Error, Result};
use crate::scene::file::{
    BoxFile, CameraFile, DiskFile, IrradianceFile, LightFile, MaterialFile, MethodFile, QuadFile, RenderFile,
    SceneFile, ShapeFile, SphereFile, VplsFile,
};

/// Mitsuba's film size when `hdrfilm` gives none.
pub const DEFAULT_FILM: (u32, u32) = (768, 576);
/// Mitsuba's default `fov`, degrees (along `fov_axis`).
pub const DEFAULT_FOV: f64 = 45.0;
/// Mitsuba's default spot `cutoff_angle`, degrees.
pub const DEFAULT_CUTOFF: f64 = 20.0;

/// A scene read from XML: the scene file, what was approximated, and every file read.
#[derive(Debug, Clone)]
pub struct Imported {
    pub file: SceneFile,
    pub warnings: Vec<String>,
    pub inputs: Vec<std::path::PathBuf>,
}

/// Reads `path` (and its includes, and the side file `scene.tricut.toml` if present).
///
/// # Errors
/// An I/O error naming the file, or an input error naming the file, line and element.
pub fn import(path: &Path) -> Result<Imported> {
    let mut reader = Reader::new();
    let root = reader.read_file(path, None)?;
    finish(&root, path, reader)
}

/// Imports XML text as if it were the file `path` (includes and meshes resolve beside it).
///
/// # Errors
/// As [`import`].
pub fn import_str(text: &str, path: &Path) -> Result<Imported> {
    let mut reader = Reader::new();
    let root = reader.parse(text, path)?;
    finish(&root, path, reader)
}

fn finish(root: &El, path: &Path, reader: Reader) -> Result<Imported> {
    let mut cx = Cx {
        warnings: Vec::new(),
        ids: HashMap::new(),
    };
    let mut file = cx.scene(root)?;
    let mut inputs = reader.inputs;
    let side = super::side_file_path(path);
    if side.is_file() {
        inputs.push(side.clone());
        apply_side_file(&mut file, &side)?;
    }
    Ok(Imported {
        file,
        warnings: cx.warnings,
        inputs,
    })
}

/// Merges the side file's `[render]`, `[vpls]`, `[irradiance]` and `[method]` over what the
/// XML gave: its keys win (its `[render]` may override the film size and spp, and sets the
/// seed). Any other table is an error naming it.
fn apply_side_file(file: &mut SceneFile, side: &Path) -> Result<()> {
    let bytes = crate::scene::mesh::read_at_most(side, crate::scene::MAX_SCENE_BYTES)?;
    let text = String::from_utf8(bytes).map_err(|_| Error::io(side, "not UTF-8 text"))?;
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| Error::input(side, "TOML", e.message().trim()))?;
    for (key, value) in table {
        let bad = |e: toml::de::Error| Error::input(side, format!("[{key}]"), e.message().trim().to_string());
        match key.as_str() {
            "render" => {
                let mut t = toml::Table::new();
                t.insert("width".into(), i64::from(file.render.width).into());
                t.insert("height".into(), i64::from(file.render.height).into());
                t.insert("spp".into(), i64::from(file.render.spp).into());
                if let toml::Value::Table(given) = value {
                    t.extend(given);
                } else {
                    return Err(Error::input(side, "render", "must be a table"));
                }
                file.render = toml::Value::Table(t).try_into::<RenderFile>().map_err(bad)?;
            }
            "vpls" => file.vpls = value.try_into::<VplsFile>().map_err(bad)?,
            "irradiance" => file.irradiance = value.try_into::<IrradianceFile>().map_err(bad)?,
            "method" => file.method = value.try_into::<MethodFile>().map_err(bad)?,
            other => {
                return Err(Error::input(
                    side,
                    format!("[{other}]"),
                    "not a table of the side file (it holds render, vpls, irradiance and method; \
                     the scene itself comes from the XML)",
                ));
            }
        }
    }
    Ok(())
}

/// Named indices of refraction Mitsuba accepts (its `ior.h` table; values at 589 nm).
const IORS: &[(&str, f64)] = &[
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.3330),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.470),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.5750),
    ("diamond", 2.419),
];

/// Parses `n` whitespace- or comma-separated numbers.
fn numbers(el: &El, v: &str, n: usize) -> Result<Vec<f64>> {
    let parts: Vec<&str> = v
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .collect();
    if parts.len() != n {
        return Err(el.err(format!("\"{v}\": expected {n} numbers, found {}", parts.len())));
    }
    parts
        .iter()
        .map(|p| {
            p.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| el.err(format!("\"{p}\" is not a finite number")))
        })
        .collect()
}

fn vec3(el: &El, v: &str) -> Result<[f64; 3]> {
    let n = numbers(el, v, 3)?;
    Ok([n[0], n[1], n[2]])
}

/// A point or vector property: `value="x y z"` or `x=… y=… z=…` (missing ones 0).
fn xyz(el: &El) -> Result<[f64; 3]> {
    if let Some(v) = el.attr("value") {
        return vec3(el, v);
    }
    let mut out = [0.0; 3];
    for (k, name) in ["x", "y", "z"].iter().enumerate() {
        if let Some(v) = el.attr(name) {
            out[k] = numbers(el, v, 1)?[0];
        }
    }
    Ok(out)
}

struct Cx {
    warnings: Vec<String>,
    /// Top-level `<bsdf id>`, `<medium id>`, … for `<ref>`.
    ids: HashMap<String, El>,
}

/// What a shape's children say about its surface.
#[derive(Default)]
struct Surface {
    bsdf: Option<El>,
    interior: Option<El>,
    emitter: Option<El>,
}

impl Cx {
    fn warn(&mut self, el: &El, detail: impl std::fmt::Display) {
        self.warnings.push(el.warning(detail));
    }

    /// The child property `name` (an element with that `name` attribute), if any.
    fn prop<'a>(el: &'a El, name: &str) -> Option<&'a El> {
        el.children.iter().find(|c| c.attr("name") == Some(name))
    }

    /// Checks that every named child of `el` is `known`; `ignored` ones are dropped with a warning.
    fn check_props(&mut self, el: &El, known: &[&str], ignored: &[&str]) -> Result<()> {
        for c in &el.children {
            let Some(name) = c.attr("name") else { continue };
            if matches!(
                c.tag.as_str(),
                "bsdf" | "emitter" | "medium" | "ref" | "film" | "sampler" | "rfilter" | "phase"
            ) {
                continue;
            }
            if ignored.contains(&name) {
                self.warn(
                    c,
                    "ignored (tricut has no equivalent; the rest of the scene is unaffected)",
                );
            } else if !known.contains(&name) {
                return Err(c.err(format!(
                    "not a parameter tricut reads here (it reads: {})",
                    if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    }
                )));
            }
        }
        Ok(())
    }

    fn float(el: &El, name: &str) -> Result<Option<f64>> {
        let Some(p) = Self::prop(el, name) else {
            return Ok(None);
        };
        match p.tag.as_str() {
            "float" | "integer" => Ok(Some(numbers(p, p.need("value")?, 1)?[0])),
            _ => Err(p.err("expected a <float>")),
        }
    }

    fn integer(el: &El, name: &str) -> Result<Option<u32>> {
        let Some(p) = Self::prop(el, name) else {
            return Ok(None);
        };
        if p.tag != "integer" {
            return Err(p.err("expected an <integer>"));
        }
        let v = p.need("value")?;
        v.parse::<u32>()
            .map(Some)
            .map_err(|_| p.err(format!("\"{v}\" is not a non-negative 32-bit integer")))
    }

    fn string<'a>(el: &'a El, name: &str) -> Result<Option<&'a str>> {
        let Some(p) = Self::prop(el, name) else {
            return Ok(None);
        };
        if p.tag != "string" {
            return Err(p.err("expected a <string>"));
        }
        p.need("value").map(Some)
    }

    fn boolean(el: &El, name: &str) -> Result<Option<bool>> {
        let Some(p) = Self::prop(el, name) else {
            return Ok(None);
        };
        match (p.tag.as_str(), p.need("value")?) {
            ("boolean", "true") => Ok(Some(true)),
            ("boolean", "false") => Ok(Some(false)),
            _ => Err(p.err("expected <boolean value=\"true\"> or \"false\"")),
        }
    }

    /// An RGB property: `<rgb value="r g b">`, a grey `<float>`, or a constant `<spectrum value="v">`.
    fn rgb(el: &El, name: &str) -> Result<Option<[f64; 3]>> {
        let Some(p) = Self::prop(el, name) else {
            return Ok(None);
        };
        match p.tag.as_str() {
            "rgb" => {
                let v = p.need("value")?;
                let n: Vec<&str> = v
                    .split(|c: char| c == ',' || c.is_whitespace())
                    .filter(|s| !s.is_empty())
                    .collect();
                if n.len() == 1 {
                    let g = numbers(p, v, 1)?[0];
                    return Ok(Some([g; 3]));
                }
                vec3(p, v).map(Some)
            }
            "float" => {
                let g = numbers(p, p.need("value")?, 1)?[0];
                Ok(Some([g; 3]))
            }
            "spectrum" => {
                let v = p.need("value")?;
                if v.contains(':') || p.attr("filename").is_some() {
                    return Err(p.err("a sampled spectrum is not read (tricut is RGB); give <rgb>"));
                }
                let g = numbers(p, v, 1)?[0];
                Ok(Some([g; 3]))
            }
            "texture" => Err(p.err("textures are not read (tricut has no textured materials)")),
            _ => Err(p.err("expected an <rgb>")),
        }
    }

    /// An index of refraction: a number or one of Mitsuba's named materials.
    fn ior(el: &El, name: &str, default: f64) -> Result<f64> {
        let Some(p) = Self::prop(el, name) else {
            return Ok(default);
        };
        let v = p.need("value")?;
        match p.tag.as_str() {
            "float" => Ok(numbers(p, v, 1)?[0]),
            "string" => IORS
                .iter()
                .find(|(n, _)| n.eq_ignore_ascii_case(v))
                .map(|(_, x)| *x)
                .ok_or_else(|| p.err(format!("unknown named index of refraction \"{v}\""))),
            _ => Err(p.err("expected a <float> or a named <string>")),
        }
    }

    /// The `<transform name="to_world">` of `el` as a matrix, identity when absent. Also the
    /// literal `(origin, target, up)` when the transform is one `<lookat>` alone.
    fn to_world(el: &El) -> Result<(DMat4, Option<[[f64; 3]; 3]>)> {
        let Some(t) = Self::prop(el, "to_world") else {
            return Ok((DMat4::IDENTITY, None));
        };
        if t.tag != "transform" {
            return Err(t.err("expected a <transform>"));
        }
        let mut m = DMat4::IDENTITY;
        let mut lookat = None;
        for op in &t.children {
            let step = match op.tag.as_str() {
                "translate" => DMat4::from_translation(DVec3::from_array(xyz(op)?)),
                "scale" => {
                    let v = match op.attr("value") {
                        Some(v) if !v.trim().contains(|c: char| c == ',' || c.is_whitespace()) => {
                            [numbers(op, v, 1)?[0]; 3]
                        }
                        Some(v) => vec3(op, v)?,
                        None => {
                            let mut s = [1.0; 3];
                            for (k, name) in ["x", "y", "z"].iter().enumerate() {
                                if let Some(v) = op.attr(name) {
                                    s[k] = numbers(op, v, 1)?[0];
                                }
                            }
                            s
                        }
                    };
                    DMat4::from_scale(DVec3::from_array(v))
                }
                "rotate" => {
                    let axis = DVec3::from_array(xyz(op)?);
                    let angle = numbers(op, op.need("angle")?, 1)?[0];
                    if axis.length_squared() == 0.0 {
                        return Err(op.err("the rotation axis is [0, 0, 0]"));
                    }
                    DMat4::from_axis_angle(axis.normalize(), angle.to_radians())
                }
                "matrix" => {
                    let v = op.need("value")?;
                    let n = numbers(op, v, 16).or_else(|_| {
                        numbers(op, v, 9).map(|n9| {
                            vec![
                                n9[0], n9[1], n9[2], 0.0, n9[3], n9[4], n9[5], 0.0, n9[6], n9[7], n9[8], 0.0, 0.0, 0.0,
                                0.0, 1.0,
                            ]
                        })
                    })?;
                    // Row-major in the file; glam is column-major.
                    let m = DMat4::from_cols_array(&[
                        n[0], n[4], n[8], n[12], n[1], n[5], n[9], n[13], n[2], n[6], n[10], n[14], n[3], n[7], n[11],
                        n[15],
                    ]);
                    if m.row(3) != DVec4::new(0.0, 0.0, 0.0, 1.0) {
                        return Err(op.err("a projective matrix (last row not 0 0 0 1) is not an affine transform"));
                    }
                    m
                }
                "lookat" => {
                    let o = vec3(op, op.need("origin")?)?;
                    let tg = vec3(op, op.need("target")?)?;
                    let up = match op.attr("up") {
                        Some(u) => vec3(op, u)?,
                        None => [0.0, 1.0, 0.0],
                    };
                    let (o3, t3, u3) = (DVec3::from_array(o), DVec3::from_array(tg), DVec3::from_array(up));
                    let dir = (t3 - o3).normalize();
                    let left = u3.normalize().cross(dir);
                    if !(dir.is_finite() && left.length() > 1e-9) {
                        return Err(op.err("origin equals target, or up is parallel to the view"));
                    }
                    let left = left.normalize();
                    let new_up = dir.cross(left);
                    if t.children.len() == 1 {
                        lookat = Some([o, tg, up]);
                    }
                    DMat4::from_cols(left.extend(0.0), new_up.extend(0.0), dir.extend(0.0), o3.extend(1.0))
                }
                _ => return Err(op.err("not a transform step tricut reads (translate, scale, rotate, matrix, lookat)")),
            };
            m = step * m;
        }
        if !m.is_finite() {
            return Err(t.err("the transform is not finite"));
        }
        Ok((m, lookat))
    }

    fn scene(&mut self, root: &El) -> Result<SceneFile> {
        let version = root.attr("version").unwrap_or("");
        if !version.starts_with("3.") {
            return Err(root.err(format!(
                "version \"{version}\": tricut reads Mitsuba 3 scenes (version 3.x); convert older ones with Mitsuba's upgrade tool"
            )));
        }
        let mut file = SceneFile {
            render: RenderFile {
                width: DEFAULT_FILM.0,
                height: DEFAULT_FILM.1,
                ..RenderFile::default()
            },
            camera: CameraFile::default(),
            vpls: VplsFile::default(),
            irradiance: IrradianceFile::default(),
            method: MethodFile::default(),
            materials: Vec::new(),
            shapes: Vec::new(),
            lights: Vec::new(),
        };
        let mut sensor = false;
        for el in &root.children {
            if let Some(id) = el.attr("id")
                && matches!(el.tag.as_str(), "bsdf" | "medium" | "texture" | "emitter" | "shape")
            {
                self.ids.insert(id.to_string(), el.clone());
            }
        }
        for el in &root.children {
            match el.tag.as_str() {
                "integrator" => self.warn(
                    el,
                    "ignored: tricut's method (--method, or the side file's [method]) replaces the integrator",
                ),
                "sensor" => {
                    if sensor {
                        return Err(el.err("a second sensor: tricut renders one camera"));
                    }
                    sensor = true;
                    self.sensor(el, &mut file)?;
                }
                // Referenced by id from shapes; a top-level one alone defines nothing to render.
                "bsdf" | "medium" => {
                    if el.attr("id").is_none() {
                        self.warn(el, "ignored: a top-level one without an id is used by no shape");
                    }
                }
                "texture" => return Err(el.err("textures are not read (tricut has no textured materials)")),
                "shape" => self.shape(el, &mut file)?,
                "emitter" => self.emitter(el, &mut file)?,
                _ => return Err(el.err("not an element tricut reads at the top of a scene")),
            }
        }
        if !sensor {
            return Err(root.err("no <sensor>: a scene without a camera has nothing to render from"));
        }
        Ok(file)
    }

    fn sensor(&mut self, el: &El, file: &mut SceneFile) -> Result<()> {
        if el.attr("type") != Some("perspective") {
            return Err(el.err("tricut renders a perspective (pinhole) sensor only"));
        }
        self.check_props(
            el,
            &["fov", "fov_axis", "to_world"],
            &[
                "near_clip",
                "far_clip",
                "shutter_open",
                "shutter_close",
                "principal_point_offset_x",
                "principal_point_offset_y",
            ],
        )?;
        if let Some(p) = Self::prop(el, "focal_length") {
            return Err(p.err("focal_length is not read; give fov"));
        }
        for c in &el.children {
            match c.tag.as_str() {
                "film" => {
                    if c.attr("type") != Some("hdrfilm") {
                        return Err(c.err("tricut reads an hdrfilm only"));
                    }
                    self.check_props(
                        c,
                        &["width", "height"],
                        &[
                            "pixel_format",
                            "component_format",
                            "file_format",
                            "banner",
                            "crop_offset_x",
                            "crop_offset_y",
                            "crop_width",
                            "crop_height",
                            "sample_border",
                            "compensate",
                        ],
                    )?;
                    file.render.width = Self::integer(c, "width")?.unwrap_or(DEFAULT_FILM.0);
                    file.render.height = Self::integer(c, "height")?.unwrap_or(DEFAULT_FILM.1);
                    for f in &c.children {
                        if f.tag == "rfilter" && f.attr("type") != Some("box") {
                            self.warn(f, "tricut filters with a box of one pixel");
                        }
                    }
                }
                "sampler" => {
                    self.check_props(c, &["sample_count"], &["seed", "jitter", "scramble_seed", "dimension"])?;
                    if let Some(n) = Self::integer(c, "sample_count")? {
                        file.render.spp = n;
                    }
                }
                _ => {}
            }
        }
        let (w, h) = (
            f64::from(file.render.width.max(1)),
            f64::from(file.render.height.max(1)),
        );
        let fov = Self::float(el, "fov")?.unwrap_or(DEFAULT_FOV);
        if !(fov > 0.0 && fov < 180.0) {
            return Err(Self::prop(el, "fov")
                .unwrap_or(el)
                .err(format!("{fov} must be in (0, 180) degrees")));
        }
        let axis = Self::string(el, "fov_axis")?.unwrap_or("x");
        let horizontal = match axis {
            "x" => true,
            "y" => false,
            "smaller" => w < h,
            "larger" => w >= h,
            "diagonal" => {
                let t = (0.5 * fov.to_radians()).tan() / (1.0 + (w / h) * (w / h)).sqrt();
                file.camera.fov = 2.0 * t.atan().to_degrees();
                false
            }
            other => {
                let p = Self::prop(el, "fov_axis").unwrap_or(el);
                return Err(p.err(format!(
                    "unknown fov_axis \"{other}\" (x, y, diagonal, smaller, larger)"
                )));
            }
        };
        if axis != "diagonal" {
            file.camera.fov = if horizontal {
                // tricut's fov is vertical: tan(v/2) = tan(h/2) · height / width.
                2.0 * ((0.5 * fov.to_radians()).tan() * h / w).atan().to_degrees()
            } else {
                fov
            };
        }
        let (m, lookat) = Self::to_world(el)?;
        if let Some([o, t, u]) = lookat {
            file.camera.eye = o;
            file.camera.target = t;
            file.camera.up = u;
        } else {
            if m.determinant() < 0.0 {
                self.warn(
                    el,
                    "the sensor's to_world mirrors the image; tricut renders it unmirrored",
                );
            }
            let eye = m.transform_point3(DVec3::ZERO);
            file.camera.eye = eye.to_array();
            file.camera.target = (eye + m.transform_vector3(DVec3::Z).normalize()).to_array();
            file.camera.up = m.transform_vector3(DVec3::Y).normalize().to_array();
        }
        Ok(())
    }

    /// The element a `<ref id>` names.
    fn resolve(&self, r: &El) -> Result<El> {
        let id = r.need("id")?;
        self.ids
            .get(id)
            .cloned()
            .ok_or_else(|| r.err(format!("no element with id \"{id}\" at the top of the scene")))
    }

    fn surface(&self, el: &El) -> Result<Surface> {
        let mut s = Surface::default();
        for c in &el.children {
            let c = if c.tag == "ref" {
                self.resolve(c).map(|r| (r, c.attr("name")))?
            } else {
                (c.clone(), c.attr("name"))
            };
            let (c, name) = c;
            match c.tag.as_str() {
                "bsdf" => s.bsdf = Some(c),
                "emitter" => s.emitter = Some(c),
                "medium" => match name {
                    Some("interior") => s.interior = Some(c),
                    Some("exterior") => {
                        return Err(c.err("an exterior medium is not read: tricut's objects sit in air"));
                    }
                    _ => return Err(c.err("a shape's medium must be named \"interior\"")),
                },
                _ => {}
            }
        }
        Ok(s)
    }

    /// The material of a shape, added to `file` (or an identical one reused); returns its name.
    fn material(&mut self, shape: &El, s: &Surface, file: &mut SceneFile) -> Result<String> {
        let mut m = MaterialFile::default();
        let mut name_hint = s.bsdf.as_ref().and_then(|b| b.attr("id")).map(str::to_string);
        if let Some(e) = &s.emitter {
            if e.attr("type") != Some("area") {
                return Err(e.err("a shape's emitter must be an area emitter"));
            }
            self.check_props(e, &["radiance"], &[])?;
            m.kind = Some("emitter".into());
            m.radiance = Some(Self::rgb(e, "radiance")?.unwrap_or([1.0; 3]));
            if let Some(b) = &s.bsdf {
                let black = b.attr("type") == Some("diffuse") && Self::rgb(b, "reflectance")? == Some([0.0; 3]);
                if !black {
                    self.warn(b, "dropped: a tricut emitter only emits (its surface reflects nothing)");
                }
            }
            if s.interior.is_some() {
                self.warn(shape, "the interior medium of an emitter is dropped");
            }
            name_hint = e.attr("id").map(str::to_string).or(name_hint);
        } else {
            let default_diffuse;
            let bsdf = match &s.bsdf {
                Some(b) => b,
                None => {
                    // Mitsuba's default BSDF is a diffuse of reflectance 0.5.
                    default_diffuse = El {
                        tag: "bsdf".into(),
                        attrs: vec![("type".into(), "diffuse".into())],
                        children: Vec::new(),
                        file: shape.file.clone(),
                        line: shape.line,
                    };
                    &default_diffuse
                }
            };
            self.bsdf(bsdf, s.interior.as_ref(), &mut m)?;
        }
        if let Some(existing) = file.materials.iter().find(|x| {
            MaterialFile {
                name: None,
                ..(*x).clone()
            } == m
        }) {
            return Ok(existing.name.clone().unwrap_or_default());
        }
        let base = name_hint.unwrap_or_else(|| format!("material{}", file.materials.len()));
        let mut name = base.clone();
        let mut k = 1;
        while file.materials.iter().any(|x| x.name.as_deref() == Some(&name)) {
            k += 1;
            name = format!("{base}-{k}");
        }
        m.name = Some(name.clone());
        file.materials.push(m);
        Ok(name)
    }

    fn bsdf(&mut self, b: &El, interior: Option<&El>, m: &mut MaterialFile) -> Result<()> {
        let ty = b.attr("type").unwrap_or("");
        match ty {
            "twosided" => {
                let inner: Vec<&El> = b.children.iter().filter(|c| c.tag == "bsdf" || c.tag == "ref").collect();
                let [inner] = inner[..] else {
                    return Err(b.err("a twosided BSDF with other than one inner BSDF"));
                };
                let inner = if inner.tag == "ref" { self.resolve(inner)? } else { inner.clone() };
                // tricut's diffuse surfaces are two-sided already.
                self.bsdf(&inner, interior, m)
            }
            "diffuse" | "plastic" | "roughplastic" | "principled" => {
                if interior.is_some() {
                    return Err(b.err("an interior medium needs a dielectric or null boundary to be translucent"));
                }
                let key = if ty == "diffuse" || ty == "principled" {
                    "reflectance"
                } else {
                    "diffuse_reflectance"
                };
                let key = if ty == "principled" { "base_color" } else { key };
                if ty == "diffuse" {
                    self.check_props(b, &["reflectance"], &[])?;
                } else {
                    self.warn(b, format!("approximated by a diffuse BSDF of its {key} (the specular part is dropped)"));
                }
                m.kind = Some("diffuse".into());
                m.albedo = Some(Self::rgb(b, key)?.unwrap_or([0.5; 3]));
                Ok(())
            }
            "dielectric" | "roughdielectric" | "null" => {
                let Some(medium) = interior else {
                    return Err(b.err(
                        "without an interior homogeneous medium this is clear glass (or nothing), which tricut does not render",
                    ));
                };
                let eta = if ty == "null" {
                    1.0
                } else {
                    self.check_props(
                        b,
                        &["int_ior", "ext_ior"],
                        &["alpha", "alpha_u", "alpha_v", "distribution", "sample_visible", "specular_reflectance", "specular_transmittance"],
                    )?;
                    if ty == "roughdielectric" {
                        self.warn(b, "the roughness is dropped: the dipole's boundary is a smooth Fresnel interface");
                    }
                    Self::ior(b, "int_ior", 1.5046)? / Self::ior(b, "ext_ior", 1.000277)?
                };
                self.medium(medium, m)?;
                m.kind = Some("translucent".into());
                m.eta = Some(eta);
                Ok(())
            }
            _ => Err(b.err(
                "not a BSDF tricut reads (diffuse, dielectric, roughdielectric, null, twosided; plastic, roughplastic and principled approximated)",
            )),
        }
    }

    fn medium(&mut self, md: &El, m: &mut MaterialFile) -> Result<()> {
        if md.attr("type") != Some("homogeneous") {
            return Err(md.err("tricut reads a homogeneous medium only"));
        }
        self.check_props(md, &["sigma_t", "albedo", "scale"], &["sample_emitters"])?;
        let sigma_t = Self::rgb(md, "sigma_t")?.unwrap_or([1.0; 3]);
        let albedo = Self::rgb(md, "albedo")?.unwrap_or([0.75; 3]);
        let scale = Self::float(md, "scale")?.unwrap_or(1.0);
        let mut g = 0.0;
        for c in md.children.iter().filter(|c| c.tag == "phase") {
            match c.attr("type") {
                Some("isotropic") => {}
                Some("hg") => g = Self::float(c, "g")?.unwrap_or(0.8),
                _ => return Err(c.err("tricut reads an isotropic or hg phase function only")),
            }
        }
        if !(-1.0 < g && g < 1.0) {
            return Err(md.err(format!("hg g = {g} must be in (-1, 1)")));
        }
        if albedo.iter().any(|a| !(0.0..=1.0).contains(a)) {
            return Err(md.err(format!("albedo {albedo:?}: every component must be in [0, 1]")));
        }
        // Similarity relation (Jensen et al. 2001): σ_s' = ϖ σ_t (1 − g), σ_a = (1 − ϖ) σ_t.
        // The scale turns them into inverse scene units, as mm_per_unit does.
        m.sigma_s_prime = Some([0, 1, 2].map(|c| albedo[c] * sigma_t[c] * (1.0 - g)));
        m.sigma_a = Some([0, 1, 2].map(|c| (1.0 - albedo[c]) * sigma_t[c]));
        m.mm_per_unit = Some(scale);
        Ok(())
    }

    fn shape(&mut self, el: &El, file: &mut SceneFile) -> Result<()> {
        let ty = el.attr("type").unwrap_or("");
        let mut shape = ShapeFile {
            mesh: None,
            obj: None,
            quad: None,
            sphere: None,
            cuboid: None,
            disk: None,
            matrix: None,
            material: None,
            scale: 1.0,
            rotate_y: 0.0,
            translate: [0.0; 3],
        };
        match ty {
            "obj" | "ply" => {
                self.check_props(el, &["filename", "to_world", "face_normals"], &[])?;
                let name = Self::string(el, "filename")?.ok_or_else(|| el.err("the filename is required"))?;
                let ext_ok = Path::new(name)
                    .extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| e.eq_ignore_ascii_case(ty));
                if !ext_ok {
                    return Err(el.err(format!("\"{name}\" does not end in .{ty}")));
                }
                if Self::boolean(el, "face_normals")? == Some(true) {
                    self.warn(
                        el,
                        "face_normals: tricut shades a mesh flat only when it has no normals; its normals are used",
                    );
                }
                shape.mesh = Some(name.to_string());
            }
            "sphere" => {
                self.check_props(el, &["center", "radius", "to_world"], &[])?;
                let center = match Self::prop(el, "center") {
                    Some(p) => xyz(p)?,
                    None => [0.0; 3],
                };
                let radius = Self::float(el, "radius")?.unwrap_or(1.0);
                shape.sphere = Some(SphereFile { center, radius });
            }
            "rectangle" => {
                self.check_props(el, &["to_world"], &[])?;
                shape.quad = Some(QuadFile {
                    center: [0.0; 3],
                    normal: [0.0, 0.0, 1.0],
                    size: [2.0, 2.0],
                });
            }
            "cube" => {
                self.check_props(el, &["to_world"], &[])?;
                shape.cuboid = Some(BoxFile {
                    min: [-1.0; 3],
                    max: [1.0; 3],
                });
            }
            "disk" => {
                self.check_props(el, &["to_world"], &[])?;
                shape.disk = Some(DiskFile {
                    center: [0.0; 3],
                    normal: [0.0, 0.0, 1.0],
                    radius: 1.0,
                });
            }
            _ => {
                return Err(el.err("not a shape tricut reads (obj, ply, sphere, rectangle, cube, disk)"));
            }
        }
        if Self::boolean(el, "flip_normals")? == Some(true) {
            return Err(Self::prop(el, "flip_normals")
                .unwrap_or(el)
                .err("flip_normals is not read; reverse the mesh's winding"));
        }
        let (m, _) = Self::to_world(el)?;
        if m != DMat4::IDENTITY {
            let r = |i: usize| {
                let row = m.row(i);
                [row.x, row.y, row.z, row.w]
            };
            shape.matrix = Some([r(0), r(1), r(2)]);
        }
        let surface = self.surface(el)?;
        shape.material = Some(self.material(el, &surface, file)?);
        file.shapes.push(shape);
        Ok(())
    }

    fn emitter(&mut self, el: &El, file: &mut SceneFile) -> Result<()> {
        let ty = el.attr("type").unwrap_or("");
        let mut l = LightFile {
            kind: None,
            ..LightFile::default()
        };
        let (m, lookat) = Self::to_world(el)?;
        match ty {
            "point" => {
                self.check_props(el, &["position", "intensity", "to_world"], &[])?;
                l.kind = Some("point".into());
                let p = match Self::prop(el, "position") {
                    Some(p) => DVec3::from_array(xyz(p)?),
                    None => DVec3::ZERO,
                };
                l.position = Some(m.transform_point3(p).to_array());
                l.intensity = Some(Self::rgb(el, "intensity")?.unwrap_or([1.0; 3]));
            }
            "spot" => {
                self.check_props(el, &["intensity", "cutoff_angle", "beam_width", "to_world"], &[])?;
                l.kind = Some("spot".into());
                let cutoff = Self::float(el, "cutoff_angle")?.unwrap_or(DEFAULT_CUTOFF);
                let beam = Self::float(el, "beam_width")?.unwrap_or(0.75 * cutoff);
                if beam < cutoff {
                    self.warn(
                        el,
                        format!("tricut's spot is a hard cone: full intensity out to the cutoff_angle {cutoff}° (Mitsuba fades it from beam_width {beam}°)"),
                    );
                }
                l.angle = Some(cutoff);
                match lookat {
                    Some([o, t, _]) => {
                        l.position = Some(o);
                        l.direction = Some((DVec3::from_array(t) - DVec3::from_array(o)).to_array());
                    }
                    None => {
                        l.position = Some(m.transform_point3(DVec3::ZERO).to_array());
                        l.direction = Some(m.transform_vector3(DVec3::Z).to_array());
                    }
                }
                l.intensity = Some(Self::rgb(el, "intensity")?.unwrap_or([1.0; 3]));
            }
            "directional" => {
                self.check_props(el, &["direction", "irradiance", "to_world"], &[])?;
                l.kind = Some("directional".into());
                let d = match Self::prop(el, "direction") {
                    Some(p) => DVec3::from_array(xyz(p)?),
                    None => DVec3::Z,
                };
                l.direction = Some(m.transform_vector3(d).to_array());
                l.irradiance = Some(Self::rgb(el, "irradiance")?.unwrap_or([1.0; 3]));
            }
            "constant" => {
                self.check_props(el, &["radiance"], &[])?;
                l.kind = Some("environment".into());
                l.radiance = Some(Self::rgb(el, "radiance")?.unwrap_or([1.0; 3]));
            }
            "envmap" => {
                self.check_props(el, &["filename", "to_world"], &[])?;
                if let Some(s) = Self::float(el, "scale")?
                    && s != 1.0
                {
                    return Err(Self::prop(el, "scale")
                        .unwrap_or(el)
                        .err("an envmap scale other than 1 is not read; scale the EXR"));
                }
                let name = Self::string(el, "filename")?.ok_or_else(|| el.err("the filename is required"))?;
                if !name.to_ascii_lowercase().ends_with(".exr") {
                    return Err(el.err(format!("\"{name}\": tricut reads EXR environment maps only")));
                }
                // A turn about +y only: it shifts the map's columns (whole ones, see u_offset).
                let x = m.x_axis;
                let turn_y = m.y_axis == DVec4::Y
                    && m.w_axis == DVec4::W
                    && x.y == 0.0
                    && x.w == 0.0
                    && ((x.x * x.x + x.z * x.z) - 1.0).abs() < 1e-9
                    && (m.z_axis - DVec4::new(-x.z, 0.0, x.x, 0.0)).length() < 1e-9;
                if !turn_y {
                    return Err(el.err("an envmap's to_world may only turn it about +y"));
                }
                let alpha = (-x.z).atan2(x.x);
                l.kind = Some("environment".into());
                l.map = Some(name.to_string());
                // Mitsuba's envmap reads direction d at u = atan2(d.x, −d.z)/2π (mod 1), tricut's
                // at u = atan2(d.z, d.x)/2π: with d = (cos φ, ·, sin φ), atan2(cos φ, −sin φ) =
                // φ + π/2, so Mitsuba's column is tricut's plus a quarter turn.
                // A turn by α about +y reads d through R⁻¹, which adds α to its φ.
                l.u_offset = Some(MITSUBA_ENV_U_OFFSET + alpha / std::f64::consts::TAU);
            }
            "area" => return Err(el.err("an area emitter belongs inside a <shape>")),
            _ => return Err(el.err("not an emitter tricut reads (area, point, spot, directional, constant, envmap)")),
        }
        file.lights.push(l);
        Ok(())
    }
}

/// The `u_offset` of a Mitsuba latitude-longitude map in tricut's convention: the column, as a
/// fraction of the width, that tricut's φ = 0 (+x) reads (see [`LightFile::u_offset`]).
pub const MITSUBA_ENV_U_OFFSET: f64 = 0.25;
