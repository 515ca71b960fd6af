//! Stage `gather`: the exact incident irradiance `E_i = Σ_k Φ_k F_t(η, cos θ_ik) G V` at every
//! irradiance point (docs/design.md §1, §3 "reference").
//!
//! Reads: VPLs, irradiance points, the BVH, the world (η per object, clamp). Writes: one RGB
//! column of E_i (f64 sums, stored f64), one of its VPL half-set difference (for the
//! discretisation estimate) and the shadow-ray count.

use rayon::prelude::*;

use crate::kernels::gather::{Gathered, gather_at};
use crate::scene::{MaterialKind, World};
use crate::tables::bvh::Bvh;
use crate::tables::irradiance::IrradianceTable;
use crate::tables::vpl::VplTable;

/// E_i at every irradiance point, with its VPL half-set difference.
#[derive(Debug, Clone, Default)]
pub struct GatheredIrradiance {
    /// E_i per point, RGB.
    pub e: Vec<[f64; 3]>,
    /// `Σ_k half_k · (k's term of E_i)` per point ([`crate::kernels::gather::Gathered::half`]);
    /// `None` where E_i came another way (light cuts have no VPL halves).
    pub half: Option<Vec<[f64; 3]>>,
    /// Shadow rays traced.
    pub rays: u64,
}

/// Runs the stage; `tick(n)` is called as points finish (progress display).
#[must_use]
pub fn run(
    world: &World,
    bvh: &Bvh,
    vpls: &VplTable,
    irr: &IrradianceTable,
    tick: &(dyn Fn(u64) + Sync),
) -> GatheredIrradiance {
    let c2 = world.vpls.clamp * world.vpls.clamp;
    // Chunks of 64 points: enough per task for rayon, fine enough for the progress bar.
    let work = crate::profile::workers();
    let out: Vec<Gathered> = (0..irr.len())
        .into_par_iter()
        .with_min_len(64)
        .map(|i| {
            work.run(|| {
                // Ctrl-C: skip the remaining points; the frame discards the result.
                if crate::interrupt::requested() {
                    return Gathered::default();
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
    GatheredIrradiance {
        rays: out.iter().map(|r| r.rays).sum(),
        e: out.iter().map(|r| r.sum).collect(),
        half: Some(out.iter().map(|r| r.half).collect()),
    }
}
