//! Tracker over a simulated drive past clutter (issue 4 §4): a same-diameter distractor next to
//! the landmark, cylinders of other diameters and walls near the path, and a box that hides the
//! landmark for a stretch. Ground truth (visibility, the landmark's reduced position) comes from
//! the scene; the scans from the two-URG rig with noise, dropouts and motion during the sweep.
//!
//! `cargo test -p lodestar-algo --test detector_tracking -- --nocapture` prints the timeline.

use lodestar_algo::detector::{DetectorConfig, LossReason, Tracker, TrackerConfig};
use lodestar_algo::geometry::frames::Rep103Point;
use lodestar_algo::geometry::{Pose, Reduced, World, integrate, reduced_to_world};
use lodestar_algo::laser::{
    BoxObstacle, Cylinder, HitKind, LaserRig, Scan, Scene, UrgConfig, Wall, urg::Motion,
};
use lodestar_algo::profile::RobotProfile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const D: f64 = 0.2;

fn corridor() -> Scene {
    let w = |ax, ay, bx, by| Wall {
        a: World::new(ax, ay),
        b: World::new(bx, by),
    };
    let cyl = |x, y, d| Cylinder {
        centre: World::new(x, y),
        diameter_m: d,
    };
    Scene {
        landmark: Some(cyl(1.2, 3.0, D)),
        cylinders: vec![
            cyl(1.2, 3.6, D), // same diameter, 0.6 m from the landmark
            cyl(-0.6, 1.5, 0.1),
            cyl(-0.8, 3.0, 0.4),
            cyl(1.6, 4.2, 0.35),
            cyl(0.7, 4.6, D), // another same-diameter one, farther
        ],
        walls: vec![
            w(-1.5, -1.0, -1.5, 7.0),
            w(2.2, -1.0, 2.2, 7.0),
            w(-1.5, 7.0, 2.2, 7.0),
        ],
        boxes: vec![BoxObstacle {
            centre: World::new(0.6, 2.4),
            half_length_m: 0.1,
            half_width_m: 0.1,
            yaw_rad: 0.3,
        }],
    }
}

/// Fraction of rays across the landmark's silhouette that reach it, from the best-placed sensor
/// whose field of view (±119.5°) contains the landmark.
fn visible_fraction(scene: &Scene, q: &Pose) -> f64 {
    let profile = RobotProfile::p3dx();
    let l = scene.landmark_reduced(q).unwrap().to_rep103();
    profile
        .lasers
        .iter()
        .filter(|m| {
            let a = (l.y_m - m.y_m).atan2(l.x_m - m.x_m) - m.yaw_rad;
            lodestar_algo::geometry::wrap_angle(a).abs() < 119.5f64.to_radians()
        })
        .map(|m| {
            let at = Reduced::from_rep103(Rep103Point::new(m.x_m, m.y_m));
            visible_from(scene, reduced_to_world(q, at))
        })
        .fold(0.0, f64::max)
}

/// Fraction of rays from `o` across the landmark's silhouette that reach it.
fn visible_from(scene: &Scene, o: World) -> f64 {
    let l = scene.landmark.unwrap();
    let (dx, dy) = (l.centre.x_m - o.x_m, l.centre.y_m - o.y_m);
    let rho = dx.hypot(dy);
    let half = (0.5 * l.diameter_m / rho).asin();
    let a0 = dy.atan2(dx);
    let k = 21;
    let hits = (0..k)
        .filter(|i| {
            let a = a0 + half * 0.95 * (2.0 * *i as f64 / (k - 1) as f64 - 1.0);
            scene
                .cast(o, a)
                .is_some_and(|h| h.kind == HitKind::Landmark)
        })
        .count();
    hits as f64 / k as f64
}

#[test]
fn tracker_keeps_the_landmark_through_clutter_and_reports_occlusion() {
    let scene = corridor();
    let profile = RobotProfile::p3dx();
    let mut rig = LaserRig::new(&profile.lasers, UrgConfig::default()).unwrap();
    let mut tracker = Tracker::new(DetectorConfig::new(D), TrackerConfig::default()).unwrap();
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (v, w, dt) = (0.4, 0.0, 0.1);
    let mut q = Pose::START;
    // The mission knows roughly where the landmark is (5 cm off).
    let truth0 = scene.landmark_reduced(&q).unwrap();
    tracker.set_prior(Reduced::new(truth0.x_m + 0.05, truth0.y_m - 0.03));
    let (mut visible, mut visible_hits, mut hidden, mut hidden_lost_occluded) = (0, 0, 0, 0);
    let mut was_hidden = false;
    let mut reacquired_after = None;
    let mut first_hidden_reported = None;
    for k in 0..125 {
        let motion = Motion {
            v_m_s: v,
            omega_rad_s: w,
        };
        rig.simulate(&scene, &q, motion, &mut rng, k as f64 * dt, &mut scan);
        // The first scan has no motion since the prior.
        let obs = if k == 0 {
            tracker.update(&scan, 0.0, 0.0, 0.0)
        } else {
            tracker.update(&scan, v, w, dt)
        };
        let truth = scene.landmark_reduced(&q).unwrap();
        // Over the sweep (the robot moves during it): seen throughout / hidden throughout.
        let (v0, v1) = (
            visible_fraction(&scene, &q),
            visible_fraction(&scene, &integrate(&q, v, w, dt)),
        );
        let (vis, seen_at_all) = (v0.min(v1), v0.max(v1));
        let rho = truth.x_m.hypot(truth.y_m);
        if let Some(c) = obs.centre() {
            let e = (c.x_m - truth.x_m).hypot(c.y_m - truth.y_m);
            assert!(
                e < 0.05,
                "scan {k}: detection {e:.3} m from the landmark (switched?)"
            );
        }
        println!(
            "{k:3} y_R={:.2} rho={rho:.2} visible={vis:.2} {}",
            q.y_m,
            match obs.lost {
                None => format!("detected ({} beams)", obs.candidate.beams),
                Some(r) => format!("lost: {r}"),
            }
        );
        if vis >= 0.99 && rho < 4.5 {
            visible += 1;
            if obs.is_detected() {
                visible_hits += 1;
                if was_hidden && reacquired_after.is_none() {
                    reacquired_after = Some(k);
                }
            }
        } else if seen_at_all == 0.0 {
            hidden += 1;
            was_hidden = true;
            assert!(!obs.is_detected(), "scan {k}: detected while fully hidden");
            if obs.lost == Some(LossReason::Occluded) {
                hidden_lost_occluded += 1;
            }
            first_hidden_reported.get_or_insert(obs.lost);
        }
        q = integrate(&q, v, w, dt);
    }
    println!(
        "visible {visible_hits}/{visible}, hidden {hidden} (reported occluded {hidden_lost_occluded})"
    );
    assert!(
        hidden >= 3,
        "the box must hide the landmark for a while ({hidden})"
    );
    assert!(
        matches!(first_hidden_reported, Some(Some(_))),
        "loss reported in the first hidden scan"
    );
    assert!(
        hidden_lost_occluded * 10 >= hidden * 8,
        "occlusion reported as such: {hidden_lost_occluded}/{hidden}"
    );
    assert!(
        visible_hits * 100 >= visible * 95,
        "visible scans detected: {visible_hits}/{visible}"
    );
    assert!(
        reacquired_after.is_some(),
        "re-acquired after the occlusion"
    );
}

#[test]
fn out_of_range_prediction_is_reported_as_such() {
    let scene = Scene {
        landmark: Some(Cylinder {
            centre: World::new(0.0, 3.0),
            diameter_m: D,
        }),
        ..Scene::default()
    };
    let profile = RobotProfile::p3dx();
    let mut rig = LaserRig::new(&profile.lasers, UrgConfig::default()).unwrap();
    let mut tracker = Tracker::new(DetectorConfig::new(D), TrackerConfig::default()).unwrap();
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    rig.simulate(
        &scene,
        &Pose::START,
        Motion::default(),
        &mut rng,
        0.0,
        &mut scan,
    );
    assert!(tracker.update(&scan, 0.0, 0.0, 0.1).is_detected());
    // The robot "drives back" 3 m by command while the scan still shows the landmark at 3 m:
    // the prediction (6 m) is beyond the URG's 5.6 m.
    let far = Pose::new(0.0, -3.0, std::f64::consts::FRAC_PI_2);
    let scene_far = Scene {
        walls: vec![Wall {
            a: World::new(-5.0, -5.0),
            b: World::new(5.0, -5.0),
        }],
        ..Scene::default()
    };
    rig.simulate(
        &scene_far,
        &far,
        Motion::default(),
        &mut rng,
        0.1,
        &mut scan,
    );
    let obs = tracker.update(&scan, -3.0, 0.0, 1.0);
    assert_eq!(obs.lost, Some(LossReason::OutOfRange));
    let p = obs.predicted.unwrap();
    assert!((p.y_m - 6.0).abs() < 0.05, "{p:?}");
    // Reduced-space helper used above agrees with the REP-103 view of the same point.
    let r = reduced_to_world(&Pose::START, p);
    assert!((World::from_rep103(Rep103Point::new(6.0, 0.0)).y_m - r.y_m).abs() < 0.05);
}

/// Rotation in place (the other motion primitive): a full turn at 0.8 rad/s with the
/// same-diameter distractor 0.6 m from the landmark. The landmark sweeps through both sensors and
/// both seams; the tracker must follow it (the prediction turns it by −ω·dt) and never switch.
#[test]
fn tracker_follows_the_landmark_through_a_rotation_in_place() {
    let mut scene = corridor();
    scene.boxes.clear(); // nothing hides it: every scan counts
    let profile = RobotProfile::p3dx();
    let mut rig = LaserRig::new(&profile.lasers, UrgConfig::default()).unwrap();
    let mut tracker = Tracker::new(DetectorConfig::new(D), TrackerConfig::default()).unwrap();
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (v, w, dt) = (0.0, 0.8, 0.1);
    let mut q = Pose::new(0.0, 1.5, std::f64::consts::FRAC_PI_2);
    tracker.set_prior(scene.landmark_reduced(&q).unwrap());
    let steps = (2.0 * std::f64::consts::PI / (w * dt)).ceil() as usize;
    let mut hits = 0;
    for k in 0..steps {
        let m = Motion {
            v_m_s: v,
            omega_rad_s: w,
        };
        rig.simulate(&scene, &q, m, &mut rng, k as f64 * dt, &mut scan);
        let obs = if k == 0 {
            tracker.update(&scan, 0.0, 0.0, 0.0)
        } else {
            tracker.update(&scan, v, w, dt)
        };
        let truth = scene.landmark_reduced(&q).unwrap();
        if let Some(c) = obs.centre() {
            // The sweep takes 0.1 s while turning 0.08 rad: allow the skew at 1.9 m.
            let e = (c.x_m - truth.x_m).hypot(c.y_m - truth.y_m);
            assert!(e < 0.2, "scan {k}: {e:.3} m from the landmark (switched?)");
            hits += 1;
        }
        q = integrate(&q, v, w, dt);
    }
    println!("rotation: detected in {hits}/{steps} scans");
    assert!(hits * 100 >= steps * 90, "detected in {hits}/{steps} scans");
}
