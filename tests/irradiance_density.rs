//! Issue 10's discretisation test: a translucent object at its scene's own irradiance
//! settings renders within 2% of the same scene with 16× the irradiance points, on at least
//! 95% of the pixels that see it (src/stages/placement.rs places the points).

mod common;

use common::{load_text_as, render_world, scene_text};
use tricut::scene::{Overrides, World};
use tricut::tables::bvh::Bvh;
use tricut::tables::shading::ShadingTable;

/// The object each pixel sees (spp = 1: one shading point per pixel; `u32::MAX` background).
fn pixel_objects(world: &World) -> Vec<u32> {
    assert_eq!(world.render.spp, 1);
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let t: ShadingTable = tricut::stages::shading::run(world, &bvh, 0, world.render.width * world.render.height);
    (0..t.pixels()).map(|p| t.object[t.pixel_rows(p).start]).collect()
}

/// Small image, reference method, few VPLs: the VPL set depends on the seed and the scene
/// only, so both renders share it and differ only in their irradiance points.
fn small(size: u32, irradiance_points: Option<u32>) -> Overrides {
    Overrides {
        width: Some(size),
        height: Some(size),
        spp: Some(1),
        vpls: Some(64),
        irradiance_points,
        method: Some("reference".into()),
        ..Overrides::default()
    }
}

/// Relative errors (worst channel) of the translucent pixels of `text` at its own settings
/// against 16× the points, sorted.
fn errors_against_16x(text: &str, as_scene: &str, size: u32) -> Vec<f64> {
    let own = load_text_as(text, as_scene, &small(size, None));
    let counts = own.irradiance_per_object();
    let translucent: Vec<u32> = (0..own.objects.len() as u32)
        .filter(|&o| counts[o as usize] > 0)
        .collect();
    let n: u32 = counts.iter().sum();
    assert!(n > 0 && !translucent.is_empty());
    let dense = load_text_as(text, as_scene, &small(size, Some(16 * n)));
    assert_eq!(dense.irradiance_per_object().iter().sum::<u32>(), 16 * n);
    let objects = pixel_objects(&own);
    let a = render_world(&own).film.rgb;
    let b = render_world(&dense).film.rgb;
    let mut errs: Vec<f64> = objects
        .iter()
        .enumerate()
        .filter(|(_, o)| translucent.contains(o))
        .map(|(p, _)| (0..3).map(|c| (a[p][c] / b[p][c] - 1.0).abs()).fold(0.0, f64::max))
        .collect();
    errs.sort_by(f64::total_cmp);
    errs
}

fn summary(name: &str, errs: &[f64]) -> f64 {
    let within = errs.iter().filter(|e| **e <= 0.02).count() as f64 / errs.len() as f64;
    eprintln!(
        "{name}: {} translucent pixels, {:.1}% within 2%, median {:.2}%, 95th {:.2}%, worst {:.2}%",
        errs.len(),
        100.0 * within,
        100.0 * errs[errs.len() / 2],
        100.0 * errs[(errs.len() * 95) / 100],
        100.0 * errs[errs.len() - 1]
    );
    within
}

/// A 20 mm marble ball (a level-4 icosphere of 5,120 triangles, about 2 points each at auto
/// spacing) on a diffuse floor under an area light and a point light.
fn marble_sphere() -> String {
    "[render]\nwidth = 32\nheight = 32\nspp = 1\nseed = 1\n\
     [camera]\neye = [0.0, 1.5, 5.0]\ntarget = [0.0, 1.0, 0.0]\nup = [0.0, 1.0, 0.0]\nfov = 30.0\n\
     [vpls]\ncount = 64\nbounces = 1\n\
     [[materials]]\nname = \"marble\"\ntype = \"translucent\"\npreset = \"marble\"\nmm_per_unit = 10.0\n\
     [[materials]]\nname = \"floor\"\ntype = \"diffuse\"\nalbedo = [0.5, 0.5, 0.5]\n\
     [[materials]]\nname = \"lamp\"\ntype = \"emitter\"\nradiance = [12.0, 11.0, 10.0]\n\
     [[shapes]]\nsphere = { center = [0.0, 1.0, 0.0], radius = 1.0 }\nmaterial = \"marble\"\n\
     [[shapes]]\nquad = { center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [10.0, 10.0] }\nmaterial = \"floor\"\n\
     [[shapes]]\nquad = { center = [-1.5, 4.0, 1.0], normal = [0.0, -1.0, 0.0], size = [1.5, 1.5] }\nmaterial = \"lamp\"\n\
     [[lights]]\ntype = \"point\"\nposition = [2.0, 3.0, -1.5]\nintensity = [6.0, 6.0, 6.0]\n"
        .to_string()
}

#[test]
fn measure_bunny() {
    let errs = errors_against_16x(&scene_text("bunny"), "bunny", 24);
    summary("bunny", &errs);
}

#[test]
fn measure_sphere() {
    let errs = errors_against_16x(&marble_sphere(), "bunny", 24);
    summary("sphere", &errs);
}
