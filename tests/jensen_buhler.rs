//! The `jensen-buhler` baseline (docs/design.md §3) against the exact reference of the same scene,
//! seed and point counts (§1, §6): its exact limit, its error falling with `max_error`, its
//! accuracy at the default `max_error` on the slab and the Cornell box's sphere, thread-count
//! determinism and crop windows (§7, §8), and the `--max-error` flag; then the light-cut
//! irradiance (stage `lightcut`) against the exact gather, its settings and flags.
//!
//! Every render is small (at most 32×32 pixels, 1 spp, 64–128 VPLs, 2048 irradiance points
//! except the shipped slab) and runs through `frame::render` with `validate: true`.

mod common;

use common::{
    TempDir, film_bits, load_shipped, load_text_as, rel_mse, render_windows_merged, render_world, run_tricut,
    scene_text, small_overrides, stderr_of,
};
use tricut::frame::Frame;
use tricut::scene::{JbIrradiance, Method, Overrides, World};
use tricut::stages::jensen_buhler::JensenBuhlerReport;
use tricut::tables::film::Window;

/// A shipped scene at [`small_overrides`] with the jensen-buhler method and `max_error`.
fn load_jb(name: &str, max_error: f64) -> World {
    load_shipped(
        name,
        &Overrides {
            method: Some("jensen-buhler".into()),
            max_error: Some(max_error),
            ..small_overrides()
        },
    )
}

/// [`load_jb`] with E_i from the exact gather (`irradiance = "exact"`): the tests of the
/// hierarchy itself, whose only error is then the hierarchy's.
fn load_jb_exact(name: &str, max_error: f64) -> World {
    let mut w = load_jb(name, max_error);
    w.method.irradiance = JbIrradiance::Exact;
    w
}

/// The exact reference of the very same world.
fn reference_of(world: &World) -> Frame {
    let mut w = world.clone();
    w.method.method = Method::Reference;
    render_world(&w)
}

fn with_max_error(world: &World, max_error: f64) -> World {
    let mut w = world.clone();
    w.method.max_error = max_error;
    w
}

fn report(f: &Frame) -> &JensenBuhlerReport {
    f.stats
        .jensen_buhler
        .as_ref()
        .expect("a jensen-buhler render has a jensen_buhler report")
}

/// Largest `|Î − I| / I` over pixels and channels where the reference is positive.
fn max_rel_err(img: &[[f64; 3]], reference: &[[f64; 3]]) -> f64 {
    img.iter()
        .zip(reference)
        .flat_map(|(a, r)| (0..3).map(move |c| (a[c], r[c])))
        .filter(|(_, r)| *r > 0.0)
        .map(|(a, r)| (a - r).abs() / r)
        .fold(0.0, f64::max)
}

// ---------------------------------------------------------------------------------------------
// The exact limit and convergence.

#[test]
fn jensen_buhler_with_tiny_max_error_equals_reference_to_summation_rounding() {
    for name in ["bunny", "cornell"] {
        // 1e-30: A/d² of any node (areas ~1e-3 units², distances ≤ the scene's ~30 units) is
        // above it, so no representative is used and every point is summed exactly.
        let world = load_jb_exact(name, 1e-30);
        let jb = render_world(&world);
        let r = report(&jb);
        assert_eq!(r.nodes_approximated, 0, "{name}: {r:?}");
        assert!(r.traversals > 0, "{name}: no translucent shading point");
        // One translucent object in both scenes: every traversal sums all its (culled) points.
        let points = jb.stats.counts.irradiance_points as u64;
        assert_eq!(r.points_summed, r.traversals * points, "{name}: {r:?}");
        let reference = reference_of(&world);
        for (p, (a, b)) in jb.film.rgb.iter().zip(&reference.film.rgb).enumerate() {
            for c in 0..3 {
                // The same f32 R_d values times the same f64 A_i E_i, summed in blocks of 16 in
                // tree order instead of table order. All terms are ≥ 0, so
                // reordering changes a sum of n ≤ 2048 terms by at most ~n·2⁻⁵³ ≈ 2.3e-13 of it.
                let tol = 1e-12 * b[c].abs();
                assert!(
                    (a[c] - b[c]).abs() <= tol,
                    "{name}: pixel {p} channel {c}: {} vs {}",
                    a[c],
                    b[c]
                );
            }
        }
    }
}

#[test]
fn jensen_buhler_with_one_irradiance_point_equals_reference_bit_for_bit() {
    // One point: the tree is one leaf whose representative is the point itself (clamped into
    // its zero-size box), so used or opened, the one term is the reference's very product.
    for max_error in [1e-30, 1e6] {
        let world = load_shipped(
            "bunny",
            &Overrides {
                method: Some("jensen-buhler".into()),
                max_error: Some(max_error),
                irradiance_points: Some(1),
                jb_irradiance: Some("exact".into()),
                ..small_overrides()
            },
        );
        let jb = render_world(&world);
        let r = report(&jb);
        assert_eq!((r.tree_nodes, r.nodes_visited), (1, r.traversals), "{r:?}");
        assert_eq!(r.points_summed == 0, max_error > 1.0, "{r:?}");
        assert!(
            film_bits(&jb.film.rgb) == film_bits(&reference_of(&world).film.rgb),
            "max_error {max_error}: images differ"
        );
    }
}

#[test]
fn jensen_buhler_without_translucent_material_equals_reference_bit_for_bit() {
    let text = scene_text("bunny").replace(
        "type = \"translucent\"\npreset = \"marble\"\nmm_per_unit = 4.0",
        "type = \"diffuse\"\nalbedo = [0.8, 0.8, 0.8]",
    );
    assert!(!text.contains("translucent"), "the bunny scene's marble block changed");
    // The exact variant: the light-cut one cuts the diffuse points' lights too (the next test).
    let world = load_text_as(
        &text,
        "bunny",
        &Overrides {
            method: Some("jensen-buhler".into()),
            jb_irradiance: Some("exact".into()),
            ..small_overrides()
        },
    );
    let jb = render_world(&world);
    let r = report(&jb);
    assert_eq!((r.tree_nodes, r.traversals, r.nodes_visited), (0, 0, 0), "{r:?}");
    assert!(jb.film.rgb.iter().any(|p| p[0] > 0.0), "the diffuse bunny is lit");
    assert!(film_bits(&jb.film.rgb) == film_bits(&reference_of(&world).film.rgb));
}

#[test]
fn jensen_buhler_error_shrinks_as_max_error_decreases() {
    // The bunny's own 16,384 irradiance points, so that even 0.008 leaves nodes to approximate.
    let world = load_shipped(
        "bunny",
        &Overrides {
            method: Some("jensen-buhler".into()),
            irradiance_points: None,
            jb_irradiance: Some("exact".into()),
            ..small_overrides()
        },
    );
    let reference = reference_of(&world).film.rgb;
    let mut last: Option<(f64, f64, u64)> = None;
    for max_error in [1.0, 0.2, 0.04, 0.008] {
        let f = render_world(&with_max_error(&world, max_error));
        let e = rel_mse(&f.film.rgb, &reference);
        let terms = report(&f).nodes_approximated + report(&f).points_summed;
        eprintln!("bunny max_error {max_error}: relMSE {e:.3e}, {terms} R_d terms");
        assert!(e.is_finite());
        if let Some((m, prev, prev_terms)) = last {
            // A 5× smaller max_error opens nodes 5× smaller in solid angle; over this range the
            // error falls by orders of magnitude per step (measured: 5.0e-3, 8.7e-5, 5.0e-7, 4.5e-10),
            // far more than any summation order could hide, so a strict decrease is the test.
            assert!(e < prev, "relMSE {e:.3e} at {max_error} not below {prev:.3e} at {m}");
            assert!(terms > prev_terms, "{terms} terms at {max_error}, {prev_terms} at {m}");
        }
        last = Some((max_error, e, terms));
    }
}

#[test]
fn jensen_buhler_at_default_max_error_is_close_to_reference_on_slab_and_sphere() {
    // The shipped slab (32×32, 262,144 points before culling, one directional light) and the
    // Cornell box's marble sphere, at the default max_error 0.05.
    let slab = load_text_as(
        &scene_text("slab"),
        "slab",
        &Overrides {
            method: Some("jensen-buhler".into()),
            jb_irradiance: Some("exact".into()),
            ..Overrides::default()
        },
    );
    assert_eq!(slab.method.max_error, 0.05, "the default of docs/scenes.md");
    // The Cornell box at the small size but its own 16,384 irradiance points (2048 on the
    // sphere are so sparse that the hierarchy approximates only where R_d is negligible).
    let cornell = load_shipped(
        "cornell",
        &Overrides {
            method: Some("jensen-buhler".into()),
            irradiance_points: None,
            jb_irradiance: Some("exact".into()),
            ..small_overrides()
        },
    );
    for (name, world) in [("slab", &slab), ("cornell", &cornell)] {
        let f = render_world(world);
        let reference = reference_of(world).film.rgb;
        let e = rel_mse(&f.film.rgb, &reference);
        let worst = max_rel_err(&f.film.rgb, &reference);
        eprintln!("{name} max_error 0.05: relMSE {e:.3e}, largest relative error {worst:.3e}");
        // Measured (seed 1): slab relMSE 1.1e-6, worst pixel 0.19%; Cornell 3.2e-11, 0.04%. The
        // bounds leave 5–10× room for another seed or point layout, and still catch a wrong
        // integrand: pbrt-v2's 1 − F_dr in place of F_t is 44% low for skim milk (η = 1.3).
        assert!(e <= 1e-5 && worst <= 0.01, "{name}: relMSE {e:.3e}, worst {worst:.3e}");
    }
}

// ---------------------------------------------------------------------------------------------
// Determinism and crop windows.

#[test]
fn jensen_buhler_one_and_two_threads_are_bit_identical() {
    let world = load_jb("bunny", 0.05);
    let run = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        pool.install(|| render_world(&world))
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.stats.threads, 1);
    assert_eq!(two.stats.threads, 2);
    assert!(
        film_bits(&one.film.rgb) == film_bits(&two.film.rgb),
        "images differ between 1 and 2 threads"
    );
    let (a, b) = (report(&one), report(&two));
    assert_eq!(
        (a.nodes_visited, a.nodes_approximated, a.points_summed),
        (b.nodes_visited, b.nodes_approximated, b.points_summed)
    );
}

#[test]
fn jensen_buhler_crop_windows_merged_match_full_render_bit_for_bit() {
    let world = load_jb("bunny", 0.05);
    let full = render_world(&world).film;
    let (w, h) = (world.render.width, world.render.height);
    let windows = [
        Window {
            x0: 0,
            y0: 0,
            x1: w,
            y1: 9,
        },
        Window {
            x0: 0,
            y0: 9,
            x1: 11,
            y1: h,
        },
        Window {
            x0: 11,
            y0: 9,
            x1: w,
            y1: h,
        },
    ];
    let merged = render_windows_merged(&world, &windows, true);
    assert!(full.rgb.iter().any(|p| p[0] > 0.0), "the bunny is lit");
    assert!(
        film_bits(&merged) == film_bits(&full.rgb),
        "merged windows differ from the full render"
    );
}

// ---------------------------------------------------------------------------------------------
// The flag.

#[test]
fn max_error_flag_with_bad_value_is_rejected_naming_flag_and_value() {
    let dir = TempDir::new("jb-max-error");
    let out = dir.join("x.exr");
    for bad in ["0", "-0.5", "inf", "nan"] {
        // `=`: a value with a leading hyphen is taken as the value, not as a flag.
        let flag = format!("--max-error={bad}");
        let o = run_tricut([
            "render",
            common::scene_path("bunny").to_str().unwrap(),
            "-q",
            "-o",
            out.to_str().unwrap(),
            "--method",
            "jensen-buhler",
            &flag,
        ]);
        let err = stderr_of(&o);
        assert!(!o.status.success(), "--max-error {bad} accepted");
        // Case-blind: f64 NaN prints as "NaN".
        assert!(err.contains("--max-error") && err.to_lowercase().contains(bad), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(dir.entries().is_empty(), "no output file: {:?}", dir.entries());
    // A good value is taken and reported.
    let stats = dir.join("s.json");
    let o = run_tricut(
        [
            "render",
            common::scene_path("bunny").to_str().unwrap(),
            "-q",
            "-o",
            out.to_str().unwrap(),
            "--stats",
            stats.to_str().unwrap(),
            "--max-error",
            "0.3",
        ]
        .iter()
        .copied()
        .chain(common::SMALL_ARGS.iter().copied().take(10))
        .chain(["--method", "jensen-buhler"]),
    );
    assert!(o.status.success(), "{}", stderr_of(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(s["method"], "jensen-buhler");
    assert_eq!(s["jensen_buhler"]["max_error"], 0.3);
    assert!(
        s["stages"]
            .as_array()
            .unwrap()
            .iter()
            .any(|r| r["name"] == "jensen_buhler")
    );
}

// ---------------------------------------------------------------------------------------------
// The time-against-error sweep of docs/design.md §3 (a measurement, not run by default).

/// The shipped scene at its own size: the common stages once (the gather of E_i is shared by
/// both methods), then the reference's per-pixel sum and, for each `max_error`, the
/// irradiance tree and the jensen-buhler sum, each timed in the same process. Prints one row
/// per method; asserts only that the error falls with `max_error`.
///
/// `cargo test --release --test jensen_buhler -- --ignored --nocapture sweep`
#[test]
#[ignore = "a measurement on the full shipped scenes (~1 min)"]
fn jensen_buhler_sweep_on_shipped_scenes_error_falls_with_max_error() {
    use std::time::Instant;
    use tricut::stages;
    use tricut::tables::bvh::Bvh;
    use tricut::tables::film::Film;
    use tricut::tables::shading::{ShadingKind, VisiblePoints};

    for name in ["bunny", "cornell"] {
        let world = load_shipped(
            name,
            &Overrides {
                method: Some("jensen-buhler".into()),
                ..Overrides::default()
            },
        );
        let (w, h) = (world.render.width, world.render.height);
        let window = Window::full(w, h);
        let t0 = Instant::now();
        let bvh = Bvh::build(&world.tris, world.diagonal());
        let (vpls, _) = stages::vpls::run(&world, &bvh);
        let shading = stages::shading::run(&world, &bvh, 0, w * h);
        let mut visible = VisiblePoints::default();
        visible.add(&shading);
        let (irr, _) = stages::irradiance::run(&world, &visible, false);
        let setup = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let e = stages::gather::run(&world, &bvh, &vpls, &irr, &|_| {}).e;
        let gather = t0.elapsed().as_secs_f64();
        let translucent = shading.kind.iter().filter(|k| **k == ShadingKind::Translucent).count();
        eprintln!(
            "{name}: {w}x{h} x {} spp, {} VPLs, {} irradiance points, {translucent} translucent shading points; \
             setup {setup:.2} s, gather {gather:.2} s (shared)",
            world.render.spp,
            vpls.len(),
            irr.len()
        );
        // Translucent sums alone: the stages over a copy of the table whose diffuse rows are
        // emitters (no work); the diffuse points' gather, the same in both methods, is timed by
        // the reference stage over a copy whose translucent rows are emitters. Best of 3 runs
        // each (the machine is shared).
        let only = |keep: ShadingKind| {
            let mut t = shading.clone();
            for k in &mut t.kind {
                if *k != keep && matches!(*k, ShadingKind::Translucent | ShadingKind::Diffuse) {
                    *k = ShadingKind::Emitter;
                }
            }
            t
        };
        let (translucent_rows, diffuse_rows) = (only(ShadingKind::Translucent), only(ShadingKind::Diffuse));
        // Runs: 0 the diffuse gather, 1 the reference's translucent sums, 2.. the tree build plus
        // the jensen-buhler sums per max_error. Interleaved, best of 3 rounds each, so that the
        // load of a shared machine falls on all of them alike.
        const MAX_ERRORS: [f64; 3] = [0.2, 0.05, 0.01];
        let worlds: Vec<World> = MAX_ERRORS.iter().map(|&m| with_max_error(&world, m)).collect();
        let mut films = vec![Film::new(w as usize, h as usize); 2 + MAX_ERRORS.len()];
        let mut reports = vec![None; MAX_ERRORS.len()];
        let mut best = vec![f64::INFINITY; 2 + MAX_ERRORS.len()];
        for _round in 0..3 {
            for (k, film) in films.iter_mut().enumerate() {
                let t0 = Instant::now();
                match k {
                    0 | 1 => {
                        let rows = if k == 0 { &diffuse_rows } else { &translucent_rows };
                        stages::reference::run(
                            &world,
                            &bvh,
                            &vpls,
                            &irr,
                            &e,
                            None,
                            false,
                            rows,
                            &window,
                            film,
                            &|_| {},
                        );
                    }
                    _ => {
                        let trees = tricut::tables::tree::build_irradiance_trees(&irr);
                        let (_, r) = stages::jensen_buhler::run(
                            &worlds[k - 2],
                            &bvh,
                            &vpls,
                            &trees,
                            &e,
                            &translucent_rows,
                            &window,
                            film,
                            &|_| {},
                            None,
                        );
                        reports[k - 2] = Some(r);
                    }
                }
                best[k] = best[k].min(t0.elapsed().as_secs_f64());
            }
        }
        let (diffuse, t_ref) = (best[0], best[1]);
        let reference = &films[1].rgb;
        let common = setup + gather + diffuse;
        eprintln!("  diffuse points (shared) {diffuse:.3} s; frame = setup + gather + diffuse + translucent");
        eprintln!("  reference          translucent {t_ref:7.3} s");
        let mut last = f64::INFINITY;
        for (m, &max_error) in MAX_ERRORS.iter().enumerate() {
            let (film, t_jb) = (&films[2 + m].rgb, best[2 + m]);
            let r = reports[m].as_ref().unwrap();
            let err = rel_mse(film, reference);
            eprintln!(
                "  jb max_error {max_error:<5} translucent {t_jb:7.3} s (tree included): {:5.1}x faster, \
                 frame {:.2}x; relMSE {err:.3e}, max rel {:.2e}, {:.0} R_d terms/point ({:.0} exact), \
                 {:.0} nodes visited/point",
                t_ref / t_jb,
                (common + t_ref) / (common + t_jb),
                max_rel_err(film, reference),
                r.mean_terms,
                r.points_summed as f64 / r.traversals as f64,
                r.nodes_visited as f64 / r.traversals as f64
            );
            assert!(
                err < last,
                "{name}: relMSE {err:.3e} at {max_error} not below {last:.3e}"
            );
            last = err;
        }
    }
}

// ---------------------------------------------------------------------------------------------
// E_i from per-point light cuts (stage `lightcut`) against the exact gather (stage `gather`).

mod lightcut {
    use super::*;
    use common::lum;
    use tricut::stages;
    use tricut::stages::lightcut::{LightcutReport, LightcutSettings};
    use tricut::tables::bvh::Bvh;
    use tricut::tables::irradiance::IrradianceTable;
    use tricut::tables::shading::VisiblePoints;
    use tricut::tables::tree::build_light_trees;
    use tricut::tables::vpl::{VplKind, VplTable};

    /// The frame's inputs of the irradiance stages: BVH, VPLs, irradiance points.
    pub struct Inputs {
        pub world: World,
        pub bvh: Bvh,
        pub vpls: VplTable,
        pub irr: IrradianceTable,
    }

    pub fn inputs(world: World) -> Inputs {
        let bvh = Bvh::build(&world.tris, world.diagonal());
        let (vpls, _) = stages::vpls::run(&world, &bvh);
        let (w, h) = (world.render.width, world.render.height);
        let shading = stages::shading::run(&world, &bvh, 0, w * h);
        let mut visible = VisiblePoints::default();
        visible.add(&shading);
        let (irr, _) = stages::irradiance::run(&world, &visible, false);
        Inputs { world, bvh, vpls, irr }
    }

    impl Inputs {
        pub fn exact(&self) -> (Vec<[f64; 3]>, u64) {
            let g = stages::gather::run(&self.world, &self.bvh, &self.vpls, &self.irr, &|_| {});
            (g.e, g.rays)
        }

        pub fn cut(&self, error: f64, max_cut: u32) -> (Vec<[f64; 3]>, u64, LightcutReport) {
            let lights = build_light_trees(&self.vpls);
            lights.validate().unwrap();
            let settings = LightcutSettings { error, max_cut };
            stages::lightcut::run(&self.world, &self.bvh, &lights, &self.irr, &settings, &|_| {})
        }
    }

    /// A shipped scene at the small size with `vpls` VPLs; `bunny+points` is the bunny with
    /// 24 more point lights of distinct colours on a ring above it (each point light is one
    /// VPL, so this is the scene with a point-light tree of some depth).
    pub fn scene(name: &str, vpls: u32) -> Inputs {
        let ov = Overrides {
            method: Some("jensen-buhler".into()),
            vpls: Some(vpls),
            ..small_overrides()
        };
        if name == "bunny+points" {
            let mut text = scene_text("bunny");
            for k in 0..24 {
                let a = k as f64 * std::f64::consts::TAU / 24.0;
                let (x, z, y) = (12.0 * a.cos(), 12.0 * a.sin(), 6.0 + (k % 4) as f64 * 3.0);
                let c = [1.0 + (k % 3) as f64, 1.0 + (k % 5) as f64 * 0.5, 2.0];
                text += &format!(
                    "\n[[lights]]\ntype = \"point\"\nposition = [{x}, {y}, {z}]\nintensity = [{}, {}, {}]\n",
                    c[0] * 10.0,
                    c[1] * 10.0,
                    c[2] * 10.0
                );
            }
            return inputs(load_text_as(&text, "bunny", &ov));
        }
        inputs(load_shipped(name, &ov))
    }

    /// Asserts every point's E_i equals the exact gather's up to the reordering of the f64 sum
    /// of its ≤ n nonnegative terms (each term the same product in both stages): at most
    /// n·2⁻⁵³ of the sum, doubled for the rounding of the two sums themselves.
    pub fn assert_equal_to_rounding(what: &str, a: &[[f64; 3]], b: &[[f64; 3]], n: usize) {
        assert_eq!(a.len(), b.len());
        let tol = 2.0 * n as f64 * f64::EPSILON / 2.0;
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            for c in 0..3 {
                assert!(
                    (x[c] - y[c]).abs() <= tol * y[c],
                    "{what}: point {i} channel {c}: {} vs exact {}",
                    x[c],
                    y[c]
                );
            }
        }
    }

    /// Relative luminance errors `|lum(a) − lum(b)| / lum(b)` over points lit in `b`.
    pub fn rel_errors(a: &[[f64; 3]], b: &[[f64; 3]]) -> Vec<f64> {
        a.iter()
            .zip(b)
            .filter(|(_, y)| lum(**y) > 0.0)
            .map(|(x, y)| (lum(*x) - lum(*y)).abs() / lum(*y))
            .collect()
    }

    /// The scenes of the light-cut tests and what they cover: surface and one point VPL (the
    /// bunny's area and point lights), 25 point VPLs (bunny+points), surface only (Cornell),
    /// a spot VPL (spheres), and directional VPLs from a sun and an environment map plus
    /// surface ones (room).
    pub const SCENES: [&str; 5] = [
        "bunny",
        "bunny+points",
        "cornell",
        "bench/spheres-ketchup-skin-spot",
        "bench/room-skin-sun-env",
    ];

    /// Every VPL kind appears in some scene of [`SCENES`] at `vpls` VPLs.
    pub fn assert_kinds_covered(seen: [usize; 3]) {
        for kind in VplKind::ALL {
            assert!(seen[kind as usize] >= 20, "too few {} VPLs: {seen:?}", kind.name());
        }
    }
}

#[test]
fn lightcut_irradiance_is_within_its_error_of_exact_gather_on_almost_all_points() {
    // Walter's criterion stops when every cluster's bound — hence its error — is at most
    // ε = 2% of the point's total, so a cut of m clusters has a worst case of m·ε; the errors
    // of different clusters are far below their bounds and of both signs, and in practice the
    // total lands near ε. Measured at 1024 VPLs (seed 1), fraction of lit points within ε /
    // within 2ε / worst: bunny 90% / 99.3% / 2.9ε, bunny+points 94% / 99.95% / 2.2ε,
    // Cornell 88% / 99.4% / 2.2ε, spheres
    // 95% / 100% / 2.0ε, room (sun and sky) 72% / 97.2% / 3.2ε. Asserted with some room:
    // ≥ 65% within ε, ≥ 95% within 2ε, all within 5ε.
    let eps = 0.02;
    let mut seen = [0usize; 3];
    for name in lightcut::SCENES {
        let s = lightcut::scene(name, 1024);
        let k = s.vpls.count_by_kind();
        (0..3).for_each(|i| seen[i] += k[i]);
        let (ex, ex_rays) = s.exact();
        let (lc, lc_rays, rep) = s.cut(eps, 1000);
        let e = lightcut::rel_errors(&lc, &ex);
        assert!(e.len() > 50, "{name}: only {} lit points", e.len());
        let within = |f: f64| e.iter().filter(|x| **x <= f * eps).count() as f64 / e.len() as f64;
        let worst = e.iter().copied().fold(0.0, f64::max);
        eprintln!(
            "{name}: VPLs by kind {k:?}, {} lit points: within ε {:.4}, 2ε {:.4}, worst {:.2}ε; rays {lc_rays} vs exact {ex_rays}; {rep:?}",
            e.len(),
            within(1.0),
            within(2.0),
            worst / eps
        );
        assert_eq!(rep.points_at_max_cut, 0, "{name}: {rep:?}");
        assert!(
            within(1.0) >= 0.65 && within(2.0) >= 0.95 && worst <= 5.0 * eps,
            "{name}"
        );
        // A traced representative stays the representative of one cluster of the final cut
        // (its G > 0 keeps every node above it in the cut), so rays ≤ Σ cut sizes (the mean
        // times the count, to its f64 rounding); and the point of the cut is to trace fewer.
        assert_eq!(rep.shadow_rays, lc_rays);
        assert!(lc_rays < ex_rays, "{name}: {lc_rays} rays, exact gather {ex_rays}");
        assert!(
            lc_rays as f64 <= rep.mean_cut * lc.len() as f64 * (1.0 + 1e-12),
            "{name}: {rep:?}"
        );
    }
    lightcut::assert_kinds_covered(seen);
}

#[test]
fn lightcut_with_zero_or_tiny_error_equals_exact_gather() {
    let mut seen = [0usize; 3];
    for name in lightcut::SCENES {
        let s = lightcut::scene(name, 256);
        let k = s.vpls.count_by_kind();
        (0..3).for_each(|i| seen[i] += k[i]);
        let n = s.vpls.len();
        let (ex, ex_rays) = s.exact();
        // ε = 0: every cluster with a nonzero bound is split down to its leaves, and a VPL with
        // G F_t > 0 has a nonzero bound, so the cut ends on exactly the VPLs the gather traces:
        // the same rays, the same terms, another summation order.
        let (lc, rays, rep) = s.cut(0.0, n as u32);
        assert_eq!(rays, ex_rays, "{name}: {rep:?}");
        assert_eq!(rep.points_at_max_cut, 0, "{name}: {rep:?}");
        lightcut::assert_equal_to_rounding(name, &lc, &ex, n);
        // ε = 1e-6: clusters left unsplit have bounds ≤ 1e-6 of the total each, at most n of
        // them: |lum(Ê) − lum(E)| ≤ n·1e-6·lum(Ê), plus the summation rounding above.
        let (lc, _, _) = s.cut(1e-6, n as u32);
        for (i, (a, b)) in lc.iter().zip(&ex).enumerate() {
            let (a, b) = (common::lum(*a), common::lum(*b));
            let tol = n as f64 * 1e-6 * a + 2.0 * n as f64 * f64::EPSILON * b;
            assert!((a - b).abs() <= tol, "{name}: point {i}: {a} vs exact {b}");
        }
    }
    lightcut::assert_kinds_covered(seen);
}

#[test]
fn lightcut_one_and_two_threads_are_bit_identical() {
    let s = lightcut::scene("bunny", 1024);
    let run = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        pool.install(|| s.cut(0.02, 1000))
    };
    let (one, two) = (run(1), run(2));
    assert!(
        film_bits(&one.0) == film_bits(&two.0),
        "E_i differs between 1 and 2 threads"
    );
    assert_eq!((one.1, &one.2), (two.1, &two.2));
}

#[test]
fn lightcut_with_one_vpl_equals_exact_gather_bit_for_bit() {
    // One VPL: the root is a leaf, exact, and its one term is the gather's very product. The
    // bunny's one VPL is a surface or point VPL; the slab's is its sun, a directional one.
    for name in ["bunny", "slab"] {
        let s = lightcut::scene(name, 1);
        assert_eq!(s.vpls.len(), 1, "{name}");
        let (ex, ex_rays) = s.exact();
        let (lc, rays, rep) = s.cut(0.02, 1000);
        assert!(film_bits(&lc) == film_bits(&ex), "{name}: E_i differs");
        assert_eq!(rays, ex_rays, "{name}");
        assert!(rep.largest_cut <= 1 && rep.mean_cut <= 1.0, "{name}: {rep:?}");
        assert!(ex.iter().any(|e| e[0] > 0.0), "{name}: the one VPL lights some point");
    }
}

#[test]
fn lightcut_at_small_max_cut_stops_there_and_reports_the_points() {
    let s = lightcut::scene("bunny", 1024);
    let (_, _, rep) = s.cut(0.02, 8);
    // At 2% the bunny's cuts average ~127 clusters (see the test above): 8 is reached almost
    // everywhere, and refinement never passes it (a split adds one cluster).
    assert!(rep.points_at_max_cut > rep.points / 2, "{rep:?}");
    assert!(rep.largest_cut <= 8 && rep.mean_cut <= 8.0, "{rep:?}");
}

#[test]
fn jensen_buhler_lightcut_without_translucent_material_cuts_only_the_diffuse_points() {
    let text = scene_text("bunny").replace(
        "type = \"translucent\"\npreset = \"marble\"\nmm_per_unit = 4.0",
        "type = \"diffuse\"\nalbedo = [0.8, 0.8, 0.8]",
    );
    assert!(!text.contains("translucent"), "the bunny scene's marble block changed");
    let world = load_text_as(
        &text,
        "bunny",
        &Overrides {
            method: Some("jensen-buhler".into()),
            ..small_overrides()
        },
    );
    assert_eq!(world.method.irradiance, JbIrradiance::Lightcut, "the default");
    let jb = render_world(&world);
    let lc = report(&jb)
        .lightcut
        .as_ref()
        .expect("light-cut irradiance reports its cuts");
    assert_eq!((lc.points, lc.shadow_rays, lc.points_at_max_cut), (0, 0, 0), "{lc:?}");
    // The diffuse points take light cuts instead of the exact gather: fewer rays, and each
    // pixel within the cuts' error of the reference.
    let reference = reference_of(&world);
    assert!(
        jb.stats.counts.shadow_rays < reference.stats.counts.shadow_rays,
        "{} vs {} rays",
        jb.stats.counts.shadow_rays,
        reference.stats.counts.shadow_rays
    );
    let lum = |p: &[f64; 3]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
    let peak = reference.film.rgb.iter().map(lum).fold(0.0, f64::max);
    let errs: Vec<f64> = jb
        .film
        .rgb
        .iter()
        .zip(&reference.film.rgb)
        .filter(|(_, r)| lum(r) > 1e-2 * peak)
        .map(|(a, r)| (lum(a) / lum(r) - 1.0).abs())
        .collect();
    let within = errs.iter().filter(|e| **e <= 0.02).count() as f64 / errs.len() as f64;
    let worst = errs.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "diffuse light cuts: {} lit pixels, {:.1}% within 2%, worst {:.2}%",
        errs.len(),
        100.0 * within,
        100.0 * worst
    );
    // Walter's criterion stops each point's cut when every cluster's bound is within 2% of
    // its total, so a pixel is off by about that at most. Measured: 100% of the 333 lit pixels
    // within 2%, worst 1.72% (64 VPLs); 95% and 5% leave room for other VPL sets.
    assert!(
        within >= 0.95 && worst <= 0.05,
        "{:.1}% within 2%, worst {:.2}%",
        100.0 * within,
        100.0 * worst
    );
}

#[test]
fn jensen_buhler_irradiance_key_and_flags_are_read_and_checked() {
    use tricut::scene::load_scene_str;
    let path = common::scene_path("bunny");
    let text = scene_text("bunny");
    let with = |extra: &str| text.replacen("[method]\n", &format!("[method]\n{extra}\n"), 1);
    assert_ne!(with("x"), text, "the bunny scene has a [method] table");
    let w = load_scene_str(&text, &path, &Overrides::default()).unwrap();
    assert_eq!(
        (w.method.irradiance, w.method.lightcut_error),
        (JbIrradiance::Lightcut, 0.02)
    );
    let w = load_scene_str(
        &with("irradiance = \"exact\"\nlightcut_error = 0.1"),
        &path,
        &Overrides::default(),
    )
    .unwrap();
    assert_eq!(
        (w.method.irradiance, w.method.lightcut_error),
        (JbIrradiance::Exact, 0.1)
    );
    for (extra, key, value) in [
        ("irradiance = \"approximate\"", "method.irradiance", "approximate"),
        ("lightcut_error = 0", "method.lightcut_error", "0"),
        ("lightcut_error = 1.0", "method.lightcut_error", "1"),
    ] {
        let e = load_scene_str(&with(extra), &path, &Overrides::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains(key) && e.contains(value), "{extra}: {e}");
    }
    // The flags, through the binary: a bad value names the flag and writes nothing.
    let dir = TempDir::new("jb-irradiance");
    let out = dir.join("x.exr");
    let scene = path.to_str().unwrap();
    for (flag, bad) in [("--jb-irradiance", "fast"), ("--lightcut-error", "-0.1")] {
        let arg = format!("{flag}={bad}");
        let o = run_tricut(["render", scene, "-q", "-o", out.to_str().unwrap(), &arg]);
        let err = stderr_of(&o);
        // Exit 2: a command line that cannot be done (docs/errors.md).
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(flag) && err.contains(bad), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(dir.entries().is_empty(), "no output file: {:?}", dir.entries());
    // Good values: the light-cut figures in the jensen_buhler block, or the exact gather.
    for (variant, stage) in [("lightcut", "lightcut"), ("exact", "gather")] {
        let stats = dir.join(&format!("{variant}.json"));
        let o = run_tricut(
            [
                "render",
                scene,
                "-q",
                "-o",
                out.to_str().unwrap(),
                "--stats",
                stats.to_str().unwrap(),
            ]
            .iter()
            .copied()
            .chain(common::SMALL_ARGS.iter().copied().take(10))
            .chain([
                "--method",
                "jensen-buhler",
                "--jb-irradiance",
                variant,
                "--lightcut-error",
                "0.05",
            ]),
        );
        assert!(o.status.success(), "{}", stderr_of(&o));
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let lc = &s["jensen_buhler"]["lightcut"];
        if variant == "lightcut" {
            assert_eq!(lc["error"], 0.05);
            assert!(lc["mean_cut"].as_f64().unwrap() >= 1.0, "{lc}");
            assert!(lc["shadow_rays"].as_u64().unwrap() > 0, "{lc}");
            assert_eq!(lc["points_at_max_cut"], 0, "{lc}");
        } else {
            assert!(lc.is_null(), "{lc}");
        }
        let names: Vec<&str> = s["stages"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["name"].as_str().unwrap())
            .collect();
        assert!(names.contains(&stage), "{variant}: {names:?}");
    }
}
