//! The trees' tests: invariants over random inputs, the special cases, and sampling.

use glam::Vec3;

use super::build::{PAR_THRESHOLD, prefix_sum};
use super::*;
use crate::rng::Rng;
use crate::tables::shading::{ShadingKind, ShadingTable};
use crate::tables::vpl::VplKind;

fn unit(r: &mut Rng) -> Vec3 {
    let z = 2.0 * r.next_f32() - 1.0;
    let phi = std::f32::consts::TAU * r.next_f32();
    let s = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), z).normalize()
}

fn random_vpls(seed: u64, n: usize) -> VplTable {
    let mut r = Rng::new(seed, 0, 0);
    let mut v = VplTable::default();
    for _ in 0..n {
        let kind = VplKind::ALL[r.below(3) as usize];
        let p = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 10.0 - 5.0;
        let nrm = unit(&mut r);
        let (p, cos_spot) = match kind {
            VplKind::Directional => (unit(&mut r), -1.0),
            VplKind::Point => (p, if r.next_f32() < 0.5 { -1.0 } else { 0.5 }),
            VplKind::Surface => (p, -1.0),
        };
        let phi = [r.next_f32(), r.next_f32(), r.next_f32() * 3.0];
        v.push(kind, p, nrm, cos_spot, phi);
    }
    v
}

fn random_irradiance(seed: u64, per_object: &[usize]) -> IrradianceTable {
    let mut r = Rng::new(seed, 0, 1);
    let mut t = IrradianceTable::default();
    for (o, &m) in per_object.iter().enumerate() {
        let b = t.len() as u32;
        for _ in 0..m {
            let n = unit(&mut r);
            t.push_cell(
                n * 2.0 + Vec3::splat(o as f32 * 5.0),
                n,
                0.01 + r.next_f32(),
                0.01,
                o as u32,
            );
        }
        t.ranges.push((b, t.len() as u32));
    }
    t
}

fn random_shading(seed: u64, pixels: usize, spp: usize) -> (ShadingTable, Vec<f64>) {
    let mut r = Rng::new(seed, 0, 2);
    let mut t = ShadingTable {
        first_pixel: 7,
        pixel_start: vec![0],
        ..ShadingTable::default()
    };
    for _ in 0..pixels {
        for _ in 0..spp {
            let kind = [
                ShadingKind::Background,
                ShadingKind::Translucent,
                ShadingKind::Translucent,
                ShadingKind::Diffuse,
                ShadingKind::Emitter,
            ][r.below(5) as usize];
            let p = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32());
            let object = if kind == ShadingKind::Background {
                u32::MAX
            } else {
                r.below(3)
            };
            t.push(kind, p, unit(&mut r), 1.0 / spp as f32, 0.9, object, object, [0.0; 3]);
        }
        t.pixel_start.push(t.len() as u32);
    }
    let w = (0..t.len())
        .map(|s| match t.kind[s] {
            ShadingKind::Translucent => f64::from(t.weight[s] * t.ft_out[s]) / std::f64::consts::PI,
            ShadingKind::Diffuse => f64::from(t.weight[s]),
            _ => 0.0,
        })
        .collect();
    (t, w)
}

#[test]
fn light_trees_random_mixed_kinds_are_valid_and_contiguous() {
    for (seed, n) in [(1, 1), (2, 2), (3, 17), (4, 1000), (5, 10_000)] {
        let v = random_vpls(seed, n);
        let t = build_light_trees(&v);
        t.validate().unwrap();
        assert_eq!(t.vpls.kind.len(), n);
        // Every node's range holds a single kind (the trees never mix kinds).
        for node in 0..t.nodes.len() {
            let (b, e) = (t.nodes.begin[node] as usize, t.nodes.end[node] as usize);
            assert!(t.vpls.kind[b..e].iter().all(|&k| k == t.vpls.kind[b]));
        }
        for (pos, &k) in t.order.iter().enumerate() {
            assert_eq!(t.vpls.position(pos), v.position(k as usize));
        }
    }
}

#[test]
fn light_trees_empty_input_has_no_roots() {
    let t = build_light_trees(&VplTable::default());
    assert_eq!(t.roots, [None; 3]);
    assert!(t.nodes.is_empty());
    assert_eq!(t.prefix, vec![0.0]);
    t.validate().unwrap();
}

#[test]
fn light_trees_one_point_is_one_leaf() {
    let mut v = VplTable::default();
    v.push(VplKind::Point, Vec3::ONE, Vec3::Z, -1.0, [1.0, 2.0, 3.0]);
    let t = build_light_trees(&v);
    t.validate().unwrap();
    assert_eq!(t.roots, [None, Some(0), None]);
    assert_eq!(t.nodes.len(), 1);
    assert!(t.nodes.is_leaf(0));
    assert_eq!(t.nodes.children(0), None);
    assert_eq!(t.nodes.rgb[0], [1.0, 2.0, 3.0]);
    assert_eq!(t.nodes.diag(0), 0.0);
}

/// `LightTrees::unit_colour` is `physics::per_unit_luminance` of each VPL's Φ, `None` included,
/// for the Φ that stress it: black, subnormal, huge, one channel only, and random ones. The
/// samples, the visibility stage and the points' light cuts read the column instead of
/// dividing, so it must give what the division gives, bit for bit.
#[test]
fn light_trees_unit_colour_is_per_unit_luminance() {
    let mut v = random_vpls(11, 40);
    for phi in [
        [0.0; 3],
        [1e-45, 0.0, 0.0],
        [1e-40, 2e-40, 5e-41],
        [3e38; 3],
        [0.0, 0.0, 1.0],
        [2.0, 0.0, 0.0],
    ] {
        v.push(VplKind::Point, Vec3::ONE, Vec3::Z, -1.0, phi);
    }
    let t = build_light_trees(&v);
    assert_eq!(t.unit.len(), t.vpls.len());
    for k in 0..t.vpls.len() {
        assert_eq!(
            t.unit_colour(k),
            crate::physics::per_unit_luminance(t.vpls.phi[k]),
            "VPL {k}, phi {:?}",
            t.vpls.phi[k]
        );
    }
}

/// `LightTrees::records` is what the diffuse samples read in place of the VPL columns, so each
/// record must hold its VPL's values in tree order (all three kinds, both halves), and
/// `validate` must refuse a record that has drifted from them.
#[test]
fn light_trees_records_copy_the_columns_in_tree_order() {
    let mut v = random_vpls(12, 60);
    v.push_in_half(
        VplKind::Point,
        Vec3::new(0.5, 2.0, -1.0),
        Vec3::NEG_Y,
        0.7,
        [3.0, 1.0, 0.5],
        -1,
    );
    v.push_in_half(
        VplKind::Directional,
        Vec3::new(0.0, -1.0, 0.0),
        Vec3::ZERO,
        -1.0,
        [1.0; 3],
        1,
    );
    let mut t = build_light_trees(&v);
    t.validate().unwrap();
    assert_eq!(t.records.len(), t.vpls.len());
    for (k, r) in t.records.iter().enumerate() {
        let o = t.order[k] as usize;
        assert_eq!(r.y, v.position(o), "VPL {k}");
        assert_eq!(r.n, v.normal(o), "VPL {k}");
        assert_eq!(
            (r.kind, r.cos_spot, r.half),
            (v.kind[o], v.cos_spot[o], v.half[o]),
            "VPL {k}"
        );
        assert_eq!(
            r.unit,
            crate::physics::per_unit_luminance(v.phi[o]).unwrap_or([0.0; 3]),
            "VPL {k}"
        );
        assert_eq!(r.unit_colour(), t.unit_colour(k), "VPL {k}");
    }
    t.records[3].cos_spot = 0.25;
    let e = t.validate().unwrap_err();
    assert!(e.contains("VPL record 3"), "{e}");
}

#[test]
fn light_trees_opposite_normals_split_by_normal_first() {
    // A floor (normals +y) interleaved in space with a ceiling light (normals −y): the
    // root cone cancels to the full sphere, and the first split must separate them.
    let mut v = VplTable::default();
    let mut r = Rng::new(9, 0, 0);
    for k in 0..200 {
        let p = Vec3::new(r.next_f32() * 10.0, r.next_f32() * 0.1, r.next_f32() * 10.0);
        let n = if k % 2 == 0 { Vec3::Y } else { Vec3::NEG_Y };
        v.push(VplKind::Surface, p, n, -1.0, [1.0; 3]);
    }
    let t = build_light_trees(&v);
    t.validate().unwrap();
    let root = t.roots[0].unwrap();
    assert_eq!(t.nodes.cos_half[root as usize], -1.0);
    let (a, b) = t.nodes.children(root).unwrap();
    for c in [a, b] {
        assert_eq!(t.nodes.cos_half[c as usize], 1.0);
    }
}

#[test]
fn light_trees_build_is_independent_of_thread_count() {
    let v = random_vpls(11, 3 * PAR_THRESHOLD + 5);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let four = rayon::ThreadPoolBuilder::new().num_threads(4).build().unwrap();
    let a = one.install(|| build_light_trees(&v));
    let b = four.install(|| build_light_trees(&v));
    assert_eq!(a, b);
}

#[test]
fn irradiance_trees_random_objects_are_valid() {
    let p = random_irradiance(3, &[0, 1, 500, 0, 9000, 2]);
    let t = build_irradiance_trees(&p);
    t.validate().unwrap();
    assert_eq!(t.roots[0], None);
    assert_eq!(t.roots[3], None);
    assert!(t.roots[4].is_some());
    // A sphere's points: the root's normals nearly cancel; its cone covers all but a
    // sliver of the sphere (9000 random normals: mean length ~0.01, cos_half ~ −0.9998).
    assert!(t.nodes.cos_half[t.roots[4].unwrap() as usize] < -0.99);
    assert_eq!(build_irradiance_trees(&p), t);
}

#[test]
fn irradiance_trees_empty_input_has_no_roots() {
    let t = build_irradiance_trees(&IrradianceTable::default());
    assert!(t.roots.is_empty() && t.nodes.is_empty());
    t.validate().unwrap();
}

#[test]
fn irradiance_trees_all_points_equal_split_by_index() {
    let mut p = IrradianceTable::default();
    for _ in 0..37 {
        p.push(Vec3::new(1.0, 2.0, 3.0), Vec3::X, 0.5, 0);
    }
    p.ranges.push((0, 37));
    let t = build_irradiance_trees(&p);
    t.validate().unwrap();
    assert_eq!(t.nodes.len(), 2 * 37 - 1);
    // Median split by index: the tree is balanced, depth ⌈log2 37⌉ = 6.
    fn depth(n: &NodeTable, id: u32) -> u32 {
        n.children(id).map_or(0, |(a, b)| 1 + depth(n, a).max(depth(n, b)))
    }
    assert_eq!(depth(&t.nodes, 0), 6);
    // All equal: the order is the identity (ties broken by row).
    assert_eq!(t.order, (0..37).collect::<Vec<u32>>());
}

#[test]
fn shading_trees_random_pixels_are_valid() {
    for (pixels, spp) in [(0, 4), (1, 1), (50, 16), (300, 4)] {
        let (s, w) = random_shading(pixels as u64, pixels, spp);
        let t = build_shading_trees(&s, &w);
        t.validate(&s, &w).unwrap();
        for root in &t.roots {
            let n = root.node as usize;
            let sum: f64 = (t.nodes.begin[n]..t.nodes.end[n])
                .map(|j| w[t.order[j as usize] as usize])
                .sum();
            // Same terms, different summation order: ~1e-16 relative.
            assert!((t.nodes.weight[n] - sum).abs() <= 1e-12 * sum);
        }
    }
}

#[test]
fn shading_trees_background_pixel_has_no_roots() {
    let mut s = ShadingTable {
        pixel_start: vec![0],
        ..ShadingTable::default()
    };
    s.push(
        ShadingKind::Background,
        Vec3::ZERO,
        Vec3::Z,
        1.0,
        1.0,
        u32::MAX,
        u32::MAX,
        [0.0; 3],
    );
    s.pixel_start.push(1);
    let t = build_shading_trees(&s, &[0.0]);
    t.validate(&s, &[0.0]).unwrap();
    assert_eq!(t.pixel_roots, vec![(0, 0)]);
    assert!(t.order.is_empty() && t.nodes.is_empty());
}

#[test]
#[should_panic(expected = "build_shading_trees: 0 weights for 1 shading rows")]
fn shading_trees_weight_length_mismatch_panics() {
    let mut s = ShadingTable {
        pixel_start: vec![0],
        ..ShadingTable::default()
    };
    s.push(ShadingKind::Diffuse, Vec3::ZERO, Vec3::Z, 1.0, 1.0, 0, 0, [0.0; 3]);
    s.pixel_start.push(1);
    let _ = build_shading_trees(&s, &[]);
}

#[test]
fn validate_catches_broken_box() {
    let p = random_irradiance(5, &[50]);
    let mut t = build_irradiance_trees(&p);
    t.nodes.max_x[0] -= 1.0;
    assert!(t.validate().is_err());
}

#[test]
fn sample_in_range_frequencies_match_point_probability() {
    let mut r = Rng::new(21, 0, 0);
    let w: Vec<f64> = (0..40)
        .map(|k| {
            if k % 7 == 3 {
                0.0
            } else {
                f64::from(r.next_f32()) + 0.01
            }
        })
        .collect();
    let prefix = prefix_sum(w.iter().copied());
    let (b, e) = (2u32, 37u32);
    let draws = 100_000usize;
    let mut hist = vec![0usize; w.len()];
    for _ in 0..draws {
        let j = sample_in_range(&prefix, b, e, r.next_f64());
        assert!((b..e).contains(&j));
        hist[j as usize] += 1;
    }
    let mut total_p = 0.0;
    for j in b..e {
        let p = point_probability(&prefix, b, e, j);
        total_p += p;
        let expected = p * draws as f64;
        if w[j as usize] == 0.0 {
            assert_eq!(hist[j as usize], 0, "zero-weight point {j} was drawn");
        }
        // Binomial count: 5σ per bin (35 bins, so a false alarm is ~2e-5 likely), +1 for
        // the integer count.
        let sigma = (expected * (1.0 - p)).sqrt();
        assert!(
            (hist[j as usize] as f64 - expected).abs() <= 5.0 * sigma + 1.0,
            "bin {j}: {} draws, expected {expected}",
            hist[j as usize]
        );
    }
    // Sum of 35 ratios with one shared denominator: a few ulps.
    assert!((total_p - 1.0).abs() < 1e-12);
}

/// The guessed search of `sample_in_range` draws what a bisection of the whole range draws,
/// for every range of prefixes of equal, uneven (six decades), zero-laden and one-spike
/// weights and for uniforms at both ends of [0, 1) as well as random ones: the images
/// depend on the draws, so they must not change with the search.
#[test]
fn sample_in_range_draws_what_a_bisection_draws() {
    let bisect = |prefix: &[f64], b: u32, e: u32, u: f64| -> u32 {
        let base = prefix[b as usize];
        let total = prefix[e as usize] - base;
        let t = u * total;
        let tail = &prefix[b as usize + 1..=e as usize];
        let c = tail.partition_point(|&p| p - base <= t);
        if c < tail.len() {
            b + c as u32
        } else {
            b + tail.partition_point(|&p| p - base < total).min(tail.len() - 1) as u32
        }
    };
    let mut r = Rng::new(5, 0, 0);
    let n = 67usize;
    let weights: [Vec<f64>; 4] = [
        vec![0.25; n],
        (0..n).map(|_| 10f64.powf(6.0 * r.next_f64())).collect(),
        (0..n)
            .map(|k| if k % 3 == 0 { 1.0 + r.next_f64() } else { 0.0 })
            .collect(),
        (0..n).map(|k| if k == 40 { 1e9 } else { 1e-3 }).collect(),
    ];
    let mut us = vec![0.0, f64::EPSILON, 0.5, 1.0 - f64::EPSILON / 2.0, 1.0 - 1e-9];
    us.extend((0..24).map(|_| r.next_f64()));
    for w in &weights {
        let prefix = prefix_sum(w.iter().copied());
        for b in 0..n as u32 {
            for e in b + 1..=n as u32 {
                if !(prefix[e as usize] - prefix[b as usize] > 0.0) {
                    continue;
                }
                for &u in &us {
                    assert_eq!(
                        sample_in_range(&prefix, b, e, u),
                        bisect(&prefix, b, e, u),
                        "range {b}..{e}, u {u}"
                    );
                }
            }
        }
    }
}

#[test]
fn sample_in_range_extreme_u_skips_zero_weights() {
    let prefix = prefix_sum([0.0, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0].into_iter());
    assert_eq!(sample_in_range(&prefix, 0, 7, 0.0), 2);
    assert_eq!(sample_in_range(&prefix, 0, 7, 1.0 - f64::EPSILON / 2.0), 4);
    assert_eq!(sample_in_range(&prefix, 3, 7, 0.0), 4);
    assert_eq!(sample_in_range(&prefix, 4, 5, 0.5), 4);
    assert_eq!(point_probability(&prefix, 0, 7, 4), 2.0 / 3.0);
}

#[test]
#[should_panic(expected = "sample_in_range: range 3..3 is empty")]
fn sample_in_range_empty_range_panics() {
    let _ = sample_in_range(&[0.0, 1.0, 2.0, 3.0], 3, 3, 0.5);
}

#[test]
fn node_strata_split_at_the_left_child_with_its_share_of_the_weight() {
    let t = build_light_trees(&random_vpls(7, 300));
    let mut inner = 0;
    for node in 0..t.nodes.len() as u32 {
        let got = node_strata(&t.nodes, &t.prefix, node);
        let Some((left, right)) = t.nodes.children(node) else {
            assert_eq!(got, None, "leaf {node}");
            continue;
        };
        inner += 1;
        let (mid, q0) = got.expect("an inner node of positive weights has two strata");
        let (b, e) = (t.nodes.begin[node as usize], t.nodes.end[node as usize]);
        assert_eq!(mid, t.nodes.end[left as usize]);
        assert_eq!(mid, t.nodes.begin[right as usize]);
        assert!(b < mid && mid < e);
        let share = (t.prefix[mid as usize] - t.prefix[b as usize]) / (t.prefix[e as usize] - t.prefix[b as usize]);
        assert_eq!(q0, share);
        assert!(q0 > 0.0 && q0 < 1.0);
    }
    assert!(inner > 100);
    // A child without weight is never drawn: nothing to stratify.
    let nodes = &t.nodes;
    let root = t.roots.iter().flatten().copied().next().unwrap();
    let (left, _) = nodes.children(root).unwrap();
    let mut prefix = t.prefix.clone();
    let (b, mid) = (nodes.begin[root as usize] as usize, nodes.end[left as usize] as usize);
    let base = prefix[b];
    for p in &mut prefix[b + 1..=mid] {
        *p = base;
    }
    let shift = t.prefix[mid] - base;
    for p in &mut prefix[mid + 1..] {
        *p -= shift;
    }
    assert_eq!(node_strata(nodes, &prefix, root), None);
}
