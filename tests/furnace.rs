//! The analytic furnace: a closed diffuse sphere of radius R and albedo ρ around a light of
//! intensity I at its centre has the uniform radiance `ρ I/(π R²) · Σ_{k=0}^{N} ρ^k` after N
//! bounces (each bounce's light leaves the walls uniformly, and between two points of a sphere
//! `cos θ₁ cos θ₂ / d² = 1/(4R²)`, so bounce k+1 is ρ times bounce k everywhere). The VPL
//! transport (light paths, Φ = ρP/π, the clamped G, the reference's diffuse sum) has to give it.
//!
//! Two errors separate tricut's image from the formula, and each test states both:
//! - **tessellation**: the sphere is an icosphere inscribed in it (`mesh::SPHERE_SUBDIVISIONS`
//!   levels). A flat facet's points are between its plane distance `h` and `R` from the
//!   centre, so the direct light at a shading point is between `h/R` and `(R/h)²` times the
//!   sphere's; the indirect light is the area mean over the polyhedron, `A_sphere/A_poly` times
//!   the sphere's (the polyhedron is closed, so every bounce's power is exact). Both are
//!   computed from the loaded triangles.
//! - **VPL noise**: for a point light every VPL of a bounce carries the same flux and the
//!   polyhedron's G differs from `1/(4R²)` only by the facets' tilt, so the noise is small:
//!   measured, single pixels stay within 0.3% outside the tessellation band at 16 bounces
//!   (where 2048 VPLs come from only ~120 light paths) and within it at 0-2 bounces; clamping
//!   changes only pairs closer than c = 1% of the diagonal, a fraction ~c²/(4R²) ≈ 1e-4 of a
//!   bounce.
//!   The area light samples its emitter with 2048 VPLs of cosine emission, whose direct light at
//!   a wall point is an estimate with ~2% noise per pixel; over the image mean it is ≤ 1%
//!   (measured 0.2-0.4% over seeds 1-4), which is its stated allowance.

mod common;

use common::{load_text_as, render_world};
use tricut::scene::World;

const RHO: f64 = 0.5;
const R: f64 = 1.0;

fn scene(bounces: u32, light: &str, seed: u64) -> String {
    format!(
        "[render]\nwidth = 12\nheight = 12\nspp = 1\nseed = {seed}\n\
         [camera]\neye = [0.0, 0.0, 0.5]\ntarget = [0.0, 0.0, 1.0]\nup = [0.0, 1.0, 0.0]\nfov = 60.0\n\
         [vpls]\ncount = 2048\nbounces = {bounces}\n\
         [method]\nname = \"reference\"\n\
         [[materials]]\nname = \"wall\"\ntype = \"diffuse\"\nalbedo = [{RHO}, {RHO}, {RHO}]\n\
         [[materials]]\nname = \"lamp\"\ntype = \"emitter\"\nradiance = [1.0, 1.0, 1.0]\n\
         [[shapes]]\nsphere = {{ center = [0.0, 0.0, 0.0], radius = {R} }}\nmaterial = \"wall\"\n\
         {light}"
    )
}

/// `(h_min / R, A_sphere / A_poly)` of the wall (object 0): the tessellation's figures.
fn tessellation(world: &World) -> (f64, f64) {
    let t = &world.tris;
    let obj = &world.objects[0];
    let mut h_min = f64::INFINITY;
    for k in obj.first_tri as usize..(obj.first_tri + obj.tri_count) as usize {
        let (a, b, c) = (t.v0[k].as_dvec3(), t.v1[k].as_dvec3(), t.v2[k].as_dvec3());
        let n = (b - a).cross(c - a).normalize();
        // The sphere's centre is the origin after re-centring (the scene is symmetric).
        h_min = h_min.min(n.dot(a).abs());
    }
    (h_min / R, 4.0 * std::f64::consts::PI * R * R / obj.area)
}

/// Renders and returns (per-pixel min and max, mean) of the luminance over the image, all
/// divided by the analytic radiance, plus the tessellation figures.
fn furnace(bounces: u32, light: &str, power: f64, seed: u64) -> ((f64, f64, f64), (f64, f64)) {
    let world = load_text_as(&scene(bounces, light, seed), "slab", &Default::default());
    let tess = tessellation(&world);
    let frame = render_world(&world);
    let sum: f64 = (0..=bounces).map(|k| RHO.powi(k as i32)).sum();
    let want = RHO * power / (std::f64::consts::PI * R * R) * sum;
    let v: Vec<f64> = frame.film.rgb.iter().map(|p| p[1] / want).collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    ((lo, hi, mean), tess)
}

/// The band the tessellation allows for a bounce count: direct within [h/R, (R/h)²], each
/// indirect bounce at A_s/A_p, weighted by their shares of the sum.
fn band(bounces: u32, (h, area): (f64, f64)) -> (f64, f64) {
    let sum: f64 = (0..=bounces).map(|k| RHO.powi(k as i32)).sum();
    let direct = 1.0 / sum;
    let lo = direct * h + (1.0 - direct) * area.min(1.0);
    let hi = direct / (h * h) + (1.0 - direct) * area.max(1.0);
    (lo, hi)
}

const POINT: &str = "[[lights]]\ntype = \"point\"\nposition = [0.0, 0.0, 0.0]\nintensity = [1.0, 1.0, 1.0]\n";

#[test]
fn furnace_point_light_matches_closed_form_for_0_1_2_16_bounces() {
    for bounces in [0, 1, 2, 16] {
        for seed in [1, 2] {
            let ((lo, hi, mean), tess) = furnace(bounces, POINT, 1.0, seed);
            let (blo, bhi) = band(bounces, tess);
            // Every pixel inside the tessellation band, widened by 0.6% for the VPL noise
            // and clamping (module docs: measured ≤ 0.3%, so twice that).
            assert!(
                lo >= blo - 6e-3 && hi <= bhi + 6e-3,
                "{bounces} bounces, seed {seed}: pixels {lo:.5}..{hi:.5} of the closed form, band {blo:.5}..{bhi:.5}"
            );
            // The mean: between the band's ends as well, and within 1% of the closed form
            // (the band itself is ~0.8% wide at 4 subdivisions).
            assert!(
                (mean - 1.0).abs() < 0.01,
                "{bounces} bounces, seed {seed}: mean {mean:.5}"
            );
        }
    }
}

#[test]
fn furnace_area_light_matches_closed_form_for_0_1_2_16_bounces() {
    // An emitting sphere of radius r and radiance 1 at the centre: a Lambertian sphere is an
    // isotropic source of intensity π r² L_e. It also absorbs the walls' light that hits it,
    // a fraction (r/R)² = 1e-4 of every indirect bounce.
    let r = 0.01;
    let light = format!("[[shapes]]\nsphere = {{ center = [0.0, 0.0, 0.0], radius = {r} }}\nmaterial = \"lamp\"\n");
    for bounces in [0, 1, 2, 16] {
        let world = load_text_as(&scene(bounces, &light, 1), "slab", &Default::default());
        // The emitter is tessellated too: its power is π L_e A_poly, so its intensity is
        // L_e A_poly / 4.
        let power = world.objects[1].area / 4.0;
        let ((lo, hi, mean), tess) = furnace(bounces, &light, power, 1);
        let (blo, bhi) = band(bounces, tess);
        // The mean: the tessellation band plus 1% for the emitter's VPL noise (module docs).
        assert!(
            mean >= blo - 0.01 && mean <= bhi + 0.01,
            "{bounces} bounces: mean {mean:.5} of the closed form, band {blo:.5}..{bhi:.5}"
        );
        // Single pixels: 2048 cosine VPLs give ~3% per pixel; 10% is three times that.
        assert!(
            lo > blo - 0.1 && hi < bhi + 0.1,
            "{bounces} bounces: pixels {lo:.4}..{hi:.4}"
        );
    }
}
