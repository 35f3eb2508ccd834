//! Detector measured on generated scenes (issue 4 §4): detection rate, false positives and the
//! centre error of the fit against the naive estimate, over random rooms with clutter, simulated
//! by the two-URG rig of the P3-DX profile with the datasheet noise and 1 % dropouts.
//!
//! Fast fixed-seed set (debug, a few seconds): `cargo test -p lodestar-algo --test detector_scenes`.
//! The table for the README: `cargo test -p lodestar-algo --release --test detector_scenes --
//! --ignored --nocapture`.

use lodestar_algo::detector::{Detector, DetectorConfig, GapBaseline};
use lodestar_algo::geometry::{Pose, Reduced};
use lodestar_algo::laser::rooms::{RoomSpec, random_room};
use lodestar_algo::laser::{LaserRig, Scan, UrgConfig, urg::Motion};
use lodestar_algo::profile::RobotProfile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const D: f64 = 0.2;

#[derive(Debug, Default, Clone)]
struct Bin {
    scenes: usize,
    detected: usize,
    wrong: usize,
    fit_se: f64,
    naive_se: f64,
    /// The paper's gap method (baseline): landmark found (centre within R), wrong object.
    gap_detected: usize,
    gap_wrong: usize,
    gap_se: f64,
}

impl Bin {
    fn rate(&self) -> f64 {
        self.detected as f64 / self.scenes.max(1) as f64
    }
    fn fit_rms(&self) -> f64 {
        (self.fit_se / self.detected.max(1) as f64).sqrt()
    }
    fn naive_rms(&self) -> f64 {
        (self.naive_se / self.detected.max(1) as f64).sqrt()
    }
    fn add(&mut self, o: &Bin) {
        self.scenes += o.scenes;
        self.detected += o.detected;
        self.wrong += o.wrong;
        self.fit_se += o.fit_se;
        self.naive_se += o.naive_se;
        self.gap_detected += o.gap_detected;
        self.gap_wrong += o.gap_wrong;
        self.gap_se += o.gap_se;
    }
    fn gap_rate(&self) -> f64 {
        self.gap_detected as f64 / self.scenes.max(1) as f64
    }
    fn gap_rms(&self) -> f64 {
        (self.gap_se / self.gap_detected.max(1) as f64).sqrt()
    }
}

fn err(a: Reduced, b: Reduced) -> f64 {
    (a.x_m - b.x_m).hypot(a.y_m - b.y_m)
}

/// Range bins 0.5–1.5, 1.5–2.5, 2.5–3.5, 3.5–4.5 m, then free-standing / against a wall.
struct Table {
    by_range: [Bin; 4],
    free: Bin,
    wall: Bin,
    false_pos: usize,
    gap_false_pos: usize,
    empty_scenes: usize,
}

fn measure(seed: u64, scenes: usize, empty: usize) -> Table {
    let profile = RobotProfile::p3dx();
    let mut rig = LaserRig::new(&profile.lasers, UrgConfig::default()).unwrap();
    let mut det = Detector::new(DetectorConfig::new(D)).unwrap();
    let gap = GapBaseline::new(D);
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let spec = RoomSpec::default();
    let mut t = Table {
        by_range: Default::default(),
        free: Bin::default(),
        wall: Bin::default(),
        false_pos: 0,
        gap_false_pos: 0,
        empty_scenes: empty,
    };
    for _ in 0..scenes {
        let room = random_room(&spec, &mut rng);
        rig.simulate(
            &room.scene,
            &room.pose,
            Motion::default(),
            &mut rng,
            0.0,
            &mut scan,
        );
        let truth = room.scene.landmark_reduced(&room.pose).unwrap();
        let rho = truth.x_m.hypot(truth.y_m);
        let mut b = Bin {
            scenes: 1,
            ..Bin::default()
        };
        let obs = det.detect(&scan);
        if let Some(c) = obs.centre() {
            let e = err(c, truth);
            if e < 0.5 * D {
                b.detected = 1;
                b.fit_se = e * e;
                b.naive_se = err(obs.candidate.naive, truth).powi(2);
            } else {
                b.wrong = 1;
            }
        }
        match gap.detect(&scan) {
            Some(c) if err(c, truth) < 0.5 * D => {
                b.gap_detected = 1;
                b.gap_se = err(c, truth).powi(2);
            }
            Some(_) => b.gap_wrong = 1,
            None => {}
        }
        let k = ((rho - 0.5).max(0.0) as usize).min(3);
        t.by_range[k].add(&b);
        if room.against_wall {
            t.wall.add(&b);
        } else {
            t.free.add(&b);
        }
    }
    let spec = RoomSpec {
        with_landmark: false,
        ..RoomSpec::default()
    };
    for _ in 0..empty {
        let room = random_room(&spec, &mut rng);
        rig.simulate(
            &room.scene,
            &room.pose,
            Motion::default(),
            &mut rng,
            0.0,
            &mut scan,
        );
        if det.detect(&scan).is_detected() {
            t.false_pos += 1;
        }
        if gap.detect(&scan).is_some() {
            t.gap_false_pos += 1;
        }
    }
    t
}

fn total(t: &Table) -> Bin {
    let mut all = Bin::default();
    for b in &t.by_range {
        all.add(b);
    }
    all
}

fn print(t: &Table) {
    println!(
        "| scenes | landmark | detected | wrong object | centre RMS (fit) | centre RMS (naive) | paper's gap method: detected / wrong / centre RMS |"
    );
    println!("|---|---|---|---|---|---|---|");
    let names = ["0.5–1.5 m", "1.5–2.5 m", "2.5–3.5 m", "3.5–4.5 m"];
    let row = |name: &str, b: &Bin| {
        println!(
            "| {} | {} | {:.1} % | {} | {:.1} mm | {:.1} mm | {:.1} % / {} / {:.1} mm |",
            b.scenes,
            name,
            100.0 * b.rate(),
            b.wrong,
            1e3 * b.fit_rms(),
            1e3 * b.naive_rms(),
            100.0 * b.gap_rate(),
            b.gap_wrong,
            1e3 * b.gap_rms()
        );
    };
    for (n, b) in names.iter().zip(&t.by_range) {
        row(n, b);
    }
    row("free-standing", &t.free);
    row("against a wall", &t.wall);
    row("all", &total(t));
    println!(
        "false positives in {} scenes without the landmark: {} ({:.2} %); paper's gap method: {} ({:.2} %)",
        t.empty_scenes,
        t.false_pos,
        100.0 * t.false_pos as f64 / t.empty_scenes.max(1) as f64,
        t.gap_false_pos,
        100.0 * t.gap_false_pos as f64 / t.empty_scenes.max(1) as f64
    );
}

#[test]
fn detection_rate_false_positives_and_centre_error_on_random_rooms() {
    let t = measure(2026, 150, 100);
    print(&t);
    let all = total(&t);
    assert!(all.rate() >= 0.95, "detection rate {}", all.rate());
    assert!(all.wrong <= 2, "wrong objects {}", all.wrong);
    assert!(t.false_pos <= 2, "false positives {}", t.false_pos);
    assert!(
        all.fit_rms() < 0.6 * all.naive_rms(),
        "fit {} vs naive {}",
        all.fit_rms(),
        all.naive_rms()
    );
    assert!(all.fit_rms() < 0.015, "fit RMS {}", all.fit_rms());
}

#[test]
#[ignore = "large run: prints the README table (use --release)"]
fn detection_table_large() {
    let t = measure(7, 5000, 2000);
    print(&t);
}

/// A still robot must not matter: the same scene from a pose given in the paper's frame far from
/// the origin gives the same reading (the rig converts mounts through `geometry::frames`).
#[test]
fn detection_is_independent_of_the_robot_pose() {
    let profile = RobotProfile::p3dx();
    let cfg = UrgConfig {
        noise: lodestar_algo::laser::NoiseModel::NONE,
        dropout_probability: 0.0,
        ..UrgConfig::default()
    };
    let mut rig = LaserRig::new(&profile.lasers, cfg).unwrap();
    let mut det = Detector::new(DetectorConfig::new(D)).unwrap();
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for pose in [
        Pose::START,
        Pose::new(10.0, -4.0, 2.5),
        Pose::new(-3.0, 7.0, -1.0),
    ] {
        // Landmark 2 m ahead-left: reduced (−1, √3).
        let local = Reduced::new(-1.0, 3f64.sqrt());
        let world = lodestar_algo::geometry::reduced_to_world(&pose, local);
        let scene = lodestar_algo::laser::Scene {
            landmark: Some(lodestar_algo::laser::Cylinder {
                centre: world,
                diameter_m: D,
            }),
            ..Default::default()
        };
        rig.simulate(&scene, &pose, Motion::default(), &mut rng, 0.0, &mut scan);
        let c = det.detect(&scan).centre().expect("detected");
        assert!(err(c, local) < 2e-3, "pose {pose:?}: {c:?}");
    }
}
