//! Bench group `rd`: the subsurface sum `Σ_i w_i R_d(|x_i − x_s|)` of the `reference` stage,
//! as the blocked kernel `kernels::subsurface::rd_weighted_sum` against the per-point loop it
//! replaced (`Dipole::rd` per point, f64 products and sums).
//!
//! Input: the marble dipole of `scenes/bunny.toml` (4 mm per unit) and 16384 irradiance points
//! uniform in a 10-unit cube (the bunny's size) with random weights; one shading point at the
//! cube's centre. Both forms are branch-free, so the point layout does not change the time.
//! Throughput is in R_d evaluations: one per point, all three channels.

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use tricut::kernels::subsurface::rd_weighted_sum;
use tricut::physics::{Dipole, find_preset};
use tricut::rng::Rng;

/// Irradiance points per sum: the bunny scene's `[irradiance] count`.
const POINTS: usize = 16384;

/// The dipole, the point columns and their per-channel weights.
struct Inputs {
    dipole: Dipole,
    xs: [f32; 3],
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    /// Point areas: 0, so no lane is in a near field and the kernel is the point-sampled R_d
    /// the per-point form below computes (the near-field pass only adds a compare per lane).
    area: Vec<f32>,
    w: [Vec<f64>; 3],
}

impl Inputs {
    fn new() -> Self {
        let marble = find_preset("marble").expect("the marble preset");
        let dipole = Dipole::from_preset(marble, 4.0).expect("marble at 4 mm per unit");
        let mut r = Rng::new(common::SEED, common::domain::RD, 0);
        let (mut x, mut y, mut z) = (Vec::new(), Vec::new(), Vec::new());
        let mut w: [Vec<f64>; 3] = Default::default();
        for _ in 0..POINTS {
            let p = common::in_box(&mut r);
            x.push(p.x);
            y.push(p.y);
            z.push(p.z);
            for c in &mut w {
                c.push(r.next_f64());
            }
        }
        let h = 0.5 * common::EXTENT;
        Self {
            dipole,
            xs: [h, h, h],
            x,
            y,
            area: vec![0.0; z.len()],
            z,
            w,
        }
    }

    /// The kernel.
    fn blocked(&self) -> [f64; 3] {
        let w = [self.w[0].as_slice(), &self.w[1], &self.w[2]];
        rd_weighted_sum(&self.dipole, self.xs, &self.x, &self.y, &self.z, &self.area, w)
    }

    /// The form it replaced: one `Dipole::rd` (three channels) per point, each product and
    /// sum in f64.
    fn scalar(&self) -> [f64; 3] {
        let mut acc = [0.0f64; 3];
        for i in 0..self.x.len() {
            let (dx, dy, dz) = (self.x[i] - self.xs[0], self.y[i] - self.xs[1], self.z[i] - self.xs[2]);
            let rd = self.dipole.rd(dx * dx + dy * dy + dz * dz);
            for c in 0..3 {
                acc[c] += f64::from(rd[c]) * self.w[c][i];
            }
        }
        acc
    }
}

fn rd(c: &mut Criterion) {
    let inputs = Inputs::new();
    // Same f32 terms, f64 sums in another order: equal to ~1e-12 relative.
    let (a, b) = (inputs.blocked(), inputs.scalar());
    for ch in 0..3 {
        assert!(
            (a[ch] - b[ch]).abs() <= 1e-9 * b[ch].abs(),
            "channel {ch}: {} vs {}",
            a[ch],
            b[ch]
        );
    }

    let mut g = c.benchmark_group("rd");
    g.throughput(Throughput::Elements(POINTS as u64));
    // A sum takes 0.15 ms (kernel) and 1.1 ms (loop), 2026-12-18: 50 samples in 3 s are thousands of
    // sums; the group runs ~10 s.
    g.sample_size(50).warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(3));
    g.bench_function("rd_weighted_sum", |b| {
        b.iter(|| black_box(black_box(&inputs).blocked()))
    });
    g.bench_function("scalar_loop", |b| b.iter(|| black_box(black_box(&inputs).scalar())));
    g.finish();
}

criterion_group!(benches, rd);
criterion_main!(benches);
