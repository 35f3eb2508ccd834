//! Geometry in the paper's frames (paper Section 4, Eq. 1–6).
//!
//! - **Realistic space** (world, W): origin at the robot's start position, +y along the start
//!   heading, +x to the start's right. A robot configuration is a [`Pose`] `(x_R, y_R, θ)` with θ
//!   counter-clockwise from +x_W; the start is `(0, 0, π/2)` ([`Pose::START`]).
//! - **Reduced space** (robot frame): origin at the robot's centre, +y along the current heading,
//!   +x to the robot's right. The landmark there is a [`Reduced`] point `(x, y)`, or [`Polar`]
//!   `(ρ, ϕ)` with `x = ρ sin ϕ`, `y = ρ cos ϕ` (ϕ positive clockwise).
//!
//! REP-103 (x forward, y left, yaw counter-clockwise) is used only at the system's boundary; the
//! conversions are in [`frames`].

pub mod frames;

use std::f64::consts::PI;

/// Wraps an angle to `(-π, π]`.
///
/// Non-finite input is returned unchanged (NaN stays NaN) so that callers can detect it.
pub fn wrap_angle(a: f64) -> f64 {
    if !a.is_finite() {
        return a;
    }
    let mut r = a.rem_euclid(2.0 * PI); // [0, 2π)
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// A robot configuration in the realistic space (paper frame W): position in metres, heading θ in
/// radians counter-clockwise from +x_W.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// x_R, metres (+x_W is the start's right).
    pub x_m: f64,
    /// y_R, metres (+y_W is the start heading).
    pub y_m: f64,
    /// θ, radians, counter-clockwise from +x_W; not wrapped.
    pub theta_rad: f64,
}

impl Pose {
    /// The start configuration `q0 = (0, 0, π/2)`.
    pub const START: Pose = Pose {
        x_m: 0.0,
        y_m: 0.0,
        theta_rad: PI / 2.0,
    };

    /// Creates a pose from its components.
    pub const fn new(x_m: f64, y_m: f64, theta_rad: f64) -> Self {
        Self {
            x_m,
            y_m,
            theta_rad,
        }
    }

    /// The position as a world point.
    pub const fn position(&self) -> World {
        World {
            x_m: self.x_m,
            y_m: self.y_m,
        }
    }
}

/// A point in the realistic space (paper frame W), metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct World {
    /// x_W, metres.
    pub x_m: f64,
    /// y_W, metres.
    pub y_m: f64,
}

impl World {
    /// Creates a world point.
    pub const fn new(x_m: f64, y_m: f64) -> Self {
        Self { x_m, y_m }
    }
}

/// A point in the reduced space (robot frame of the paper: +y heading, +x right), metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reduced {
    /// x, metres, to the robot's right.
    pub x_m: f64,
    /// y, metres, along the robot's heading.
    pub y_m: f64,
}

impl Reduced {
    /// Creates a reduced-space point.
    pub const fn new(x_m: f64, y_m: f64) -> Self {
        Self { x_m, y_m }
    }

    /// Polar form (Eq. 4): `ρ = √(x² + y²)`, `ϕ = atan2(x, y)` (clockwise from the heading).
    pub fn to_polar(&self) -> Polar {
        Polar {
            rho_m: self.x_m.hypot(self.y_m),
            phi_rad: self.x_m.atan2(self.y_m),
        }
    }

    /// Landmark velocity in the reduced space for body velocities `(v, ω)` (Eq. 5):
    /// `ẋ = ω y`, `ẏ = −ω x − v`. Returns `(ẋ, ẏ)` in m/s.
    pub fn rates(&self, v_m_s: f64, omega_rad_s: f64) -> (f64, f64) {
        (omega_rad_s * self.y_m, -omega_rad_s * self.x_m - v_m_s)
    }
}

/// A landmark in polar form in the reduced space (Eq. 4).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Polar {
    /// ρ, metres.
    pub rho_m: f64,
    /// ϕ, radians, positive clockwise from the heading.
    pub phi_rad: f64,
}

impl Polar {
    /// Cartesian form: `x = ρ sin ϕ`, `y = ρ cos ϕ`.
    pub fn to_reduced(&self) -> Reduced {
        Reduced {
            x_m: self.rho_m * self.phi_rad.sin(),
            y_m: self.rho_m * self.phi_rad.cos(),
        }
    }

    /// Polar landmark kinematics (Eq. 6): `ρ̇ = −v cos ϕ`, `ϕ̇ = ω + v sin ϕ / ρ`.
    /// Returns `(ρ̇, ϕ̇)`; at `ρ = 0` the bearing rate is not defined and `ϕ̇ = ω` is returned.
    pub fn rates(&self, v_m_s: f64, omega_rad_s: f64) -> (f64, f64) {
        let rho_dot = -v_m_s * self.phi_rad.cos();
        let phi_dot = if self.rho_m > 0.0 {
            omega_rad_s + v_m_s * self.phi_rad.sin() / self.rho_m
        } else {
            omega_rad_s
        };
        (rho_dot, phi_dot)
    }
}

/// Eq. 3: the landmark `L` (world) as seen from configuration `q` (reduced space).
pub fn world_to_reduced(q: &Pose, landmark: World) -> Reduced {
    let (s, c) = q.theta_rad.sin_cos();
    let dx = landmark.x_m - q.x_m;
    let dy = landmark.y_m - q.y_m;
    Reduced {
        x_m: dx * s - dy * c,
        y_m: dx * c + dy * s,
    }
}

/// The inverse of Eq. 3: a reduced-space point seen from `q`, in world coordinates.
pub fn reduced_to_world(q: &Pose, p: Reduced) -> World {
    let (s, c) = q.theta_rad.sin_cos();
    World {
        x_m: q.x_m + p.x_m * s + p.y_m * c,
        y_m: q.y_m - p.x_m * c + p.y_m * s,
    }
}

/// The robot's position from the landmark's world position, its reading and the heading
/// (PAPER_NOTES "Observability"): `R = L − x·(sin θ, −cos θ) − y·(cos θ, sin θ)`.
pub fn robot_position(landmark: World, reading: Reduced, theta_rad: f64) -> World {
    let (s, c) = theta_rad.sin_cos();
    World {
        x_m: landmark.x_m - reading.x_m * s - reading.y_m * c,
        y_m: landmark.y_m + reading.x_m * c - reading.y_m * s,
    }
}

/// `sin(u)/u`, accurate near zero.
fn sinc(u: f64) -> f64 {
    if u.abs() < 1e-4 {
        let u2 = u * u;
        1.0 - u2 / 6.0 + u2 * u2 / 120.0
    } else {
        u.sin() / u
    }
}

/// Exact integration of the DDR kinematics (Eq. 1) over `dt` seconds of constant `(v, ω)`:
/// an arc of circle (a straight line when `ω = 0`, a rotation in place when `v = 0`).
pub fn integrate(q: &Pose, v_m_s: f64, omega_rad_s: f64, dt_s: f64) -> Pose {
    let dtheta = omega_rad_s * dt_s;
    let chord = v_m_s * dt_s * sinc(0.5 * dtheta);
    let mid = q.theta_rad + 0.5 * dtheta;
    Pose {
        x_m: q.x_m + chord * mid.cos(),
        y_m: q.y_m + chord * mid.sin(),
        theta_rad: q.theta_rad + dtheta,
    }
}

/// Body velocities from wheel ground speeds: `v = (v_r + v_l)/2`, `ω = (v_r − v_l)/(2b)`.
pub fn body_from_wheels(v_left_m_s: f64, v_right_m_s: f64, half_axle_m: f64) -> (f64, f64) {
    (
        0.5 * (v_right_m_s + v_left_m_s),
        (v_right_m_s - v_left_m_s) / (2.0 * half_axle_m),
    )
}

/// Wheel ground speeds `(v_l, v_r)` from body velocities: `v_l = v − bω`, `v_r = v + bω`.
pub fn wheels_from_body(v_m_s: f64, omega_rad_s: f64, half_axle_m: f64) -> (f64, f64) {
    (
        v_m_s - half_axle_m * omega_rad_s,
        v_m_s + half_axle_m * omega_rad_s,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn start_reading_is_the_landmark_world_position() {
        let l = World::new(1.5, -2.0);
        let r = world_to_reduced(&Pose::START, l);
        assert!(close(r.x_m, 1.5, 1e-15) && close(r.y_m, -2.0, 1e-15));
    }

    #[test]
    fn landmark_ahead_and_to_the_right() {
        // Robot at origin facing +x_W (θ = 0): a landmark at world (0, -1) is to its right.
        let r = world_to_reduced(&Pose::new(0.0, 0.0, 0.0), World::new(0.0, -1.0));
        assert!(close(r.x_m, 1.0, 1e-15) && close(r.y_m, 0.0, 1e-15));
        let p = r.to_polar();
        assert!(close(p.phi_rad, PI / 2.0, 1e-15), "ϕ is clockwise-positive");
    }

    #[test]
    fn wrap_examples() {
        assert_eq!(wrap_angle(PI), PI);
        assert!(close(wrap_angle(-PI), PI, 1e-15));
        assert!(close(wrap_angle(3.0 * PI), PI, 1e-15));
        assert!(close(wrap_angle(5.0), 5.0 - 2.0 * PI, 1e-15));
        assert!(wrap_angle(f64::NAN).is_nan());
    }

    #[test]
    fn integrate_quarter_circle() {
        // v = 1, ω = 1 for π/2 s from (0,0,0): ends at (1, 1, π/2).
        let q = integrate(&Pose::new(0.0, 0.0, 0.0), 1.0, 1.0, PI / 2.0);
        assert!(close(q.x_m, 1.0, 1e-14) && close(q.y_m, 1.0, 1e-14));
        assert!(close(q.theta_rad, PI / 2.0, 1e-15));
    }

    proptest! {
        #[test]
        fn wrap_is_in_range_and_congruent(a in -1e3f64..1e3) {
            let w = wrap_angle(a);
            prop_assert!(w > -PI && w <= PI);
            let k = ((a - w) / (2.0 * PI)).round();
            prop_assert!((a - w - k * 2.0 * PI).abs() < 1e-9);
        }

        #[test]
        fn reduced_world_round_trip(x in -10.0f64..10.0, y in -10.0f64..10.0, th in -7.0f64..7.0,
                                    lx in -10.0f64..10.0, ly in -10.0f64..10.0) {
            let q = Pose::new(x, y, th);
            let l = World::new(lx, ly);
            let r = world_to_reduced(&q, l);
            let back = reduced_to_world(&q, r);
            prop_assert!(close(back.x_m, lx, 1e-12) && close(back.y_m, ly, 1e-12));
            let pos = robot_position(l, r, th);
            prop_assert!(close(pos.x_m, x, 1e-12) && close(pos.y_m, y, 1e-12));
            // Transversal reflection gives the same reading (Appendix C, Lemma 2).
            let refl = Pose::new(2.0 * lx - x, 2.0 * ly - y, th + PI);
            let r2 = world_to_reduced(&refl, l);
            prop_assert!(close(r.x_m, r2.x_m, 1e-12) && close(r.y_m, r2.y_m, 1e-12));
        }

        #[test]
        fn polar_round_trip(x in -10.0f64..10.0, y in -10.0f64..10.0) {
            let p = Reduced::new(x, y).to_polar().to_reduced();
            prop_assert!(close(p.x_m, x, 1e-12) && close(p.y_m, y, 1e-12));
        }

        #[test]
        fn eq5_matches_finite_difference_of_eq3(x in -5.0f64..5.0, y in -5.0f64..5.0, th in -4.0f64..4.0,
                                               v in -1.0f64..1.0, w in -2.0f64..2.0) {
            let l = World::new(1.0, 2.0);
            let q = Pose::new(x, y, th);
            let h = 1e-6;
            let a = world_to_reduced(&integrate(&q, v, w, -h), l);
            let b = world_to_reduced(&integrate(&q, v, w, h), l);
            let r = world_to_reduced(&q, l);
            let (xd, yd) = r.rates(v, w);
            prop_assert!(((b.x_m - a.x_m) / (2.0 * h) - xd).abs() < 1e-5);
            prop_assert!(((b.y_m - a.y_m) / (2.0 * h) - yd).abs() < 1e-5);
            let pa = a.to_polar();
            let pb = b.to_polar();
            let pr = r.to_polar();
            if pr.rho_m > 0.1 {
                let (rd, fd) = pr.rates(v, w);
                prop_assert!(((pb.rho_m - pa.rho_m) / (2.0 * h) - rd).abs() < 1e-4);
                prop_assert!((wrap_angle(pb.phi_rad - pa.phi_rad) / (2.0 * h) - fd).abs() < 1e-3);
            }
        }

        #[test]
        fn integrate_composes(v in -1.0f64..1.0, w in -3.0f64..3.0, t1 in 0.0f64..2.0, t2 in 0.0f64..2.0) {
            let q0 = Pose::new(0.3, -0.2, 0.7);
            let a = integrate(&integrate(&q0, v, w, t1), v, w, t2);
            let b = integrate(&q0, v, w, t1 + t2);
            prop_assert!(close(a.x_m, b.x_m, 1e-12) && close(a.y_m, b.y_m, 1e-12));
            prop_assert!(close(a.theta_rad, b.theta_rad, 1e-12));
        }

        #[test]
        fn wheels_body_round_trip(v in -2.0f64..2.0, w in -5.0f64..5.0, b in 0.05f64..1.0) {
            let (l, r) = wheels_from_body(v, w, b);
            let (v2, w2) = body_from_wheels(l, r, b);
            prop_assert!(close(v, v2, 1e-12) && close(w, w2, 1e-12));
        }
    }
}
