//! The simulator against closed forms of DDR motion (issue 3 §3), for random constant inputs and
//! start poses: a circle of radius `v/ω` about a fixed centre, a straight line, a rotation in place.
//! The expected poses are written from the geometry, not from `geometry::integrate`.

use lodestar_algo::geometry::{Pose, World};
use lodestar_algo::sim::{SimConfig, Simulator};
use proptest::prelude::*;

fn simulate(start: Pose, v: f64, w: f64, dt: f64, n: usize) -> Vec<Pose> {
    let mut s = Simulator::new(SimConfig::default(), start, World::new(3.0, 1.0)).unwrap();
    (0..n)
        .map(|_| {
            s.step(v, w, dt).unwrap();
            s.pose()
        })
        .collect()
}

proptest! {
    #[test]
    fn circle_about_a_fixed_centre(x in -5.0f64..5.0, y in -5.0f64..5.0, th in -4.0f64..4.0,
                                   v in -1.5f64..1.5, w in prop_oneof![-3.0f64..-0.05, 0.05f64..3.0],
                                   dt in 0.01f64..0.2) {
        // Centre on the robot's left at signed radius R = v/ω: c = p + R(−sin θ, cos θ); the
        // position at t is c + R(sin(θ + ωt), −cos(θ + ωt)).
        let r = v / w;
        let (cx, cy) = (x - r * th.sin(), y + r * th.cos());
        for (k, q) in simulate(Pose::new(x, y, th), v, w, dt, 50).iter().enumerate() {
            let t = (k + 1) as f64 * dt;
            let a = th + w * t;
            prop_assert!((q.x_m - (cx + r * a.sin())).abs() < 1e-9 * (1.0 + r.abs()));
            prop_assert!((q.y_m - (cy - r * a.cos())).abs() < 1e-9 * (1.0 + r.abs()));
            prop_assert!((q.theta_rad - a).abs() < 1e-12);
        }
    }

    #[test]
    fn straight_line(th in -4.0f64..4.0, v in -1.5f64..1.5, dt in 0.01f64..0.2) {
        for (k, q) in simulate(Pose::new(1.0, -1.0, th), v, 0.0, dt, 50).iter().enumerate() {
            let s = v * (k + 1) as f64 * dt;
            prop_assert!((q.x_m - (1.0 + s * th.cos())).abs() < 1e-12);
            prop_assert!((q.y_m - (-1.0 + s * th.sin())).abs() < 1e-12);
            prop_assert_eq!(q.theta_rad, th);
        }
    }

    #[test]
    fn rotation_in_place(th in -4.0f64..4.0, w in -3.0f64..3.0, dt in 0.01f64..0.2) {
        for (k, q) in simulate(Pose::new(0.5, 2.0, th), 0.0, w, dt, 50).iter().enumerate() {
            prop_assert_eq!((q.x_m, q.y_m), (0.5, 2.0));
            prop_assert!((q.theta_rad - (th + w * (k + 1) as f64 * dt)).abs() < 1e-12);
        }
    }
}
