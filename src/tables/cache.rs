//! The (L, I) sample cache of docs/design.md §2.5: the shading-independent part of a sample —
//! the VPL k, the irradiance point i and `H = Φ_k/lum(Φ_k) · F_t · G · V` with its shadow ray
//! — keyed by what determines it, never by the pixel that asked. Every entry is a pure
//! function of its key, so evicting one and recomputing it later gives the same bits.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A fast hasher for small integer keys: a multiply-rotate over the words, finished with the
/// SplitMix64 mixer. The standard SipHash made hashing the largest cost of the samples and
/// estimate stages (bunny, ε = 0.02: 108 s of 250 s in those two stages before this change).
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

/// What a cached sample is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SampleKey {
    /// The m-th sample of stream t of the pair (L node, I node). `pixel` is `u32::MAX` when
    /// pixels share streams (the method), or the image pixel when sharing is switched off.
    Stream { l: u32, i: u32, t: u32, m: u32, pixel: u32 },
    /// The exact pair (VPL k, irradiance point i), for triplets summed exactly.
    Exact { k: u32, i: u32 },
}

/// A cached sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleValue {
    pub k: u32,
    pub i: u32,
    /// `Φ_k/lum(Φ_k) · F_t(η, cos θ_ik) · G · V`, RGB.
    pub h: [f32; 3],
}

#[derive(Debug, Clone, Copy)]
struct Slot {
    value: SampleValue,
    last_used: u64,
}

/// A bounded map from [`SampleKey`] to [`SampleValue`] with least-recently-used eviction.
#[derive(Debug, Clone)]
pub struct PairCache {
    map: WordMap<SampleKey, Slot>,
    capacity: usize,
    clock: u64,
    pub hits: u64,
    pub misses: u64,
    pub evictions: u64,
    pub peak: usize,
}

impl PairCache {
    /// A cache holding at most `capacity` entries (0 = no sharing: every lookup misses and
    /// nothing is kept beyond the round that needs it).
    #[must_use]
    pub fn new(capacity: usize) -> Self {
        Self {
            map: WordMap::default(),
            capacity,
            clock: 0,
            hits: 0,
            misses: 0,
            evictions: 0,
            peak: 0,
        }
    }

    #[must_use]
    pub fn len(&self) -> usize {
        self.map.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    #[must_use]
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The mask the table applies to a key's hash to find its bucket (hashbrown, behind
    /// `std`'s map, keeps a power-of-two number of buckets at most 7/8 full and probes from
    /// `hash & mask`), so keys sorted by `hash & mask` are probed in address order.
    #[must_use]
    pub fn bucket_mask(&self) -> u64 {
        let buckets = (self.map.capacity() * 8).div_ceil(7).max(1).next_power_of_two();
        buckets as u64 - 1
    }

    /// Starts a new round: entries touched from now on are younger than all before.
    pub fn tick(&mut self) {
        self.clock += 1;
    }

    /// Looks a key up, marking it used, and counts a hit or a miss.
    pub fn get(&mut self, key: &SampleKey) -> Option<SampleValue> {
        let clock = self.clock;
        match self.map.get_mut(key) {
            Some(slot) => {
                slot.last_used = clock;
                self.hits += 1;
                Some(slot.value)
            }
            None => {
                self.misses += 1;
                None
            }
        }
    }

    /// Reads a key without counting (the estimate stage reading what this round made).
    #[must_use]
    pub fn peek(&self, key: &SampleKey) -> Option<SampleValue> {
        self.map.get(key).map(|s| s.value)
    }

    /// Inserts this round's new entries.
    pub fn insert(&mut self, key: SampleKey, value: SampleValue) {
        self.map.insert(
            key,
            Slot {
                value,
                last_used: self.clock,
            },
        );
        self.peak = self.peak.max(self.map.len());
    }

    /// Evicts the least recently used entries once the cache is over capacity, down to 3/4
    /// of it, so the age sort runs once per quarter-capacity of new entries rather than every
    /// round (sorting every round took half the frame time on the bunny at capacity). Entries
    /// of the current round are never evicted: the estimate stage still has to read them.
    pub fn evict(&mut self) {
        if self.map.len() <= self.capacity {
            return;
        }
        let target = self.capacity - self.capacity / 4;
        let mut ages: Vec<(u64, SampleKey)> = self.map.iter().map(|(k, s)| (s.last_used, *k)).collect();
        ages.sort_unstable();
        let excess = self.map.len() - target;
        for (age, key) in ages.into_iter().take(excess) {
            if age == self.clock {
                break;
            }
            self.map.remove(&key);
            self.evictions += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(k: u32) -> SampleValue {
        SampleValue { k, i: 0, h: [1.0; 3] }
    }

    #[test]
    fn cache_evicts_least_recently_used_first() {
        let mut c = PairCache::new(2);
        let key = |k| SampleKey::Exact { k, i: 0 };
        c.insert(key(1), v(1));
        c.tick();
        c.insert(key(2), v(2));
        c.tick();
        assert!(c.get(&key(1)).is_some()); // 1 is now the most recent
        c.tick();
        c.insert(key(3), v(3));
        c.evict();
        assert_eq!(c.len(), 2);
        assert!(c.peek(&key(2)).is_none());
        assert!(c.peek(&key(1)).is_some() && c.peek(&key(3)).is_some());
        assert_eq!(c.evictions, 1);
        assert_eq!((c.hits, c.misses), (1, 0));
    }

    #[test]
    fn cache_never_evicts_the_current_round() {
        let mut c = PairCache::new(0);
        c.insert(SampleKey::Exact { k: 1, i: 1 }, v(1));
        c.evict();
        assert_eq!(c.len(), 1);
        c.tick();
        c.evict();
        assert!(c.is_empty());
    }
}
