//! Property tests (proptest) of the physics kernels, the bounds of docs/design.md §2.2 and the
//! cluster trees of §2.1, over inputs far wider than the shipped scenes use.
//!
//! - R_d is finite, ≥ 0 and non-increasing in r for any valid material (σ_a ≥ 0, σ_s' > 0 over
//!   twelve decades, η ∈ [1, 3]);
//! - F_t is in [0, 1] and non-increasing in θ for η ∈ [1, 3];
//! - every bound (box distance, cone–box and cone–cone cosines, G^u of the three VPL kinds,
//!   F_t^u, R_d^u and the triplet's U_j) is at or above the value at any point pair inside
//!   random boxes and cones, and a box behind a cone gets a cosine bound of exactly 0;
//! - the trees' invariants hold for random point sets, including the empty set, one point and
//!   all points equal.
//!
//! Every test runs [`CASES`] cases from a fixed seed and persists no failures, so a run is the
//! same everywhere (CI included). A case draws its structure (scales, extents, axes, angles,
//! coefficients) from proptest strategies, so that a failure shrinks to a readable case, and
//! the many points inside its boxes from the crate's own RNG keyed by a drawn seed.

// `!(v <= bound)` says "above the bound, NaN included" (as in tests/bounds_hold.rs).
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::f64::consts::PI;

use glam::{DVec3, Vec3};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use tricut::kernels::bounds::{
    D2_SHRINK, PAD, box_distance2, cone_box_cos_bound, cone_cone_cos_bound, ft_bound, pair_bound, rd_bound,
};
use tricut::kernels::cut::{Clusters, triplet_bound};
use tricut::kernels::geometry::geometry_term;
use tricut::physics::{
    Dipole, fresnel_transmittance, fresnel_transmittance_f64, luminance, luminance_f64, per_unit_luminance,
};
use tricut::rng::Rng;
use tricut::tables::irradiance::IrradianceTable;
use tricut::tables::shading::{ShadingKind, ShadingTable};
use tricut::tables::tree::{NodeId, NodeTable, build_irradiance_trees, build_light_trees, build_shading_trees};
use tricut::tables::vpl::{VplKind, VplTable};

/// Cases per property: 256 runs the whole file in a few seconds in release.
const CASES: u32 = 256;

/// A fixed seed and no failure files: the same cases on every machine and every run.
fn config() -> Config {
    Config {
        cases: CASES,
        rng_seed: RngSeed::Fixed(0x7472_6963_7574),
        failure_persistence: None,
        ..Config::default()
    }
}

// ---------------------------------------------------------------------------------------------
// Strategies.

/// `10^e` for `e` uniform in `[lo, hi]`.
fn decades(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo..=hi).prop_map(|e| 10f64.powf(e))
}

/// A valid material in scene units: σ_s' in [1e-6, 1e6], σ_a 0 (spectralon-like, σ_tr = 0) or
/// in [1e-9, 1e6] (so σ_a/σ_s' ranges from 1e-15 to 1e12: albedo near 1 to near 0), η ∈ [1, 3]
/// with the ends included. σ_t' stays inside the accepted [1e-15, 1e15].
fn material() -> impl Strategy<Value = Dipole> {
    let sigma_a = prop_oneof![1 => Just(0.0), 3 => decades(-9.0, 6.0)];
    let eta = prop_oneof![1 => Just(1.0), 1 => Just(3.0), 4 => 1.0f64..=3.0];
    (
        prop::array::uniform3(decades(-6.0, 6.0)),
        prop::array::uniform3(sigma_a),
        eta,
    )
        .prop_map(|(s, a, eta)| Dipole::new(s, a, eta).expect("the strategy only makes valid materials"))
}

/// A unit vector: one of the six axis directions (the orthonormal frame's special cases) or
/// uniform on the sphere.
fn unit() -> impl Strategy<Value = DVec3> {
    let axes = prop::sample::select(vec![
        DVec3::X,
        DVec3::NEG_X,
        DVec3::Y,
        DVec3::NEG_Y,
        DVec3::Z,
        DVec3::NEG_Z,
    ]);
    let random = (-1.0f64..=1.0, 0.0f64..(2.0 * PI)).prop_map(|(z, phi)| {
        let s = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(s * phi.cos(), s * phi.sin(), z)
    });
    prop_oneof![1 => axes, 3 => random]
}

/// A cone half-angle in radians: 0 (one normal), the full sphere (π), or in between.
fn half_angle() -> impl Strategy<Value = f64> {
    prop_oneof![1 => Just(0.0), 1 => Just(PI), 4 => 0.0f64..PI]
}

/// A box `[centre − e, centre + e]` in units of `scale`: centre in [−1, 1]³, half-extents 0 or
/// up to 10^[−3, 0] per axis (flat and point boxes included).
#[derive(Debug, Clone, Copy)]
struct BoxSpec {
    centre: DVec3,
    extent: DVec3,
}

fn box_spec() -> impl Strategy<Value = BoxSpec> {
    let e = prop_oneof![1 => Just(0.0), 3 => decades(-3.0, 0.0)];
    (prop::array::uniform3(-1.0f64..=1.0), prop::array::uniform3(e)).prop_map(|(c, e)| BoxSpec {
        centre: DVec3::from_array(c),
        extent: DVec3::from_array(e),
    })
}

/// A cluster: a box and a normal cone `(axis, half-angle)`, at a common scene scale.
#[derive(Debug, Clone, Copy)]
struct ClusterSpec {
    bx: BoxSpec,
    axis: DVec3,
    half: f64,
}

fn cluster() -> impl Strategy<Value = ClusterSpec> {
    (box_spec(), unit(), half_angle()).prop_map(|(bx, axis, half)| ClusterSpec { bx, axis, half })
}

/// A scene scale `10^[−3, 3]` and an offset of the whole configuration (0 or 10³ scene units:
/// the re-centred coordinates of docs/design.md §7 are never farther out than the scene's size).
fn placement() -> impl Strategy<Value = (f64, DVec3)> {
    (
        decades(-3.0, 3.0),
        prop_oneof![Just(DVec3::ZERO), Just(DVec3::new(1e3, -1e3, 1e3))],
    )
}

// ---------------------------------------------------------------------------------------------
// Concrete clusters: an f32 box, an f32 cone and points inside them.

/// A cluster made concrete: `m` points inside the f32 box and `m` normals inside the cone.
#[derive(Debug, Clone)]
struct Cluster {
    lo: [f32; 3],
    hi: [f32; 3],
    axis: [f32; 3],
    cos_half: f32,
    points: Vec<Vec3>,
    normals: Vec<Vec3>,
}

/// A unit vector within `half` of `axis` (any direction when `half ≥ π`), built in f64.
fn in_cone(r: &mut Rng, axis: DVec3, half: f64) -> DVec3 {
    let theta = half.min(PI) * r.next_f64();
    let phi = 2.0 * PI * r.next_f64();
    let (t, u) = axis.any_orthonormal_pair();
    (axis * theta.cos() + (t * phi.cos() + u * phi.sin()) * theta.sin()).normalize()
}

/// `cos_half` as the trees store it: −1 for the full sphere, else `cos(half)` in f32.
fn stored_cos_half(half: f64) -> f32 {
    if half >= PI { -1.0 } else { half.cos() as f32 }
}

/// Points uniformly inside the box (clamped to the f32 box, which is the one the bounds see)
/// and normals inside the cone.
fn make_cluster(r: &mut Rng, spec: &ClusterSpec, scale: f64, offset: DVec3, m: usize) -> Cluster {
    let c = offset + spec.bx.centre * scale;
    let e = spec.bx.extent * scale;
    let lo = (c - e).as_vec3();
    let hi = (c + e).as_vec3();
    let points = (0..m)
        .map(|_| {
            let u = DVec3::new(r.next_f64(), r.next_f64(), r.next_f64());
            ((c - e) + 2.0 * e * u).as_vec3().clamp(lo, hi)
        })
        .collect();
    let normals = (0..m).map(|_| in_cone(r, spec.axis, spec.half).as_vec3()).collect();
    Cluster {
        lo: lo.to_array(),
        hi: hi.to_array(),
        axis: spec.axis.as_vec3().to_array(),
        cos_half: stored_cos_half(spec.half),
        points,
        normals,
    }
}

/// A directional light cluster: travel directions inside the cone; its "box" is the box of
/// those directions (docs/design.md §2.1: the directional tree is bounded in direction space).
fn make_directional(r: &mut Rng, axis: DVec3, half: f64, m: usize) -> Cluster {
    let dirs: Vec<Vec3> = (0..m).map(|_| in_cone(r, axis, half).as_vec3()).collect();
    let lo = dirs.iter().fold(Vec3::INFINITY, |a, d| a.min(*d));
    let hi = dirs.iter().fold(Vec3::NEG_INFINITY, |a, d| a.max(*d));
    Cluster {
        lo: lo.to_array(),
        hi: hi.to_array(),
        axis: axis.as_vec3().to_array(),
        cos_half: stored_cos_half(half),
        points: dirs.clone(),
        normals: dirs,
    }
}

/// A one-node table holding the cluster's box, cone and a weight (a leaf: only the bound
/// columns and the weight are read by the bound kernels).
fn one_node(c: &Cluster, weight: f64) -> NodeTable {
    NodeTable {
        min_x: vec![c.lo[0]],
        min_y: vec![c.lo[1]],
        min_z: vec![c.lo[2]],
        max_x: vec![c.hi[0]],
        max_y: vec![c.hi[1]],
        max_z: vec![c.hi[2]],
        axis_x: vec![c.axis[0]],
        axis_y: vec![c.axis[1]],
        axis_z: vec![c.axis[2]],
        cos_half: vec![c.cos_half],
        weight: vec![weight],
        rgb: vec![[weight; 3]],
        // A one-point node: its kernel disc is its weight.
        kernel_area: vec![weight as f32],
        begin: vec![0],
        end: vec![1],
        left: vec![NodeId::NONE],
        right: vec![NodeId::NONE],
    }
}

/// The clamping distance² of a case: c = 10^[−4, −1] × the scene scale (the default is 1% of
/// the scene diagonal).
fn clamp2(scale: f64, e: f64) -> f32 {
    let c = scale * 10f64.powf(e);
    (c * c) as f32
}

// ---------------------------------------------------------------------------------------------
// R_d and F_t.

/// Squared distances to evaluate R_d at: 0, then ascending from 10⁻⁶ to 10⁶ times the
/// largest z_v (the profile's length scale), and ∞.
fn rd_r2s(d: &Dipole) -> Vec<f32> {
    let zv = d.z_v.iter().copied().fold(0.0f32, f32::max);
    let mut v = vec![0.0f32];
    for k in 0..=240 {
        let r = zv * 10f32.powf(-6.0 + 0.05 * k as f32);
        v.push(r * r);
    }
    v.push(f32::INFINITY);
    v
}

proptest! {
    #![proptest_config(config())]

    /// The f64 profile is finite, ≥ 0 and non-increasing in r, exactly (docs/design.md §1: "R_d
    /// decreases monotonically in r"). The f32 kernel is finite and ≥ 0 everywhere (NaN and
    /// negative r² included), and non-increasing up to the relative `PAD` = 1e-5 of the bounds:
    /// it is a product of the rounded `(1 + x)` and a polynomial `e^{−x}`, which need not be
    /// monotone to the last ulp, and R_d^u is padded by exactly that much (docs/design.md §2.2).
    #[test]
    fn rd_any_valid_material_is_finite_nonnegative_and_nonincreasing(d in material()) {
        let r2s = rd_r2s(&d);
        let mut prev32 = [f32::INFINITY; 3];
        let mut prev64 = [f64::INFINITY; 3];
        let mut max_seen = [0.0f32; 3];
        for &r2 in &r2s {
            let v = d.rd(r2);
            let w = d.rd_f64(f64::from(r2));
            for c in 0..3 {
                prop_assert!(v[c].is_finite() && v[c] >= 0.0, "f32 R_d[{c}]({r2}) = {}", v[c]);
                prop_assert!(w[c].is_finite() && w[c] >= 0.0, "f64 R_d[{c}]({r2}) = {}", w[c]);
                prop_assert!(w[c] <= prev64[c], "f64 R_d[{c}] rises at r² = {r2}: {} > {}", w[c], prev64[c]);
                prop_assert!(
                    v[c] <= prev32[c] * (1.0 + PAD),
                    "f32 R_d[{c}] rises at r² = {r2}: {} > {} by more than PAD",
                    v[c],
                    prev32[c]
                );
                max_seen[c] = max_seen[c].max(v[c]);
                prev32[c] = v[c];
                prev64[c] = w[c];
            }
        }
        // The largest value is at r = 0 (to the same PAD), and ∞ gives exactly 0.
        let at0 = d.rd(0.0);
        for c in 0..3 {
            prop_assert!(max_seen[c] <= at0[c] * (1.0 + PAD), "R_d[{c}] max {} above R_d(0) {}", max_seen[c], at0[c]);
        }
        prop_assert_eq!(d.rd(f32::INFINITY), [0.0; 3]);
        for bad in [f32::NAN, -1.0, f32::NEG_INFINITY] {
            let v = d.rd(bad);
            prop_assert!(v.iter().all(|x| x.is_finite() && *x >= 0.0), "R_d({bad}) = {v:?}");
        }
    }

    /// F_t ∈ [0, 1] and non-increasing in θ (non-decreasing in cos θ) for η ∈ [1, 3]: exactly in
    /// f64; in f32 up to 4 ulps of 1 where F_t is flat (bounds.rs: 1 ulp was seen at η = 3
    /// near cos = 1; ft_bound pads by 1e-5 for it). Angles are drawn in [0°, 90°] plus the ends.
    #[test]
    fn ft_any_eta_in_range_is_in_unit_interval_and_nonincreasing_in_theta(
        eta in prop_oneof![1 => Just(1.0f64), 1 => Just(3.0f64), 6 => 1.0f64..=3.0],
        mut thetas in prop::collection::vec(prop_oneof![1 => Just(0.0f64), 1 => Just(PI / 2.0), 6 => 0.0f64..=(PI / 2.0)], 2..64),
    ) {
        thetas.sort_by(f64::total_cmp);
        let (mut prev32, mut prev64) = (f32::INFINITY, f64::INFINITY);
        for &t in &thetas {
            let (c32, c64) = (t.cos() as f32, t.cos());
            let (a, b) = (fresnel_transmittance(eta as f32, c32), fresnel_transmittance_f64(eta, c64));
            prop_assert!((0.0..=1.0).contains(&a), "F_t({eta}, {c32}) = {a}");
            prop_assert!((0.0..=1.0).contains(&b), "F_t64({eta}, {c64}) = {b}");
            prop_assert!(b <= prev64, "f64 F_t rises at θ = {t}: {b} > {prev64}");
            prop_assert!(a <= prev32 + 4.0 * f32::EPSILON, "f32 F_t rises at θ = {t}: {a} > {prev32}");
            if eta == 1.0 {
                prop_assert_eq!(a, 1.0);
            }
            prev32 = a;
            prev64 = b;
        }
        // Out-of-range and NaN cosines are clamped, never NaN.
        for c in [f32::NAN, -0.5, 1.5] {
            let v = fresnel_transmittance(eta as f32, c);
            prop_assert!((0.0..=1.0).contains(&v), "F_t({eta}, {c}) = {v}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Bounds.

/// Sample pairs checked per case.
const PAIRS_PER_CASE: usize = 64;

/// `f32 |a − b|²` as `geometry_term` and the R_d sum form it.
fn d2(a: Vec3, b: Vec3) -> f32 {
    (a - b).length_squared()
}

proptest! {
    #![proptest_config(config())]

    /// Box distance and cone–box cosine against points in two random clusters:
    /// `box_distance2` is exact in f64 (never above the true squared distance of any pair) and,
    /// shrunk by `D2_SHRINK` as the bounds use it, never above the f32 distance either; the
    /// cone–box bound of the light cone against `D = [R_min − L_max, R_max − L_min]` is at or
    /// above `n·ω` for every normal in the cone and ω toward any point of R (callers pad by
    /// PAD, so that is the allowance here), as is the cone–cone bound of two cones.
    #[test]
    fn box_and_cone_bounds_at_or_above_every_point_pair(
        (scale, offset) in placement(),
        l in cluster(),
        r in cluster(),
        seed in any::<u64>(),
    ) {
        let mut rng = Rng::new(seed, 0, 0);
        let (a, b) = (make_cluster(&mut rng, &l, scale, offset, 8), make_cluster(&mut rng, &r, scale, offset, 8));
        let d2_box = box_distance2(a.lo, a.hi, b.lo, b.hi);
        let d2_box64 = {
            let g = |k: usize| 0f64.max(f64::from(a.lo[k]) - f64::from(b.hi[k])).max(f64::from(b.lo[k]) - f64::from(a.hi[k]));
            g(0) * g(0) + g(1) * g(1) + g(2) * g(2)
        };
        let d_min: [f32; 3] = std::array::from_fn(|k| b.lo[k] - a.hi[k]);
        let d_max: [f32; 3] = std::array::from_fn(|k| b.hi[k] - a.lo[k]);
        let cos_box = cone_box_cos_bound(a.axis, a.cos_half, d_min, d_max);
        prop_assert!((0.0..=1.0).contains(&cos_box), "cone-box bound {cos_box}");
        let cos_cc = cone_cone_cos_bound(a.axis, a.cos_half, b.axis, b.cos_half);
        prop_assert!((0.0..=1.0).contains(&cos_cc), "cone-cone bound {cos_cc}");
        for _ in 0..PAIRS_PER_CASE {
            let (i, j) = (rng.below(8) as usize, rng.below(8) as usize);
            let (x, y) = (a.points[i], b.points[j]);
            let exact = x.as_dvec3().distance_squared(y.as_dvec3());
            prop_assert!(d2_box64 <= exact, "box d² {d2_box64} > |x − y|² {exact}");
            prop_assert!(d2_box * (1.0 - D2_SHRINK) <= d2(x, y), "f32 box d² {d2_box} > {}", d2(x, y));
            let w = (y.as_dvec3() - x.as_dvec3()).normalize_or_zero();
            let cos = a.normals[i].as_dvec3().normalize().dot(w).max(0.0);
            prop_assert!(
                cos <= f64::from(cos_box) * (1.0 + f64::from(PAD)),
                "n·ω = {cos} > cone-box bound {cos_box} (cone cos {}, D {d_min:?}..{d_max:?})",
                a.cos_half
            );
            let cc = a.normals[i].as_dvec3().normalize().dot(b.normals[j].as_dvec3().normalize()).max(0.0);
            prop_assert!(cc <= f64::from(cos_cc) * (1.0 + f64::from(PAD)), "n_a·n_b = {cc} > cone-cone bound {cos_cc}");
        }
    }

    /// G^u and the receiver cosine bound of all three VPL kinds (`pair_bound`), F_t^u, R_d^u and
    /// the triplet bound `U_j = R_d^u G^u F_t^u` against every sampled combination of a VPL in
    /// L, an irradiance point in I and a shading point in S, with no tolerance (the bounds are
    /// padded for f32 rounding, docs/design.md §2.2). f is formed as the visibility and estimate
    /// stages form it: `H = (Φ_k/lum Φ_k) · (F_t G)`, then `R_d(|x_i − x_s|) · H` in f64.
    #[test]
    fn pair_rd_and_triplet_bounds_at_or_above_every_sample(
        (scale, offset) in placement(),
        l in cluster(),
        i in cluster(),
        s in box_spec(),
        clamp_e in -4.0f64..=-1.0,
        d in material(),
        seed in any::<u64>(),
    ) {
        let mut rng = Rng::new(seed, 0, 1);
        let m = 8;
        let irr = make_cluster(&mut rng, &i, scale, offset, m);
        let shade = make_cluster(&mut rng, &ClusterSpec { bx: s, axis: DVec3::Z, half: PI }, scale, offset, m);
        let (irr_nodes, shade_nodes) = (one_node(&irr, 1.0), one_node(&shade, 1.0));
        let c2 = clamp2(scale, clamp_e);
        let phi: Vec<[f32; 3]> = (0..m).map(|_| [rng.next_f32() + 1e-3, rng.next_f32() + 1e-3, rng.next_f32() + 1e-3]).collect();
        let rdu = rd_bound(&d, &irr_nodes, 0, &shade_nodes, 0);
        prop_assert!(rdu.is_finite() && rdu >= 0.0, "R_d^u = {rdu}");
        for kind in VplKind::ALL {
            let light = match kind {
                VplKind::Surface => make_cluster(&mut rng, &l, scale, offset, m),
                VplKind::Point => {
                    // No emitter cone (the spot profile is ≤ 1): the node stores the full sphere.
                    let mut c = make_cluster(&mut rng, &l, scale, offset, m);
                    c.cos_half = -1.0;
                    c.axis = [0.0, 0.0, 1.0];
                    c
                }
                VplKind::Directional => make_directional(&mut rng, l.axis, l.half, m),
            };
            let ln = one_node(&light, phi.iter().map(|p| f64::from(luminance(*p))).sum());
            let pb = pair_bound(kind, &ln, 0, &irr_nodes, 0, c2);
            prop_assert!(pb.g.is_finite() && pb.g >= 0.0, "{kind:?}: G^u = {}", pb.g);
            let ftu = ft_bound(d.eta, pb.cos_recv);
            let clusters = Clusters {
                kind,
                lights: &ln,
                l: 0,
                irr: Some((&irr_nodes, 0, &d)),
                shading: &shade_nodes,
                s: 0,
                w: 1.0,
                rho_max: [0.0; 3],
                // The cluster's largest Φ_c/lum(Φ), as `LightTrees::chroma` forms it.
                chroma: phi.iter().fold([0.0f32; 3], |m, p| {
                    let w = per_unit_luminance(*p).unwrap_or([0.0; 3]);
                    std::array::from_fn(|c| m[c].max(w[c]))
                }),
            };
            let (_, u, e) = triplet_bound(&clusters, c2, 4);
            prop_assert!(u.is_finite() && u >= 0.0 && e.is_finite() && e >= 0.0, "{kind:?}: U = {u}, e = {e}");
            for _ in 0..PAIRS_PER_CASE {
                let (k, p, q) = (rng.below(m as u32) as usize, rng.below(m as u32) as usize, rng.below(m as u32) as usize);
                // A spot VPL's axis and cone are arbitrary: its profile is 0 or 1.
                let cos_spot = if kind == VplKind::Point { [-1.0, 0.0, 0.9][k % 3] } else { -1.0 };
                let (x, n) = (irr.points[p], irr.normals[p]);
                let (g, cos_r, _) = geometry_term(kind, light.points[k], light.normals[k], cos_spot, x, n, c2);
                prop_assert!(g <= pb.g, "{kind:?}: G {g} > G^u {}", pb.g);
                prop_assert!(cos_r <= pb.cos_recv, "{kind:?}: cos {cos_r} > cos^u {}", pb.cos_recv);
                let ft = fresnel_transmittance(d.eta, cos_r);
                prop_assert!(ft <= ftu, "{kind:?}: F_t {ft} > F_t^u {ftu}");
                // What the methods sum: the near-field kernel, at the node's kernel area
                // (one per object, so every point of the cluster has it).
                let area = irr_nodes.kernel_area[0];
                let rd = d.rd_point(d2(x, shade.points[q]), area);
                for (c, v) in rd.iter().enumerate() {
                    prop_assert!(*v <= rdu, "R_d[{c}] {v} > R_d^u {rdu}");
                }
                // H and f as the visibility and estimate stages form them.
                let gf = g * ft;
                let h = per_unit_luminance(phi[k]).map_or([0.0; 3], |w| w.map(|c| c * gf));
                let f: [f64; 3] = std::array::from_fn(|c| f64::from(rd[c]) * f64::from(h[c]));
                let lf = luminance_f64(f);
                prop_assert!(lf <= u, "{kind:?}: lum f {lf} > U_j {u}");
            }
        }
    }

    /// Clusters behind a cone: the receiver box lies beyond 90° + θ_c (plus the boxes' own
    /// angular size and the 1e-3 angle pad) from the light cone's axis, so no direction from L
    /// to R is within 90° of any normal in the cone. The cosine bound must be exactly 0 (so the
    /// renderer drops the triplet, docs/design.md §2.2), and so must G^u of a surface light and of a
    /// point light seen by a receiver cone facing away; every sample is 0 too.
    #[test]
    fn cone_bound_of_box_behind_cone_is_zero(
        axis in unit(),
        half in prop_oneof![1 => Just(0.0f64), 4 => 0.0f64..=(PI / 3.0)],
        behind in 0.0f64..=1.0,
        phi in 0.0f64..(2.0 * PI),
        (el, er) in (0.0f64..=0.02, 0.0f64..=0.02),
        (scale, offset) in placement(),
        seed in any::<u64>(),
    ) {
        // The difference box D has half-extent h = el + er ≤ 0.04 per axis around a centre at
        // distance 1. The bound works on the box of D's corners rotated into the cone's frame,
        // whose half-extent is ≤ √3 h per axis (a rotation row has L1 norm ≤ √3), so every
        // point of it is within 3h ≤ 0.12 of the centre: at most asin(0.12) < 0.121 rad off
        // the centre direction. Plus the 1e-3 angle pad of the cone (and of rounding) twice.
        let margin = 0.121 + 2e-3;
        let min_angle = PI / 2.0 + half + margin;
        let angle = min_angle + behind * (PI - min_angle);
        let (t, u) = axis.any_orthonormal_pair();
        let dir = axis * angle.cos() + (t * phi.cos() + u * phi.sin()) * angle.sin();
        let l = ClusterSpec { bx: BoxSpec { centre: DVec3::ZERO, extent: DVec3::splat(el) }, axis, half };
        // The receiver's cone faces away from the light too (its normals point along `dir`,
        // the light lies at −dir from it), with the same half-angle.
        let r = ClusterSpec { bx: BoxSpec { centre: dir, extent: DVec3::splat(er) }, axis: dir, half };
        let mut rng = Rng::new(seed, 0, 2);
        let (a, b) = (make_cluster(&mut rng, &l, scale, offset, 8), make_cluster(&mut rng, &r, scale, offset, 8));
        let d_min: [f32; 3] = std::array::from_fn(|k| b.lo[k] - a.hi[k]);
        let d_max: [f32; 3] = std::array::from_fn(|k| b.hi[k] - a.lo[k]);
        prop_assert_eq!(cone_box_cos_bound(a.axis, a.cos_half, d_min, d_max), 0.0);
        let (na, nb) = (one_node(&a, 1.0), one_node(&b, 1.0));
        let c2 = clamp2(scale, -2.0);
        let surface = pair_bound(VplKind::Surface, &na, 0, &nb, 0, c2);
        prop_assert_eq!(surface.g, 0.0, "surface light facing away: G^u {}", surface.g);
        // A receiver facing away from a point light: the receiver-side cosine is 0 as well.
        let point = pair_bound(VplKind::Point, &na, 0, &nb, 0, c2);
        prop_assert_eq!(point.g, 0.0, "receiver facing away: G^u {}", point.g);
        prop_assert_eq!(point.cos_recv, 0.0);
        for _ in 0..PAIRS_PER_CASE {
            let (i, j) = (rng.below(8) as usize, rng.below(8) as usize);
            let (g, _, _) = geometry_term(VplKind::Surface, a.points[i], a.normals[i], -1.0, b.points[j], b.normals[j], c2);
            prop_assert_eq!(g, 0.0);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Trees.

/// How a random point set is laid out.
#[derive(Debug, Clone, Copy)]
enum Layout {
    /// Uniform in a box of size `10^scale`.
    Random,
    /// Every point at one position with one normal.
    AllEqual,
    /// Points on 3 distinct positions (many exact ties in every split key).
    FewDistinct,
}

fn layout() -> impl Strategy<Value = Layout> {
    prop_oneof![2 => Just(Layout::Random), 1 => Just(Layout::AllEqual), 1 => Just(Layout::FewDistinct)]
}

/// `n` positions and unit normals following `layout`.
fn point_set(r: &mut Rng, n: usize, layout: Layout, scale: f64) -> Vec<(Vec3, Vec3)> {
    let random = |r: &mut Rng| {
        let p = DVec3::new(r.next_f64(), r.next_f64(), r.next_f64()) * 2.0 - 1.0;
        ((p * scale).as_vec3(), in_cone(r, DVec3::Y, PI).as_vec3())
    };
    let distinct: Vec<(Vec3, Vec3)> = (0..3).map(|_| random(r)).collect();
    (0..n)
        .map(|_| match layout {
            Layout::Random => random(r),
            Layout::AllEqual => distinct[0],
            Layout::FewDistinct => distinct[r.below(3) as usize],
        })
        .collect()
}

/// Independent of `validate`: every tree is full binary with `2m − 1` nodes over its `m`
/// points, children tile their parent's range, and a parent's box contains its children's.
fn check_forest(nodes: &NodeTable, roots: &[u32], points: usize) -> Result<(), String> {
    let mut reached = vec![false; nodes.len()];
    let mut covered = 0usize;
    for &root in roots {
        let mut stack = vec![root];
        let mut count = 0usize;
        while let Some(n) = stack.pop() {
            let nu = n as usize;
            if std::mem::replace(&mut reached[nu], true) {
                return Err(format!("node {n} reached twice"));
            }
            count += 1;
            if let Some((a, b)) = nodes.children(n) {
                let (au, bu) = (a as usize, b as usize);
                if nodes.begin[au] != nodes.begin[nu]
                    || nodes.end[au] != nodes.begin[bu]
                    || nodes.end[bu] != nodes.end[nu]
                {
                    return Err(format!("children of {n} do not tile its range"));
                }
                for c in [a, b] {
                    let (lo, hi, plo, phi) = (nodes.box_min(c), nodes.box_max(c), nodes.box_min(n), nodes.box_max(n));
                    if (0..3).any(|k| lo[k] < plo[k] || hi[k] > phi[k]) {
                        return Err(format!("box of {n} does not contain child {c}"));
                    }
                }
                stack.extend([a, b]);
            } else if nodes.count(n) != 1 {
                return Err(format!("leaf {n} holds {} points", nodes.count(n)));
            }
        }
        let m = nodes.count(root) as usize;
        if count != 2 * m - 1 {
            return Err(format!("tree at {root} has {count} nodes over {m} points"));
        }
        covered += m;
    }
    if covered != points || reached.iter().any(|r| !r) {
        return Err(format!(
            "roots cover {covered} of {points} points, or nodes are unreachable"
        ));
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    /// Light trees over random VPL sets of all three kinds (0..200 VPLs: empty, one, ties).
    #[test]
    fn light_trees_of_random_vpls_satisfy_invariants(
        n in prop_oneof![1 => Just(0usize), 1 => Just(1usize), 4 => 0usize..200],
        layout in layout(),
        scale in decades(-3.0, 3.0),
        seed in any::<u64>(),
    ) {
        let mut r = Rng::new(seed, 1, 0);
        let pts = point_set(&mut r, n, layout, scale);
        let mut v = VplTable::default();
        for (k, (p, nrm)) in pts.iter().enumerate() {
            let kind = VplKind::ALL[(k * 7 + r.below(3) as usize) % 3];
            let (p, cos_spot) = match kind {
                VplKind::Directional => (*nrm, -1.0),
                VplKind::Point => (*p, [-1.0, 0.5][k % 2]),
                VplKind::Surface => (*p, -1.0),
            };
            v.push(kind, p, *nrm, cos_spot, [r.next_f32(), 0.5, r.next_f32() * 1e-3]);
        }
        let t = build_light_trees(&v);
        t.validate().map_err(TestCaseError::fail)?;
        let roots: Vec<u32> = t.roots.iter().flatten().copied().collect();
        check_forest(&t.nodes, &roots, n).map_err(TestCaseError::fail)?;
        for kind in VplKind::ALL {
            prop_assert_eq!(t.roots[kind as usize].is_some(), v.kind.contains(&kind));
        }
    }

    /// Irradiance trees over random points in up to 4 objects (some empty).
    #[test]
    fn irradiance_trees_of_random_points_satisfy_invariants(
        counts in prop::collection::vec(prop_oneof![1 => Just(0usize), 1 => Just(1usize), 3 => 0usize..150], 1..5),
        layout in layout(),
        scale in decades(-3.0, 3.0),
        seed in any::<u64>(),
    ) {
        let mut r = Rng::new(seed, 1, 1);
        let mut t = IrradianceTable::default();
        for (o, &m) in counts.iter().enumerate() {
            let b = t.len() as u32;
            for (p, nrm) in point_set(&mut r, m, layout, scale) {
                t.push_cell(p, nrm, r.next_f32() + 1e-6, 1.0, o as u32);
            }
            t.ranges.push((b, t.len() as u32));
        }
        t.validate().map_err(TestCaseError::fail)?;
        let trees = build_irradiance_trees(&t);
        trees.validate().map_err(TestCaseError::fail)?;
        let roots: Vec<u32> = trees.roots.iter().flatten().copied().collect();
        check_forest(&trees.nodes, &roots, t.len()).map_err(TestCaseError::fail)?;
        for (o, &m) in counts.iter().enumerate() {
            prop_assert_eq!(trees.roots[o].is_some(), m > 0);
        }
    }

    /// Shading trees over random pixels of 1..8 rows each (a pixel always has spp ≥ 1 rows): translucent rows of 3 objects,
    /// diffuse rows, and background/emitter or zero-weight rows that get no tree.
    #[test]
    fn shading_trees_of_random_pixels_satisfy_invariants(
        rows in prop::collection::vec(1usize..8, 0..12),
        layout in layout(),
        scale in decades(-3.0, 3.0),
        seed in any::<u64>(),
    ) {
        let mut r = Rng::new(seed, 1, 2);
        let mut t = ShadingTable { first_pixel: 5, pixel_start: vec![0], ..ShadingTable::default() };
        let mut weight = Vec::new();
        for &m in &rows {
            let pts = point_set(&mut r, m, layout, scale);
            for (p, nrm) in pts {
                let kind = [ShadingKind::Translucent, ShadingKind::Diffuse, ShadingKind::Background, ShadingKind::Emitter][r.below(4) as usize];
                let object = if kind == ShadingKind::Translucent { r.below(3) } else { 7 };
                t.push(kind, p, nrm, 1.0 / m as f32, 0.9, object, 0, [0.0; 3]);
                weight.push(if r.below(5) == 0 { 0.0 } else { f64::from(r.next_f32()) + 1e-9 });
            }
            t.pixel_start.push(t.len() as u32);
        }
        t.validate().map_err(TestCaseError::fail)?;
        let trees = build_shading_trees(&t, &weight);
        trees.validate(&t, &weight).map_err(TestCaseError::fail)?;
        let roots: Vec<u32> = trees.roots.iter().map(|x| x.node).collect();
        check_forest(&trees.nodes, &roots, trees.order.len()).map_err(TestCaseError::fail)?;
        let included = (0..t.len())
            .filter(|&s| matches!(t.kind[s], ShadingKind::Translucent | ShadingKind::Diffuse) && weight[s] > 0.0)
            .count();
        prop_assert_eq!(trees.order.len(), included);
    }
}
