//! Bench group `samples`: the `samples` stage — one round's sample rows for the triplets the
//! `heap` stage just made in one pixel, each sampled triplet's (L, I) block looked up in the
//! pair cache with one probe.
//!
//! Input: the bunny scene at 32×32 pixels, 1 spp, 1024 VPLs and 16,384 irradiance points
//! before culling (seed 1). One pixel on the bunny's body (row 16, column 16) is driven through
//! `ROUNDS` rounds of the triplet schedule — heap, bounds, samples, visibility, estimate —
//! with a stopping rule that never stops, so its cut is past its first, trivial rounds; the
//! bench then times the stage on the next round's new triplets, against an empty cache (every
//! block a miss, as a cut's first visit to a region) and against the cache the earlier rounds
//! filled (the usual case: mostly hits). Throughput is in sample rows.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use tricut::kernels::normal::normal_quantile;
use tricut::scene::{Overrides, load_scene};
use tricut::stages;
use tricut::tables::bvh::Bvh;
use tricut::tables::cache::PairCache;
use tricut::tables::round::{PixelState, RoundContext, RoundTable, StopRule};
use tricut::tables::shading::VisiblePoints;
use tricut::tables::triplet::{Pass, TripletSettings};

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
    let (irr, _) = stages::irradiance::run(&world, &visible, false);
    let (lights, irr_trees) = stages::trees::run(&vpls, &irr);
    // Row 16 of the image: one tile of one row.
    let first = 16 * SIDE;
    let tile = stages::trees::run_tile(&world, stages::shading::run(&world, &bvh, first, SIDE), None);
    let dipoles = world.object_dipoles();
    let albedo = world.material_albedo();
    // A stopping rule that never stops: the cut keeps growing for the rounds below.
    let ctx = RoundContext {
        seed: 1,
        settings: &settings,
        bvh: &bvh,
        lights: &lights,
        irr: &irr_trees,
        dipoles: &dipoles,
        c2: world.vpls.clamp * world.vpls.clamp,
        max_cut: usize::MAX,
        split_floor: 1e-6 * world.diagonal(),
        stop: StopRule {
            z: normal_quantile(0.975),
            epsilon: 0.0,
            floor: 0.0,
        },
        halves: false,
        // The paper's (L, I, S) round: the triplets' own stages, without the shared table.
        shared: None,
    };
    let cache = PairCache::new(settings.cache_capacity);
    let mut px = PixelState::default();
    px.reset(first + SIDE / 2, SIDE / 2);
    let mut round = RoundTable::default();
    let (mut bounds, mut vis) = (Default::default(), Default::default());
    for r in 0..=ROUNDS {
        round.clear();
        stages::heap::run(&ctx, &tile, &mut px, &mut round);
        assert!(!round.new.is_empty(), "round {r} made no triplets");
        stages::bounds::run(&ctx, &tile, &mut px.triplets, &mut px.exact_g, &round.new, &mut bounds);
        if r == ROUNDS {
            break;
        }
        stages::samples::run(&ctx, &tile, &albedo, &px, &cache, &mut round, Pass::Refine);
        stages::visibility::run(&ctx, &cache, &mut round, &mut vis);
        stages::estimate::run(&ctx, &tile, &mut px, &mut round, Pass::Refine);
    }
    let run = |cache: &PairCache, round: &mut RoundTable| {
        round.rows.clear();
        round.ranges.clear();
        round.missing.clear();
        round.rays.clear();
        stages::samples::run(&ctx, &tile, &albedo, &px, cache, round, Pass::Refine);
        round.rows.len()
    };
    let rows = run(&cache, &mut round.clone());

    let mut g = c.benchmark_group("samples");
    g.throughput(Throughput::Elements(rows as u64));
    g.sample_size(20).warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(3));
    let empty = PairCache::new(1 << 16);
    for (name, cache) in [("cold_cache", &empty), ("warm_cache", &cache)] {
        let mut scratch = round.clone();
        g.bench_function(BenchmarkId::new(name, round.new.len()), |b| {
            b.iter(|| black_box(run(cache, &mut scratch)));
        });
    }
    g.finish();
}

criterion_group!(benches, samples);
criterion_main!(benches);
