//! `irradiance.spacing = "auto"` follows the materials, not the scene's units: the same scene
//! scaled by 10⁻³ and 10³ (geometry × s, `mm_per_unit` / s, so every optical depth is the same)
//! gets the same number of irradiance points and the same image. With a directional light the
//! radiance is scale-free (`Σ A_i R_d` is dimensionless and E is per unit area of the light),
//! so the images agree pixel for pixel up to f32 rounding of the scaled geometry.

mod common;

use common::{load_text_as, render_world};

fn scene(s: f64) -> String {
    // A 1-unit sphere of 5 mm per unit at s = 1 (blue z_r = 0.067 units, so ~2,800 points);
    // at scale s the geometry is s times larger and a unit s times smaller.
    let mm = 5.0 / s;
    format!(
        "[render]\nwidth = 12\nheight = 12\nspp = 1\nseed = 3\n\
         [camera]\neye = [0.0, {e1}, {e2}]\ntarget = [0.0, 0.0, 0.0]\nup = [0.0, 1.0, 0.0]\nfov = 30.0\n\
         [vpls]\ncount = 1\nbounces = 0\n\
         [method]\nname = \"reference\"\n\
         [[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"marble\"\nmm_per_unit = {mm}\n\
         [[shapes]]\nsphere = {{ center = [0.0, 0.0, 0.0], radius = {r} }}\nmaterial = \"m\"\n\
         [[lights]]\ntype = \"directional\"\ndirection = [0.3, -1.0, -0.2]\nirradiance = [1.0, 1.0, 1.0]\n",
        e1 = 1.0 * s,
        e2 = 4.0 * s,
        r = 1.0 * s,
    )
}

#[test]
fn auto_spacing_scaled_scene_gives_same_points_and_image() {
    let base = load_text_as(&scene(1.0), "slab", &Default::default());
    let base_img = render_world(&base).film.rgb;
    let lit: f64 = base_img.iter().map(|p| p[1]).sum();
    assert!(lit > 0.0, "the sphere must be lit");
    for s in [1e-3, 1e3] {
        let w = load_text_as(&scene(s), "slab", &Default::default());
        // The spacing is z_r · 1 in scene units, so the count depends only on optical sizes;
        // f64 rounding of area / spacing² may move the ceiling by one.
        let (a, b) = (base.irradiance.total() as i64, w.irradiance.total() as i64);
        assert!((a - b).abs() <= 1, "scale {s}: {b} points vs {a}");
        let img = render_world(&w).film.rgb;
        for (p, q) in img.iter().zip(&base_img) {
            for c in 0..3 {
                // f32 geometry at another scale rounds differently (relative 1e-7 per
                // coordinate), which moves points and shading points by ~1e-7 of the scene:
                // far below 1e-3 of a pixel's value, which would show any unit error.
                let tol = 1e-3 * q[c].abs().max(1e-3 * lit / base_img.len() as f64);
                assert!(
                    (p[c] - q[c]).abs() <= tol,
                    "scale {s} channel {c}: {} vs {}",
                    p[c],
                    q[c]
                );
            }
        }
    }
}
