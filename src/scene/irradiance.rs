//! How many irradiance points each translucent object gets (`[irradiance]` of the scene
//! file, `--irradiance-points` on the command line).
//!
//! * `spacing = "auto"` (the default): each object's points are spaced `AUTO_SPACING_ZR`
//!   times the smallest `z_r = 1/σ_t'` of its material over the three channels. z_r is the
//!   width of the dipole's peak; the near-field kernel ([`crate::physics::Dipole::rd_point`])
//!   integrates R_d over a point's own area, so the points need only resolve that width, not
//!   sample inside it. The factor was chosen from measurements (docs/scenes.md).
//! * `spacing = "<k> zr"`: the same with factor `k`.
//! * `spacing = <number>`: one spacing in scene units for every translucent object.
//!
//! An object of area `A_o` at spacing `h` gets `N_o = ⌈A_o / h²⌉` points, each standing for
//! `A_o / N_o`. A `count` in the file caps the total: when the spacings ask for more, every
//! spacing is widened by the same factor until the total fits, and a warning names the spacing
//! the cap forced. Without a count the cap is [`super::load::MAX_IRRADIANCE_POINTS`] (and the
//! memory limit checks the result before the render starts).
//!
//! `--irradiance-points N` keeps its own meaning: exactly N points, shared among the
//! translucent objects by area, whatever the file says.

use super::{Material, MaterialKind, Object};

/// Spacing of `"auto"`, in units of a material's smallest z_r. 0.7: on curved meshes, where a
/// triangle holds a few points, the sum is within 2% of the same render with 16× the points
/// on 97.6% of the marble bunny's pixels at 0.7 z_r (90% at 1 z_r, 96% at 0.8, 99.4% at 0.6;
/// skim-milk bunny: 98% at 1, 100% at 0.7), with Voronoi cell weights (`stages::placement`);
/// measured 2026-12-18 in `tests/discretisation.rs`'s set-up. Flat faces need less: the slab is
/// within 0.21% of its closed form at 1 z_r, and `scenes/slab.toml` asks for that.
pub const AUTO_SPACING_ZR: f64 = 0.7;

/// How the points were sized.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpacingRule {
    /// A total shared by area (`--irradiance-points`).
    Count,
    /// `factor` × the smallest z_r of each material; `auto` when it was the default.
    ZrMultiple { factor: f64, auto: bool },
    /// One spacing in scene units.
    Units(f64),
}

/// The resolved plan: generated points per object (0 for objects that are not translucent).
#[derive(Debug, Clone, PartialEq)]
pub struct IrradiancePlan {
    pub rule: SpacingRule,
    /// Points generated per object id, before culling.
    pub per_object: Vec<u32>,
    /// The spacing each object's rule asked for, scene units (0: not translucent; for
    /// `Count`, the spacing the count gives).
    pub wanted_spacing: Vec<f64>,
    /// True when a cap (the file's count, or the global maximum) lowered the counts.
    pub capped: bool,
}

impl IrradiancePlan {
    /// Total points generated.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.per_object.iter().map(|&n| u64::from(n)).sum()
    }

    /// The spacing object `o` ends up with, `sqrt(A_o / N_o)` (0 without points).
    #[must_use]
    pub fn spacing(&self, objects: &[Object], o: usize) -> f64 {
        match self.per_object.get(o) {
            Some(&n) if n > 0 => (objects[o].area / f64::from(n)).sqrt(),
            _ => 0.0,
        }
    }
}

/// The smallest z_r over the channels of a translucent material (scene units).
#[must_use]
pub fn min_z_r(material: &Material) -> Option<f64> {
    match &material.kind {
        MaterialKind::Translucent { dipole, .. } => Some(dipole.z_r_f64.iter().copied().fold(f64::INFINITY, f64::min)),
        _ => None,
    }
}

/// Shares `total` points among `areas` (0 for objects without points) in proportion: floors,
/// at least one per object with area, then the remainder by largest fraction (ties to the
/// lower index), so the counts sum to exactly `total` whenever `total` ≥ the number of objects.
#[must_use]
pub fn share_by_area(total: u32, areas: &[f64]) -> Vec<u32> {
    let sum: f64 = areas.iter().sum();
    if !(sum > 0.0) || total == 0 {
        return vec![0; areas.len()];
    }
    let exact: Vec<f64> = areas.iter().map(|a| f64::from(total) * a / sum).collect();
    let mut n: Vec<u32> = exact
        .iter()
        .zip(areas)
        .map(|(e, &a)| if a > 0.0 { (e.floor() as u32).max(1) } else { 0 })
        .collect();
    let given: u64 = n.iter().map(|&v| u64::from(v)).sum();
    let mut left = u64::from(total).saturating_sub(given);
    let mut order: Vec<usize> = (0..areas.len()).filter(|&i| areas[i] > 0.0).collect();
    order.sort_by(|&a, &b| {
        (exact[b] - exact[b].floor())
            .total_cmp(&(exact[a] - exact[a].floor()))
            .then(a.cmp(&b))
    });
    for &i in order.iter().cycle().take(order.len().max(1) * 2) {
        if left == 0 {
            break;
        }
        n[i] += 1;
        left -= 1;
    }
    n
}

/// Resolves the plan. `count_override` is `--irradiance-points`; `cap` is the file's count,
/// else `max_total`. Returns the plan and, when a cap forced wider spacings, the warning.
#[must_use]
pub fn plan(
    rule: SpacingRule,
    count_override: Option<u32>,
    cap: Option<u32>,
    max_total: u32,
    materials: &[Material],
    objects: &[Object],
) -> (IrradiancePlan, Option<String>) {
    let areas: Vec<f64> = objects
        .iter()
        .map(|o| {
            if min_z_r(&materials[o.material as usize]).is_some() {
                o.area
            } else {
                0.0
            }
        })
        .collect();
    if let Some(n) = count_override {
        let per_object = share_by_area(n, &areas);
        let wanted_spacing = areas
            .iter()
            .zip(&per_object)
            .map(|(a, &k)| if k > 0 { (a / f64::from(k)).sqrt() } else { 0.0 })
            .collect();
        let plan = IrradiancePlan {
            rule: SpacingRule::Count,
            per_object,
            wanted_spacing,
            capped: false,
        };
        return (plan, None);
    }
    let wanted_spacing: Vec<f64> = objects
        .iter()
        .map(|o| match (min_z_r(&materials[o.material as usize]), rule) {
            (None, _) => 0.0,
            (Some(z), SpacingRule::ZrMultiple { factor, .. }) => factor * z,
            (Some(_), SpacingRule::Units(h)) => h,
            (Some(z), SpacingRule::Count) => AUTO_SPACING_ZR * z,
        })
        .collect();
    let wanted: Vec<f64> = areas
        .iter()
        .zip(&wanted_spacing)
        .map(|(&a, &h)| {
            if a > 0.0 && h > 0.0 {
                (a / (h * h)).ceil().max(1.0)
            } else {
                0.0
            }
        })
        .collect();
    let total: f64 = wanted.iter().sum();
    let limit = f64::from(cap.unwrap_or(max_total).min(max_total));
    let (per_object, capped) = if total <= limit {
        (wanted.iter().map(|&n| n as u32).collect::<Vec<_>>(), false)
    } else {
        // Every spacing widened by the same factor, so the densities keep their ratios: the
        // cap shared in proportion to the wanted counts, exactly (the total is the count).
        (share_by_area(limit as u32, &wanted), true)
    };
    let plan = IrradiancePlan {
        rule,
        per_object,
        wanted_spacing,
        capped,
    };
    let warning = capped.then(|| {
        let what = match cap {
            Some(c) if c < max_total => format!("irradiance.count = {c} caps the points"),
            _ => format!("the points are capped at {max_total}"),
        };
        let spacings: Vec<String> = (0..objects.len())
            .filter(|&o| plan.per_object[o] > 0)
            .map(|o| {
                format!(
                    "{} at {:.4} (wanted {:.4})",
                    objects[o].name,
                    plan.spacing(objects, o),
                    plan.wanted_spacing[o]
                )
            })
            .collect();
        format!(
            "{what} ({} wanted): the spacing is widened to {} scene units; the discretisation, not epsilon, may limit the picture",
            total as u64,
            spacings.join(", ")
        )
    });
    (plan, warning)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn share_by_area_sums_to_total_and_follows_area() {
        let n = share_by_area(1000, &[1.0, 0.0, 2.0, 0.001]);
        assert_eq!(n.iter().sum::<u32>(), 1000);
        assert_eq!(n[1], 0);
        assert!(n[3] >= 1, "a tiny object still gets a point: {n:?}");
        assert!((i64::from(n[2]) - 2 * i64::from(n[0])).abs() <= 2, "{n:?}");
        assert_eq!(share_by_area(7, &[0.0, 0.0]), vec![0, 0]);
    }
}
