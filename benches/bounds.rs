//! Bench group `bounds`: the cluster-bound kernels of the `bounds` stage,
//! `kernels::bounds::pair_bounds_batch` (per VPL kind) and `rd_bounds_batch`, against the scalar
//! `pair_bound` / `rd_bound` loop they replaced, writing into the same output columns; and
//! `point_bounds_batch`, the lane kernel of a point's light cut (`kernels::point_cut::refine`),
//! in its batches of 8 light nodes against one receiver point, against the scalar
//! `point_bound` it replaced.
//!
//! Input: cluster trees over 4096 random points each — one light tree per VPL kind, and two
//! irradiance trees (receivers, and the shading side of R_d^u) — and 2^16 node pairs drawn
//! uniformly over the node tables, as in the figures of `kernels/bounds.rs` (which used 2^20
//! pairs). The point benches take the pairs' light nodes in runs of 8, each run against the
//! receiver point of the run's first receiver node (its box centre and cone axis). The two
//! forms give the same bits (checked once here). Throughput is in node pairs.

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use tricut::kernels::bounds::{
    LANES, pair_bound, pair_bounds_batch, point_bound, point_bounds_batch, rd_bound, rd_bounds_batch,
};
use tricut::physics::{Dipole, find_preset};
use tricut::rng::Rng;
use tricut::tables::tree::{IrradianceTrees, LightTrees, build_irradiance_trees, build_light_trees};
use tricut::tables::vpl::VplKind;

/// Points per tree.
const TREE_POINTS: usize = 4096;
/// Node pairs per batch.
const PAIRS: usize = 1 << 16;
/// Squared clamping distance c²: c is 1% of the 10-unit cube the points are in.
const C2: f32 = 0.01;

/// Trees, node pairs and output columns.
struct Inputs {
    lights: Vec<(VplKind, LightTrees)>,
    irr: IrradianceTrees,
    shade: IrradianceTrees,
    dipole: Dipole,
    /// Light-tree node of each pair (one list serves the three trees: all have `2·4096 − 1`
    /// nodes), receiver node, shading node.
    l_ids: Vec<u32>,
    r_ids: Vec<u32>,
    s_ids: Vec<u32>,
    g: Vec<f32>,
    cos: Vec<f32>,
    rd: Vec<f32>,
}

impl Inputs {
    fn new() -> Self {
        let lights: Vec<(VplKind, LightTrees)> = VplKind::ALL
            .iter()
            .map(|&kind| {
                let vpls = common::random_vpls(TREE_POINTS, Some(kind), kind as u64);
                (kind, build_light_trees(&vpls))
            })
            .collect();
        let irr = build_irradiance_trees(&common::random_points(TREE_POINTS, 0));
        let shade = build_irradiance_trees(&common::random_points(TREE_POINTS, 1));
        let nodes = irr.nodes.len() as u32;
        assert!(lights.iter().all(|(_, t)| t.nodes.len() as u32 == nodes) && shade.nodes.len() as u32 == nodes);
        let mut r = Rng::new(common::SEED, common::domain::IDS, 0);
        let mut ids = || (0..PAIRS).map(|_| r.below(nodes)).collect::<Vec<u32>>();
        let (l_ids, r_ids, s_ids) = (ids(), ids(), ids());
        let marble = find_preset("marble").expect("the marble preset");
        Self {
            lights,
            irr,
            shade,
            dipole: Dipole::from_preset(marble, 4.0).expect("marble at 4 mm per unit"),
            l_ids,
            r_ids,
            s_ids,
            g: vec![0.0; PAIRS],
            cos: vec![0.0; PAIRS],
            rd: vec![0.0; PAIRS],
        }
    }

    fn pair_batch(&mut self, light: usize) {
        let (kind, t) = &self.lights[light];
        let (l, r) = (&self.l_ids, &self.r_ids);
        pair_bounds_batch(*kind, &t.nodes, l, &self.irr.nodes, r, C2, &mut self.g, &mut self.cos);
    }

    fn pair_scalar(&mut self, light: usize) {
        let (kind, t) = &self.lights[light];
        for k in 0..PAIRS {
            let b = pair_bound(*kind, &t.nodes, self.l_ids[k], &self.irr.nodes, self.r_ids[k], C2);
            (self.g[k], self.cos[k]) = (b.g, b.cos_recv);
        }
    }

    /// The receiver point of run `r` of [`LANES`] pairs (module docs).
    fn point(&self, run: usize) -> ([f32; 3], [f32; 3]) {
        let (t, node) = (&self.irr.nodes, self.r_ids[run * LANES]);
        let (lo, hi) = (t.box_min(node), t.box_max(node));
        (std::array::from_fn(|c| 0.5 * (lo[c] + hi[c])), t.axis(node))
    }

    fn point_batch(&mut self, light: usize) {
        let (kind, t) = &self.lights[light];
        for run in 0..PAIRS / LANES {
            let at = self.point(run);
            let span = run * LANES..(run + 1) * LANES;
            let (g, cos) = (&mut self.g[span.clone()], &mut self.cos[span.clone()]);
            point_bounds_batch(*kind, &t.nodes, &self.l_ids[span], at, C2, g, cos);
        }
    }

    fn point_scalar(&mut self, light: usize) {
        let (kind, t) = &self.lights[light];
        for run in 0..PAIRS / LANES {
            let (x, n) = self.point(run);
            for k in run * LANES..(run + 1) * LANES {
                let b = point_bound(*kind, &t.nodes, self.l_ids[k], x, n, C2);
                (self.g[k], self.cos[k]) = (b.g, b.cos_recv);
            }
        }
    }

    fn rd_batch(&mut self) {
        let (i, s) = (&self.irr.nodes, &self.shade.nodes);
        rd_bounds_batch(&self.dipole, i, &self.r_ids, s, &self.s_ids, &mut self.rd);
    }

    fn rd_scalar(&mut self) {
        let (i, s) = (&self.irr.nodes, &self.shade.nodes);
        for k in 0..PAIRS {
            self.rd[k] = rd_bound(&self.dipole, i, self.r_ids[k], s, self.s_ids[k]);
        }
    }

    /// The bits of the output columns, to compare the two forms.
    fn outputs(&self) -> Vec<u32> {
        self.g
            .iter()
            .chain(&self.cos)
            .chain(&self.rd)
            .map(|v| v.to_bits())
            .collect()
    }
}

fn bounds(c: &mut Criterion) {
    let mut inputs = Inputs::new();
    for light in 0..inputs.lights.len() {
        inputs.pair_batch(light);
        let batch = inputs.outputs();
        inputs.pair_scalar(light);
        assert!(
            batch == inputs.outputs(),
            "pair bounds of {:?}: batch != scalar",
            inputs.lights[light].0
        );
        inputs.point_batch(light);
        let batch = inputs.outputs();
        inputs.point_scalar(light);
        assert!(
            batch == inputs.outputs(),
            "point bounds of {:?}: batch != scalar",
            inputs.lights[light].0
        );
    }
    inputs.rd_batch();
    let batch = inputs.outputs();
    inputs.rd_scalar();
    assert!(batch == inputs.outputs(), "rd bounds: batch != scalar");

    let mut g = c.benchmark_group("bounds");
    g.throughput(Throughput::Elements(PAIRS as u64));
    // A batch takes 1.4–4.5 ms: flat sampling (linear sampling's 465 batches need up to 2 s),
    // 30 samples in 1 s are 220+ batches. 14 benches of 0.3 s warm-up, 1 s measurement and
    // ~0.5 s analysis: the group runs ~25 s.
    g.sample_size(30).sampling_mode(SamplingMode::Flat);
    g.warm_up_time(Duration::from_millis(300));
    g.measurement_time(Duration::from_secs(1));
    for light in 0..inputs.lights.len() {
        let name = inputs.lights[light].0.name();
        g.bench_function(format!("pair/{name}/batch"), |b| {
            b.iter(|| black_box(&mut inputs).pair_batch(light));
        });
        g.bench_function(format!("pair/{name}/scalar"), |b| {
            b.iter(|| black_box(&mut inputs).pair_scalar(light));
        });
        g.bench_function(format!("point/{name}/batch"), |b| {
            b.iter(|| black_box(&mut inputs).point_batch(light));
        });
        g.bench_function(format!("point/{name}/scalar"), |b| {
            b.iter(|| black_box(&mut inputs).point_scalar(light));
        });
    }
    g.bench_function("rd/batch", |b| b.iter(|| black_box(&mut inputs).rd_batch()));
    g.bench_function("rd/scalar", |b| b.iter(|| black_box(&mut inputs).rd_scalar()));
    g.finish();
}

criterion_group!(benches, bounds);
criterion_main!(benches);
