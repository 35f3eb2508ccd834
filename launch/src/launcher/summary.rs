//! The mission summary: human text, and the one-line JSON result (from the simulator's ground
//! truth, REP-103 start frame: x forward, y left, yaw counter-clockwise).

use lodestar_algo::geometry::wrap_angle;
use lodestar_msgs::{GroundTruth, MissionStatus, Plan, PrimitiveKind};
use lodestar_node::MissionSettings;
use std::fmt::Write;

/// Position tolerance for `reached`, metres.
pub const REACHED_POSITION_M: f64 = 0.05;
/// Heading tolerance for `reached`, degrees.
pub const REACHED_YAW_DEG: f64 = 3.0;

/// Everything the summary is made of.
#[derive(Debug, Clone)]
pub struct Report {
    /// Goal and landmark.
    pub mission: MissionSettings,
    /// The supervisor reported the mission done.
    pub done: bool,
    /// How the run ended, in words.
    pub outcome: String,
    /// The final (or last) mission status.
    pub status: Option<MissionStatus>,
    /// The ground truth at the end.
    pub truth: Option<GroundTruth>,
    /// The plan (the original one).
    pub plan: Option<Plan>,
    /// Every plan executed, the original first, then the corrective ones (replanning, issue 8
    /// §3), each with the ground truth at its start (= the end of the attempt before it).
    pub attempts: Vec<(Plan, Option<GroundTruth>)>,
    /// Lockstep run.
    pub lockstep: bool,
}

impl Report {
    /// Final errors `(position_m, yaw_rad)` against the goal, from the ground truth.
    pub fn errors(&self) -> Option<(f64, f64)> {
        let t = self.truth?;
        let g = self.mission.goal;
        let pos = (t.pose.x_m - g[0]).hypot(t.pose.y_m - g[1]);
        let yaw = wrap_angle(t.pose.yaw_rad - g[2].to_radians());
        Some((pos, yaw))
    }

    /// Reached: mission done and within 5 cm and 3° of the goal.
    pub fn reached(&self) -> bool {
        self.done
            && self.errors().is_some_and(|(p, y)| {
                p <= REACHED_POSITION_M && y.abs() <= REACHED_YAW_DEG.to_radians()
            })
    }

    fn times(&self) -> (f64, f64) {
        let s = self.status;
        (
            s.map_or(f64::NAN, |s| s.executed_time_s),
            s.map_or(f64::NAN, |s| s.optimal_time_s),
        )
    }

    /// The human summary (several lines).
    pub fn human(&self) -> String {
        let mut o = String::new();
        let g = self.mission.goal;
        let l = self.mission.landmark;
        let _ = writeln!(
            o,
            "goal      x {:.3} m, y {:.3} m, yaw {:.1}°   landmark ({:.3}, {:.3}) m   seed {}{}",
            g[0],
            g[1],
            g[2],
            l[0],
            l[1],
            self.mission.seed,
            if self.lockstep { "   lockstep" } else { "" }
        );
        if let Some(p) = &self.plan {
            let _ = writeln!(o, "plan      {}", describe_plan(p));
        }
        if self.attempts.len() > 1 {
            let _ = writeln!(
                o,
                "attempts  {} ({} corrective plan(s))",
                self.attempts.len(),
                self.attempts.len() - 1
            );
            let g = self.mission.goal;
            for (i, (p, truth)) in self.attempts.iter().enumerate().skip(1) {
                let before = match truth {
                    Some(t) => format!(
                        "after {:.2} s at {:.1} mm, {:.2}° (ground truth)",
                        t.sim_time_ns as f64 * 1e-9,
                        (t.pose.x_m - g[0]).hypot(t.pose.y_m - g[1]) * 1e3,
                        wrap_angle(t.pose.yaw_rad - g[2].to_radians()).to_degrees()
                    ),
                    None => "(no ground truth at its start)".into(),
                };
                let _ = writeln!(o, "  replan {i}: {before}: {}", describe_plan(p));
            }
        }
        let (exec, opt) = self.times();
        if exec.is_finite() && opt.is_finite() && opt > 0.0 {
            let _ = writeln!(
                o,
                "time      executed {exec:.2} s vs optimal {opt:.2} s ({:+.1}%)",
                100.0 * (exec / opt - 1.0)
            );
        }
        match self.errors() {
            Some((p, y)) => {
                let _ = writeln!(
                    o,
                    "error     {:.1} mm, {:.2}° (ground truth)   {}",
                    p * 1000.0,
                    y.to_degrees(),
                    if self.reached() {
                        "REACHED"
                    } else {
                        "NOT REACHED"
                    }
                );
            }
            None => {
                let _ = writeln!(o, "error     no ground truth");
            }
        }
        let _ = writeln!(o, "outcome   {}", self.outcome);
        o
    }

    /// The JSON result line.
    pub fn json(&self) -> String {
        let (pos, yaw) = self.errors().unwrap_or((f64::NAN, f64::NAN));
        let (exec, opt) = self.times();
        let num = |v: f64| {
            if v.is_finite() {
                serde_json::json!(v)
            } else {
                serde_json::Value::Null
            }
        };
        serde_json::json!({
            "reached": self.reached(),
            "position_error_m": num(pos),
            "yaw_error_rad": num(yaw),
            "mission_time_s": num(exec),
            "optimal_time_s": num(opt),
            "attempts": self.attempts.len(),
        })
        .to_string()
    }
}

/// A plan's primitives in words.
fn describe_plan(p: &Plan) -> String {
    let parts: Vec<String> = p
        .primitives()
        .iter()
        .map(|q| match q.kind() {
            Ok(PrimitiveKind::Rotate) => format!("rotate {:+.1}°", q.angle_rad.to_degrees()),
            Ok(PrimitiveKind::Translate) => format!("translate {:+.3} m", q.distance_m),
            Err(e) => format!("({e})"),
        })
        .collect();
    if parts.is_empty() {
        "(nothing to do)".into()
    } else {
        parts.join(", ")
    }
}
