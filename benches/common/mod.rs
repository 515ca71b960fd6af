//! Seeded, fixed inputs shared by the benches (docs/design.md §9 item 7): the shipped bunny scene and
//! random point clouds drawn from `tricut::rng::Rng` streams, so every run times the same data.

// Each bench file compiles this module on its own and uses only some of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use glam::Vec3;
use tricut::rng::Rng;
use tricut::scene::{Overrides, World, load_scene};
use tricut::tables::irradiance::IrradianceTable;
use tricut::tables::vpl::{VplKind, VplTable};

/// Seed of every random bench input.
pub const SEED: u64 = 2024;

/// Stream domains of the bench inputs (kept apart from `tricut::rng::domain`'s values).
pub mod domain {
    pub const VPLS: u64 = 100;
    pub const POINTS: u64 = 101;
    pub const IDS: u64 = 102;
    pub const RAYS: u64 = 103;
    pub const HEAP: u64 = 104;
    pub const RD: u64 = 105;
}

/// Side of the cube random positions are drawn in, scene units: about the bunny's height.
pub const EXTENT: f32 = 10.0;

/// `scenes/bunny.toml` of this package, whatever the working directory.
#[must_use]
pub fn bunny_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/bunny.toml")
}

/// The bunny scene with `overrides`.
///
/// # Panics
/// If the shipped scene does not load.
#[must_use]
pub fn bunny(overrides: &Overrides) -> World {
    let path = bunny_path();
    load_scene(&path, overrides).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A unit vector, uniform on the sphere.
#[must_use]
pub fn unit(r: &mut Rng) -> Vec3 {
    let z = 2.0 * r.next_f32() - 1.0;
    let phi = std::f32::consts::TAU * r.next_f32();
    let s = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), z).normalize()
}

/// A point uniform in the cube `[0, EXTENT)³`.
#[must_use]
pub fn in_box(r: &mut Rng) -> Vec3 {
    Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * EXTENT
}

/// `n` random VPLs, all of `kind` or, for `None`, half surface, a quarter point/spot and a
/// quarter directional. Positions uniform in the cube, normals (spot axes, travel
/// directions) uniform on the sphere, so the normal-first split of surface trees runs
/// several levels deep; a third of the point lights are spots of half-angle ~45°.
#[must_use]
pub fn random_vpls(n: usize, kind: Option<VplKind>, stream: u64) -> VplTable {
    let mut r = Rng::new(SEED, domain::VPLS, stream);
    let mut v = VplTable::default();
    for _ in 0..n {
        let kind = kind.unwrap_or(match r.below(4) {
            0 | 1 => VplKind::Surface,
            2 => VplKind::Point,
            _ => VplKind::Directional,
        });
        let (p, nrm) = (in_box(&mut r), unit(&mut r));
        let phi = [r.next_f32() + 0.1, r.next_f32() + 0.1, r.next_f32() + 0.1];
        match kind {
            VplKind::Surface => v.push(kind, p, nrm, -1.0, phi),
            VplKind::Point => v.push(kind, p, nrm, if r.below(3) == 0 { 0.7 } else { -1.0 }, phi),
            VplKind::Directional => v.push(kind, nrm, nrm, -1.0, phi),
        }
    }
    v
}

/// `n` random irradiance points of one object (id 0): positions uniform in the cube, normals
/// uniform on the sphere, areas in [0.005, 0.015).
#[must_use]
pub fn random_points(n: usize, stream: u64) -> IrradianceTable {
    let mut r = Rng::new(SEED, domain::POINTS, stream);
    let mut t = IrradianceTable::default();
    for _ in 0..n {
        let (p, nrm) = (in_box(&mut r), unit(&mut r));
        t.push_cell(p, nrm, 0.005 + 0.01 * r.next_f32(), 0.01, 0);
    }
    t.ranges.push((0, n as u32));
    t
}
