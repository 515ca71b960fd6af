//! The irradiance points' own error (docs/scenes.md, `[irradiance]`): a translucent object at
//! its scene's `auto` spacing against the same render with 16× the points, pixel by pixel.

mod common;

use common::{load_shipped, render_world};
use tricut::scene::Overrides;
use tricut::tables::bvh::Bvh;
use tricut::tables::shading::ShadingKind;

/// Fraction of the translucent pixels of `name` (32², 1 spp, 64 VPLs, the exact reference)
/// whose luminance is within 2% of the render with 16× the points, and the median error.
/// The VPL count is small to keep the test cheap: it does not change the points (the bunny
/// measured 51.0% within 2% with 64 VPLs and 51.6% with its own 1,024, at 1 z_r).
fn within_two_percent_of_16x(name: &str) -> (f64, f64, usize) {
    let ov = Overrides {
        width: Some(32),
        height: Some(32),
        spp: Some(1),
        vpls: Some(64),
        method: Some("reference".into()),
        ..Overrides::default()
    };
    let world = load_shipped(name, &ov);
    let n: u64 = world.irradiance_per_object().iter().map(|&c| u64::from(c)).sum();
    assert!(n > 0, "{name} has irradiance points");
    let dense = load_shipped(
        name,
        &Overrides {
            irradiance_points: Some(u32::try_from(16 * n).expect("16x the points fit u32")),
            ..ov.clone()
        },
    );
    let (a, b) = (render_world(&world), render_world(&dense));
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let t = tricut::stages::shading::run(&world, &bvh, 0, world.render.width * world.render.height);
    let lum = |p: [f64; 3]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
    let mut errs: Vec<f64> = (0..t.pixels())
        .filter(|&p| t.pixel_rows(p).all(|s| t.kind[s] == ShadingKind::Translucent))
        .filter(|&p| lum(b.film.rgb[p]) > 0.0)
        .map(|p| (lum(a.film.rgb[p]) / lum(b.film.rgb[p]) - 1.0).abs())
        .collect();
    assert!(errs.len() > 100, "{name}: only {} translucent pixels", errs.len());
    errs.sort_by(f64::total_cmp);
    let within = errs.iter().filter(|e| **e <= 0.02).count() as f64 / errs.len() as f64;
    (within, errs[errs.len() / 2], errs.len())
}

#[test]
fn marble_bunny_at_auto_spacing_is_within_two_percent_of_16x_points_on_95_percent_of_pixels() {
    let (within, median, pixels) = within_two_percent_of_16x("bunny");
    eprintln!(
        "bunny: {pixels} translucent pixels, {:.1}% within 2%, median {:.2}%",
        100.0 * within,
        100.0 * median
    );
    // 95%: the bar docs/scenes.md promises for auto. Measured 97.6% (median 0.41%) at 0.7 z_r
    // with Voronoi cell weights; 90% at 1 z_r, and 51% at 1 z_r with equal weights A_o/N.
    assert!(within >= 0.95, "{:.1}% of pixels within 2%", 100.0 * within);
}
