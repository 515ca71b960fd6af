//! `[render]`, `[method]`, `[vpls]` and `[irradiance]`: the numbers of a scene, each from its
//! key or from the command-line flag that overrides it.

use super::check::{At, Loader};
use super::{MAX_BOUNCES, MAX_CUT, MAX_IMAGE_SIDE, MAX_IRRADIANCE_POINTS, MAX_SHADING_POINTS, MAX_VPLS};
use crate::error::Result;
use crate::scene::file::{MethodFile, SceneFile, SpacingFile};
use crate::scene::irradiance::{self, IrradiancePlan, SpacingRule};
use crate::scene::{JbIrradiance, Material, Method, MethodSettings, Object, Overrides, RenderSettings, VplSettings};

/// `[vpls]` as validated; the clamp distance is resolved once the scene's size is known.
pub(super) struct PendingVpls {
    count: u32,
    bounces: u32,
    /// As given: 0 means "1% of the diagonal".
    clamp: f64,
}

/// `[irradiance]` and `--irradiance-points` as validated; the plan needs the objects.
pub(super) struct PendingIrradiance {
    /// `--irradiance-points`.
    total: Option<u32>,
    /// `irradiance.count`.
    cap: Option<u32>,
    spacing: SpacingRule,
}

impl Loader<'_> {
    pub(super) fn render(&self, f: &SceneFile, ov: &Overrides) -> Result<RenderSettings> {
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

    pub(super) fn method(&self, f: &SceneFile, ov: &Overrides) -> Result<MethodSettings> {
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

    pub(super) fn vpls(&self, f: &SceneFile, ov: &Overrides) -> Result<PendingVpls> {
        let count = self.count("vpls.count", "--vpls", f.vpls.count, ov.vpls, 1, MAX_VPLS)?;
        let bounces = self.count("vpls.bounces", "", f.vpls.bounces, None, 0, MAX_BOUNCES)?;
        let clamp = self.finite("vpls.clamp", f.vpls.clamp)?;
        if clamp < 0.0 {
            return Err(self.err(At::Key("vpls.clamp"), format!("{clamp} must be >= 0")));
        }
        Ok(PendingVpls { count, bounces, clamp })
    }

    /// The `[vpls]` settings, with a clamp of 0 resolved to 1% of the scene's `diagonal`.
    pub(super) fn place_vpls(&self, v: PendingVpls, diagonal: f64) -> Result<VplSettings> {
        let clamp = if v.clamp == 0.0 { 0.01 * diagonal } else { v.clamp } as f32;
        if !(clamp.is_finite() && clamp > 0.0) {
            return Err(self.err(
                At::Key("vpls.clamp"),
                format!("resolves to {clamp}, which is not a positive f32"),
            ));
        }
        Ok(VplSettings {
            count: v.count,
            bounces: v.bounces,
            clamp,
        })
    }

    pub(super) fn irradiance(&self, f: &SceneFile, ov: &Overrides) -> Result<PendingIrradiance> {
        let total = match ov.irradiance_points {
            Some(n) => Some(self.count("", "--irradiance-points", 0, Some(n), 1, MAX_IRRADIANCE_POINTS)?),
            None => None,
        };
        let cap = match f.irradiance.count {
            Some(n) => Some(self.count("irradiance.count", "", n, None, 1, MAX_IRRADIANCE_POINTS)?),
            None => None,
        };
        let spacing = self.spacing(f.irradiance.spacing.as_ref())?;
        Ok(PendingIrradiance { total, cap, spacing })
    }

    /// The irradiance plan over the built objects and the total it comes to (a warning if the
    /// cap forced it).
    pub(super) fn plan_irradiance(
        &mut self,
        p: PendingIrradiance,
        materials: &[Material],
        objects: &[Object],
    ) -> (IrradiancePlan, u32) {
        let (plan, capped) = irradiance::plan(p.spacing, p.total, p.cap, MAX_IRRADIANCE_POINTS, materials, objects);
        if let Some(w) = capped {
            self.warn("irradiance", w);
        }
        // `--irradiance-points N` means N, also where no object is translucent to take them.
        let count = match p.total {
            Some(n) if plan.total() == 0 => n,
            _ => plan.total().min(u64::from(MAX_IRRADIANCE_POINTS)) as u32,
        };
        (plan, count)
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
}
