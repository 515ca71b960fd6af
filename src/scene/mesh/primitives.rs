//! The primitive shapes of a scene file (`quad`, `sphere`, `box`) as f64 triangle soups.

use std::collections::HashMap;

use glam::DVec3;

use super::{SPHERE_SUBDIVISIONS, Tri};

/// The tangent frame `(u, v)` of a quad with unit normal `n`: right-handed, `u × v = n`.
/// Deterministic and chosen so that size `[w, h]` reads naturally: a floor (normal ±y) has `w`
/// along ±x and `h` along ∓z; a wall has `w` horizontal and `h` vertical.
#[must_use]
pub fn quad_frame(n: DVec3) -> (DVec3, DVec3) {
    let helper = if n.y.abs() > 0.9 { DVec3::Z } else { DVec3::Y };
    let u = n.cross(helper).normalize();
    (u, n.cross(u))
}

/// A rectangle of `size = [w, h]` centred at `center`, facing unit `normal`: two triangles
/// whose geometric normal is `normal` (an emitter quad emits toward it).
#[must_use]
pub fn quad(center: DVec3, normal: DVec3, size: [f64; 2]) -> Vec<Tri> {
    let (u, v) = quad_frame(normal);
    let (hu, hv) = (u * (0.5 * size[0]), v * (0.5 * size[1]));
    let p00 = center - hu - hv;
    let p10 = center + hu - hv;
    let p11 = center + hu + hv;
    let p01 = center - hu + hv;
    vec![[p00, p10, p11], [p00, p11, p01]]
}

/// Segments of a `disk` shape: the inscribed 128-gon's area is 0.04% below πr²
/// (`1 − sin(2π/N)·N/(2π)`), well inside the sphere primitive's 0.12%.
pub const DISK_SEGMENTS: u32 = 128;

/// A disk of `radius` centred at `center`, facing unit `normal`: a fan of [`DISK_SEGMENTS`]
/// triangles whose geometric normal is `normal` (an emitter disk emits toward it).
#[must_use]
pub fn disk(center: DVec3, normal: DVec3, radius: f64) -> Vec<Tri> {
    let (u, v) = quad_frame(normal);
    let ring = |k: u32| {
        let a = std::f64::consts::TAU * f64::from(k % DISK_SEGMENTS) / f64::from(DISK_SEGMENTS);
        center + radius * (a.cos() * u + a.sin() * v)
    };
    (0..DISK_SEGMENTS).map(|k| [center, ring(k), ring(k + 1)]).collect()
}

/// An icosphere of [`SPHERE_SUBDIVISIONS`] levels inscribed in the sphere, outward. Edge
/// midpoints are shared, so the mesh is watertight with bit-identical shared vertices.
#[must_use]
pub fn sphere(center: DVec3, radius: f64) -> Vec<Tri> {
    icosphere(center, radius, SPHERE_SUBDIVISIONS)
}

/// The icosphere of `levels` subdivisions (20·4^levels triangles) behind [`sphere`].
#[must_use]
pub fn icosphere(center: DVec3, radius: f64, levels: u32) -> Vec<Tri> {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut verts: Vec<DVec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| DVec3::from_array(*p).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
        let mut mid = |a: u32, b: u32, verts: &mut Vec<DVec3>| -> u32 {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let m = (verts[a as usize] + verts[b as usize]).normalize();
                verts.push(m);
                (verts.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = mid(a, b, &mut verts);
            let bc = mid(b, c, &mut verts);
            let ca = mid(c, a, &mut verts);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    faces
        .iter()
        .map(|f| f.map(|i| center + radius * verts[i as usize]))
        .collect()
}

/// An axis-aligned box as 12 triangles with outward normals.
#[must_use]
pub fn cuboid(min: DVec3, max: DVec3) -> Vec<Tri> {
    let c = |i: usize| {
        DVec3::new(
            if i & 1 == 0 { min.x } else { max.x },
            if i & 2 == 0 { min.y } else { max.y },
            if i & 4 == 0 { min.z } else { max.z },
        )
    };
    // Each face as a quad counter-clockwise seen from outside.
    const FACES: [[usize; 4]; 6] = [
        [0, 4, 6, 2], // −x
        [1, 3, 7, 5], // +x
        [0, 1, 5, 4], // −y
        [2, 6, 7, 3], // +y
        [0, 2, 3, 1], // −z
        [4, 5, 7, 6], // +z
    ];
    FACES
        .iter()
        .flat_map(|&[a, b, cc, d]| [[c(a), c(b), c(cc)], [c(a), c(cc), c(d)]])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::{repair_winding, signed_volume, total_area, tri_cross};
    use super::*;
    use std::f64::consts::PI;

    fn normal(t: &Tri) -> DVec3 {
        tri_cross(t).normalize()
    }

    #[test]
    fn quad_normal_and_area_match_the_request() {
        for n in [
            DVec3::Y,
            -DVec3::Y,
            DVec3::X,
            -DVec3::Z,
            DVec3::new(1.0, 2.0, -3.0).normalize(),
        ] {
            let q = quad(DVec3::new(1.0, 2.0, 3.0), n, [2.0, 0.5]);
            assert_eq!(q.len(), 2);
            for t in &q {
                assert!((normal(t) - n).length() < 1e-12, "{n}: {}", normal(t));
            }
            // Area w·h exactly up to rounding.
            assert!((total_area(&q) - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn quad_frame_floor_is_x_by_z() {
        let (u, v) = quad_frame(DVec3::Y);
        assert_eq!(u, DVec3::X);
        assert_eq!(v.abs(), DVec3::Z);
        assert_eq!(u.cross(v), DVec3::Y);
    }

    #[test]
    fn sphere_area_is_within_half_a_percent() {
        let r = 0.5;
        let s = sphere(DVec3::new(0.0, 0.5, 0.0), r);
        assert_eq!(s.len(), 20 * 4usize.pow(SPHERE_SUBDIVISIONS));
        let rel = total_area(&s) / (4.0 * PI * r * r) - 1.0;
        // Inscribed, so always below; the target is 0.5%, level 4 gives 0.1195%.
        assert!(rel < 0.0 && rel > -0.005, "relative area error {rel}");
        assert!((rel + 0.001195).abs() < 1e-5, "relative area error {rel}");
        assert!(signed_volume(&s, DVec3::ZERO) > 0.0);
        // Watertight and consistent: repair finds nothing to flip.
        let mut s2 = s.clone();
        assert_eq!(repair_winding(&mut s2), 0);
    }

    #[test]
    fn disk_faces_its_normal_with_the_area_of_the_128_gon() {
        let n = DVec3::new(0.3, -1.0, 0.2).normalize();
        let d = disk(DVec3::new(1.0, 2.0, 3.0), n, 0.5);
        assert_eq!(d.len(), DISK_SEGMENTS as usize);
        for t in &d {
            assert!((normal(t) - n).length() < 1e-9, "{}", normal(t));
        }
        let exact = 0.5 * f64::from(DISK_SEGMENTS) * (2.0 * PI / f64::from(DISK_SEGMENTS)).sin() * 0.25;
        // Rounding of 128 sums only.
        assert!((total_area(&d) - exact).abs() < 1e-12, "{}", total_area(&d));
        assert!(total_area(&d) / (PI * 0.25) > 0.9995);
    }

    #[test]
    fn box_normals_point_outward() {
        let lo = DVec3::new(-1.0, 0.0, -1.0);
        let hi = DVec3::new(1.0, 2.0, 1.0);
        let b = cuboid(lo, hi);
        assert_eq!(b.len(), 12);
        let vol = signed_volume(&b, DVec3::new(5.0, -3.0, 2.0));
        assert!((vol - 8.0).abs() < 1e-12, "volume {vol}");
        assert!((total_area(&b) - 2.0 * (4.0 + 4.0 + 4.0)).abs() < 1e-12);
        let centre = (lo + hi) / 2.0;
        for t in &b {
            let c = (t[0] + t[1] + t[2]) / 3.0;
            assert!(normal(t).dot(c - centre) > 0.0);
        }
    }
}
