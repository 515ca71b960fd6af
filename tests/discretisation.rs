//! The irradiance points' own error (docs/scenes.md, `[irradiance]`): a translucent object at
//! its scene's `auto` spacing against the same render with 16× the points, pixel by pixel; and
//! the half-set estimate of that error that `--stats` reports (docs/scenes.md, "Is the count
//! enough?") against the error itself, from the reference and from the triplet method.

mod common;

use common::{load_shipped, render_world};
use tricut::frame::{FrameOptions, render};
use tricut::scene::{Overrides, World};
use tricut::stages::discretisation::HalfSetFigures;
use tricut::tables::bvh::Bvh;
use tricut::tables::film::Film;
use tricut::tables::shading::ShadingKind;
use tricut::tables::triplet::TripletSettings;

/// Renders with the half-set differences measured and returns the report's two splits and
/// the film.
fn half_sets(world: &World) -> (HalfSetFigures, HalfSetFigures, Film) {
    let (points, vpls, film) = half_sets_with(world, TripletSettings::default());
    (points, vpls.expect("the VPLs' split is measured"), film)
}

/// [`half_sets`] with the triplet method's `settings`; the VPLs' split is `None` where it is
/// not measured (the triplet's shared mode).
fn half_sets_with(world: &World, triplet: TripletSettings) -> (HalfSetFigures, Option<HalfSetFigures>, Film) {
    let opts = FrameOptions {
        validate: true,
        halves: true,
        triplet,
        ..FrameOptions::default()
    };
    let frame = render(world, &opts).unwrap_or_else(|e| panic!("render: {e}"));
    let d = frame
        .stats
        .discretisation
        .expect("a discretisation report with halves on");
    (
        d.irradiance_points.expect("the points' split is measured"),
        d.vpls,
        frame.film,
    )
}

/// The bunny's settings of [`within_two_percent_of_16x`] with `method`.
fn small_bunny(method: &str, epsilon: Option<f64>) -> World {
    load_shipped(
        "bunny",
        &Overrides {
            width: Some(32),
            height: Some(32),
            spp: Some(1),
            vpls: Some(64),
            method: Some(method.into()),
            epsilon,
            ..Overrides::default()
        },
    )
}

/// Fraction of the translucent pixels of `name` (32², 1 spp, 64 VPLs, the exact reference)
/// whose luminance is within 2% of the render with 16× the points, and the median error.
/// The VPL count is small to keep the test cheap: it does not change the points (the bunny
/// measured 51.0% within 2% with 64 VPLs and 51.6% with its own 1,024, at 1 z_r).
fn within_two_percent_of_16x(name: &str) -> (f64, f64, usize, f64) {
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
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    (within, errs[errs.len() / 2], errs.len(), rms)
}

#[test]
fn marble_bunny_at_auto_spacing_is_within_two_percent_of_16x_points_on_95_percent_of_pixels() {
    let (within, median, pixels, _) = within_two_percent_of_16x("bunny");
    eprintln!(
        "bunny: {pixels} translucent pixels, {:.1}% within 2%, median {:.2}%",
        100.0 * within,
        100.0 * median
    );
    // 95%: the bar docs/scenes.md promises for auto. Measured 97.6% (median 0.41%) at 0.7 z_r
    // with Voronoi cell weights; 90% at 1 z_r, and 51% at 1 z_r with equal weights A_o/N.
    assert!(within >= 0.95, "{:.1}% of pixels within 2%", 100.0 * within);
}

#[test]
fn half_set_estimate_of_the_reference_is_the_size_of_the_points_own_error() {
    let (.., actual) = within_two_percent_of_16x("bunny");
    let (points, ..) = half_sets(&small_bunny("reference", None));
    let ratio = points.rms_relative / actual;
    eprintln!(
        "bunny: half-set RMS {:.2}% (median {:.2}%) against the error from 16x points {:.2}% RMS: {ratio:.2}",
        100.0 * points.rms_relative,
        100.0 * points.median_relative.unwrap_or(f64::NAN),
        100.0 * actual
    );
    // A scale, not a bound (docs/scenes.md): measured 1.07 at this spacing (0.7 z_r),
    // 1.23 at 1 z_r and 0.84 at 0.5 z_r. A factor of 2 either way fails an estimate that
    // weighed each half's points by twice their own cells (3.2, the first try), or none.
    assert!((0.5..=2.0).contains(&ratio), "half-set RMS / actual RMS = {ratio:.2}");
    assert_eq!(points.rms_standard_error, 0.0, "an exact sum has no noise");
}

#[test]
fn triplet_estimates_the_same_half_set_differences_as_the_reference() {
    let (rp, rv, rfilm) = half_sets(&small_bunny("reference", None));
    // The plain form measures both splits; the shared mode (the default) only the points'.
    let plain = TripletSettings {
        shared: false,
        ..TripletSettings::default()
    };
    let (tp, tv, tfilm) = half_sets_with(&small_bunny("triplet", Some(0.02)), plain);
    let tv = tv.expect("the plain form measures the VPLs' split");
    let (sp, sv, sfilm) = half_sets_with(&small_bunny("triplet", Some(0.02)), TripletSettings::default());
    assert!(sv.is_none(), "the shared mode cannot measure the VPLs' split");
    let cases = [
        ("points", 0, rp.clone(), tp, &tfilm),
        ("VPLs", 1, rv, tv, &tfilm),
        ("points, shared mode", 0, rp, sp, &sfilm),
    ];
    let rd = &rfilm.halves;
    for (what, q, r, t, film) in cases {
        let td = &film.halves;
        let lum: Vec<f64> = film.rgb.iter().map(|c| common::lum(*c)).collect();
        // Pixel by pixel, relative to the pixel's value: the triplet's error (d̂ − d) against
        // the variance it gave d̂. Pooled over the pixels, unbiased d̂ and honest variances give
        // Σ(d̂ − d) of the size sqrt(Σ var) and Σ(d̂ − d)² ≈ Σ var. Pooled rather than per-pixel
        // z: a triplet's variance from its few samples (n_j = 4) can be near 0 where the error
        // is not (all four samples drew one VPL), which makes single z huge but weighs little
        // in the sums, as it weighs little in the report's mean.
        let (mut err, mut err2, mut var) = (0.0, 0.0, 0.0);
        for ((r, t), i) in rd.iter().zip(td).zip(&lum) {
            if *i > 0.0 && (t.var[q] > 0.0 || t.d[q] != 0.0) {
                let e = (t.d[q] - r.d[q]) / i;
                err += e;
                err2 += e * e;
                var += t.var[q] / (i * i);
            }
        }
        let (bias, spread) = (err / var.sqrt(), err2 / var);
        eprintln!(
            "{what}: reference {:.3}% over {} px, triplet {:.3}% ± {:.3}% over {} px; Σ(d̂−d)/sqrt(Σ var) = {bias:.2}, Σ(d̂−d)²/Σ var = {spread:.3}",
            100.0 * r.rms_relative,
            r.pixels,
            100.0 * t.rms_relative,
            100.0 * t.rms_standard_error,
            t.pixels
        );
        assert!(t.median_relative.is_none(), "no per-pixel figures from an estimate");
        // Neighbouring pixels share samples, so their errors are correlated and the pooled
        // error strays more than sqrt(Σ var): 4 of them. The spread: measured 0.97
        // (points) and 1.00 (VPLs).
        assert!(bias.abs() <= 4.0, "{what}: Σ(d̂ − d) = {bias} sqrt(Σ var): d̂ is biased");
        assert!(
            (0.6..=1.6).contains(&spread),
            "{what}: Σ(d̂ − d)²/Σ var = {spread}: the variance is not honest"
        );
        // The RMS the report gives: mean(d̂² − var) is unbiased for mean(d²); its standard error
        // comes from the pixels' spread, which overlooks the shared samples, hence 4 of them and
        // 10% of the value besides.
        let tol = 4.0 * t.rms_standard_error + 0.1 * r.rms_relative;
        assert!(
            (t.rms_relative - r.rms_relative).abs() <= tol,
            "{what}: triplet {} vs reference {} (tolerance {tol})",
            t.rms_relative,
            r.rms_relative
        );
    }
}

#[test]
fn a_light_that_stands_for_itself_is_in_both_halves() {
    // The slab's one sun becomes one VPL, drawn at no random: both halves keep it, so no pixel
    // depends on the VPLs' split; its flat face's points do split, into a difference far
    // below the slab's 0.21% from the closed form (docs/scenes.md).
    let world = load_shipped(
        "slab",
        &Overrides {
            width: Some(16),
            height: Some(16),
            method: Some("reference".into()),
            ..Overrides::default()
        },
    );
    let (points, vpls, _) = half_sets(&world);
    assert_eq!(vpls.pixels, 0, "{vpls:?}");
    assert!(points.pixels > 0, "{points:?}");
    assert!(points.rms_relative < 0.01, "{points:?}");
}

#[test]
fn render_stats_reports_the_estimate_on_stderr_and_in_the_json() {
    let dir = common::TempDir::new("halves");
    let (exr, json) = (dir.join("b.exr"), dir.join("b.json"));
    let scene = common::scene_path("bunny");
    let out = common::run_tricut([
        "render".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        exr.as_os_str(),
        "--stats".as_ref(),
        json.as_os_str(),
        "--width".as_ref(),
        "16".as_ref(),
        "--height".as_ref(),
        "16".as_ref(),
        "--spp".as_ref(),
        "1".as_ref(),
        "--vpls".as_ref(),
        "64".as_ref(),
        "--method".as_ref(),
        "reference".as_ref(),
    ]);
    let err = common::stderr_of(&out);
    assert!(out.status.success(), "{err}");
    for what in ["irradiance points", "VPLs"] {
        assert!(
            err.contains(&format!("discretisation: {what}: half-set difference")),
            "no line for {what} in:\n{err}"
        );
    }
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("stats written")).expect("stats are JSON");
    let rms = &stats["discretisation"]["irradiance_points"]["rms_relative"];
    assert!(rms.as_f64().is_some_and(|r| r > 0.0 && r < 1.0), "{rms}");
}

#[test]
fn measuring_the_estimate_leaves_the_image_bit_for_bit() {
    for (method, epsilon) in [("reference", None), ("triplet", Some(0.05))] {
        let world = small_bunny(method, epsilon);
        let (.., with) = half_sets_with(&world, TripletSettings::default());
        let without = render_world(&world);
        assert_eq!(
            common::film_bits(&with.rgb),
            common::film_bits(&without.film.rgb),
            "{method}: the image moved when the half-set differences were measured"
        );
    }
}
