//! criterion benchmarks of the θ estimators: one update (issue 3 §6).
//!
//! - `estimator/geometric_update`: one `GeometricEstimator::update`, cycling through 1024
//!   readings of a random piecewise-arc drive (ChaCha8, seed 4);
//! - `estimator/odometry_update`: one `OdometryHeading::update`;
//! - `estimator/estimator_update`: one `Estimator::update` (geometric source, enum dispatch).
//!
//! Run: `cargo bench -p lodestar-algo --bench estimator -- --warm-up-time 1 --measurement-time 3`.
#![allow(missing_docs)]

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use lodestar_algo::estimator::{Estimator, GeometricEstimator, HeadingSource, OdometryHeading};
use lodestar_algo::geometry::{Pose, Reduced, World, integrate, world_to_reduced};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::FRAC_PI_2;

fn readings() -> (Vec<Reduced>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let l = World::new(2.0, 3.0);
    let mut q = Pose::START;
    let mut r = Vec::with_capacity(1024);
    let mut th = Vec::with_capacity(1024);
    for _ in 0..1024 {
        q = integrate(
            &q,
            rng.random_range(-0.5..0.5),
            rng.random_range(-2.0..2.0),
            0.05,
        );
        r.push(world_to_reduced(&q, l));
        th.push(q.theta_rad);
    }
    (r, th)
}

fn bench_estimator(c: &mut Criterion) {
    let (r, th) = readings();
    let mut group = c.benchmark_group("estimator");
    group.bench_function("geometric_update", |b| {
        let mut e = GeometricEstimator::new(FRAC_PI_2);
        let mut i = 0usize;
        b.iter(|| {
            i = (i + 1) & 1023;
            e.update(black_box(r[i]))
        })
    });
    group.bench_function("odometry_update", |b| {
        let mut e = OdometryHeading::new(FRAC_PI_2);
        let mut i = 0usize;
        b.iter(|| {
            i = (i + 1) & 1023;
            e.update(black_box(th[i]))
        })
    });
    group.bench_function("estimator_update", |b| {
        let mut e = Estimator::new(HeadingSource::Geometric, FRAC_PI_2);
        let mut i = 0usize;
        b.iter(|| {
            i = (i + 1) & 1023;
            e.update(black_box(r[i]), black_box(th[i]))
        })
    });
    group.finish();
}

criterion_group!(benches, bench_estimator);
criterion_main!(benches);
