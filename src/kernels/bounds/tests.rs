//! Tests of the bounds of [`super`]: every bound is never below a sample of what it bounds
//! (random clusters of every light kind, coplanar clusters, leaf pairs), the cosine bounds
//! against their analytic angles, and the batched kernels equal to the scalar ones bit for bit.

use super::*;
use crate::kernels::geometry::geometry_term;
use crate::physics::find_preset;
use crate::rng::Rng;
use crate::tables::irradiance::IrradianceTable;
use crate::tables::tree::{IrradianceTrees, LightTrees, build_irradiance_trees, build_light_trees};
use crate::tables::vpl::VplTable;
use glam::Vec3;

fn unit(r: &mut Rng) -> Vec3 {
    let z = 2.0 * r.next_f32() - 1.0;
    let phi = std::f32::consts::TAU * r.next_f32();
    let s = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), z).normalize()
}

/// A unit vector within `half` radians of `axis` (not uniform; it only has to cover the
/// cone: one draw in ten lands exactly on the rim, where bounds are tight).
fn in_cone(r: &mut Rng, axis: Vec3, half: f32) -> Vec3 {
    let theta = half * r.next_f32().sqrt().max(if r.next_f32() < 0.1 { 1.0 } else { 0.0 });
    let phi = std::f32::consts::TAU * r.next_f32();
    let (t, u) = axis.any_orthonormal_pair();
    (axis * theta.cos() + (t * phi.cos() + u * phi.sin()) * theta.sin()).normalize()
}

/// A random cluster: a box (some extents 0: flat or point-like) at a random place, far
/// from the origin when `offset` is large; normals in a random cone.
struct Cloud {
    pos: Vec<Vec3>,
    nrm: Vec<Vec3>,
}

fn cloud(r: &mut Rng, n: usize, offset: f32) -> Cloud {
    let center = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 6.0 - 3.0 + Vec3::splat(offset);
    let ext = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()).map(|e| if e < 0.2 { 0.0 } else { e * 3.0 });
    let axis = unit(r);
    let half = [0.0, 0.05, 0.5, 1.5, 2.5, std::f32::consts::PI][r.below(6) as usize];
    let mut c = Cloud {
        pos: vec![],
        nrm: vec![],
    };
    for _ in 0..n {
        let p = center + ext * Vec3::new(r.next_f32(), r.next_f32(), r.next_f32());
        c.pos.push(p);
        c.nrm.push(in_cone(r, axis, half));
    }
    c
}

fn lights(r: &mut Rng, kind: VplKind, n: usize, offset: f32) -> LightTrees {
    let c = cloud(r, n, offset);
    let mut v = VplTable::default();
    for k in 0..n {
        let (p, cos_spot) = match kind {
            // Travel directions in a cone (the cloud's normals).
            VplKind::Directional => (c.nrm[k], -1.0),
            VplKind::Point => (c.pos[k], [-1.0, 0.0, 0.7][r.below(3) as usize]),
            VplKind::Surface => (c.pos[k], -1.0),
        };
        v.push(kind, p, c.nrm[k], cos_spot, [1.0, 0.5, 0.25]);
    }
    let t = build_light_trees(&v);
    t.validate().unwrap();
    t
}

fn receivers(r: &mut Rng, n: usize, offset: f32) -> IrradianceTrees {
    let c = cloud(r, n, offset);
    let mut t = IrradianceTable::default();
    for k in 0..n {
        t.push(c.pos[k], c.nrm[k], 1.0, 0);
    }
    t.ranges.push((0, n as u32));
    let t = build_irradiance_trees(&t);
    t.validate().unwrap();
    t
}

fn pick(r: &mut Rng, nodes: &NodeTable, n: u32) -> usize {
    (nodes.begin[n as usize] + r.below(nodes.count(n))) as usize
}

/// Checks G, the receiver cosine and F_t of random point pairs against the bounds of
/// random node pairs; returns (pairs checked, pairs whose bound is 0).
fn check_pair_bounds(kind: VplKind, seed: u64, scenes: usize, pairs_per_scene: usize) -> (usize, usize) {
    let mut r = Rng::new(seed, 0, kind as u64);
    let (mut checked, mut zeros) = (0, 0);
    for scene in 0..scenes {
        let offset = if scene % 4 == 3 { 1000.0 } else { 0.0 };
        let nl = 1 + r.below(60) as usize;
        let ni = 1 + r.below(60) as usize;
        let lt = lights(
            &mut r,
            kind,
            nl,
            if kind == VplKind::Directional { 0.0 } else { offset },
        );
        let it = receivers(&mut r, ni, offset);
        let c2 = [1e-4f32, 0.01, 1.0][r.below(3) as usize];
        for _ in 0..pairs_per_scene {
            let l = r.below(lt.nodes.len() as u32);
            let i = r.below(it.nodes.len() as u32);
            let b = pair_bound(kind, &lt.nodes, l, &it.nodes, i, c2);
            assert!(b.g.is_finite() && b.g >= 0.0 && (0.0..=1.0 + 2.0 * PAD).contains(&b.cos_recv));
            zeros += usize::from(b.g == 0.0);
            checked += 1;
            for _ in 0..4 {
                let k = pick(&mut r, &lt.nodes, l);
                let j = pick(&mut r, &it.nodes, i);
                let v = &lt.vpls;
                let (x, n) = (it.points.position(j), it.points.normal(j));
                let (g, cos_r, _) = geometry_term(kind, v.position(k), v.normal(k), v.cos_spot[k], x, n, c2);
                assert!(
                    g <= b.g && cos_r <= b.cos_recv,
                    "{kind:?} scene {scene}: nodes {l}, {i}: G {g} > {} or cos {cos_r} > {}",
                    b.g,
                    b.cos_recv
                );
                for eta in [1.3f32, 1.5, 3.0] {
                    let (ft, ftu) = (fresnel_transmittance(eta, cos_r), ft_bound(eta, b.cos_recv));
                    assert!(ft <= ftu, "{kind:?} eta {eta}: F_t({cos_r}) = {ft} > F_t^u = {ftu}");
                    // Unpadded, F_t^u may lose to the sample by the f32 kernel's rounding
                    // where F_t is flat (near cos = 1 at η = 3): 0.75 ± 1 ulp was seen;
                    // allow 4 ulps of 1.
                    let plain = fresnel_transmittance(eta, b.cos_recv);
                    assert!(
                        ft <= plain + 4.0 * f32::EPSILON,
                        "{kind:?} eta {eta}: F_t({cos_r}) = {ft} > {plain}"
                    );
                }
            }
        }
    }
    (checked, zeros)
}

#[test]
fn pair_bound_surface_never_below_sample() {
    let (checked, zeros) = check_pair_bounds(VplKind::Surface, 1, 40, 400);
    assert!(checked >= 10_000);
    // Clusters behind an emitter or a receiver cone occur and get a zero bound.
    assert!(zeros > 100, "only {zeros} zero bounds");
}

#[test]
fn pair_bound_point_and_spot_never_below_sample() {
    let (checked, zeros) = check_pair_bounds(VplKind::Point, 2, 40, 400);
    assert!(checked >= 10_000 && zeros > 100);
}

#[test]
fn pair_bound_directional_never_below_sample() {
    let (checked, zeros) = check_pair_bounds(VplKind::Directional, 3, 40, 400);
    assert!(checked >= 10_000 && zeros > 100);
}

#[test]
fn point_bound_never_below_sample() {
    let mut r = Rng::new(11, 0, 0);
    for kind in VplKind::ALL {
        let mut zeros = 0;
        for scene in 0..40 {
            let offset = if scene % 4 == 3 && kind != VplKind::Directional {
                1000.0
            } else {
                0.0
            };
            let nl = 1 + r.below(60) as usize;
            let lt = lights(&mut r, kind, nl, offset);
            let pts = cloud(&mut r, 20, if scene % 4 == 3 { 1000.0 } else { 0.0 });
            let c2 = [1e-4f32, 0.01, 1.0][r.below(3) as usize];
            for (x, n) in pts.pos.iter().zip(&pts.nrm) {
                let l = r.below(lt.nodes.len() as u32);
                let b = point_bound(kind, &lt.nodes, l, x.to_array(), n.to_array(), c2);
                assert!(b.g.is_finite() && b.g >= 0.0 && (0.0..=1.0 + 2.0 * PAD).contains(&b.cos_recv));
                zeros += usize::from(b.g == 0.0);
                let v = &lt.vpls;
                for k in lt.nodes.begin[l as usize]..lt.nodes.end[l as usize] {
                    let k = k as usize;
                    let (g, cos_r, _) = geometry_term(kind, v.position(k), v.normal(k), v.cos_spot[k], *x, *n, c2);
                    assert!(
                        g <= b.g && cos_r <= b.cos_recv,
                        "{kind:?} scene {scene}: node {l}: G {g} > {} or cos {cos_r} > {}",
                        b.g,
                        b.cos_recv
                    );
                }
            }
        }
        // Lights behind a receiver (or its normal facing away) occur and get a zero bound.
        assert!(zeros > 20, "{kind:?}: only {zeros} zero bounds");
    }
}

#[test]
#[ignore = "stress: 60 more seeds per kind (~10 s); run with --ignored"]
fn pair_bound_many_seeds_never_below_sample() {
    for seed in 100..160 {
        for kind in VplKind::ALL {
            check_pair_bounds(kind, seed, 40, 400);
        }
    }
}

#[test]
fn pair_bound_coplanar_clusters_cover_rounding() {
    // Floor VPLs lighting floor points on a tilted plane: the true G is 0, the f32 G is
    // ±1e-8 from rounding; the angle pad keeps the bound (~1e-3) above it.
    let mut r = Rng::new(8, 0, 0);
    let nrm = Vec3::new(0.6, 0.8, 0.0);
    let (t, u) = nrm.any_orthonormal_pair();
    let on_plane = |r: &mut Rng, x0: f32| (t * (x0 + 3.0 * r.next_f32()) + u * 3.0 * r.next_f32()) + nrm * 0.3;
    for _ in 0..50 {
        let mut v = VplTable::default();
        let mut p = IrradianceTable::default();
        for _ in 0..30 {
            v.push(VplKind::Surface, on_plane(&mut r, 0.0), nrm, -1.0, [1.0; 3]);
            p.push(on_plane(&mut r, 4.0), nrm, 1.0, 0);
        }
        p.ranges.push((0, 30));
        let (lt, it) = (build_light_trees(&v), build_irradiance_trees(&p));
        for l in 0..lt.nodes.len() as u32 {
            for i in 0..it.nodes.len() as u32 {
                let b = pair_bound(VplKind::Surface, &lt.nodes, l, &it.nodes, i, 0.01);
                for k in lt.nodes.begin[l as usize]..lt.nodes.end[l as usize] {
                    let j = it.nodes.begin[i as usize] as usize;
                    let (k, y) = (k as usize, lt.vpls.position(k as usize));
                    let (g, c, _) = geometry_term(
                        VplKind::Surface,
                        y,
                        lt.vpls.normal(k),
                        -1.0,
                        it.points.position(j),
                        it.points.normal(j),
                        0.01,
                    );
                    assert!(
                        g <= b.g && c <= b.cos_recv,
                        "G {g} > {} or cos {c} > {}",
                        b.g,
                        b.cos_recv
                    );
                }
            }
        }
    }
}

#[test]
fn rd_bound_never_below_sample() {
    let mut r = Rng::new(4, 0, 0);
    for (name, mm_per_unit) in [("marble", 1.0), ("ketchup", 10.0), ("skin1", 0.1), ("spectralon", 1.0)] {
        let dipole = Dipole::from_preset(find_preset(name).unwrap(), mm_per_unit).unwrap();
        for scene in 0..10 {
            let offset = if scene % 2 == 1 { 1000.0 } else { 0.0 };
            let (na, ns) = (1 + r.below(50) as usize, 1 + r.below(50) as usize);
            let a = receivers(&mut r, na, offset);
            let s = receivers(&mut r, ns, offset);
            for _ in 0..300 {
                let i = r.below(a.nodes.len() as u32);
                let t = r.below(s.nodes.len() as u32);
                let bound = rd_bound(&dipole, &a.nodes, i, &s.nodes, t);
                assert!(bound.is_finite() && bound > 0.0);
                for _ in 0..4 {
                    let (pi, ps) = (pick(&mut r, &a.nodes, i), pick(&mut r, &s.nodes, t));
                    let r2 = (a.points.position(pi) - s.points.position(ps)).length_squared();
                    // What the methods sum: the near-field kernel at the point's area.
                    let k = dipole.rd_point(r2, a.points.kernel_area[pi]);
                    for (c, v) in k.into_iter().enumerate() {
                        assert!(v <= bound, "{name}: channel {c} K({r2}) = {v} > {bound}");
                    }
                }
            }
        }
    }
}

#[test]
fn pair_bound_leaf_pairs_are_tight() {
    // Leaf against leaf: the bound is the sample's G up to the angle pad and the f32
    // resolution of a one-normal cone (stored cos_half = 1 − 1.2e-7 is θ_c ≈ 5e-4 rad):
    // each cosine at most ~1.5e-3·sin θ above; 2e-3 leaves room for rounding.
    let mut r = Rng::new(5, 0, 0);
    for kind in VplKind::ALL {
        for _ in 0..200 {
            let lt = lights(&mut r, kind, 1, 0.0);
            let it = receivers(&mut r, 1, 0.0);
            let c2 = 0.01;
            let b = pair_bound(kind, &lt.nodes, 0, &it.nodes, 0, c2);
            let v = &lt.vpls;
            let (x, n) = (it.points.position(0), it.points.normal(0));
            let (_, cos_r, _) = geometry_term(kind, v.position(0), v.normal(0), -1.0, x, n, c2);
            assert!(b.cos_recv <= cos_r + 2e-3, "{kind:?}: {} vs {cos_r}", b.cos_recv);
            if kind == VplKind::Surface {
                let d2 = (x - v.position(0)).length_squared().max(c2);
                let cos_l = v.normal(0).dot((x - v.position(0)).normalize()).max(0.0);
                assert!(b.g <= (cos_l + 1.2e-3) * (cos_r + 2e-3) / d2 * (1.0 + 1e-4));
            }
        }
    }
}

#[test]
fn box_distance2_separated_and_overlapping() {
    assert_eq!(box_distance2([0.0; 3], [1.0; 3], [0.5; 3], [2.0; 3]), 0.0);
    assert_eq!(box_distance2([0.0; 3], [1.0; 3], [1.0, 0.0, 0.0], [2.0, 1.0, 1.0]), 0.0);
    assert_eq!(
        box_distance2([0.0; 3], [1.0; 3], [3.0, -5.0, 0.0], [4.0, 5.0, 1.0]),
        4.0
    );
    assert_eq!(box_distance2([3.0, 3.0, 0.0], [4.0, 4.0, 0.0], [0.0; 3], [1.0; 3]), 8.0);
}

#[test]
fn cone_box_full_sphere_or_overlap_is_one() {
    let z = [0.0, 0.0, 1.0];
    assert_eq!(cone_box_cos_bound(z, -1.0, [0.0, 0.0, -5.0], [1.0, 1.0, -4.0]), 1.0);
    assert_eq!(cone_box_cos_bound(z, 1.0, [-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]), 1.0);
    assert_eq!(cone_box_cos_bound(z, 1.0, [0.0; 3], [0.0; 3]), 1.0);
}

#[test]
fn cone_box_behind_narrow_cone_is_zero() {
    for axis in [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.6, 0.0, 0.8], [0.0, 1.0, 0.0]] {
        let a = Vec3::from(axis);
        let c = -a * 5.0;
        let lo = (c - Vec3::splat(0.5)).to_array();
        let hi = (c + Vec3::splat(0.5)).to_array();
        assert_eq!(cone_box_cos_bound(axis, 0.9, lo, hi), 0.0);
        // And facing it: 1 within the box's angular size.
        let (lo, hi) = ((-c - Vec3::splat(0.5)).to_array(), (-c + Vec3::splat(0.5)).to_array());
        assert_eq!(cone_box_cos_bound(axis, 0.99, lo, hi), 1.0);
    }
}

#[test]
fn cone_box_matches_analytic_angle() {
    // Axis +z, half-angle 20°, a point-sized box at 60° from the axis: cos(40°), plus at
    // most sin(40°)·1e-3 from the angle pad (and f32 rounding, ~1e-6).
    let (th, tc) = (60f32.to_radians(), 20f32.to_radians());
    let d = [th.sin() * 3.0, 0.0, th.cos() * 3.0];
    let b = cone_box_cos_bound([0.0, 0.0, 1.0], tc.cos(), d, d);
    let exact = (th - tc).cos();
    assert!(
        b >= exact && b <= exact + (th - tc).sin() * 1.01e-3 + 1e-6,
        "{b} vs {exact}"
    );
}

#[test]
fn cone_cone_matches_analytic_angle() {
    let c30 = 30f32.to_radians().cos();
    // Axes 90° apart, two 30° cones: cos(30°), plus the two angle pads.
    let b = cone_cone_cos_bound([1.0, 0.0, 0.0], c30, [0.0, 1.0, 0.0], c30);
    let exact = 30f32.to_radians().cos();
    assert!(b >= exact && b <= exact + 0.5 * 2.01e-3 + 1e-6, "{b} vs {exact}");
    assert_eq!(cone_cone_cos_bound([0.0, 0.0, 1.0], 0.99, [0.0, 0.0, 1.0], 0.99), 1.0);
    assert_eq!(cone_cone_cos_bound([0.0, 0.0, 1.0], 0.9, [0.0, 0.0, -1.0], 0.9), 0.0);
    assert_eq!(cone_cone_cos_bound([0.0, 0.0, 1.0], -1.0, [0.0, 0.0, -1.0], 1.0), 1.0);
    assert_eq!(cone_cone_cos_bound([0.0, 0.0, 1.0], 0.0, [0.0, 0.0, -1.0], 0.0), 1.0);
}

#[test]
fn cone_cone_random_never_below_sample() {
    let mut r = Rng::new(6, 0, 0);
    for _ in 0..20_000 {
        let (a, b) = (unit(&mut r), unit(&mut r));
        let (ha, hb) = (r.next_f32() * 3.2, r.next_f32() * 3.2);
        let (ha, hb) = (ha.min(std::f32::consts::PI), hb.min(std::f32::consts::PI));
        let bound = cone_cone_cos_bound(a.to_array(), ha.cos(), b.to_array(), hb.cos());
        for _ in 0..4 {
            let (x, y) = (in_cone(&mut r, a, ha), in_cone(&mut r, b, hb));
            assert!(x.dot(y).max(0.0) <= bound * (1.0 + PAD));
        }
    }
}

#[test]
fn batches_equal_scalar_bit_for_bit() {
    let mut r = Rng::new(7, 0, 0);
    let dipole = Dipole::from_preset(find_preset("marble").unwrap(), 1.0).unwrap();
    for kind in VplKind::ALL {
        let lt = lights(&mut r, kind, 40, 0.0);
        let it = receivers(&mut r, 40, 0.0);
        for n in [0usize, 1, 7, 8, 9, 100] {
            let l_ids: Vec<u32> = (0..n).map(|_| r.below(lt.nodes.len() as u32)).collect();
            let r_ids: Vec<u32> = (0..n).map(|_| r.below(it.nodes.len() as u32)).collect();
            let (mut g, mut c, mut rd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            pair_bounds_batch(kind, &lt.nodes, &l_ids, &it.nodes, &r_ids, 0.01, &mut g, &mut c);
            rd_bounds_batch(
                &dipole,
                &it.nodes,
                &r_ids,
                &it.nodes,
                &r_ids.iter().rev().copied().collect::<Vec<_>>(),
                &mut rd,
            );
            for k in 0..n {
                let b = pair_bound(kind, &lt.nodes, l_ids[k], &it.nodes, r_ids[k], 0.01);
                assert_eq!(g[k].to_bits(), b.g.to_bits());
                assert_eq!(c[k].to_bits(), b.cos_recv.to_bits());
                let s = rd_bound(&dipole, &it.nodes, r_ids[k], &it.nodes, r_ids[n - 1 - k]);
                assert_eq!(rd[k].to_bits(), s.to_bits());
            }
        }
    }
}

#[test]
fn point_batch_equals_scalar_bit_for_bit() {
    // Random receiver points (some far off, where the clamp and the distance terms differ)
    // against lists of light nodes of every length around the lane width.
    let mut r = Rng::new(8, 0, 0);
    for kind in VplKind::ALL {
        let lt = lights(&mut r, kind, 40, 0.0);
        let pts = cloud(&mut r, 12, 0.0);
        for (p, nrm) in pts.pos.iter().zip(&pts.nrm) {
            for n in [0usize, 1, 2, 7, 8, 9, 33] {
                let l_ids: Vec<u32> = (0..n).map(|_| r.below(lt.nodes.len() as u32)).collect();
                let (mut g, mut c) = (vec![0.0; n], vec![0.0; n]);
                let (x, nn) = (p.to_array(), nrm.to_array());
                point_bounds_batch(kind, &lt.nodes, &l_ids, (x, nn), 0.01, &mut g, &mut c);
                for k in 0..n {
                    let b = point_bound(kind, &lt.nodes, l_ids[k], x, nn, 0.01);
                    assert_eq!(g[k].to_bits(), b.g.to_bits(), "{kind:?} node {}", l_ids[k]);
                    assert_eq!(c[k].to_bits(), b.cos_recv.to_bits(), "{kind:?} node {}", l_ids[k]);
                }
            }
        }
    }
}

#[test]
#[should_panic(expected = "pair_bounds_batch: slices of 2, 1, 2, 2 rows")]
fn pair_bounds_batch_length_mismatch_panics() {
    let t = NodeTable::default();
    pair_bounds_batch(VplKind::Point, &t, &[0, 0], &t, &[0], 1.0, &mut [0.0; 2], &mut [0.0; 2]);
}
