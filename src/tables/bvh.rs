//! The ray-tracing acceleration structure: an obvhs CWBVH (Ylitie et al. 2017) over every
//! triangle of the world, with a closest-hit query for camera and light paths and a batched
//! occlusion query (`ray_traverse_miss`) for shadow rays.

use std::time::Duration;

use glam::{Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::ray::{Ray, RayHit};
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle;
use rayon::prelude::*;

use super::triangles::TriangleTable;

/// Shadow rays as columns: origin, unit direction and the distance to test up to.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ShadowRays {
    pub ox: Vec<f32>,
    pub oy: Vec<f32>,
    pub oz: Vec<f32>,
    pub dx: Vec<f32>,
    pub dy: Vec<f32>,
    pub dz: Vec<f32>,
    /// Distance to test up to (`f32::INFINITY` toward a directional light); a ray with
    /// `tmax <= 0` is unoccluded.
    pub tmax: Vec<f32>,
}

impl ShadowRays {
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.ox.len()
    }

    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.ox.is_empty()
    }

    pub fn clear(&mut self) {
        for c in [
            &mut self.ox,
            &mut self.oy,
            &mut self.oz,
            &mut self.dx,
            &mut self.dy,
            &mut self.dz,
            &mut self.tmax,
        ] {
            c.clear();
        }
    }

    #[inline]
    pub fn push(&mut self, o: Vec3, d: Vec3, tmax: f32) {
        self.ox.push(o.x);
        self.oy.push(o.y);
        self.oz.push(o.z);
        self.dx.push(d.x);
        self.dy.push(d.y);
        self.dz.push(d.z);
        self.tmax.push(tmax);
    }
}

/// A closest hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Triangle id in the [`TriangleTable`].
    pub tri: u32,
    pub t: f32,
}

/// No occluder hint for [`Bvh::unoccluded_hinted`].
pub const NO_HINT: u32 = u32::MAX;

/// Nearest hit (in obvhs's scaled units) a hinted triangle may report: obvhs's traversal
/// clamps a box's entry distance to 1e-4 (`cwbvh::node::EPSILON`, private to obvhs), so it
/// cannot see a hit closer than that, and the hint must not either.
const HINT_T_MIN: f32 = 1e-4;

/// Smallest scene diagonal handed to obvhs, in its own units (see [`Bvh::scale`]).
const MIN_TRACED_DIAGONAL: f64 = 1024.0;

/// The BVH and a copy of the triangles in BVH leaf order (so leaf tests read memory in order),
/// each with its edges and normal precomputed (obvhs's `RtTriangle`: the same Möller–Trumbore
/// arithmetic as `Triangle::intersect`, minus the two edges and the cross product each test
/// recomputed, so every hit and miss is the same).
pub struct Bvh {
    cwbvh: Option<CwBvh>,
    ordered: Vec<RtTriangle>,
    /// Power of two the scene is multiplied by before obvhs sees it (rays too; hit distances
    /// are divided by it again). obvhs's CWBVH traversal clamps a child box's entry distance
    /// to an absolute 1e-4 (`cwbvh::node::EPSILON`), so it never reports geometry closer than
    /// 1e-4 units along a ray: a scene 10⁻⁵ units across rendered black, and at 10⁻³ an
    /// occluder within 10% of the sphere's radius of a shadow ray's origin was missed (found
    /// by tests/stress.rs). Scaling every scene up to a diagonal of at least
    /// [`MIN_TRACED_DIAGONAL`] puts that clamp below 1e-7 of the diagonal, under the ray offset
    /// [`EPSILON_REL`]. A power of two multiplies f32 coordinates exactly, and obvhs's build
    /// and intersection tests are invariant under it, so larger scenes (scale 1) are traced
    /// bit for bit as before and smaller ones as if they were larger.
    scale: f32,
    /// Ray offset that keeps a surface point from hitting its own surface: a fixed fraction
    /// of the scene diagonal, so a scaled scene is traced the same way.
    pub epsilon: f32,
}

impl std::fmt::Debug for Bvh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bvh")
            .field("triangles", &self.ordered.len())
            .field("epsilon", &self.epsilon)
            .finish()
    }
}

/// Ray offset as a fraction of the scene diagonal: 2e-5 is about 300 f32 ulps of a
/// coordinate at the scene's extent, far above rounding and far below any feature size.
pub const EPSILON_REL: f32 = 2e-5;

/// The power of two [`Bvh::scale`]: 1 for a diagonal of at least [`MIN_TRACED_DIAGONAL`],
/// else the smallest power of two that brings it there (at most 2¹²⁰, so coordinates stay
/// finite).
fn trace_scale(scene_diagonal: f32) -> f32 {
    let d = f64::from(scene_diagonal);
    if !(d > 0.0) || d >= MIN_TRACED_DIAGONAL {
        return 1.0;
    }
    let e = (MIN_TRACED_DIAGONAL / d).log2().ceil().clamp(0.0, 120.0);
    2f32.powi(e as i32)
}

impl Bvh {
    /// Builds the BVH over every triangle (`medium_build`: obvhs's preset that builds about
    /// as fast as Embree with faster traversal). An empty table gives a BVH that misses.
    #[must_use]
    pub fn build(tris: &TriangleTable, scene_diagonal: f32) -> Self {
        let epsilon = EPSILON_REL * scene_diagonal.max(f32::MIN_POSITIVE);
        let scale = trace_scale(scene_diagonal);
        if tris.is_empty() {
            return Self {
                cwbvh: None,
                ordered: Vec::new(),
                epsilon,
                scale,
            };
        }
        let input: Vec<Triangle> = (0..tris.len())
            .map(|t| Triangle {
                v0: (tris.v0[t] * scale).into(),
                v1: (tris.v1[t] * scale).into(),
                v2: (tris.v2[t] * scale).into(),
            })
            .collect();
        let cwbvh = build_cwbvh_from_tris(&input, BvhBuildParams::medium_build(), &mut Duration::default());
        let ordered = cwbvh
            .primitive_indices
            .iter()
            .map(|&i| RtTriangle::from(&input[i as usize]))
            .collect();
        Self {
            cwbvh: Some(cwbvh),
            ordered,
            epsilon,
            scale,
        }
    }

    /// The closest hit along `origin + t dir`, `t` in `(0, tmax)`.
    #[must_use]
    pub fn closest_hit(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<Hit> {
        let bvh = self.cwbvh.as_ref()?;
        let ray = Ray::new((origin * self.scale).into(), dir.into(), 0.0, tmax * self.scale);
        let mut hit = RayHit::none();
        if bvh.ray_traverse(ray, &mut hit, |r, id| self.ordered[id].intersect(r)) {
            Some(Hit {
                tri: bvh.primitive_indices[hit.primitive_id as usize],
                t: hit.t / self.scale,
            })
        } else {
            None
        }
    }

    /// True if nothing lies along `origin + t dir` for `t` in `(0, tmax)`.
    #[inline]
    #[must_use]
    pub fn unoccluded(&self, origin: Vec3, dir: Vec3, tmax: f32) -> bool {
        // With no hint this is the plain traversal.
        let mut none = NO_HINT;
        self.unoccluded_hinted(origin, dir, tmax, &mut none)
    }

    /// [`Self::unoccluded`], testing first the triangle that blocked the caller's previous
    /// ray (`hint`, [`NO_HINT`] for none; updated to this ray's blocker when traversal finds
    /// one). Shadow rays from one point to many lights, or of one block of samples, are
    /// often blocked by the same triangle, and a blocked ray then costs one triangle test
    /// instead of a traversal. The answer is the traversal's: a hinted triangle counts only
    /// where the traversal would find it too (hit at `t ≥` [`HINT_T_MIN`], inside the
    /// segment), and every other ray is traversed.
    #[inline]
    #[must_use]
    pub fn unoccluded_hinted(&self, origin: Vec3, dir: Vec3, tmax: f32, hint: &mut u32) -> bool {
        let Some(bvh) = self.cwbvh.as_ref() else {
            return true;
        };
        if !(tmax > 0.0) {
            return true;
        }
        let ray = Ray::new(
            Vec3A::from(origin * self.scale),
            Vec3A::from(dir),
            0.0,
            tmax * self.scale,
        );
        if let Some(tri) = self.ordered.get(*hint as usize) {
            let t = tri.intersect(&ray);
            if t >= HINT_T_MIN && t < ray.tmax {
                return false;
            }
        }
        let mut blocker = NO_HINT;
        let miss = bvh.ray_traverse_miss(ray, |r, id| {
            let t = self.ordered[id].intersect(r);
            if t < r.tmax {
                blocker = id as u32;
            }
            t
        });
        if blocker != NO_HINT {
            *hint = blocker;
        }
        miss
    }

    /// Occlusion of a batch: writes 1 (visible) or 0 (blocked) per ray into `visible`.
    /// Runs in parallel chunks; the result does not depend on the thread count.
    pub fn visibility_batch(&self, rays: &ShadowRays, visible: &mut [u8]) {
        assert_eq!(rays.len(), visible.len(), "one visibility entry per shadow ray");
        // Chunks of 1024 rays: enough work per rayon task that scheduling is negligible.
        const CHUNK: usize = 1024;
        visible.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
            let base = c * CHUNK;
            for (j, v) in out.iter_mut().enumerate() {
                let r = base + j;
                let o = Vec3::new(rays.ox[r], rays.oy[r], rays.oz[r]);
                let d = Vec3::new(rays.dx[r], rays.dy[r], rays.dz[r]);
                *v = u8::from(self.unoccluded(o, d, rays.tmax[r]));
            }
        });
    }

    /// A shadow ray from surface point `x` (normal `n`, either orientation) to point `y`
    /// (normal `ny`, zero for a point light): both ends are pushed off their surfaces by
    /// [`Self::epsilon`] toward each other. Returns `(origin, dir, tmax)`.
    #[inline]
    #[must_use]
    pub fn segment(&self, x: Vec3, n: Vec3, y: Vec3, ny: Vec3) -> (Vec3, Vec3, f32) {
        let e = self.epsilon;
        let to = y - x;
        let o = x + n * (e * n.dot(to).signum());
        let t = y - ny * (e * ny.dot(to).signum());
        let d = t - o;
        let len = d.length();
        if len <= e {
            // The two points touch: nothing can lie between them.
            return (o, Vec3::Z, 0.0);
        }
        (o, d / len, len - e)
    }

    /// A shadow ray from surface point `x` toward a direction `w` at infinity.
    #[inline]
    #[must_use]
    pub fn toward(&self, x: Vec3, n: Vec3, w: Vec3) -> (Vec3, Vec3, f32) {
        let o = x + n * (self.epsilon * n.dot(w).signum());
        (o, w, f32::INFINITY)
    }

    /// Number of triangles.
    #[must_use]
    pub fn len(&self) -> usize {
        self.ordered.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.ordered.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad_table() -> TriangleTable {
        let mut t = TriangleTable::default();
        let a = Vec3::new(-1.0, 0.0, -1.0);
        let b = Vec3::new(1.0, 0.0, -1.0);
        let c = Vec3::new(1.0, 0.0, 1.0);
        let d = Vec3::new(-1.0, 0.0, 1.0);
        t.push(a, c, b, 0);
        t.push(a, d, c, 0);
        t
    }

    #[test]
    fn bvh_hinted_occlusion_matches_traversal_for_any_hint() {
        // A soup of random triangles (small and large) at three scales, segments between
        // random points; the hint is carried from ray to ray as the stages do, or random.
        for scale in [1.0f32, 1e-5, 1e4] {
            let mut r = crate::rng::Rng::new(9, 0, 0);
            let p = |r: &mut crate::rng::Rng| Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * scale;
            let mut t = TriangleTable::default();
            for k in 0..300 {
                let a = p(&mut r);
                let size = if k % 10 == 0 { 0.5 } else { 0.05 };
                let (b, c) = (
                    a + (p(&mut r) - 0.5 * scale) * size,
                    a + (p(&mut r) - 0.5 * scale) * size,
                );
                t.push(a, b, c, 0);
            }
            let bvh = Bvh::build(&t, scale * 3f32.sqrt());
            let mut carried = NO_HINT;
            let (mut blocked, mut n) = (0, 0);
            for _ in 0..4000 {
                let (x, y) = (p(&mut r), p(&mut r));
                let (o, d, tmax) = bvh.segment(x, Vec3::Z, y, Vec3::ZERO);
                let want = bvh.unoccluded(o, d, tmax);
                let mut random = (r.next_f32() * 300.0) as u32;
                assert_eq!(bvh.unoccluded_hinted(o, d, tmax, &mut carried), want);
                assert_eq!(bvh.unoccluded_hinted(o, d, tmax, &mut random), want);
                blocked += usize::from(!want);
                n += 1;
            }
            // Both outcomes are exercised: the soup blocks some segments, not all.
            assert!(blocked > n / 20 && blocked < n - n / 20, "{blocked} of {n} blocked");
        }
    }

    #[test]
    fn bvh_closest_hit_finds_quad() {
        let bvh = Bvh::build(&quad_table(), 2.0);
        let h = bvh
            .closest_hit(Vec3::new(0.2, 1.0, 0.1), Vec3::NEG_Y, f32::INFINITY)
            .unwrap();
        assert!((h.t - 1.0).abs() < 1e-6);
        assert!(
            bvh.closest_hit(Vec3::new(2.0, 1.0, 0.0), Vec3::NEG_Y, f32::INFINITY)
                .is_none()
        );
    }

    #[test]
    fn bvh_tiny_scene_finds_hits_closer_than_obvhs_clamp() {
        // A quad 2e-5 across, hit from 1e-5 above: closer than obvhs's absolute 1e-4 clamp on
        // box entry distances, which made the whole quad invisible before the trace scale.
        let mut t = TriangleTable::default();
        for (a, b, c) in [
            (
                Vec3::new(-1.0, 0.0, -1.0),
                Vec3::new(1.0, 0.0, 1.0),
                Vec3::new(1.0, 0.0, -1.0),
            ),
            (
                Vec3::new(-1.0, 0.0, -1.0),
                Vec3::new(-1.0, 0.0, 1.0),
                Vec3::new(1.0, 0.0, 1.0),
            ),
        ] {
            t.push(a * 1e-5, b * 1e-5, c * 1e-5, 0);
        }
        let bvh = Bvh::build(&t, 2.83e-5);
        let h = bvh
            .closest_hit(Vec3::new(2e-6, 1e-5, 1e-6), Vec3::NEG_Y, f32::INFINITY)
            .expect("the quad is hit");
        assert!((h.t - 1e-5).abs() < 1e-11, "t = {}", h.t);
        assert!(!bvh.unoccluded(Vec3::new(2e-6, 1e-5, 1e-6), Vec3::NEG_Y, 2e-5));
        assert!(bvh.unoccluded(Vec3::new(2e-6, 1e-5, 1e-6), Vec3::NEG_Y, 0.5e-5));
    }

    #[test]
    fn bvh_trace_scale_is_a_power_of_two_reaching_the_minimum_diagonal() {
        assert_eq!(trace_scale(2000.0), 1.0);
        assert_eq!(trace_scale(1024.0), 1.0);
        assert_eq!(trace_scale(1000.0), 2.0);
        assert_eq!(trace_scale(1.0), 1024.0);
        assert_eq!(trace_scale(0.0), 1.0);
        for d in [1e-30f32, 1e-6, 3e-3, 0.7, 57.0] {
            let s = trace_scale(d);
            assert_eq!(s.to_bits() & 0x007f_ffff, 0, "{d}: {s} is not a power of two");
            assert!(
                f64::from(d) * f64::from(s) >= MIN_TRACED_DIAGONAL
                    && f64::from(d) * f64::from(s) < 2.0 * MIN_TRACED_DIAGONAL
            );
        }
    }

    #[test]
    fn bvh_empty_scene_misses_everything() {
        let bvh = Bvh::build(&TriangleTable::default(), 1.0);
        assert!(bvh.closest_hit(Vec3::ZERO, Vec3::X, 1.0).is_none());
        assert!(bvh.unoccluded(Vec3::ZERO, Vec3::X, 1.0));
    }

    #[test]
    fn bvh_visibility_batch_matches_single_queries() {
        let bvh = Bvh::build(&quad_table(), 2.0);
        let mut rays = ShadowRays::default();
        for i in 0..3000 {
            // Offsets of 0.05 keep every ray off the quad's edges at x = ±1.
            let x = (i % 50) as f32 / 10.0 - 2.45;
            rays.push(Vec3::new(x, 1.0, 0.0), Vec3::NEG_Y, if i % 3 == 0 { 0.5 } else { 2.0 });
        }
        let mut v = vec![0u8; rays.len()];
        bvh.visibility_batch(&rays, &mut v);
        for r in 0..rays.len() {
            let expect = bvh.unoccluded(Vec3::new(rays.ox[r], rays.oy[r], rays.oz[r]), Vec3::NEG_Y, rays.tmax[r]);
            assert_eq!(v[r] == 1, expect);
            let x = rays.ox[r];
            let blocked = rays.tmax[r] > 1.0 && x.abs() < 1.0;
            assert_eq!(v[r] == 0, blocked, "ray {r} at x = {x}");
        }
    }
}
