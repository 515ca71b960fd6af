//! Bench group `samples`: the `samples` stage — one round's sample rows for the triplets the
//! `heap` stage just made, their (L, I) keys deduplicated and looked up in the pair cache.
//!
//! Input: the bunny scene at 32×32 pixels, 1 spp, 1024 VPLs and 16,384 irradiance points
//! before culling (seed 1), ε = 0.02. Its middle quarter of rows (256 pixels over the bunny's
//! body) is driven through `ROUNDS` rounds of the triplet schedule — heap, bounds, samples, visibility,
//! estimate — so the cut is past its first, trivial rounds; the bench then times the stage on
//! the next round's new triplets, against an empty cache (every key a miss, as a cut's first
//! visit to a region) and against the cache the earlier rounds filled (the usual case, mostly
//! hits). Throughput is in sample rows (~5,100 rows of ~1,270 triplets in the timed round).

use std::hint::black_box;
use std::time::Duration;

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use tricut::kernels::normal::normal_quantile;
use tricut::scene::{Overrides, load_scene};
use tricut::stages;
use tricut::tables::bvh::Bvh;
use tricut::tables::cache::PairCache;
use tricut::tables::shading::VisiblePoints;
use tricut::tables::triplet::{Pass, PixelCut, Tile, TripletSettings, TripletTable};

/// Rounds run before the timed one.
const ROUNDS: usize = 96;
/// Image side, pixels.
const SIDE: u32 = 32;

fn samples(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/bunny.toml");
    let overrides = Overrides {
        width: Some(SIDE),
        height: Some(SIDE),
        spp: Some(1),
        seed: Some(1),
        epsilon: Some(0.02),
        vpls: Some(1024),
        irradiance_points: Some(16384),
        ..Overrides::default()
    };
    let world = load_scene(&path, &overrides).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let settings = TripletSettings::default();
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let (vpls, _) = stages::vpls::run(&world, &bvh);
    let all = stages::shading::run(&world, &bvh, 0, SIDE * SIDE);
    let mut visible = VisiblePoints::default();
    visible.add(&all);
    let (irr, _) = stages::irradiance::run(&world, &visible);
    let (lights, irr_trees) = stages::trees::run(&vpls, &irr);
    let c2 = world.vpls.clamp * world.vpls.clamp;
    // The middle quarter of the rows: one tile of 256 pixels.
    let (first, count) = (SIDE * SIDE * 3 / 8, SIDE * SIDE / 4);
    let shading = stages::shading::run(&world, &bvh, first, count);
    let (trees, weight) = stages::trees::run_tile(&world, &shading);
    let pixels = shading.pixels();
    let mut tile = Tile {
        shading,
        trees,
        weight,
        triplets: TripletTable::default(),
        cuts: vec![PixelCut::default(); pixels],
    };
    // A stopping rule that never stops: the cut keeps growing for the rounds below.
    let stop = stages::estimate::StopRule {
        z: normal_quantile(0.975),
        epsilon: 0.0,
        floor: 0.0,
    };
    let mut cache = PairCache::new(settings.cache_capacity);
    let mut new = Vec::new();
    for round in 0..=ROUNDS {
        new = stages::heap::run(&world, &settings, &lights, &irr_trees, &mut tile, c2);
        assert!(!new.is_empty(), "round {round} made no triplets");
        stages::bounds::run(&world, &settings, &lights, &irr_trees, &mut tile, &new, c2);
        if round == ROUNDS {
            break;
        }
        cache.tick();
        let mut req = stages::samples::run(
            &world,
            &settings,
            &bvh,
            &lights,
            &irr_trees,
            &tile,
            &new,
            &mut cache,
            c2,
            Pass::Refine,
        );
        let vis = stages::visibility::run(&world, &bvh, &lights, &irr_trees, &req.missing, &req.diffuse_rays, c2);
        for ((key, slot), value) in req.missing.iter().zip(&vis.values) {
            cache.insert(*key, *value);
            req.values[*slot as usize] = *value;
        }
        stages::estimate::run(
            &world,
            &settings,
            &lights,
            &irr_trees,
            &mut tile,
            &new,
            &req.samples,
            &req.values,
            &vis.diffuse,
            c2,
            &stop,
            Pass::Refine,
        );
        cache.evict();
    }
    let run = |cache: &mut PairCache| {
        stages::samples::run(
            &world,
            &settings,
            &bvh,
            &lights,
            &irr_trees,
            &tile,
            &new,
            cache,
            c2,
            Pass::Refine,
        )
    };
    let rows = run(&mut cache.clone()).samples.len();

    let mut g = c.benchmark_group("samples");
    g.throughput(Throughput::Elements(rows as u64));
    g.sample_size(20).warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(3));
    let empty = PairCache::new(1 << 16);
    for (name, start) in [("cold_cache", &empty), ("warm_cache", &cache)] {
        g.bench_function(BenchmarkId::new(name, new.len()), |b| {
            b.iter_batched_ref(|| start.clone(), |c| black_box(run(c)), BatchSize::LargeInput);
        });
    }
    g.finish();
}

criterion_group!(benches, samples);
criterion_main!(benches);
