//! The (L, I) sample cache of the triplet method (docs/design.md §2.5):
//! the shading-independent part of a sample — the irradiance point i and
//! `H = Φ_k/lum(Φ_k) · F_t · G · V` with its shadow ray — keyed by what determines it, never
//! by the pixel that asked. Entries are *blocks*: the `n` samples a triplet draws from one
//! stream of its (L, I) pair are one key and one probe, not `n` (one hash probe per sample was
//! the largest single cost of the round before, 2026-12-14 profile of bunny-marble-area).
//!
//! Every block is a pure function of its key ([`BlockKey`] and the stream functions beside
//! it), so evicting one and recomputing it later gives the same bits, and two workers that
//! miss the same key at once compute the same value: the cache changes cost, never the image.
//!
//! The cache is shared by the workers that refine pixels in parallel: [`SHARDS`] shards, each
//! behind its own mutex, chosen by the key's hash. Eviction is generational per shard: a shard
//! keeps a young and an old generation; a lookup that finds its key in the old one copies it
//! into the young one, and when the young one reaches half the shard's capacity the old one is
//! dropped whole and the young one becomes old. That keeps every block used within the last
//! half-capacity of insertions (an LRU approximation at O(1) per operation, with no age sort).

use std::collections::HashMap;
use std::hash::{BuildHasher, BuildHasherDefault, Hash, Hasher};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::rng::{Rng, domain, hash_key};

/// A fast hasher for small integer keys: a multiply-rotate over the words, finished with the
/// SplitMix64 mixer. The standard SipHash made hashing the largest cost of the samples and
/// estimate stages (bunny, ε = 0.02: 108 s of 250 s in those two stages before it).
#[derive(Debug, Default, Clone, Copy)]
pub struct WordHasher(u64);

impl Hasher for WordHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    #[inline]
    fn write_u8(&mut self, v: u8) {
        self.write_u64(u64::from(v));
    }

    #[inline]
    fn write_u32(&mut self, v: u32) {
        self.write_u64(u64::from(v));
    }

    #[inline]
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(23) ^ v).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }

    #[inline]
    fn write_i32(&mut self, v: i32) {
        self.write_u64(u64::from(v as u32));
    }

    #[inline]
    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }

    #[inline]
    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }

    #[inline]
    fn write_isize(&mut self, v: isize) {
        self.write_u64(v as u64);
    }

    #[inline]
    fn finish(&self) -> u64 {
        crate::rng::mix64(self.0)
    }
}

/// `HashMap` with [`WordHasher`].
pub type WordMap<K, V> = HashMap<K, V, BuildHasherDefault<WordHasher>>;

/// `HashSet` with [`WordHasher`].
pub type WordSet<K> = std::collections::HashSet<K, BuildHasherDefault<WordHasher>>;

/// Marks an exact key in [`BlockKey::t`].
const EXACT: u32 = u32::MAX;

/// What a cached block is: samples `m0 .. m0 + n` of stream `t` of the pair (L node `l`,
/// I node `i`) — `pixel` is `u32::MAX` when pixels share streams (the method) or the image
/// pixel when sharing is off — or, for triplets summed exactly, the single combination
/// (VPL `l`, irradiance point `i`) ([`BlockKey::exact`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BlockKey {
    pub l: u32,
    pub i: u32,
    pub t: u32,
    pub m0: u32,
    pub pixel: u32,
}

impl BlockKey {
    /// The block of samples `m0..` of stream `t` of the pair (L, I).
    #[inline]
    #[must_use]
    pub fn stream(l: u32, i: u32, t: u32, m0: u32, pixel: u32) -> Self {
        debug_assert!(t != EXACT, "stream index {t} is the exact marker");
        Self { l, i, t, m0, pixel }
    }

    /// The exact combination (tree-order VPL `k`, tree-order irradiance point `i`).
    #[inline]
    #[must_use]
    pub fn exact(k: u32, i: u32) -> Self {
        Self {
            l: k,
            i,
            t: EXACT,
            m0: 0,
            pixel: u32::MAX,
        }
    }

    /// `Some((k, i))` for an exact key.
    #[inline]
    #[must_use]
    pub fn as_exact(&self) -> Option<(u32, u32)> {
        (self.t == EXACT).then_some((self.l, self.i))
    }

    /// The random stream the block's (k, i) draws come from: a function of the key and the
    /// scene seed only, so every pixel that asks gets the same samples.
    #[inline]
    #[must_use]
    pub fn pair_stream(&self, seed: u64) -> Rng {
        let w = [self.l, self.i, self.t, self.m0, self.pixel].map(u64::from);
        Rng::from_key(hash_key(&[seed, domain::PAIR_STREAM, w[0], w[1], w[2], w[3], w[4]]))
    }

    #[inline]
    fn hash(&self) -> u64 {
        BuildHasherDefault::<WordHasher>::default().hash_one(self)
    }
}

/// The pixel's own random stream for the shading samples `m0..` of its triplet (L, I, t) (a
/// diffuse pair passes `i = u32::MAX`).
#[inline]
#[must_use]
pub fn pixel_stream(seed: u64, pixel: u32, l: u32, i: u32, t: u32, m0: u32) -> Rng {
    let w = [pixel, l, i, t, m0].map(u64::from);
    Rng::from_key(hash_key(&[seed, domain::TRIPLET, w[0], w[1], w[2], w[3], w[4]]))
}

/// A cached sample: the irradiance point it drew, its `H`, and its VPL's half.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SampleValue {
    /// Tree-order irradiance point.
    pub i: u32,
    /// `Φ_k/lum(Φ_k) · F_t(η, cos θ_ik) · G · V`, RGB.
    pub h: [f32; 3],
    /// The VPL's half of the discretisation estimate (`VplTable::half`).
    pub vpl_half: i8,
}

/// Shards of the cache: with 2 workers, two at once collide in 1 of 64 probes.
pub const SHARDS: usize = 64;

#[derive(Debug, Default)]
struct Generation {
    map: WordMap<BlockKey, (u32, u32)>,
    values: Vec<SampleValue>,
}

impl Generation {
    fn get(&self, key: &BlockKey) -> Option<&[SampleValue]> {
        self.map
            .get(key)
            .map(|&(b, n)| &self.values[b as usize..(b + n) as usize])
    }

    fn insert(&mut self, key: BlockKey, values: &[SampleValue]) {
        let b = self.values.len() as u32;
        self.values.extend_from_slice(values);
        self.map.insert(key, (b, values.len() as u32));
    }
}

#[derive(Debug, Default)]
struct Shard {
    young: Generation,
    old: Generation,
}

/// A bounded, shared map from [`BlockKey`] to its block of [`SampleValue`]s.
#[derive(Debug)]
pub struct PairCache {
    shards: Vec<Mutex<Shard>>,
    /// Values (samples) per shard before a generation turns over.
    shard_capacity: usize,
    capacity: usize,
    hits: AtomicU64,
    misses: AtomicU64,
    evictions: AtomicU64,
    peak: AtomicU64,
}

/// Counters of a cache, in samples (one block of `n` samples counts `n`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CacheCounts {
    pub hits: u64,
    pub misses: u64,
    pub evictions: u64,
    /// Largest number of samples held at once (an upper estimate: the sum of the shards'
    /// peaks).
    pub peak: u64,
}

impl PairCache {
    /// A cache holding about `capacity` samples (0 = no sharing: every lookup misses and
    /// nothing is kept).
    #[must_use]
    pub fn new(capacity: usize) -> Self {
        Self {
            shards: (0..SHARDS).map(|_| Mutex::new(Shard::default())).collect(),
            shard_capacity: capacity / SHARDS,
            capacity,
            hits: AtomicU64::new(0),
            misses: AtomicU64::new(0),
            evictions: AtomicU64::new(0),
            peak: AtomicU64::new(0),
        }
    }

    #[must_use]
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    fn shard(&self, key: &BlockKey) -> std::sync::MutexGuard<'_, Shard> {
        // Bits 32.. of the hash: hashbrown takes a slot from the low bits and its 7-bit tag
        // from the top 7, so a shard chosen by the top bits left every key of a shard with
        // nearly the same tag (1 bit of 7 free), and each probe compared about half of a
        // group's keys, one cache miss each (9.7% of a triplet render in `Generation::get`,
        // bunny-skimmilk-large 32², 2026-12-16 profile).
        let s = (key.hash() >> 32) as usize % SHARDS;
        self.shards[s].lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Appends the block of `key` to `out` and returns true, or returns false (a miss; `out`
    /// unchanged). `n` is the block's length, for the counters.
    pub fn get_into(&self, key: &BlockKey, n: u32, out: &mut Vec<SampleValue>) -> bool {
        if self.shard_capacity == 0 {
            self.misses.fetch_add(u64::from(n), Ordering::Relaxed);
            return false;
        }
        let mut guard = self.shard(key);
        let shard = &mut *guard;
        let found = if let Some(v) = shard.young.get(key) {
            out.extend_from_slice(v);
            true
        } else if let Some(v) = shard.old.get(key) {
            out.extend_from_slice(v);
            let start = out.len() - v.len();
            shard.young.insert(*key, &out[start..]);
            self.turn_over(shard);
            true
        } else {
            false
        };
        drop(guard);
        let counter = if found { &self.hits } else { &self.misses };
        counter.fetch_add(u64::from(n), Ordering::Relaxed);
        found
    }

    /// Stores a computed block.
    pub fn insert(&self, key: BlockKey, values: &[SampleValue]) {
        if self.shard_capacity == 0 {
            return;
        }
        let mut guard = self.shard(&key);
        let shard = &mut *guard;
        if shard.young.map.contains_key(&key) {
            return; // another worker computed it first: the same bits
        }
        shard.young.insert(key, values);
        self.turn_over(shard);
    }

    /// Drops the old generation once the young one holds half the shard's capacity.
    fn turn_over(&self, shard: &mut Shard) {
        let held = (shard.young.values.len() + shard.old.values.len()) as u64;
        self.peak.fetch_max(held * SHARDS as u64, Ordering::Relaxed);
        if 2 * shard.young.values.len() >= self.shard_capacity {
            // The dropped generation's allocations become the new young one's, so a shard
            // allocates only while it first fills (growing vectors and maps by doubling
            // showed as 8% of a render in memmove, 2026-12-16 profile of bunny-marble-area).
            let mut young = std::mem::take(&mut shard.old);
            let dropped_values = young.values.len() as u64;
            young.map.clear();
            young.values.clear();
            let old = std::mem::replace(&mut shard.young, young);
            shard.old = old;
            self.evictions.fetch_add(dropped_values, Ordering::Relaxed);
        }
    }

    /// Samples held now.
    #[must_use]
    pub fn len(&self) -> usize {
        self.shards
            .iter()
            .map(|s| {
                let s = s.lock().unwrap_or_else(|e| e.into_inner());
                s.young.values.len() + s.old.values.len()
            })
            .sum()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The counters so far.
    #[must_use]
    pub fn counts(&self) -> CacheCounts {
        CacheCounts {
            hits: self.hits.load(Ordering::Relaxed),
            misses: self.misses.load(Ordering::Relaxed),
            evictions: self.evictions.load(Ordering::Relaxed),
            peak: self
                .peak
                .load(Ordering::Relaxed)
                .min(self.len().max(self.capacity) as u64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(i: u32) -> SampleValue {
        SampleValue {
            i,
            h: [1.0; 3],
            vpl_half: 0,
        }
    }

    #[test]
    fn cache_returns_what_was_inserted_and_counts_samples() {
        let c = PairCache::new(SHARDS * 64);
        let key = BlockKey::stream(1, 2, 0, 0, u32::MAX);
        let mut out = Vec::new();
        assert!(!c.get_into(&key, 2, &mut out));
        c.insert(key, &[v(7), v(8)]);
        assert!(c.get_into(&key, 2, &mut out));
        assert_eq!(out, vec![v(7), v(8)]);
        let n = c.counts();
        assert_eq!((n.hits, n.misses), (2, 2));
    }

    #[test]
    fn cache_keeps_recently_used_blocks_and_drops_old_generations() {
        // Shard capacity 8 samples: a generation turns over at 4.
        let c = PairCache::new(SHARDS * 8);
        let keys: Vec<BlockKey> = (0..4000).map(|k| BlockKey::exact(k, 0)).collect();
        let hot = BlockKey::exact(u32::MAX - 1, 0);
        c.insert(hot, &[v(1)]);
        let mut out = Vec::new();
        for k in &keys {
            c.insert(*k, &[v(0)]);
            out.clear();
            assert!(
                c.get_into(&hot, 1, &mut out),
                "a block used every step is never evicted"
            );
        }
        assert!(c.counts().evictions > 0);
        assert!(c.len() <= SHARDS * 8, "held {} samples", c.len());
    }

    #[test]
    fn cache_of_capacity_zero_keeps_nothing() {
        let c = PairCache::new(0);
        let key = BlockKey::exact(1, 1);
        c.insert(key, &[v(1)]);
        let mut out = Vec::new();
        assert!(!c.get_into(&key, 1, &mut out));
        assert!(c.is_empty());
    }

    #[test]
    fn exact_and_stream_keys_never_collide() {
        let e = BlockKey::exact(3, 4);
        let s = BlockKey::stream(3, 4, 0, 0, u32::MAX);
        assert_ne!(e, s);
        assert_eq!(e.as_exact(), Some((3, 4)));
        assert_eq!(s.as_exact(), None);
        assert_ne!(e.pair_stream(1).next_u64(), s.pair_stream(1).next_u64());
    }
}
