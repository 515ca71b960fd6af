//! `[[lights]]`: point, spot, directional and environment lights (a constant or an EXR map),
//! each with only the keys of its type; positions stay f64 in file coordinates
//! (`Light<DVec3>`) until the origin is known.

use glam::{DVec3, Vec3};

use super::check::{At, Loader};
use super::{DEFAULT_LIGHT_POWER, DEFAULT_SPOT_ANGLE};
use crate::error::Result;
use crate::scene::file::LightFile;
use crate::scene::{EnvMap, Light};

impl Loader<'_> {
    /// Validated lights, positions still in file coordinates.
    pub(super) fn lights(&self, list: &[LightFile]) -> Result<Vec<Light<DVec3>>> {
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
                "point" => Light::Point {
                    position: position()?,
                    intensity: power("intensity", l.intensity)?,
                },
                "spot" => {
                    let angle = self.finite(&item("angle"), l.angle.unwrap_or(DEFAULT_SPOT_ANGLE))?;
                    if !(angle > 0.0 && angle <= 180.0) {
                        return Err(self.err(At::Key(&item("angle")), format!("{angle} must be in (0, 180] degrees")));
                    }
                    Light::Spot {
                        position: position()?,
                        direction: direction()?,
                        cos_angle: angle.to_radians().cos() as f32,
                        intensity: power("intensity", l.intensity)?,
                    }
                }
                "directional" => Light::Directional {
                    direction: direction()?,
                    irradiance: power("irradiance", l.irradiance)?,
                },
                _ => Light::Environment {
                    map: self.environment(l, &label)?,
                },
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

    /// The lights re-centred on `origin`, in f32.
    pub(super) fn place_lights(&self, pending: Vec<Light<DVec3>>, origin: DVec3) -> Result<Vec<Light>> {
        let lights: Vec<Light> = pending
            .into_iter()
            .map(|l| l.map_position(|p| super::recentre(p, origin)))
            .collect();
        if let Some(i) = lights.iter().position(|l| match l {
            Light::Point { position, .. } | Light::Spot { position, .. } => !position.is_finite(),
            _ => false,
        }) {
            return Err(self.err(
                At::Key(&format!("lights[{i}]: position")),
                "too far from the scene to be represented in f32 after re-centring",
            ));
        }
        Ok(lights)
    }
}
