//! Bench group `visibility`: the batched occlusion query `Bvh::visibility_batch` (the
//! `visibility` stage's ray tracing) on the bunny scene, against the same rays traced one by
//! one with `Bvh::unoccluded`, and on a one-thread rayon pool against the default pool, so the
//! parallel speedup shows.
//!
//! Input: the BVH of `scenes/bunny.toml` and 2^18 shadow rays from random points on the bunny
//! (even rays) and the floor (odd rays), area-uniform within each, to random VPLs of the
//! scene's own `vpls` stage, keeping the pairs with G > 0 — the rays the reference's gather
//! and the triplet method's samples trace. Throughput is in rays.

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use rayon::{ThreadPool, ThreadPoolBuilder};
use tricut::kernels::gather::shadow_ray;
use tricut::kernels::geometry::geometry_term;
use tricut::rng::Rng;
use tricut::scene::{MaterialKind, Overrides, World};
use tricut::stages;
use tricut::tables::bvh::{Bvh, ShadowRays};

/// Rays per batch: 2^18, so one batch is 256 rayon chunks of `visibility_batch`'s 1024 rays.
const RAYS: usize = 1 << 18;

/// The bunny's BVH and the fixed batch of shadow rays.
struct Inputs {
    bvh: Bvh,
    rays: ShadowRays,
}

impl Inputs {
    fn new() -> Self {
        let world = common::bunny(&Overrides::default());
        let bvh = Bvh::build(&world.tris, world.diagonal());
        let (vpls, _) = stages::vpls::run(&world, &bvh);
        assert!(!vpls.is_empty(), "the bunny scene has VPLs");
        let receivers = receiver_cdfs(&world);
        let c2 = world.vpls.clamp * world.vpls.clamp;
        let mut r = Rng::new(common::SEED, common::domain::RAYS, 0);
        let mut rays = ShadowRays::default();
        for j in 0..RAYS {
            let (first, cdf) = &receivers[j % receivers.len()];
            // Like `gather_at` and the `visibility` stage, only pairs with G > 0 get a ray:
            // redraw until the VPL faces the point and the point faces the VPL.
            loop {
                let u = r.next_f64();
                let t = first + cdf.partition_point(|&c| c <= u).min(cdf.len() - 1);
                // Area-uniform barycentrics (the square-root map, Shirley and Chiu 1997).
                let (s, b) = (r.next_f32().sqrt(), r.next_f32());
                let (x, n) = (world.tris.point(t, s * (1.0 - b), s * b), world.tris.normal[t]);
                let k = r.below(vpls.len() as u32) as usize;
                let (kind, y, n_k) = (vpls.kind[k], vpls.position(k), vpls.normal(k));
                let (g, _, w) = geometry_term(kind, y, n_k, vpls.cos_spot[k], x, n, c2);
                if g > 0.0 {
                    let (o, d, tmax) = shadow_ray(&bvh, kind, y, n_k, x, n, w);
                    rays.push(o, d, tmax);
                    break;
                }
            }
        }
        Self { bvh, rays }
    }
}

/// `(first triangle, cumulative areas)` of every object that is not an emitter (the bunny
/// and the floor); `cdf[t]` is the area of triangles `0..=t` over the object's area, so the
/// first `t` with `cdf[t] > u` is an area-weighted draw.
fn receiver_cdfs(world: &World) -> Vec<(usize, Vec<f64>)> {
    world
        .objects
        .iter()
        .filter(|o| !matches!(world.materials[o.material as usize].kind, MaterialKind::Emitter { .. }))
        .map(|o| {
            let tris = o.first_tri as usize..(o.first_tri + o.tri_count) as usize;
            let mut sum = 0.0;
            let mut cdf: Vec<f64> = world.tris.area[tris]
                .iter()
                .map(|&a| {
                    sum += f64::from(a);
                    sum
                })
                .collect();
            assert!(sum > 0.0, "{} has no area", o.name);
            cdf.iter_mut().for_each(|c| *c /= sum);
            (o.first_tri as usize, cdf)
        })
        .collect()
}

/// `Bvh::visibility_batch` on a rayon pool (`None`: the global pool).
struct Batch<'a> {
    inputs: &'a Inputs,
    pool: Option<ThreadPool>,
    visible: Vec<u8>,
}

impl<'a> Batch<'a> {
    fn new(inputs: &'a Inputs, threads: Option<usize>) -> Self {
        let pool = threads.map(|n| ThreadPoolBuilder::new().num_threads(n).build().expect("a rayon pool"));
        Self {
            inputs,
            pool,
            visible: vec![0; inputs.rays.len()],
        }
    }

    /// Traces the batch; returns the number of unoccluded rays (a sum over 2^18 bytes, ~0.1%
    /// of the trace) so the work cannot be optimised away.
    fn run(&mut self) -> usize {
        let Inputs { bvh, rays } = self.inputs;
        match &self.pool {
            Some(pool) => pool.install(|| bvh.visibility_batch(rays, &mut self.visible)),
            None => bvh.visibility_batch(rays, &mut self.visible),
        }
        self.visible.iter().map(|&v| usize::from(v)).sum()
    }
}

/// The same rays through `Bvh::unoccluded`, one by one on the calling thread.
struct OneByOne<'a> {
    inputs: &'a Inputs,
}

impl<'a> OneByOne<'a> {
    fn new(inputs: &'a Inputs) -> Self {
        Self { inputs }
    }

    fn run(&mut self) -> usize {
        let Inputs { bvh, rays } = self.inputs;
        (0..rays.len())
            .filter(|&r| {
                let o = glam::Vec3::new(rays.ox[r], rays.oy[r], rays.oz[r]);
                let d = glam::Vec3::new(rays.dx[r], rays.dy[r], rays.dz[r]);
                bvh.unoccluded(o, d, rays.tmax[r])
            })
            .count()
    }
}

fn visibility(c: &mut Criterion) {
    let inputs = Inputs::new();
    let mut default_pool = Batch::new(&inputs, None);
    let mut one_thread = Batch::new(&inputs, Some(1));
    let mut one_by_one = OneByOne::new(&inputs);
    // The three variants trace the same rays; check it once so a bench never times a
    // broken query.
    let visible = one_by_one.run();
    assert_eq!(default_pool.run(), visible);
    assert_eq!(one_thread.run(), visible);
    eprintln!(
        "visibility: {} triangles, {RAYS} rays, {visible} unoccluded; default pool has {} threads",
        inputs.bvh.len(),
        rayon::current_num_threads()
    );

    let mut g = c.benchmark_group("visibility");
    g.throughput(Throughput::Elements(RAYS as u64));
    // A batch takes ~37 ms (2 threads) or ~72 ms (1 thread): flat sampling (linear sampling's
    // 210 batches would need 8–15 s per variant), 20 samples in 4 s; the group runs ~17 s.
    g.sample_size(20).sampling_mode(SamplingMode::Flat);
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(4));
    g.bench_function("batch/default_pool", |b| b.iter(|| black_box(default_pool.run())));
    g.bench_function("batch/1_thread", |b| b.iter(|| black_box(one_thread.run())));
    g.bench_function("unoccluded/1_thread", |b| b.iter(|| black_box(one_by_one.run())));
    g.finish();
}

criterion_group!(benches, visibility);
criterion_main!(benches);
