//! Winding repair of translucent shapes: consistent over edge adjacency, then outward.

use std::collections::{HashMap, VecDeque};

use glam::DVec3;

use super::{Tri, bounds, signed_volume};

/// Bit pattern of a position, with −0 folded into +0, for welding vertices that are the same
/// point (OBJ files with `single_index` duplicate vertices that differ only in normal or uv).
fn weld_key(v: DVec3) -> [u64; 3] {
    v.to_array().map(|c| if c == 0.0 { 0 } else { c.to_bits() })
}

/// Makes the winding of a translucent shape consistent and outward; returns how many
/// triangles were flipped.
///
/// 1. Orientation over edge adjacency: vertices are welded by exact position, and a BFS over
///    shared edges flips every neighbour that runs a shared edge in the same direction as the
///    triangle it was reached from (two consistently wound neighbours run it opposite ways).
///    Non-manifold edges (three or more triangles) link nobody; a conflict around a
///    non-orientable loop keeps the first orientation reached.
/// 2. Outward per connected component: a component whose signed volume about its own centroid
///    is negative is flipped whole. A flat or open component whose volume is negligible
///    (below 1e-9 × its bbox diagonal³) is left as it is, since "outward" means nothing there.
///
/// Only for translucent shapes: an emitter's winding says which way it emits and a diffuse
/// surface is two-sided, so the loader leaves those alone.
pub fn repair_winding(tris: &mut [Tri]) -> usize {
    let n = tris.len();
    if n == 0 {
        return 0;
    }
    // Weld.
    let mut ids: HashMap<[u64; 3], u32> = HashMap::new();
    let tri_ids: Vec<[u32; 3]> = tris
        .iter()
        .map(|t| {
            t.map(|v| {
                let next = ids.len() as u32;
                *ids.entry(weld_key(v)).or_insert(next)
            })
        })
        .collect();
    // Edges sorted by (undirected key, triangle): a deterministic grouping without a map of
    // vectors. `forward` says the triangle runs the edge from the lower id to the higher.
    let mut edges: Vec<(u64, u32, bool)> = Vec::with_capacity(3 * n);
    for (t, ids) in tri_ids.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (ids[k], ids[(k + 1) % 3]);
            if a != b {
                let key = (u64::from(a.min(b)) << 32) | u64::from(a.max(b));
                edges.push((key, t as u32, a < b));
            }
        }
    }
    edges.sort_unstable();
    // Adjacency as CSR: (neighbour, same_direction), over manifold edges only. An edge with
    // three or more users says nothing about which two are the surface's neighbours: linking
    // every user to the first one (as before) let one extra triangle on a cube edge — listed
    // first in the file, a fin or a sliver that collapses in f32 — turn 6 of the cube's 12
    // correctly wound triangles inward (found by tests/stress.rs). Without those links the
    // surface still connects through its other edges, and the extra triangle becomes a
    // component of its own.
    let mut pairs: Vec<(u32, u32, bool)> = Vec::new();
    for group in edges.chunk_by(|x, y| x.0 == y.0) {
        if let [(_, t0, f0), (_, t, f)] = *group
            && t != t0
        {
            pairs.push((t0, t, f0 == f));
            pairs.push((t, t0, f0 == f));
        }
    }
    pairs.sort_unstable();
    let mut start = vec![0usize; n + 1];
    for &(t, _, _) in &pairs {
        start[t as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }

    let mut flip = vec![false; n];
    let mut component = vec![u32::MAX; n];
    let mut members: Vec<Vec<u32>> = Vec::new();
    let mut queue = VecDeque::new();
    for seed in 0..n {
        if component[seed] != u32::MAX {
            continue;
        }
        let c = members.len() as u32;
        let mut list = vec![seed as u32];
        component[seed] = c;
        queue.push_back(seed);
        while let Some(t) = queue.pop_front() {
            for &(_, nb, same) in &pairs[start[t]..start[t + 1]] {
                let nb = nb as usize;
                if component[nb] == u32::MAX {
                    component[nb] = c;
                    flip[nb] = flip[t] ^ same;
                    list.push(nb as u32);
                    queue.push_back(nb);
                }
            }
        }
        members.push(list);
    }

    let oriented = |t: usize, flip: &[bool]| -> Tri {
        let [a, b, c] = tris[t];
        if flip[t] { [a, c, b] } else { [a, b, c] }
    };
    for list in &members {
        let comp: Vec<Tri> = list.iter().map(|&t| oriented(t as usize, &flip)).collect();
        let Some((lo, hi)) = bounds(&comp) else {
            continue;
        };
        let centroid = comp.iter().flatten().sum::<DVec3>() / (3 * comp.len()) as f64;
        let volume = signed_volume(&comp, centroid);
        if volume < -1e-9 * (hi - lo).length().powi(3) {
            for &t in list {
                flip[t as usize] = !flip[t as usize];
            }
        }
    }

    let mut flipped = 0;
    for (t, f) in flip.iter().enumerate() {
        if *f {
            tris[t].swap(1, 2);
            flipped += 1;
        }
    }
    flipped
}

#[cfg(test)]
mod tests {
    use super::super::cuboid;
    use super::*;

    #[test]
    fn winding_repair_of_half_flipped_cube_restores_the_clean_cube() {
        let clean = cuboid(DVec3::ZERO, DVec3::ONE);
        let mut broken = clean.clone();
        for t in broken.iter_mut().step_by(2) {
            t.swap(1, 2);
        }
        assert_eq!(repair_winding(&mut broken), 6);
        assert_eq!(broken, clean);
        assert!(signed_volume(&broken, DVec3::ZERO) > 0.0);
    }

    #[test]
    fn winding_repair_of_inside_out_cube_flips_every_face() {
        let clean = cuboid(DVec3::ZERO, DVec3::ONE);
        let mut inverted = clean.clone();
        for t in &mut inverted {
            t.swap(1, 2);
        }
        assert_eq!(repair_winding(&mut inverted), 12);
        assert_eq!(inverted, clean);
    }

    #[test]
    fn winding_repair_handles_two_components_separately() {
        let a = cuboid(DVec3::ZERO, DVec3::ONE);
        let mut b = cuboid(DVec3::splat(3.0), DVec3::splat(4.0));
        for t in &mut b {
            t.swap(1, 2);
        }
        let mut both: Vec<Tri> = a.iter().chain(&b).copied().collect();
        assert_eq!(repair_winding(&mut both), 12);
        assert_eq!(&both[..12], &a[..]);
        assert_eq!(&both[12..], &cuboid(DVec3::splat(3.0), DVec3::splat(4.0))[..]);
    }

    #[test]
    fn winding_repair_ignores_a_fin_on_an_edge_listed_first() {
        // A clean cube with one extra triangle on its edge (0,0,0)-(1,0,0), first in the list,
        // wound either way: no cube triangle may flip.
        for fin in [
            [DVec3::ZERO, DVec3::X, DVec3::new(0.5, -0.3, -0.3)],
            [DVec3::X, DVec3::ZERO, DVec3::new(0.5, -0.3, -0.3)],
        ] {
            let clean = cuboid(DVec3::ZERO, DVec3::ONE);
            let mut t = vec![fin];
            t.extend(clean.iter().copied());
            repair_winding(&mut t);
            assert_eq!(&t[1..], &clean[..], "fin {fin:?}");
        }
    }

    #[test]
    fn winding_repair_of_empty_and_single_triangle_is_a_no_op() {
        assert_eq!(repair_winding(&mut []), 0);
        let mut one = vec![[DVec3::ZERO, DVec3::X, DVec3::Y]];
        assert_eq!(repair_winding(&mut one), 0);
        assert_eq!(one[0], [DVec3::ZERO, DVec3::X, DVec3::Y]);
    }
}
