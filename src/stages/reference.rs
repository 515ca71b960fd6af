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

use crate::kernels::subsurface::{rd_weighted_sum, rd_weighted_sum9};
use crate::physics::luminance_f64;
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
    /// For the discretisation estimate ([`Halves`](crate::tables::film::Halves)): the weights
    /// times the point's half-set weight (`IrradianceTable::half`), and `A_i` times E_i's VPL
    /// half-set difference (zero when it is not at hand).
    halves: Option<[Vec<f64>; 6]>,
}

fn sources(irr: &IrradianceTable, e: &[[f64; 3]], e_half: Option<&[[f64; 3]]>, halves: bool, o: u32) -> Sources {
    let r = irr.range(o);
    let a = |c: usize| {
        r.clone()
            .map(|i| f64::from(irr.area[i]) * e[i][c])
            .collect::<Vec<f64>>()
    };
    let ae = [a(0), a(1), a(2)];
    let halves = halves.then(|| {
        let signed = |c: usize| {
            r.clone()
                .map(|i| f64::from(irr.half[i]) * f64::from(irr.area[i]) * e[i][c])
                .collect()
        };
        let vpl = |c: usize| {
            r.clone()
                .map(|i| e_half.map_or(0.0, |h| f64::from(irr.area[i]) * h[i][c]))
                .collect()
        };
        [signed(0), signed(1), signed(2), vpl(0), vpl(1), vpl(2)]
    });
    Sources {
        x: irr.x[r.clone()].to_vec(),
        y: irr.y[r.clone()].to_vec(),
        z: irr.z[r.clone()].to_vec(),
        kernel_area: irr.kernel_area[r.clone()].to_vec(),
        ae,
        halves,
    }
}

/// Runs the stage over a shading table covering pixels `[first_pixel, ..)` of `film`. With
/// `halves`, also the half-set differences of the discretisation estimate into
/// `film.halves` (the VPLs' from `e_half`, E_i's VPL half-set difference, when it is given).
/// Returns the shadow rays traced for diffuse points.
#[allow(clippy::too_many_arguments)]
pub fn run(
    world: &World,
    bvh: &Bvh,
    vpls: &VplTable,
    irr: &IrradianceTable,
    e: &[[f64; 3]],
    e_half: Option<&[[f64; 3]]>,
    halves: bool,
    shading: &ShadingTable,
    window: &Window,
    film: &mut Film,
    tick: &(dyn Fn(u64) + Sync),
) -> u64 {
    let objects: Vec<Option<Sources>> = (0..world.objects.len() as u32)
        .map(|o| (!irr.range(o).is_empty()).then(|| sources(irr, e, e_half, halves, o)))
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
                return ([0.0; 3], [0.0; 2]);
            };
            work.traversals += 1;
            work.points += src.x.len() as u64;
            let (x, y, z, ka) = (&src.x, &src.y, &src.z, &src.kernel_area);
            match &src.halves {
                None => {
                    let w = [src.ae[0].as_slice(), &src.ae[1], &src.ae[2]];
                    (rd_weighted_sum(dipole, xs, x, y, z, ka, w), [0.0; 2])
                }
                Some(h) => {
                    let w = [
                        &src.ae[0], &src.ae[1], &src.ae[2], &h[0], &h[1], &h[2], &h[3], &h[4], &h[5],
                    ]
                    .map(Vec::as_slice);
                    let r = rd_weighted_sum9(dipole, xs, x, y, z, ka, w);
                    let lum = |q: usize| luminance_f64([r[q], r[q + 1], r[q + 2]]);
                    ([r[0], r[1], r[2]], [lum(3), lum(6)])
                }
            }
        },
    );
    rays
}
