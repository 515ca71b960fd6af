//! tricut scene → Mitsuba 3 XML (and the side file that keeps tricut's own settings).
//!
//! The inverse of [`super::import`]: a translucent material becomes a `dielectric` boundary
//! (int_ior = η, ext_ior = 1) around a `homogeneous` interior medium with σ_s = σ_s' and an
//! isotropic phase function (g = 0, so σ_s' = σ_s), σ_t = σ_s' + σ_a and albedo σ_s/σ_t, in
//! mm⁻¹, with `scale` = mm_per_unit; η = 1 becomes a `null` boundary. Primitives become
//! Mitsuba's unit shapes with a `to_world` whose image is the same surface, facing the same way.
//! A diffuse material becomes a `twosided` `diffuse`, as tricut's diffuse surfaces are two-sided.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};

use crate::error::{Error, Result};
use crate::scene::file::{SceneFile, ShapeFile, parse_scene_file};
use crate::scene::mesh::{Transform, quad_frame};
use crate::scene::{MaterialKind, Overrides, load_scene};

/// Writes `scene` (a tricut TOML scene) as Mitsuba XML to `out`, and its tricut settings to
/// the side file beside it ([`super::side_file_path`]). Both are written to hidden temporary
/// names and renamed when complete.
///
/// # Errors
/// Whatever loading `scene` reports, or an I/O error naming the output.
pub fn export(scene: &Path, out: &Path) -> Result<()> {
    let out_dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let (xml, side) = export_to_string(scene, out_dir)?;
    let side_path = super::side_file_path(out);
    write_atomically(&side_path, &side)?;
    write_atomically(out, &xml)
}

fn write_atomically(path: &Path, text: &str) -> Result<()> {
    let name = path
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, text).map_err(|e| Error::io(path, e))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// A number as Rust prints it: the shortest text that parses back to the same f64.
fn num(x: f64) -> String {
    format!("{x}")
}

fn triple(v: [f64; 3]) -> String {
    format!("{}, {}, {}", num(v[0]), num(v[1]), num(v[2]))
}

/// The XML and side-file text of `scene`; mesh and map paths are written relative to
/// `out_dir` when it is the scene's directory, else absolute.
///
/// # Errors
/// Whatever loading `scene` reports.
pub fn export_to_string(scene: &Path, out_dir: &Path) -> Result<(String, String)> {
    // Loading validates everything and resolves presets; the file keeps the shapes as written.
    let world = load_scene(scene, &Overrides::default())?;
    let text = std::fs::read_to_string(scene).map_err(|e| Error::io(scene, e))?;
    let file: SceneFile = parse_scene_file(&text).map_err(|e| Error::input(scene, "scene", e.message))?;
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| Error::input(scene, "scene", e.message().trim()))?;
    let scene_dir = scene
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let same_dir = std::fs::canonicalize(scene_dir).ok() == std::fs::canonicalize(out_dir).ok();
    let path_of = |p: &str| -> String {
        if same_dir || Path::new(p).is_absolute() {
            p.to_string()
        } else {
            let full: PathBuf = scene_dir.join(p);
            std::fs::canonicalize(&full).unwrap_or(full).display().to_string()
        }
    };

    let mut x = String::new();
    let _ = writeln!(x, "<?xml version=\"1.0\" encoding=\"utf-8\"?>");
    let _ = writeln!(
        x,
        "<!-- Written by tricut export; tricut's own settings are in the .tricut.toml beside it. -->"
    );
    let _ = writeln!(x, "<scene version=\"3.0.0\">");
    // tricut's own settings live in the side file; Mitsuba needs an integrator to render.
    // Unbounded depth (-1): subsurface paths take many scattering events.
    let _ = writeln!(
        x,
        "    <integrator type=\"volpath\"><integer name=\"max_depth\" value=\"-1\"/></integrator>"
    );
    let c = &file.camera;
    let _ = writeln!(x, "    <sensor type=\"perspective\">");
    let _ = writeln!(x, "        <string name=\"fov_axis\" value=\"y\"/>");
    let _ = writeln!(x, "        <float name=\"fov\" value=\"{}\"/>", num(c.fov));
    let _ = writeln!(
        x,
        "        <transform name=\"to_world\"><lookat origin=\"{}\" target=\"{}\" up=\"{}\"/></transform>",
        triple(c.eye),
        triple(c.target),
        triple(c.up)
    );
    let _ = writeln!(
        x,
        "        <sampler type=\"independent\"><integer name=\"sample_count\" value=\"{}\"/></sampler>",
        file.render.spp
    );
    let _ = writeln!(
        x,
        "        <film type=\"hdrfilm\"><integer name=\"width\" value=\"{}\"/><integer name=\"height\" value=\"{}\"/><rfilter type=\"box\"/></film>",
        file.render.width, file.render.height
    );
    let _ = writeln!(x, "    </sensor>");

    for (i, s) in file.shapes.iter().enumerate() {
        let mat_name = s.material.as_deref().unwrap_or_default();
        let material = world
            .materials
            .iter()
            .find(|m| m.name == mat_name)
            .ok_or_else(|| Error::input(scene, format!("shapes[{i}].material"), "undefined"))?;
        let (ty, body) = shape_xml(s, &path_of);
        let _ = writeln!(x, "    <shape type=\"{ty}\">");
        x.push_str(&body);
        let m = shape_matrix(s);
        if let Some(m) = m {
            let _ = writeln!(
                x,
                "        <transform name=\"to_world\"><matrix value=\"{m}\"/></transform>"
            );
        }
        match &material.kind {
            MaterialKind::Diffuse { albedo } => {
                // tricut's diffuse surfaces reflect on both sides; Mitsuba's `diffuse` only on
                // the side its normal faces, so it is wrapped in `twosided`.
                let a = albedo.map(f64::from);
                let _ = writeln!(
                    x,
                    "        <bsdf type=\"twosided\"><bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"{}\"/></bsdf></bsdf>",
                    triple(a)
                );
            }
            MaterialKind::Emitter { radiance } => {
                let _ = writeln!(
                    x,
                    "        <bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0\"/></bsdf>"
                );
                let _ = writeln!(
                    x,
                    "        <emitter type=\"area\"><rgb name=\"radiance\" value=\"{}\"/></emitter>",
                    triple(radiance.map(f64::from))
                );
            }
            MaterialKind::Translucent {
                sigma_s_prime_mm,
                sigma_a_mm,
                eta,
                mm_per_unit,
                ..
            } => {
                if *eta == 1.0 {
                    let _ = writeln!(x, "        <bsdf type=\"null\"/>");
                } else {
                    let _ = writeln!(
                        x,
                        "        <bsdf type=\"dielectric\"><float name=\"int_ior\" value=\"{}\"/><float name=\"ext_ior\" value=\"1\"/></bsdf>",
                        num(*eta)
                    );
                }
                let sigma_t: [f64; 3] = [0, 1, 2].map(|k| sigma_s_prime_mm[k] + sigma_a_mm[k]);
                let albedo: [f64; 3] = [0, 1, 2].map(|k| sigma_s_prime_mm[k] / sigma_t[k]);
                // Mitsuba reads an `rgb` as a reflectance and refuses components above 1, so
                // σ_t is divided and `scale` multiplied by the same power of two (exact in
                // binary: σ_t · scale, the coefficient in scene units, is unchanged).
                let (sigma_t, scale) = unit_sigma_t(sigma_t, *mm_per_unit);
                let _ = writeln!(x, "        <medium type=\"homogeneous\" name=\"interior\">");
                let _ = writeln!(x, "            <rgb name=\"sigma_t\" value=\"{}\"/>", triple(sigma_t));
                let _ = writeln!(x, "            <rgb name=\"albedo\" value=\"{}\"/>", triple(albedo));
                let _ = writeln!(x, "            <float name=\"scale\" value=\"{}\"/>", num(scale));
                let _ = writeln!(x, "            <phase type=\"isotropic\"/>");
                let _ = writeln!(x, "        </medium>");
            }
        }
        let _ = writeln!(x, "    </shape>");
    }

    for l in &file.lights {
        let kind = l.kind.as_deref().unwrap_or_default();
        let rgb = |v: Option<[f64; 3]>| triple(v.unwrap_or([1.0; 3]));
        match kind {
            "point" => {
                let _ = writeln!(
                    x,
                    "    <emitter type=\"point\"><point name=\"position\" value=\"{}\"/><rgb name=\"intensity\" value=\"{}\"/></emitter>",
                    triple(l.position.unwrap_or([0.0; 3])),
                    rgb(l.intensity)
                );
            }
            "spot" => {
                let p = DVec3::from_array(l.position.unwrap_or([0.0; 3]));
                let d = DVec3::from_array(l.direction.unwrap_or([0.0, -1.0, 0.0]));
                let up = if d.normalize().y.abs() > 0.9 {
                    DVec3::Z
                } else {
                    DVec3::Y
                };
                let angle = num(l.angle.unwrap_or(crate::scene::load::DEFAULT_SPOT_ANGLE));
                let _ = writeln!(
                    x,
                    "    <emitter type=\"spot\"><transform name=\"to_world\"><lookat origin=\"{}\" target=\"{}\" up=\"{}\"/></transform>\
                     <float name=\"cutoff_angle\" value=\"{angle}\"/><float name=\"beam_width\" value=\"{angle}\"/><rgb name=\"intensity\" value=\"{}\"/></emitter>",
                    triple(p.to_array()),
                    triple((p + d).to_array()),
                    triple(up.to_array()),
                    rgb(l.intensity)
                );
            }
            "directional" => {
                let _ = writeln!(
                    x,
                    "    <emitter type=\"directional\"><vector name=\"direction\" value=\"{}\"/><rgb name=\"irradiance\" value=\"{}\"/></emitter>",
                    triple(l.direction.unwrap_or([0.0, -1.0, 0.0])),
                    rgb(l.irradiance)
                );
            }
            _ => match &l.map {
                Some(map) => {
                    // Mitsuba turned by α about +y reads tricut's u_offset 0.25 + α/360°.
                    let alpha = 360.0 * (l.u_offset.unwrap_or(0.0) - super::import::MITSUBA_ENV_U_OFFSET);
                    let _ = writeln!(
                        x,
                        "    <emitter type=\"envmap\"><string name=\"filename\" value=\"{}\"/><transform name=\"to_world\"><rotate y=\"1\" angle=\"{}\"/></transform></emitter>",
                        xml_escape(&path_of(map)),
                        num(alpha)
                    );
                }
                None => {
                    let _ = writeln!(
                        x,
                        "    <emitter type=\"constant\"><rgb name=\"radiance\" value=\"{}\"/></emitter>",
                        rgb(l.radiance)
                    );
                }
            },
        }
    }
    let _ = writeln!(x, "</scene>");

    // The side file: the scene's own [vpls], [irradiance] and [method] tables as written, and
    // the seed (the film and spp are in the XML).
    let mut side = toml::Table::new();
    let mut render = toml::Table::new();
    render.insert("seed".into(), toml::Value::Integer(file.render.seed as i64));
    side.insert("render".into(), toml::Value::Table(render));
    for key in ["vpls", "irradiance", "method"] {
        if let Some(v) = table.get(key) {
            side.insert(key.into(), v.clone());
        }
    }
    let side_text = format!(
        "# tricut's settings for the Mitsuba scene beside this file (written by tricut export).\n{}",
        toml::to_string(&side).map_err(|e| Error::input(scene, "side file", e))?
    );
    Ok((x, side_text))
}

/// `sigma_t / 2^k` and `scale · 2^k` with the smallest k ≥ 0 that brings every component of
/// `sigma_t` to at most 1.
fn unit_sigma_t(sigma_t: [f64; 3], scale: f64) -> ([f64; 3], f64) {
    let largest = sigma_t.iter().copied().fold(0.0, f64::max);
    let mut f = 1.0;
    while largest / f > 1.0 {
        f *= 2.0;
    }
    (sigma_t.map(|s| s / f), scale * f)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The Mitsuba shape type and its own parameters.
fn shape_xml(s: &ShapeFile, path_of: &dyn Fn(&str) -> String) -> (&'static str, String) {
    if let Some(p) = s.mesh.as_ref().or(s.obj.as_ref()) {
        let ply = s.obj.is_none() && p.to_ascii_lowercase().ends_with(".ply");
        return (
            if ply { "ply" } else { "obj" },
            format!(
                "        <string name=\"filename\" value=\"{}\"/>\n",
                xml_escape(&path_of(p))
            ),
        );
    }
    if let Some(sp) = &s.sphere {
        return (
            "sphere",
            format!(
                "        <point name=\"center\" value=\"{}\"/>\n        <float name=\"radius\" value=\"{}\"/>\n",
                triple(sp.center),
                num(sp.radius)
            ),
        );
    }
    if s.quad.is_some() {
        return ("rectangle", String::new());
    }
    if s.cuboid.is_some() {
        return ("cube", String::new());
    }
    ("disk", String::new())
}

/// The affine map (as Mitsuba's row-major 4×4 text) from the Mitsuba unit shape to the tricut
/// shape as placed, or `None` for the identity.
fn shape_matrix(s: &ShapeFile) -> Option<String> {
    // The unit shape onto the primitive as written. The quad and disk frames are negated so
    // that the unit shape's corner (1, 1) lands on tricut's first corner c − u w/2 − v h/2
    // (the disk: the same choice); both keep the normal, +z → n.
    let (mut lin, mut t) = if let Some(q) = &s.quad {
        let n = DVec3::from_array(q.normal).normalize();
        let (u, v) = quad_frame(n);
        (
            DMat3::from_cols(-u * (0.5 * q.size[0]), -v * (0.5 * q.size[1]), n),
            DVec3::from_array(q.center),
        )
    } else if let Some(b) = &s.cuboid {
        let (lo, hi) = (DVec3::from_array(b.min), DVec3::from_array(b.max));
        (DMat3::from_diagonal(0.5 * (hi - lo)), 0.5 * (lo + hi))
    } else if let Some(d) = &s.disk {
        let n = DVec3::from_array(d.normal).normalize();
        let (u, v) = quad_frame(n);
        (
            DMat3::from_cols(-u * d.radius, -v * d.radius, n),
            DVec3::from_array(d.center),
        )
    } else {
        (DMat3::IDENTITY, DVec3::ZERO)
    };
    // Then scale, rotate_y, translate; then the shape's own matrix.
    let tf = Transform {
        scale: s.scale,
        rotate_y_deg: s.rotate_y,
        translate: DVec3::from_array(s.translate),
    };
    lin = tf.linear() * lin;
    t = tf.linear() * t + tf.translate;
    if let Some(m) = &s.matrix {
        let a = DMat3::from_cols(
            DVec3::new(m[0][0], m[1][0], m[2][0]),
            DVec3::new(m[0][1], m[1][1], m[2][1]),
            DVec3::new(m[0][2], m[1][2], m[2][2]),
        );
        lin = a * lin;
        t = a * t + DVec3::new(m[0][3], m[1][3], m[2][3]);
    }
    if lin == DMat3::IDENTITY && t == DVec3::ZERO {
        return None;
    }
    let r = |i: usize| {
        let row = lin.row(i);
        format!("{} {} {} {}", num(row.x), num(row.y), num(row.z), num(t[i]))
    };
    Some(format!("{} {} {} 0 0 0 1", r(0), r(1), r(2)))
}
