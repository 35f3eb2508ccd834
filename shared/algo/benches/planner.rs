//! criterion benchmarks of the planner: one `plan` query (issue 2 §6).
//!
//! - `plan/random`: one query, cycling through 1024 random goals (ChaCha8, seed 2), b = 0.5, V = 1;
//! - `plan/R0` … `plan/R4`: one query on a fixed goal of each region.
//!
//! Run: `cargo bench -p lodestar-algo --bench planner -- --warm-up-time 1 --measurement-time 3`.
#![allow(missing_docs)]

use criterion::{BenchmarkId, Criterion, black_box, criterion_group, criterion_main};
use lodestar_algo::geometry::frames::Rep103Pose;
use lodestar_algo::planner::{PlannerParams, Region, plan, region_of};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

fn bench_plan(c: &mut Criterion) {
    let params = PlannerParams::new(0.5, 1.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let goals: Vec<Rep103Pose> = (0..1024)
        .map(|_| {
            Rep103Pose::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(-PI..PI),
            )
        })
        .collect();
    let mut group = c.benchmark_group("plan");
    group.bench_function("random", |bch| {
        let mut i = 0usize;
        bch.iter(|| {
            i = (i + 1) & 1023;
            plan(black_box(goals[i]), black_box(&params)).unwrap()
        })
    });
    let per_region = [
        (Region::R0, Rep103Pose::new(0.0, 0.0, 1.0)),
        (Region::R1, Rep103Pose::new(1.0, 1.0, PI / 2.0)),
        (Region::R2, Rep103Pose::new(-0.5, 1.5, PI / 2.0)),
        (Region::R3, Rep103Pose::new(0.0, 3.0, 0.0)),
        (Region::R4, Rep103Pose::new(0.3, 0.4, 0.2)),
    ];
    let unit = PlannerParams::new(1.0, 1.0).unwrap();
    for (region, goal) in per_region {
        assert_eq!(region_of(goal, &unit).unwrap(), region);
        group.bench_with_input(BenchmarkId::from_parameter(region), &goal, |bch, g| {
            bch.iter(|| plan(black_box(*g), black_box(&unit)).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench_plan);
criterion_main!(benches);
