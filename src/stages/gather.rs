//! Stage `gather`: the exact incident irradiance `E_i = Σ_k Φ_k F_t(η, cos θ_ik) G V` at every
//! irradiance point (docs/design.md §1, §3 "reference").
//!
//! Reads: VPLs, irradiance points, the BVH, the world (η per object, clamp). Writes: one RGB
//! column of E_i (f64 sums, stored f64) and the shadow-ray count.

use rayon::prelude::*;

use crate::kernels::gather::gather_at;
use crate::scene::{MaterialKind, World};
use crate::tables::bvh::Bvh;
use crate::tables::irradiance::IrradianceTable;
use crate::tables::vpl::VplTable;

/// Runs the stage; `tick(n)` is called as points finish (progress display).
#[must_use]
pub fn run(
    world: &World,
    bvh: &Bvh,
    vpls: &VplTable,
    irr: &IrradianceTable,
    tick: &(dyn Fn(u64) + Sync),
) -> (Vec<[f64; 3]>, u64) {
    let c2 = world.vpls.clamp * world.vpls.clamp;
    // Chunks of 64 points: enough per task for rayon, fine enough for the progress bar.
    let work = crate::profile::workers();
    let out: Vec<([f64; 3], u64)> = (0..irr.len())
        .into_par_iter()
        .with_min_len(64)
        .map(|i| {
            work.run(|| {
                // Ctrl-C: skip the remaining points; the frame discards the result.
                if crate::interrupt::requested() {
                    return ([0.0; 3], 0);
                }
                let o = irr.object[i] as usize;
                let eta = match &world.materials[world.objects[o].material as usize].kind {
                    MaterialKind::Translucent { dipole, .. } => dipole.eta,
                    _ => 1.0,
                };
                let r = gather_at(vpls, bvh, irr.position(i), irr.normal(i), Some(eta), c2);
                tick(1);
                r
            })
        })
        .collect();
    let rays = out.iter().map(|r| r.1).sum();
    (out.into_iter().map(|r| r.0).collect(), rays)
}
