//! Bench group `lightcut`: stage `lightcut` (per-point light cuts for E_i) at two relative
//! errors, against stage `gather` (every VPL at every point) on the same points.
//!
//! Input: `scenes/bunny.toml` (seed 1) at 32×32, 1 spp, 1024 VPLs and 4096 irradiance points
//! before culling; the VPLs, irradiance points and light trees are computed once outside the
//! timing (the light trees are stage `trees`' work, timed by the `trees` group). One iteration
//! is one stage run over all points, on the default rayon pool. Throughput is in irradiance
//! points.

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use tricut::scene::Overrides;
use tricut::stages;
use tricut::stages::lightcut::LightcutSettings;
use tricut::tables::bvh::Bvh;
use tricut::tables::shading::VisiblePoints;
use tricut::tables::tree::build_light_trees;

fn lightcut(c: &mut Criterion) {
    let world = common::bunny(&Overrides {
        width: Some(32),
        height: Some(32),
        spp: Some(1),
        vpls: Some(1024),
        irradiance_points: Some(4096),
        method: Some("jensen-buhler".into()),
        ..Overrides::default()
    });
    let (w, h) = (world.render.width, world.render.height);
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let (vpls, _) = stages::vpls::run(&world, &bvh);
    let shading = stages::shading::run(&world, &bvh, 0, w * h);
    let mut visible = VisiblePoints::default();
    visible.add(&shading);
    let (irr, _) = stages::irradiance::run(&world, &visible, false);
    let lights = build_light_trees(&vpls);
    lights.validate().expect("light trees");

    let mut g = c.benchmark_group("lightcut");
    g.throughput(Throughput::Elements(irr.len() as u64));
    // A run takes tens to hundreds of ms: flat sampling, 10 samples in 2 s each.
    g.sample_size(10).sampling_mode(SamplingMode::Flat);
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(2));
    g.bench_function("exact_gather", |b| {
        b.iter(|| black_box(stages::gather::run(&world, &bvh, &vpls, &irr, &|_| {}).rays));
    });
    for error in [0.02, 0.005] {
        let settings = LightcutSettings {
            error,
            ..LightcutSettings::default()
        };
        g.bench_function(format!("error_{error}"), |b| {
            b.iter(|| black_box(stages::lightcut::run(&world, &bvh, &lights, &irr, &settings, &|_| {}).1));
        });
    }
    g.finish();
}

criterion_group!(benches, lightcut);
criterion_main!(benches);
