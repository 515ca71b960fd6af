//! Bench group `jensen_buhler`: the translucent sums of the `jensen_buhler` stage (the
//! hierarchy's node columns, then one traversal per translucent shading point) at three
//! `max_error` values, against the `reference` stage's exact sum over every irradiance point.
//!
//! Input: `scenes/bunny.toml` (seed 1) at 64×64, 1 spp, 256 VPLs and its 16,384 irradiance
//! points; the E_i of stage `gather` and the irradiance trees are computed once outside the
//! timing. The shading table keeps only its translucent rows' work (diffuse rows are made
//! emitters, which cost nothing), so both stages time only the subsurface sum. One iteration is
//! one stage run over the frame, on the default rayon pool. Throughput is in translucent
//! shading points.

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use tricut::scene::Overrides;
use tricut::stages;
use tricut::tables::bvh::Bvh;
use tricut::tables::film::{Film, Window};
use tricut::tables::shading::{ShadingKind, VisiblePoints};
use tricut::tables::tree::build_irradiance_trees;

fn jensen_buhler(c: &mut Criterion) {
    let mut world = common::bunny(&Overrides {
        width: Some(64),
        height: Some(64),
        spp: Some(1),
        vpls: Some(256),
        method: Some("jensen-buhler".into()),
        ..Overrides::default()
    });
    let (w, h) = (world.render.width, world.render.height);
    let window = Window::full(w, h);
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let (vpls, _) = stages::vpls::run(&world, &bvh);
    let mut shading = stages::shading::run(&world, &bvh, 0, w * h);
    let mut visible = VisiblePoints::default();
    visible.add(&shading);
    let (irr, _) = stages::irradiance::run(&world, &visible, false);
    let e = stages::gather::run(&world, &bvh, &vpls, &irr, &|_| {}).e;
    let trees = build_irradiance_trees(&irr);
    trees.validate().expect("irradiance trees");
    for k in &mut shading.kind {
        if *k == ShadingKind::Diffuse {
            *k = ShadingKind::Emitter;
        }
    }
    let translucent = shading.kind.iter().filter(|k| **k == ShadingKind::Translucent).count();
    let mut film = Film::new(w as usize, h as usize);

    let mut g = c.benchmark_group("jensen_buhler");
    g.throughput(Throughput::Elements(translucent as u64));
    // A run takes ~10–100 ms (see the report): flat sampling, 10 samples in 2 s each.
    g.sample_size(10).sampling_mode(SamplingMode::Flat);
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(2));
    g.bench_function("reference", |b| {
        b.iter(|| {
            stages::reference::run(
                &world,
                &bvh,
                &vpls,
                &irr,
                &e,
                None,
                false,
                &shading,
                &window,
                &mut film,
                &|_| {},
            );
            black_box(film.rgb[0])
        });
    });
    for max_error in [0.2, 0.05, 0.01] {
        world.method.max_error = max_error;
        g.bench_function(format!("max_error_{max_error}"), |b| {
            b.iter(|| {
                let r = stages::jensen_buhler::run(
                    &world,
                    &bvh,
                    &vpls,
                    &trees,
                    &e,
                    &shading,
                    &window,
                    &mut film,
                    &|_| {},
                    None,
                );
                black_box(r)
            });
        });
    }
    g.finish();
}

criterion_group!(benches, jensen_buhler);
criterion_main!(benches);
