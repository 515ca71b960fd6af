//! Where an object's irradiance points go: its surface is cut into planar patches (single
//! triangles, or two coplanar triangles that form a parallelogram, as every quad and box face
//! is), the object's N points are shared among the patches by systematic sampling of their
//! area, and on each patch they are laid out in rows about one spacing apart, with about one
//! spacing between neighbours along a row, in the patch's own metric.
//!
//! Why rows in the surface's metric: a lattice in a unit square mapped onto a triangle (the
//! square-root map) keeps its density but not its shape. Its cells are stretched up to several
//! times the spacing in one direction, so the sum `Σ A_i R_d` at a shading point is as
//! uneven as a sum over points that far apart (measured on the slab at 1 z_r: up to 3.6% in
//! blue at the centre, 2.8% off the quad's diagonal). And a quad made of two
//! independently filled triangles has a seam along its diagonal where the two lattices meet
//! with a gap of anywhere between 0 and 2 spacings. Rows across the whole parallelogram
//! remove the seam; rows of nearly square cells remove the stretching.
//!
//! Unbiasedness. Point j of a patch with m points and n rows lies at area fraction
//! `c_j = (j + ξ)/m` (ξ uniform, shared), which picks its row r (rows are strips of the patch
//! bounded by lines parallel to its row edge, row r holding the fractions [F_r, F_{r+1})).
//! Within its row it lies on the line at area fraction `F_r + t (F_{r+1} − F_r)` (t uniform,
//! shared by the row) and at `x = (k + s_r)/m_r` along that line (k its index within the row,
//! m_r the row's count, `s_r = frac(s + r φ)` with s uniform). Over ξ the row is r with
//! probability `F_{r+1} − F_r`; given the row, t makes the line's position follow the
//! strip's area density and s makes x uniform along it. So every point is marginally uniform
//! over the patch, and, with the patches chosen the same way over the object, over the object:
//! `Σ (A_o/N) f(x_i)` is unbiased for `∫ f dA`, as before.
//!
//! Curved meshes. A mesh triangle at its object's spacing holds a few points, so its rows are
//! short and meet the neighbouring triangles' rows at seams. Unbiasedness still holds, but at
//! one z_r the sum at a single shading point is noisy: on a 40 mm marble icosphere (level 4,
//! ~25 points per triangle) `Σ A_i rd_point` is within 6% of R_d,total at every one of 40
//! shading points, with a mean within 0.7% (the test below), against 0.24% on the slab's
//! parallelograms. A blue-noise set across triangle edges (weighted sample elimination,
//! Yuksel 2015, "Sample Elimination for Generating Poisson Disk Sample Sets", Computer
//! Graphics Forum 34(2); with up to 6 Lloyd steps) was tried and measured worse: 7–10% worst on
//! that sphere, and fewer pixels of the bunny within 2% of 16× the points (41% against 45.5%).
//! It is in the branch history of this file's git log, not in the code.
//!
//! Weights. What a mesh needs is not a better spread but the right weight per point: with
//! `A_o/N` for every point, a point that a seam left with a neighbour at 0.3 h counts as much as
//! one that borders a gap of 2 h. [`voronoi_areas`] gives each point its Voronoi cell's area
//! among the object's points, in its tangent plane, as its weight; the near-field kernel keeps
//! the nominal `A_o/N` as its disc (one kernel per object, which the R_d bound needs). On the
//! 40 mm icosphere the worst of 40 shading points fell from 4.3–5.9% to 0.6–1.0% (the test
//! below), and on the shipped bunny at 1 z_r the pixels within 2% of 16× the points rose from
//! 51% to 81% (median 1.9% → 0.9%), and to 90% (median 0.79%, worst 24% → 5.5%) once cells
//! also end at the mesh's sharp edges ([`open_edges`]).
//! The sum is no longer exactly unbiased for the surface integral (the cells are measured in
//! tangent planes, capped at [`MAX_CELL`] nominal areas and scaled together so that they add up
//! to the object's area, as the equal weights did), but it converges to it, and on
//! the rows of a flat patch the cells are the rows' own cells, so flat faces keep their
//! accuracy.

use glam::{DVec3, Vec3};

use crate::rng::Rng;
use crate::scene::World;
use crate::stages::sampling::build_cdf;
use crate::tables::cache::WordMap;

/// Golden-ratio shift between consecutive rows, so that neighbouring rows do not line up
/// (a rank-1 lattice in row units).
const ROW_SHIFT: f64 = 0.618_033_988_749_894_9;

/// A planar patch: points `o + η w + x (1 − τ η) u` for `x, η ∈ [0, 1)`, with τ = 0 (a
/// parallelogram) or 1 (a triangle with its base `u`).
#[derive(Debug, Clone, Copy)]
struct Patch {
    o: DVec3,
    u: DVec3,
    w: DVec3,
    triangle: bool,
    /// The triangle table rows: `[t, t]` for a triangle; for a parallelogram `t` holds the
    /// half `x + η ≤ 1`, the second one the rest.
    tris: [usize; 2],
    area: f64,
}

impl Patch {
    fn point(&self, x: f64, eta: f64) -> DVec3 {
        let tau = if self.triangle { 1.0 } else { 0.0 };
        self.o + eta * self.w + (x * (1.0 - tau * eta)) * self.u
    }

    /// Fraction of the patch's area below height η.
    fn cdf(&self, eta: f64) -> f64 {
        if self.triangle {
            1.0 - (1.0 - eta) * (1.0 - eta)
        } else {
            eta
        }
    }

    fn inverse_cdf(&self, f: f64) -> f64 {
        let f = f.clamp(0.0, 1.0);
        if self.triangle { 1.0 - (1.0 - f).sqrt() } else { f }
    }

    /// The patch's extent across its rows, `|u × w| / |u|`.
    fn height(&self) -> f64 {
        let l = self.u.length();
        if l > 0.0 {
            self.u.cross(self.w).length() / l
        } else {
            0.0
        }
    }

    fn tri_of(&self, x: f64, eta: f64) -> usize {
        if self.triangle || x + eta <= 1.0 {
            self.tris[0]
        } else {
            self.tris[1]
        }
    }
}

fn dvec(v: Vec3) -> DVec3 {
    DVec3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// A triangle as a patch, its longest edge as the base: the first edge within 1e-3 of the
/// longest, so that f32 rounding (1e-7) of a scaled or moved copy of the scene never picks
/// another base for a nearly equilateral triangle (the images must not depend on the scale).
fn triangle_patch(world: &World, t: usize) -> Patch {
    let p = [world.tris.v0[t], world.tris.v1[t], world.tris.v2[t]].map(dvec);
    let len = |i: usize| (p[(i + 1) % 3] - p[i]).length_squared();
    let longest = len(0).max(len(1)).max(len(2));
    let best = (0..3).find(|&i| len(i) >= (1.0 - 1e-3) * longest).unwrap_or(0);
    let (b0, b1, apex) = (p[best], p[(best + 1) % 3], p[(best + 2) % 3]);
    Patch {
        o: b0,
        u: b1 - b0,
        w: apex - b0,
        triangle: true,
        tris: [t, t],
        area: f64::from(world.tris.area[t]),
    }
}

/// Triangles `a` and `b` as one parallelogram, if they share an edge (bit-identical
/// vertices, as the quad and box primitives and indexed meshes give), face the same way and
/// their two other corners complete a parallelogram (to f32 rounding).
fn parallelogram(world: &World, a: usize, b: usize) -> Option<Patch> {
    let tris = &world.tris;
    let (ta, tb) = (
        [tris.v0[a], tris.v1[a], tris.v2[a]],
        [tris.v0[b], tris.v1[b], tris.v2[b]],
    );
    if !(tris.area[a] > 0.0 && tris.area[b] > 0.0) || tris.normal[a].dot(tris.normal[b]) < 1.0 - 1e-6 {
        return None;
    }
    let shared: Vec<Vec3> = ta.iter().copied().filter(|v| tb.contains(v)).collect();
    if shared.len() != 2 {
        return None;
    }
    let lone_a = dvec(*ta.iter().find(|v| !shared.contains(v))?);
    let lone_b = dvec(*tb.iter().find(|v| !shared.contains(v))?);
    let (s0, s1) = (dvec(shared[0]), dvec(shared[1]));
    let scale = (s0 - s1).length().max((lone_a - lone_b).length());
    // f32 vertices of a parallelogram built in f64 are each within 6e-8 relative of the
    // scene's extent; 1e-5 of the patch's own diagonal allows for that on patches down to
    // about 1% of the scene.
    if (lone_a + lone_b - s0 - s1).length() > 1e-5 * scale {
        return None;
    }
    let (mut u, mut w) = (s0 - lone_a, s1 - lone_a);
    if w.length_squared() > u.length_squared() {
        std::mem::swap(&mut u, &mut w);
    }
    Some(Patch {
        o: lone_a,
        u,
        w,
        triangle: false,
        tris: [a, b],
        area: f64::from(tris.area[a]) + f64::from(tris.area[b]),
    })
}

/// The object's patches in triangle order: consecutive triangles that form a parallelogram
/// are one patch.
fn patches(world: &World, o: usize) -> Vec<Patch> {
    let obj = &world.objects[o];
    let (first, end) = (obj.first_tri as usize, (obj.first_tri + obj.tri_count) as usize);
    let mut out = Vec::new();
    let mut t = first;
    while t < end {
        if t + 1 < end
            && let Some(p) = parallelogram(world, t, t + 1)
        {
            out.push(p);
            t += 2;
        } else {
            out.push(triangle_patch(world, t));
            t += 1;
        }
    }
    out
}

/// Lays `m` points on `patch` in rows (module doc), appending position and shading normal.
fn fill_patch(world: &World, patch: &Patch, m: usize, rng: &mut Rng, out: &mut Vec<(Vec3, Vec3)>) {
    let (xi, t, s) = (rng.next_f64(), rng.next_f64(), rng.next_f64());
    let spacing = (patch.area / m as f64).sqrt();
    let rows = if spacing > 0.0 {
        ((patch.height() / spacing).round() as usize).clamp(1, m)
    } else {
        1
    };
    let bound = |r: usize| patch.cdf(r as f64 / rows as f64);
    let mut j = 0usize;
    for r in 0..rows {
        let (lo, hi) = (bound(r), if r + 1 == rows { 1.0 } else { bound(r + 1) });
        let start = j;
        while j < m && (r + 1 == rows || (j as f64 + xi) / (m as f64) < hi) {
            j += 1;
        }
        let count = j - start;
        if count == 0 {
            continue;
        }
        let eta = patch.inverse_cdf(lo + t * (hi - lo));
        let shift = (s + r as f64 * ROW_SHIFT).fract();
        for k in 0..count {
            let x = (k as f64 + shift) / count as f64;
            let p = patch.point(x, eta);
            let p = Vec3::new(p.x as f32, p.y as f32, p.z as f32);
            let n = world.tris.shading_normal_at(patch.tri_of(x, eta), p);
            out.push((p, n));
        }
    }
    debug_assert_eq!(j, m);
}

/// Generates the `n` points of object `o` (before culling): patches by systematic sampling
/// of their area (one ξ per object, so each gets its expected count to within one), then
/// rows on each. Random numbers come from `rng` in patch order, so the result does not depend
/// on threads.
pub(crate) fn generate_object(world: &World, o: usize, n: usize, rng: &mut Rng, out: &mut Vec<(Vec3, Vec3)>) {
    let patches = patches(world, o);
    let Some(cdf) = build_cdf(patches.iter().map(|p| p.area)) else {
        return;
    };
    let xi = rng.next_f64();
    let mut j = 0usize;
    for (k, patch) in patches.iter().enumerate() {
        let start = j;
        while j < n && (j as f64 + xi) / (n as f64) < cdf[k + 1] {
            j += 1;
        }
        if j > start {
            fill_patch(world, patch, j - start, rng, out);
        }
    }
    // Rounding of (j + ξ)/n against the last CDF entry (exactly 1) can leave none behind.
    debug_assert_eq!(j, n);
}

/// The area each of object `o`'s points stands for: its Voronoi cell among the object's
/// points, measured in its own tangent plane (module doc, "Weights"). The cell starts as a
/// square of half-width `3 h` (h the nominal spacing), and is clipped by the bisector of every
/// neighbour within `3 h` that faces the same way, and by every open or sharp edge of the mesh
/// within that reach ([`open_edges`]), so that a cell ends at the surface's boundary and at a
/// box's edges; the cells are then scaled to add up to the object's area.
pub(crate) fn voronoi_areas(world: &World, o: usize, points: &[(Vec3, Vec3)]) -> Vec<f32> {
    use glam::{DVec2, IVec3};
    use rayon::prelude::*;
    let n = points.len();
    let total = world.objects[o].area;
    if n == 0 || !(total > 0.0) {
        return vec![0.0; n];
    }
    let nominal = total / n as f64;
    let reach = (3.0 * nominal.sqrt()) as f32;
    let cap = MAX_CELL * nominal;
    let cell = |p: Vec3| (p / reach).floor().as_ivec3();
    let mut grid: WordMap<IVec3, Vec<u32>> = WordMap::default();
    for (k, (p, _)) in points.iter().enumerate() {
        grid.entry(cell(*p)).or_default().push(k as u32);
    }
    let edges = open_edges(world, o);
    let mut edge_grid: WordMap<IVec3, Vec<u32>> = WordMap::default();
    for (e, (a, b)) in edges.iter().enumerate() {
        let (lo, hi) = (cell(a.min(*b)), cell(a.max(*b)));
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    edge_grid.entry(IVec3::new(x, y, z)).or_default().push(e as u32);
                }
            }
        }
    }
    let cells: Vec<f64> = points
        .par_iter()
        .enumerate()
        .map(|(k, &(p, nrm))| {
            let nrm = nrm.normalize_or(Vec3::Z);
            let (t1, t2) = nrm.any_orthonormal_pair();
            let plane = |d: Vec3| DVec2::new(f64::from(d.dot(t1)), f64::from(d.dot(t2)));
            // A neighbour bounds the cell only if it lies on the same sheet of surface: facing
            // within 60° the same way, and within 45° of the tangent plane (a point across a
            // fold or on the far side of a thin part is near in space, not along the surface).
            let near_plane =
                |d: Vec3, qn: Vec3| qn.dot(nrm) >= 0.5 * qn.length() && d.dot(nrm).abs() <= 0.7 * d.length();
            let r = f64::from(reach);
            let mut poly = vec![
                DVec2::new(-r, -r),
                DVec2::new(r, -r),
                DVec2::new(r, r),
                DVec2::new(-r, r),
            ];
            let mut scratch = Vec::with_capacity(16);
            let c = cell(p);
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let at = c + IVec3::new(dx, dy, dz);
                        for &q in grid.get(&at).map_or(&[][..], Vec::as_slice) {
                            let (qp, qn) = points[q as usize];
                            let d = qp - p;
                            if q as usize == k || !near_plane(d, qn) || d.length_squared() >= reach * reach {
                                continue;
                            }
                            let v = plane(d);
                            // Keep x·v ≤ |v|²/2 (the side of the bisector this point is on).
                            clip(&mut poly, &mut scratch, v, 0.5 * v.length_squared());
                        }
                        for &e in edge_grid.get(&at).map_or(&[][..], Vec::as_slice) {
                            let (ea, eb) = edges[e as usize];
                            let (da, db) = (ea - p, eb - p);
                            let closest = {
                                let ab = db - da;
                                let t = (-da.dot(ab) / ab.length_squared().max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
                                da + t * ab
                            };
                            if closest.length_squared() >= reach * reach
                                || closest.dot(nrm).abs() > 0.7 * closest.length()
                            {
                                continue;
                            }
                            let (a2, b2) = (plane(da), plane(db));
                            // The edge's line in the plane; keep the side the point (origin) is
                            // on. An edge through the point itself bounds nothing.
                            let nrm2 = (b2 - a2).perp();
                            let off = nrm2.dot(a2);
                            if off.abs() > 1e-9 * r * r {
                                let (v, c) = if off > 0.0 { (nrm2, off) } else { (-nrm2, -off) };
                                clip(&mut poly, &mut scratch, v, c);
                            }
                        }
                    }
                }
            }
            let m = poly.len();
            let twice: f64 = (0..m).map(|a| poly[a].perp_dot(poly[(a + 1) % m])).sum();
            // The point itself is inside every half-plane, so a cell is never empty; the floor
            // only keeps a sliver between near-duplicate points a positive area in f32.
            (0.5 * twice.abs()).clamp(MIN_CELL * nominal, cap)
        })
        .collect();
    // The cells, scaled together to the object's area: where no neighbour bounds a cell (an
    // object of a few points, or one whose points all face apart) the cap, not the surface,
    // sets it, and an object of 4 points on a sphere would otherwise stand for twice its area.
    // On a mesh at its spacing the scale is within a few 1e-4 of 1 (the icosphere: 0.9998).
    let sum: f64 = cells.iter().sum();
    let scale = if sum > 0.0 { total / sum } else { 0.0 };
    cells.iter().map(|a| (a * scale) as f32).collect()
}

/// Largest area a point stands for, in units of its object's nominal `A_o/N`. Where the
/// surface turns away within a few spacings (an ear's tip, a sharp edge) the tangent plane
/// holds no neighbour on that side and the cell runs out to the square; a cell of the rows
/// on a flat patch is within ~20% of the nominal area. Measured (bunny, 32², 1 zr, against
/// 16× the points): without a cap the ear tips were 26–48% too bright.
const MAX_CELL: f64 = 2.0;

/// Smallest area a point stands for, in nominal areas (module doc, "Weights").
const MIN_CELL: f64 = 1e-3;

/// Clips the convex polygon `poly` to the half-plane `x·v ≤ c`.
fn clip(poly: &mut Vec<glam::DVec2>, scratch: &mut Vec<glam::DVec2>, v: glam::DVec2, c: f64) {
    scratch.clear();
    let m = poly.len();
    for a in 0..m {
        let (pa, pb) = (poly[a], poly[(a + 1) % m]);
        let (fa, fb) = (pa.dot(v) - c, pb.dot(v) - c);
        if fa <= 0.0 {
            scratch.push(pa);
        }
        if (fa < 0.0 && fb > 0.0) || (fa > 0.0 && fb < 0.0) {
            scratch.push(pa + (pb - pa) * (fa / (fa - fb)));
        }
    }
    std::mem::swap(poly, scratch);
}

/// The edges of object `o`'s mesh that end a cell: open edges (of one triangle), edges of
/// three or more, and creases, where two triangles' normals are more than 60° apart (the
/// same test that keeps a neighbour out of a cell), such as a box's edges. Bit-identical
/// vertices identify an edge, as indexed meshes and the primitives give.
fn open_edges(world: &World, o: usize) -> Vec<(Vec3, Vec3)> {
    let obj = &world.objects[o];
    let tris = &world.tris;
    let key = |v: Vec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
    // Per edge (its two vertices' bits, in order): how many triangles use it, whether two of
    // them meet at a crease, the first one's normal, and the edge.
    type EdgeKey = ([u32; 3], [u32; 3]);
    struct Use {
        count: u32,
        crease: bool,
        normal: Vec3,
        a: Vec3,
        b: Vec3,
    }
    let mut uses: std::collections::HashMap<EdgeKey, Use> = std::collections::HashMap::new();
    for t in obj.first_tri as usize..(obj.first_tri + obj.tri_count) as usize {
        let v = [tris.v0[t], tris.v1[t], tris.v2[t]];
        let n = tris.normal[t];
        for e in 0..3 {
            let (a, b) = (v[e], v[(e + 1) % 3]);
            let (ka, kb) = (key(a), key(b));
            let k = if ka <= kb { (ka, kb) } else { (kb, ka) };
            let u = uses.entry(k).or_insert(Use {
                count: 0,
                crease: false,
                normal: n,
                a,
                b,
            });
            u.count += 1;
            u.crease |= u.normal.dot(n) < 0.5 * u.normal.length() * n.length();
        }
    }
    let mut out: Vec<(Vec3, Vec3)> = uses
        .into_values()
        .filter(|u| u.count != 2 || u.crease)
        .map(|u| (u.a, u.b))
        .collect();
    // HashMap order is random: sort so the edge list, and so the grid, is the same every run.
    out.sort_by(|x, y| {
        let f = |p: &(Vec3, Vec3)| [p.0.x, p.0.y, p.0.z, p.1.x, p.1.y, p.1.z];
        f(x).partial_cmp(&f(y)).unwrap_or(std::cmp::Ordering::Equal)
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Overrides, load_scene_str};

    fn world(shape: &str, seed: u64) -> World {
        let text = format!(
            "[render]\nwidth = 4\nheight = 4\nseed = {seed}\n[camera]\neye = [0, 0, 30]\ntarget = [0, 0, 0]\n\
             [[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"marble\"\n\
             [[shapes]]\n{shape}\nmaterial = \"m\"\n"
        );
        load_scene_str(&text, std::path::Path::new("placement.toml"), &Overrides::default()).expect("scene")
    }

    #[test]
    fn voronoi_cells_add_up_to_the_area_at_any_count() {
        // From a handful of points, where no neighbour bounds a cell (their normals face
        // apart) and the cap alone would make 4 points stand for twice the sphere, to a
        // dense set. Every cell is positive and the cells add up to the object's area (f32
        // cells summed in f64: 1e-6).
        for (shape, n) in [
            ("sphere = { radius = 2 }", 4),
            ("sphere = { radius = 2 }", 5000),
            ("quad = { normal = [0, 0, 1], size = [10, 10] }", 3),
        ] {
            let w = world(shape, 2);
            let mut out = Vec::new();
            generate_object(&w, 0, n, &mut Rng::new(7, 0, 0), &mut out);
            let cells = voronoi_areas(&w, 0, &out);
            assert_eq!(cells.len(), n);
            assert!(cells.iter().all(|a| *a > 0.0), "{shape} n {n}");
            let sum: f64 = cells.iter().map(|a| f64::from(*a)).sum();
            let area = w.objects[0].area;
            assert!((sum / area - 1.0).abs() <= 1e-6, "{shape} n {n}: {sum} vs {area}");
        }
    }

    #[test]
    fn patches_of_a_box_are_its_six_faces_as_parallelograms() {
        let w = world("box = { min = [-5, -1, -3], max = [5, 1, 3] }", 1);
        let p = patches(&w, 0);
        assert_eq!(p.len(), 6, "12 triangles pair into 6 faces");
        for q in &p {
            assert!(!q.triangle);
            // A face's area is its two triangles' (f32 areas summed): 1e-6 relative.
            let side = q.u.cross(q.w).length();
            assert!((side - q.area).abs() <= 1e-6 * q.area, "{side} vs {}", q.area);
        }
    }

    #[test]
    fn points_on_a_quad_are_exact_in_count_inside_and_evenly_spaced() {
        for seed in 1..=4 {
            let w = world("quad = { normal = [0, 0, 1], size = [10, 10] }", seed);
            // 397 points: not a square number, so the rows hold 19 or 20 points.
            let n = 397;
            let mut rng = Rng::new(seed, 0, 0);
            let mut out = Vec::new();
            generate_object(&w, 0, n, &mut rng, &mut out);
            assert_eq!(out.len(), n);
            let h = (100.0f32 / n as f32).sqrt();
            let (mut min_nn, mut max_nn) = (f32::INFINITY, 0.0f32);
            for (i, (p, nrm)) in out.iter().enumerate() {
                // Inside the square (re-centred at the origin) to f32 rounding, on its plane.
                assert!(
                    p.x.abs() <= 5.0 + 1e-5 && p.y.abs() <= 5.0 + 1e-5 && p.z.abs() <= 1e-5,
                    "{p}"
                );
                assert!((nrm.z - 1.0).abs() < 1e-6);
                let nn = out
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != i)
                    .map(|(_, (q, _))| q.distance(*p))
                    .fold(f32::INFINITY, f32::min);
                min_nn = min_nn.min(nn);
                max_nn = max_nn.max(nn);
            }
            // Rows h apart, h/(19..20)·20 along a row, neighbouring rows shifted by 0.618 of
            // that: every point's nearest neighbour is between 0.9 h and 1.1 h away. The square
            // lattice mapped onto the two triangles (the placement this replaced) has pairs
            // closer than 0.3 h and holes wider than 2 h, and so does any random placement.
            assert!(
                min_nn >= 0.9 * h && max_nn <= 1.1 * h,
                "seed {seed}: {min_nn} .. {max_nn}, h = {h}"
            );
        }
    }

    #[test]
    fn points_on_a_triangle_are_inside_it_and_centred_on_its_centroid() {
        // The icosphere: no two triangles form a parallelogram, so every patch is a triangle.
        let w = world("sphere = { radius = 2 }", 3);
        let p = patches(&w, 0);
        assert_eq!(p.len() as u32, w.objects[0].tri_count);
        assert!(p.iter().all(|q| q.triangle));
        let tri = p[0];
        let t = tri.tris[0];
        let (a, b, c) = (dvec(w.tris.v0[t]), dvec(w.tris.v1[t]), dvec(w.tris.v2[t]));
        let centroid = (a + b + c) / 3.0;
        let scale = (b - a).length().max((c - a).length());
        // Marginal uniformity: the mean of many fills of 3 points is the centroid. A fill's mean
        // lies within the longest edge of it, so over 4,000 independent fills the standard
        // error is at most scale/sqrt(4000) ≈ 0.016 scale (in fact about a quarter of that:
        // points spread ~scale/4); 0.04 scale is 2.5 of the crude bound, ~10 of the actual.
        let fills = 4000;
        let mut sum = DVec3::ZERO;
        let mut rng = Rng::new(5, 0, 0);
        for _ in 0..fills {
            let mut one = Vec::new();
            fill_patch(&w, &tri, 3, &mut rng, &mut one);
            assert_eq!(one.len(), 3);
            for (q, _) in one {
                let q = dvec(q);
                // Inside: the three sub-triangle areas add up to the triangle's (to rounding).
                let whole = (b - a).cross(c - a).length();
                let parts =
                    (b - q).cross(c - q).length() + (c - q).cross(a - q).length() + (a - q).cross(b - q).length();
                assert!(parts <= whole * (1.0 + 1e-4), "{q} outside: {parts} > {whole}");
                sum += q;
            }
        }
        let mean = sum / f64::from(3 * fills);
        assert!((mean - centroid).length() <= 0.04 * scale, "{mean} vs {centroid}");
    }

    /// `Σ A_i rd_point` at 40 shading points (triangle centroids spread over the mesh) on a
    /// 40 mm marble sphere at a spacing of 1 z_r (blue), relative to R_d,total: the worst and
    /// the mean error per channel. R_d at chord distance summed over a sphere is exactly the
    /// plane integral out to r = 2R = 80 mm, beyond marble's tail radius (34 mm), so R_d,total
    /// is the expectation up to the 10⁻³ tail and the tessellation.
    fn sphere_sum(seed: u64) -> ([f64; 3], [f64; 3]) {
        let text = format!(
            "[render]\nwidth = 4\nheight = 4\nseed = {seed}\n[camera]\neye = [0, 0, 300]\ntarget = [0, 0, 0]\n\
             [[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"marble\"\nmm_per_unit = 1.0\n\
             [[shapes]]\nsphere = {{ radius = 40 }}\nmaterial = \"m\"\n"
        );
        let w = load_scene_str(&text, std::path::Path::new("placement.toml"), &Overrides::default()).expect("scene");
        let crate::scene::MaterialKind::Translucent { dipole, .. } = &w.materials[0].kind else {
            panic!("marble is translucent")
        };
        let zr = dipole.z_r_f64.iter().copied().fold(f64::INFINITY, f64::min);
        let n = (w.objects[0].area / (zr * zr)).ceil() as usize;
        let mut rng = Rng::new(seed, 0, 0);
        let mut out = Vec::new();
        generate_object(&w, 0, n, &mut rng, &mut out);
        assert_eq!(out.len(), n);
        // Weights: the Voronoi cells; the kernel's disc: the nominal area, as the irradiance
        // stage gives them.
        let areas = voronoi_areas(&w, 0, &out);
        let kernel = (w.objects[0].area / n as f64) as f32;
        let want = dipole.total_reflectance();
        let (mut worst, mut mean) = ([0.0f64; 3], [0.0f64; 3]);
        let shading = 40;
        for k in 0..shading {
            let t = (k * 127) % w.tris.len();
            let x = (w.tris.v0[t] + w.tris.v1[t] + w.tris.v2[t]) / 3.0;
            let mut sum = [0.0f64; 3];
            for ((p, _), &a) in out.iter().zip(&areas) {
                let v = dipole.rd_point(p.distance_squared(x), kernel);
                for c in 0..3 {
                    sum[c] += f64::from(a) * f64::from(v[c]);
                }
            }
            for c in 0..3 {
                let e = sum[c] / want[c] - 1.0;
                assert!(e.is_finite());
                worst[c] = worst[c].max(e.abs());
                mean[c] += e / f64::from(shading as u32);
            }
        }
        (worst, mean)
    }

    #[test]
    fn sum_on_a_large_tessellated_sphere_is_unbiased_and_within_its_measured_spread() {
        for seed in 1..=2 {
            let (worst, mean) = sphere_sum(seed);
            eprintln!("seed {seed}: worst {worst:?}, mean {mean:?}");
            for c in 0..3 {
                // Mean over 40 roughly independent shading points: with equal weights one
                // point's error had a spread of ~2% (worst 5.9% ≈ 3σ), so the mean's σ was
                // ~0.3%; 3σ plus the 0.1% tail and ~0.1% for the flat triangles is 1.25%. With
                // the Voronoi weights the spread is ~0.3% and the mean +0.20%..+0.29% (the
                // flat triangles' chords and the tangent-plane cells), well inside.
                assert!(
                    mean[c].abs() <= 0.0125,
                    "seed {seed} channel {c}: mean {:.3}%",
                    100.0 * mean[c]
                );
                // Worst point: measured 0.64–1.06% over both seeds and channels with the
                // Voronoi weights (4.3–5.9% with equal weights A_o/N, 7.9–10.1% with the
                // blue-noise set of the module doc); 2% keeps a margin and fails either.
                assert!(
                    worst[c] <= 0.02,
                    "seed {seed} channel {c}: worst {:.3}%",
                    100.0 * worst[c]
                );
            }
        }
    }
}
