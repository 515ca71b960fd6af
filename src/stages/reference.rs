//! Stage `reference`: the exact pixel sums of docs/design.md §1 for a fixed scene, seed and point
//! counts — every translucent shading point summed over every irradiance point of its object,
//! every diffuse shading point over every VPL with visibility, emitters and background seen
//! directly (the per-pixel sum shared with `jensen_buhler`, in `stages::shade`). f64
//! accumulation in a fixed order, so the image is the same for any thread count.
//!
//! Pixels outside the crop window are left at zero with `converged = 0`.
//!
//! Reads: the shading table, irradiance points and their E_i (stage `gather`), VPLs, the
//! BVH, the world. Writes: the film's pixel values.

use crate::kernels::subsurface::rd_weighted_sum;
use crate::scene::World;
use crate::stages::shade::shade_pixels;
use crate::tables::bvh::Bvh;
use crate::tables::film::{Film, Window};
use crate::tables::irradiance::IrradianceTable;
use crate::tables::shading::ShadingTable;
use crate::tables::vpl::VplTable;

/// Irradiance points of one object with `A_i E_i` as f64 columns, for the inner sum.
struct Sources {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    /// The near-field kernel's disc per point; the weights `A_i E_i` are in `ae`.
    kernel_area: Vec<f32>,
    ae: [Vec<f64>; 3],
}

fn sources(irr: &IrradianceTable, e: &[[f64; 3]], o: u32) -> Sources {
    let r = irr.range(o);
    let a = |c: usize| r.clone().map(|i| f64::from(irr.area[i]) * e[i][c]).collect();
    Sources {
        x: irr.x[r.clone()].to_vec(),
        y: irr.y[r.clone()].to_vec(),
        z: irr.z[r.clone()].to_vec(),
        kernel_area: irr.kernel_area[r.clone()].to_vec(),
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
    let objects: Vec<Option<Sources>> = (0..world.objects.len() as u32)
        .map(|o| (!irr.range(o).is_empty()).then(|| sources(irr, e, o)))
        .collect();
    let (rays, _) = shade_pixels(
        world,
        bvh,
        vpls,
        shading,
        window,
        film,
        tick,
        None,
        |o, xs, dipole, work| {
            let Some(src) = &objects[o as usize] else {
                return [0.0; 3];
            };
            work.traversals += 1;
            work.points += src.x.len() as u64;
            rd_weighted_sum(
                dipole,
                xs,
                &src.x,
                &src.y,
                &src.z,
                &src.kernel_area,
                [&src.ae[0], &src.ae[1], &src.ae[2]],
            )
        },
    );
    rays
}
