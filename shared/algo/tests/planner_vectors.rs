//! The planner against ground truth: the public vectors (`tests/data/planner_vectors_public.json`,
//! copied from the project's shared data, see `tests/data/planner_README.md`), the degenerate and
//! hand-solvable cases of PLANNER.md §6.1, and region coverage.

use lodestar_algo::geometry::frames::Rep103Pose;
use lodestar_algo::geometry::wrap_angle;
use lodestar_algo::planner::{
    Plan, PlanError, PlannerParams, Region, Segment, plan, plan_with_region, region_of,
};
use std::collections::HashSet;
use std::f64::consts::PI;

const VECTORS: &str = include_str!("data/planner_vectors_public.json");

fn params(b: f64) -> PlannerParams {
    PlannerParams::new(b, 1.0).unwrap()
}

/// The plan, run from the start, reaches the goal within 1e-9 (relative to the distance).
fn assert_reaches(segments: &[Segment], goal: Rep103Pose, what: &str) {
    let p = Plan {
        time_s: 0.0,
        segments: segments.to_vec(),
    };
    let q = p.integrate(Rep103Pose::default());
    let tol = 1e-9 * (1.0 + goal.x_m.hypot(goal.y_m));
    assert!(
        (q.x_m - goal.x_m).abs() <= tol
            && (q.y_m - goal.y_m).abs() <= tol
            && wrap_angle(q.yaw_rad - goal.yaw_rad).abs() <= 1e-9,
        "{what}: plan {segments:?} ends at {q:?}, goal {goal:?}"
    );
}

fn assert_time(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= 1e-9 * want.abs() + 1e-15,
        "{what}: time {got}, expected {want} (diff {:e})",
        got - want
    );
}

struct Vector {
    id: u64,
    b: f64,
    goal: Rep103Pose,
    time: f64,
    segments: Vec<Segment>,
    tied_words: Vec<String>,
}

fn vectors() -> Vec<Vector> {
    let v: serde_json::Value = serde_json::from_str(VECTORS).unwrap();
    v["vectors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let g: Vec<f64> = e["goal"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            let segments = e["segments"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| {
                    let value = s["value"].as_f64().unwrap();
                    match s["type"].as_str().unwrap() {
                        "T" => Segment::Turn { angle_rad: value },
                        "G" => Segment::Go { distance_m: value },
                        t => panic!("unknown segment type {t}"),
                    }
                })
                .collect();
            Vector {
                id: e["id"].as_u64().unwrap(),
                b: e["b"].as_f64().unwrap(),
                goal: Rep103Pose::new(g[0], g[1], g[2]),
                time: e["time"].as_f64().unwrap(),
                segments,
                tied_words: e["tied_words"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|w| w.as_str().unwrap().to_owned())
                    .collect(),
            }
        })
        .collect()
}

#[test]
fn every_public_vector() {
    let vs = vectors();
    assert_eq!(vs.len(), 30);
    for v in &vs {
        let what = format!("vector {}", v.id);
        // The reference's own plan reaches the goal under our segment semantics: the frame
        // conventions agree.
        assert_reaches(&v.segments, v.goal, &format!("{what} (reference plan)"));
        let p = plan(v.goal, &params(v.b)).unwrap();
        assert_time(p.time_s, v.time, &what);
        assert_time(Plan::time_of(&p.segments, &params(v.b)), p.time_s, &what);
        assert_reaches(&p.segments, v.goal, &what);
        assert!(p.segments.len() <= Plan::MAX_SEGMENTS, "{what}");
        // Up to rounding-level segments, the plan's structure is one the reference found optimal.
        let word: String = p
            .segments
            .iter()
            .filter(|s| s.amount().abs() > 1e-12)
            .map(Segment::letter)
            .collect();
        assert!(
            v.tied_words.contains(&word),
            "{what}: word {word} not among {:?}",
            v.tied_words
        );
    }
}

#[test]
fn vectors_cover_every_region() {
    let hit: HashSet<Region> = vectors()
        .iter()
        .map(|v| region_of(v.goal, &params(v.b)).unwrap())
        .collect();
    for r in [Region::R0, Region::R1, Region::R2, Region::R3, Region::R4] {
        assert!(hit.contains(&r), "no vector in {r}");
    }
}

#[test]
fn goal_equals_start_is_the_empty_plan() {
    for yaw in [0.0, 2.0 * PI, -4.0 * PI] {
        let p = plan(Rep103Pose::new(0.0, 0.0, yaw), &params(0.7)).unwrap();
        assert!(p.segments.is_empty(), "{p:?}");
        assert!(
            p.time_s == 0.0 && p.time_s.is_sign_positive(),
            "{}",
            p.time_s
        );
        assert_eq!(p.word(), "");
    }
}

#[test]
fn pure_rotation() {
    for (b, yaw) in [(0.5, 1.0), (1.0, -2.5), (2.0, 7.0), (0.3, -7.0)] {
        let p = plan(Rep103Pose::new(0.0, 0.0, yaw), &params(b)).unwrap();
        assert_eq!(p.segments.len(), 1);
        assert_time(p.time_s, b * wrap_angle(yaw).abs(), "rotation");
        assert_reaches(&p.segments, Rep103Pose::new(0.0, 0.0, yaw), "rotation");
    }
    // At ±π the two directions tie; (−π, π] picks +π.
    for yaw in [PI, -PI, 3.0 * PI] {
        let p = plan(Rep103Pose::new(0.0, 0.0, yaw), &params(1.0)).unwrap();
        assert_eq!(
            p.segments,
            vec![Segment::Turn { angle_rad: PI }],
            "yaw {yaw}"
        );
    }
}

#[test]
fn straight_ahead_and_behind() {
    for l in [3.0, -2.0, 1e-9, -1e-12, 500.0] {
        let p = plan(Rep103Pose::new(l, 0.0, 0.0), &params(0.5)).unwrap();
        assert_eq!(p.segments, vec![Segment::Go { distance_m: l }]);
        assert_time(p.time_s, l.abs(), "straight");
    }
}

#[test]
fn reversed_heading() {
    for (b, l) in [(1.0, 2.0), (0.5, -3.0), (2.0, 0.1)] {
        let goal = Rep103Pose::new(l, 0.0, PI);
        let p = plan(goal, &params(b)).unwrap();
        assert_time(p.time_s, l.abs() + b * PI, "reversed heading");
        assert_reaches(&p.segments, goal, "reversed heading");
        assert_eq!(p.segments.len(), 2);
    }
}

#[test]
fn heading_pi_costs_distance_plus_half_turn() {
    for (x, y) in [
        (1.0, 2.0),
        (-3.0, 0.5),
        (0.2, -0.1),
        (-1.0, -1.0),
        (0.0, 0.3),
    ] {
        for yaw in [PI, -PI] {
            let goal = Rep103Pose::new(x, y, yaw);
            let (p, region) = plan_with_region(goal, &params(0.8)).unwrap();
            assert_eq!(region, Region::R1);
            assert_time(p.time_s, x.hypot(y) + 0.8 * PI, "theta = pi");
            assert_reaches(&p.segments, goal, "theta = pi");
        }
    }
}

#[test]
fn sideways_at_least_the_track_width_is_turn_go_turn() {
    for (b, s) in [(1.0, 2.0), (1.0, 3.0), (0.5, -1.5), (2.0, 10.0)] {
        let goal = Rep103Pose::new(0.0, s, 0.0);
        let p = plan(goal, &params(b)).unwrap();
        assert_time(p.time_s, s.abs() + b * PI, "sideways >= 2b");
        assert_reaches(&p.segments, goal, "sideways >= 2b");
    }
}

#[test]
fn sideways_below_the_track_width_takes_four_segments() {
    for (b, s) in [(1.0, 1.9), (1.0, 1.0), (1.0, -0.5), (0.5, 0.1), (2.0, 0.01)] {
        let goal = Rep103Pose::new(0.0, s, 0.0);
        let (p, region) = plan_with_region(goal, &params(b)).unwrap();
        let psi = (1.0 - s.abs() / (2.0 * b)).acos();
        assert_time(p.time_s, 2.0 * b * (psi + psi.sin()), "sideways < 2b");
        assert_reaches(&p.segments, goal, "sideways < 2b");
        assert_eq!(p.segments.len(), 4);
        assert_eq!(region, Region::R4);
        // Strictly faster than turn-go-turn (PLANNER.md §7).
        assert!(p.time_s < s.abs() + b * PI);
    }
}

#[test]
fn tiny_displacements() {
    let b = 1.0;
    // Lateral offsets cost ~ 4·sqrt(b·s), not ~ s.
    for s in [1e-6, 1e-9, 1e-12, 1e-15] {
        let goal = Rep103Pose::new(0.0, s, 0.0);
        let p = plan(goal, &params(b)).unwrap();
        let approx = 4.0 * (b * s).sqrt();
        assert!(
            (p.time_s - approx).abs() <= 1e-3 * approx,
            "s = {s}: {}",
            p.time_s
        );
        assert!(p.segments.iter().all(|g| g.amount().is_finite()));
        assert_reaches(&p.segments, goal, "tiny sideways");
    }
    // A goal 1e-9 from the start with a tiny heading change (PLANNER.md §6.3).
    for goal in [
        Rep103Pose::new(1e-9, 1e-9, 1e-9),
        Rep103Pose::new(-1e-9, 3e-10, -1e-9),
        Rep103Pose::new(1e-12, -1e-17, 1e-12),
    ] {
        let p = plan(goal, &params(b)).unwrap();
        assert!(p.time_s.is_finite());
        assert_reaches(&p.segments, goal, "tiny goal");
        let r = goal.x_m.hypot(goal.y_m);
        assert!(p.time_s + 1e-15 >= r + b * goal.yaw_rad.abs());
    }
}

#[test]
fn worked_examples_and_their_regions() {
    // PLANNER.md §5, b = 1.
    let cases = [
        ((1.0, 1.0, PI / 2.0), Region::R1, 2.985_009_889_167_991_5),
        ((-0.5, 1.5, PI / 2.0), Region::R2, 1.5 - -0.5 + PI / 2.0),
        ((0.0, 3.0, 0.0), Region::R3, 3.0 + PI),
        ((0.3, 0.4, 0.2), Region::R4, 1.987_002_217_586_569_1),
        ((0.5, -1.5, PI / 2.0), Region::R2, 1.5 - -0.5 + PI / 2.0),
    ];
    for ((x, y, t), region, want) in cases {
        let goal = Rep103Pose::new(x, y, t);
        let (p, r) = plan_with_region(goal, &params(1.0)).unwrap();
        assert_eq!(r, region, "{goal:?}");
        assert_time(p.time_s, want, "worked example");
        assert_reaches(&p.segments, goal, "worked example");
    }
}

#[test]
fn wheel_speed_divides_every_time() {
    let goal = Rep103Pose::new(0.3, 0.4, 0.2);
    let p = plan(goal, &PlannerParams::new(1.0, 0.5).unwrap()).unwrap();
    assert_time(p.time_s, 2.0 * 1.987_002_217_586_569_1, "V = 0.5");
    let d: f64 = p
        .durations_s(&PlannerParams::new(1.0, 0.5).unwrap())
        .iter()
        .sum();
    assert_time(d, p.time_s, "durations");
}

#[test]
fn invalid_input_is_rejected() {
    let ok = params(1.0);
    for goal in [
        Rep103Pose::new(f64::NAN, 0.0, 0.0),
        Rep103Pose::new(0.0, f64::NEG_INFINITY, 0.0),
        Rep103Pose::new(0.0, 0.0, f64::NAN),
    ] {
        assert!(matches!(
            plan(goal, &ok),
            Err(PlanError::NonFiniteGoal { .. })
        ));
    }
    for (b, v) in [
        (0.0, 1.0),
        (-1.0, 1.0),
        (f64::NAN, 1.0),
        (1.0, 0.0),
        (1.0, f64::INFINITY),
    ] {
        let p = PlannerParams {
            half_axle_m: b,
            wheel_speed_m_s: v,
        };
        assert!(plan(Rep103Pose::new(1.0, 1.0, 0.0), &p).is_err(), "{b} {v}");
        assert!(PlannerParams::new(b, v).is_err());
    }
}
