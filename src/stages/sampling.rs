//! Warping functions shared by the point-generating stages: uniform and cosine-weighted
//! directions, triangle points, discrete CDFs and the environment-map distribution.

use glam::Vec3;

use crate::scene::EnvMap;

/// An orthonormal frame `(t, b)` around unit `n` (Duff et al. 2017, "Building an
/// Orthonormal Basis, Revisited").
#[inline]
#[must_use]
pub fn frame(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// Cosine-weighted direction about unit `n` from two uniforms (Malley's method).
#[inline]
#[must_use]
pub fn cosine_direction(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (t, b) = frame(n);
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - u1).max(0.0).sqrt()).normalize()
}

/// Uniform direction in the cone of half-angle cosine `cos_max` about unit `axis`
/// (`cos_max = −1` is the whole sphere).
#[inline]
#[must_use]
pub fn cone_direction(axis: Vec3, cos_max: f32, u1: f32, u2: f32) -> Vec3 {
    let cos_t = 1.0 - u1 * (1.0 - cos_max);
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (t, b) = frame(axis);
    (t * (sin_t * phi.cos()) + b * (sin_t * phi.sin()) + axis * cos_t).normalize()
}

/// Area-uniform barycentrics `(u, v)` of a triangle from a point of the unit square
/// (the square-root map, Shirley and Chiu 1997); it keeps the square's stratification.
#[inline]
#[must_use]
pub fn triangle_barycentric(s: f32, t: f32) -> (f32, f32) {
    let r = s.sqrt();
    (r * (1.0 - t), r * t)
}

/// A normalised cumulative distribution over weights (f64), `cdf[0] = 0`, `cdf[n] = 1`.
/// Returns `None` if the weights sum to zero.
#[must_use]
pub fn build_cdf(weights: impl Iterator<Item = f64>) -> Option<Vec<f64>> {
    let mut cdf = vec![0.0];
    let mut sum = 0.0;
    for w in weights {
        sum += w.max(0.0);
        cdf.push(sum);
    }
    if !(sum > 0.0) {
        return None;
    }
    for c in &mut cdf {
        *c /= sum;
    }
    Some(cdf)
}

/// The index `j` with `cdf[j] <= u < cdf[j + 1]` (zero-weight entries are never chosen),
/// and the position of `u` inside that interval, in [0, 1).
#[inline]
#[must_use]
pub fn sample_cdf(cdf: &[f64], u: f64) -> (usize, f64) {
    let n = cdf.len() - 1;
    let j = cdf.partition_point(|&c| c <= u).saturating_sub(1).min(n - 1);
    let (lo, hi) = (cdf[j], cdf[j + 1]);
    let local = if hi > lo {
        ((u - lo) / (hi - lo)).clamp(0.0, 1.0 - f64::EPSILON)
    } else {
        0.0
    };
    (j, local)
}

/// Luminance-weighted sampling of a latitude-longitude map (row 0 at θ = 0, +y up):
/// a pixel by `lum · solid angle`, then uniform in (cos θ, φ) inside it, so the density is
/// constant within a pixel and finite at the poles.
#[derive(Debug, Clone)]
pub struct EnvDistribution {
    pub cdf: Vec<f64>,
    /// ∫ lum L dω over the sphere.
    pub integral_lum: f64,
}

/// Solid angle of a lat-long pixel row `r` of `h`, per column of `w`.
#[inline]
#[must_use]
pub fn env_pixel_solid_angle(r: usize, h: usize, w: usize) -> f64 {
    let th0 = std::f64::consts::PI * r as f64 / h as f64;
    let th1 = std::f64::consts::PI * (r + 1) as f64 / h as f64;
    (th0.cos() - th1.cos()) * std::f64::consts::TAU / w as f64
}

/// The lat-long direction of map coordinates: row fraction `v` (0 top) and column `u`.
#[inline]
#[must_use]
pub fn env_direction(cos_theta: f64, phi: f64) -> Vec3 {
    let sin_t = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    Vec3::new((sin_t * phi.cos()) as f32, cos_theta as f32, (sin_t * phi.sin()) as f32)
}

/// The map's radiance seen along unit direction `d` (nearest pixel).
#[must_use]
pub fn env_lookup(map: &EnvMap, d: Vec3) -> [f32; 3] {
    let cos_t = f64::from(d.y).clamp(-1.0, 1.0);
    let theta = cos_t.acos();
    let mut phi = f64::from(d.z).atan2(f64::from(d.x));
    if phi < 0.0 {
        phi += std::f64::consts::TAU;
    }
    let r = ((theta / std::f64::consts::PI * map.height as f64) as usize).min(map.height - 1);
    let c = ((phi / std::f64::consts::TAU * map.width as f64) as usize).min(map.width - 1);
    map.rgb[r * map.width + c]
}

impl EnvDistribution {
    #[must_use]
    pub fn new(map: &EnvMap) -> Option<Self> {
        let (w, h) = (map.width, map.height);
        let weights: Vec<f64> = (0..w * h)
            .map(|p| {
                let om = env_pixel_solid_angle(p / w, h, w);
                f64::from(crate::physics::luminance(map.rgb[p])) * om
            })
            .collect();
        let integral_lum: f64 = weights.iter().sum();
        let cdf = build_cdf(weights.into_iter())?;
        Some(Self { cdf, integral_lum })
    }

    /// A direction toward the environment and its solid-angle density, from a stratified
    /// `u` (chooses the pixel and cos θ inside it) and `v` (φ inside it).
    #[must_use]
    pub fn sample(&self, map: &EnvMap, u: f64, v: f64) -> (Vec3, f64, [f32; 3]) {
        let (w, h) = (map.width, map.height);
        let (p, local) = sample_cdf(&self.cdf, u);
        let (r, c) = (p / w, p % w);
        let th0 = std::f64::consts::PI * r as f64 / h as f64;
        let th1 = std::f64::consts::PI * (r + 1) as f64 / h as f64;
        let cos_t = th0.cos() + local * (th1.cos() - th0.cos());
        let phi = std::f64::consts::TAU * (c as f64 + v) / w as f64;
        let pdf = (self.cdf[p + 1] - self.cdf[p]) / env_pixel_solid_angle(r, h, w);
        (env_direction(cos_t, phi), pdf, map.rgb[p])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal_for_any_axis() {
        for n in [
            Vec3::X,
            Vec3::Y,
            Vec3::Z,
            Vec3::NEG_Z,
            Vec3::new(1.0, 2.0, -3.0).normalize(),
        ] {
            let (t, b) = frame(n);
            assert!(t.dot(n).abs() < 1e-6 && b.dot(n).abs() < 1e-6 && t.dot(b).abs() < 1e-6);
            assert!((t.length() - 1.0).abs() < 1e-6 && (b.length() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn env_distribution_constant_map_is_uniform() {
        let map = EnvMap {
            width: 1,
            height: 1,
            rgb: vec![[1.0, 1.0, 1.0]],
        };
        let d = EnvDistribution::new(&map).unwrap();
        // ∫ 1 dω = 4π, to f64 rounding.
        assert!((d.integral_lum - 4.0 * std::f64::consts::PI).abs() < 1e-9);
        let (_, pdf, _) = d.sample(&map, 0.3, 0.7);
        assert!((pdf - 1.0 / (4.0 * std::f64::consts::PI)).abs() < 1e-9);
    }

    #[test]
    fn sample_cdf_skips_zero_weights() {
        let cdf = build_cdf([1.0, 0.0, 1.0].into_iter()).unwrap();
        for i in 0..100 {
            let (j, l) = sample_cdf(&cdf, f64::from(i) / 100.0);
            assert_ne!(j, 1);
            assert!((0.0..1.0).contains(&l));
        }
    }
}
