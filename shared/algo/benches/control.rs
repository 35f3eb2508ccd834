//! criterion benchmarks of the controllers: one executor step (reference, errors, control law,
//! saturation, statistics) on a line and on a rotation, and the bare Eq. 20 law.
#![allow(missing_docs)]

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use lodestar_algo::control::line::line_velocities;
use lodestar_algo::control::{
    ExecutorConfig, ExecutorState, Feedforward, Gains, Limits, Observation, Primitive, References,
    TrackingErrors, step,
};
use lodestar_algo::geometry::{Pose, Reduced, World, world_to_reduced};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn observations(n: usize, seed: u64) -> Vec<Observation> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let landmark = World::new(1.2, 2.5);
    (0..n)
        .map(|i| {
            let q = Pose::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(0.0..0.1),
                Pose::START.theta_rad + rng.random_range(-0.05..0.05),
            );
            Observation {
                reading: world_to_reduced(&q, landmark),
                theta_hat_rad: q.theta_rad,
                t_s: i as f64 * 0.08,
                valid: true,
            }
        })
        .collect()
}

fn bench_step(c: &mut Criterion) {
    let landmark = World::new(1.2, 2.5);
    let first = world_to_reduced(&Pose::START, landmark);
    let limits = Limits::default();
    let cfg = ExecutorConfig {
        feedforward: Feedforward::Hold { period_s: 0.08 },
        // Never converge, never time out: every step is a tracking step.
        settle_s: 1e9,
        ..ExecutorConfig::default()
    };
    let obs = observations(1024, 7);
    for (name, prim) in [
        ("executor_step_line", Primitive::line(1e6)),
        ("executor_step_rotation", Primitive::rotation(1e6)),
    ] {
        let refs = References::build(&[prim], first, Pose::START, &limits).unwrap();
        let mut st = ExecutorState::new(refs);
        let mut i = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                let o = &obs[i & 1023];
                i += 1;
                black_box(step(&mut st, black_box(o), &cfg))
            })
        });
    }
    let e = TrackingErrors {
        x_m: 0.01,
        y_m: -0.02,
        theta_rad: 0.03,
        ..TrackingErrors::default()
    };
    c.bench_function("line_velocities_eq20", |b| {
        b.iter(|| {
            line_velocities(
                black_box(Reduced::new(1.2, 2.5)),
                black_box(&e),
                black_box(-0.3),
                black_box(&Gains::uniform(5.0)),
            )
        })
    });
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
