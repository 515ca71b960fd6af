//! Stage `reference`: the exact pixel sums of DESIGN.md §1 for a fixed scene, seed and point
//! counts — every translucent shading point summed over every irradiance point of its object,
//! every diffuse shading point over every VPL with visibility, emitters and background seen
//! directly. f64 accumulation in a fixed order, so the image is the same for any thread count.
//!
//! Pixels outside the crop window are left at zero with `converged = 0`.
//!
//! Reads: the shading table, irradiance points and their E_i (stage `gather`), VPLs, the
//! BVH, the world. Writes: the film's pixel values.

use rayon::prelude::*;

use crate::kernels::gather::gather_at;
use crate::kernels::subsurface::rd_weighted_sum;
use crate::scene::{MaterialKind, World};
use crate::tables::bvh::Bvh;
use crate::tables::film::{Film, Window};
use crate::tables::irradiance::IrradianceTable;
use crate::tables::shading::{ShadingKind, ShadingTable};
use crate::tables::vpl::VplTable;

/// Irradiance points of one object with `A_i E_i` as f64 columns, for the inner sum.
struct Sources {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    ae: [Vec<f64>; 3],
}

fn sources(irr: &IrradianceTable, e: &[[f64; 3]], o: u32) -> Sources {
    let r = irr.range(o);
    let a = |c: usize| r.clone().map(|i| f64::from(irr.area[i]) * e[i][c]).collect();
    Sources {
        x: irr.x[r.clone()].to_vec(),
        y: irr.y[r.clone()].to_vec(),
        z: irr.z[r.clone()].to_vec(),
        ae: [a(0), a(1), a(2)],
    }
}

/// Runs the stage over a shading table covering pixels `[first_pixel, ..)` of `film`.
/// Returns the shadow rays traced for diffuse points.
#[allow(clippy::too_many_arguments)]
pub fn run(
    world: &World,
    bvh: &Bvh,
    vpls: &VplTable,
    irr: &IrradianceTable,
    e: &[[f64; 3]],
    shading: &ShadingTable,
    window: &Window,
    film: &mut Film,
    tick: &(dyn Fn(u64) + Sync),
) -> u64 {
    let width = world.render.width;
    let c2 = world.vpls.clamp * world.vpls.clamp;
    let objects: Vec<Option<Sources>> = (0..world.objects.len() as u32)
        .map(|o| (!irr.range(o).is_empty()).then(|| sources(irr, e, o)))
        .collect();
    let first = shading.first_pixel as usize;
    let pixels: Vec<([f64; 3], u64)> = (0..shading.pixels())
        .into_par_iter()
        .map(|p| {
            let mut sum = [0.0f64; 3];
            let mut rays = 0;
            // Ctrl-C: skip the remaining pixels; the frame discards the result.
            if !window.contains((first + p) as u32, width) || crate::interrupt::requested() {
                tick(shading.pixel_rows(p).len() as u64);
                return (sum, rays);
            }
            for s in shading.pixel_rows(p) {
                let w = f64::from(shading.weight[s]);
                let mut l = shading.direct[s].map(f64::from);
                match shading.kind[s] {
                    ShadingKind::Translucent => {
                        let o = shading.object[s] as usize;
                        if let (Some(src), MaterialKind::Translucent { dipole, .. }) =
                            (&objects[o], &world.materials[shading.material[s] as usize].kind)
                        {
                            let k = f64::from(shading.ft_out[s]) / std::f64::consts::PI;
                            let t = rd_weighted_sum(
                                dipole,
                                [shading.x[s], shading.y[s], shading.z[s]],
                                &src.x,
                                &src.y,
                                &src.z,
                                [&src.ae[0], &src.ae[1], &src.ae[2]],
                            );
                            for c in 0..3 {
                                l[c] += k * t[c];
                            }
                        }
                    }
                    ShadingKind::Diffuse => {
                        if let MaterialKind::Diffuse { albedo } = world.materials[shading.material[s] as usize].kind {
                            let (g, r) = gather_at(vpls, bvh, shading.position(s), shading.normal(s), None, c2);
                            rays += r;
                            for c in 0..3 {
                                l[c] += f64::from(albedo[c]) / std::f64::consts::PI * g[c];
                            }
                        }
                    }
                    ShadingKind::Emitter | ShadingKind::Background => {}
                }
                for c in 0..3 {
                    sum[c] += w * l[c];
                }
            }
            tick(shading.pixel_rows(p).len() as u64);
            (sum, rays)
        })
        .collect();
    let mut rays = 0;
    for (p, (v, r)) in pixels.into_iter().enumerate() {
        film.rgb[first + p] = v;
        if !window.contains((first + p) as u32, width) {
            film.converged[first + p] = 0.0;
        }
        rays += r;
    }
    rays
}
