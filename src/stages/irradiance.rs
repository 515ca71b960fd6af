//! Stage `irradiance`: places irradiance points on the translucent surfaces the camera sees
//! (docs/design.md §1 and §2.6).
//!
//! Reads: the world (translucent objects, their triangles and materials) and the visible
//! translucent shading points of the whole frame (culling needs every visible point, so it runs before any tile).
//! Writes: the irradiance table and the culling report.
//!
//! Placement: each translucent object gets the points its plan gives it
//! (`scene::irradiance`: a spacing from its material's z_r, a spacing in scene units, or a
//! total shared by area); `stages::placement` lays them out: planar patches (triangles, and
//! pairs of triangles that form a parallelogram, such as a quad or a box face) get their share
//! by systematic sampling of the area CDF (one jitter per object, so every patch gets its
//! expected count to within one), and on each patch the points form rows of nearly square
//! cells in the surface's own metric, with no seam along a quad's diagonal. Each point stands
//! for its Voronoi cell among the object's points (`placement::voronoi_areas`, computed before
//! culling so that a kept point's cell is bounded by every neighbour): `Σ A_i f(x_i)` is then a
//! quadrature of `∫ f dA` whose weights follow the points where the rows meet at a mesh's
//! triangle edges.
//!
//! Culling: a point is kept only if it lies within the tail radius R of some visible shading
//! point of its object, where R is the smallest radius whose dipole tail is ≤ 10⁻³ of the total
//! diffuse reflectance in every channel.

use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::rng::{Rng, domain};
use crate::scene::{MaterialKind, World};
use crate::stages::placement;
use crate::tables::cache::{WordMap, WordSet};
use crate::tables::irradiance::IrradianceTable;
use crate::tables::shading::VisiblePoints;

/// Relative dipole tail left out by culling (docs/design.md §2.6).
pub const TAIL_FRACTION: f64 = 1e-3;

/// An object's point spacing against its material's diffusion lengths, for `--stats` and
/// `tricut info`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ObjectSpacing {
    pub object: String,
    /// `auto`, `k zr`, `units` or `count` (`--irradiance-points`).
    pub rule: String,
    /// The spacing the rule asked for and the one the object gets (`sqrt(A_o / N_o)`), scene units.
    pub wanted_spacing: f64,
    pub spacing: f64,
    /// Points generated on the object (before culling).
    pub generated: u32,
    /// `z_r = 1/σ_t'` and `1/σ_tr` per channel, scene units (`1/σ_tr` is ∞ without absorption).
    pub z_r: [f64; 3],
    pub inv_sigma_tr: [f64; 3],
    /// `spacing / z_r` per channel: the near-field kernel keeps the picture within ~1% of the
    /// surface integral while this is ≲ 2 (docs/scenes.md).
    pub spacing_over_z_r: [f64; 3],
    /// True when a cap made the spacing wider than the rule asked.
    pub capped: bool,
}

/// Spacing figures of every translucent object of `world`, from its plan (no rendering needed).
#[must_use]
pub fn spacing_report(world: &World) -> Vec<ObjectSpacing> {
    use crate::scene::irradiance::SpacingRule;
    let counts = world.irradiance_per_object();
    let plan = &world.irradiance;
    let rule = match plan.rule {
        SpacingRule::Count => "count".to_string(),
        SpacingRule::ZrMultiple { auto: true, .. } => "auto".to_string(),
        SpacingRule::ZrMultiple { factor, .. } => format!("{factor} zr"),
        SpacingRule::Units(_) => "units".to_string(),
    };
    let mut out = Vec::new();
    for (o, obj) in world.objects.iter().enumerate() {
        let MaterialKind::Translucent { dipole, .. } = &world.materials[obj.material as usize].kind else {
            continue;
        };
        let n = counts[o];
        let spacing = if n > 0 { (obj.area / f64::from(n)).sqrt() } else { 0.0 };
        let wanted = plan.wanted_spacing.get(o).copied().unwrap_or(spacing);
        out.push(ObjectSpacing {
            object: obj.name.clone(),
            rule: rule.clone(),
            wanted_spacing: wanted,
            spacing,
            generated: n,
            z_r: dipole.z_r_f64,
            inv_sigma_tr: dipole.sigma_tr_f64.map(|s| 1.0 / s),
            spacing_over_z_r: dipole.z_r_f64.map(|z| spacing / z),
            capped: spacing > wanted * (1.0 + 1e-9),
        });
    }
    out
}

/// Per-object culling figures for `--stats`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ObjectCulling {
    pub object: String,
    /// Tail radius R, scene units.
    pub radius: f64,
    /// `∫_{r>R} R_d dA` per channel: the bias every method shares with the reference.
    pub tail: [f64; 3],
    pub total_reflectance: [f64; 3],
    pub generated: usize,
    pub kept: usize,
    /// Area each point stands for.
    pub point_area: f64,
}

/// What the stage did.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct IrradianceReport {
    pub generated: usize,
    pub kept: usize,
    pub objects: Vec<ObjectCulling>,
    /// Spacing against z_r per translucent object ([`spacing_report`]).
    pub spacing: Vec<ObjectSpacing>,
}

/// The visible shading points of one object, reduced to the centres of occupied cells of
/// size `h` and bucketed by coarse cells of size `radius`.
struct VisibleCells {
    radius: f32,
    fine: f32,
    coarse: WordMap<(i64, i64, i64), Vec<Vec3>>,
}

fn cell(p: Vec3, size: f32) -> (i64, i64, i64) {
    (
        (p.x / size).floor() as i64,
        (p.y / size).floor() as i64,
        (p.z / size).floor() as i64,
    )
}

impl VisibleCells {
    fn new(radius: f32, points: &[Vec3]) -> Self {
        // Fine cells of R/8: the conservative test below keeps points up to R(1 + √3/16)
        // ≈ 1.11 R away, and a surface of visible points shrinks to about 64 cells per
        // coarse cell.
        let fine = radius / 8.0;
        let mut seen: WordSet<(i64, i64, i64)> = WordSet::default();
        let mut coarse: WordMap<(i64, i64, i64), Vec<Vec3>> = WordMap::default();
        for p in points {
            let f = cell(*p, fine);
            if seen.insert(f) {
                let c = Vec3::new(
                    (f.0 as f32 + 0.5) * fine,
                    (f.1 as f32 + 0.5) * fine,
                    (f.2 as f32 + 0.5) * fine,
                );
                coarse.entry(cell(c, radius)).or_default().push(c);
            }
        }
        Self { radius, fine, coarse }
    }

    fn near(&self, p: Vec3) -> bool {
        let reach = self.radius + self.fine * 0.866_026;
        let r2 = reach * reach;
        let (cx, cy, cz) = cell(p, self.radius);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = self.coarse.get(&(cx + dx, cy + dy, cz + dz))
                        && list.iter().any(|c| c.distance_squared(p) <= r2)
                    {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// Runs the stage.
#[must_use]
/// The points' half-set weights (`IrradianceTable::half`): the even-numbered and the
/// odd-numbered points of the object as generated are two interleaved sets at half the
/// density; each point's weight is ±½ its Voronoi cell among its own half, over its cell
/// among all the points. Each half's cells add up to the object's area, so
/// `Σ half_i A_i f(x_i)` is half the difference of the two halves' sums of `f`.
fn half_weights(world: &World, o: usize, pts: &[(Vec3, Vec3)], areas: &[f32]) -> Vec<f32> {
    let split = |parity: usize| -> Vec<(Vec3, Vec3)> { pts.iter().skip(parity).step_by(2).copied().collect() };
    let (even, odd) = (split(0), split(1));
    let (ae, ao) = (
        placement::voronoi_areas(world, o, &even),
        placement::voronoi_areas(world, o, &odd),
    );
    (0..pts.len())
        .map(|k| {
            let (sign, cell) = if k.is_multiple_of(2) {
                (0.5, ae[k / 2])
            } else {
                (-0.5, ao[k / 2])
            };
            if areas[k] > 0.0 { sign * cell / areas[k] } else { 0.0 }
        })
        .collect()
}

/// Runs the stage; with `halves`, also the points' half-set weights (otherwise 0).
pub fn run(world: &World, visible: &VisiblePoints, halves: bool) -> (IrradianceTable, IrradianceReport) {
    let mut table = IrradianceTable {
        ranges: vec![(0, 0); world.objects.len()],
        ..IrradianceTable::default()
    };
    let mut report = IrradianceReport::default();
    let translucent: Vec<usize> = (0..world.objects.len())
        .filter(|&o| {
            matches!(
                world.materials[world.objects[o].material as usize].kind,
                MaterialKind::Translucent { .. }
            )
        })
        .collect();
    if translucent.is_empty() {
        return (table, report);
    }
    let counts = world.irradiance_per_object();
    report.spacing = spacing_report(world);

    for &o in &translucent {
        let obj = &world.objects[o];
        let MaterialKind::Translucent { dipole, .. } = &world.materials[obj.material as usize].kind else {
            continue;
        };
        let n = counts[o] as usize;
        let radius = dipole.tail_radius(TAIL_FRACTION);
        let begin = table.len() as u32;
        let mut kept = 0;
        let mut generated = 0;
        if let Some(points) = visible.by_object.get(&(o as u32)).filter(|_| n > 0 && radius > 0.0) {
            let mut pts = Vec::with_capacity(n);
            let mut rng = Rng::new(world.render.seed, domain::IRRADIANCE, o as u64);
            placement::generate_object(world, o, n, &mut rng, &mut pts);
            // Before culling: a kept point's cell is bounded by its culled neighbours too.
            let areas = placement::voronoi_areas(world, o, &pts);
            let half = if halves {
                half_weights(world, o, &pts, &areas)
            } else {
                vec![0.0; pts.len()]
            };
            generated = pts.len();
            let cells = VisibleCells::new(radius as f32, points);
            let keep: Vec<bool> = pts.par_iter().map(|(p, _)| cells.near(*p)).collect();
            let nominal = (obj.area / n as f64) as f32;
            for ((((p, nrm), k), &area), &h) in pts.iter().zip(keep).zip(&areas).zip(&half) {
                if k {
                    table.push_point(*p, *nrm, area, nominal, h, o as u32);
                    kept += 1;
                }
            }
        }
        table.ranges[o] = (begin, table.len() as u32);
        report.generated += generated;
        report.kept += kept;
        report.objects.push(ObjectCulling {
            object: obj.name.clone(),
            radius,
            tail: dipole.tail(radius),
            total_reflectance: dipole.total_reflectance(),
            generated,
            kept,
            point_area: if n > 0 { obj.area / n as f64 } else { 0.0 },
        });
    }
    (table, report)
}
