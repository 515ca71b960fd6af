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
    let c = count_at_most(tail, base, t, u);
    if c < tail.len() {
        begin + c as u32
    } else {
        // u·W rounded up to W: the first k whose prefix reaches W is j + 1 for the last
        // positive-weight j.
        begin + tail.partition_point(|&p| p - base < total).min(tail.len() - 1) as u32
    }
}

/// The number of entries `p` of `tail` (non-decreasing) with `p − base ≤ t`: what
/// `tail.partition_point(|&p| p − base <= t)` returns, found from the guess `u · len`
/// (where the count falls if the weights are equal) by steps of doubling length out to a
/// bracket, then by bisection inside it.
///
/// **Why.** A light node's VPLs (and a node's irradiance points) have similar weights, so the
/// guess is usually within an entry or two of the count: two or three loads instead of the
/// `log₂ len` dependent ones of a bisection from the ends, which were 40% of the diffuse
/// samples' time in `perf`. Where the weights are uneven it costs at most about twice a
/// bisection's loads. The predicate is monotone along `tail` (a non-decreasing `p` minus one
/// `base` stays non-decreasing in floating point), so any bracket gives the same count: the
/// draws are the bisection's bit for bit.
#[inline]
fn count_at_most(tail: &[f64], base: f64, t: f64, u: f64) -> usize {
    let n = tail.len();
    let at_most = |k: usize| tail[k] - base <= t;
    // Invariant: every entry below `lo` passes, every entry from `hi` on fails.
    let guess = ((u * n as f64) as usize).min(n - 1);
    let (mut lo, mut hi);
    if at_most(guess) {
        lo = guess + 1;
        hi = n;
        let mut step = 1;
        while lo + step <= n {
            let k = lo + step - 1;
            if at_most(k) {
                lo = k + 1;
                step *= 2;
            } else {
                hi = k;
                break;
            }
        }
    } else {
        lo = 0;
        hi = guess;
        let mut step = 1;
        while step <= hi {
            let k = hi - step;
            if at_most(k) {
                lo = k + 1;
                break;
            }
            hi = k;
            step *= 2;
        }
    }
    lo + tail[lo..hi].partition_point(|&p| p - base <= t)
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
