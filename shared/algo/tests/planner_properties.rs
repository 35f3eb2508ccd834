//! Property tests of the planner (PLANNER.md §2, §3, §5, §10): the lower and upper bounds, the
//! invariance of the time under the 8 symmetries (`F`, `N`, `R`, their compositions, and
//! inversion), the scaling laws in `b` and `V`, continuity across every region boundary and across
//! the symmetry axes, and that every plan reaches its goal.

use lodestar_algo::geometry::frames::Rep103Pose;
use lodestar_algo::geometry::wrap_angle;
use lodestar_algo::planner::{
    Plan, PlannerParams, Region, Segment, plan, plan_between, plan_with_region,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashSet;
use std::f64::consts::PI;

fn params(b: f64, v: f64) -> PlannerParams {
    PlannerParams::new(b, v).unwrap()
}

fn time(g: (f64, f64, f64), b: f64) -> f64 {
    plan(Rep103Pose::new(g.0, g.1, g.2), &params(b, 1.0))
        .unwrap()
        .time_s
}

fn reaches(p: &Plan, g: (f64, f64, f64)) -> bool {
    let q = p.integrate(Rep103Pose::default());
    let tol = 1e-9 * (1.0 + g.0.hypot(g.1));
    (q.x_m - g.0).abs() <= tol
        && (q.y_m - g.1).abs() <= tol
        && wrap_angle(q.yaw_rad - g.2).abs() <= 1e-9
}

/// The best turn–go–turn time (face the goal point forward or backward, drive, turn), V = 1.
fn best_tgt(g: (f64, f64, f64), b: f64) -> f64 {
    let r = g.0.hypot(g.1);
    if r == 0.0 {
        return b * wrap_angle(g.2).abs();
    }
    let bearing = g.1.atan2(g.0);
    [bearing, bearing + PI]
        .iter()
        .map(|&h| r + b * (wrap_angle(h).abs() + wrap_angle(g.2 - h).abs()))
        .fold(f64::INFINITY, f64::min)
}

/// `F`: mirror (negate turns).
fn f(g: (f64, f64, f64)) -> (f64, f64, f64) {
    (g.0, -g.1, -g.2)
}
/// `N`: reverse gear (negate straights).
fn n(g: (f64, f64, f64)) -> (f64, f64, f64) {
    (-g.0, -g.1, g.2)
}
/// `R`: reverse the order of the segments.
fn r(g: (f64, f64, f64)) -> (f64, f64, f64) {
    let (s, c) = g.2.sin_cos();
    (g.0 * c + g.1 * s, g.0 * s - g.1 * c, g.2)
}
/// `q⁻¹`.
fn inverse(g: (f64, f64, f64)) -> (f64, f64, f64) {
    let (s, c) = g.2.sin_cos();
    (-(c * g.0 + s * g.1), s * g.0 - c * g.1, -g.2)
}

/// The group element number `k` (bits: F, N, R) applied to `g`.
fn element(k: u8, g: (f64, f64, f64)) -> (f64, f64, f64) {
    let mut g = g;
    if k & 1 != 0 {
        g = f(g);
    }
    if k & 2 != 0 {
        g = n(g);
    }
    if k & 4 != 0 {
        g = r(g);
    }
    g
}

fn rel_close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

/// Goals at mixed scales: magnitude 10^k, k in [-3, 2], any heading (beyond ±π too).
fn goal() -> impl Strategy<Value = (f64, f64, f64)> {
    (-1.0f64..1.0, -1.0f64..1.0, -3.0f64..2.0, -7.0f64..7.0).prop_map(|(x, y, k, t)| {
        let m = 10f64.powf(k);
        (x * m, y * m, t)
    })
}

/// Goals built from special values: zeros, signed zeros, tiny and exact-boundary headings.
fn special_goal() -> impl Strategy<Value = (f64, f64, f64)> {
    let coord = prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(1e-12),
        Just(-1e-9),
        Just(1.0),
        Just(-2.0),
        -3.0f64..3.0,
    ];
    let heading = prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(PI),
        Just(-PI),
        Just(PI / 2.0),
        Just(-PI / 2.0),
        Just(1e-9),
        Just(PI - 1e-9),
        Just(2.0 * PI),
        -7.0f64..7.0,
    ];
    (coord.clone(), coord, heading)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn special_goals(g in special_goal(), b in prop_oneof![Just(0.5), Just(1.0), 0.05f64..3.0]) {
        let p = plan(Rep103Pose::new(g.0, g.1, g.2), &params(b, 1.0)).unwrap();
        let lower = g.0.hypot(g.1) + b * wrap_angle(g.2).abs();
        let upper = best_tgt(g, b);
        let slack = 1e-12 * (1.0 + upper);
        prop_assert!(lower <= p.time_s + slack && p.time_s <= upper + slack, "{:?}: {:?}", g, p);
        prop_assert!(reaches(&p, g), "{:?} misses {:?}", p, g);
        prop_assert!(p.segments.len() <= Plan::MAX_SEGMENTS);
        for k in 1..8u8 {
            prop_assert!(rel_close(time(element(k, g), b), p.time_s, 1e-9), "element {}", k);
        }
    }

    #[test]
    fn plan_between_two_poses_reaches_the_goal(
        s in (-5.0f64..5.0, -5.0f64..5.0, -7.0f64..7.0),
        g in (-5.0f64..5.0, -5.0f64..5.0, -7.0f64..7.0),
        b in 0.05f64..3.0,
    ) {
        let start = Rep103Pose::new(s.0, s.1, s.2);
        let goal = Rep103Pose::new(g.0, g.1, g.2);
        let p = plan_between(start, goal, &params(b, 1.0)).unwrap();
        let q = p.integrate(start);
        prop_assert!((q.x_m - g.0).abs() < 1e-9 && (q.y_m - g.1).abs() < 1e-9);
        prop_assert!(wrap_angle(q.yaw_rad - g.2).abs() < 1e-9);
        // The cost is invariant under rigid motions: the reverse trip takes as long.
        let back = plan_between(goal, start, &params(b, 1.0)).unwrap();
        prop_assert!(rel_close(back.time_s, p.time_s, 1e-9));
    }

    #[test]
    fn bounds_and_reaching(g in goal(), b in 0.05f64..3.0, v in 0.1f64..3.0) {
        let p = plan(Rep103Pose::new(g.0, g.1, g.2), &params(b, v)).unwrap();
        let lower = (g.0.hypot(g.1) + b * wrap_angle(g.2).abs()) / v;
        let upper = best_tgt(g, b) / v;
        let slack = 1e-12 * (1.0 + upper);
        prop_assert!(lower <= p.time_s + slack, "lower {} > time {}", lower, p.time_s);
        prop_assert!(p.time_s <= upper + slack, "time {} > best TGT {}", p.time_s, upper);
        prop_assert!(reaches(&p, g), "{:?} misses {:?}", p, g);
        prop_assert!(p.segments.len() <= Plan::MAX_SEGMENTS);
        prop_assert!(p.segments.iter().all(|s| !s.is_zero()));
        prop_assert!(p.segments.windows(2).all(|w| w[0].letter() != w[1].letter()));
        let turns_wrapped = p.segments.iter().all(|s| match *s {
            Segment::Turn { angle_rad } => angle_rad > -PI && angle_rad <= PI,
            Segment::Go { .. } => true,
        });
        prop_assert!(turns_wrapped, "turn outside (-pi, pi]: {:?}", p);
    }

    #[test]
    fn time_is_invariant_under_the_8_symmetries(g in goal(), b in 0.05f64..3.0) {
        let t0 = time(g, b);
        for k in 1..8u8 {
            let t = time(element(k, g), b);
            prop_assert!(rel_close(t, t0, 1e-9), "element {}: {} vs {}", k, t, t0);
        }
        prop_assert!(rel_close(time(inverse(g), b), t0, 1e-9));
        // F N R is time reversal (checks the test's own formulas).
        let fnr = element(7, g);
        let inv = inverse(g);
        prop_assert!((fnr.0 - inv.0).abs() < 1e-9 * (1.0 + g.0.abs() + g.1.abs()));
        prop_assert!((fnr.1 - inv.1).abs() < 1e-9 * (1.0 + g.0.abs() + g.1.abs()));
    }

    #[test]
    fn symmetries_act_on_plans_as_tabulated(g in goal(), b in 0.05f64..3.0) {
        // PLANNER.md §3: F negates turns, N negates straights, R reverses the order.
        let p = plan(Rep103Pose::new(g.0, g.1, g.2), &params(b, 1.0)).unwrap();
        let map = |op: &dyn Fn(Segment) -> Segment, rev: bool| {
            let mut s: Vec<Segment> = p.segments.iter().copied().map(op).collect();
            if rev { s.reverse(); }
            Plan { time_s: p.time_s, segments: s }
        };
        let fp = map(&|s| match s { Segment::Turn { angle_rad } => Segment::Turn { angle_rad: -angle_rad }, o => o }, false);
        let np = map(&|s| match s { Segment::Go { distance_m } => Segment::Go { distance_m: -distance_m }, o => o }, false);
        let rp = map(&|s| s, true);
        prop_assert!(reaches(&fp, f(g)));
        prop_assert!(reaches(&np, n(g)));
        prop_assert!(reaches(&rp, r(g)));
    }

    #[test]
    fn scaling_laws(g in goal(), b in 0.05f64..3.0, v in 0.1f64..3.0) {
        // T_b(x, y, θ) = b·T_1(x/b, y/b, θ).
        let tb = time(g, b);
        let t1 = time((g.0 / b, g.1 / b, g.2), 1.0);
        prop_assert!(rel_close(tb, b * t1, 1e-9), "{} vs {}", tb, b * t1);
        // T_{b,V} = T_{b,1} / V.
        let tv = plan(Rep103Pose::new(g.0, g.1, g.2), &params(b, v)).unwrap().time_s;
        prop_assert!(rel_close(tv, tb / v, 1e-12));
    }
}

/// Canonical boundary points (PLANNER.md §5, "Continuity") for `θ ∈ (0, π)`, and the two regions
/// that meet there. Also the symmetry axes (`u = 0`, `v = 0` in the `θ/2` frame) and `θ = 0, π`.
fn boundary_point(kind: u8, theta: f64, b: f64, t: f64) -> ((f64, f64, f64), &'static str) {
    let meet = 2.0 * b * (theta / 2.0).tan(); // where all four regions meet, on the ray φ = θ
    let phi_hi = theta / 2.0 + PI / 2.0;
    let on = |d: f64, phi: f64| (d * phi.cos(), d * phi.sin(), theta);
    match kind {
        // R1|R2: the ray φ = θ, closer than the meeting point.
        0 => (on(meet * (0.05 + 0.9 * t), theta), "R1|R2"),
        // R1|R3: the ray φ = θ, beyond the meeting point.
        1 => (on(meet * (1.1 + 5.0 * t), theta), "R1|R3"),
        // R2|R4: the line Y = κ(θ), between the ray φ = θ and the quadrant's second ray.
        2 => {
            let y = 4.0 * b * (theta / 2.0).sin().powi(2);
            let phi = theta + (phi_hi - theta) * (0.05 + 0.9 * t);
            ((y / phi.tan(), y, theta), "R2|R4")
        }
        // R3|R4: the curve d = 2b tan(φ/2).
        3 => {
            let phi = theta + (phi_hi - theta) * (0.05 + 0.9 * t);
            (on(2.0 * b * (phi / 2.0).tan(), phi), "R3|R4")
        }
        // Symmetry axis v = 0 (the ray at θ/2 and its opposite).
        4 => (on(0.1 + 3.0 * t, theta / 2.0), "v=0"),
        // Symmetry axis u = 0 (the ray at θ/2 + π/2).
        5 => (on(0.1 + 3.0 * t, phi_hi), "u=0"),
        // Heading θ = 0 (F flips the sign of θ).
        6 => ((3.0 * t - 1.5, 2.0 * t - 0.7, 0.0), "theta=0"),
        // Heading θ = π (the wrap).
        _ => ((3.0 * t - 1.5, 2.0 * t - 0.7, PI), "theta=pi"),
    }
}

#[test]
fn continuous_across_every_region_boundary() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let eps = 1e-10;
    let mut sides: std::collections::HashMap<&str, HashSet<Region>> = Default::default();
    for _ in 0..400 {
        let b = rng.random_range(0.1..2.0);
        let theta = rng.random_range(0.05..PI - 0.05);
        for kind in 0..8u8 {
            let (p, name) = boundary_point(kind, theta, b, rng.random_range(0.0..1.0));
            let sym = rng.random_range(0..8u8);
            let t0 = time(element(sym, p), b);
            for _ in 0..6 {
                let q = (
                    p.0 + eps * rng.random_range(-1.0..1.0),
                    p.1 + eps * rng.random_range(-1.0..1.0),
                    p.2 + eps * rng.random_range(-1.0..1.0),
                );
                let g = element(sym, q);
                let (pl, region) =
                    plan_with_region(Rep103Pose::new(g.0, g.1, g.2), &params(b, 1.0)).unwrap();
                sides.entry(name).or_default().insert(region);
                assert!(
                    (pl.time_s - t0).abs() <= 1e-7 * (1.0 + t0),
                    "{name}: b {b} θ {theta} sym {sym}: {} vs {t0} at {g:?}",
                    pl.time_s
                );
                assert!(reaches(&pl, g));
            }
        }
    }
    // The perturbations really straddled the region boundaries.
    let want: [(&str, &[Region]); 4] = [
        ("R1|R2", &[Region::R1, Region::R2]),
        ("R1|R3", &[Region::R1, Region::R3]),
        ("R2|R4", &[Region::R2, Region::R4]),
        ("R3|R4", &[Region::R3, Region::R4]),
    ];
    for (name, regions) in want {
        for r in regions {
            assert!(
                sides[name].contains(r),
                "{name}: never hit {r} ({:?})",
                sides[name]
            );
        }
    }
}

#[test]
fn random_goals_hit_every_region() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut hit = HashSet::new();
    for _ in 0..2000 {
        let g = Rep103Pose::new(
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-PI..PI),
        );
        hit.insert(plan_with_region(g, &params(0.5, 1.0)).unwrap().1);
    }
    hit.insert(
        plan_with_region(Rep103Pose::new(0.0, 0.0, 1.0), &params(0.5, 1.0))
            .unwrap()
            .1,
    );
    assert_eq!(hit.len(), 5, "{hit:?}");
}
