//! criterion benchmarks of the simulator core: one step (issue 3 §6).
//!
//! - `sim/step_none`: one `Simulator::step` without disturbance;
//! - `sim/step_gaussian`: one step with the paper's G (σ = 0.5), quantised encoders (seed 1);
//! - `sim/step_reading_nm`: one step plus one `reading()` with the paper's NM.
//!
//! The commands cycle through 1024 random `(v, ω)` (ChaCha8, seed 3).
//! Run: `cargo bench -p lodestar-algo --bench sim -- --warm-up-time 1 --measurement-time 3`.
#![allow(missing_docs)]

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use lodestar_algo::geometry::{Pose, World};
use lodestar_algo::sim::{Disturbance, EncoderModel, MeasurementNoise, SimConfig, Simulator};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn commands() -> Vec<(f64, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    (0..1024)
        .map(|_| (rng.random_range(-0.5..0.5), rng.random_range(-2.0..2.0)))
        .collect()
}

fn bench_sim(c: &mut Criterion) {
    let cmds = commands();
    let landmark = World::new(1.0, 3.0);
    let configs = [
        ("step_none", SimConfig::default(), false),
        (
            "step_gaussian",
            SimConfig {
                disturbance: Disturbance::Gaussian { sigma: 0.5 },
                encoder: EncoderModel {
                    at_wheels: 0.5,
                    ticks_per_m: Some(2062.0),
                },
                seed: 1,
                ..SimConfig::default()
            },
            false,
        ),
        (
            "step_reading_nm",
            SimConfig {
                disturbance: Disturbance::Gaussian { sigma: 0.5 },
                measurement_noise: Some(MeasurementNoise::PAPER),
                seed: 1,
                ..SimConfig::default()
            },
            true,
        ),
    ];
    let mut group = c.benchmark_group("sim");
    for (name, cfg, read) in configs {
        group.bench_function(name, |b| {
            let mut s = Simulator::new(cfg, Pose::START, landmark).unwrap();
            let mut i = 0usize;
            b.iter(|| {
                i = (i + 1) & 1023;
                let (v, w) = cmds[i];
                s.step(black_box(v), black_box(w), black_box(0.05)).unwrap();
                if read {
                    black_box(s.reading());
                }
                s.pose()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_sim);
criterion_main!(benches);
