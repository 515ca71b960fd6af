//! `[[materials]]`: translucent (a preset and/or coefficients, made into a dipole), diffuse and
//! emitter, each with only the keys of its type.

use std::collections::HashMap;

use super::check::{At, Loader, V};
use super::{DEFAULT_ALBEDO, DEFAULT_ETA, DEFAULT_RADIANCE};
use crate::error::Result;
use crate::physics::{Dipole, find_preset, preset_names};
use crate::scene::file::MaterialFile;
use crate::scene::{Material, MaterialKind};

const TRANSLUCENT_KEYS: &[&str] = &["preset", "sigma_s_prime", "sigma_a", "eta", "mm_per_unit"];
const DIFFUSE_KEYS: &[&str] = &["albedo"];
const EMITTER_KEYS: &[&str] = &["radiance"];

impl Loader<'_> {
    pub(super) fn materials(&self, list: &[MaterialFile]) -> Result<Vec<Material>> {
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
}
