//! Stage `bounds`: `U_j`, `e_j` and `A_j W_j I_j` of the round's new triplets (docs/design.md
//! §2.2), and whether each is summed exactly (its clusters hold no more point combinations
//! than its sample budget).
//!
//! Reads: the light and irradiance trees, the tile's shading trees, the new triplets'
//! clusters. Writes: the triplets' `weight`, `bound`, `e` and `exact` columns.
//!
//! The geometric bounds run over columns: triplets are grouped by light kind (and object,
//! for `R_d^u`), their node ids gathered into id columns, and the batched kernels of
//! `kernels::bounds` evaluate them in lanes (packed SSE, checked in the assembly; they give
//! the same bits as the scalar kernels of `kernels::cut`).

use crate::kernels::bounds::{ft_bound, pair_bounds_batch, rd_bounds_batch};
use crate::kernels::cut::{bound_e, bound_u};
use crate::scene::{MaterialKind, World};
use crate::tables::tree::{IrradianceTrees, LightTrees};
use crate::tables::triplet::{NO_NODE, Tile, TripletSettings};
use crate::tables::vpl::VplKind;

/// Runs the stage over triplets `new` of `tile`.
pub fn run(
    world: &World,
    settings: &TripletSettings,
    lights: &LightTrees,
    irr: &IrradianceTrees,
    tile: &mut Tile,
    new: &[u32],
    c2: f32,
) {
    let n = settings.samples;
    // Cluster weights and the exact-sum test (scalar: a few loads per triplet).
    for &j in new {
        let j = j as usize;
        let t = &tile.triplets;
        let (l, i, s) = (t.l[j], t.i[j], t.s[j]);
        let w = tile.shading_weight(s);
        let a = if i == NO_NODE {
            1.0
        } else {
            irr.nodes.weight[i as usize]
        };
        let combos = u64::from(lights.nodes.count(l))
            * u64::from(if i == NO_NODE { 1 } else { irr.nodes.count(i) })
            * u64::from(tile.trees.nodes.count(s));
        tile.triplets.weight[j] = a * w * lights.nodes.weight[l as usize];
        tile.triplets.exact[j] = combos <= u64::from(n);
    }
    // Geometric bounds in lanes, one group per (kind, object).
    let mut groups: Vec<((u8, u32), Vec<u32>)> = Vec::new();
    for &j in new {
        let j = j as usize;
        let key = (tile.triplets.kind[j] as u8, tile.triplets.object[j]);
        match groups.iter_mut().find(|g| g.0 == key) {
            Some(g) => g.1.push(j as u32),
            None => groups.push((key, vec![j as u32])),
        }
    }
    for ((kind, object), ids) in groups {
        let kind = VplKind::ALL[kind as usize];
        let t = &tile.triplets;
        let l_ids: Vec<u32> = ids.iter().map(|&j| t.l[j as usize]).collect();
        let s_ids: Vec<u32> = ids.iter().map(|&j| t.s[j as usize]).collect();
        let mut g = vec![0.0f32; ids.len()];
        let mut cos = vec![0.0f32; ids.len()];
        let u: Vec<f64> = if object == u32::MAX {
            pair_bounds_batch(
                kind,
                &lights.nodes,
                &l_ids,
                &tile.trees.nodes,
                &s_ids,
                c2,
                &mut g,
                &mut cos,
            );
            ids.iter()
                .zip(&g)
                .map(|(&j, g)| bound_u([tile.rho_max(world, t.s[j as usize]), *g, 1.0]))
                .collect()
        } else {
            let MaterialKind::Translucent { dipole, .. } =
                &world.materials[world.objects[object as usize].material as usize].kind
            else {
                continue;
            };
            let i_ids: Vec<u32> = ids.iter().map(|&j| t.i[j as usize]).collect();
            pair_bounds_batch(kind, &lights.nodes, &l_ids, &irr.nodes, &i_ids, c2, &mut g, &mut cos);
            let mut rd = vec![0.0f32; ids.len()];
            rd_bounds_batch(dipole, &irr.nodes, &i_ids, &tile.trees.nodes, &s_ids, &mut rd);
            (0..ids.len())
                .map(|k| bound_u([rd[k], g[k], ft_bound(dipole.eta, cos[k])]))
                .collect()
        };
        for (&j, u) in ids.iter().zip(u) {
            let j = j as usize;
            tile.triplets.bound[j] = u;
            tile.triplets.e[j] = bound_e(tile.triplets.weight[j], u, n);
        }
    }
}
