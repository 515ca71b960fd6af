//! The triplet method (docs/design.md §2) against the exact reference of the same scene, seed and
//! point counts (§1, §6), and the promises of §2.5–2.6 and §7: convergence at small ε, the
//! exact limit, calibration of the stopping test, thread-count determinism, work skipped where
//! a scene does not need it, sharing that changes cost and not the answer, consistent stats,
//! and both split rules.
//!
//! Every render is small (at most 32×32 pixels, 1–4 spp, 64–128 VPLs, 512–16,384 irradiance
//! points) and runs through `frame::render` with `validate: true`, so every table's
//! invariants are checked along the way. Metrics follow docs/design.md §6 (see [`rel_mse`],
//! [`lit_mask`], [`within_epsilon`]).

mod common;

use std::path::{Path, PathBuf};

use toml::{Table, Value};
use tricut::frame::{Frame, FrameOptions, render};
use tricut::scene::{Method, Overrides, World, load_scene, load_scene_str};
use tricut::tables::triplet::{SplitRule, TripletSettings};

use common::{lit_mask, lum, rel_mse, within_epsilon};

// ---------------------------------------------------------------------------------------------
// Scenes and renders.

/// Image and point counts of a test render.
#[derive(Debug, Clone, Copy)]
struct Size {
    width: u32,
    height: u32,
    spp: u32,
    vpls: u32,
    irradiance: u32,
}

/// The default test size: 20×20 pixels, 1 spp, 128 VPLs, 2048 irradiance points. The triplet
/// method at ε = 0.02 renders the bunny at it in ~0.7 s, the Cornell box in ~0.1 s (2 cores).
const SMALL: Size = Size {
    width: 20,
    height: 20,
    spp: 1,
    vpls: 128,
    irradiance: 2048,
};

/// 16×16 pixels at 4 spp: shading trees with inner nodes, so cuts split S clusters and pixels
/// draw from sample streams t > 0 (at 1 spp every shading tree is one leaf and t is always 0).
/// The bunny at ε = 0.02 renders in ~0.8 s.
const SMALL_SPP4: Size = Size {
    width: 16,
    height: 16,
    spp: 4,
    ..SMALL
};

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(format!("{name}.toml"))
}

fn overrides(size: Size, epsilon: f64, seed: u64) -> Overrides {
    Overrides {
        width: Some(size.width),
        height: Some(size.height),
        spp: Some(size.spp),
        seed: Some(seed),
        method: Some("triplet".into()),
        epsilon: Some(epsilon),
        alpha: Some(0.95),
        max_error: None,
        vpls: Some(size.vpls),
        irradiance_points: Some(size.irradiance),
        max_cut: None,
        jb_irradiance: None,
        lightcut_error: None,
    }
}

/// A shipped scene with the triplet method at `size`, `epsilon`, α = 0.95 and `seed`.
fn load(name: &str, size: Size, epsilon: f64, seed: u64) -> World {
    load_scene(&scene_path(name), &overrides(size, epsilon, seed)).unwrap_or_else(|e| panic!("load {name}: {e}"))
}

/// A shipped scene's TOML edited by `edit`, loaded as if it were that scene (mesh paths resolve).
fn load_edited(name: &str, size: Size, epsilon: f64, edit: impl FnOnce(&mut Table)) -> World {
    let path = scene_path(name);
    let mut t: Table = std::fs::read_to_string(&path)
        .expect("read shipped scene")
        .parse()
        .expect("scene is TOML");
    edit(&mut t);
    let text = toml::to_string(&t).expect("serialise scene");
    load_scene_str(&text, &path, &overrides(size, epsilon, 1)).unwrap_or_else(|e| panic!("load edited {name}: {e}"))
}

fn shapes(t: &mut Table) -> &mut Vec<Value> {
    t.get_mut("shapes").and_then(Value::as_array_mut).expect("[[shapes]]")
}

/// Renders with the invariant checks on.
fn render_with(world: &World, triplet: TripletSettings) -> Frame {
    render_window(world, triplet, None)
}

/// [`render_with`] of window `crop` (`None`: the whole frame).
fn render_window(world: &World, triplet: TripletSettings, crop: Option<tricut::tables::film::Window>) -> Frame {
    render(
        world,
        &FrameOptions {
            progress: false,
            validate: true,
            crop,
            memory_limit: None,
            triplet,
            prepared: None,
            halves: false,
        },
    )
    .unwrap_or_else(|e| panic!("render {}: {e}", world.source.display()))
}

/// The exact reference of the very same world (scene, seed, VPLs, irradiance points).
fn reference_of(world: &World) -> Frame {
    let mut w = world.clone();
    w.method.method = Method::Reference;
    render_with(&w, TripletSettings::default())
}

fn report(f: &Frame) -> &tricut::frame::TripletReport {
    f.stats.triplet.as_ref().expect("a triplet render has a triplet report")
}

/// The pixel's estimated interval half-width on luminance, `z sqrt(Σ σ̂²)`, from the film's
/// relative-error layer (`relerr = half / Î_p`, 1e30 when Î_p = 0 and the variance is not).
fn half_width(f: &Frame, p: usize) -> f64 {
    let r = f64::from(f.film.relerr[p]);
    if r >= 1e29 {
        f64::INFINITY
    } else {
        r * lum(f.film.rgb[p])
    }
}

/// Exactly summed terms are f32 products summed in f64 in a different order from the
/// reference's (see `triplet_with_exact_budget_equals_reference_to_f32_rounding`): 1e-6
/// relative covers that rounding where an interval has zero width.
const ROUNDING: f64 = 1e-6;

/// `(lit pixels whose reference lies in the pixel's own interval, lit pixels)`.
fn within_own_interval(f: &Frame, reference: &Frame) -> (usize, usize) {
    let lit = lit_mask(&reference.film.rgb);
    let ok = (0..lit.len())
        .filter(|&p| {
            let (a, r) = (lum(f.film.rgb[p]), lum(reference.film.rgb[p]));
            lit[p] && (a - r).abs() <= half_width(f, p) + ROUNDING * r
        })
        .count();
    (ok, lit.iter().filter(|l| **l).count())
}

fn assert_bit_identical(a: &Frame, b: &Frame, what: &str) {
    let bits = |f: &Frame| -> Vec<u64> {
        let mut v: Vec<u64> = f.film.rgb.iter().flat_map(|p| p.map(f64::to_bits)).collect();
        for layer in [&f.film.relerr, &f.film.cut, &f.film.converged] {
            v.extend(layer.iter().map(|x| u64::from(x.to_bits())));
        }
        v
    };
    let (ba, bb) = (bits(a), bits(b));
    assert_eq!(ba.len(), bb.len(), "{what}: films of different sizes");
    if let Some(k) = (0..ba.len()).find(|&k| ba[k] != bb[k]) {
        let n = a.film.rgb.len() * 3;
        let where_ = if k < n {
            format!(
                "pixel {} channel {}: {} vs {}",
                k / 3,
                k % 3,
                a.film.rgb[k / 3][k % 3],
                b.film.rgb[k / 3][k % 3]
            )
        } else {
            format!("AOV word {} (relerr, cut, converged after the beauty)", k - n)
        };
        panic!("{what}: images differ at {where_}");
    }
}

// ---------------------------------------------------------------------------------------------
// Convergence and the exact limit.

/// At ε = 0.001, α = 0.95 a pixel stops when `z σ̂ ≤ ε Î` (z = 1.96): its relative standard
/// error is at most ε/z ≈ 5.1e-4, i.e. a squared relative error of ~2.6e-7 on luminance. The
/// bound asked for, relMSE ≤ 1e-5, is ~40× that: room for the colour channels (the test is on
/// luminance), the optional-stopping bias and a few pixels whose σ̂ is low, while a real fault
/// (a dropped triplet, a wrong 1/p) is ≥ 1e-4 at this size. 12×12 at 4 spp (~2.5 s): cuts
/// refine shading clusters too. Measured: 6.6e-8.
#[test]
fn triplet_at_epsilon_0_001_matches_reference_on_bunny() {
    let size = Size {
        width: 12,
        height: 12,
        ..SMALL_SPP4
    };
    let world = load("bunny", size, 0.001, 1);
    let (f, r) = (render_with(&world, TripletSettings::default()), reference_of(&world));
    assert_eq!(report(&f).pixels_at_cut_limit, 0, "no pixel may stop at the cut limit");
    let e = rel_mse(&f.film.rgb, &r.film.rgb);
    eprintln!("bunny ε = 0.001: relMSE {e:.3e}");
    assert!(e <= 1e-5, "bunny ε = 0.001: relMSE {e:.3e} > 1e-5");
}

/// As for the bunny; the Cornell box is mostly diffuse pairs, the marble sphere ~11° of the
/// 37° view. 32×32 at 2 spp so that the sphere covers ~75 pixels. Measured: 3.7e-7.
#[test]
fn triplet_at_epsilon_0_001_matches_reference_on_cornell() {
    let size = Size {
        width: 32,
        height: 32,
        spp: 2,
        ..SMALL
    };
    let world = load("cornell", size, 0.001, 1);
    let (f, r) = (render_with(&world, TripletSettings::default()), reference_of(&world));
    assert!(f.stats.counts.shading_translucent > 100, "the sphere must be in view");
    assert_eq!(report(&f).pixels_at_cut_limit, 0, "no pixel may stop at the cut limit");
    let e = rel_mse(&f.film.rgb, &r.film.rgb);
    eprintln!(
        "cornell ε = 0.001: relMSE {e:.3e}, {} translucent pixels",
        f.stats.counts.shading_translucent
    );
    assert!(e <= 1e-5, "cornell ε = 0.001: relMSE {e:.3e} > 1e-5");
}

/// With a sample budget at least |VPLs| × |irradiance points| × spp, every root triplet (and
/// diffuse pair) holds no more combinations than its budget and is summed exactly (§2.3), so
/// the image must equal the reference up to rounding. Tolerance, per pixel and channel,
/// relative: every term is ≥ 0, so the relative difference of the sums is at most the largest
/// relative difference of a term. A term differs only by f32 rounding: the triplet forms
/// `R_d · (Φ_c · (G F_t / lum Φ))` in f32 (G F_t, the division, lum Φ's three products and two
/// sums, Φ_c ·, R_d ·: ≤ 8 roundings of 2⁻²⁴ ≈ 6e-8) times `lum Φ` from the f64 prefix, while
/// the reference forms `R_d · A_i · f64(G F_t) Φ_c` in f64 after one f32 rounding of G F_t.
/// Both evaluate G, F_t, R_d and visibility with the same functions on the same bits. So
/// ≤ ~5e-7 per term; the f64 reassociation of ≤ 10⁵ terms adds ~1e-11. Tolerance 1e-6.
#[test]
fn triplet_with_exact_budget_equals_reference_to_f32_rounding() {
    let size = Size {
        width: 8,
        height: 8,
        spp: 2,
        vpls: 64,
        irradiance: 512,
    };
    for name in ["bunny", "cornell"] {
        let world = load(name, size, 0.02, 1);
        let r = reference_of(&world);
        let combos = r.stats.counts.vpls as u64 * r.stats.counts.irradiance_points.max(1) as u64 * u64::from(size.spp);
        let settings = TripletSettings {
            samples: u32::try_from(combos).expect("budget fits u32"),
            // One row of pixels per tile keeps the exact sample rows (|L|·|I|·|S| per
            // pixel) to ~0.5 M per tile.
            tile_pixels: size.width,
            // The plain form's exact limit (a budget of every combination). The shared mode's
            // pairs are never summed exactly from their samples; its limits are the ε = 0.001
            // tests below and the stage's own test that a whole light cut is the exact E_i.
            shared: false,
            ..TripletSettings::default()
        };
        let f = render_with(&world, settings);
        let t = report(&f);
        assert!(t.exact_sums > 0, "{name}: nothing was summed exactly");
        assert_eq!(t.triplets_refined, 0, "{name}: an exactly summed triplet was split");
        assert!(
            f.film.relerr.iter().all(|e| *e == 0.0),
            "{name}: an exact pixel has an error"
        );
        let mut worst = 0.0f64;
        for (p, (a, b)) in f.film.rgb.iter().zip(&r.film.rgb).enumerate() {
            for c in 0..3 {
                let d = (a[c] - b[c]).abs();
                assert!(
                    d <= 1e-6 * b[c].abs(),
                    "{name} pixel {p} channel {c}: triplet {} vs reference {} (relative {:.3e})",
                    a[c],
                    b[c],
                    d / b[c].abs()
                );
                if b[c] > 0.0 {
                    worst = worst.max(d / b[c]);
                }
            }
        }
        eprintln!("{name}: exact limit, largest relative difference {worst:.3e}");
    }
}

// ---------------------------------------------------------------------------------------------
// Calibration of the stopping test.

/// ε = 0.05, α = 0.95, seeds 1–3, bunny and Cornell box: the fraction of lit pixels whose
/// measured error is within ε must be ≥ 0.90 (docs/design.md §2.4: "at least α", measured). 0.90
/// and not 0.95: with ~230 lit bunny pixels per seed a binomial fraction at p = 0.95 has a
/// standard deviation of 0.014, and sharing correlates neighbouring pixels, so a per-seed
/// fraction honestly at 0.95 can read 0.92; 0.90 is 3.5σ below α per seed. Measured: 0.94–0.97
/// per seed.
#[test]
fn triplet_at_epsilon_0_05_has_90_percent_of_lit_pixels_within_epsilon() {
    calibration_at_epsilon_0_05(&TripletSettings::default());
}

/// The same for the plain form, the paper's (L, I, S) triplets (`--no-shared`). Measured
/// 0.94–0.97 per seed.
#[test]
fn triplet_plain_form_at_epsilon_0_05_has_90_percent_of_lit_pixels_within_epsilon() {
    calibration_at_epsilon_0_05(&TripletSettings {
        shared: false,
        ..TripletSettings::default()
    });
}

fn calibration_at_epsilon_0_05(settings: &TripletSettings) {
    let (mut ok, mut lit) = (0, 0);
    for name in ["bunny", "cornell"] {
        for seed in 1..=3 {
            let world = load(name, SMALL, 0.05, seed);
            let (f, r) = (render_with(&world, settings.clone()), reference_of(&world));
            let (o, l) = within_epsilon(&f.film.rgb, &r.film.rgb, 0.05);
            let frac = o as f64 / l as f64;
            eprintln!("{name} seed {seed}: {o}/{l} = {frac:.3} of lit pixels within ε = 0.05");
            assert!(l > 100, "{name} seed {seed}: only {l} lit pixels");
            assert!(frac >= 0.90, "{name} seed {seed}: {o}/{l} = {frac:.3} < 0.90 within ε");
            ok += o;
            lit += l;
        }
    }
    let frac = ok as f64 / lit as f64;
    assert!(frac >= 0.90, "pooled: {ok}/{lit} = {frac:.3} < 0.90 within ε");
}

/// The final re-sampling pass (`final_samples`) draws fresh samples for the fixed cut: the cut
/// itself (its size per pixel) must not change, the estimates must (new samples), more shadow
/// rays are traced, and the image still meets the calibration of the test above. Bunny 16² at
/// 4 spp, seed 1: measured 0.988 within ε = 0.05 over 3 seeds; 0.90 as above.
#[test]
fn triplet_final_resampling_keeps_the_cut_and_stays_within_epsilon() {
    let world = load("bunny", SMALL_SPP4, 0.05, 1);
    let plain = render_with(&world, TripletSettings::default());
    let fresh = render_with(
        &world,
        TripletSettings {
            final_samples: 4,
            ..TripletSettings::default()
        },
    );
    let r = reference_of(&world);
    assert_eq!(plain.film.cut, fresh.film.cut, "the final pass must not change any cut");
    assert_ne!(plain.film.rgb, fresh.film.rgb, "fresh samples must give new estimates");
    assert!(fresh.stats.counts.shadow_rays > plain.stats.counts.shadow_rays);
    let (o, l) = within_epsilon(&fresh.film.rgb, &r.film.rgb, 0.05);
    assert!(o as f64 >= 0.90 * l as f64, "final pass: {o}/{l} within ε = 0.05");
}

/// The same calibration on the third shipped scene, the skim-milk slab under one directional
/// VPL (16×16, 2 spp, 16,384 irradiance points before culling, ~1,260 kept). All its pixels see
/// the same few (L, I) pairs, so sharing makes one image's errors nearly one draw (per-seed
/// fractions range from 0.34 to 1.0): the fraction is pooled over 30 seeds (~1 s in all), which
/// makes its sampling error small (±0.02 even if whole images moved together in groups of 5).
/// The mean signed relative error over the lit pixels is the optional-stopping bias of §2.4
/// (0.07 ε on the bunny, 0.002 ε on the Cornell box, 0.10 ε here).
#[test]
fn triplet_on_slab_at_epsilon_0_05_has_90_percent_of_lit_pixels_within_epsilon() {
    let size = Size {
        width: 16,
        height: 16,
        spp: 2,
        irradiance: 16384,
        ..SMALL
    };
    let (mut ok, mut lit, mut signed) = (0, 0, 0.0);
    for seed in 1..=30 {
        let world = load("slab", size, 0.05, seed);
        let (f, r) = (render_with(&world, TripletSettings::default()), reference_of(&world));
        let (o, l) = within_epsilon(&f.film.rgb, &r.film.rgb, 0.05);
        ok += o;
        lit += l;
        for (p, is_lit) in lit_mask(&r.film.rgb).into_iter().enumerate() {
            if is_lit {
                let (a, b) = (lum(f.film.rgb[p]), lum(r.film.rgb[p]));
                signed += (a - b) / b;
            }
        }
    }
    let (frac, bias) = (ok as f64 / lit as f64, signed / lit as f64);
    eprintln!("slab: {ok}/{lit} = {frac:.3} within ε = 0.05, mean signed relative error {bias:.2e}");
    assert!(frac >= 0.90, "slab pooled: {ok}/{lit} = {frac:.3} < 0.90 within ε");
    // The optional-stopping bias of docs/design.md §2.4: measured −5.05e-3 (−0.10 ε) with the
    // default σ floor 0.2 on the old slab, and −1.00e-2 (−0.20 ε) on the slab as shipped since
    // the irradiance points are laid in rows over whole faces (2026-12-16; the scene, its
    // points and hence its cuts changed, the estimator did not). 0.3 ε guards against it
    // growing further; removing it (re-sampling the final cut, `--final-samples`) costs up to
    // 2× the time (TripletSettings::final_samples).
    assert!(
        bias.abs() <= 0.3 * 0.05,
        "slab: mean signed relative error {bias:.2e} beyond 0.3 ε"
    );
}

// ---------------------------------------------------------------------------------------------
// Determinism.

/// docs/design.md §4, §7: every pixel draws from its own streams and reductions run in a fixed
/// order, so an image does not depend on the thread count. Bit for bit, beauty and AOVs.
#[test]
fn triplet_image_is_bit_identical_on_one_and_two_threads() {
    bit_identical_on_one_and_two_threads(&TripletSettings::default());
    bit_identical_on_one_and_two_threads(&TripletSettings {
        shared: false,
        ..TripletSettings::default()
    });
}

fn bit_identical_on_one_and_two_threads(settings: &TripletSettings) {
    let world = load("bunny", SMALL_SPP4, 0.02, 1);
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
            .install(|| render_with(&world, settings.clone()))
    };
    let (one, two) = (on(1), on(2));
    assert_eq!((one.stats.threads, two.stats.threads), (1, 2));
    assert_bit_identical(&one, &two, "1 vs 2 threads");
    let (a, b) = (report(&one), report(&two));
    assert_eq!(
        (a.triplets_created, a.samples, a.rounds),
        (b.triplets_created, b.samples, b.rounds),
        "the refinement must not depend on the thread count either"
    );
    // Two workers can miss the same (L, I) block at the same moment and both compute it (the
    // same bits, see tables/cache.rs): the rays traced may differ by those duplicates, which
    // are rare (a block is computed in microseconds, and each worker refines its own pixels).
    let dup = (a.shadow_rays as f64 - b.shadow_rays as f64).abs() / a.shadow_rays.max(1) as f64;
    assert!(
        dup < 0.01,
        "rays {} vs {}: {dup:.4} apart",
        a.shadow_rays,
        b.shadow_rays
    );
}

// ---------------------------------------------------------------------------------------------
// Work that a scene does not need is skipped (docs/design.md §2.6).

/// The Cornell box with its marble sphere made white: no irradiance points, and so no (L, I)
/// cache lookups (only translucent triplets use the cache); the diffuse pairs still render
/// the room, within ε of the reference like any other triplet image.
#[test]
fn triplet_on_diffuse_only_scene_makes_no_irradiance_work() {
    let world = load_edited("cornell", SMALL, 0.02, |t| {
        for s in shapes(t) {
            let s = s.as_table_mut().expect("shape table");
            if s.get("material").and_then(Value::as_str) == Some("marble") {
                s.insert("material".into(), Value::String("white".into()));
            }
        }
    });
    assert!(!world.has_translucent());
    let (f, r) = (render_with(&world, TripletSettings::default()), reference_of(&world));
    let c = &f.stats.counts;
    assert_eq!((c.irradiance_points, c.irradiance_points_generated), (0, 0));
    assert_eq!(c.shading_translucent, 0);
    let t = report(&f);
    assert_eq!(
        t.cache_hits + t.cache_misses,
        0,
        "a diffuse-only scene looked up (L, I) samples"
    );
    assert!(
        t.triplets_created > 0 && t.shadow_rays > 0,
        "the diffuse pairs must still be rendered"
    );
    let (ok, lit) = within_epsilon(&f.film.rgb, &r.film.rgb, 0.02);
    assert!(
        ok as f64 >= 0.9 * lit as f64,
        "diffuse-only: {ok}/{lit} lit pixels within ε"
    );
}

/// The bunny's camera turned up and away from the scene: every shading point is background,
/// so no triplet is made and no shadow ray is traced (irradiance points are culled too: no
/// translucent point is seen). The VPLs are still made (they come from the lights, not the
/// view); their light paths are not shadow rays.
#[test]
fn triplet_on_background_only_view_does_no_work() {
    let world = load_edited("bunny", SMALL, 0.02, |t| {
        let cam = t.get_mut("camera").and_then(Value::as_table_mut).expect("[camera]");
        cam.insert(
            "target".into(),
            Value::Array([0.0, 12.0, 48.0].into_iter().map(Value::Float).collect()),
        );
    });
    let f = render_with(&world, TripletSettings::default());
    let c = &f.stats.counts;
    assert_eq!(
        c.shading_background, c.shading_points,
        "the view must hold only background"
    );
    assert!(c.vpls > 0);
    assert_eq!(c.irradiance_points, 0);
    assert_eq!(c.shadow_rays, 0);
    let t = report(&f);
    assert_eq!((t.triplets_created, t.shadow_rays, t.samples), (0, 0, 0));
    assert_eq!(t.cache_hits + t.cache_misses, 0);
    assert_eq!(t.mean_cut, 0.0);
    assert!(
        f.film.rgb.iter().all(|p| *p == [0.0; 3]),
        "no environment light: the image is black"
    );
    assert!(f.film.converged.iter().all(|c| *c == 1.0));
}

// ---------------------------------------------------------------------------------------------
// Sharing (docs/design.md §2.5).

/// Sharing on and off are the same estimator with different random numbers (and sharing on
/// correlates pixels, not triplets of one pixel), so per pixel the two answers differ by a
/// random amount with standard deviation `sqrt(σ_a² + σ_b²)` (independent draws; the shading
/// sample streams they share only correlate them positively, which makes it smaller). Each
/// render reports its half-width `h = z σ̂` (z = 1.96) as relerr × value. So on luminance:
/// - every pixel: `|a − b| ≤ 2 sqrt(h_a² + h_b²) + rounding`, i.e. 3.9 standard deviations
///   (a Gaussian exceeds it with probability 1e-4 per pixel, ~0.04 over 400 pixels);
/// - at least 90% of pixels within `1 × sqrt(h_a² + h_b²)` (95% nominally; 0.90 as in the
///   calibration test).
///
/// Rounding: exactly summed pixels (h = 0) differ by their f64 summation order, 1e-6 relative
/// is ample. Measured (bunny, 16×16 at 4 spp): the largest ratio is 1.30, 252 of 256 pixels
/// within one combined half-width.
/// And sharing must change the cost: §2.5 says most (L, I) samples repeat across pixels, so
/// sharing traces fewer shadow rays (measured 3.4× fewer here; 6.3× at 20×20, 1 spp).
#[test]
fn triplet_with_and_without_sharing_agree_within_estimated_error() {
    // The (L, I) cache is the plain form's (the shared mode's translucent samples read its
    // table instead).
    let plain = TripletSettings {
        shared: false,
        ..TripletSettings::default()
    };
    let world = load("bunny", SMALL_SPP4, 0.02, 1);
    let on = render_with(&world, plain.clone());
    let off = render_with(&world, TripletSettings { share: false, ..plain });
    let (mut inside, mut worst) = (0, 0.0f64);
    let n = on.film.rgb.len();
    for p in 0..n {
        let (a, b) = (lum(on.film.rgb[p]), lum(off.film.rgb[p]));
        let h = half_width(&on, p).hypot(half_width(&off, p));
        let d = (a - b).abs();
        let slack = ROUNDING * a.max(b);
        assert!(
            d <= 2.0 * h + slack,
            "pixel {p}: shared {a} vs unshared {b}: |Δ| {d:.3e} > 2 × {h:.3e}"
        );
        inside += usize::from(d <= h + slack);
        if h > 0.0 {
            worst = worst.max(d / h);
        }
    }
    eprintln!("sharing on vs off: {inside}/{n} within one combined half-width, largest ratio {worst:.3}");
    assert!(
        inside as f64 >= 0.9 * n as f64,
        "only {inside}/{n} pixels within one combined half-width"
    );
    let (rays_on, rays_off) = (report(&on).shadow_rays, report(&off).shadow_rays);
    eprintln!("shadow rays: {rays_on} shared, {rays_off} not shared");
    assert!(
        2 * rays_on < rays_off,
        "sharing traced {rays_on} shadow rays, not sharing {rays_off}: sharing must save at least half"
    );
    assert!(report(&on).sharing && !report(&off).sharing);
}

/// With sharing on, a pixel's cut depends only on its own state and its streams are keyed by
/// what they sample, never by the tile (docs/design.md §2.4–2.5): tiles of 64 pixels (4-row bands
/// of a 16-pixel-wide image) and one 4096-pixel tile give the same bits. At 4 spp the shading
/// node ids of a pixel differ between the two tilings (they are tile-local) while its stream
/// numbers t must not. (Tiles are always processed top to bottom; there is no setting for
/// their order, so it is not varied here.)
#[test]
fn triplet_with_sharing_is_independent_of_tile_size() {
    let world = load("bunny", SMALL_SPP4, 0.02, 1);
    let small = render_with(
        &world,
        TripletSettings {
            tile_pixels: 64,
            ..TripletSettings::default()
        },
    );
    let large = render_with(&world, TripletSettings::default());
    assert_eq!(
        (report(&small).tiles, report(&large).tiles),
        (4, 1),
        "16 rows in bands of 4, against one tile"
    );
    assert_bit_identical(&small, &large, "tile_pixels 64 vs 4096");
}

/// The warm start (TripletSettings::warm_group) seeds each pixel of a row group with its left
/// neighbour's final cut. The groups are aligned to x = 0, not to the window, so windows that
/// cut a group (x0 = 5 and 11 in a 16-pixel-wide image, groups of 16 and of 4) must merge into
/// the whole render bit for bit: the pixels left of a window are refined only to seed the rest.
#[test]
fn triplet_crop_windows_with_warm_start_match_full_render_bit_for_bit() {
    use tricut::tables::film::Window;
    let world = load("bunny", SMALL_SPP4, 0.05, 1);
    let (w, h) = (world.render.width, world.render.height);
    for group in [4, 16] {
        let settings = TripletSettings {
            warm_group: group,
            ..TripletSettings::default()
        };
        let full = render_with(&world, settings.clone());
        let windows = [
            Window {
                x0: 0,
                y0: 0,
                x1: w,
                y1: 3,
            },
            Window {
                x0: 0,
                y0: 3,
                x1: 5,
                y1: h,
            },
            Window {
                x0: 5,
                y0: 3,
                x1: 11,
                y1: h,
            },
            Window {
                x0: 11,
                y0: 3,
                x1: w,
                y1: h,
            },
        ];
        let mut merged = vec![[f64::NAN; 3]; (w * h) as usize];
        for win in windows {
            let part = render_window(&world, settings.clone(), Some(win));
            for p in 0..(w * h) {
                if win.contains(p, w) {
                    merged[p as usize] = part.film.rgb[p as usize];
                } else {
                    assert_eq!(part.film.rgb[p as usize], [0.0; 3], "outside the window stays 0");
                }
            }
        }
        let bits = |v: &[[f64; 3]]| v.iter().flat_map(|p| p.map(f64::to_bits)).collect::<Vec<_>>();
        assert!(
            bits(&merged) == bits(&full.film.rgb),
            "warm group {group}: merged windows differ"
        );
    }
}

/// The warm start changes where a pixel's refinement begins, not what it estimates: on the
/// bunny (16², 4 spp, ε = 0.05, seeds 1–3) groups of 16 must start pixels from their
/// neighbours (so the cuts differ from a render from the roots) and keep the calibration
/// test's 0.90 of lit pixels within ε against the reference.
#[test]
fn triplet_warm_start_changes_the_cuts_and_keeps_the_calibration() {
    let (mut ok, mut lit) = (0, 0);
    for seed in 1..=3 {
        let world = load("bunny", SMALL_SPP4, 0.05, seed);
        let r = reference_of(&world);
        let cold = render_with(&world, TripletSettings::default());
        let warm = render_with(
            &world,
            TripletSettings {
                warm_group: 16,
                ..TripletSettings::default()
            },
        );
        assert_ne!(
            cold.film.cut, warm.film.cut,
            "seed {seed}: a warm start that never engages leaves every cut as it was"
        );
        let (o, l) = within_epsilon(&warm.film.rgb, &r.film.rgb, 0.05);
        eprintln!(
            "seed {seed}: triplets created cold {} warm {}; within ε {o}/{l}",
            report(&cold).triplets_created,
            report(&warm).triplets_created
        );
        ok += o;
        lit += l;
    }
    let frac = ok as f64 / lit as f64;
    assert!(frac >= 0.90, "warm start: {ok}/{lit} = {frac:.3} < 0.90 within ε");
}

/// Every cache entry is a pure function of its key, so evicting it and recomputing it later
/// gives the same bits (docs/design.md §2.5: "results do not depend on eviction"): a 1000-entry
/// cache, which must evict, against the default 2²² entries, which need not.
#[test]
fn triplet_with_sharing_is_independent_of_cache_capacity() {
    // The plain form: the shared mode's translucent samples never reach the cache.
    let plain = TripletSettings {
        shared: false,
        ..TripletSettings::default()
    };
    let world = load("bunny", SMALL_SPP4, 0.02, 1);
    let big = render_with(&world, plain.clone());
    let tiny = render_with(
        &world,
        TripletSettings {
            cache_capacity: 1000,
            ..plain
        },
    );
    assert!(report(&tiny).cache_evictions > 0, "a 1000-entry cache must evict here");
    assert_eq!(report(&big).cache_evictions, 0);
    assert_bit_identical(&big, &tiny, "cache capacity 2²² vs 1000");
    // Recomputing an evicted entry traces its ray again: more rays, same image.
    assert!(report(&tiny).shadow_rays >= report(&big).shadow_rays);
}

// ---------------------------------------------------------------------------------------------
// Stats.

/// In the plain form translucent pixels sample (L, I) pairs through the cache, so lookups are
/// counted; the counters agree with the hit rate and the shadow-ray total of the frame. (In the
/// shared mode, the default, translucent samples read the shared table instead: see
/// `triplet_shared_mode_reports_its_table_and_counts_its_rays`.)
#[test]
fn triplet_stats_count_cache_lookups_when_translucent_pixels_exist() {
    let plain = TripletSettings {
        shared: false,
        ..TripletSettings::default()
    };
    for name in ["bunny", "cornell"] {
        let f = render_with(&load(name, SMALL, 0.02, 1), plain.clone());
        let t = report(&f);
        assert!(
            f.stats.counts.shading_translucent > 0,
            "{name}: no translucent pixel in view"
        );
        assert!(t.cache_hits + t.cache_misses > 0, "{name}: no cache lookup counted");
        assert!(
            t.cache_hits > 0,
            "{name}: neighbouring pixels must reuse (L, I) samples"
        );
        let rate = t.cache_hits as f64 / (t.cache_hits + t.cache_misses) as f64;
        assert!(
            (t.cache_hit_rate - rate).abs() < 1e-12,
            "{name}: hit rate {}",
            t.cache_hit_rate
        );
        assert!(t.cache_entries_peak > 0 && t.cache_entries_peak <= t.cache_capacity);
        assert_eq!(f.stats.counts.shadow_rays, t.shadow_rays, "{name}: ray totals disagree");
        assert!(t.triplets_created >= t.triplets_refined && t.pixels_refined > 0);
    }
}

/// The shared mode (docs/design.md §2.8) builds its table over every irradiance point, reports
/// it, counts its rays in the frame's total, and its translucent samples never touch the (L, I)
/// cache; far fewer samples per pixel than the plain form for the same calibration (the
/// calibration tests above run both forms). Bunny 20², ε = 0.02: measured 289 against
/// 2,760 samples per pixel, and 263 against 2,746 with two estimates per point (2026-12-22);
/// the bar is 2×.
#[test]
fn triplet_shared_mode_reports_its_table_and_counts_its_rays() {
    let world = load("bunny", SMALL, 0.02, 1);
    let shared = render_with(&world, TripletSettings::default());
    let plain = render_with(
        &world,
        TripletSettings {
            shared: false,
            ..TripletSettings::default()
        },
    );
    let (t, p) = (report(&shared), report(&plain));
    assert!(p.shared.is_none(), "the plain form has no shared table");
    let table = t.shared.as_ref().expect("the shared mode reports its table");
    assert_eq!(table.points, shared.stats.counts.irradiance_points as u64);
    assert!(table.shadow_rays > 0 && table.mean_cut > 0.0);
    assert!(
        t.shadow_rays >= table.shadow_rays,
        "the table's rays are part of the total"
    );
    assert_eq!(shared.stats.counts.shadow_rays, t.shadow_rays, "ray totals disagree");
    assert_eq!(
        t.cache_hits + t.cache_misses,
        0,
        "translucent samples read the table, diffuse ones need no cache"
    );
    let px = (world.render.width * world.render.height) as u64;
    eprintln!(
        "bunny 20²: {} samples per pixel shared, {} plain",
        t.samples / px,
        p.samples / px
    );
    assert!(
        t.samples * 2 < p.samples,
        "the shared mode should need far fewer samples"
    );
    // Leaf pairs go to their points' deep estimates first; without them, straight to the
    // exact E_i, which then many more points need.
    let direct = render_with(
        &world,
        TripletSettings {
            shared_deep_cut: 0,
            ..TripletSettings::default()
        },
    );
    let d = report(&direct)
        .shared
        .as_ref()
        .expect("the shared mode reports its table");
    eprintln!(
        "bunny 20²: {:?} deep and {} exact points, {} exact without deep estimates",
        table.deep_points, table.exact_points, d.exact_points
    );
    assert_eq!(table.deep_cuts.first(), Some(&256));
    assert!(d.deep_cuts.is_empty() && d.deep_points.is_empty());
    assert!(table.deep_points[0] > 0, "no leaf pair reached a deep estimate");
    assert!(
        table.exact_points * 2 < d.exact_points,
        "deep estimates should spare most exact gathers"
    );
}

/// Leaf pairs climb the whole ladder: with a first deep cut of 1 cluster and 128 VPLs the
/// levels are 1, 2, 4, 8 and 16 clusters (`SharedIrradiance::deep_ladder`), then the exact E_i. At
/// ε = 0.001 every level is used and the image still meets the reference as the default does
/// (relMSE ≤ 1e-5, the tolerance of `triplet_at_epsilon_0_001_matches_reference_on_bunny`,
/// whose reasons hold here too); at ε = 0.05 the calibration of the calibration test holds.
#[test]
fn triplet_deep_levels_lead_to_the_exact_irradiance_and_keep_the_calibration() {
    let settings = TripletSettings {
        shared_deep_cut: 1,
        ..TripletSettings::default()
    };
    let size = Size {
        width: 12,
        height: 12,
        ..SMALL_SPP4
    };
    let world = load("bunny", size, 0.001, 1);
    let (f, r) = (render_with(&world, settings.clone()), reference_of(&world));
    let table = report(&f).shared.as_ref().expect("the shared mode reports its table");
    eprintln!(
        "bunny 12² ε = 0.001: deep cuts {:?}, deep points {:?}, exact points {}",
        table.deep_cuts, table.deep_points, table.exact_points
    );
    assert_eq!(table.deep_cuts, vec![1, 2, 4, 8, 16]);
    assert!(
        table.deep_points.iter().all(|&n| n > 0) && table.exact_points > 0,
        "every level and the exact E_i should be reached at ε = 0.001"
    );
    assert_eq!(report(&f).pixels_at_cut_limit, 0);
    let e = rel_mse(&f.film.rgb, &r.film.rgb);
    assert!(e <= 1e-5, "relMSE {e:.3e} > 1e-5");
    let world = load("bunny", SMALL, 0.05, 2);
    let (f, r) = (render_with(&world, settings), reference_of(&world));
    let (o, l) = within_epsilon(&f.film.rgb, &r.film.rgb, 0.05);
    eprintln!("bunny 20² ε = 0.05 with deep levels 1 to 16: {o}/{l} within ε");
    assert!(l > 100 && o as f64 >= 0.90 * l as f64, "{o}/{l} within ε = 0.05");
}

/// A diffuse pair's children keep the parent's refinement samples that fall in them and draw
/// only the rest (docs/design.md §2.3): fewer fresh samples and shadow rays, and the
/// calibration of the calibration test above (0.90 within ε = 0.05) either way, for the binary
/// split and for the default split of three levels. Cornell 20², mostly diffuse walls.
#[test]
fn triplet_diffuse_children_reuse_their_parents_samples() {
    let world = load("cornell", SMALL, 0.05, 1);
    let reference = reference_of(&world);
    for depth in [1, TripletSettings::default().split_depth] {
        let base = TripletSettings {
            split_depth: depth,
            ..TripletSettings::default()
        };
        let on = render_with(&world, base.clone());
        let off = render_with(
            &world,
            TripletSettings {
                reuse_samples: false,
                ..base
            },
        );
        let (a, b) = (report(&on), report(&off));
        eprintln!(
            "cornell 20², split depth {depth}: {} samples and {} rays with reuse, {} and {} without",
            a.samples, a.shadow_rays, b.samples, b.shadow_rays
        );
        // A binary split draws about n fresh samples instead of 2n: measured 0.71 of the
        // samples (45,718 against 64,224) and 0.84 of the rays, translucent ones included
        // (0.81 since the shared table holds two estimates per point, 2026-12-22; 0.68 and
        // 0.78 with pairs sampled in two strata). Three levels at once share the parent's n
        // samples among up to eight descendants, so reuse saves less there (0.976 of the
        // samples, 2026-12-22; 0.96 with strata), but it must still save.
        if depth == 1 {
            assert!(
                a.samples * 10 < b.samples * 8 && a.shadow_rays < b.shadow_rays,
                "depth 1: reuse should save a fifth of the samples, and rays"
            );
        } else {
            assert!(
                a.samples < b.samples && a.shadow_rays < b.shadow_rays,
                "depth {depth}: reuse should save samples and rays"
            );
        }
        for (f, what) in [(&on, "with reuse"), (&off, "without reuse")] {
            let (o, l) = within_epsilon(&f.film.rgb, &reference.film.rgb, 0.05);
            let frac = o as f64 / l as f64;
            eprintln!("cornell 20², split depth {depth}, {what}: {frac:.3} of lit pixels within ε = 0.05");
            assert!(l > 100 && frac >= 0.90, "depth {depth}, {what}: {o}/{l} within ε");
        }
    }
}

/// Diffuse and shared pairs sampled in two strata (`stratum_samples`, docs/design.md §2.3)
/// keep the calibration of the calibration test above (0.90 within ε = 0.05), as do the
/// unstratified draws (`stratum_samples` 0) and the fewest samples per stratum that leave a
/// sample variance (2): Cornell 20² (diffuse walls) and the bunny 20² (shared pairs), seeds 1
/// and 2. Strata change which samples are drawn, so the images must differ too.
#[test]
fn triplet_stratified_pairs_keep_the_calibration() {
    for name in ["cornell", "bunny"] {
        for seed in 1..=2 {
            let world = load(name, SMALL, 0.05, seed);
            let reference = reference_of(&world);
            let mut images = Vec::new();
            for per in [TripletSettings::default().stratum_samples, 2, 0] {
                let f = render_with(
                    &world,
                    TripletSettings {
                        stratum_samples: per,
                        ..TripletSettings::default()
                    },
                );
                let (o, l) = within_epsilon(&f.film.rgb, &reference.film.rgb, 0.05);
                let frac = o as f64 / l as f64;
                eprintln!("{name} seed {seed}, {per} samples per stratum: {frac:.3} of lit pixels within ε = 0.05");
                assert!(
                    l > 100 && frac >= 0.90,
                    "{name} seed {seed}, {per} per stratum: {o}/{l} within ε"
                );
                images.push(f.film.rgb);
            }
            assert!(
                images[0] != images[2],
                "{name} seed {seed}: strata must change the draws"
            );
        }
    }
}

/// The shared table's own noise is part of a shared pair's variance (docs/design.md §2.8):
/// every pixel reads the same estimates, so their error is common to a pixel's samples and
/// no sample spread shows it. With a table of 4 clusters per point (its estimates are very
/// noisy), measured 2026-12-22 on the bunny 20² at ε = 0.05: 0.93–0.97 of lit pixels within
/// ε over seeds 1–3 with the table term, 0.60–0.68 without it. So the calibration test's 0.90
/// must hold with it, and leaving it out must lose pixels in every seed.
#[test]
fn triplet_shared_pairs_count_the_table_noise() {
    for seed in 1..=3 {
        let world = load("bunny", SMALL, 0.05, seed);
        let reference = reference_of(&world);
        let frac = |table_variance: bool| {
            let f = render_with(
                &world,
                TripletSettings {
                    shared_cut: 4,
                    table_variance,
                    ..TripletSettings::default()
                },
            );
            let (o, l) = within_epsilon(&f.film.rgb, &reference.film.rgb, 0.05);
            assert!(l > 100, "seed {seed}: {l} lit pixels");
            o as f64 / l as f64
        };
        let (with, without) = (frac(true), frac(false));
        eprintln!(
            "bunny 20², table of 4 clusters, seed {seed}: {with:.3} within ε = 0.05 with the table term, {without:.3} without"
        );
        assert!(
            with >= 0.90,
            "seed {seed}: {with:.3} within ε with the table's noise counted"
        );
        assert!(
            without < with,
            "seed {seed}: the table term should be what keeps the calibration"
        );
    }
}

/// The default max_cut (100,000) is far above what a 20×20 render needs at ε = 0.02 (measured
/// largest cut: ~2,800 on the bunny), so no pixel stops at it, and every pixel reports
/// converged.
#[test]
fn triplet_at_default_max_cut_has_no_pixel_at_limit() {
    for name in ["bunny", "cornell"] {
        let world = load(name, SMALL, 0.02, 1);
        assert_eq!(world.method.max_cut, 100_000);
        let f = render_with(&world, TripletSettings::default());
        let t = report(&f);
        assert_eq!(t.pixels_at_cut_limit, 0, "{name}");
        assert_eq!(t.pixels_converged, f.film.rgb.len() as u64, "{name}");
        assert!(f.film.converged.iter().all(|c| *c == 1.0), "{name}");
        assert!(t.max_cut < 100_000);
    }
}

/// With max_cut = 8 most lit pixels cannot reach ε = 0.02 with 8 triplets: they stop at the
/// limit, which is reported (docs/design.md §2.4: "reported, never silent") in the stats and as
/// converged = 0 in the film — the same pixels — and no cut exceeds 8.
#[test]
fn triplet_with_max_cut_8_reports_pixels_at_limit() {
    for name in ["bunny", "cornell"] {
        let mut world = load(name, SMALL, 0.02, 1);
        world.method.max_cut = 8;
        let f = render_with(&world, TripletSettings::default());
        let t = report(&f);
        let zeros = f.film.converged.iter().filter(|c| **c == 0.0).count() as u64;
        assert!(t.pixels_at_cut_limit > 0, "{name}: no pixel reported at the cut limit");
        assert_eq!(zeros, t.pixels_at_cut_limit, "{name}: film and stats disagree");
        assert_eq!(t.pixels_converged + t.pixels_at_cut_limit, f.film.rgb.len() as u64);
        let largest = f.film.cut.iter().copied().fold(0.0f32, f32::max);
        assert!(
            largest <= 8.0 && t.max_cut <= 8,
            "{name}: a cut of {largest} > max_cut 8"
        );
        // A pixel at the limit did not meet its test: its reported error exceeds ε (or it
        // would have stopped before), unless it is dark (floor) — check the lit ones.
        let at_limit_small_err = (0..f.film.rgb.len())
            .filter(|&p| f.film.converged[p] == 0.0 && f64::from(f.film.relerr[p]) <= 0.02 * 0.999)
            .count();
        assert!(
            at_limit_small_err * 10 <= zeros as usize,
            "{name}: {at_limit_small_err} of {zeros} pixels at the limit report an error within ε"
        );
    }
}

/// max_cut is a maximum (docs/design.md §2.4: "a maximum cut size per pixel"): no pixel's cut may
/// exceed it, whatever the number of triplets a round pops. At ε = 0.001 the bunny's cuts grow
/// past 100 in rounds that pop several triplets at once.
#[test]
fn triplet_cut_never_exceeds_max_cut() {
    let size = Size {
        width: 12,
        height: 12,
        vpls: 64,
        irradiance: 1024,
        ..SMALL
    };
    let mut world = load("bunny", size, 0.001, 1);
    for max_cut in [100, 300] {
        world.method.max_cut = max_cut;
        let f = render_with(&world, TripletSettings::default());
        let t = report(&f);
        assert!(
            t.pixels_at_cut_limit > 0,
            "max_cut {max_cut}: the limit must be reached"
        );
        let largest = f.film.cut.iter().copied().fold(0.0f32, f32::max);
        assert!(
            largest <= max_cut as f32 && t.max_cut <= u64::from(max_cut),
            "max_cut {max_cut}: largest cut {largest} (stats {})",
            t.max_cut
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Split rules (docs/design.md §2.4).

/// Both rules refine the same unbiased estimator; only the cuts differ. At ε = 0.02 each must
/// converge (no pixel at the cut limit), have ≥ 90% of lit pixels within its own interval
/// (nominally 95%; 0.90 as in the calibration test) and ≥ 90% within ε, and a relMSE ≤ 1e-3:
/// the stopping test bounds luminance to a relative standard error ε/z ≈ 0.0102, a relMSE of
/// ~1e-4, and the colour channels are not bounded separately (measured 0.5–1.2e-4 with the
/// diagonal rule); 1e-3 leaves 10× for them while a lost triplet gives far more.
fn check_split_rules(world: &World) {
    let r = reference_of(world);
    for split in [SplitRule::Diagonal, SplitRule::ChildBound] {
        let f = render_with(
            world,
            TripletSettings {
                split,
                ..TripletSettings::default()
            },
        );
        let t = report(&f);
        let (own, lit) = within_own_interval(&f, &r);
        let (eps, _) = within_epsilon(&f.film.rgb, &r.film.rgb, 0.02);
        let e = rel_mse(&f.film.rgb, &r.film.rgb);
        eprintln!(
            "{split:?}: {own}/{lit} in own interval, {eps}/{lit} within ε, relMSE {e:.3e}, {} rays, mean cut {:.1}",
            t.shadow_rays, t.mean_cut
        );
        assert_eq!(
            t.split,
            if split == SplitRule::Diagonal {
                "diagonal"
            } else {
                "child-bound"
            }
        );
        assert_eq!(t.pixels_at_cut_limit, 0, "{split:?}: pixels at the cut limit");
        assert!(own as f64 >= 0.9 * lit as f64, "{split:?}: {own}/{lit} in own interval");
        assert!(eps as f64 >= 0.9 * lit as f64, "{split:?}: {eps}/{lit} within ε");
        assert!(e <= 1e-3, "{split:?}: relMSE {e:.3e}");
    }
}

/// The bunny without its floor: only translucent triplets (the lamp is an emitter, seen
/// directly; with no diffuse surface there are no indirect VPLs and no diffuse pairs).
#[test]
fn triplet_split_rules_both_converge_to_reference_on_translucent_only_scene() {
    let world = load_edited("bunny", SMALL, 0.02, |t| {
        shapes(t).retain(|s| s.get("material").and_then(Value::as_str) != Some("floor"));
    });
    check_split_rules(&world);
}

/// The same on a scene with diffuse surfaces, where the cut holds diffuse pairs (L, S), which
/// have no irradiance cluster to split: the child-bound rule must skip that choice (at commit
/// 8d10c0b it asked for the children of node `NO_NODE` and panicked, index out of bounds).
#[test]
fn triplet_split_rules_both_converge_to_reference_on_cornell() {
    check_split_rules(&load("cornell", SMALL, 0.02, 1));
}

// ---------------------------------------------------------------------------------------------
// Misuse.

/// `TripletSettings { samples: 0 }` is a misuse the CLI rejects (`--samples 0: must be in
/// [1, 65536]`), but the library takes it. Whatever it does — reject it, or treat it as 1 — it
/// must not return a black image that claims to be converged with zero error.
#[test]
fn triplet_with_zero_samples_is_rejected_or_still_converges() {
    let world = load("bunny", SMALL, 0.02, 1);
    let result = render(
        &world,
        &FrameOptions {
            progress: false,
            validate: true,
            crop: None,
            memory_limit: None,
            triplet: TripletSettings {
                samples: 0,
                ..TripletSettings::default()
            },
            prepared: None,
            halves: false,
        },
    );
    if let Ok(f) = result {
        let r = reference_of(&world);
        let (ok, lit) = within_epsilon(&f.film.rgb, &r.film.rgb, 0.02);
        assert!(
            ok as f64 >= 0.9 * lit as f64,
            "samples = 0 was accepted and only {ok}/{lit} lit pixels are within ε"
        );
    }
}

/// The shared irradiance table serves translucent pixels only: a window with none skips it,
/// and its pixels are what the whole render gives them, bit for bit; a window that holds the
/// bunny builds it. (The bunny fills the middle of the frame, so its top row sees only walls.)
#[test]
fn triplet_window_without_translucent_pixels_skips_the_shared_table() {
    use tricut::tables::film::Window;
    let world = load("bunny", SMALL_SPP4, 0.05, 1);
    let (w, h) = (world.render.width, world.render.height);
    let full = render_with(&world, TripletSettings::default());
    assert!(report(&full).shared.is_some(), "the whole frame builds the table");
    let part = |win: Window| render_window(&world, TripletSettings::default(), Some(win));
    let top = Window {
        x0: 0,
        y0: 0,
        x1: w,
        y1: 1,
    };
    let middle = Window {
        x0: w / 4,
        y0: h / 4,
        x1: 3 * w / 4,
        y1: 3 * h / 4,
    };
    let t = part(top);
    assert!(
        t.stats.counts.shading_translucent > 0,
        "the frame has translucent points, so the window's skip is the window's own"
    );
    assert!(report(&t).shared.is_none(), "a row of walls built the table");
    for p in 0..w {
        let (a, b) = (t.film.rgb[p as usize], full.film.rgb[p as usize]);
        assert!(
            a.map(f64::to_bits) == b.map(f64::to_bits),
            "pixel {p}: {a:?} without the table, {b:?} with it"
        );
    }
    assert!(
        report(&part(middle)).shared.is_some(),
        "the bunny's window skipped the table"
    );
}
