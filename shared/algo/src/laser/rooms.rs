//! Seeded random test scenes: a rectangular room, a robot, the landmark at a chosen range and
//! bearing (optionally against a wall), distractor cylinders of other diameters and boxes. The
//! line of sight from the robot's centre to the landmark is kept clear, so that the landmark is
//! visible (ground truth for detection-rate measurements).

use super::scene::{BoxObstacle, Cylinder, Scene, Wall};
use crate::geometry::{Pose, World};
use rand::Rng;
use std::f64::consts::PI;

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct RoomSpec {
    /// Landmark diameter, metres.
    pub landmark_diameter_m: f64,
    /// Whether the scene has the landmark at all (false: false-positive scenes).
    pub with_landmark: bool,
    /// Range of the landmark's centre from the robot's centre, metres (uniform).
    pub landmark_range_m: (f64, f64),
    /// Probability that the landmark stands against a wall (0–0.1 m from it).
    pub against_wall_probability: f64,
    /// Number of distractor cylinders (uniform in the inclusive range).
    pub distractors: (usize, usize),
    /// Diameters the distractors draw from, metres.
    pub distractor_diameters_m: Vec<f64>,
    /// Number of boxes (uniform in the inclusive range).
    pub boxes: (usize, usize),
    /// Free margin between the robot/landmark and the walls, metres (uniform).
    pub wall_margin_m: (f64, f64),
}

impl Default for RoomSpec {
    /// A 0.2 m landmark at 0.5–4.5 m, 0–6 distractors of 0.08/0.1/0.35/0.45/0.6 m, 0–4 boxes, a
    /// quarter of the landmarks against a wall.
    fn default() -> Self {
        Self {
            landmark_diameter_m: 0.2,
            with_landmark: true,
            landmark_range_m: (0.5, 4.5),
            against_wall_probability: 0.25,
            distractors: (0, 6),
            distractor_diameters_m: vec![0.08, 0.1, 0.35, 0.45, 0.6],
            boxes: (0, 4),
            wall_margin_m: (0.5, 3.0),
        }
    }
}

/// A generated scene and the robot's pose in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Room {
    /// The scene (walls, landmark, clutter).
    pub scene: Scene,
    /// The robot's pose (realistic space).
    pub pose: Pose,
    /// Whether the landmark was placed against a wall.
    pub against_wall: bool,
}

/// Distance from `p` to the segment `a–b`.
fn seg_dist(p: World, a: World, b: World) -> f64 {
    let (ex, ey) = (b.x_m - a.x_m, b.y_m - a.y_m);
    let l2 = ex * ex + ey * ey;
    let s = if l2 > 0.0 {
        (((p.x_m - a.x_m) * ex + (p.y_m - a.y_m) * ey) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.x_m - a.x_m - s * ex).hypot(p.y_m - a.y_m - s * ey)
}

/// Generates one random room.
pub fn random_room<R: Rng + ?Sized>(spec: &RoomSpec, rng: &mut R) -> Room {
    let theta = rng.random_range(-PI..PI);
    let pose = Pose::new(0.0, 0.0, theta);
    let robot = pose.position();
    let rl = 0.5 * spec.landmark_diameter_m;
    let rho = rng.random_range(spec.landmark_range_m.0..=spec.landmark_range_m.1);
    let bearing = rng.random_range(-PI..PI);
    let lc = World::new(rho * (theta + bearing).cos(), rho * (theta + bearing).sin());
    // The room: an axis-aligned rectangle around robot and landmark.
    let mut m = || rng.random_range(spec.wall_margin_m.0..=spec.wall_margin_m.1);
    let mut x0 = robot.x_m.min(lc.x_m) - m();
    let mut x1 = robot.x_m.max(lc.x_m) + m();
    let mut y0 = robot.y_m.min(lc.y_m) - m();
    let mut y1 = robot.y_m.max(lc.y_m) + m();
    let mut against_wall = false;
    if spec.with_landmark && rng.random_bool(spec.against_wall_probability) {
        // Move the wall nearest the landmark (among those not between it and the robot) to
        // 0–0.1 m behind its surface, if that keeps 0.4 m from the robot.
        let gap = rl + rng.random_range(0.0..0.1);
        let side = rng.random_range(0..4);
        let ok = |w: f64, r: f64| (w - r).abs() > 0.4;
        match side {
            0 if lc.x_m <= robot.x_m && ok(lc.x_m - gap, robot.x_m) => {
                x0 = lc.x_m - gap;
                against_wall = true;
            }
            1 if lc.x_m >= robot.x_m && ok(lc.x_m + gap, robot.x_m) => {
                x1 = lc.x_m + gap;
                against_wall = true;
            }
            2 if lc.y_m <= robot.y_m && ok(lc.y_m - gap, robot.y_m) => {
                y0 = lc.y_m - gap;
                against_wall = true;
            }
            3 if lc.y_m >= robot.y_m && ok(lc.y_m + gap, robot.y_m) => {
                y1 = lc.y_m + gap;
                against_wall = true;
            }
            _ => {}
        }
    }
    let corners = [
        World::new(x0, y0),
        World::new(x1, y0),
        World::new(x1, y1),
        World::new(x0, y1),
    ];
    let mut scene = Scene {
        landmark: spec.with_landmark.then_some(Cylinder {
            centre: lc,
            diameter_m: spec.landmark_diameter_m,
        }),
        walls: (0..4)
            .map(|i| Wall {
                a: corners[i],
                b: corners[(i + 1) % 4],
            })
            .collect(),
        ..Scene::default()
    };
    // Clutter: rejection sampling of free positions that keep the line of sight clear.
    let free = |scene: &Scene, p: World, radius: f64| {
        p.x_m - radius > x0 + 0.05
            && p.x_m + radius < x1 - 0.05
            && p.y_m - radius > y0 + 0.05
            && p.y_m + radius < y1 - 0.05
            && (p.x_m - robot.x_m).hypot(p.y_m - robot.y_m) > radius + 0.45
            && !scene.contains(p, radius + 0.1)
            && (!spec.with_landmark || seg_dist(p, robot, lc) > radius + rl + 0.1)
    };
    let nd = rng.random_range(spec.distractors.0..=spec.distractors.1);
    for _ in 0..nd {
        if spec.distractor_diameters_m.is_empty() {
            break;
        }
        let d = spec.distractor_diameters_m[rng.random_range(0..spec.distractor_diameters_m.len())];
        for _ in 0..50 {
            let p = World::new(rng.random_range(x0..x1), rng.random_range(y0..y1));
            if free(&scene, p, 0.5 * d) {
                scene.cylinders.push(Cylinder {
                    centre: p,
                    diameter_m: d,
                });
                break;
            }
        }
    }
    let nb = rng.random_range(spec.boxes.0..=spec.boxes.1);
    for _ in 0..nb {
        let hl: f64 = rng.random_range(0.1..0.5);
        let hw = rng.random_range(0.1..0.5);
        for _ in 0..50 {
            let p = World::new(rng.random_range(x0..x1), rng.random_range(y0..y1));
            if free(&scene, p, hl.hypot(hw)) {
                scene.boxes.push(BoxObstacle {
                    centre: p,
                    half_length_m: hl,
                    half_width_m: hw,
                    yaw_rad: rng.random_range(-PI..PI),
                });
                break;
            }
        }
    }
    Room {
        scene,
        pose,
        against_wall,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn rooms_are_deterministic_and_keep_the_sight_line_clear() {
        let spec = RoomSpec::default();
        let a = random_room(&spec, &mut ChaCha8Rng::seed_from_u64(5));
        let b = random_room(&spec, &mut ChaCha8Rng::seed_from_u64(5));
        assert_eq!(a, b);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..200 {
            let r = random_room(&spec, &mut rng);
            let l = r.scene.landmark.unwrap();
            let rho = l.centre.x_m.hypot(l.centre.y_m);
            assert!((0.5..=4.5).contains(&rho));
            // The ray from the robot's centre to the landmark's centre hits the landmark first.
            let a = l.centre.y_m.atan2(l.centre.x_m);
            let h = r.scene.cast(r.pose.position(), a).unwrap();
            assert_eq!(h.kind, crate::laser::HitKind::Landmark);
            assert!((h.distance_m - (rho - 0.1)).abs() < 1e-9);
        }
    }
}
