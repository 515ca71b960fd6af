//! Stage `heap`: seeds a pixel's cut with the root triplets and, in every later round, pops
//! the triplets with the largest bound `e_j` from it and splits one cluster of each
//! (docs/design.md §2.4).
//!
//! Reads: the round context (light and irradiance trees, settings), the tile's shading trees,
//! the pixel's cut. Writes: the pixel's cut (popped parents leave it and its running sums)
//! and new triplet rows (the children, whose bounds the `bounds` stage fills), listed in the
//! round table's `new`.
//!
//! A round pops `max(1, cut size / pop_divisor)` triplets: a number that depends only on the
//! pixel's own state, never on other pixels or the tiling.

use crate::kernels::bounds::box_distance2;
use crate::kernels::cut::{Clusters, triplet_bound};
use crate::tables::round::{PixelState, RoundContext, RoundTable};
use crate::tables::tree::{IrradianceTrees, LightTrees, NodeTable};
use crate::tables::triplet::{NO_NODE, SplitRule, Tile, TripletTable, Via};
use crate::tables::vpl::VplKind;

/// A child triplet to create.
#[derive(Debug, Clone, Copy)]
struct Child {
    kind: VplKind,
    via: Via,
    l: u32,
    i: u32,
    s: u32,
    s_root: u32,
    object: u32,
    /// The triplet it is split from.
    parent: u32,
}

/// Which cluster to split.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Which {
    L,
    I,
    S,
}

fn dist(a: &NodeTable, i: u32, b: &NodeTable, j: u32, floor: f32) -> f32 {
    box_distance2(a.box_min(i), a.box_max(i), b.box_min(j), b.box_max(j))
        .sqrt()
        .max(floor)
}

/// The Multidimensional Lightcuts heuristic: the splittable cluster whose box diagonal is
/// largest relative to its distance to the other clusters. Directional light clusters are
/// boxes of directions, whose diagonal is already an angle-like size.
fn split_by_diagonal(lights: &LightTrees, irr: &IrradianceTrees, tile: &Tile, c: &Child, floor: f32) -> Option<Which> {
    let (ln, sn) = (&lights.nodes, &tile.trees.nodes);
    let mut best: Option<(f32, Which)> = None;
    let mut consider = |score: f32, w: Which| {
        if best.is_none_or(|(b, _)| score > b) {
            best = Some((score, w));
        }
    };
    let other_for_l = if c.i == NO_NODE { (sn, c.s) } else { (&irr.nodes, c.i) };
    // A shared pair has no light cluster to split.
    let lights_own = c.via == Via::Lights;
    if lights_own && !ln.is_leaf(c.l) {
        let score = if c.kind == VplKind::Directional {
            ln.diag(c.l)
        } else {
            ln.diag(c.l) / dist(ln, c.l, other_for_l.0, other_for_l.1, floor)
        };
        consider(score, Which::L);
    }
    if c.i != NO_NODE && !irr.nodes.is_leaf(c.i) {
        let to_s = dist(&irr.nodes, c.i, sn, c.s, floor);
        let to_l = if c.kind == VplKind::Directional || !lights_own {
            to_s
        } else {
            dist(&irr.nodes, c.i, ln, c.l, floor)
        };
        consider(irr.nodes.diag(c.i) / to_s.min(to_l), Which::I);
    }
    if !sn.is_leaf(c.s) {
        let to = if c.i == NO_NODE {
            if c.kind == VplKind::Directional {
                floor
            } else {
                dist(sn, c.s, ln, c.l, floor)
            }
        } else {
            dist(sn, c.s, &irr.nodes, c.i, floor)
        };
        consider(sn.diag(c.s) / to, Which::S);
    }
    best.map(|b| b.1)
}

fn children_of(c: &Child, w: Which, lights: &LightTrees, irr: &IrradianceTrees, tile: &Tile) -> Option<[Child; 2]> {
    let (a, b) = match w {
        Which::L => lights.nodes.children(c.l)?,
        Which::I if c.i == NO_NODE => return None,
        Which::I => irr.nodes.children(c.i)?,
        Which::S => tile.trees.nodes.children(c.s)?,
    };
    let with = |n: u32| match w {
        Which::L => Child { l: n, ..*c },
        Which::I => Child { i: n, ..*c },
        Which::S => Child { s: n, ..*c },
    };
    Some([with(a), with(b)])
}

/// `Σ e_child²` of splitting `c` at `w`.
fn child_bound_cost(ctx: &RoundContext<'_>, tile: &Tile, c: &Child, w: Which) -> Option<f64> {
    let kids = children_of(c, w, ctx.lights, ctx.irr, tile)?;
    let mut sum = 0.0;
    for k in &kids {
        let dipole = if k.i == NO_NODE { None } else { ctx.dipole(k.object) };
        let clusters = Clusters {
            kind: k.kind,
            lights: &ctx.lights.nodes,
            l: k.l,
            irr: dipole.map(|d| (&ctx.irr.nodes, k.i, d)),
            shading: &tile.trees.nodes,
            s: k.s,
            w: tile.shading_weight(k.s),
            rho_max: tile.rho_max(k.s),
            chroma: ctx.lights.chroma[k.l as usize],
        };
        let e = triplet_bound(&clusters, ctx.c2, ctx.settings.samples).2;
        sum += e * e;
    }
    Some(sum)
}

/// Seeds the cut of pixel `local`: (root L_κ, root I_o, S_p,o) for each light kind κ and
/// each translucent object o the pixel sees — in the shared mode one shared pair
/// (root I_o, S_p,o) instead — and (root L_κ, S_p,d) for its diffuse points.
fn seed(
    lights: &LightTrees,
    irr: &IrradianceTrees,
    shared: bool,
    tile: &Tile,
    px: &mut PixelState,
    new: &mut Vec<u32>,
) {
    let (b, e) = tile.trees.pixel_roots[px.local as usize];
    for r in b..e {
        let root = tile.trees.roots[r as usize];
        if shared && root.object != u32::MAX {
            if let Some(Some(i)) = irr.roots.get(root.object as usize) {
                new.push(px.triplets.push_child(
                    VplKind::Surface,
                    Via::Shared,
                    NO_NODE,
                    *i,
                    root.node,
                    root.node,
                    root.object,
                    u32::MAX,
                ));
            }
            continue;
        }
        for kind in VplKind::ALL {
            let Some(l) = lights.roots[kind as usize] else { continue };
            if root.object == u32::MAX {
                new.push(px.triplets.push(kind, l, NO_NODE, root.node, root.node, u32::MAX));
            } else if let Some(Some(i)) = irr.roots.get(root.object as usize) {
                new.push(px.triplets.push(kind, l, *i, root.node, root.node, root.object));
            }
        }
    }
}

/// Seeds the cut of pixel `local` with the warm start's triplets (the final cut of the pixel
/// before it, whose shading trees have the same shape): each keeps its light and irradiance
/// clusters, and its shading node at the same position under this pixel's root.
fn seed_warm(tile: &Tile, px: &mut PixelState, new: &mut Vec<u32>) {
    let (b, _) = tile.trees.pixel_roots[px.local as usize];
    for &(kind, via, l, i, t, root) in &px.warm.entries {
        let root = tile.trees.roots[(b + root) as usize];
        new.push(
            px.triplets
                .push_child(kind, via, l, i, root.node + t, root.node, root.object, u32::MAX),
        );
    }
}

/// Runs the stage for one pixel: seeds its cut in its first round (from the warm start when
/// it fits the pixel, else from the roots), pops and splits afterwards. Leaves `round.new`
/// empty when the pixel is done.
pub fn run(ctx: &RoundContext<'_>, tile: &Tile, px: &mut PixelState, round: &mut RoundTable) {
    round.new.clear();
    if px.triplets.is_empty() {
        if px.warm.fits(&tile.trees, px.local) {
            seed_warm(tile, px, &mut round.new);
        } else {
            seed(ctx.lights, ctx.irr, ctx.shared.is_some(), tile, px, &mut round.new);
        }
        return;
    }
    let cut = &mut px.cut;
    if cut.done {
        return;
    }
    let (lights, irr) = (ctx.lights, ctx.irr);
    let divisor = ctx.settings.pop_divisor.max(1) as usize;
    let pops = (cut.heap.len() / divisor).max(1);
    // The most children one pop can make (a diffuse pair's split is the deepest).
    let most_children = 1usize << diffuse_split_depth(ctx);
    for _ in 0..pops {
        // A pop takes one triplet out of the cut and adds at most `most_children`, which join
        // it only in `estimate`: count this round's children here.
        if cut.size() + round.new.len() + most_children - 1 > ctx.max_cut {
            cut.done = true;
            cut.at_limit = true;
            break;
        }
        let Some(top) = cut.heap.pop() else { break };
        let j = top.id as usize;
        let t = &px.triplets;
        // The parent leaves the running sums; its children join them in `estimate`.
        cut.lum -= crate::physics::luminance_f64(t.est[j]);
        cut.var -= t.var[j];
        let c = Child {
            kind: t.kind[j],
            via: t.via[j],
            l: t.l[j],
            i: t.i[j],
            s: t.s[j],
            s_root: t.s_root[j],
            object: t.object[j],
            parent: j as u32,
        };
        // The child-bound rule bounds light clusters; a shared pair has none, so it always
        // splits by the diagonal.
        let which = match (ctx.settings.split, c.via) {
            (SplitRule::Diagonal, _) | (SplitRule::ChildBound, Via::Shared | Via::SharedDeep(_) | Via::SharedExact) => {
                split_by_diagonal(lights, irr, tile, &c, ctx.split_floor)
            }
            (SplitRule::ChildBound, Via::Lights) => [Which::L, Which::I, Which::S]
                .into_iter()
                .filter_map(|w| child_bound_cost(ctx, tile, &c, w).map(|cost| (cost, w)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|x| x.1),
        };
        match which.and_then(|w| children_of(&c, w, lights, irr, tile)) {
            Some(kids) => {
                px.triplets.split[j] = true;
                cut.refined += 1;
                // A diffuse pair's split goes `split_depth` levels down the chosen tree at once
                // (TripletSettings::split_depth); the descendants are the children's children
                // in the same dimension, in depth-first order, each with the popped triplet as
                // its parent (so it reuses the parent's samples that fall in it).
                let w = which.expect("children come from a split");
                let depth = split_depth(ctx, &c);
                let mut stack: arrayvec::ArrayVec<(Child, u32), { MAX_SPLIT_DEPTH as usize + 1 }> =
                    kids.into_iter().rev().map(|k| (k, 1)).collect();
                while let Some((k, d)) = stack.pop() {
                    match (d < depth).then(|| children_of(&k, w, lights, irr, tile)).flatten() {
                        Some([a, b]) => {
                            stack.push((b, d + 1));
                            stack.push((a, d + 1));
                        }
                        None => round.new.push(push_child(&mut px.triplets, &k)),
                    }
                }
            }
            None if matches!(c.via, Via::Shared | Via::SharedDeep(_)) => {
                // One point and one shading row: the clusters cannot be split further, so the
                // pair is replaced by the same pair over the point's first deep estimate, whose
                // variance is bounded from the trees' geometry (kernels::point_cut), that one
                // by the next level's, and the last by the pair over the point's exact E_i.
                // (A level judged by the spread of the point's four table estimates alone left
                // skin pixels in room-skin-256 at 0.84 within ε = 0.02 and 0.37 ε low on
                // average — four estimates of a shadow edge often agree: docs/design.md §2.8.)
                let levels = ctx.shared.map_or(0, |t| t.deep_cuts.len());
                let next = match c.via {
                    Via::SharedDeep(l) => usize::from(l) + 1,
                    _ => 0,
                };
                px.triplets.split[j] = true;
                cut.refined += 1;
                let k = Child {
                    via: if next < levels {
                        Via::SharedDeep(next as u8)
                    } else {
                        Via::SharedExact
                    },
                    ..c
                };
                round.new.push(push_child(&mut px.triplets, &k));
            }
            None => {
                // All three clusters are leaves: such a triplet is summed exactly and never
                // reaches the heap; keep it if it somehow does.
                cut.lum += crate::physics::luminance_f64(t.est[j]);
                cut.var += t.var[j];
                cut.heap.push(top);
                break;
            }
        }
    }
}

/// The deepest split [`TripletSettings::split_depth`] may ask for (32 children).
///
/// [`TripletSettings::split_depth`]: crate::tables::triplet::TripletSettings::split_depth
pub const MAX_SPLIT_DEPTH: u32 = 5;

/// Levels a diffuse pair's split descends: `split_depth`, kept within 1..=[`MAX_SPLIT_DEPTH`]
/// (the frame refuses other values; the clamp only guards the split's fixed-size stack).
fn diffuse_split_depth(ctx: &RoundContext<'_>) -> u32 {
    ctx.settings.split_depth.clamp(1, MAX_SPLIT_DEPTH)
}

/// Levels the split of `c` descends: [`diffuse_split_depth`] for a diffuse pair, 1 for the
/// others.
fn split_depth(ctx: &RoundContext<'_>, c: &Child) -> u32 {
    if c.i == NO_NODE && c.via == Via::Lights {
        diffuse_split_depth(ctx)
    } else {
        1
    }
}

/// Appends child `c` to the pixel's triplets and returns its id.
fn push_child(triplets: &mut TripletTable, c: &Child) -> u32 {
    triplets.push_child(c.kind, c.via, c.l, c.i, c.s, c.s_root, c.object, c.parent)
}
