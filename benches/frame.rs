//! Bench group `frame`: a whole small render through `tricut::frame::render` — every stage
//! from the BVH build to the film, on the default rayon pool — with the exact `reference`
//! method and with the `triplet` method.
//!
//! Input: `scenes/bunny.toml` at 32×32, 1 spp, 256 VPLs and 4096 irradiance points (as
//! `tricut render scenes/bunny.toml --width 32 --height 32 --spp 1 --vpls 256
//! --irradiance-points 4096 --method M`), loaded once outside the timing; default frame
//! options (no progress bar, no validation, default triplet settings). One iteration is one
//! frame. Whole-scene figures at full size are the CLI's job (docs/design.md §9 item 7); this group
//! tracks the fixed cost of a frame and of the triplet method's bookkeeping.

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use tricut::frame::{FrameOptions, render};
use tricut::scene::{Overrides, World};

/// The small bunny with `method`.
fn small_bunny(method: &str) -> World {
    common::bunny(&Overrides {
        width: Some(32),
        height: Some(32),
        spp: Some(1),
        vpls: Some(256),
        irradiance_points: Some(4096),
        method: Some(method.to_string()),
        ..Overrides::default()
    })
}

fn frame(c: &mut Criterion) {
    let opts = FrameOptions::default();
    let mut g = c.benchmark_group("frame");
    // Frames take 0.09 s (reference) and 1.6–1.9 s (triplet). Sample size 10 means at least
    // 11 triplet frames (one to warm up): ~21 s, the least it allows. The triplet method's 10 s
    // target is below that on purpose: criterion warns ("Unable to complete 10 samples") and
    // runs one frame per sample, and a faster triplet method keeps the group short.
    g.sample_size(10).sampling_mode(SamplingMode::Flat);
    g.warm_up_time(Duration::from_secs(1));
    for (method, measure) in [
        ("reference", Duration::from_secs(1)),
        ("triplet", Duration::from_secs(10)),
    ] {
        let world = small_bunny(method);
        g.measurement_time(measure);
        g.bench_function(method, |b| {
            b.iter(|| render(black_box(&world), &opts).unwrap_or_else(|e| panic!("{method}: {e}")));
        });
    }
    g.finish();
}

criterion_group!(benches, frame);
criterion_main!(benches);
