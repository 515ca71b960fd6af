//! Bench group `heap`: a pixel's cut as the `heap` stage drives it — a `BinaryHeap` of
//! `tables::triplet::CutEntry` from which the triplet with the largest bound is popped and
//! replaced by its two children, whose bounds are smaller.
//!
//! Input: heaps of 10^3 and 10^5 entries with bounds uniform in (0, 1) and random clusters
//! (16-byte entries whose ties are broken by a hash of the clusters, as in a cut). Each
//! iteration starts from a fresh copy of the heap (the copy is not timed) and does N/4
//! refinements: pop the top, build two children with `CutEntry::new` (which hashes their
//! clusters, as the stage does) whose bounds are the parent's times factors in [0.25, 0.75),
//! and push them, so the heap ends 25% larger at either size. Throughput is in refinements
//! (one pop, two entries built and pushed).

mod common;

use std::collections::BinaryHeap;
use std::hint::black_box;
use std::time::Duration;

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use tricut::rng::Rng;
use tricut::tables::triplet::CutEntry;
use tricut::tables::vpl::VplKind;

/// Child-bound factors, drawn once so the timed loop draws no random numbers (1024 is a
/// power of two: the index is a mask).
const FACTORS: usize = 1024;

/// A heap of `size` entries and the refinement schedule.
struct Benchmark {
    heap: BinaryHeap<CutEntry>,
    factors: Vec<f64>,
    steps: usize,
}

impl Benchmark {
    fn new(size: usize) -> Self {
        let mut r = Rng::new(common::SEED, common::domain::HEAP, size as u64);
        let heap = (0..size as u32)
            .map(|id| {
                let e = r.next_f64();
                let kind = VplKind::ALL[r.below(3) as usize];
                CutEntry::new(e, r.below(8191), r.below(8191), r.below(4095), kind, id)
            })
            .collect();
        let factors = (0..FACTORS).map(|_| 0.25 + 0.5 * r.next_f64()).collect();
        Self {
            heap,
            factors,
            steps: size / 4,
        }
    }

    /// `steps` refinements of `heap`; returns the top bound left, so nothing is optimised away.
    fn run(&self, heap: &mut BinaryHeap<CutEntry>) -> f64 {
        let mut next_id = self.heap.len() as u32;
        for s in 0..self.steps {
            let Some(top) = heap.pop() else { break };
            for child in 0..2 {
                let f = self.factors[(2 * s + child) & (FACTORS - 1)];
                let l = top.tie.wrapping_mul(2) | child as u32;
                heap.push(CutEntry::new(top.e * f, l, top.id, s as u32, VplKind::Surface, next_id));
                next_id += 1;
            }
        }
        heap.peek().map_or(0.0, |t| t.e)
    }
}

fn heap(c: &mut Criterion) {
    let mut g = c.benchmark_group("heap");
    // An iteration takes ~20 µs (10^3) or ~5 ms (10^5) plus an untimed copy: 50 samples in
    // 2 s each; the group runs ~7 s.
    g.sample_size(50).warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(2));
    for size in [1_000usize, 100_000] {
        let bench = Benchmark::new(size);
        g.throughput(Throughput::Elements(bench.steps as u64));
        g.bench_function(BenchmarkId::new("pop_push2", size), |b| {
            b.iter_batched_ref(
                || bench.heap.clone(),
                |h| black_box(bench.run(h)),
                BatchSize::LargeInput,
            );
        });
    }
    g.finish();
}

criterion_group!(benches, heap);
criterion_main!(benches);
