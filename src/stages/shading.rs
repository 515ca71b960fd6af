//! Stage `shading`: traces `spp` stratified jittered camera rays per pixel (box filter,
//! weight 1/spp each) and classifies what they see (docs/design.md §1).
//!
//! Reads: the world (camera, materials, environment), the BVH. Writes: a shading table for a
//! range of pixels (a tile, or the whole frame).

use glam::Vec3;
use rayon::prelude::*;

use crate::physics::fresnel_transmittance;
use crate::rng::{Rng, domain};
use crate::scene::{Light, MaterialKind, World};
use crate::stages::sampling::env_lookup;
use crate::tables::bvh::Bvh;
use crate::tables::shading::{ShadingKind, ShadingTable};

/// A pinhole camera's frame.
#[derive(Debug, Clone, Copy)]
pub struct CameraFrame {
    pub eye: Vec3,
    pub forward: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    pub tan_half: f32,
    pub aspect: f32,
}

impl CameraFrame {
    #[must_use]
    pub fn new(world: &World) -> Self {
        let c = &world.camera;
        let forward = (c.target - c.eye).normalize();
        let right = forward.cross(c.up).normalize();
        let up = right.cross(forward);
        Self {
            eye: c.eye,
            forward,
            right,
            up,
            tan_half: (0.5 * c.fov_deg.to_radians()).tan(),
            aspect: world.render.width as f32 / world.render.height as f32,
        }
    }

    /// The unit direction through image position `(sx, sy)` in pixels, `(0, 0)` the top-left corner.
    #[inline]
    #[must_use]
    pub fn direction(&self, sx: f32, sy: f32, width: u32, height: u32) -> Vec3 {
        let ndc_x = 2.0 * sx / width as f32 - 1.0;
        let ndc_y = 1.0 - 2.0 * sy / height as f32;
        (self.forward + self.right * (ndc_x * self.tan_half * self.aspect) + self.up * (ndc_y * self.tan_half))
            .normalize()
    }
}

/// Stratified jitter offsets of the `spp` samples of one pixel: a jittered grid when `spp`
/// is a square, otherwise N-rooks (every row and column stratum holds one sample).
fn jitter(spp: u32, rng: &mut Rng) -> Vec<(f32, f32)> {
    let g = (spp as f64).sqrt().round() as u32;
    if g * g == spp {
        (0..spp)
            .map(|k| {
                let (i, j) = (k % g, k / g);
                (
                    (i as f32 + rng.next_f32()) / g as f32,
                    (j as f32 + rng.next_f32()) / g as f32,
                )
            })
            .collect()
    } else {
        let mut cols: Vec<u32> = (0..spp).collect();
        for i in (1..cols.len()).rev() {
            let j = rng.below(i as u32 + 1) as usize;
            cols.swap(i, j);
        }
        (0..spp)
            .map(|k| {
                (
                    (cols[k as usize] as f32 + rng.next_f32()) / spp as f32,
                    (k as f32 + rng.next_f32()) / spp as f32,
                )
            })
            .collect()
    }
}

/// Radiance of every environment light seen along `d`.
fn background(world: &World, d: Vec3) -> [f32; 3] {
    let mut l = [0.0f32; 3];
    for light in &world.lights {
        if let Light::Environment { map } = light {
            let e = env_lookup(map, d);
            for c in 0..3 {
                l[c] += e[c];
            }
        }
    }
    l
}

/// One pixel's shading points.
fn pixel_points(world: &World, bvh: &Bvh, cam: &CameraFrame, pixel: u32, out: &mut ShadingTable) {
    let (w, h, spp) = (world.render.width, world.render.height, world.render.spp);
    let (px, py) = (pixel % w, pixel / w);
    let mut rng = Rng::new(world.render.seed, domain::CAMERA, u64::from(pixel));
    let weight = 1.0 / spp as f32;
    for (jx, jy) in jitter(spp, &mut rng) {
        let d = cam.direction(px as f32 + jx, py as f32 + jy, w, h);
        let Some(hit) = bvh.closest_hit(cam.eye, d, f32::INFINITY) else {
            out.push(
                ShadingKind::Background,
                cam.eye,
                -d,
                weight,
                1.0,
                u32::MAX,
                u32::MAX,
                background(world, d),
            );
            continue;
        };
        let t = hit.tri as usize;
        let x = cam.eye + d * hit.t;
        let n = world.tris.normal[t];
        // The shading normal (interpolated corner normals; `n` itself on flat triangles) is
        // the one the physics sees: F_t(η, cos θ_o) and the diffuse cosine. Which side faces
        // the eye, and an emitter's side, stay with the geometric normal.
        let ns = world.tris.shading_normal_at(t, x);
        let object = world.tris.object[t];
        let material = world.objects[object as usize].material;
        let cos_o = n.dot(-d);
        match &world.materials[material as usize].kind {
            MaterialKind::Translucent { dipole, .. } => {
                let ft = fresnel_transmittance(dipole.eta, ns.dot(-d).abs());
                out.push(ShadingKind::Translucent, x, ns, weight, ft, object, material, [0.0; 3]);
            }
            MaterialKind::Diffuse { .. } => {
                let nf = if cos_o < 0.0 { -ns } else { ns };
                out.push(ShadingKind::Diffuse, x, nf, weight, 1.0, object, material, [0.0; 3]);
            }
            MaterialKind::Emitter { radiance } => {
                let le = if cos_o > 0.0 { *radiance } else { [0.0; 3] };
                out.push(ShadingKind::Emitter, x, n, weight, 1.0, object, material, le);
            }
        }
    }
}

/// Runs the stage over pixels `[first, first + count)` (row-major). Pixels are generated in
/// parallel chunks and concatenated in order, so the table is the same for any thread count.
#[must_use]
pub fn run(world: &World, bvh: &Bvh, first: u32, count: u32) -> ShadingTable {
    let cam = CameraFrame::new(world);
    const CHUNK: u32 = 256;
    let work = crate::profile::workers();
    let chunks: Vec<ShadingTable> = (0..count.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            work.run(|| {
                let mut t = ShadingTable::default();
                let lo = first + c * CHUNK;
                let hi = (lo + CHUNK).min(first + count);
                t.pixel_start.push(0);
                for p in lo..hi {
                    pixel_points(world, bvh, &cam, p, &mut t);
                    t.pixel_start.push(t.len() as u32);
                }
                t
            })
        })
        .collect();
    let mut out = ShadingTable {
        first_pixel: first,
        pixel_start: vec![0],
        ..ShadingTable::default()
    };
    for c in chunks {
        let base = out.len() as u32;
        out.pixel_start.extend(c.pixel_start[1..].iter().map(|s| s + base));
        out.kind.extend(c.kind);
        out.x.extend(c.x);
        out.y.extend(c.y);
        out.z.extend(c.z);
        out.nx.extend(c.nx);
        out.ny.extend(c.ny);
        out.nz.extend(c.nz);
        out.weight.extend(c.weight);
        out.ft_out.extend(c.ft_out);
        out.object.extend(c.object);
        out.material.extend(c.material);
        out.direct.extend(c.direct);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_square_spp_has_one_sample_per_cell() {
        let mut rng = Rng::new(1, 0, 0);
        let j = jitter(4, &mut rng);
        let mut cells: Vec<(u32, u32)> = j.iter().map(|(x, y)| ((x * 2.0) as u32, (y * 2.0) as u32)).collect();
        cells.sort_unstable();
        assert_eq!(cells, vec![(0, 0), (0, 1), (1, 0), (1, 1)]);
    }

    #[test]
    fn jitter_non_square_spp_is_n_rooks() {
        let mut rng = Rng::new(1, 0, 0);
        let j = jitter(3, &mut rng);
        let mut xs: Vec<u32> = j.iter().map(|(x, _)| (x * 3.0) as u32).collect();
        let mut ys: Vec<u32> = j.iter().map(|(_, y)| (y * 3.0) as u32).collect();
        xs.sort_unstable();
        ys.sort_unstable();
        assert_eq!(xs, vec![0, 1, 2]);
        assert_eq!(ys, vec![0, 1, 2]);
    }
}
