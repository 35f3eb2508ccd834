//! Conversions between samples (REP-103) and `lodestar_algo::geometry` (the paper's frames).
//!
//! Every conversion here goes through `lodestar_algo::geometry::frames`, the one boundary
//! between the paper's frames and REP-103; nothing is re-derived. Summary:
//!
//! | on the wire (REP-103)                          | algorithm library (paper)            |
//! |------------------------------------------------|--------------------------------------|
//! | [`Pose2`] (start frame)                        | [`Pose`] (realistic space, θ)        |
//! | body-frame point `(x_m, y_m)`                  | [`Reduced`] `(x, y)`                 |
//! | start-frame point `(x_m, y_m)`                 | [`World`]                            |
//! | bearing, counter-clockwise from forward        | ϕ, clockwise from the heading        |
//! | yaw, 0 = start heading                         | θ, π/2 = start heading               |
//!
//! Velocities need no conversion: v is forward and ω counter-clockwise in both. Angle
//! *differences* (Δθ, heading errors) are the same in both (both counter-clockwise); bearing
//! differences change sign and go through [`bearing_from_phi`].

use crate::command::VelocityCommand;
use crate::enums::SensorStatus;
use crate::heading::HeadingEstimate;
use crate::landmark::LandmarkObservation;
use crate::mission::{MissionCommand, MissionStatus};
use crate::odometry::{GroundTruth, Odometry};
use crate::plan::{Plan, PrimitiveRef};
use crate::pose::Pose2;
use crate::scan::{Beam, SCAN_MAX_BEAMS, SCAN_MAX_SENSORS, Scan, ScanFull};
use lodestar_algo::geometry::frames::{self, Rep103Point, Rep103Pose};
use lodestar_algo::geometry::{Polar, Pose, Reduced, World};
use lodestar_algo::laser;

// # Angles and points

/// Paper heading θ (counter-clockwise from +x_W) → REP-103 yaw (0 = start heading).
pub fn yaw_from_theta(theta_rad: f64) -> f64 {
    frames::pose_to_rep103(Pose::new(0.0, 0.0, theta_rad)).yaw_rad
}

/// REP-103 yaw (0 = start heading) → paper heading θ.
pub fn theta_from_yaw(yaw_rad: f64) -> f64 {
    frames::pose_from_rep103(Rep103Pose::new(0.0, 0.0, yaw_rad)).theta_rad
}

/// REP-103 body-frame point → reduced space.
pub fn reduced_from_body(x_m: f64, y_m: f64) -> Reduced {
    Reduced::from_rep103(Rep103Point::new(x_m, y_m))
}

/// Reduced space → REP-103 body-frame point.
pub fn body_from_reduced(r: Reduced) -> Rep103Point {
    r.to_rep103()
}

/// REP-103 start-frame point → realistic space.
pub fn world_from_start(x_m: f64, y_m: f64) -> World {
    World::from_rep103(Rep103Point::new(x_m, y_m))
}

/// Realistic space → REP-103 start-frame point.
pub fn start_from_world(w: World) -> Rep103Point {
    w.to_rep103()
}

/// REP-103 bearing (counter-clockwise from forward) → paper ϕ (clockwise from the heading),
/// in (−π, π].
pub fn phi_from_bearing(bearing_rad: f64) -> f64 {
    let (s, c) = bearing_rad.sin_cos();
    reduced_from_body(c, s).to_polar().phi_rad
}

/// Paper ϕ → REP-103 bearing, in (−π, π].
pub fn bearing_from_phi(phi_rad: f64) -> f64 {
    let b = Polar {
        rho_m: 1.0,
        phi_rad,
    }
    .to_reduced()
    .to_rep103();
    b.y_m.atan2(b.x_m)
}

// # Poses

impl From<Rep103Pose> for Pose2 {
    fn from(p: Rep103Pose) -> Self {
        Pose2::new(p.x_m, p.y_m, p.yaw_rad)
    }
}

impl From<Pose2> for Rep103Pose {
    fn from(p: Pose2) -> Self {
        Rep103Pose::new(p.x_m, p.y_m, p.yaw_rad)
    }
}

impl Pose2 {
    /// From a paper pose (realistic space).
    pub fn from_paper(q: &Pose) -> Self {
        frames::pose_to_rep103(*q).into()
    }

    /// To a paper pose (realistic space).
    pub fn to_paper(&self) -> Pose {
        frames::pose_from_rep103((*self).into())
    }
}

// # Samples

impl Beam {
    /// The beam's end point in the reduced space (meaningless if not `valid`).
    pub fn reduced(&self) -> Reduced {
        let r = f64::from(self.range_m);
        let (s, c) = f64::from(self.bearing_rad).sin_cos();
        reduced_from_body(r * c, r * s)
    }

    /// The beam in the paper's polar form (ρ, ϕ).
    pub fn polar(&self) -> Polar {
        Polar {
            rho_m: f64::from(self.range_m),
            phi_rad: phi_from_bearing(f64::from(self.bearing_rad)),
        }
    }
}

impl Scan {
    /// Appends a beam given in the paper's polar form (ρ, ϕ) (e.g. from the simulator).
    pub fn push_beam_polar(&mut self, p: Polar, valid: bool) -> Result<(), ScanFull> {
        self.push_beam(p.rho_m as f32, bearing_from_phi(p.phi_rad) as f32, valid)
    }
}

/// The algorithm library's merged scan ([`laser::Scan`]) is already REP-103 body frame, polar
/// about the robot's centre, like the sample: these copies move fields, no frame changes.
impl Scan {
    /// Overwrites the beams and per-sensor geometry with `src`'s, in place (unused beams are
    /// zeroed). The header, the sensors' stamps and serials are left alone: stamps are the
    /// caller's clock, set them explicitly. A sensor that did not deliver (`ok == false`) becomes
    /// [`SensorStatus::Missing`].
    pub fn copy_from_algo(&mut self, src: &laser::Scan) {
        let n = src
            .beam_count
            .min(SCAN_MAX_BEAMS)
            .min(src.range_m.len())
            .min(src.bearing_rad.len())
            .min(src.valid.len());
        self.range_m[..n].copy_from_slice(&src.range_m[..n]);
        self.range_m[n..].fill(0.0);
        self.bearing_rad[..n].copy_from_slice(&src.bearing_rad[..n]);
        self.bearing_rad[n..].fill(0.0);
        for (dst, &v) in self.valid.iter_mut().zip(&src.valid[..n]) {
            *dst = u8::from(v);
        }
        self.valid[n..].fill(0);
        self.beam_count = n as u32;

        let k = src.sensors().len().min(SCAN_MAX_SENSORS);
        self.sensor_count = k as u8;
        for (dst, s) in self.sensors.iter_mut().zip(src.sensors()) {
            dst.first_beam = u32::try_from(s.first_beam).unwrap_or(u32::MAX);
            dst.beam_count = u32::try_from(s.beam_count).unwrap_or(u32::MAX);
            dst.mount_x_m = s.mount_x_m as f32;
            dst.mount_y_m = s.mount_y_m as f32;
            dst.mount_yaw_rad = s.mount_yaw_rad as f32;
            dst.angle_increment_rad = s.angle_increment_rad as f32;
            dst.range_min_m = s.range_min_m as f32;
            dst.range_max_m = s.range_max_m as f32;
            dst.upside_down = u8::from(s.upside_down);
            dst.full_circle = u8::from(s.full_circle);
            dst.time_offset_s = s.time_offset_s as f32;
            dst.time_increment_s = s.time_increment_s as f32;
            dst.status = if s.ok {
                SensorStatus::Ok
            } else {
                SensorStatus::Missing
            }
            .into();
        }
    }

    /// Overwrites `out`'s beams and sensors with this sample's, in place (`out.stamp_s` is left
    /// alone). Counts are clamped to what both sides can hold.
    ///
    /// Only the beams in use are written: `0..n` with this sample's, and those of `out`'s
    /// previous count beyond `n` zeroed. The rest of `out`'s buffers is not touched, so a scan
    /// that is only ever filled this way (or fresh from [`laser::Scan::new_boxed`]) stays zero
    /// beyond its count.
    pub fn copy_to_algo(&self, out: &mut laser::Scan) {
        let cap = out
            .range_m
            .len()
            .min(out.bearing_rad.len())
            .min(out.valid.len());
        let n = self.len().min(cap);
        let was = out.beam_count.min(cap);
        out.range_m[..n].copy_from_slice(&self.range_m[..n]);
        out.bearing_rad[..n].copy_from_slice(&self.bearing_rad[..n]);
        for (dst, &v) in out.valid[..n].iter_mut().zip(&self.valid[..n]) {
            *dst = v != 0;
        }
        if was > n {
            out.range_m[n..was].fill(0.0);
            out.bearing_rad[n..was].fill(0.0);
            out.valid[n..was].fill(false);
        }
        out.beam_count = n;

        let k = self.sensors().len().min(out.sensors.len());
        out.sensor_count = k;
        for (dst, s) in out.sensors.iter_mut().zip(self.sensors()) {
            dst.first_beam = s.first_beam as usize;
            dst.beam_count = s.beam_count as usize;
            dst.mount_x_m = f64::from(s.mount_x_m);
            dst.mount_y_m = f64::from(s.mount_y_m);
            dst.mount_yaw_rad = f64::from(s.mount_yaw_rad);
            dst.angle_increment_rad = f64::from(s.angle_increment_rad);
            dst.range_min_m = f64::from(s.range_min_m);
            dst.range_max_m = f64::from(s.range_max_m);
            dst.upside_down = s.upside_down != 0;
            dst.full_circle = s.full_circle != 0;
            dst.time_offset_s = f64::from(s.time_offset_s);
            dst.time_increment_s = f64::from(s.time_increment_s);
            dst.ok = s.status == SensorStatus::Ok as u8;
        }
    }
}

impl LandmarkObservation {
    /// The landmark centre in the reduced space `(x, y)`.
    pub fn reduced(&self) -> Reduced {
        reduced_from_body(self.x_m, self.y_m)
    }

    /// The landmark centre in the paper's polar form (ρ, ϕ).
    pub fn polar(&self) -> Polar {
        self.reduced().to_polar()
    }

    /// Sets `x_m`, `y_m`, `range_m` and `bearing_rad` from a reduced-space position.
    pub fn set_reduced(&mut self, r: Reduced) {
        let b = body_from_reduced(r);
        self.x_m = b.x_m;
        self.y_m = b.y_m;
        self.range_m = b.x_m.hypot(b.y_m);
        self.bearing_rad = b.y_m.atan2(b.x_m);
    }
}

impl HeadingEstimate {
    /// The estimate as the paper's θ̂ (π/2 = start heading).
    pub fn theta_rad(&self) -> f64 {
        theta_from_yaw(self.yaw_rad)
    }

    /// Sets `yaw_rad` from the paper's θ̂ and `delta_yaw_rad` from Δθ (the same in both frames).
    pub fn set_theta(&mut self, theta_rad: f64, delta_theta_rad: f64) {
        self.yaw_rad = yaw_from_theta(theta_rad);
        self.delta_yaw_rad = delta_theta_rad;
    }

    /// The reading the estimate derives from, reduced space (as
    /// [`LandmarkObservation::reduced`] of that observation); `None` unless it is a detection.
    pub fn landmark_reduced(&self) -> Option<Reduced> {
        self.landmark_detected()
            .then(|| reduced_from_body(self.landmark_x_m, self.landmark_y_m))
    }
}

impl PrimitiveRef {
    /// The reference landmark position at the primitive's start, reduced space (x*, y*).
    pub fn reference_reduced(&self) -> Reduced {
        reduced_from_body(self.x_ref_m, self.y_ref_m)
    }

    /// The reference heading θ* at the primitive's start (paper).
    pub fn theta_ref_rad(&self) -> f64 {
        theta_from_yaw(self.yaw_ref_rad)
    }

    /// The reference bearing ϕ* at the primitive's start (paper, clockwise).
    pub fn phi_ref_rad(&self) -> f64 {
        phi_from_bearing(self.bearing_ref_rad)
    }

    /// Sets the reference start values from the paper's (x*, y*), θ* and ϕ*.
    pub fn set_reference(&mut self, landmark: Reduced, theta_rad: f64, phi_rad: f64) {
        let b = body_from_reduced(landmark);
        self.x_ref_m = b.x_m;
        self.y_ref_m = b.y_m;
        self.yaw_ref_rad = yaw_from_theta(theta_rad);
        self.bearing_ref_rad = bearing_from_phi(phi_rad);
    }
}

impl Plan {
    /// The goal as a paper pose.
    pub fn goal_paper(&self) -> Pose {
        self.goal.to_paper()
    }

    /// The landmark in the realistic space.
    pub fn landmark_world(&self) -> World {
        world_from_start(self.landmark_x_m, self.landmark_y_m)
    }

    /// Sets the landmark from its realistic-space position.
    pub fn set_landmark_world(&mut self, w: World) {
        let p = start_from_world(w);
        self.landmark_x_m = p.x_m;
        self.landmark_y_m = p.y_m;
    }
}

impl VelocityCommand {
    /// The landmark tracking error (x − x*, y − y*) in the reduced space.
    pub fn landmark_error(&self) -> Reduced {
        reduced_from_body(self.err_x_m, self.err_y_m)
    }

    /// Sets the tracking errors from the paper's e = (e_x, e_y), e_θ and the bearing error
    /// ϕ − ϕ* (clockwise; stored counter-clockwise).
    pub fn set_errors(&mut self, e: Reduced, e_theta_rad: f64, e_phi_rad: f64) {
        let b = body_from_reduced(e);
        self.err_x_m = b.x_m;
        self.err_y_m = b.y_m;
        self.err_yaw_rad = e_theta_rad;
        self.err_bearing_rad = bearing_from_phi(e_phi_rad);
    }
}

impl MissionStatus {
    /// The goal as a paper pose.
    pub fn goal_paper(&self) -> Pose {
        self.goal.to_paper()
    }

    /// The final landmark error in the reduced space.
    pub fn final_landmark_error(&self) -> Reduced {
        reduced_from_body(self.final_err_x_m, self.final_err_y_m)
    }

    /// Sets the final errors like [`VelocityCommand::set_errors`].
    pub fn set_final_errors(&mut self, e: Reduced, e_theta_rad: f64, e_phi_rad: f64) {
        let b = body_from_reduced(e);
        self.final_err_x_m = b.x_m;
        self.final_err_y_m = b.y_m;
        self.final_err_yaw_rad = e_theta_rad;
        self.final_err_bearing_rad = bearing_from_phi(e_phi_rad);
    }
}

impl MissionCommand {
    /// The goal as a paper pose.
    pub fn goal_paper(&self) -> Pose {
        self.goal.to_paper()
    }
}

impl Odometry {
    /// The dead-reckoned pose as a paper pose.
    pub fn pose_paper(&self) -> Pose {
        self.pose.to_paper()
    }
}

impl GroundTruth {
    /// The true pose as a paper pose.
    pub fn pose_paper(&self) -> Pose {
        self.pose.to_paper()
    }

    /// The true landmark in the realistic space.
    pub fn landmark_world(&self) -> World {
        world_from_start(self.landmark_x_m, self.landmark_y_m)
    }

    /// Sets the true pose and landmark from the simulator's paper-frame state.
    pub fn set_paper(&mut self, q: &Pose, landmark: World) {
        self.pose = Pose2::from_paper(q);
        let p = start_from_world(landmark);
        self.landmark_x_m = p.x_m;
        self.landmark_y_m = p.y_m;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Sample;
    use lodestar_algo::geometry::{world_to_reduced, wrap_angle};
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    const EPS: f64 = 1e-12;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= EPS * (1.0 + a.abs().max(b.abs()))
    }

    fn close_angle(a: f64, b: f64) -> bool {
        wrap_angle(a - b).abs() <= EPS
    }

    #[test]
    fn fixed_points_of_the_conventions() {
        // The start heading is θ = π/2 in the paper and yaw 0 on the wire.
        assert_eq!(yaw_from_theta(FRAC_PI_2), 0.0);
        assert_eq!(theta_from_yaw(0.0), FRAC_PI_2);
        // A landmark straight ahead is bearing 0 and ϕ 0; to the left, bearing +π/2, ϕ −π/2.
        assert_eq!(phi_from_bearing(0.0), 0.0);
        assert!(close(phi_from_bearing(FRAC_PI_2), -FRAC_PI_2));
        assert!(close(bearing_from_phi(FRAC_PI_2), -FRAC_PI_2));
        // A landmark 2 m ahead and 1 m to the left of the robot.
        let mut o = LandmarkObservation::ZEROED;
        o.x_m = 2.0;
        o.y_m = 1.0;
        let r = o.reduced();
        assert_eq!((r.x_m, r.y_m), (-1.0, 2.0));
        assert!(o.polar().phi_rad < 0.0);
        // The start pose.
        assert_eq!(Pose2::ZEROED.to_paper(), Pose::START);
    }

    #[test]
    fn the_sample_agrees_with_a_world_reading() {
        // Robot at REP-103 (1, 1) facing left (+90°), landmark at REP-103 (1, 3): 2 m ahead.
        let q = Pose2::new(1.0, 1.0, FRAC_PI_2).to_paper();
        let l = world_from_start(1.0, 3.0);
        let mut o = LandmarkObservation::ZEROED;
        o.set_reduced(world_to_reduced(&q, l));
        assert!(close(o.x_m, 2.0) && o.y_m.abs() < EPS);
        assert!(close(o.range_m, 2.0) && o.bearing_rad.abs() < EPS);
    }

    #[test]
    fn samples_round_trip_their_paper_views() {
        let mut p = PrimitiveRef::ZEROED;
        p.set_reference(Reduced::new(0.3, 2.0), 2.0, -0.4);
        assert!(close(p.reference_reduced().x_m, 0.3));
        assert!(close(p.reference_reduced().y_m, 2.0));
        assert!(close(p.theta_ref_rad(), 2.0));
        assert!(close(p.phi_ref_rad(), -0.4));

        let mut h = HeadingEstimate::ZEROED;
        h.set_theta(1.0, 0.1);
        assert!(close(h.theta_rad(), 1.0));
        assert_eq!(h.delta_yaw_rad, 0.1);
        assert_eq!(h.landmark_reduced(), None);
        let mut o = LandmarkObservation::ZEROED;
        o.status = crate::LandmarkStatus::Detected.into();
        o.set_reduced(Reduced::new(0.3, 2.0));
        h.set_landmark(&o);
        assert_eq!(h.landmark_reduced(), Some(o.reduced()));

        let mut plan = Plan::ZEROED;
        plan.set_landmark_world(World::new(-0.5, 2.0));
        assert_eq!(plan.landmark_world(), World::new(-0.5, 2.0));
        assert_eq!((plan.landmark_x_m, plan.landmark_y_m), (2.0, 0.5));
        plan.goal = Pose2::new(3.0, 1.0, 0.5);
        assert!(close(plan.goal_paper().x_m, -1.0) && close(plan.goal_paper().y_m, 3.0));

        let mut c = VelocityCommand::ZEROED;
        c.set_errors(Reduced::new(0.01, -0.02), 0.003, 0.004);
        assert!(close(c.landmark_error().x_m, 0.01) && close(c.landmark_error().y_m, -0.02));
        assert!(close(c.err_bearing_rad, -0.004));
        let mut m = MissionStatus::ZEROED;
        m.set_final_errors(Reduced::new(0.01, -0.02), 0.003, 0.004);
        assert_eq!(m.final_landmark_error(), c.landmark_error());
        assert_eq!(m.final_err_bearing_rad, c.err_bearing_rad);

        let mut g = GroundTruth::ZEROED;
        let q = Pose::new(0.5, 1.5, 2.5);
        g.set_paper(&q, World::new(-0.5, 2.0));
        assert!(close(g.pose_paper().x_m, 0.5) && close(g.pose_paper().theta_rad, 2.5));
        assert_eq!(g.landmark_world(), World::new(-0.5, 2.0));
        let o = Odometry {
            pose: g.pose,
            ..Odometry::ZEROED
        };
        assert_eq!(o.pose_paper(), g.pose_paper());
        let mc = MissionCommand {
            goal: g.pose,
            ..MissionCommand::ZEROED
        };
        assert_eq!(mc.goal_paper(), g.pose_paper());
    }

    #[test]
    fn scan_beams_in_polar_form() {
        let mut s = Box::new(Scan::ZEROED);
        s.push_beam_polar(
            Polar {
                rho_m: 2.0,
                phi_rad: 0.5,
            },
            true,
        )
        .unwrap();
        let b = s.beam(0).unwrap();
        assert!((b.bearing_rad + 0.5).abs() < 1e-6);
        assert!((b.polar().phi_rad - 0.5).abs() < 1e-6);
        let r = b.reduced();
        let expect = Polar {
            rho_m: 2.0,
            phi_rad: 0.5,
        }
        .to_reduced();
        assert!((r.x_m - expect.x_m).abs() < 1e-6 && (r.y_m - expect.y_m).abs() < 1e-6);
    }

    #[test]
    fn scans_copy_to_and_from_the_algorithm_library() {
        assert_eq!(laser::SCAN_CAPACITY, SCAN_MAX_BEAMS);
        assert_eq!(laser::MAX_SENSORS, SCAN_MAX_SENSORS);
        let mut a = laser::Scan::new_boxed();
        a.beam_count = 1500;
        for i in 0..1500 {
            a.range_m[i] = 0.5 + i as f32 * 1e-3;
            a.bearing_rad[i] = -3.0 + i as f32 * 4e-3;
            a.valid[i] = i % 5 != 0;
        }
        a.sensor_count = 2;
        for k in 0..2 {
            a.sensors[k] = laser::SensorMeta {
                first_beam: 750 * k,
                beam_count: 750,
                mount_x_m: 0.125 * (1.0 - 2.0 * k as f64),
                mount_y_m: 0.0,
                mount_yaw_rad: std::f64::consts::PI * k as f64,
                upside_down: k == 1,
                angle_increment_rad: 0.00613592315154256,
                range_min_m: 0.02,
                range_max_m: 5.6,
                full_circle: false,
                ok: k == 0,
                time_offset_s: 0.0043 + 0.0704 * k as f64,
                time_increment_s: 9.765625e-5 * (1.0 - 2.0 * k as f64),
            };
        }
        let mut m = Box::new(Scan::ZEROED);
        m.header.seq = 9;
        m.valid[1800] = 1; // stale data beyond the new count is cleared
        m.copy_from_algo(&a);
        assert_eq!(m.header.seq, 9);
        assert_eq!(m.len(), 1500);
        assert_eq!(m.valid[1800], 0);
        assert_eq!(m.sensors().len(), 2);
        assert_eq!(m.sensors[0].status(), Ok(SensorStatus::Ok));
        assert_eq!(m.sensors[1].status(), Ok(SensorStatus::Missing));
        assert_eq!(m.sensors[1].upside_down, 1);
        assert_eq!(m.sensor_beams(1).count(), 750);
        assert_eq!(m.beams().filter(|b| b.valid).count(), 1200);

        let mut back = laser::Scan::new_boxed();
        back.stamp_s = a.stamp_s;
        m.copy_to_algo(&mut back);
        // Exact for f32 data; the f64 geometry passes through f32.
        assert_eq!(back.range_m, a.range_m);
        assert_eq!(back.bearing_rad, a.bearing_rad);
        assert_eq!(back.valid, a.valid);
        assert_eq!(back.beam_count, a.beam_count);
        for k in 0..2 {
            let (x, y) = (back.sensors[k], a.sensors[k]);
            assert_eq!(
                (x.first_beam, x.beam_count, x.ok),
                (y.first_beam, y.beam_count, y.ok)
            );
            assert_eq!(
                (x.upside_down, x.full_circle),
                (y.upside_down, y.full_circle)
            );
            assert!((x.mount_yaw_rad - y.mount_yaw_rad).abs() < 1e-6);
            assert!((x.angle_increment_rad - y.angle_increment_rad).abs() < 1e-9);
            assert!((x.range_max_m - y.range_max_m).abs() < 1e-6);
            assert!((x.time_offset_s - y.time_offset_s).abs() < 1e-8);
            assert!((x.time_increment_s - y.time_increment_s).abs() < 1e-10);
        }

        // A corrupt count on the wire is clamped, never a panic.
        m.beam_count = u32::MAX;
        m.sensor_count = 200;
        m.copy_to_algo(&mut back);
        assert_eq!(back.beam_count, SCAN_MAX_BEAMS);
        assert_eq!(back.sensor_count, SCAN_MAX_SENSORS);
    }

    #[test]
    fn copy_to_algo_clears_the_beams_no_longer_in_use() {
        // A long scan, then a shorter one into the same buffer: the result is the shorter one's
        // copy into a fresh buffer, field for field (the stale tail is zeroed).
        let mut long = Box::new(Scan::ZEROED);
        for i in 0..1500 {
            long.push_beam(1.0 + i as f32 * 1e-3, -3.0 + i as f32 * 4e-3, i % 3 != 0)
                .unwrap();
        }
        let mut short = Box::new(Scan::ZEROED);
        for i in 0..600 {
            short
                .push_beam(2.0 - i as f32 * 1e-3, 0.5 + i as f32 * 1e-3, i % 7 != 0)
                .unwrap();
        }
        let mut reused = laser::Scan::new_boxed();
        long.copy_to_algo(&mut reused);
        assert_eq!(reused.beam_count, 1500);
        short.copy_to_algo(&mut reused);
        let mut fresh = laser::Scan::new_boxed();
        short.copy_to_algo(&mut fresh);
        assert!(*reused == *fresh);
        // Growing again overwrites what is in use.
        long.copy_to_algo(&mut reused);
        let mut fresh = laser::Scan::new_boxed();
        long.copy_to_algo(&mut fresh);
        assert!(*reused == *fresh);
    }

    proptest! {
        #[test]
        fn pose_round_trip(x in -1e3f64..1e3, y in -1e3f64..1e3, yaw in -10.0f64..10.0) {
            let p = Pose2::new(x, y, yaw);
            let back = Pose2::from_paper(&p.to_paper());
            prop_assert_eq!(back.x_m, x);
            prop_assert_eq!(back.y_m, y);
            prop_assert!(close(back.yaw_rad, yaw));
            let q = Pose::new(x, y, yaw);
            let back = Pose2::from_paper(&q).to_paper();
            prop_assert_eq!((back.x_m, back.y_m), (x, y));
            prop_assert!(close(back.theta_rad, yaw));
            prop_assert!(close(theta_from_yaw(yaw_from_theta(yaw)), yaw));
        }

        #[test]
        fn point_round_trip(x in -1e3f64..1e3, y in -1e3f64..1e3) {
            let mut o = LandmarkObservation::ZEROED;
            o.set_reduced(Reduced::new(x, y));
            prop_assert_eq!(o.reduced(), Reduced::new(x, y));
            let back = o.polar();
            let expect = Reduced::new(x, y).to_polar();
            prop_assert!(close(back.rho_m, expect.rho_m) && close(o.range_m, expect.rho_m));
            prop_assert!(close_angle(back.phi_rad, expect.phi_rad));
            prop_assert!(close_angle(o.bearing_rad, bearing_from_phi(expect.phi_rad)));
            let w = start_from_world(world_from_start(x, y));
            prop_assert_eq!((w.x_m, w.y_m), (x, y));
        }

        #[test]
        fn bearing_round_trip(b in -PI..PI, phi in -PI..PI) {
            prop_assert!(close_angle(bearing_from_phi(phi_from_bearing(b)), b));
            prop_assert!(close_angle(phi_from_bearing(bearing_from_phi(phi)), phi));
            // Bearing and ϕ turn opposite ways.
            prop_assert!(close_angle(phi_from_bearing(b), -b));
        }
    }
}
