//! criterion benchmarks of the θ estimators: one update (issue 3 §6).
//!
//! - `estimator/geometric_update`: one `GeometricEstimator::update`, cycling through 1024
//!   readings of a random piecewise-arc drive (ChaCha8, seed 4);
//! - `estimator/odometry_update`: one `OdometryHeading::update`;
//! - `estimator/estimator_update`: one `Estimator::update` (geometric source, enum dispatch);
//! - `estimator/fused_update`: one `FusedEstimator::update`, and `estimator/window_update`
//!   (`window_update_32`): one `WindowEstimator::update_pose` with the default 12-slot window
//!   (the largest, 32), on the same drive with 2 mm reading noise and an odometry with 2 %
//!   noise on each increment (ChaCha8, seed 5), so that Gauss–Newton iterates.
//!
//! Run: `cargo bench -p lodestar-algo --bench estimator -- --warm-up-time 1 --measurement-time 3`.
#![allow(missing_docs)]

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use lodestar_algo::estimator::{
    Estimator, FusedEstimator, GeometricEstimator, HeadingSource, MAX_WINDOW, OdometryHeading,
    WindowConfig, WindowEstimator,
};
use lodestar_algo::geometry::{Pose, Reduced, World, integrate, world_to_reduced};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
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

/// The drive of [`readings`] (the same seed) with 2 mm of reading noise and an odometry whose
/// distance and heading increments have 2 % noise.
fn noisy() -> (Vec<Reduced>, Vec<Pose>) {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut noise = ChaCha8Rng::seed_from_u64(5);
    let mut n = move || noise.sample::<f64, _>(StandardNormal);
    let l = World::new(2.0, 3.0);
    let (mut q, mut odom) = (Pose::START, Pose::START);
    let mut r = Vec::with_capacity(1024);
    let mut poses = Vec::with_capacity(1024);
    for _ in 0..1024 {
        let v = rng.random_range(-0.5..0.5);
        let w = rng.random_range(-2.0..2.0);
        q = integrate(&q, v, w, 0.05);
        odom = integrate(&odom, v * (1.0 + 0.02 * n()), w * (1.0 + 0.02 * n()), 0.05);
        let c = world_to_reduced(&q, l);
        r.push(Reduced::new(c.x_m + 0.002 * n(), c.y_m + 0.002 * n()));
        poses.push(odom);
    }
    (r, poses)
}

fn bench_estimator(c: &mut Criterion) {
    let (r, th) = readings();
    let (nr, odom) = noisy();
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
    group.bench_function("fused_update", |b| {
        let mut e = FusedEstimator::new(FRAC_PI_2);
        let mut i = 0usize;
        b.iter(|| {
            i = (i + 1) & 1023;
            e.update(black_box(nr[i]), black_box(odom[i].theta_rad))
        })
    });
    for (name, window) in [("window_update", 12), ("window_update_32", MAX_WINDOW)] {
        group.bench_function(name, |b| {
            let mut e = WindowEstimator::with_config(WindowConfig {
                window,
                ..WindowConfig::default()
            });
            let mut i = 0usize;
            b.iter(|| {
                i = (i + 1) & 1023;
                e.update_pose(black_box(nr[i]), black_box(odom[i]))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_estimator);
criterion_main!(benches);
