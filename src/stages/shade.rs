//! The per-pixel sum of docs/design.md §1 that the exact-sum stages `reference` and
//! `jensen_buhler` share: `I_p = Σ_s w_s L_s` with the direct term, the diffuse gather over
//! every VPL with visibility, and `F_t(η, cos θ_o)/π` times a translucent sum that each stage
//! computes its own way (all irradiance points, or a hierarchy over them). f64 accumulation
//! in row order, rayon over pixels, so the image is the same for any thread count.
//!
//! Pixels outside the crop window are left at zero with `converged = 0`.

use rayon::prelude::*;

use crate::kernels::gather::gather_at;
use crate::physics::{Dipole, luminance_f64};
use crate::scene::{MaterialKind, World};
use crate::stages::lightcut::DiffuseCuts;
use crate::tables::bvh::Bvh;
use crate::tables::film::{Film, Window};
use crate::tables::shading::{ShadingKind, ShadingTable};
use crate::tables::vpl::VplTable;

/// Work counters a translucent sum may bump (integers: their totals do not depend on the
/// order pixels finish in).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Work {
    /// Translucent sums computed (one per shading point whose object has irradiance points).
    pub traversals: u64,
    /// Tree nodes looked at.
    pub visited: u64,
    /// Nodes whose representative stood for their points.
    pub approximated: u64,
    /// Irradiance points summed one by one.
    pub points: u64,
}

impl std::ops::AddAssign for Work {
    fn add_assign(&mut self, o: Self) {
        self.traversals += o.traversals;
        self.visited += o.visited;
        self.approximated += o.approximated;
        self.points += o.points;
    }
}

/// Shades every pixel of `shading` (pixels `[first_pixel, ..)` of `film`) inside `window` and
/// writes their values to `film`. `translucent(object, x_s, dipole, work)` returns
/// `Σ_{i ∈ object} A_i R_d(|x_i − x_s|) E_i` per channel (this function applies `F_t/π`), and
/// its half-set differences in luminance (`[points, VPLs]`, zero if it does not measure them).
/// Diffuse points gather every VPL exactly, with their VPL half-set difference, or take their
/// light cut from `diffuse_cuts` when it is given (`jensen-buhler`'s light-cut variant, which
/// measures none). The differences go to `film.halves` when it has room for them. Returns
/// the shadow rays traced for diffuse points and the summed work counters.
#[allow(clippy::too_many_arguments)]
pub fn shade_pixels<F>(
    world: &World,
    bvh: &Bvh,
    vpls: &VplTable,
    shading: &ShadingTable,
    window: &Window,
    film: &mut Film,
    tick: &(dyn Fn(u64) + Sync),
    diffuse_cuts: Option<&DiffuseCuts<'_>>,
    translucent: F,
) -> (u64, Work)
where
    F: Fn(u32, [f32; 3], &Dipole, &mut Work) -> ([f64; 3], [f64; 2]) + Sync,
{
    let width = world.render.width;
    let c2 = world.vpls.clamp * world.vpls.clamp;
    let first = shading.first_pixel as usize;
    let busy = crate::profile::workers();
    let pixels: Vec<([f64; 3], u64, Work, [f64; 2])> = (0..shading.pixels())
        .into_par_iter()
        .map(|p| {
            busy.run(|| {
                let mut sum = [0.0f64; 3];
                let mut rays = 0;
                let mut work = Work::default();
                let mut halves = [0.0f64; 2];
                // Ctrl-C: skip the remaining pixels; the frame discards the result.
                if !window.contains((first + p) as u32, width) || crate::interrupt::requested() {
                    tick(shading.pixel_rows(p).len() as u64);
                    return (sum, rays, work, halves);
                }
                for s in shading.pixel_rows(p) {
                    let w = f64::from(shading.weight[s]);
                    let mut l = shading.direct[s].map(f64::from);
                    // Background rows have no material: look it up only for the two kinds that sum.
                    let material = || &world.materials[shading.material[s] as usize].kind;
                    match shading.kind[s] {
                        ShadingKind::Translucent => {
                            if let MaterialKind::Translucent { dipole, .. } = material() {
                                let k = f64::from(shading.ft_out[s]) / std::f64::consts::PI;
                                let xs = [shading.x[s], shading.y[s], shading.z[s]];
                                let (t, h) = translucent(shading.object[s], xs, dipole, &mut work);
                                for c in 0..3 {
                                    l[c] += k * t[c];
                                }
                                for (d, h) in halves.iter_mut().zip(h) {
                                    *d += w * k * h;
                                }
                            }
                        }
                        ShadingKind::Diffuse => {
                            if let MaterialKind::Diffuse { albedo } = material() {
                                let (x, n) = (shading.position(s), shading.normal(s));
                                let (g, half, r) = match diffuse_cuts {
                                    Some(cuts) => {
                                        let (g, r) = cuts.at(x, n);
                                        (g, [0.0; 3], r)
                                    }
                                    None => {
                                        let g = gather_at(vpls, bvh, x, n, None, c2);
                                        (g.sum, g.half, g.rays)
                                    }
                                };
                                rays += r;
                                let rho = albedo.map(|a| f64::from(a) / std::f64::consts::PI);
                                for c in 0..3 {
                                    l[c] += rho[c] * g[c];
                                }
                                halves[1] += w * luminance_f64(std::array::from_fn(|c| rho[c] * half[c]));
                            }
                        }
                        ShadingKind::Emitter | ShadingKind::Background => {}
                    }
                    for c in 0..3 {
                        sum[c] += w * l[c];
                    }
                }
                tick(shading.pixel_rows(p).len() as u64);
                (sum, rays, work, halves)
            })
        })
        .collect();
    let mut rays = 0;
    let mut work = Work::default();
    for (p, (v, r, k, d)) in pixels.into_iter().enumerate() {
        film.rgb[first + p] = v;
        if let Some(h) = film.halves.get_mut(first + p) {
            h.d = d;
        }
        if !window.contains((first + p) as u32, width) {
            film.converged[first + p] = 0.0;
        }
        rays += r;
        work += k;
    }
    (rays, work)
}
