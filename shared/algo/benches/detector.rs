//! criterion benchmarks of the laser simulation and the landmark detector (issue 4).
//!
//! `cargo bench -p lodestar-algo --bench detector -- --warm-up-time 1 --measurement-time 3`
//!
//! - `detector/detect_1024_uniform`: one 360° scan of 1024 beams (the `lodestar detect --jsonl`
//!   input shape) of a cluttered random room with the landmark, detected.
//! - `detector/detect_merged_2x682`: one merged two-URG scan (1364 beams) of the same room.
//! - `laser/simulate_merged_2x682`: ray casting one merged two-URG sweep of that room.
//! - `tracker/update_1024_tracked`: the landmarks process's per-scan work after the copy from
//!   the sample: [`Tracker::update`] on the 1024-beam scan, tracking the landmark (gated).
//! - `tracker/update_1024_lost`: the same with the track on a spot behind a box, so that every
//!   scan is a loss (the occlusion test over all beams).
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use lodestar_algo::detector::{Detector, DetectorConfig, LossReason, Tracker, TrackerConfig};
use lodestar_algo::geometry::{Pose, Reduced, world_to_reduced};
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

    // The tracker as the landmarks process runs it: still robot, the track on the landmark.
    let cfg = DetectorConfig::new(0.2);
    let truth = world_to_reduced(&room.pose, room.scene.landmark.unwrap().centre);
    let mut tracker = Tracker::new(cfg, TrackerConfig::default()).unwrap();
    tracker.set_prior(truth);
    assert!(tracker.update(&uniform, 0.0, 0.0, 0.1).is_detected());
    c.bench_function("tracker/update_1024_tracked", |b| {
        b.iter(|| {
            tracker.set_prior(truth);
            black_box(tracker.update(black_box(&uniform), 0.0, 0.0, 0.1))
        })
    });
    // A track behind the nearest box (as seen from the robot): occluded in every scan.
    let hidden = room
        .scene
        .boxes
        .iter()
        .map(|bx| world_to_reduced(&room.pose, bx.centre))
        .min_by(|a, b| a.x_m.hypot(a.y_m).total_cmp(&b.x_m.hypot(b.y_m)))
        .map(|p| {
            let k = 1.0 + 0.5 / p.x_m.hypot(p.y_m);
            Reduced::new(k * p.x_m, k * p.y_m)
        })
        .unwrap();
    tracker.set_prior(hidden);
    assert_eq!(
        tracker.update(&uniform, 0.0, 0.0, 0.1).lost,
        Some(LossReason::Occluded),
        "bench track must be occluded"
    );
    c.bench_function("tracker/update_1024_lost", |b| {
        b.iter(|| {
            tracker.set_prior(hidden);
            black_box(tracker.update(black_box(&uniform), 0.0, 0.0, 0.1))
        })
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
