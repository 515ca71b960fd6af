//! The exact reference (docs/design.md §1) against closed forms, and the invariances docs/design.md §4,
//! §7 and §8 promise: thread-count and translation invariance, crop windows, no NaN/Inf.

mod common;

use std::f64::consts::PI;

use common::{
    SHIPPED_SCENES, TempDir, film_bits, load_shipped, load_text_as, rel_diff, render_windows_merged, render_world,
    run_tricut, scene_text, small_overrides, stderr_of,
};
use toml::{Table, Value};
use tricut::frame::{FrameOptions, render};
use tricut::physics::{Dipole, find_preset, fresnel_transmittance_f64};
use tricut::scene::{Overrides, World};
use tricut::tables::bvh::Bvh;
use tricut::tables::film::Window;
use tricut::tables::shading::{ShadingKind, ShadingTable};

// ---------------------------------------------------------------------------------------------
// Scene editing helpers (TOML tables, so the tests follow the shipped scenes if they change).

fn parse(text: &str) -> Table {
    text.parse::<Table>().expect("scene is TOML")
}

fn table<'a>(t: &'a mut Table, key: &str) -> &'a mut Table {
    t.entry(key)
        .or_insert_with(|| Value::Table(Table::new()))
        .as_table_mut()
        .unwrap_or_else(|| panic!("{key} is not a table"))
}

fn array<'a>(t: &'a mut Table, key: &str) -> &'a mut Vec<Value> {
    t.get_mut(key)
        .and_then(Value::as_array_mut)
        .unwrap_or_else(|| panic!("{key} is not an array"))
}

fn vec3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("vector");
    assert_eq!(a.len(), 3);
    std::array::from_fn(|i| a[i].as_float().or_else(|| a[i].as_integer().map(|x| x as f64)).unwrap())
}

fn value3(v: [f64; 3]) -> Value {
    Value::Array(v.iter().map(|x| Value::Float(*x)).collect())
}

fn shifted(v: &Value, by: f64) -> Value {
    value3(vec3(v).map(|x| x + by))
}

// ---------------------------------------------------------------------------------------------
// Slab: the dipole's closed form at the centre of a wide slab.

/// `R_d_total` of docs/design.md §1, computed here from the coefficients (not by the crate), so the
/// test also checks `Dipole::total_reflectance`.
fn rd_total_closed_form(sigma_s_prime: [f64; 3], sigma_a: [f64; 3], eta: f64) -> [f64; 3] {
    let f_dr = -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta;
    let a = (1.0 + f_dr) / (1.0 - f_dr);
    std::array::from_fn(|c| {
        let alpha = sigma_s_prime[c] / (sigma_s_prime[c] + sigma_a[c]);
        let s = (3.0 * (1.0 - alpha)).sqrt();
        0.5 * alpha * (1.0 + (-(4.0 / 3.0) * a * s).exp()) * (-s).exp()
    })
}

/// scenes/slab.toml made dense: one 1×1 pixel with a 0.05° field of view at the slab's centre,
/// the box narrowed to half-width `half` and 10 mm depth, `points` irradiance points.
fn dense_slab(preset: &str, half: f64, points: u32) -> String {
    let mut t = parse(&scene_text("slab"));
    let r = table(&mut t, "render");
    r.insert("width".into(), Value::Integer(1));
    r.insert("height".into(), Value::Integer(1));
    r.insert("spp".into(), Value::Integer(1));
    table(&mut t, "camera").insert("fov".into(), Value::Float(0.05));
    // A spacing far below what the count allows, so the count (a cap) sets the points.
    table(&mut t, "irradiance").insert("count".into(), Value::Integer(i64::from(points)));
    table(&mut t, "irradiance").insert("spacing".into(), Value::Float(1e-4));
    let m = array(&mut t, "materials")[0].as_table_mut().unwrap();
    m.insert("preset".into(), Value::String(preset.into()));
    assert_eq!(
        m.get("mm_per_unit").and_then(Value::as_float),
        Some(1.0),
        "slab is in mm"
    );
    let s = array(&mut t, "shapes")[0].as_table_mut().unwrap();
    let b = s.get_mut("box").and_then(Value::as_table_mut).expect("slab is a box");
    b.insert("min".into(), value3([-half, -10.0, -half]));
    b.insert("max".into(), value3([half, 0.0, half]));
    toml::to_string(&t).unwrap()
}

/// One slab render: the centre pixel and the relative culling tail per channel.
fn slab_pixel(text: &str, seed: u64) -> ([f64; 3], [f64; 3]) {
    let ov = Overrides {
        seed: Some(seed),
        ..Overrides::default()
    };
    let world = load_text_as(text, "slab", &ov);
    let frame = render(&world, &FrameOptions::default()).expect("render");
    let obj = &frame.stats.irradiance.objects[0];
    let tail = std::array::from_fn(|c| obj.tail[c] / obj.total_reflectance[c]);
    (frame.film.rgb[0], tail)
}

/// The check of docs/design.md §1 and scenes/slab.toml for one material.
fn check_slab(preset_name: &str) {
    let preset = find_preset(preset_name).expect("preset");
    let eta = preset.eta;
    let dipole = Dipole::from_preset(preset, 1.0).unwrap();
    let radius = dipole.tail_radius(1e-3);
    // The box must cover the disc of radius R around the shading point: beyond it the missing
    // surface is bounded by the culling tail (tail(half) < tail(R)). The shading point is within
    // 0.03 mm of the centre (the pixel footprint at 60 mm and 0.05°); a margin of 4 mm, rounded
    // up to a whole mm, leaves room for that: 81 mm for skim milk (R = 76.01 mm), 39 mm for
    // marble (R = 34.43 mm).
    let half = (radius + 4.0).ceil();
    // 4,000,000 points: on skim milk's 162 mm box the top face's spacing is 0.12 mm, a quarter
    // of the blue channel's z_r = 0.52 mm, the shortest length of either profile (marble's
    // smaller box gets 0.06 mm against its z_r = 0.33 mm). Measured: seed 1 within 0.1% of the
    // closed form in every channel of both materials, seeds 1-4 within 0.35% (skim milk, blue).
    let text = dense_slab(preset_name, half, 4_000_000);

    let ft = 1.0 - ((eta - 1.0) / (eta + 1.0)).powi(2);
    assert!((fresnel_transmittance_f64(eta, 1.0) - ft).abs() < 1e-15);
    let rd_total = rd_total_closed_form(preset.sigma_s_prime, preset.sigma_a, eta);
    for (crate_value, ours) in dipole.total_reflectance().iter().zip(rd_total) {
        // The same closed form evaluated in a different order: rounding only.
        assert!(rel_diff(*crate_value, ours) < 1e-12);
    }
    // E = 1 at normal incidence; F_t in at the irradiance points, F_t out toward the camera.
    let want: [f64; 3] = std::array::from_fn(|c| ft * ft * rd_total[c] / PI);

    const SEEDS: [u64; 4] = [1, 2, 3, 4];
    let runs: Vec<([f64; 3], [f64; 3])> = SEEDS.iter().map(|&s| slab_pixel(&text, s)).collect();
    let tail = runs[0].1;
    for c in 0..3 {
        // The radius comes from the same closed form, so the recorded tail is ≤ 1e-3 of the total.
        assert!(tail[c] <= 1e-3 * (1.0 + 1e-9), "{preset_name}: tail {tail:?}");
    }
    // σ of one render's relative error, per channel, from the spread over the seeds (the seed
    // moves the lattice shifts, the per-triangle counts and the pixel jitter). With 4 samples the
    // sample deviation s has 3 degrees of freedom; the one-sided 95% upper bound on σ is
    // s·sqrt(3/χ²₃(0.05)) = s·sqrt(3/0.352) = 2.92 s.
    let n = SEEDS.len() as f64;
    for c in 0..3 {
        let errs: Vec<f64> = runs.iter().map(|(p, _)| p[c] / want[c] - 1.0).collect();
        let mean = errs.iter().sum::<f64>() / n;
        let s = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let sigma = 2.92 * s;
        // The expectation lies in [want·(1 − tail), want]: the culled surface and what lies
        // beyond the box are at most the tail. The f32 R_d kernel agrees with f64 to ~1e-5
        // relative (src/physics/dipole.rs), and F_t, the areas and positions are f32: 2e-5
        // covers all of them. Then 3σ around that.
        let tol = 3.0 * sigma + tail[c] + 2e-5;
        eprintln!(
            "{preset_name} channel {c}: R = {radius:.2} mm, box half-width {half} mm, want {:.6e}, \
             errors {:?}, s = {s:.1e}, tolerance {tol:.2e}",
            want[c],
            errs.iter().map(|e| format!("{e:.2e}")).collect::<Vec<_>>()
        );
        for (seed, e) in SEEDS.iter().zip(&errs) {
            assert!(
                e.abs() <= tol,
                "{preset_name} seed {seed} channel {c}: relative error {e:.3e} > {tol:.3e}"
            );
            assert!(e.abs() <= 0.01, "{preset_name} seed {seed} channel {c}: {e:.3e} > 1%");
        }
        // The mean of the 4 seeds has σ/2: a bias (e.g. a missing factor near 1) shows here first.
        let tol_mean = 3.0 * sigma / n.sqrt() + tail[c] + 2e-5;
        assert!(
            mean.abs() <= tol_mean,
            "{preset_name} channel {c}: mean relative error {mean:.3e} > {tol_mean:.3e}"
        );
    }
}

#[test]
fn slab_skim_milk_centre_pixel_matches_dipole_closed_form() {
    check_slab("skimmilk");
}

#[test]
fn slab_marble_centre_pixel_matches_dipole_closed_form() {
    check_slab("marble");
}

#[test]
fn slab_shipped_at_own_settings_every_pixel_within_one_percent_of_closed_form() {
    // scenes/slab.toml exactly as shipped: spacing 1 × blue's z_r, no override. Every
    // pixel sees the slab's top within 5 mm of its centre, 95 mm from its edges (more than the
    // red tail radius, 76 mm), so each one must show the closed form.
    let world = load_shipped("slab", &Overrides::default());
    let spacing = tricut::stages::irradiance::spacing_report(&world);
    assert_eq!(spacing.len(), 1);
    let worst_ratio = spacing[0].spacing_over_z_r.iter().copied().fold(0.0, f64::max);
    // The goal of the placement: at least z_r (1e-6: the spacing is sqrt(A/⌈A/z_r²⌉)).
    assert!(worst_ratio >= 1.0 - 1e-6 && !spacing[0].capped, "{spacing:?}");
    let preset = find_preset("skimmilk").unwrap();
    let ft = fresnel_transmittance_f64(preset.eta, 1.0);
    let rd_total = rd_total_closed_form(preset.sigma_s_prime, preset.sigma_a, preset.eta);
    let want: [f64; 3] = std::array::from_fn(|c| ft * ft * rd_total[c] / PI);
    let frame = render_world(&world);
    assert_eq!(frame.stats.method, "reference");
    let mut worst = [0.0f64; 3];
    for p in &frame.film.rgb {
        for c in 0..3 {
            worst[c] = worst[c].max((p[c] / want[c] - 1.0).abs());
        }
    }
    eprintln!("shipped slab: worst relative error per channel over 1024 pixels {worst:?}");
    // 1%: the issue's goal. Budget: the culling tail (≤ 0.1%, culled surface and beyond the
    // box), f32 kernels (2e-5) and the discretisation at 1 z_r (measured: 0.24% in blue at the
    // worst of the 1024 pixels, seed 1, with the row placement of src/stages/placement.rs; the
    // square lattice mapped onto the quad's two triangles gave up to 3.6%).
    for (c, w) in worst.iter().enumerate() {
        assert!(*w <= 0.01, "channel {c}: worst pixel {:.3}% off", 100.0 * w);
    }
}

// ---------------------------------------------------------------------------------------------
// Determinism and invariances.

#[test]
fn bunny_reference_one_and_two_threads_are_bit_identical() {
    let ov = Overrides {
        width: Some(32),
        height: Some(32),
        spp: Some(2),
        ..small_overrides()
    };
    let world = load_shipped("bunny", &ov);
    let with = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        pool.install(|| {
            assert_eq!(rayon::current_num_threads(), n);
            render_world(&world)
        })
    };
    let (one, two) = (with(1), with(2));
    assert_eq!(one.stats.method, "reference");
    assert_eq!(one.stats.threads, 1);
    assert_eq!(two.stats.threads, 2);
    assert!(one.film.rgb.iter().any(|p| p[0] > 0.0), "black image tests nothing");
    assert_eq!(film_bits(&one.film.rgb), film_bits(&two.film.rgb));
    assert_eq!(one.film, two.film);
    assert_eq!(one.stats.counts.shadow_rays, two.stats.counts.shadow_rays);
}

#[test]
fn bunny_own_method_one_and_two_threads_are_bit_identical() {
    // docs/design.md §4 and §7 hold for every method, not only the reference: the scene's own method
    // (triplet) with the small overrides, through the binary with RAYON_NUM_THREADS, comparing
    // the EXR's pixels bit for bit (beauty and the relerr / cut / converged layers). Not the
    // file's bytes: its header records the thread count and the render time.
    let dir = TempDir::new("threads-own");
    let exr = |n: &str| {
        let path = dir.join(&format!("t{n}.exr"));
        let mut args: Vec<std::ffi::OsString> = vec![
            "render".into(),
            common::scene_path("bunny").into(),
            "-q".into(),
            "-o".into(),
            path.clone().into(),
        ];
        args.extend(common::SMALL_ARGS[..10].iter().map(Into::into));
        let out = common::run_tricut_env(&args, &[("RAYON_NUM_THREADS", n)]);
        assert!(out.status.success(), "{}", stderr_of(&out));
        let image = tricut::output::exr::read_exr(&path).unwrap();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
        let mut layers = vec![("rgb".to_string(), bits(image.rgb.as_flattened()))];
        layers.extend(image.channels.iter().map(|(n, v)| (n.clone(), bits(v))));
        assert_eq!(layers.len(), 4, "beauty and three layers");
        layers
    };
    assert!(
        common::SMALL_ARGS[10] == "--method",
        "the slice leaves the scene's method in place"
    );
    let (one, two) = (exr("1"), exr("2"));
    assert!(one == two, "EXR pixels differ between 1 and 2 threads");
}

#[test]
fn scene_without_translucent_material_creates_no_irradiance_points() {
    // cornell with its marble sphere made diffuse: the only translucent material is gone.
    let mut t = parse(&scene_text("cornell"));
    for m in array(&mut t, "materials") {
        let m = m.as_table_mut().unwrap();
        if m.get("type").and_then(Value::as_str) == Some("translucent") {
            m.retain(|k, _| k == "name");
            m.insert("type".into(), Value::String("diffuse".into()));
        }
    }
    let dir = TempDir::new("no-translucent");
    let scene = dir.write("cornell-diffuse.toml", &toml::to_string(&t).unwrap());
    let stats_path = dir.join("stats.json");
    let mut args: Vec<std::ffi::OsString> = vec![
        "render".into(),
        scene.into(),
        "-q".into(),
        "-o".into(),
        dir.join("out.exr").into(),
        "--stats".into(),
        stats_path.clone().into(),
    ];
    args.extend(common::SMALL_ARGS.iter().map(Into::into));
    let out = run_tricut(&args);
    assert!(out.status.success(), "{}", stderr_of(&out));
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats_path).unwrap()).unwrap();
    let counts = &stats["counts"];
    assert_eq!(counts["irradiance_points"], 0, "{counts}");
    assert_eq!(counts["irradiance_points_generated"], 0, "{counts}");
    assert_eq!(counts["shading_translucent"], 0, "{counts}");
    // The sphere is still there, as a diffuse surface.
    assert!(counts["shading_diffuse"].as_u64().unwrap() > 0, "{counts}");
}

#[test]
fn translucent_object_out_of_view_generates_no_irradiance_points() {
    // docs/design.md §2.6: points are generated only on translucent objects the camera sees. A marble
    // sphere behind the camera, a diffuse floor in view.
    let text = r#"[render]
width = 8
height = 8
spp = 1
[camera]
eye = [0.0, 1.0, 4.0]
target = [0.0, 0.5, 0.0]
[vpls]
count = 8
bounces = 0
[irradiance]
count = 512
[method]
name = "reference"
[[materials]]
name = "marble"
type = "translucent"
preset = "marble"
[[materials]]
name = "floor"
type = "diffuse"
[[shapes]]
sphere = { center = [0.0, 0.5, 8.0], radius = 0.5 }
material = "marble"
[[shapes]]
quad = { center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [4.0, 4.0] }
material = "floor"
[[lights]]
type = "point"
position = [0.0, 3.0, 1.0]
"#;
    let world = tricut::scene::load_scene_str(text, std::path::Path::new("away.toml"), &Overrides::default()).unwrap();
    assert!(world.has_translucent());
    let frame = render_world(&world);
    let counts = &frame.stats.counts;
    assert_eq!(counts.shading_translucent, 0);
    assert!(counts.shading_diffuse > 0);
    assert_eq!((counts.irradiance_points_generated, counts.irradiance_points), (0, 0));
    assert!(frame.film.rgb.iter().any(|p| p[0] > 0.0), "the floor is lit");
}

/// Every position of a scene moved by `by` on all three axes.
fn translate_scene(text: &str, by: f64) -> String {
    let mut t = parse(text);
    let cam = table(&mut t, "camera");
    for key in ["eye", "target"] {
        let v = shifted(&cam[key], by);
        cam.insert(key.into(), v);
    }
    for s in array(&mut t, "shapes") {
        let s = s.as_table_mut().unwrap();
        let mut moved = false;
        for (geom, keys) in [
            ("quad", &["center"][..]),
            ("sphere", &["center"]),
            ("box", &["min", "max"]),
        ] {
            if let Some(g) = s.get_mut(geom).and_then(Value::as_table_mut) {
                for key in keys {
                    let v = shifted(&g[*key], by);
                    g.insert((*key).into(), v);
                }
                moved = true;
            }
        }
        if !moved {
            // A mesh: through its transform.
            let v = s.get("translate").map_or(value3([by; 3]), |v| shifted(v, by));
            s.insert("translate".into(), v);
        }
    }
    if let Some(lights) = t.get_mut("lights").and_then(Value::as_array_mut) {
        for l in lights {
            let l = l.as_table_mut().unwrap();
            if let Some(p) = l.get("position") {
                let v = shifted(p, by);
                l.insert("position".into(), v);
            }
        }
    }
    toml::to_string(&t).unwrap()
}

/// The object each pixel sees (spp = 1: one shading point per pixel; `u32::MAX` background).
fn pixel_objects(world: &World) -> Vec<u32> {
    assert_eq!(world.render.spp, 1);
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let t: ShadingTable = tricut::stages::shading::run(world, &bvh, 0, world.render.width * world.render.height);
    (0..t.pixels()).map(|p| t.object[t.pixel_rows(p).start]).collect()
}

#[test]
fn bunny_translated_far_from_origin_renders_like_untranslated() {
    let ov = Overrides {
        width: Some(64),
        height: Some(64),
        ..small_overrides()
    };
    let text = scene_text("bunny");
    let near = load_text_as(&text, "bunny", &ov);
    let a = render_world(&near).film;

    // Edge pixels: a pixel is on a silhouette edge if any of its 8 neighbours sees a different
    // object (or background) than it does in the untranslated render. There a camera ray that
    // moves by an f32 ulp of the re-centred geometry may land on another object, and the pixel
    // may legitimately change completely; everywhere else the rays, the shadow rays and the
    // irradiance points hit the same surfaces. The set is decided from the untranslated scene
    // alone, so it cannot hide a difference the translation causes away from edges.
    let (w, h) = (near.render.width as i64, near.render.height as i64);
    let obj = pixel_objects(&near);
    let at = |x: i64, y: i64| obj[(y * w + x) as usize];
    let edge: Vec<bool> = (0..w * h)
        .map(|p| {
            let (x, y) = (p % w, p / w);
            (-1..=1).any(|dy| {
                (-1..=1).any(|dx| {
                    let (nx, ny) = (x + dx, y + dy);
                    nx >= 0 && ny >= 0 && nx < w && ny < h && at(nx, ny) != at(x, y)
                })
            })
        })
        .collect();
    let edges = edge.iter().filter(|e| **e).count();
    // The bunny, the floor's far edge and the horizon: about 13% of this 64×64 view. A fifth
    // would mean the edge test is exempting interior pixels.
    assert!(
        edges * 5 < edge.len(),
        "{edges} of {} pixels are edge pixels",
        edge.len()
    );

    // 10⁴ as asked; 10⁶ is docs/design.md §7's example, where plain f32 would be off by 0.06 units.
    for offset in [10_000.0, 1e6] {
        let far = load_text_as(&translate_scene(&text, offset), "bunny", &ov);
        assert!((far.origin - near.origin - glam::DVec3::splat(offset)).length() < 1e-6);
        let b = render_world(&far).film;
        check_translated(offset, &a, &b, &edge, w);
    }
}

/// Every non-edge pixel of `b` within 1e-3 relative of `a`, per channel.
fn check_translated(
    offset: f64,
    a: &tricut::tables::film::Film,
    b: &tricut::tables::film::Film,
    edge: &[bool],
    w: i64,
) {
    let mut worst = (0.0f64, 0usize);
    for p in (0..a.rgb.len()).filter(|&p| !edge[p]) {
        for c in 0..3 {
            // 1e-3 relative (docs/design.md §7). Re-centring in f64 leaves the f32 scene equal to a
            // few ulps (~1e-7 relative); a flipped shadow ray would change a pixel by ~1/64.
            let d = rel_diff(a.rgb[p][c], b.rgb[p][c]);
            if d > worst.0 {
                worst = (d, p);
            }
        }
    }
    let differing = (0..a.rgb.len()).filter(|&p| a.rgb[p] != b.rgb[p]).count();
    eprintln!(
        "translation by {offset}: {} edge pixels of {}, {differing} pixels differ at all, worst non-edge {:.2e}",
        edge.iter().filter(|e| **e).count(),
        edge.len(),
        worst.0
    );
    assert!(
        worst.0 <= 1e-3,
        "offset {offset}, pixel {} ({}, {}): {:?} vs {:?}, relative difference {:.3e}",
        worst.1,
        worst.1 as i64 % w,
        worst.1 as i64 / w,
        a.rgb[worst.1],
        b.rgb[worst.1],
        worst.0
    );
}

#[test]
fn bunny_crop_windows_merged_match_full_render_bit_for_bit() {
    // docs/design.md §8: windows rendered separately merge into the one render, for the reference
    // and for the scene's own method (triplet).
    for method in [Some("reference".to_string()), None] {
        let ov = Overrides {
            method,
            ..small_overrides()
        };
        let world = load_shipped("bunny", &ov);
        let full = render_world(&world).film;
        let (w, h) = (world.render.width, world.render.height);
        let windows = [
            Window {
                x0: 0,
                y0: 0,
                x1: w,
                y1: 7,
            },
            Window {
                x0: 0,
                y0: 7,
                x1: 13,
                y1: h,
            },
            Window {
                x0: 13,
                y0: 7,
                x1: w,
                y1: h,
            },
        ];
        let merged = render_windows_merged(&world, &windows, false);
        let method = world.method.method.name();
        assert!(
            film_bits(&merged) == film_bits(&full.rgb),
            "{method}: merged windows differ"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Reference sanity: a diffuse floor under a point light, against I cos θ / d² · ρ/π.

/// A 10×10 diffuse floor (albedo ρ) at y = 0 under a point light at height `h`, direct light
/// only, seen straight down from 3 units above the floor point (x, 0, 0) through a 0.2° field of
/// view: 3×3 pixels, 4 spp, one VPL.
fn floor_scene(h: f64, x: f64, clamp: f64) -> String {
    format!(
        r#"[render]
width = 3
height = 3
spp = 4

[camera]
eye = [{x}, 3.0, 0.0]
target = [{x}, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov = 0.2

[vpls]
count = 1
bounces = 0
clamp = {clamp}

[method]
name = "reference"

[[materials]]
name = "floor"
type = "diffuse"
albedo = [0.5, 0.25, 0.75]

[[shapes]]
quad = {{ center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [10.0, 10.0] }}
material = "floor"

[[lights]]
type = "point"
position = [0.0, {h}, 0.0]
intensity = [2.0, 1.0, 4.0]
"#
    )
}

#[test]
fn diffuse_floor_under_point_light_matches_inverse_square_law() {
    const ALBEDO: [f64; 3] = [0.5, 0.25, 0.75];
    const INTENSITY: [f64; 3] = [2.0, 1.0, 4.0];
    // (light height, floor point under the camera, clamp): cos θ = 1, 0.89, 0.71, 0.45 at
    // d ≫ c, and one case where the light is closer than the clamping distance c, so that
    // G = cos θ / c² (docs/design.md §1).
    let cases = [
        (1.0, 0.0, 0.01),
        (1.0, 0.5, 0.01),
        (1.0, 1.0, 0.01),
        (1.0, 2.0, 0.01),
        (0.05, 0.0, 0.1),
    ];
    for (h, x, clamp) in cases {
        let text = floor_scene(h, x, clamp);
        let world = tricut::scene::load_scene_str(&text, std::path::Path::new("floor.toml"), &Overrides::default())
            .unwrap_or_else(|e| panic!("{e}"));
        let film = render_world(&world).film;
        let radiance = |r: f64| -> [f64; 3] {
            let d2 = h * h + r * r;
            let g = (h / d2.sqrt()) / d2.max(clamp * clamp);
            std::array::from_fn(|c| ALBEDO[c] / PI * INTENSITY[c] * g)
        };
        // Pixel (i, j) sees the floor square x + [−s + 2s·i/3, −s + 2s(i+1)/3] ×
        // [−s + 2s·j/3, −s + 2s(j+1)/3] (image right = +x, image up = −z), s = 3 tan(0.1°).
        // Its 4 jittered samples lie in that square, where the radiance decreases with the
        // distance r from the light's foot, so the pixel lies in [L(r_max), L(r_min)] — the
        // whole jitter error, at most 0.3% wide here (the derivative of the inverse-cube law at
        // r = 2 over a 0.0035-unit pixel). f32 positions, cosines and intensities add ~1e-6;
        // 1e-5 relative covers them.
        let s = 3.0 * 0.1f64.to_radians().tan();
        for j in 0..3 {
            for i in 0..3 {
                let (x0, x1) = (x - s + 2.0 * s * i as f64 / 3.0, x - s + 2.0 * s * (i + 1) as f64 / 3.0);
                let (z0, z1) = (-s + 2.0 * s * j as f64 / 3.0, -s + 2.0 * s * (j + 1) as f64 / 3.0);
                let near = |a: f64, b: f64| {
                    if a > 0.0 {
                        a
                    } else if b < 0.0 {
                        -b
                    } else {
                        0.0
                    }
                };
                let r_min = near(x0, x1).hypot(near(z0, z1));
                let r_max = x0.abs().max(x1.abs()).hypot(z0.abs().max(z1.abs()));
                let (lo, hi) = (radiance(r_max), radiance(r_min));
                let got = film.rgb[j * 3 + i];
                for c in 0..3 {
                    assert!(
                        got[c] >= lo[c] * (1.0 - 1e-5) && got[c] <= hi[c] * (1.0 + 1e-5),
                        "h {h}, x {x}, clamp {clamp}, pixel ({i}, {j}) channel {c}: {} not in [{}, {}]",
                        got[c],
                        lo[c],
                        hi[c]
                    );
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Films of the shipped scenes; emitters.

#[test]
fn shipped_scenes_at_small_overrides_have_finite_nonnegative_films() {
    // With the reference and with each scene's own method (triplet for bunny and cornell).
    let methods = [Some("reference".to_string()), None];
    for (name, method) in SHIPPED_SCENES.iter().flat_map(|n| methods.iter().map(move |m| (*n, m))) {
        let ov = Overrides {
            method: method.clone(),
            ..small_overrides()
        };
        let world = load_shipped(name, &ov);
        let name = format!("{name} ({})", world.method.method.name());
        let frame = render_world(&world);
        let film = &frame.film;
        assert_eq!((film.width, film.height), (24, 24));
        assert!(film.validate().is_ok(), "{name}: {:?}", film.validate());
        for (p, v) in film.rgb.iter().enumerate() {
            assert!(
                v.iter().all(|c| c.is_finite() && *c >= 0.0),
                "{name}: pixel {p} = {v:?}"
            );
        }
        for aov in [&film.relerr, &film.cut, &film.converged] {
            assert!(aov.iter().all(|v| v.is_finite()), "{name}: non-finite AOV");
        }
        assert!(film.rgb.iter().any(|v| v[1] > 0.0), "{name}: the image is black");
    }
}

/// The pixels whose shading points all hit an emitter.
fn emitter_pixels(world: &World) -> Vec<usize> {
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let t = tricut::stages::shading::run(world, &bvh, 0, world.render.width * world.render.height);
    (0..t.pixels())
        .filter(|&p| t.pixel_rows(p).all(|s| t.kind[s] == ShadingKind::Emitter))
        .collect()
}

#[test]
fn cornell_light_seen_directly_shows_its_radiance() {
    let ov = Overrides {
        width: Some(48),
        height: Some(48),
        spp: Some(2),
        ..small_overrides()
    };
    let world = load_shipped("cornell", &ov);
    let pixels = emitter_pixels(&world);
    assert!(!pixels.is_empty(), "the camera should see the ceiling light");
    let film = render_world(&world).film;
    // Emitter: L_s = L_e exactly (docs/design.md §1), nothing added, in every pixel that sees only it.
    for p in pixels {
        assert_eq!(film.rgb[p], [17.0, 12.0, 4.0], "pixel {p}");
    }
}

#[test]
fn emitter_quad_seen_from_front_shows_radiance_and_from_back_black() {
    let scene = |normal_z: f64| {
        format!(
            "[render]\nwidth = 4\nheight = 4\nspp = 4\n\
             [camera]\neye = [0.0, 0.0, 5.0]\ntarget = [0.0, 0.0, 0.0]\nfov = 10.0\n\
             [vpls]\ncount = 16\nbounces = 0\n[method]\nname = \"reference\"\n\
             [[materials]]\nname = \"lamp\"\ntype = \"emitter\"\nradiance = [3.5, 0.25, 7.0]\n\
             [[shapes]]\nquad = {{ center = [0.0, 0.0, 0.0], normal = [0.0, 0.0, {normal_z}], size = [4.0, 4.0] }}\n\
             material = \"lamp\"\n"
        )
    };
    for (normal_z, want) in [(1.0, [3.5, 0.25, 7.0]), (-1.0, [0.0; 3])] {
        let world = tricut::scene::load_scene_str(
            &scene(normal_z),
            std::path::Path::new("lamp.toml"),
            &Overrides::default(),
        )
        .unwrap();
        assert_eq!(emitter_pixels(&world).len(), 16, "the quad fills the view");
        let film = render_world(&world).film;
        for (p, v) in film.rgb.iter().enumerate() {
            // Four samples of weight 1/4 each: exact in binary floating point.
            assert_eq!(*v, want, "normal z {normal_z}, pixel {p}");
        }
    }
}

#[test]
fn environment_seen_directly_shows_its_radiance() {
    // No geometry: every camera ray escapes and sees the constant environment (docs/design.md §1,
    // background radiance in the shading table's `direct`).
    let text = "[render]\nwidth = 4\nheight = 3\nspp = 4\n\
                [camera]\neye = [0.0, 0.0, 5.0]\ntarget = [0.0, 0.0, 0.0]\n\
                [vpls]\ncount = 16\n[method]\nname = \"reference\"\n\
                [[lights]]\ntype = \"environment\"\nradiance = [0.2, 0.3, 0.4]\n";
    let world = tricut::scene::load_scene_str(text, std::path::Path::new("env.toml"), &Overrides::default()).unwrap();
    let film = render_world(&world).film;
    // The radiance is stored as f32; four samples of weight 1/4 sum it exactly.
    let want = [0.2f32, 0.3, 0.4].map(f64::from);
    for (p, v) in film.rgb.iter().enumerate() {
        assert_eq!(*v, want, "pixel {p}");
    }
}
