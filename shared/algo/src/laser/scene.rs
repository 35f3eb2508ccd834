//! The world a laser sees, in the paper's realistic space (metres): cylinders, wall segments and
//! boxes, and exact ray casting with occlusion (the nearest hit wins).

use crate::geometry::{Pose, Reduced, World, world_to_reduced};

/// A vertical cylinder (the landmark, or a distractor such as a pillar or a bin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    /// Centre, realistic space.
    pub centre: World,
    /// Diameter, metres (> 0).
    pub diameter_m: f64,
}

/// A wall: a line segment from `a` to `b` (both faces reflect).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// One end, realistic space.
    pub a: World,
    /// The other end.
    pub b: World,
}

/// A box: an oriented rectangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxObstacle {
    /// Centre, realistic space.
    pub centre: World,
    /// Half of the side along the box's own x axis, metres (> 0).
    pub half_length_m: f64,
    /// Half of the side along the box's own y axis, metres (> 0).
    pub half_width_m: f64,
    /// Orientation of the box's x axis, counter-clockwise from +x_W, radians.
    pub yaw_rad: f64,
}

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HitKind {
    /// The scene's landmark.
    Landmark,
    /// Distractor cylinder `i` of [`Scene::cylinders`].
    Cylinder(usize),
    /// Wall `i` of [`Scene::walls`].
    Wall(usize),
    /// Box `i` of [`Scene::boxes`].
    Box(usize),
}

/// The nearest hit along a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance from the ray's origin, metres.
    pub distance_m: f64,
    /// What was hit.
    pub kind: HitKind,
}

/// A static world of obstacles in the realistic space.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// The landmark, if the scene has one.
    pub landmark: Option<Cylinder>,
    /// Distractor cylinders (other diameters, or the same in ambiguity tests).
    pub cylinders: Vec<Cylinder>,
    /// Wall segments.
    pub walls: Vec<Wall>,
    /// Boxes.
    pub boxes: Vec<BoxObstacle>,
}

/// Nearest `t > eps` with `|o + t·u − c| = r` (`u` unit), if any. A ray starting inside the
/// cylinder hits its inner surface.
fn ray_circle(ox: f64, oy: f64, ux: f64, uy: f64, c: &Cylinder) -> Option<f64> {
    let r = 0.5 * c.diameter_m;
    let (dx, dy) = (ox - c.centre.x_m, oy - c.centre.y_m);
    let b = dx * ux + dy * uy;
    let cc = dx * dx + dy * dy - r * r;
    let disc = b * b - cc;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let t1 = -b - s;
    if t1 > 1e-9 {
        return Some(t1);
    }
    let t2 = -b + s;
    (t2 > 1e-9).then_some(t2)
}

/// Nearest `t > eps` where the ray crosses segment `a–b`.
fn ray_segment(ox: f64, oy: f64, ux: f64, uy: f64, a: World, b: World) -> Option<f64> {
    let (ex, ey) = (b.x_m - a.x_m, b.y_m - a.y_m);
    let den = ux * ey - uy * ex;
    if den.abs() < 1e-15 {
        return None; // parallel (a grazing ray along a wall does not return)
    }
    let (wx, wy) = (a.x_m - ox, a.y_m - oy);
    let t = (wx * ey - wy * ex) / den;
    let s = (wx * uy - wy * ux) / den;
    (t > 1e-9 && (0.0..=1.0).contains(&s)).then_some(t)
}

/// Nearest `t > eps` where the ray enters (or, from inside, leaves) the box (slab method in the
/// box's own frame).
fn ray_box(ox: f64, oy: f64, ux: f64, uy: f64, bx: &BoxObstacle) -> Option<f64> {
    let (s, c) = bx.yaw_rad.sin_cos();
    let (dx, dy) = (ox - bx.centre.x_m, oy - bx.centre.y_m);
    // Into the box frame.
    let (px, py) = (c * dx + s * dy, -s * dx + c * dy);
    let (vx, vy) = (c * ux + s * uy, -s * ux + c * uy);
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    for (p, v, h) in [(px, vx, bx.half_length_m), (py, vy, bx.half_width_m)] {
        if v.abs() < 1e-15 {
            if p.abs() > h {
                return None;
            }
        } else {
            let (a, b) = ((-h - p) / v, (h - p) / v);
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            t0 = t0.max(a);
            t1 = t1.min(b);
        }
    }
    if t0 > t1 {
        return None;
    }
    if t0 > 1e-9 {
        Some(t0)
    } else if t1 > 1e-9 {
        Some(t1)
    } else {
        None
    }
}

impl Scene {
    /// An empty scene.
    pub fn new() -> Self {
        Self::default()
    }

    /// The nearest obstacle along the ray from `origin` in direction `angle_rad` (counter-clockwise
    /// from +x_W), if any. Exact; no allocation.
    pub fn cast(&self, origin: World, angle_rad: f64) -> Option<Hit> {
        let (uy, ux) = angle_rad.sin_cos();
        self.cast_dir(origin, ux, uy)
    }

    /// [`Scene::cast`] with a unit direction vector `(ux, uy)`.
    pub fn cast_dir(&self, origin: World, ux: f64, uy: f64) -> Option<Hit> {
        let (ox, oy) = (origin.x_m, origin.y_m);
        let mut best: Option<Hit> = None;
        let mut consider = |t: Option<f64>, kind: HitKind| {
            if let Some(t) = t
                && best.is_none_or(|b| t < b.distance_m)
            {
                best = Some(Hit {
                    distance_m: t,
                    kind,
                });
            }
        };
        if let Some(l) = &self.landmark {
            consider(ray_circle(ox, oy, ux, uy, l), HitKind::Landmark);
        }
        for (i, c) in self.cylinders.iter().enumerate() {
            consider(ray_circle(ox, oy, ux, uy, c), HitKind::Cylinder(i));
        }
        for (i, w) in self.walls.iter().enumerate() {
            consider(ray_segment(ox, oy, ux, uy, w.a, w.b), HitKind::Wall(i));
        }
        for (i, b) in self.boxes.iter().enumerate() {
            consider(ray_box(ox, oy, ux, uy, b), HitKind::Box(i));
        }
        best
    }

    /// Ground truth: the landmark's centre in the reduced space of a robot at `q` (Eq. 3).
    pub fn landmark_reduced(&self, q: &Pose) -> Option<Reduced> {
        self.landmark.map(|l| world_to_reduced(q, l.centre))
    }

    /// Whether `p` lies inside (or on) any obstacle (used to place robots in random rooms).
    pub fn contains(&self, p: World, clearance_m: f64) -> bool {
        let in_cyl = |c: &Cylinder| {
            (p.x_m - c.centre.x_m).hypot(p.y_m - c.centre.y_m) <= 0.5 * c.diameter_m + clearance_m
        };
        let in_box = |b: &BoxObstacle| {
            let (s, c) = b.yaw_rad.sin_cos();
            let (dx, dy) = (p.x_m - b.centre.x_m, p.y_m - b.centre.y_m);
            let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
            lx.abs() <= b.half_length_m + clearance_m && ly.abs() <= b.half_width_m + clearance_m
        };
        let near_wall = |w: &Wall| {
            let (ex, ey) = (w.b.x_m - w.a.x_m, w.b.y_m - w.a.y_m);
            let l2 = ex * ex + ey * ey;
            let s = if l2 > 0.0 {
                (((p.x_m - w.a.x_m) * ex + (p.y_m - w.a.y_m) * ey) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p.x_m - w.a.x_m - s * ex).hypot(p.y_m - w.a.y_m - s * ey) <= clearance_m
        };
        self.landmark.as_ref().is_some_and(in_cyl)
            || self.cylinders.iter().any(in_cyl)
            || self.boxes.iter().any(in_box)
            || self.walls.iter().any(near_wall)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn circle_hits_front_surface() {
        let s = Scene {
            landmark: Some(Cylinder {
                centre: World::new(0.0, 2.0),
                diameter_m: 0.2,
            }),
            ..Scene::default()
        };
        let h = s.cast(World::new(0.0, 0.0), FRAC_PI_2).unwrap();
        assert!(close(h.distance_m, 1.9));
        assert_eq!(h.kind, HitKind::Landmark);
        // Tangent ray at asin(r/d) from the centre direction just touches; beyond it misses.
        let a = (0.1f64 / 2.0).asin();
        assert!(
            s.cast(World::new(0.0, 0.0), FRAC_PI_2 + a * 0.999)
                .is_some()
        );
        assert!(
            s.cast(World::new(0.0, 0.0), FRAC_PI_2 + a * 1.001)
                .is_none()
        );
        assert!(s.cast(World::new(0.0, 0.0), -FRAC_PI_2).is_none());
    }

    #[test]
    fn nearest_obstacle_occludes() {
        let s = Scene {
            landmark: Some(Cylinder {
                centre: World::new(3.0, 0.0),
                diameter_m: 0.2,
            }),
            walls: vec![Wall {
                a: World::new(5.0, -5.0),
                b: World::new(5.0, 5.0),
            }],
            boxes: vec![BoxObstacle {
                centre: World::new(1.5, 0.0),
                half_length_m: 0.25,
                half_width_m: 0.5,
                yaw_rad: 0.0,
            }],
            ..Scene::default()
        };
        let h = s.cast(World::new(0.0, 0.0), 0.0).unwrap();
        assert!(close(h.distance_m, 1.25));
        assert_eq!(h.kind, HitKind::Box(0));
        // Past the box's side: the wall.
        let h = s.cast(World::new(0.0, 1.0), 0.0).unwrap();
        assert!(close(h.distance_m, 5.0));
        assert_eq!(h.kind, HitKind::Wall(0));
        // A rotated box: 45°, half diagonal √2·0.5 along x.
        let s = Scene {
            boxes: vec![BoxObstacle {
                centre: World::new(2.0, 0.0),
                half_length_m: 0.5,
                half_width_m: 0.5,
                yaw_rad: PI / 4.0,
            }],
            ..Scene::default()
        };
        let h = s.cast(World::new(0.0, 0.0), 0.0).unwrap();
        assert!((h.distance_m - (2.0 - 0.5 * 2f64.sqrt())).abs() < 1e-12);
        assert!(s.contains(World::new(2.0, 0.6), 0.0));
        assert!(!s.contains(World::new(2.0, 0.75), 0.0));
    }

    #[test]
    fn ground_truth_reading_of_the_landmark() {
        let s = Scene {
            landmark: Some(Cylinder {
                centre: World::new(1.0, 2.0),
                diameter_m: 0.2,
            }),
            ..Scene::default()
        };
        let r = s.landmark_reduced(&Pose::START).unwrap();
        assert!(close(r.x_m, 1.0) && close(r.y_m, 2.0));
    }
}
