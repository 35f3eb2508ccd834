//! Detector on hand-made scenes with known answers, through the simulated two-URG rig of the
//! P3-DX profile (datasheet noise, 1 % dropouts): the merge seam at the sides, the wrap behind
//! the robot, a landmark against a wall, and the things it must reject (walls, box corners,
//! cylinders of other diameters), plus garbage scans.

use lodestar_algo::detector::{Detector, DetectorConfig};
use lodestar_algo::geometry::frames::Rep103Point;
use lodestar_algo::geometry::{Pose, Reduced, World, reduced_to_world};
use lodestar_algo::laser::{
    BoxObstacle, Cylinder, LaserRig, Scan, Scene, UrgConfig, Wall, urg::Motion,
};
use lodestar_algo::profile::RobotProfile;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

const D: f64 = 0.2;

struct Bench {
    rig: LaserRig,
    det: Detector,
    scan: Box<Scan>,
    rng: ChaCha8Rng,
}

impl Bench {
    fn new(seed: u64) -> Self {
        let p = RobotProfile::p3dx();
        Self {
            rig: LaserRig::new(&p.lasers, UrgConfig::default()).unwrap(),
            det: Detector::new(DetectorConfig::new(D)).unwrap(),
            scan: Scan::new_boxed(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Detection in `scene` seen from `pose`: the centre (reduced space), if any.
    fn detect(&mut self, scene: &Scene, pose: &Pose) -> Option<Reduced> {
        self.rig.simulate(
            scene,
            pose,
            Motion::default(),
            &mut self.rng,
            0.0,
            &mut self.scan,
        );
        self.det.detect(&self.scan).centre()
    }
}

/// A point at REP-103 body polar `(range, bearing)` from a robot at `pose`, in the world.
fn at(pose: &Pose, range: f64, bearing: f64) -> World {
    let p = Rep103Point::new(range * bearing.cos(), range * bearing.sin());
    reduced_to_world(pose, Reduced::from_rep103(p))
}

fn err(a: Reduced, b: Reduced) -> f64 {
    (a.x_m - b.x_m).hypot(a.y_m - b.y_m)
}

fn landmark(c: World) -> Option<Cylinder> {
    Some(Cylinder {
        centre: c,
        diameter_m: D,
    })
}

/// The sides are where the two sensors' fields of view overlap (±60°…±120°): every bearing
/// there, and behind the robot (the rear sensor's middle, the ±π wrap), gives one detection at
/// the right place — not two, not none.
#[test]
fn seam_sectors_and_the_back_are_seen_once_and_right() {
    let mut b = Bench::new(1);
    let pose = Pose::new(0.3, -0.2, 0.8);
    for deg in [
        55, 60, 65, 75, 90, 105, 115, 120, 125, 175, 180, -175, -60, -90, -120,
    ] {
        for range in [0.7, 1.5, 3.0] {
            let scene = Scene {
                landmark: landmark(at(&pose, range, f64::from(deg).to_radians())),
                ..Scene::default()
            };
            let truth = scene.landmark_reduced(&pose).unwrap();
            let c = b
                .detect(&scene, &pose)
                .unwrap_or_else(|| panic!("bearing {deg}°, range {range}: not detected"));
            assert!(
                err(c, truth) < 0.02,
                "bearing {deg}°, range {range}: {:.3}",
                err(c, truth)
            );
            assert_eq!(
                b.det.candidates().len(),
                1,
                "bearing {deg}°, range {range}: duplicates"
            );
        }
    }
}

/// A landmark standing 0–8 cm in front of a wall, seen head-on and obliquely.
#[test]
fn landmark_against_a_wall_is_found() {
    let mut b = Bench::new(2);
    let pose = Pose::START;
    let mut found = 0;
    let mut total = 0;
    for gap in [0.0, 0.03, 0.08] {
        for view_deg in [0.0, 30.0, 50.0, -40.0] {
            for range in [1.0, 2.0, 3.0] {
                // Landmark ahead at `range`; the wall behind it, rotated by the view angle.
                let lc = at(&pose, range, 0.0);
                let nrm = PI / 2.0 + f64::to_radians(view_deg); // wall normal (world), away from robot
                let (nx, ny) = (nrm.cos(), nrm.sin());
                let d = 0.5 * D + gap;
                let (wx, wy) = (lc.x_m + d * nx, lc.y_m + d * ny);
                let scene = Scene {
                    landmark: landmark(lc),
                    walls: vec![Wall {
                        a: World::new(wx - 3.0 * ny, wy + 3.0 * nx),
                        b: World::new(wx + 3.0 * ny, wy - 3.0 * nx),
                    }],
                    ..Scene::default()
                };
                let truth = scene.landmark_reduced(&pose).unwrap();
                total += 1;
                if let Some(c) = b.detect(&scene, &pose) {
                    assert!(
                        err(c, truth) < 0.03,
                        "gap {gap} view {view_deg} range {range}"
                    );
                    found += 1;
                }
            }
        }
    }
    println!("against a wall: {found}/{total}");
    assert!(found * 10 >= total * 9, "against a wall: {found}/{total}");
}

/// Walls, box corners and faces, and cylinders of other diameters, in many poses: at most one
/// false detection in 300 scans.
#[test]
fn walls_boxes_and_other_diameters_are_rejected() {
    let mut b = Bench::new(3);
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    let pose = Pose::START;
    let mut false_pos = Vec::new();
    for k in 0..300 {
        let range = rng.random_range(0.6..4.5);
        let bearing = rng.random_range(-PI..PI);
        let c = at(&pose, range, bearing);
        let mut scene = Scene::default();
        match k % 3 {
            0 => {
                let hl: f64 = rng.random_range(0.1..0.5);
                let hw: f64 = rng.random_range(0.1..0.5);
                scene.boxes.push(BoxObstacle {
                    centre: c,
                    half_length_m: hl,
                    half_width_m: hw,
                    yaw_rad: rng.random_range(-PI..PI),
                });
            }
            1 => {
                let dia = [0.06, 0.1, 0.35, 0.45, 0.6][rng.random_range(0..5)];
                scene.cylinders.push(Cylinder {
                    centre: c,
                    diameter_m: dia,
                });
            }
            _ => {
                let a: f64 = rng.random_range(-PI..PI);
                let (dx, dy) = (a.cos(), a.sin());
                scene.walls.push(Wall {
                    a: World::new(c.x_m - 2.0 * dx, c.y_m - 2.0 * dy),
                    b: World::new(c.x_m + 2.0 * dx, c.y_m + 2.0 * dy),
                });
            }
        }
        if scene.contains(pose.position(), 0.35) {
            continue;
        }
        if b.detect(&scene, &pose).is_some() {
            false_pos.push((k, range));
        }
    }
    println!("false positives: {false_pos:?}");
    assert!(false_pos.len() <= 1, "false positives {false_pos:?}");
}

/// 5 % dropouts: still found (gaps inside the arc are bridged), centre still right.
#[test]
fn dropouts_are_bridged() {
    let p = RobotProfile::p3dx();
    let cfg = UrgConfig {
        dropout_probability: 0.05,
        ..UrgConfig::default()
    };
    let mut rig = LaserRig::new(&p.lasers, cfg).unwrap();
    let mut det = Detector::new(DetectorConfig::new(D)).unwrap();
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let pose = Pose::START;
    let mut found = 0;
    for k in 0..40 {
        let range = 0.6 + 0.1 * k as f64;
        let scene = Scene {
            landmark: landmark(at(&pose, range, 0.3 * k as f64)),
            ..Scene::default()
        };
        rig.simulate(&scene, &pose, Motion::default(), &mut rng, 0.0, &mut scan);
        if let Some(c) = det.detect(&scan).centre() {
            assert!(err(c, scene.landmark_reduced(&pose).unwrap()) < 0.03);
            found += 1;
        }
    }
    assert!(found >= 38, "found {found}/40");
}

/// Garbage in a scan (NaN or infinite ranges and bearings flagged valid, negative ranges, a
/// corrupt beam count) must give an answer, never a panic.
#[test]
fn garbage_scans_do_not_panic() {
    let mut det = Detector::new(DetectorConfig::new(D)).unwrap();
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..200 {
        let n = rng.random_range(0..2048);
        scan.beam_count = n;
        scan.sensor_count = rng.random_range(0..3);
        for k in 0..2 {
            scan.sensors[k].first_beam = rng.random_range(0..2100);
            scan.sensors[k].beam_count = rng.random_range(0..2100);
            scan.sensors[k].ok = rng.random_bool(0.8);
            scan.sensors[k].full_circle = rng.random_bool(0.5);
            scan.sensors[k].angle_increment_rad = rng.random_range(-0.01..0.02);
            scan.sensors[k].range_max_m = 5.6;
        }
        for i in 0..n {
            scan.range_m[i] = match rng.random_range(0..6) {
                0 => f32::NAN,
                1 => f32::INFINITY,
                2 => -1.0,
                _ => rng.random_range(0.0..6.0),
            };
            scan.bearing_rad[i] = if rng.random_bool(0.05) {
                f32::NAN
            } else {
                rng.random_range(-4.0..4.0)
            };
            scan.valid[i] = rng.random_bool(0.9);
        }
        let _ = det.detect(&scan);
    }
    scan.beam_count = usize::MAX;
    let _ = det.detect(&scan);
    // Extreme but well-formed geometry (regression: a window size overflowed): a tiny increment,
    // huge and tiny ranges, and the paper's baseline on garbage metadata.
    let r = [1e300, 1e-300, 0.0, 1.0, 1.0];
    scan.fill_uniform(0.0, 1e-300, 0.0, f64::MAX, r.iter().map(|&x| Some(x)))
        .unwrap();
    let _ = det.detect(&scan);
    scan.sensors[0].first_beam = usize::MAX - 1;
    scan.sensors[0].beam_count = usize::MAX;
    let _ = det.detect(&scan);
    let _ = lodestar_algo::detector::GapBaseline::new(D).detect(&scan);
    // Random well-formed uniform sweeps (the `lodestar detect` input) with extreme values.
    for _ in 0..300 {
        let n = rng.random_range(1..2048);
        let inc = 10f64.powf(rng.random_range(-12.0..-0.5))
            * if rng.random_bool(0.2) { -1.0 } else { 1.0 };
        let inc = if inc.abs() * n as f64 > 2.0 * PI {
            inc.signum() * 2.0 * PI / n as f64
        } else {
            inc
        };
        let ranges: Vec<Option<f64>> = (0..n)
            .map(|_| match rng.random_range(0..5) {
                0 => None,
                1 => Some(10f64.powf(rng.random_range(-300.0..300.0))),
                _ => Some(rng.random_range(0.0..6.0)),
            })
            .collect();
        let rmax = if rng.random_bool(0.5) { 5.6 } else { f64::MAX };
        scan.fill_uniform(
            rng.random_range(-10.0..10.0),
            inc,
            0.0,
            rmax,
            ranges.into_iter(),
        )
        .unwrap();
        let mut det =
            Detector::new(DetectorConfig::new(10f64.powf(rng.random_range(-3.0..2.0)))).unwrap();
        let _ = det.detect(&scan);
    }
}
