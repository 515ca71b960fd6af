//! Weighted sample elimination (C. Yuksel, "Sample Elimination for Generating Poisson Disk
//! Sample Sets", Computer Graphics Forum 34(2), 2015): from `M` candidates, remove the one
//! most crowded by its neighbours, one at a time, until `N` remain. The result is a blue-noise
//! set with exactly `N` points whose spacing follows the candidates' surface, across any
//! triangle edges, because neighbours are found by 3-D distance and not per triangle.
//!
//! Crowding. With `A` the sampled area and `r_max = sqrt(A / (2√3 N))` (the radius of N discs
//! packed hexagonally on A, the largest possible Poisson-disc radius), a candidate's weight is
//! `w_i = Σ_j (1 − d̂_ij / (2 r_max))^8` over the candidates `j` closer than `2 r_max`, with
//! `d̂ = max(d, r_min)` and `r_min = 0.65 r_max (1 − (N/M)^1.5)` (the paper's exponent 8 and
//! its weight limiting, which keeps very close pairs from outweighing everything else).
//! Removing a candidate lowers its neighbours' weights by what it contributed; an indexed
//! max-heap gives the next one in O(log M), a grid of cells `2 r_max` wide the neighbours.
//!
//! Two additions for surfaces: a candidate only counts neighbours whose normal faces its own
//! half-space (so the two sides of a thin part do not thin each other out), and a caller may
//! pass fixed points (points already placed next to the candidates' region) that weigh on the
//! candidates but are never removed, so the set continues theirs without a gap or a pile-up.
//!
//! Determinism: the initial weights are independent sums (computed in parallel, each in a
//! fixed order); the elimination is serial, ties broken by the larger index. The kept set does
//! not depend on the thread count.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use glam::Vec3;
use rayon::prelude::*;

use crate::rng::mix64;

/// Exponent of the weight function (the paper's choice for 2-D sets).
const ALPHA: i32 = 8;
/// Weight limiting: `r_min = BETA (1 − (N/M)^GAMMA) r_max` (the paper's values).
const BETA: f64 = 0.65;
const GAMMA: f64 = 1.5;

/// Hasher for packed cell keys (already well spread after `mix64`).
#[derive(Default)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        mix64(self.0)
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = self.0.rotate_left(8) ^ u64::from(*b);
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 ^= x;
    }
}

type CellMap = HashMap<u64, u32, BuildHasherDefault<CellHasher>>;

/// Cell coordinates packed in 21 bits each: distant cells that wrap onto the same key only
/// cost extra distance tests, never a wrong answer.
fn pack(c: [i64; 3]) -> u64 {
    const MASK: u64 = (1 << 21) - 1;
    ((c[0] as u64 & MASK) << 42) | ((c[1] as u64 & MASK) << 21) | (c[2] as u64 & MASK)
}

/// Points bucketed by cell, with each cell's occupied neighbour cells (itself included).
pub(crate) struct Grid {
    /// Point indices, cell by cell.
    order: Vec<u32>,
    /// `order[start[c]..start[c + 1]]` are cell c's points.
    start: Vec<u32>,
    /// Cell of each point.
    cell_of: Vec<u32>,
    /// `adjacent[adj_start[c]..adj_start[c + 1]]`: occupied cells among c's 27.
    adjacent: Vec<u32>,
    adj_start: Vec<u32>,
}

impl Grid {
    pub(crate) fn new(pos: &[Vec3], size: f32) -> Self {
        let coords: Vec<[i64; 3]> = pos
            .iter()
            .map(|p| [p.x, p.y, p.z].map(|x| f64::from(x / size).floor() as i64))
            .collect();
        let keys: Vec<u64> = coords.iter().map(|&c| pack(c)).collect();
        let mut order: Vec<u32> = (0..pos.len() as u32).collect();
        order.sort_unstable_by_key(|&i| (keys[i as usize], i));
        let mut start = Vec::new();
        let mut cell_of = vec![0u32; pos.len()];
        let mut map = CellMap::default();
        let mut first_point = Vec::new();
        for (k, &i) in order.iter().enumerate() {
            let key = keys[i as usize];
            if start.is_empty() || keys[order[k - 1] as usize] != key {
                map.insert(key, start.len() as u32);
                start.push(k as u32);
                first_point.push(i);
            }
            cell_of[i as usize] = (start.len() - 1) as u32;
        }
        start.push(order.len() as u32);
        let mut adjacent = Vec::new();
        let mut adj_start = vec![0u32];
        for &i in &first_point {
            let c = coords[i as usize];
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        if let Some(&n) = map.get(&pack([c[0] + dx, c[1] + dy, c[2] + dz])) {
                            // Keys that wrap can name one cell twice; keep each cell once.
                            let here = &adjacent[*adj_start.last().unwrap() as usize..];
                            if !here.contains(&n) {
                                adjacent.push(n);
                            }
                        }
                    }
                }
            }
            adjacent[*adj_start.last().unwrap() as usize..].sort_unstable();
            adj_start.push(adjacent.len() as u32);
        }
        Self {
            order,
            start,
            cell_of,
            adjacent,
            adj_start,
        }
    }

    /// Calls `f(j)` for every point j in the cells around point i (i included), in a fixed order.
    #[inline]
    pub(crate) fn around(&self, i: usize, mut f: impl FnMut(usize)) {
        let c = self.cell_of[i] as usize;
        for &n in &self.adjacent[self.adj_start[c] as usize..self.adj_start[c + 1] as usize] {
            let n = n as usize;
            for &j in &self.order[self.start[n] as usize..self.start[n + 1] as usize] {
                f(j as usize);
            }
        }
    }
}

/// Max-heap of candidate indices by weight, with each index's position for updates.
struct Heap {
    items: Vec<u32>,
    slot: Vec<u32>,
}

impl Heap {
    fn above(w: &[f64], a: u32, b: u32) -> bool {
        let (x, y) = (w[a as usize], w[b as usize]);
        x > y || (x == y && a > b)
    }

    fn new(w: &[f64]) -> Self {
        let n = w.len();
        let mut h = Self {
            items: (0..n as u32).collect(),
            slot: (0..n as u32).collect(),
        };
        for k in (0..n / 2).rev() {
            h.sift_down(w, k);
        }
        h
    }

    fn swap(&mut self, a: usize, b: usize) {
        self.items.swap(a, b);
        self.slot[self.items[a] as usize] = a as u32;
        self.slot[self.items[b] as usize] = b as u32;
    }

    fn sift_down(&mut self, w: &[f64], mut k: usize) {
        let n = self.items.len();
        loop {
            let (l, r) = (2 * k + 1, 2 * k + 2);
            let mut top = k;
            if l < n && Self::above(w, self.items[l], self.items[top]) {
                top = l;
            }
            if r < n && Self::above(w, self.items[r], self.items[top]) {
                top = r;
            }
            if top == k {
                return;
            }
            self.swap(k, top);
            k = top;
        }
    }

    fn pop(&mut self, w: &[f64]) -> usize {
        let top = self.items[0];
        let last = self.items.len() - 1;
        self.swap(0, last);
        self.items.pop();
        self.slot[top as usize] = u32::MAX;
        if !self.items.is_empty() {
            self.sift_down(w, 0);
        }
        top as usize
    }

    /// Restores the heap after `w[i]` decreased.
    fn lowered(&mut self, w: &[f64], i: usize) {
        let k = self.slot[i];
        if k != u32::MAX {
            self.sift_down(w, k as usize);
        }
    }
}

/// The largest Poisson-disc radius of `n` points on area `area` (hexagonal packing).
pub(crate) fn r_max(area: f64, n: usize) -> f64 {
    (area / (2.0 * 3f64.sqrt() * n as f64)).sqrt()
}

/// Keeps `keep` of the first `free` points of `pos` (the rest are fixed neighbours) by weighted
/// sample elimination over a surface of area `area` (module doc). `facing[i]` is point i's
/// normal. Returns the kept indices in increasing order.
pub(crate) fn eliminate(pos: &[Vec3], facing: &[Vec3], free: usize, keep: usize, area: f64) -> Vec<usize> {
    assert!(keep <= free && free <= pos.len() && facing.len() == pos.len());
    if keep == free {
        return (0..free).collect();
    }
    if keep == 0 {
        return Vec::new();
    }
    let r_max = r_max(area, keep);
    let reach = 2.0 * r_max;
    if !(reach.is_finite() && reach > 0.0) {
        return (0..keep).collect();
    }
    let r_min = BETA * (1.0 - (keep as f64 / free as f64).powf(GAMMA)) * r_max;
    let reach2 = (reach * reach) as f32;
    let weight = |i: usize, j: usize| -> f64 {
        let d2 = pos[i].distance_squared(pos[j]);
        if i == j || d2 >= reach2 || facing[i].dot(facing[j]) <= 0.0 {
            return 0.0;
        }
        let d = f64::from(d2).sqrt().max(r_min);
        (1.0 - d / reach).powi(ALPHA)
    };
    let grid = Grid::new(pos, reach as f32);
    let mut w: Vec<f64> = (0..free)
        .into_par_iter()
        .map(|i| {
            let mut s = 0.0;
            grid.around(i, |j| s += weight(i, j));
            s
        })
        .collect();
    let mut heap = Heap::new(&w);
    let mut alive = vec![true; free];
    for _ in keep..free {
        let i = heap.pop(&w);
        alive[i] = false;
        grid.around(i, |j| {
            if j < free && alive[j] {
                let d = weight(i, j);
                if d > 0.0 {
                    w[j] -= d;
                    heap.lowered(&w, j);
                }
            }
        });
    }
    (0..free).filter(|&i| alive[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn square(n: usize, seed: u64) -> Vec<Vec3> {
        let mut rng = Rng::new(seed, 0, 0);
        (0..n).map(|_| Vec3::new(rng.next_f32(), rng.next_f32(), 0.0)).collect()
    }

    fn min_distance(p: &[Vec3]) -> f32 {
        let mut best = f32::INFINITY;
        for i in 0..p.len() {
            for j in 0..i {
                best = best.min(p[i].distance(p[j]));
            }
        }
        best
    }

    #[test]
    fn eliminate_from_random_square_keeps_exact_count_and_spreads_points() {
        let (n, m) = (400, 2000);
        let cand = square(m, 7);
        let up = vec![Vec3::Z; m];
        let kept = eliminate(&cand, &up, m, n, 1.0);
        assert_eq!(kept.len(), n);
        assert!(kept.windows(2).all(|k| k[0] < k[1]));
        let pts: Vec<Vec3> = kept.iter().map(|&i| cand[i]).collect();
        let r_max = (1.0 / (2.0 * 3f32.sqrt() * n as f32)).sqrt();
        // The paper's sets reach about 0.75–0.8 r_max as their closest pair at M = 5N; uniform
        // random points of this count have pairs some 100× closer than r_max. 0.5 r_max can only
        // pass if elimination works.
        let d = min_distance(&pts);
        assert!(d >= 0.5 * r_max, "closest pair {d} vs r_max {r_max}");
        // Same input, same answer.
        assert_eq!(kept, eliminate(&cand, &up, m, n, 1.0));
    }

    #[test]
    fn eliminate_ignores_neighbours_facing_away() {
        // Two copies of one set, the second facing the other way: neither thins the other, so
        // each keeps what it would keep alone.
        let (n, m) = (100, 500);
        let cand = square(m, 3);
        let alone = eliminate(&cand, &vec![Vec3::Z; m], m, n, 1.0);
        let mut both = cand.clone();
        both.extend(cand.iter().copied());
        let mut facing = vec![Vec3::Z; m];
        facing.extend(vec![-Vec3::Z; m]);
        // Free: the first copy; the second copy is fixed and faces away.
        assert_eq!(eliminate(&both, &facing, m, n, 1.0), alone);
    }
}
