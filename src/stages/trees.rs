//! Stage `trees`: clusters the VPLs (one tree per kind) and the irradiance points (one tree
//! per translucent object) for the whole frame, and each tile's shading points (per pixel,
//! split first by object), docs/design.md §2.1.
//!
//! Reads: the VPL, irradiance and shading tables. Writes: the light, irradiance and shading
//! trees (the point tables permuted into tree order, with prefix sums of sampling weight).

use crate::scene::{MaterialKind, World};
use crate::tables::film::Window;
use crate::tables::irradiance::IrradianceTable;
use crate::tables::shading::{ShadingKind, ShadingTable};
use crate::tables::tree::{
    IrradianceTrees, LightTrees, build_irradiance_trees, build_light_trees, build_shading_trees,
};
use crate::tables::triplet::Tile;
use crate::tables::vpl::VplTable;

/// The frame-level trees.
#[must_use]
pub fn run(vpls: &VplTable, irr: &IrradianceTable) -> (LightTrees, IrradianceTrees) {
    rayon::join(|| build_light_trees(vpls), || build_irradiance_trees(irr))
}

/// A tile: its shading points, their trees and each row's sampling weight — `w_s F_t(η,
/// cos θ_o)/π` for translucent points, `w_s` for diffuse ones, 0 for the rest and for the rows
/// of pixels outside `window` (which get no tree, hence no triplets) — and each row's
/// `ρ_c/π`.
#[must_use]
pub fn run_tile(world: &World, shading: ShadingTable, window: Option<&Window>) -> Tile {
    let width = world.render.width;
    let mut weight: Vec<f64> = (0..shading.len())
        .map(|s| match shading.kind[s] {
            ShadingKind::Translucent => {
                f64::from(shading.weight[s]) * f64::from(shading.ft_out[s]) / std::f64::consts::PI
            }
            ShadingKind::Diffuse => match world.materials[shading.material[s] as usize].kind {
                MaterialKind::Diffuse { albedo } if albedo.iter().any(|a| *a > 0.0) => f64::from(shading.weight[s]),
                _ => 0.0,
            },
            ShadingKind::Background | ShadingKind::Emitter => 0.0,
        })
        .collect();
    if let Some(window) = window {
        for p in 0..shading.pixels() {
            if !window.contains(shading.first_pixel + p as u32, width) {
                for s in shading.pixel_rows(p) {
                    weight[s] = 0.0;
                }
            }
        }
    }
    let rho = (0..shading.len())
        .map(|s| match shading.kind[s] {
            ShadingKind::Diffuse => match world.materials[shading.material[s] as usize].kind {
                MaterialKind::Diffuse { albedo } => albedo.map(|a| a / std::f32::consts::PI),
                _ => [0.0; 3],
            },
            _ => [0.0; 3],
        })
        .collect();
    let trees = build_shading_trees(&shading, &weight);
    Tile {
        shading,
        trees,
        weight,
        rho,
    }
}
