//! criterion benchmarks of the laser simulation and the landmark detector (issue 4).
//!
//! `cargo bench -p lodestar-algo --bench detector -- --warm-up-time 1 --measurement-time 3`
//!
//! - `detector/detect_1024_uniform`: one 360° scan of 1024 beams (the `lodestar detect --jsonl`
//!   input shape) of a cluttered random room with the landmark, detected.
//! - `detector/detect_merged_2x682`: one merged two-URG scan (1364 beams) of the same room.
//! - `laser/simulate_merged_2x682`: ray casting one merged two-URG sweep of that room.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use lodestar_algo::detector::{Detector, DetectorConfig};
use lodestar_algo::geometry::Pose;
use lodestar_algo::laser::rooms::{RoomSpec, random_room};
use lodestar_algo::laser::{LaserRig, NoiseModel, Scan, UrgConfig, urg::Motion};
use lodestar_algo::profile::RobotProfile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;
use std::hint::black_box;

fn room() -> lodestar_algo::laser::rooms::Room {
    let spec = RoomSpec {
        distractors: (6, 6),
        boxes: (4, 4),
        landmark_range_m: (2.0, 2.0),
        ..RoomSpec::default()
    };
    random_room(&spec, &mut ChaCha8Rng::seed_from_u64(42))
}

fn uniform_scan(room: &lodestar_algo::laser::rooms::Room, rng: &mut ChaCha8Rng) -> Box<Scan> {
    let n = 1024;
    let da = 2.0 * PI / n as f64;
    let q: Pose = room.pose;
    let ranges: Vec<Option<f64>> = (0..n)
        .map(|i| {
            let b = -PI + i as f64 * da;
            room.scene.cast(q.position(), q.theta_rad + b).map(|h| {
                let e: f64 = StandardNormal.sample(rng);
                h.distance_m + e * NoiseModel::DATASHEET.sigma_m(h.distance_m)
            })
        })
        .collect();
    let mut s = Scan::new_boxed();
    s.fill_uniform(-PI, da, 0.02, 5.6, ranges.into_iter())
        .unwrap();
    s
}

fn benches(c: &mut Criterion) {
    let room = room();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut det = Detector::new(DetectorConfig::new(0.2)).unwrap();

    let uniform = uniform_scan(&room, &mut rng);
    assert!(
        det.detect(&uniform).is_detected(),
        "bench scene must contain a detection"
    );
    c.bench_function("detector/detect_1024_uniform", |b| {
        b.iter(|| black_box(det.detect(black_box(&uniform))))
    });

    let profile = RobotProfile::p3dx();
    let mut rig = LaserRig::new(&profile.lasers, UrgConfig::default()).unwrap();
    let mut merged = Scan::new_boxed();
    rig.simulate(
        &room.scene,
        &room.pose,
        Motion::default(),
        &mut rng,
        0.0,
        &mut merged,
    );
    assert!(
        det.detect(&merged).is_detected(),
        "bench scene must contain a detection"
    );
    c.bench_function("detector/detect_merged_2x682", |b| {
        b.iter(|| black_box(det.detect(black_box(&merged))))
    });

    let mut out = Scan::new_boxed();
    c.bench_function("laser/simulate_merged_2x682", |b| {
        b.iter(|| {
            rig.simulate(
                &room.scene,
                &room.pose,
                Motion::default(),
                &mut rng,
                0.0,
                &mut out,
            );
            black_box(out.beam_count)
        })
    });
}

criterion_group!(detector, benches);
criterion_main!(detector);
