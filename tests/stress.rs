//! Numerical stability under hostile input (docs/design.md §7): scenes scaled by 10⁻³ and 10³
//! (and 10⁻¹² to 10¹²), moved 10⁴ and 10⁶ units from the origin, extreme materials, lights
//! touching and grazing the translucent surface, one very bright VPL among 10⁵ dim ones, 10⁶
//! tiny VPLs, VPLs of subnormal flux, degenerate triangles and inconsistent winding.
//!
//! Bugs these cases found are fixed in the library (each test's doc names the fix).
//!
//! Every case renders through `frame::render` with `validate: true`, which runs every table's
//! `validate()` (finite values, tree invariants) after its stage, so no NaN or Inf reaches a
//! table; the film is checked finite and ≥ 0 here. Then each case is checked against its exact
//! reference (docs/design.md §6: the fraction of lit pixels within ε) or an invariant, and its trees'
//! bounds (docs/design.md §2.2) are checked against point samples as tests/bounds_hold.rs does
//! (samples formed the way the stages form them, no tolerance: the bounds are padded for f32).
//!
//! Renders are small (at most 24×24 pixels, 1 spp) so the file runs in seconds in release.

// `!(v <= bound)` counts NaN as a violation (as in tests/bounds_hold.rs).
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod common;

use std::f64::consts::PI;
use std::path::Path;

use common::{TempDir, lum, rel_diff, scene_path, within_epsilon};
use glam::{DVec3, Vec3};
use tricut::frame::{Frame, FrameOptions, render};
use tricut::physics::Dipole;
use tricut::rng::Rng;
use tricut::scene::{MaterialKind, Method, Overrides, World, load_scene_str};
use tricut::stages;
use tricut::tables::bvh::Bvh;
use tricut::tables::triplet::TripletSettings;

// ---------------------------------------------------------------------------------------------
// Scenes.

/// The test scene: a translucent sphere of radius 1 at (0, 1, 0) on an 8×8 diffuse floor,
/// lights above, camera 4.5 units away; everything is multiplied by `scale` and moved by
/// `offset` (all three coordinates), point intensities by `scale²` and `mm_per_unit` divided by
/// `scale`, so the image is the same for every scale and offset (see
/// `sphere_scaled_by_1e_minus_3_and_1e3_renders_like_scale_1`).
#[derive(Debug, Clone)]
struct Sphere {
    scale: f64,
    offset: f64,
    /// TOML lines of the translucent material after `type = "translucent"` (without
    /// `mm_per_unit`).
    material: String,
    /// `mm_per_unit` at scale 1.
    mm_per_unit: f64,
    /// Extra TOML (lights, shapes), already scaled and moved by the caller.
    extra: String,
    floor: bool,
    size: u32,
    vpls: u32,
    bounces: u32,
    irradiance: u32,
    epsilon: f64,
}

impl Default for Sphere {
    fn default() -> Self {
        Self {
            scale: 1.0,
            offset: 0.0,
            material: "preset = \"marble\"".into(),
            mm_per_unit: 4.0,
            extra: String::new(),
            floor: true,
            size: 20,
            vpls: 64,
            bounces: 1,
            irradiance: 4096,
            epsilon: 0.05,
        }
    }
}

/// `[x, y, z] · scale + offset` as a TOML array.
fn at(p: [f64; 3], scale: f64, offset: f64) -> String {
    format!(
        "[{:?}, {:?}, {:?}]",
        p[0] * scale + offset,
        p[1] * scale + offset,
        p[2] * scale + offset
    )
}

/// A point light at `p` (scale-1 units) of grey intensity `i` (W/sr at scale 1).
fn point_light(p: [f64; 3], i: f64, scale: f64, offset: f64) -> String {
    let i = i * scale * scale;
    format!(
        "[[lights]]\ntype = \"point\"\nposition = {}\nintensity = [{i:?}, {:?}, {:?}]\n",
        at(p, scale, offset),
        0.9 * i,
        0.8 * i
    )
}

impl Sphere {
    fn text(&self) -> String {
        let (s, o) = (self.scale, self.offset);
        let mut t = format!(
            "[render]\nwidth = {n}\nheight = {n}\nspp = 1\nseed = 1\n\n\
             [camera]\neye = {eye}\ntarget = {target}\nup = [0.0, 1.0, 0.0]\nfov = 30.0\n\n\
             [vpls]\ncount = {v}\nbounces = {b}\n\n[irradiance]\ncount = {irr}\n\n\
             [method]\nname = \"triplet\"\nepsilon = {eps:?}\nalpha = 0.95\n\n\
             [[materials]]\nname = \"subject\"\ntype = \"translucent\"\n{mat}\nmm_per_unit = {mm:?}\n\n\
             [[materials]]\nname = \"floor\"\ntype = \"diffuse\"\nalbedo = [0.5, 0.5, 0.5]\n\n\
             [[shapes]]\nsphere = {{ center = {c}, radius = {r:?} }}\nmaterial = \"subject\"\n\n",
            n = self.size,
            eye = at([0.0, 1.5, 4.5], s, o),
            target = at([0.0, 1.0, 0.0], s, o),
            v = self.vpls,
            b = self.bounces,
            irr = self.irradiance,
            eps = self.epsilon,
            mat = self.material,
            mm = self.mm_per_unit / s,
            c = at([0.0, 1.0, 0.0], s, o),
            r = s,
        );
        if self.floor {
            t += &format!(
                "[[shapes]]\nquad = {{ center = {}, normal = [0.0, 1.0, 0.0], size = [{w:?}, {w:?}] }}\n\
                 material = \"floor\"\n\n",
                at([0.0, 0.0, 0.0], s, o),
                w = 8.0 * s
            );
        }
        t += &self.extra;
        t
    }

    fn world(&self) -> World {
        let text = self.text();
        load_scene_str(&text, &scene_path("bunny"), &Overrides::default())
            .unwrap_or_else(|e| panic!("load: {e}\n{text}"))
    }
}

// ---------------------------------------------------------------------------------------------
// Renders and metrics (docs/design.md §6).

fn render_with(world: &World, method: Method) -> Frame {
    let mut w = world.clone();
    w.method.method = method;
    let f = render(
        &w,
        &FrameOptions {
            validate: true,
            ..FrameOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("render ({method:?}): {e}"));
    check_film(&f, method);
    f
}

/// No NaN/Inf (or negative value) in the film's beauty and AOVs.
fn check_film(f: &Frame, method: Method) {
    f.film.validate().unwrap_or_else(|e| panic!("{method:?}: {e}"));
    for (p, v) in f.film.rgb.iter().enumerate() {
        assert!(
            v.iter().all(|c| c.is_finite() && *c >= 0.0),
            "{method:?}: pixel {p} = {v:?}"
        );
    }
    for layer in [&f.film.relerr, &f.film.cut, &f.film.converged] {
        assert!(layer.iter().all(|v| v.is_finite()), "{method:?}: a non-finite AOV");
    }
}

/// The pixel's interval half-width `z σ̂` on luminance, from the relative-error layer.
fn half_width(f: &Frame, p: usize) -> f64 {
    let r = f64::from(f.film.relerr[p]);
    if r >= 1e29 {
        f64::INFINITY
    } else {
        r * lum(f.film.rgb[p])
    }
}

/// Fraction of lit pixels within ε required of every case. docs/design.md §2.4 asks for α = 0.95
/// measured; 0.85 per case because a case has 30–340 lit pixels (a binomial fraction at 0.95
/// has σ = 0.012–0.04 there, and sharing correlates neighbours, so an honest 0.95 can read
/// below 0.90) and these are single seeds; the pooled fraction over a test's cases must still
/// reach 0.90 (tests/triplet.rs's calibration threshold), see `pooled`. Measured: 0.99–1.00 in
/// every case at ε = 0.05.
const MIN_WITHIN: f64 = 0.85;

/// Renders `world` with the triplet method and the reference and checks: finite films, at
/// least `min_lit` lit pixels, no pixel at the cut limit, ≥ [`MIN_WITHIN`] of the lit pixels
/// within the scene's ε, and the bounds of its trees against samples. Returns
/// `(triplet, reference, lit pixels within ε, lit pixels)`.
fn check_case(name: &str, world: &World, min_lit: usize) -> (Frame, Frame, usize, usize) {
    let f = render_with(world, Method::Triplet);
    let r = render_with(world, Method::Reference);
    let eps = world.method.epsilon;
    let (ok, lit) = within_epsilon(&f.film.rgb, &r.film.rgb, eps);
    let t = f.stats.triplet.as_ref().expect("triplet report");
    eprintln!(
        "{name}: {ok}/{lit} lit pixels within ε = {eps} ({:.3}), {} VPLs, {} irradiance points, mean cut {:.1}",
        ok as f64 / lit.max(1) as f64,
        f.stats.counts.vpls,
        f.stats.counts.irradiance_points,
        t.mean_cut
    );
    assert!(lit >= min_lit, "{name}: only {lit} lit pixels (want {min_lit})");
    assert_eq!(t.pixels_at_cut_limit, 0, "{name}: pixels stopped at the cut limit");
    assert!(
        ok as f64 >= MIN_WITHIN * lit as f64,
        "{name}: {ok}/{lit} lit pixels within ε = {eps}"
    );
    let s = check_bounds(world, 1500, 0x5eed);
    eprintln!("{name}: bounds {s:?}");
    assert!(s.violations.is_empty(), "{name}: bound violations {:#?}", s.violations);
    assert!(s.samples > 0, "{name}: no bound was checked against a sample");
    (f, r, ok, lit)
}

#[path = "stress/bounds.rs"]
mod bounds;
use bounds::check_bounds;

// ---------------------------------------------------------------------------------------------
// Images that must be the same: silhouette edges and the comparison.

/// The object each pixel sees (1 spp), `u32::MAX` for background.
fn pixel_objects(world: &World) -> Vec<u32> {
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let t = stages::shading::run(world, &bvh, 0, world.render.width * world.render.height);
    (0..t.pixels()).map(|p| t.object[t.pixel_rows(p).start]).collect()
}

/// Pixels with a neighbour (8-connected) that sees another object: there a camera ray moved by
/// one f32 ulp may land on another surface and the pixel may legitimately change completely.
/// Decided from the untransformed scene only, so it cannot hide a change elsewhere.
fn edge_mask(world: &World) -> Vec<bool> {
    let obj = pixel_objects(world);
    let (w, h) = (world.render.width as i64, world.render.height as i64);
    (0..w * h)
        .map(|p| {
            let (x, y) = (p % w, p / w);
            (-1..=1).any(|dy| {
                (-1..=1).any(|dx| {
                    let (nx, ny) = (x + dx, y + dy);
                    nx >= 0 && ny >= 0 && nx < w && ny < h && obj[(ny * w + nx) as usize] != obj[p as usize]
                })
            })
        })
        .collect()
}

/// Two references of the same scene, transformed: every non-edge pixel within `tol` relative
/// per channel.
fn assert_same_reference(what: &str, a: &Frame, b: &Frame, edge: &[bool], tol: f64) {
    let mut worst = (0.0f64, 0usize);
    for p in (0..a.film.rgb.len()).filter(|&p| !edge[p]) {
        for c in 0..3 {
            let d = rel_diff(a.film.rgb[p][c], b.film.rgb[p][c]);
            if d > worst.0 {
                worst = (d, p);
            }
        }
    }
    eprintln!("{what}: reference, worst non-edge relative difference {:.2e}", worst.0);
    assert!(
        worst.0 <= tol,
        "{what}: reference pixel {}: {:?} vs {:?} ({:.3e} > {tol:e})",
        worst.1,
        a.film.rgb[worst.1],
        b.film.rgb[worst.1],
        worst.0
    );
}

/// Two triplet renders of the same scene, transformed: their cuts may differ where a bound
/// moved by an ulp flips a decision, so each non-edge pixel must agree within twice the
/// combined interval half-width `2 sqrt(h_a² + h_b²)` (3.9 σ of two independent estimates;
/// `h = z σ̂`), plus `round` relative for the rounding of an identical cut.
fn assert_same_triplet(what: &str, a: &Frame, b: &Frame, edge: &[bool], round: f64) {
    let (mut same, mut worst) = (0usize, 0.0f64);
    let n = a.film.rgb.len();
    for p in (0..n).filter(|&p| !edge[p]) {
        let (x, y) = (lum(a.film.rgb[p]), lum(b.film.rgb[p]));
        let h = half_width(a, p).hypot(half_width(b, p));
        let d = (x - y).abs();
        same += usize::from(rel_diff(x, y) <= round);
        let slack = 2.0 * h + round * x.max(y);
        if slack > 0.0 {
            worst = worst.max(d / slack);
        }
        assert!(
            d <= slack,
            "{what}: triplet pixel {p}: {x} vs {y}, |Δ| {d:.3e} > {slack:.3e}"
        );
    }
    eprintln!(
        "{what}: triplet, {same}/{} non-edge pixels within {round:e}, worst |Δ|/allowance {worst:.3}",
        edge.iter().filter(|e| !**e).count()
    );
}

// ---------------------------------------------------------------------------------------------
// Scale and translation.

/// Geometry × s, `mm_per_unit` ÷ s and point intensities × s² leave every dimensionless
/// quantity of docs/design.md §1 unchanged (σ·r, A_i R_d, I/d² · area): the clamp (1% of the
/// scene diagonal by default) and the dark-pixel floor (a fraction of light power over the
/// bounding sphere's area) scale with it. Checked at s = 10⁻³ and 10³ against s = 1.
/// Tolerances: the reference 1e-3 relative per non-edge pixel (s is not a power of two, so
/// every f32 position rounds differently, ~1e-7 relative; a shadow ray that flips moves one
/// irradiance point's E_i by ~1/64 and the pixel by far less; measured 1.6e-6 at 10⁻³ and
/// 1.2e-6 at 10³); the triplet as in `assert_same_triplet` (measured: every non-edge pixel
/// within 1e-3, i.e. the same cut).
#[test]
fn sphere_scaled_by_1e_minus_3_and_1e3_renders_like_scale_1() {
    let base = Sphere {
        extra: point_light([2.0, 4.0, 2.0], 40.0, 1.0, 0.0),
        ..Sphere::default()
    };
    let world = base.world();
    let edge = edge_mask(&world);
    let (f1, r1, ..) = check_case("scale 1", &world, 150);
    for s in [1e-3, 1e3] {
        let scaled = Sphere {
            scale: s,
            extra: point_light([2.0, 4.0, 2.0], 40.0, s, 0.0),
            ..base.clone()
        };
        let w = scaled.world();
        assert!(
            rel_diff(f64::from(w.vpls.clamp), s * f64::from(world.vpls.clamp)) < 1e-5,
            "the clamp scales"
        );
        let (f, r, ..) = check_case(&format!("scale {s:e}"), &w, 150);
        let (d1, d) = (
            f1.stats.triplet.as_ref().unwrap().dark_floor,
            f.stats.triplet.as_ref().unwrap().dark_floor,
        );
        // The dark floor is relative: the same number at every scale (to the f32 rounding of
        // the scene radius and light power).
        assert!(rel_diff(d1, d) < 1e-5, "dark floor {d1} at scale 1, {d} at scale {s}");
        assert_same_reference(&format!("scale {s:e}"), &r1, &r, &edge, 1e-3);
        assert_same_triplet(&format!("scale {s:e}"), &f1, &f, &edge, 1e-3);
    }
}

/// Beyond the 10^±3: the same sphere at 10⁻¹², 10⁻⁶, 10⁶ and 10¹² (σ_t' per scene
/// unit stays inside the accepted [1e-15, 1e15]). Found by this file, before the fixes: at
/// 10⁻⁵ and below every ray missed (obvhs clamps box entry distances to an absolute 1e-4,
/// src/tables/bvh.rs), at 10⁹ the floor quad was dropped as "degenerate" (its f32 |cross|
/// overflowed, src/tables/triangles.rs), and at 10⁻¹⁰ / 10¹² the f32 sample value and bound
/// R_d·G ∝ 1/length⁴ overflowed to ∞ / underflowed to 0 (src/kernels/cut.rs,
/// src/stages/estimate.rs). Tolerances as at 10^±3; measured: the reference within 1.6e-6 of
/// scale 1 and the triplet within 1.1e-6 at every one of these scales.
#[test]
fn sphere_at_scales_1e_minus_12_to_1e12_renders_like_scale_1() {
    let base = Sphere {
        extra: point_light([2.0, 4.0, 2.0], 40.0, 1.0, 0.0),
        ..Sphere::default()
    };
    let world = base.world();
    let edge = edge_mask(&world);
    let f1 = render_with(&world, Method::Triplet);
    let r1 = render_with(&world, Method::Reference);
    for s in [1e-12, 1e-6, 1e6, 1e12] {
        let w = Sphere {
            scale: s,
            extra: point_light([2.0, 4.0, 2.0], 40.0, s, 0.0),
            ..base.clone()
        }
        .world();
        let f = render_with(&w, Method::Triplet);
        let r = render_with(&w, Method::Reference);
        let (ok, lit) = within_epsilon(&f.film.rgb, &r.film.rgb, w.method.epsilon);
        eprintln!("scale {s:e}: {ok}/{lit} lit pixels within ε");
        assert!(
            lit >= 150 && ok as f64 >= MIN_WITHIN * lit as f64,
            "scale {s:e}: {ok}/{lit}"
        );
        assert_same_reference(&format!("scale {s:e}"), &r1, &r, &edge, 1e-3);
        assert_same_triplet(&format!("scale {s:e}"), &f1, &f, &edge, 1e-3);
    }
}

/// docs/design.md §7: a scene far from the origin renders like the same scene near it (the loader
/// re-centres in f64). The sphere and everything else moved by 10⁴ and 10⁶ (f32 spacing there
/// is 0.001 and 0.0625 units, against a sphere of radius 1). Tolerances as for scaling, where
/// the rounding is the same kind (the re-centred f32 coordinates differ by at most an ulp).
/// Measured: the reference identical at 10⁴ and within 5.5e-8 at 10⁶, the triplet within 1e-3
/// everywhere off the edges.
#[test]
fn sphere_translated_1e4_and_1e6_renders_like_at_origin() {
    let base = Sphere {
        extra: point_light([2.0, 4.0, 2.0], 40.0, 1.0, 0.0),
        ..Sphere::default()
    };
    let world = base.world();
    let edge = edge_mask(&world);
    let f0 = render_with(&world, Method::Triplet);
    let r0 = render_with(&world, Method::Reference);
    for offset in [1e4, 1e6] {
        let moved = Sphere {
            offset,
            extra: point_light([2.0, 4.0, 2.0], 40.0, 1.0, offset),
            ..base.clone()
        };
        let w = moved.world();
        assert!((w.origin - world.origin - DVec3::splat(offset)).length() < 1e-6);
        let (f, r, ..) = check_case(&format!("offset {offset:e}"), &w, 150);
        assert_same_reference(&format!("offset {offset:e}"), &r0, &r, &edge, 1e-3);
        assert_same_triplet(&format!("offset {offset:e}"), &f0, &f, &edge, 1e-3);
    }
}

// ---------------------------------------------------------------------------------------------
// Extreme materials.

/// `∫ R_d dA = 2π ∫ R_d(r) r dr` by the substitution r = z_r·(e^u − 1) (dense near 0, where
/// R_d is peaked, and out to 10¹² z_r), trapezoidal in u with 2·10⁵ steps, in f64.
fn rd_integral(d: &Dipole, c: usize) -> f64 {
    let z = d.z_r_f64[c];
    let (n, u_max) = (200_000, (1e12f64).ln());
    let h = u_max / n as f64;
    let mut s = 0.0;
    for k in 0..=n {
        let u = k as f64 * h;
        let r = z * (u.exp() - 1.0);
        let dr = z * u.exp();
        let w = if k == 0 || k == n { 0.5 } else { 1.0 };
        s += w * d.rd_f64(r * r)[c] * r * dr;
    }
    2.0 * PI * s * h
}

/// The four extreme materials of the issue: spectralon (σ_a = 0, so σ_tr = 0 and R_d falls as
/// 1/r³), ketchup (strong absorption), σ_s' = 10⁴ σ_a and σ_a = 10⁴ σ_s' (coefficients in
/// mm⁻¹; `mm_per_unit` puts the diffusion length near the sphere's size).
const EXTREMES: [(&str, &str, f64); 4] = [
    ("spectralon", "preset = \"spectralon\"", 1.0),
    ("ketchup", "preset = \"ketchup\"", 2.0),
    (
        "sigma_s' = 1e4 sigma_a",
        "sigma_s_prime = [10.0, 5.0, 2.0]\nsigma_a = [1e-3, 5e-4, 2e-4]",
        1.0,
    ),
    (
        "sigma_a = 1e4 sigma_s'",
        "sigma_s_prime = [1e-2, 5e-3, 2e-3]\nsigma_a = [100.0, 50.0, 20.0]",
        0.2,
    ),
];

/// Each extreme material's dipole against its closed-form total diffuse reflectance (docs/design.md
/// §1), by quadrature of the f64 profile: 1e-4 relative (the trapezoid rule on the log grid
/// converges as h² ≈ 2e-8; what is left is the 1e12 z_r cut-off, which drops
/// ∫_{r>R} ≈ (α'/2)(z_r + z_v)/R ≈ 1e-11 for spectralon's 1/r³ tail). Spectralon's total is
/// 1 (α' = 1: no light is absorbed).
#[test]
fn extreme_material_dipoles_integrate_to_closed_form_total_reflectance() {
    for (name, material, mm) in EXTREMES {
        let w = Sphere {
            material: material.into(),
            mm_per_unit: mm,
            extra: point_light([2.0, 4.0, 2.0], 40.0, 1.0, 0.0),
            ..Sphere::default()
        }
        .world();
        let MaterialKind::Translucent { dipole, .. } = &w.materials[0].kind else {
            panic!("material 0 is the translucent one");
        };
        let total = dipole.total_reflectance();
        for (c, &t) in total.iter().enumerate() {
            let q = rd_integral(dipole, c);
            eprintln!("{name} channel {c}: closed form {t:.6e}, quadrature {q:.6e}");
            assert!(t.is_finite() && t > 0.0);
            assert!(rel_diff(q, t) < 1e-4, "{name} channel {c}: {q} vs {t}");
        }
        if name == "spectralon" {
            assert!(dipole.sigma_tr.iter().all(|s| *s == 0.0));
            assert!(total.iter().all(|t| (t - 1.0).abs() < 1e-12), "{total:?}");
        }
    }
}

/// The four extreme materials rendered on the floor: finite, within ε of the reference, bounds
/// hold. With σ_a = 10⁴ σ_s' the sphere's albedo is α' ≈ 10⁻⁴ and most of its pixels fall below
/// the lit threshold (10⁻³ of the 99th percentile, set by the floor): 30 lit pixels suffice
/// there; the dark sphere alone is `dark_material_alone_converges_within_epsilon`.
#[test]
fn extreme_materials_render_finite_within_epsilon_of_reference() {
    let (mut ok, mut lit) = (0, 0);
    for (name, material, mm) in EXTREMES {
        let w = Sphere {
            material: material.into(),
            mm_per_unit: mm,
            extra: point_light([2.0, 4.0, 2.0], 40.0, 1.0, 0.0),
            ..Sphere::default()
        }
        .world();
        let (.., o, l) = check_case(name, &w, if name.starts_with("sigma_a") { 30 } else { 100 });
        ok += o;
        lit += l;
    }
    pooled("extreme materials", ok, lit);
}

/// The σ_a = 10⁴ σ_s' sphere alone under a point light (no floor, so no other surface).
fn dark_sphere() -> World {
    let (_, material, mm) = EXTREMES[3];
    Sphere {
        material: material.into(),
        mm_per_unit: mm,
        extra: point_light([2.0, 4.0, 2.0], 40.0, 1.0, 0.0),
        floor: false,
        ..Sphere::default()
    }
    .world()
}

/// Found by this file and fixed in src/frame/triplet.rs (`brightest_reflectance`). The dark-pixel
/// floor of the stopping test is `ε · dark_floor · scale`; `scale` was the lights' power over
/// the bounding sphere seen on a *white* diffuse surface. A scene whose surfaces are all far
/// darker than white (here α' ≈ 10⁻⁴) had every pixel below that floor: measured, the floor
/// was 1.9e-4 and the brightest reference pixel 1.0e-5, so every pixel stopped at its root
/// triplets (mean cut 2.6) with relative errors of 100% and more, and 5 of 223 lit pixels were
/// within ε. The scale is now multiplied by the brightest object's reflectance (max ρ_c of
/// diffuse materials, max_c R_d_total,c of translucent ones).
#[test]
fn dark_material_alone_converges_within_epsilon() {
    check_case("dark sphere alone", &dark_sphere(), 100);
}

/// The same dark sphere with the floor off converges (every lit pixel within ε, measured
/// 223/223): the estimator and the bounds are sound at α' ≈ 10⁻⁴, only the floor is at fault.
#[test]
fn dark_material_alone_without_dark_floor_converges_within_epsilon() {
    let w = dark_sphere();
    let opts = |method| {
        let mut w = w.clone();
        w.method.method = method;
        (
            w,
            FrameOptions {
                validate: true,
                triplet: TripletSettings {
                    dark_floor: 0.0,
                    ..TripletSettings::default()
                },
                ..FrameOptions::default()
            },
        )
    };
    let (wt, ot) = opts(Method::Triplet);
    let f = render(&wt, &ot).unwrap_or_else(|e| panic!("{e}"));
    check_film(&f, Method::Triplet);
    let r = render_with(&w, Method::Reference);
    let (ok, lit) = within_epsilon(&f.film.rgb, &r.film.rgb, w.method.epsilon);
    eprintln!("dark sphere, no dark floor: {ok}/{lit} within ε");
    assert!(lit >= 100, "{lit} lit pixels");
    assert!(ok as f64 >= MIN_WITHIN * lit as f64, "{ok}/{lit} within ε");
    let s = check_bounds(&w, 1500, 11);
    assert!(s.violations.is_empty(), "{:#?}", s.violations);
}

/// The pooled fraction within ε over a test's cases: ≥ 0.90, as tests/triplet.rs requires.
fn pooled(what: &str, ok: usize, lit: usize) {
    let frac = ok as f64 / lit as f64;
    eprintln!("{what}: pooled {ok}/{lit} = {frac:.3} within ε");
    assert!(frac >= 0.90, "{what}: pooled {ok}/{lit} = {frac:.3} < 0.90");
}

// ---------------------------------------------------------------------------------------------
// Lights touching and grazing the surface.

/// A translucent box (flat faces, so the light can lie exactly on one) with a point light on
/// its top face: irradiance points on that face are coplanar with the light (cos θ = 0 exactly
/// or ±1 ulp), points next to it are closer than the clamp, and the shadow rays start and end
/// on the surface. Plus grazing: a directional light 89° from the top face's normal and a
/// camera 3° above the face's plane (F_t(η, cos θ_o) ≈ 0.3 of its normal value there).
#[test]
fn light_on_surface_and_grazing_light_and_view_render_within_epsilon() {
    let boxed = |extra: &str, eye: [f64; 3], target: [f64; 3]| {
        format!(
            "[render]\nwidth = 20\nheight = 20\nspp = 1\nseed = 1\n\
             [camera]\neye = {eye:?}\ntarget = {target:?}\nup = [0.0, 1.0, 0.0]\nfov = 40.0\n\
             [vpls]\ncount = 64\nbounces = 1\n[irradiance]\ncount = 4096\n\
             [method]\nname = \"triplet\"\nepsilon = 0.05\n\
             [[materials]]\nname = \"subject\"\ntype = \"translucent\"\npreset = \"marble\"\nmm_per_unit = 4.0\n\
             [[materials]]\nname = \"floor\"\ntype = \"diffuse\"\nalbedo = [0.5, 0.5, 0.5]\n\
             [[shapes]]\nbox = {{ min = [-1.0, 0.0, -1.0], max = [1.0, 1.0, 1.0] }}\nmaterial = \"subject\"\n\
             [[shapes]]\nquad = {{ center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [8.0, 8.0] }}\n\
             material = \"floor\"\n{extra}"
        )
    };
    let load =
        |t: &str| load_scene_str(t, &scene_path("bunny"), &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    // On the top face at (0.3, 1, 0.2), and a second one on the edge of two side faces.
    let on_surface = format!(
        "{}{}",
        point_light([0.3, 1.0, 0.2], 5.0, 1.0, 0.0),
        point_light([1.0, 0.5, 1.0], 5.0, 1.0, 0.0)
    );
    // Travelling 1° below the horizontal: 89° from the top face's normal.
    let (c1, s1) = (1f64.to_radians().cos(), 1f64.to_radians().sin());
    let grazing_light = format!(
        "[[lights]]\ntype = \"directional\"\ndirection = [{c1:?}, {:?}, 0.0]\nirradiance = [3.0, 3.0, 3.0]\n",
        -s1
    );
    // 3° above the top face's plane (eye height 1 + 5 tan 3°), looking along it at its centre.
    let low_eye = [0.0, 1.0 + 5.0 * 3f64.to_radians().tan(), 5.0];
    let cases = [
        (
            "point light on the surface",
            on_surface.clone(),
            [1.5, 2.5, 4.0],
            [0.0, 0.5, 0.0],
        ),
        ("grazing light", grazing_light.clone(), [1.5, 2.5, 4.0], [0.0, 0.5, 0.0]),
        ("grazing view", on_surface + &grazing_light, low_eye, [0.0, 1.0, 0.0]),
    ];
    let (mut ok, mut lit) = (0, 0);
    for (name, extra, eye, target) in cases {
        let w = load(&boxed(&extra, eye, target));
        let (.., o, l) = check_case(name, &w, 60);
        ok += o;
        lit += l;
    }
    pooled("touching and grazing lights", ok, lit);
}

// ---------------------------------------------------------------------------------------------
// Many VPLs.

/// One point light 10⁵ times brighter than each of 10⁵ dim point lights (one VPL each, all in
/// the point-light tree, docs/design.md §2.1): half the power in one VPL. A diffuse wall hides the
/// bright light from the sphere's left half, which only the dim ones light. Direct light only,
/// 12×12 pixels and 256 irradiance points before culling keep the reference at ~3·10⁷ rays.
#[test]
fn one_bright_vpl_among_1e5_dim_ones_renders_within_epsilon() {
    let mut extra = String::with_capacity(100 * 100_001);
    extra += &point_light([-3.0, 2.0, 1.5], 1e5 * 1e-3, 1.0, 0.0);
    let mut r = Rng::new(9, 0, 0);
    for _ in 0..100_000 {
        let p = [6.0 * r.next_f64() - 3.0, 4.0 + r.next_f64(), 6.0 * r.next_f64() - 3.0];
        extra += &point_light(p, 1e-3, 1.0, 0.0);
    }
    // The occluder: a diffuse wall at x = −1.6 between the bright light and the sphere's side.
    extra += "[[shapes]]\nbox = { min = [-1.7, 0.0, -3.0], max = [-1.6, 3.0, 3.0] }\nmaterial = \"floor\"\n";
    let s = Sphere {
        extra,
        size: 12,
        vpls: 1,
        bounces: 0,
        irradiance: 256,
        ..Sphere::default()
    };
    let t0 = std::time::Instant::now();
    let w = s.world();
    eprintln!("10^5 lights: scene loaded in {:.2} s", t0.elapsed().as_secs_f64());
    assert_eq!(w.lights.len(), 100_001);
    let (f, ..) = check_case("bright VPL among 1e5 dim", &w, 30);
    assert_eq!(f.stats.counts.vpls_point, 100_001);
}

/// 10⁶ VPLs of tiny flux: a 1×1 emitter of radiance 10⁻⁶ one unit above a diffuse floor, its
/// VPLs 10⁻¹² each, seen straight down at four floor points (2×2 pixels through a 0.05° field
/// of view, from below the lamp). The exact irradiance of a uniform square emitter at a point below it is
/// `E = L ∫∫ h² / (ρ² + h²)² dA`, evaluated here by f64 quadrature. The pixel is `ρ/π · E` up to
/// the Monte Carlo error of 10⁶ uniform emitter samples: relative std ≈ cv/√10⁶ ≈ 3e-4 (the
/// integrand's cv over the square is ≈ 0.3), so 2e-3 is ~6σ; an f32 accumulation of the 10⁶
/// terms would drift by ~10⁶ · 2⁻²⁴ ≈ 6e-2 relative in the worst case and ~1e-4 typically
/// with rounding to nearest — the reference sums in f64 (checked with 2e-3) and the triplet's
/// node sums and prefix sums are f64 (checked within ε of the reference).
#[test]
fn million_tiny_vpls_sum_like_the_f64_expectation() {
    let (h, le, albedo) = (1.0f64, 1e-6f64, 0.5f64);
    let text = format!(
        "[render]\nwidth = 2\nheight = 2\nspp = 1\nseed = 3\n\
         [camera]\neye = [0.2, 0.5, 0.1]\ntarget = [0.2, 0.0, 0.1]\nup = [0.0, 0.0, -1.0]\nfov = 0.05\n\
         [vpls]\ncount = 1000000\nbounces = 0\nclamp = 0.001\n\
         [method]\nname = \"triplet\"\nepsilon = 0.01\n\
         [[materials]]\nname = \"floor\"\ntype = \"diffuse\"\nalbedo = [{albedo:?}, {albedo:?}, {albedo:?}]\n\
         [[materials]]\nname = \"lamp\"\ntype = \"emitter\"\nradiance = [{le:?}, {le:?}, {le:?}]\n\
         [[shapes]]\nquad = {{ center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [10.0, 10.0] }}\nmaterial = \"floor\"\n\
         [[shapes]]\nquad = {{ center = [0.0, {h:?}, 0.0], normal = [0.0, -1.0, 0.0], size = [1.0, 1.0] }}\nmaterial = \"lamp\"\n"
    );
    let w = load_scene_str(&text, Path::new("tiny.toml"), &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    let r = render_with(&w, Method::Reference);
    assert_eq!(r.stats.counts.vpls, 1_000_000);
    // The camera sits below the lamp (it is no geometry). The floor point each pixel sees:
    // (0.2, 0, 0.1) ± 0.5·tan(0.025°) ≈ 2e-4 — E varies by
    // < 1e-4 relative over that, so the centre stands for the pixel.
    let e = {
        let n = 1000;
        let (x0, z0) = (0.2, 0.1);
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                let x = -0.5 + (i as f64 + 0.5) / n as f64;
                let z = -0.5 + (j as f64 + 0.5) / n as f64;
                let r2 = (x - x0).powi(2) + (z - z0).powi(2) + h * h;
                s += h * h / (r2 * r2);
            }
        }
        le * s / (n * n) as f64
    };
    let want = albedo / PI * e;
    for (p, v) in r.film.rgb.iter().enumerate() {
        for (c, &x) in v.iter().enumerate() {
            let d = rel_diff(x, want);
            eprintln!("10^6 VPLs: pixel {p} channel {c}: {x:.6e} vs f64 expectation {want:.6e} ({d:.2e})");
            assert!(d < 2e-3, "pixel {p} channel {c}: {x} vs {want} ({d:.2e})");
        }
    }
    let f = render_with(&w, Method::Triplet);
    for (p, (a, b)) in f.film.rgb.iter().zip(&r.film.rgb).enumerate() {
        // ε = 0.01 (the stopping test's relative error at 95%); 2ε covers a 1-in-20 pixel.
        let d = rel_diff(lum(*a), lum(*b));
        eprintln!("10^6 VPLs: triplet pixel {p}: {d:.2e} from the reference");
        assert!(d <= 0.02, "triplet pixel {p}: {a:?} vs {b:?}");
    }
    let s = check_bounds(&w, 500, 7);
    assert!(s.violations.is_empty(), "{:#?}", s.violations);
    assert!(s.pairs > 0);
}

/// VPLs whose flux is a subnormal f32: a point light of 10⁻⁴⁰ W/sr (f32 keeps ~16 bits there)
/// and the indirect VPLs it makes. The renderer must stay finite and as accurate as with
/// bright light: the whole scene is linear in the intensity, and the dark-pixel floor is
/// relative. Found by this file: the visibility stage formed `H = Φ · (G F_t / lum Φ)` in
/// f32, where `G F_t / lum Φ` overflowed to ∞ for lum Φ ≈ 10⁻⁴⁰, and the triplet estimate
/// was ∞ (the frame's validation rejected the triplet table).
#[test]
fn sphere_lit_by_subnormal_vpls_renders_finite_within_epsilon() {
    let w = Sphere {
        extra: point_light([2.0, 4.0, 2.0], 1e-40, 1.0, 0.0),
        ..Sphere::default()
    }
    .world();
    let (.., ok, lit) = check_case("subnormal VPLs", &w, 150);
    assert!(ok > 0 && lit > 0);
}

// ---------------------------------------------------------------------------------------------
// Bad meshes.

/// A closed mesh: the unit cube as 12 outward triangles, as OBJ text, after the faces
/// `extra_faces` over the vertices `extra_vertices` (numbered from 9; 1–8 are the corners).
fn cube_obj(extra_vertices: &[[f64; 3]], extra_faces: &[[usize; 3]]) -> String {
    let mut s = String::new();
    for i in 0..8 {
        let v = [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64];
        s += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    for v in extra_vertices {
        s += &format!("v {:?} {:?} {:?}\n", v[0], v[1], v[2]);
    }
    // The extra faces first: the winding repair orients a mesh from its first triangle, so a
    // bad triangle there is the hardest case for it.
    for f in extra_faces {
        s += &format!("f {} {} {}\n", f[0], f[1], f[2]);
    }
    // Counter-clockwise seen from outside (1-based corners: bit 0 = x, bit 1 = y, bit 2 = z).
    for [a, b, c, d] in [
        [1, 5, 7, 3],
        [2, 4, 8, 6],
        [1, 2, 6, 5],
        [3, 7, 8, 4],
        [1, 3, 4, 2],
        [5, 6, 8, 7],
    ] {
        s += &format!("f {a} {b} {c}\nf {a} {c} {d}\n");
    }
    s
}

/// The scene of the mesh tests: an OBJ at `obj` (translucent), the floor, a point light.
fn mesh_scene(obj: &str, material: &str) -> String {
    format!(
        "[render]\nwidth = 20\nheight = 20\nspp = 1\nseed = 1\n\
         [camera]\neye = [1.8, 2.0, 3.0]\ntarget = [0.5, 0.5, 0.5]\nfov = 35.0\n\
         [vpls]\ncount = 64\nbounces = 1\n[irradiance]\ncount = 4096\n\
         [method]\nname = \"triplet\"\nepsilon = 0.05\n\
         [[materials]]\nname = \"subject\"\ntype = \"translucent\"\n{material}\n\
         [[materials]]\nname = \"floor\"\ntype = \"diffuse\"\nalbedo = [0.5, 0.5, 0.5]\n\
         [[shapes]]\nobj = \"{obj}\"\nmaterial = \"subject\"\n\
         [[shapes]]\nquad = {{ center = [0.5, 0.0, 0.5], normal = [0.0, 1.0, 0.0], size = [8.0, 8.0] }}\nmaterial = \"floor\"\n\
         [[lights]]\ntype = \"point\"\nposition = [2.0, 4.0, 2.0]\nintensity = [20.0, 20.0, 20.0]\n"
    )
}

fn film_bits(f: &Frame) -> Vec<u64> {
    f.film.rgb.iter().flat_map(|p| p.map(f64::to_bits)).collect()
}

/// Degenerate triangles (a repeated vertex, three collinear vertices, a sliver of area 1e-14
/// below the 1e-12 × diagonal² threshold) and a sliver that survives the f64 test but collapses
/// to zero area in f32 (its third vertex 1e-9 off a cube edge: the f32 cross product is 0),
/// all inside the cube's box so the re-centring origin is unchanged: each is skipped with a
/// warning, and the rest renders exactly like the clean cube (the same triangle table, so the
/// same bits), within ε of its reference.
#[test]
fn mesh_with_degenerate_and_sliver_triangles_skips_them_and_renders_like_clean() {
    let dir = TempDir::new("stress-degenerate");
    let clean = dir.write("clean.obj", &cube_obj(&[], &[]));
    let extra_v = [
        [0.5, 0.5, 0.5],
        [0.25, 0.25, 0.25],
        [0.75, 0.75, 0.75],
        [0.2, 0.3, 0.4],
        [0.2 + 1e-7, 0.3, 0.4],
        [0.2, 0.3 + 1e-7, 0.4],
        [0.5, 1e-9, 0.0],
    ];
    // Vertices 9..: a repeated vertex (9, 9, 10), collinear (9, 10, 11), a 1e-14-area sliver
    // (12, 13, 14), and the f32-collapsing sliver along the cube's bottom front edge (1, 2, 15).
    let faces = [[9, 9, 10], [9, 10, 11], [12, 13, 14], [1, 2, 15]];
    let dirty = dir.write("dirty.obj", &cube_obj(&extra_v, &faces));
    let m = "preset = \"skin1\"\nmm_per_unit = 10.0";
    let load = |p: &Path| {
        load_scene_str(
            &mesh_scene(&p.display().to_string(), m),
            &dir.join("scene.toml"),
            &Overrides::default(),
        )
        .unwrap_or_else(|e| panic!("{e}"))
    };
    let (a, b) = (load(&clean), load(&dirty));
    eprintln!("warnings: {:?}", b.warnings);
    assert!(
        b.warnings
            .iter()
            .any(|w| w.contains("skipped 3 degenerate triangles of 16")),
        "{:?}",
        b.warnings
    );
    assert!(
        b.warnings
            .iter()
            .any(|w| w.contains("skipped 1 triangles that are degenerate in f32")),
        "{:?}",
        b.warnings
    );
    assert_eq!(a.tris.len(), 14, "the cube and the floor");
    assert_eq!(b.tris.len(), a.tris.len());
    assert_eq!(a.origin, b.origin);
    let (fa, _, ok, lit) = check_case("clean cube", &a, 60);
    let (fb, ..) = check_case("cube with degenerate triangles", &b, 60);
    assert!(film_bits(&fa) == film_bits(&fb), "the dirty cube renders differently");
    assert!(ok > 0 && lit > 0);
}

/// Undirected edges of the f32 triangles of `object`, each with the directions its triangles
/// run it in: a consistently wound closed mesh runs every edge once each way.
fn inconsistent_edges(w: &World, object: usize) -> (usize, usize) {
    use std::collections::HashMap;
    let o = &w.objects[object];
    let key = |v: Vec3| v.to_array().map(f32::to_bits);
    let mut edges: HashMap<([u32; 3], [u32; 3]), (u32, u32)> = HashMap::new();
    for t in o.first_tri..o.first_tri + o.tri_count {
        let t = t as usize;
        let vs = [w.tris.v0[t], w.tris.v1[t], w.tris.v2[t]];
        for k in 0..3 {
            let (a, b) = (key(vs[k]), key(vs[(k + 1) % 3]));
            let e = edges.entry(if a < b { (a, b) } else { (b, a) }).or_default();
            if a < b {
                e.0 += 1;
            } else {
                e.1 += 1;
            }
        }
    }
    let bad = edges.values().filter(|(f, b)| f + b == 2 && f != b).count();
    (bad, edges.len())
}

/// Signed volume of an object's f32 triangles (f64 sums), about the origin.
fn signed_volume(w: &World, object: usize) -> f64 {
    let o = &w.objects[object];
    (o.first_tri..o.first_tri + o.tri_count)
        .map(|t| {
            let t = t as usize;
            let (a, b, c) = (
                w.tris.v0[t].as_dvec3(),
                w.tris.v1[t].as_dvec3(),
                w.tris.v2[t].as_dvec3(),
            );
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// The bunny with every third triangle's winding reversed, and once turned inside out, against
/// the bunny as shipped: src/scene/mesh.rs's `repair_winding` orients it consistently (every
/// interior edge run once each way) and outward (positive signed volume), reversing exactly the
/// broken triangles back, so the triangle tables and the images are the same bits.
#[test]
fn bunny_with_inconsistent_winding_is_repaired_and_renders_like_original() {
    let dir = TempDir::new("stress-winding");
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/bunny.obj"))
        .expect("read the bunny");
    let rewrite = |flip: &dyn Fn(usize) -> bool| {
        let mut face = 0;
        src.lines()
            .map(|l| {
                if let Some(rest) = l.strip_prefix("f ") {
                    let v: Vec<&str> = rest.split_whitespace().collect();
                    face += 1;
                    if v.len() == 3 && flip(face - 1) {
                        return format!("f {} {} {}", v[0], v[2], v[1]);
                    }
                }
                l.to_string()
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    let original = dir.write("bunny.obj", &src);
    let broken = dir.write("broken.obj", &rewrite(&|f| f % 3 == 1));
    let inside_out = dir.write("inside_out.obj", &rewrite(&|_| true));
    let scene = |p: &Path| {
        let t = format!(
            "[render]\nwidth = 24\nheight = 24\nspp = 1\nseed = 1\n\
             [camera]\neye = [0.0, 6.0, 24.0]\ntarget = [0.0, 4.2, 0.0]\nfov = 32.0\n\
             [vpls]\ncount = 64\nbounces = 0\n[irradiance]\ncount = 2048\n\
             [method]\nname = \"triplet\"\nepsilon = 0.05\n\
             [[materials]]\nname = \"marble\"\ntype = \"translucent\"\npreset = \"marble\"\nmm_per_unit = 4.0\n\
             [[shapes]]\nobj = \"{}\"\nmaterial = \"marble\"\n\
             [[lights]]\ntype = \"point\"\nposition = [8.0, 10.0, 6.0]\nintensity = [60.0, 60.0, 60.0]\n",
            p.display()
        );
        load_scene_str(&t, &dir.join("s.toml"), &Overrides::default()).unwrap_or_else(|e| panic!("{e}"))
    };
    let base = scene(&original);
    let (bad, edges) = inconsistent_edges(&base, 0);
    eprintln!(
        "shipped bunny: {bad} inconsistent of {edges} edges, volume {:.3}, warnings {:?}",
        signed_volume(&base, 0),
        base.warnings
    );
    assert_eq!(bad, 0, "the loaded bunny is not consistently wound");
    assert!(signed_volume(&base, 0) > 0.0, "the loaded bunny is not outward");
    let (fb, ..) = check_case("bunny", &base, 60);
    for (name, path) in [("every third face reversed", &broken), ("inside out", &inside_out)] {
        let w = scene(path);
        eprintln!("{name}: warnings {:?}", w.warnings);
        assert!(
            w.warnings.iter().any(|m| m.contains("winding repaired")),
            "{name}: no warning"
        );
        assert_eq!(inconsistent_edges(&w, 0).0, 0, "{name}: still inconsistent");
        assert!(signed_volume(&w, 0) > 0.0, "{name}: not outward");
        assert!(
            w.tris == base.tris,
            "{name}: the repaired triangles differ from the original"
        );
        let f = render_with(&w, Method::Triplet);
        assert!(film_bits(&f) == film_bits(&fb), "{name}: the image differs");
    }
}
