//! The bounds of docs/design.md §2.2 hold on the trees the renderer really builds: random
//! (light node, irradiance node, shading node) triples drawn from the trees of the shipped
//! scenes, checked against every point combination (or 10³ random ones) inside them.
//!
//! The trees are built through the library exactly as `src/frame/` does (BVH, VPLs, shading
//! points of the whole view, culled irradiance points, frame trees, one tile's shading trees),
//! at a small size: 20×20 pixels, 4 spp (so shading nodes hold up to 4 points), 128 VPLs and
//! 2048 irradiance points before culling.
//!
//! Per triple j = (L, I, S) and point combination (k, i, s) the sample is evaluated the way the
//! `visibility` and `estimate` stages evaluate it (`H = Φ_k/lum Φ_k · F_t · G` in f32, then
//! `f = K(|x_i − x_s|², A_i) · H` with K the near-field kernel `Dipole::rd_point`, which is R_d
//! beyond two point spacings and R_d integrated over the point's area within them), and checked against the bounds with no tolerance at all: the
//! bounds are padded outward by a relative 1e-5 (docs/design.md §2.2) precisely so that f32 rounding
//! never puts a sample above them, so any sample above is a bug.
//!
//! On triples small enough to enumerate (≤ 10⁴ combinations) the exact standard deviation of
//! `lum f` (visibility included, as the renderer sees it) under the sampling distribution of
//! docs/design.md §2.3 (k ∝ lum Φ_k, i ∝ A_i, s ∝ w_s F_t,s) is also checked against Popoviciu's
//! `U_j / 2`, the bound `e_j` is built on.

// `!(v <= bound)` is how this file (like the crate) says "above the bound, NaN included": a
// NaN sample must count as a violation, which the lint's suggested `partial_cmp` form hides.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::Path;

use glam::Vec3;
use rayon::prelude::*;
use tricut::kernels::bounds::{
    PAD, exact_geometry_bound, ft_bound, pair_bound, pair_bounds_batch, rd_bound, rd_bound_rgb, rd_bounds_batch,
    rd_rgb_bounds_batch,
};
use tricut::kernels::cut::{Clusters, bound_u_rgb, triplet_bound};
use tricut::kernels::gather::shadow_ray;
use tricut::kernels::geometry::geometry_term;
use tricut::physics::{Dipole, fresnel_transmittance, luminance_f64, per_unit_luminance};
use tricut::rng::Rng;
use tricut::scene::{MaterialKind, Overrides, World, load_scene};
use tricut::stages;
use tricut::tables::bvh::Bvh;
use tricut::tables::shading::VisiblePoints;
use tricut::tables::tree::{IrradianceTrees, LightTrees, NodeTable};
use tricut::tables::triplet::Tile;
use tricut::tables::vpl::VplKind;

/// Random triples per scene (3 scenes: 30,000 in all).
const TRIPLES: usize = 10_000;
/// Random diffuse pairs (L, S) per scene with diffuse surfaces.
const PAIRS: usize = 2000;
/// Random point combinations per triple that is too large to enumerate.
const COMBOS: usize = 1000;
/// Largest triple enumerated exactly.
const ENUMERATE: u64 = 10_000;

/// One scene's tables and trees, built as `frame::render` builds them.
struct Built {
    world: World,
    bvh: Bvh,
    lights: LightTrees,
    irr: IrradianceTrees,
    tile: Tile,
    c2: f32,
    /// `V(k, i)` per (tree-order VPL, tree-order irradiance point), as the renderer traces it.
    vis: Vec<bool>,
}

fn build(name: &str) -> Built {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(format!("{name}.toml"));
    let (w, h) = (20, 20);
    let world = load_scene(
        &path,
        &Overrides {
            width: Some(w),
            height: Some(h),
            spp: Some(4),
            vpls: Some(128),
            irradiance_points: Some(2048),
            method: Some("triplet".into()),
            ..Overrides::default()
        },
    )
    .unwrap_or_else(|e| panic!("load {name}: {e}"));
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let (vpls, _) = stages::vpls::run(&world, &bvh);
    vpls.validate().unwrap();
    let shading = stages::shading::run(&world, &bvh, 0, w * h);
    shading.validate().unwrap();
    let mut visible = VisiblePoints::default();
    visible.add(&shading);
    let (irr, _) = stages::irradiance::run(&world, &visible, false);
    irr.validate().unwrap();
    let (lights, irr) = stages::trees::run(&vpls, &irr);
    lights.validate().unwrap();
    irr.validate().unwrap();
    let tile = stages::trees::run_tile(&world, shading, None);
    tile.trees.validate(&tile.shading, &tile.weight).unwrap();
    let c2 = world.vpls.clamp * world.vpls.clamp;
    let (nk, ni) = (lights.vpls.len(), irr.points.len());
    let vis = (0..nk * ni)
        .into_par_iter()
        .map(|j| {
            let (k, i) = (j / ni, j % ni);
            let v = &lights.vpls;
            let (x, n) = (irr.points.position(i), irr.points.normal(i));
            let (y, n_k) = (v.position(k), v.normal(k));
            let (g, _, dir) = geometry_term(v.kind[k], y, n_k, v.cos_spot[k], x, n, c2);
            if !(g > 0.0) {
                return false;
            }
            let (o, d, t) = shadow_ray(&bvh, v.kind[k], y, n_k, x, n, dir);
            bvh.unoccluded(o, d, t)
        })
        .collect();
    Built {
        world,
        bvh,
        lights,
        irr,
        tile,
        c2,
        vis,
    }
}

/// A node of the tree under `root`: walk down to a random child, stopping at each level with
/// probability `stop` (so roots, inner nodes of every depth and leaves all occur).
fn random_node(r: &mut Rng, nodes: &NodeTable, root: u32, stop: f32) -> u32 {
    let mut n = root;
    while let Some((a, b)) = nodes.children(n) {
        if r.next_f32() < stop {
            break;
        }
        n = if r.next_f32() < 0.5 { a } else { b };
    }
    n
}

fn dipole_of(world: &World, object: u32) -> &Dipole {
    match &world.materials[world.objects[object as usize].material as usize].kind {
        MaterialKind::Translucent { dipole, .. } => dipole,
        other => panic!("object {object} is not translucent: {other:?}"),
    }
}

/// What a scene's checks found.
#[derive(Debug, Default)]
struct Summary {
    triples: usize,
    enumerated: usize,
    samples: u64,
    /// Triples whose bound `U_j` is 0 (dropped by the renderer): every sample must be 0.
    zero_bounds: usize,
    /// Largest `sample / bound` seen for G, F_t, R_d and lum f.
    worst: [f64; 4],
    /// Largest `std / (U/2)` over the enumerated triples.
    worst_std: f64,
    violations: Vec<String>,
}

impl Summary {
    fn record(&mut self, what: usize, v: impl Into<f64>, bound: impl Into<f64>, msg: impl FnOnce() -> String) {
        let (v, bound) = (v.into(), bound.into());
        if bound > 0.0 {
            self.worst[what] = self.worst[what].max(v / bound);
        }
        if !(v <= bound) && self.violations.len() < 20 {
            self.violations.push(msg());
        }
    }
}

/// Every point combination of (L, I, S) if there are at most [`ENUMERATE`], else [`COMBOS`]
/// random ones: `(k, i, shading row)`, with `k`, `i` tree-order positions.
fn combinations(r: &mut Rng, b: &Built, l: u32, i: u32, s: u32) -> (bool, Vec<(u32, u32, u32)>) {
    let (ln, inodes, sn) = (&b.lights.nodes, &b.irr.nodes, &b.tile.trees.nodes);
    let rows: Vec<u32> = b.tile.shading_rows(s).collect();
    let total = u64::from(ln.count(l)) * u64::from(inodes.count(i)) * rows.len() as u64;
    debug_assert_eq!(rows.len() as u32, sn.count(s));
    if total <= ENUMERATE {
        let mut out = Vec::with_capacity(total as usize);
        for k in ln.begin[l as usize]..ln.end[l as usize] {
            for p in inodes.begin[i as usize]..inodes.end[i as usize] {
                out.extend(rows.iter().map(|&row| (k, p, row)));
            }
        }
        (true, out)
    } else {
        let pick = |r: &mut Rng, t: &NodeTable, n: u32| t.begin[n as usize] + r.below(t.count(n));
        let out = (0..COMBOS)
            .map(|_| {
                let k = pick(r, ln, l);
                let p = pick(r, inodes, i);
                (k, p, rows[r.below(rows.len() as u32) as usize])
            })
            .collect();
        (false, out)
    }
}

/// Checks [`TRIPLES`] random translucent triples of scene `name`.
fn check_triples(name: &str, seed: u64) -> Summary {
    let b = build(name);
    let (lights, irr, tile) = (&b.lights, &b.irr, &b.tile);
    let roots: Vec<_> = tile.trees.roots.iter().filter(|r| r.object != u32::MAX).collect();
    let kinds: Vec<(VplKind, u32)> = VplKind::ALL
        .into_iter()
        .filter_map(|k| lights.roots[k as usize].map(|r| (k, r)))
        .collect();
    assert!(
        !roots.is_empty() && !kinds.is_empty(),
        "{name}: no translucent shading trees or no lights"
    );
    let mut r = Rng::new(seed, 0, 0);
    let mut sum = Summary::default();
    let ni = irr.points.len();
    // (kind, object), (L, I, S), (G^u, cos^u, R_d^u) of every triple, to compare with the
    // batched kernels the bounds stage runs.
    let mut checked_bounds = Vec::with_capacity(TRIPLES);
    while sum.triples < TRIPLES {
        let root = roots[r.below(roots.len() as u32) as usize];
        let Some(Some(i_root)) = irr.roots.get(root.object as usize) else {
            continue; // an object whose irradiance points were all culled gets no triplet
        };
        let (kind, l_root) = kinds[r.below(kinds.len() as u32) as usize];
        let l = random_node(&mut r, &lights.nodes, l_root, 0.12);
        let i = random_node(&mut r, &irr.nodes, *i_root, 0.12);
        let s = random_node(&mut r, &tile.trees.nodes, root.node, 0.3);
        let dipole = dipole_of(&b.world, root.object);
        let eta = dipole.eta;
        let pb = pair_bound(kind, &lights.nodes, l, &irr.nodes, i, b.c2);
        let ftu = ft_bound(eta, pb.cos_recv);
        let rdu = rd_bound(dipole, &irr.nodes, i, &tile.trees.nodes, s);
        let clusters = Clusters {
            kind,
            lights: &lights.nodes,
            l,
            irr: Some((&irr.nodes, i, dipole)),
            shading: &tile.trees.nodes,
            s,
            w: tile.shading_weight(s),
            rho_max: [0.0; 3],
            chroma: lights.chroma[l as usize],
        };
        let (weight, u, _) = triplet_bound(&clusters, b.c2, 4);
        let expect_weight = irr.nodes.weight[i as usize] * tile.shading_weight(s) * lights.nodes.weight[l as usize];
        assert_eq!(weight, expect_weight, "{name}: A W I of triplet ({l}, {i}, {s})");
        assert_eq!(
            u.to_bits(),
            bound_u_rgb(
                rd_bound_rgb(dipole, &irr.nodes, i, &tile.trees.nodes, s),
                lights.chroma[l as usize],
                [pb.g, ftu]
            )
            .to_bits(),
            "{name}: U_j of triplet ({l}, {i}, {s}) is not the colour-weighted R_d^u G^u F_t^u"
        );
        checked_bounds.push(((kind, root.object), (l, i, s), (pb.g, pb.cos_recv, rdu)));
        sum.triples += 1;
        sum.zero_bounds += usize::from(u == 0.0);
        let (all, combos) = combinations(&mut r, &b, l, i, s);
        // Exact moments of lum f under p(k, i, s) = lum Φ_k / I · A_i / A · w_s / W.
        let (lum_l, a_i, w_s) = (
            lights.nodes.weight[l as usize],
            irr.nodes.weight[i as usize],
            tile.shading_weight(s),
        );
        let mut moments = Vec::with_capacity(if all { combos.len() } else { 0 });
        for &(k, p, row) in &combos {
            let (ku, pu, rowu) = (k as usize, p as usize, row as usize);
            let v = &lights.vpls;
            let (x, n) = (irr.points.position(pu), irr.points.normal(pu));
            let (g, cos_r, _) = geometry_term(kind, v.position(ku), v.normal(ku), v.cos_spot[ku], x, n, b.c2);
            let ctx = || format!("{name}: {kind:?} triplet (L {l}, I {i}, S {s}), VPL {k}, point {p}, row {row}");
            sum.record(0, g, pb.g, || format!("{}: G {g} > G^u {}", ctx(), pb.g));
            let ft = fresnel_transmittance(eta, cos_r);
            sum.record(1, ft, ftu, || {
                format!("{}: F_t({cos_r}) = {ft} > F_t^u {ftu} (cos^u {})", ctx(), pb.cos_recv)
            });
            let r2 = x.distance_squared(tile.shading.position(rowu));
            // What every method sums: R_d through the near-field kernel at the point's area.
            let rd = dipole.rd_point(r2, irr.points.kernel_area[pu]);
            for (c, &rdc) in rd.iter().enumerate() {
                sum.record(2, rdc, rdu, || {
                    format!("{}: R_d[{c}]({r2}) = {rdc} > R_d^u {rdu}", ctx())
                });
            }
            // H exactly as the visibility stage forms it (V = 1 here: V only lowers f).
            let gf = g * ft;
            let h = match per_unit_luminance(v.phi[ku]) {
                Some(unit) if gf > 0.0 => unit.map(|c| c * gf),
                _ => [0.0; 3],
            };
            // f in f64, as the estimate stage forms it.
            let f: [f64; 3] = std::array::from_fn(|c| f64::from(rd[c]) * f64::from(h[c]));
            let lf = luminance_f64(f);
            sum.record(3, lf, u, || format!("{}: lum f {lf} > U_j {u}", ctx()));
            sum.samples += 1;
            if all {
                let prob = (lights.prefix[ku + 1] - lights.prefix[ku]) / lum_l
                    * ((irr.prefix[pu + 1] - irr.prefix[pu]) / a_i)
                    * (tile.weight[rowu] / w_s);
                let visible = b.vis[ku * ni + pu];
                moments.push((prob, if visible { lf } else { 0.0 }));
            }
        }
        if all {
            sum.enumerated += 1;
            let total: f64 = moments.iter().map(|m| m.0).sum();
            // The probabilities are ratios of prefix differences: they sum to 1 within f64
            // rounding of at most 10⁴ terms.
            assert!((total - 1.0).abs() < 1e-9, "{name}: probabilities sum to {total}");
            let mean: f64 = moments.iter().map(|m| m.0 * m.1).sum();
            let var: f64 = moments.iter().map(|m| m.0 * (m.1 - mean).powi(2)).sum();
            let half = 0.5 * u;
            let std = var.sqrt();
            if half > 0.0 {
                sum.worst_std = sum.worst_std.max(std / half);
            }
            // Popoviciu: var ≤ U²/4 exactly for values in [0, U]; the two-pass f64 moments of
            // ≤ 10⁴ terms carry ~1e-12 relative rounding, so 1e-9 relative is room enough.
            if !(std <= half * (1.0 + 1e-9)) && sum.violations.len() < 20 {
                sum.violations.push(format!(
                    "{name}: triplet (L {l}, I {i}, S {s}): exact std of lum f {std} > U_j/2 = {half}"
                ));
            }
        }
    }
    assert_batches_equal_scalar(&b, name, &checked_bounds);
    eprintln!("{name}: {sum:?}");
    sum
}

type CheckedBound = ((VplKind, u32), (u32, u32, u32), (f32, f32, f32));

/// The bounds stage does not call the scalar kernels checked above but their batched forms
/// (`pair_bounds_batch`, `rd_bounds_batch`, grouped by kind and object): they must give the
/// same bits on these triples, or the checks above say nothing about the renderer.
fn assert_batches_equal_scalar(b: &Built, name: &str, checked: &[CheckedBound]) {
    let mut groups: Vec<(VplKind, u32)> = checked.iter().map(|c| c.0).collect();
    groups.sort_unstable();
    groups.dedup();
    for (kind, object) in groups {
        let rows: Vec<&CheckedBound> = checked.iter().filter(|c| c.0 == (kind, object)).collect();
        let l: Vec<u32> = rows.iter().map(|c| c.1.0).collect();
        let i: Vec<u32> = rows.iter().map(|c| c.1.1).collect();
        let s: Vec<u32> = rows.iter().map(|c| c.1.2).collect();
        let n = rows.len();
        let (mut g, mut cos, mut rd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        pair_bounds_batch(kind, &b.lights.nodes, &l, &b.irr.nodes, &i, b.c2, &mut g, &mut cos);
        let dipole = dipole_of(&b.world, object);
        rd_bounds_batch(dipole, &b.irr.nodes, &i, &b.tile.trees.nodes, &s, &mut rd);
        let mut rgb = vec![[0.0f32; 3]; n];
        rd_rgb_bounds_batch(dipole, &b.irr.nodes, &i, &b.tile.trees.nodes, &s, &mut rgb);
        for (k, c) in rows.iter().enumerate() {
            let (sg, sc, srd) = c.2;
            let (_, ci, cs) = c.1;
            let scalar = rd_bound_rgb(dipole, &b.irr.nodes, ci, &b.tile.trees.nodes, cs);
            assert_eq!(
                rgb[k].map(f32::to_bits),
                scalar.map(f32::to_bits),
                "{name}: per-channel R_d^u batch vs scalar"
            );
            assert_eq!(
                rgb[k][0].max(rgb[k][1]).max(rgb[k][2]).to_bits(),
                rd[k].to_bits(),
                "{name}: R_d^u is the largest channel"
            );
            assert!(
                g[k].to_bits() == sg.to_bits() && cos[k].to_bits() == sc.to_bits() && rd[k].to_bits() == srd.to_bits(),
                "{name}: {kind:?} triple {:?}: batch ({}, {}, {}) vs scalar ({sg}, {sc}, {srd})",
                c.1,
                g[k],
                cos[k],
                rd[k]
            );
        }
    }
}

/// Checks [`PAIRS`] random diffuse pairs (L, S) of scene `name`: `G ≤ G^u` and
/// `lum f ≤ U = max_c ρ_c/π · G^u` with `f = ρ/π · Φ_k/lum Φ_k · G` as the estimate stage
/// forms it.
fn check_pairs(name: &str, seed: u64) -> Summary {
    let b = build(name);
    let (lights, tile) = (&b.lights, &b.tile);
    let roots: Vec<_> = tile.trees.roots.iter().filter(|r| r.object == u32::MAX).collect();
    let kinds: Vec<(VplKind, u32)> = VplKind::ALL
        .into_iter()
        .filter_map(|k| lights.roots[k as usize].map(|r| (k, r)))
        .collect();
    assert!(!roots.is_empty(), "{name}: no diffuse shading trees");
    let mut r = Rng::new(seed, 0, 1);
    let mut sum = Summary::default();
    while sum.triples < PAIRS {
        let root = roots[r.below(roots.len() as u32) as usize];
        let (kind, l_root) = kinds[r.below(kinds.len() as u32) as usize];
        let l = random_node(&mut r, &lights.nodes, l_root, 0.12);
        let s = random_node(&mut r, &tile.trees.nodes, root.node, 0.3);
        let pb = pair_bound(kind, &lights.nodes, l, &tile.trees.nodes, s, b.c2);
        let clusters = Clusters {
            kind,
            lights: &lights.nodes,
            l,
            irr: None,
            shading: &tile.trees.nodes,
            s,
            w: tile.shading_weight(s),
            rho_max: tile.rho_max(s),
            chroma: lights.chroma[l as usize],
        };
        let (_, u, _) = triplet_bound(&clusters, b.c2, 4);
        sum.triples += 1;
        sum.zero_bounds += usize::from(u == 0.0);
        let rows: Vec<u32> = tile.shading_rows(s).collect();
        let total = u64::from(lights.nodes.count(l)) * rows.len() as u64;
        let combos: Vec<(u32, u32)> = if total <= ENUMERATE {
            (lights.nodes.begin[l as usize]..lights.nodes.end[l as usize])
                .flat_map(|k| rows.iter().map(move |&row| (k, row)))
                .collect()
        } else {
            (0..COMBOS)
                .map(|_| {
                    let k = lights.nodes.begin[l as usize] + r.below(lights.nodes.count(l));
                    (k, rows[r.below(rows.len() as u32) as usize])
                })
                .collect()
        };
        sum.enumerated += usize::from(total <= ENUMERATE);
        // The exact bound of a small pair (TripletSettings::exact_bound), as the bounds stage
        // computes it: never above the box bound, and with U built on it as the stage builds
        // it, never below a sample either (checked with the rest below).
        let range = (
            lights.nodes.begin[l as usize] as usize,
            lights.nodes.end[l as usize] as usize,
        );
        let exact_g = exact_geometry_bound(
            kind,
            &lights.vpls,
            range,
            rows.iter()
                .map(|&row| (tile.shading.position(row as usize), tile.shading.normal(row as usize))),
            b.c2,
        );
        sum.record(0, exact_g, pb.g, || {
            format!(
                "{name}: {kind:?} pair (L {l}, S {s}): exact G^u {exact_g} > box G^u {}",
                pb.g
            )
        });
        let u_exact = bound_u_rgb(tile.rho_max(s), lights.chroma[l as usize], [pb.g.min(exact_g), 1.0]);
        let mut largest_g = 0.0f32;
        for (k, row) in combos {
            let (ku, rowu) = (k as usize, row as usize);
            let v = &lights.vpls;
            let (x, n): (Vec3, Vec3) = (tile.shading.position(rowu), tile.shading.normal(rowu));
            let (g, _, _) = geometry_term(kind, v.position(ku), v.normal(ku), v.cos_spot[ku], x, n, b.c2);
            let ctx = || format!("{name}: {kind:?} pair (L {l}, S {s}), VPL {k}, row {row}");
            sum.record(0, g, pb.g, || format!("{}: G {g} > G^u {}", ctx(), pb.g));
            sum.record(0, g, exact_g, || format!("{}: G {g} > exact G^u {exact_g}", ctx()));
            largest_g = largest_g.max(g);
            let MaterialKind::Diffuse { albedo } = b.world.materials[tile.shading.material[rowu] as usize].kind else {
                panic!("{name}: row {row} of a diffuse tree is not diffuse");
            };
            let w = per_unit_luminance(v.phi[ku]).unwrap_or([0.0; 3]);
            let sc = g / std::f32::consts::PI;
            let f: [f64; 3] = std::array::from_fn(|c| f64::from(albedo[c] * (w[c] * sc)));
            let lf = luminance_f64(f);
            sum.record(3, lf, u, || format!("{}: lum f {lf} > U {u}", ctx()));
            sum.record(3, lf, u_exact, || {
                format!("{}: lum f {lf} > U {u_exact} (exact G^u)", ctx())
            });
            sum.samples += 1;
        }
        // Enumerated, the exact bound is the largest G itself, padded: as tight as a bound can
        // be (a looser one would still pass the checks above).
        if total <= ENUMERATE && exact_g != largest_g * (1.0 + PAD) {
            sum.violations.push(format!(
                "{name}: {kind:?} pair (L {l}, S {s}): exact G^u {exact_g} is not the largest G {largest_g} padded"
            ));
        }
    }
    let _ = &b.bvh;
    eprintln!("{name} pairs: {sum:?}");
    sum
}

fn assert_clean(name: &str, s: &Summary, min_enumerated: usize) {
    assert!(
        s.violations.is_empty(),
        "{name}: {} bound violations, first: {:#?}",
        s.violations.len(),
        s.violations
    );
    // The random descent must reach small triples too, or the enumeration checks nothing.
    assert!(
        s.enumerated >= min_enumerated,
        "{name}: only {} of {} triples enumerated",
        s.enumerated,
        s.triples
    );
}

#[test]
fn triplet_bounds_on_bunny_trees_never_below_any_sample() {
    let s = check_triples("bunny", 1);
    assert_clean("bunny", &s, 500);
}

#[test]
fn triplet_bounds_on_cornell_trees_never_below_any_sample() {
    let s = check_triples("cornell", 2);
    assert_clean("cornell", &s, 500);
}

#[test]
fn triplet_bounds_on_slab_trees_never_below_any_sample() {
    // The slab has one directional VPL: its light tree is a single leaf (the one-element case).
    let s = check_triples("slab", 3);
    assert_clean("slab", &s, 500);
}

#[test]
fn pair_bounds_on_bunny_and_cornell_diffuse_trees_never_below_any_sample() {
    for (name, seed) in [("bunny", 4), ("cornell", 5)] {
        let s = check_pairs(name, seed);
        assert_clean(name, &s, 200);
    }
}

#[test]
fn pair_bounds_on_sun_sky_and_spot_diffuse_trees_never_below_any_sample() {
    // Directional VPLs (a sun and an environment) and a spot light, beside bounce VPLs: the
    // kinds the two scenes above lack, for the box bounds and the exact bound alike.
    for (name, seed) in [("bench/room-skin-sun-env", 6), ("bench/spheres-ketchup-skin-spot", 7)] {
        let s = check_pairs(name, seed);
        assert_clean(name, &s, 200);
    }
}
