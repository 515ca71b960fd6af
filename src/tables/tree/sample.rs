//! Drawing a point inside a node: one binary search in the prefix sums of the weights.

/// Draws the point `j ∈ [begin, end)` with `prefix[j] − prefix[begin] ≤ u·W <
/// prefix[j+1] − prefix[begin]`, `W = prefix[end] − prefix[begin]`, by binary search; points
/// of zero weight are never drawn. `u ∈ [0, 1)`; if rounding makes `u·W` reach `W`, the last
/// point of positive weight is returned. A range of total weight 0 has nothing to draw
/// (its bound is 0 and the triplet is dropped): `begin` is returned.
///
/// # Panics
/// If the range is empty or `end ≥ prefix.len()`.
#[inline]
#[must_use]
pub fn sample_in_range(prefix: &[f64], begin: u32, end: u32, u: f64) -> u32 {
    assert!(
        begin < end && (end as usize) < prefix.len(),
        "sample_in_range: range {begin}..{end} is empty or outside a prefix of {} entries",
        prefix.len()
    );
    debug_assert!((0.0..1.0).contains(&u), "sample_in_range: u = {u} outside [0, 1)");
    let base = prefix[begin as usize];
    let total = prefix[end as usize] - base;
    let t = u * total;
    let tail = &prefix[begin as usize + 1..=end as usize];
    // Number of k in (begin, end] with prefix[k] − base ≤ t: the drawn j is begin + that.
    let c = tail.partition_point(|&p| p - base <= t);
    if c < tail.len() {
        begin + c as u32
    } else {
        // u·W rounded up to W: the first k whose prefix reaches W is j + 1 for the last
        // positive-weight j.
        begin + tail.partition_point(|&p| p - base < total).min(tail.len() - 1) as u32
    }
}

/// The probability [`sample_in_range`] draws `j` with: `(prefix[j+1] − prefix[j]) /
/// (prefix[end] − prefix[begin])`.
#[inline]
#[must_use]
pub fn point_probability(prefix: &[f64], begin: u32, end: u32, j: u32) -> f64 {
    debug_assert!(begin <= j && j < end, "point_probability: {j} outside {begin}..{end}");
    (prefix[j as usize + 1] - prefix[j as usize]) / (prefix[end as usize] - prefix[begin as usize])
}

/// The two strata of a node's samples: its children, as `(mid, q0)` with the left child
/// `[begin, mid)` and the right `[mid, end)` in tree order and `q0` the left child's share of
/// the node's weight in `prefix` (the weights its points are drawn by). `None` for a leaf, or
/// where a child has no weight (every draw then falls in the other: nothing to stratify).
#[inline]
#[must_use]
pub fn node_strata(nodes: &super::NodeTable, prefix: &[f64], node: u32) -> Option<(u32, f64)> {
    let (left, _) = nodes.children(node)?;
    let (b, e) = (nodes.begin[node as usize], nodes.end[node as usize]);
    let mid = nodes.end[left as usize];
    let w0 = prefix[mid as usize] - prefix[b as usize];
    let w = prefix[e as usize] - prefix[b as usize];
    (w0 > 0.0 && w0 < w).then(|| (mid, w0 / w))
}
