//! Bench group `trees`: the `trees` stage's builders, `tables::tree::build_light_trees` and
//! `build_irradiance_trees`, each over 2^16 random points on the default rayon pool (subtrees
//! of 4096 points and more are built with `rayon::join`).
//!
//! Input: 2^16 VPLs — half surface, a quarter point/spot, a quarter directional, so all three
//! trees and the normal-first split are built — and 2^16 irradiance points of one object,
//! positions uniform in a 10-unit cube, normals uniform on the sphere. Throughput is in points.

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use tricut::tables::tree::{build_irradiance_trees, build_light_trees};

/// Points per build.
const POINTS: usize = 1 << 16;

fn trees(c: &mut Criterion) {
    let vpls = common::random_vpls(POINTS, None, 0);
    let points = common::random_points(POINTS, 0);
    // A bench never times a broken build.
    build_light_trees(&vpls).validate().expect("light trees");
    build_irradiance_trees(&points).validate().expect("irradiance trees");

    let mut g = c.benchmark_group("trees");
    g.throughput(Throughput::Elements(POINTS as u64));
    // A build takes 22–29 ms: flat sampling (linear sampling's 210 builds would need ~5 s),
    // 20 samples in 4 s; the group runs ~12 s.
    g.sample_size(20).sampling_mode(SamplingMode::Flat);
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(4));
    g.bench_function("light", |b| b.iter(|| build_light_trees(black_box(&vpls))));
    g.bench_function("irradiance", |b| b.iter(|| build_irradiance_trees(black_box(&points))));
    g.finish();
}

criterion_group!(benches, trees);
criterion_main!(benches);
