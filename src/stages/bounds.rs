//! Stage `bounds`: `U_j` (weighted by colour, `kernels::cut::bound_u_rgb`), `e_j` and `A_j W_j I_j` of a round's new triplets (docs/design.md §2.2), and whether each is summed exactly (its clusters hold no more point
//! combinations than its sample budget).
//!
//! Reads: the round context (light and irradiance trees, dipoles), the tile's shading trees,
//! the round's new triplet ids. Writes: the new triplets' `weight`, `bound`, `e` and `exact`
//! columns.
//!
//! The geometric bounds run over columns: the round's triplets are grouped by light kind
//! (and object, for `R_d^u`), their node ids gathered into id columns, and the batched
//! kernels of `kernels::bounds` evaluate them in lanes (packed SSE, checked in the assembly;
//! they give the same bits as the scalar kernels of `kernels::cut`). A sampled diffuse pair of
//! at most `TripletSettings::exact_bound` VPL × shading-row combinations then takes the exact
//! largest `G` over them where that is below its box bound.

use crate::kernels::bounds::{
    bound_of_values, exact_geometry_bound, ft_bound, geometry_values, pair_bounds_batch, rd_rgb_bounds_batch,
};
use crate::kernels::cut::{bound_e, bound_e_strata, bound_u_rgb};
use crate::tables::round::{ExactGMemo, RoundContext};
use crate::tables::triplet::{NO_NODE, Pass, Tile, TripletTable, Via};
use crate::tables::vpl::{VplKind, VplTable};

/// Scratch columns of the stage (a worker's, reused from round to round).
#[derive(Debug, Default)]
pub struct Scratch {
    ids: Vec<u32>,
    l: Vec<u32>,
    i: Vec<u32>,
    s: Vec<u32>,
    g: Vec<f32>,
    cos: Vec<f32>,
    rd: Vec<[f32; 3]>,
    /// The round's (light kind, object) groups and shared-pair objects.
    keys: Vec<(u8, u32)>,
    shared_objects: Vec<u32>,
}

/// Runs the stage over triplets `new` of `triplets`.
pub fn run(
    ctx: &RoundContext<'_>,
    tile: &Tile,
    triplets: &mut TripletTable,
    memo: &mut ExactGMemo,
    new: &[u32],
    scratch: &mut Scratch,
) {
    let n = ctx.settings.samples;
    let (lights, irr) = (ctx.lights, ctx.irr);
    // Cluster weights and the exact-sum test (scalar: a few loads per triplet).
    for &j in new {
        let j = j as usize;
        let (l, i, s) = (triplets.l[j], triplets.i[j], triplets.s[j]);
        let w = tile.shading_weight(s);
        if triplets.via[j] != Via::Lights {
            // A shared pair: W_S Φ_I, Φ_I the sum of its points' sampling weights; exact only
            // once it stands for its points' exact E_i.
            let phi = ctx
                .shared
                .map_or(0.0, |t| t.phi(irr.nodes.begin[i as usize], irr.nodes.end[i as usize]));
            triplets.weight[j] = w * phi;
            triplets.exact[j] = triplets.via[j] == Via::SharedExact;
            continue;
        }
        let a = if i == NO_NODE {
            1.0
        } else {
            irr.nodes.weight[i as usize]
        };
        let combos = u64::from(lights.nodes.count(l))
            * u64::from(if i == NO_NODE { 1 } else { irr.nodes.count(i) })
            * u64::from(tile.trees.nodes.count(s));
        triplets.weight[j] = a * w * lights.nodes.weight[l as usize];
        // A stratified diffuse pair draws `2 per` samples: summed exactly when that is no
        // cheaper, or when `samples` would be no cheaper (so a budget of every combination
        // still sums every pair exactly).
        let n_j = ctx
            .pair_strata(Via::Lights, l, i, Pass::Refine)
            .map_or(n, |(_, _, per)| n.max(2 * per));
        triplets.exact[j] = combos <= u64::from(n_j);
    }
    // Geometric bounds in lanes, one group per (kind, object); a round's triplets come from
    // one pixel, which sees few objects, so the groups are found by a scan.
    let mut keys = std::mem::take(&mut scratch.keys);
    let mut shared_objects = std::mem::take(&mut scratch.shared_objects);
    keys.clear();
    shared_objects.clear();
    for &j in new {
        if triplets.via[j as usize] != Via::Lights {
            let o = triplets.object[j as usize];
            if !shared_objects.contains(&o) {
                shared_objects.push(o);
            }
            continue;
        }
        let key = (triplets.kind[j as usize] as u8, triplets.object[j as usize]);
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    let sc = scratch;
    // Shared pairs, per object: U = Σ_c lum_c R_d,c^u(I, S) χ_c(I), with χ the largest
    // colour of the node's points' mean estimates. This bounds a sample whose estimate
    // A_i Ê_i^(q) / w_i is its point's mean (one estimate can be up to `shared_streams` times
    // that): it sets the heap's order and the σ floor, as U_j does for a triplet, without
    // the light cluster's `I_L G^u` that bounds a triplet's.
    for &object in &shared_objects {
        let (Some(dipole), Some(table)) = (ctx.dipole(object), ctx.shared) else {
            continue;
        };
        sc.ids.clear();
        sc.ids.extend(
            new.iter()
                .copied()
                .filter(|&j| triplets.via[j as usize] != Via::Lights && triplets.object[j as usize] == object),
        );
        let m = sc.ids.len();
        sc.i.clear();
        sc.i.extend(sc.ids.iter().map(|&j| triplets.i[j as usize]));
        sc.s.clear();
        sc.s.extend(sc.ids.iter().map(|&j| triplets.s[j as usize]));
        sc.rd.clear();
        sc.rd.resize(m, [0.0; 3]);
        rd_rgb_bounds_batch(dipole, &irr.nodes, &sc.i, &tile.trees.nodes, &sc.s, &mut sc.rd);
        for (k, &j) in sc.ids.iter().enumerate() {
            let j = j as usize;
            let u = if triplets.weight[j] > 0.0 {
                bound_u_rgb(sc.rd[k], table.chroma[triplets.i[j] as usize], [1.0, 1.0])
            } else {
                0.0
            };
            triplets.bound[j] = u;
            triplets.e[j] = pair_e(ctx, triplets, j, u, n);
        }
    }
    for &(kind, object) in &keys {
        sc.ids.clear();
        sc.ids.extend(new.iter().copied().filter(|&j| {
            triplets.via[j as usize] == Via::Lights
                && (triplets.kind[j as usize] as u8, triplets.object[j as usize]) == (kind, object)
        }));
        let kind = VplKind::ALL[kind as usize];
        let m = sc.ids.len();
        sc.l.clear();
        sc.l.extend(sc.ids.iter().map(|&j| triplets.l[j as usize]));
        sc.s.clear();
        sc.s.extend(sc.ids.iter().map(|&j| triplets.s[j as usize]));
        sc.g.clear();
        sc.g.resize(m, 0.0);
        sc.cos.clear();
        sc.cos.resize(m, 0.0);
        if object == u32::MAX {
            pair_bounds_batch(
                kind,
                &lights.nodes,
                &sc.l,
                &tile.trees.nodes,
                &sc.s,
                ctx.c2,
                &mut sc.g,
                &mut sc.cos,
            );
            let exact_limit = u64::from(ctx.settings.exact_bound);
            for (k, &j) in sc.ids.iter().enumerate() {
                let j = j as usize;
                let (l, s) = (triplets.l[j], triplets.s[j]);
                let small = || u64::from(lights.nodes.count(l)) * u64::from(tile.trees.nodes.count(s)) <= exact_limit;
                if exact_limit > 0 && !triplets.exact[j] && small() {
                    let range = (lights.nodes.begin[l as usize], lights.nodes.end[l as usize]);
                    let receiver = |r: u32| (tile.shading.position(r as usize), tile.shading.normal(r as usize));
                    let g = if tile.trees.nodes.count(s) == 1 {
                        let row = tile.shading_rows(s).next().expect("a node of one row");
                        let parent = triplets.parent[j];
                        memo_bound(memo, j, parent, kind, &lights.vpls, range, (row, receiver(row)), ctx.c2)
                    } else {
                        let wide = (range.0 as usize, range.1 as usize);
                        exact_geometry_bound(kind, &lights.vpls, wide, tile.shading_rows(s).map(receiver), ctx.c2)
                    };
                    sc.g[k] = sc.g[k].min(g);
                }
                let chroma = lights.chroma[l as usize];
                let u = bound_u_rgb(tile.rho_max(s), chroma, [sc.g[k], 1.0]);
                triplets.bound[j] = u;
                triplets.e[j] = pair_e(ctx, triplets, j, u, n);
            }
        } else {
            let Some(dipole) = ctx.dipole(object) else { continue };
            sc.i.clear();
            sc.i.extend(sc.ids.iter().map(|&j| triplets.i[j as usize]));
            pair_bounds_batch(
                kind,
                &lights.nodes,
                &sc.l,
                &irr.nodes,
                &sc.i,
                ctx.c2,
                &mut sc.g,
                &mut sc.cos,
            );
            sc.rd.clear();
            sc.rd.resize(m, [0.0; 3]);
            rd_rgb_bounds_batch(dipole, &irr.nodes, &sc.i, &tile.trees.nodes, &sc.s, &mut sc.rd);
            for (k, &j) in sc.ids.iter().enumerate() {
                let j = j as usize;
                let chroma = lights.chroma[triplets.l[j] as usize];
                let u = bound_u_rgb(sc.rd[k], chroma, [sc.g[k], ft_bound(dipole.eta, sc.cos[k])]);
                triplets.bound[j] = u;
                triplets.e[j] = bound_e(triplets.weight[j], u, n);
            }
        }
    }
    sc.keys = keys;
    sc.shared_objects = shared_objects;
}

/// The exact `G^u` of diffuse pair `j` (split from `parent`) of VPLs `[b, e)` of `kind` at
/// its one shading row `row` (position, normal): the padded largest of the VPLs' `G` values,
/// taken from the values the pixel stored for `parent` when they cover the range (a light
/// split's children lie inside their parent's VPLs), else computed and stored for `j`'s
/// descendants.
#[allow(clippy::too_many_arguments)]
fn memo_bound(
    memo: &mut ExactGMemo,
    j: usize,
    parent: u32,
    kind: VplKind,
    vpls: &VplTable,
    (b, e): (u32, u32),
    (row, receiver): (u32, (glam::Vec3, glam::Vec3)),
    c2: f32,
) -> f32 {
    let stored = memo.of.get(parent as usize).copied().filter(|&r| {
        memo.ranges
            .get(r as usize)
            .is_some_and(|&(b0, e0, row0, _)| row0 == row && b0 <= b && e <= e0)
    });
    let r = stored.unwrap_or_else(|| {
        let offset = memo.values.len() as u32;
        geometry_values(kind, vpls, (b as usize, e as usize), receiver, c2, &mut memo.values);
        memo.ranges.push((b, e, row, offset));
        (memo.ranges.len() - 1) as u32
    });
    if memo.of.len() <= j {
        memo.of.resize(j + 1, u32::MAX);
    }
    memo.of[j] = r;
    let (b0, _, _, offset) = memo.ranges[r as usize];
    let lo = (offset + b - b0) as usize;
    bound_of_values(&memo.values[lo..lo + (e - b) as usize])
}

/// `e_j` of pair `j` (shared or diffuse) of bound `u`: the stratified bound where the pair is
/// sampled in two strata (`RoundContext::pair_strata`), else that of `n` samples.
fn pair_e(ctx: &RoundContext<'_>, triplets: &TripletTable, j: usize, u: f64, n: u32) -> f64 {
    match ctx.pair_strata(triplets.via[j], triplets.l[j], triplets.i[j], Pass::Refine) {
        Some((_, q0, per)) => bound_e_strata(triplets.weight[j], u, q0, per),
        None => bound_e(triplets.weight[j], u, n),
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::rng::Rng;

    /// The memo's bound of a pair and of the sub-ranges its descendants cover equals the bound
    /// computed anew from the same VPLs, bit for bit, for each kind; a child whose parent
    /// stored nothing, or stored another row's values, computes its own.
    #[test]
    fn memo_bounds_equal_the_bounds_computed_anew() {
        let mut r = Rng::new(3, 0, 0);
        let mut v = || r.next_f32() * 2.0 - 1.0;
        for kind in VplKind::ALL {
            let mut vpls = VplTable::default();
            for _ in 0..200 {
                let p = Vec3::new(v(), v(), v()) * 3.0;
                let n = Vec3::new(v(), v(), v()).normalize_or(Vec3::Y);
                vpls.push(kind, p, n, if kind == VplKind::Point { 0.3 } else { -1.0 }, [1.0; 3]);
            }
            let rows = [
                (Vec3::new(0.1, -0.2, 0.3), Vec3::Y),
                (Vec3::new(-0.5, 0.4, 0.0), Vec3::X),
            ];
            let mut memo = ExactGMemo::default();
            let anew = |b: u32, e: u32, row: usize| {
                exact_geometry_bound(kind, &vpls, (b as usize, e as usize), std::iter::once(rows[row]), 1e-3)
            };
            // Triplet 0 (no parent) stores [20, 180) at row 0; 1 and 2 are its children; 3 is
            // a child of 1 at the other row, so it cannot use the stored values.
            let cases = [
                (0, u32::MAX, 20, 180, 0),
                (1, 0, 20, 90, 0),
                (2, 0, 90, 180, 0),
                (3, 1, 40, 60, 1),
                (4, 1, 41, 59, 0),
            ];
            for (j, parent, b, e, row) in cases {
                let got = memo_bound(&mut memo, j, parent, kind, &vpls, (b, e), (row as u32, rows[row]), 1e-3);
                assert_eq!(got.to_bits(), anew(b, e, row).to_bits(), "{kind:?} triplet {j}");
            }
            assert_eq!(
                memo.ranges.len(),
                2,
                "{kind:?}: triplets 1, 2 and 4 reuse triplet 0's values"
            );
        }
    }
}
