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
