//! The closed-form planner against the independent brute-force minimiser over the `TGTGT` and
//! `GTGTG` families (`lodestar_algo::planner::brute_force`, written from the problem statement).
//!
//! Two checks per goal: the synthesis is never beaten by the search (optimality, up to 1e-9), and
//! the search finds the synthesis' time (so the first check is not vacuous). The search itself is
//! checked against the public vectors, whose optimum was found by another brute force.
//!
//! A few goals run in the normal test run; many more with `cargo test -p lodestar-algo --test
//! planner_brute_force -- --ignored` (minutes in debug; use `--release` for speed).

use lodestar_algo::geometry::frames::Rep103Pose;
use lodestar_algo::planner::brute_force::{BruteForceConfig, brute_force};
use lodestar_algo::planner::{PlannerParams, Region, plan_with_region};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::f64::consts::PI;

const VECTORS: &str = include_str!("data/planner_vectors_public.json");

/// Compares the two on one goal; returns the synthesis' region, `brute − synthesis` (relative)
/// and the goal.
fn compare(goal: Rep103Pose, b: f64, cfg: &BruteForceConfig) -> (Region, f64, (Rep103Pose, f64)) {
    let (p, region) = plan_with_region(goal, &PlannerParams::new(b, 1.0).unwrap()).unwrap();
    let bf = brute_force(goal, b, cfg);
    let scale = 1.0 + p.time_s;
    assert!(
        p.time_s <= bf.time_s + 1e-9 * scale,
        "synthesis beaten at {goal:?}, b {b}: {} ({}) > brute force {} ({:?})",
        p.time_s,
        p.word(),
        bf.time_s,
        bf.segments
    );
    assert!(
        bf.time_s <= p.time_s + 1e-9 * scale,
        "brute force did not converge at {goal:?}, b {b}: {} vs synthesis {} ({:?})",
        bf.time_s,
        p.time_s,
        p.segments
    );
    (region, (bf.time_s - p.time_s) / scale, (goal, b))
}

fn random_goal(rng: &mut ChaCha8Rng) -> (Rep103Pose, f64) {
    let b = [0.5, 1.0, 2.0, rng.random_range(0.1..3.0)][rng.random_range(0..4)];
    let m = 10f64.powf(rng.random_range(-1.0..1.0)) * b;
    let goal = Rep103Pose::new(
        m * rng.random_range(-1.0..1.0),
        m * rng.random_range(-1.0..1.0),
        rng.random_range(-PI..PI),
    );
    (goal, b)
}

#[test]
fn brute_force_reproduces_public_vectors() {
    let v: serde_json::Value = serde_json::from_str(VECTORS).unwrap();
    let cfg = BruteForceConfig {
        grid_2d: 96,
        grid_1d: 1024,
        starts: 6,
    };
    // A spread of ids, one per kind of goal (the full list runs in the ignored test).
    for id in [7u64, 8, 13, 14, 22, 27] {
        let e = &v["vectors"][id as usize];
        assert_eq!(e["id"].as_u64(), Some(id));
        let g: Vec<f64> = e["goal"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let b = e["b"].as_f64().unwrap();
        let want = e["time"].as_f64().unwrap();
        let bf = brute_force(Rep103Pose::new(g[0], g[1], g[2]), b, &cfg);
        assert!(
            (bf.time_s - want).abs() <= 1e-9 * (1.0 + want),
            "vector {id}: brute force {} vs {want}",
            bf.time_s
        );
    }
}

#[test]
fn synthesis_matches_brute_force_on_a_few_goals() {
    let cfg = BruteForceConfig {
        grid_2d: 128,
        grid_1d: 2048,
        starts: 8,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for _ in 0..40 {
        let (goal, b) = random_goal(&mut rng);
        compare(goal, b, &cfg);
    }
    // One goal per non-trivial region, b = 1.
    for g in [
        (1.0, 1.0, PI / 2.0),
        (-0.5, 1.5, PI / 2.0),
        (0.0, 3.0, 0.0),
        (0.3, 0.4, 0.2),
    ] {
        compare(Rep103Pose::new(g.0, g.1, g.2), 1.0, &cfg);
    }
}

#[test]
#[ignore = "slow: hundreds of brute-force searches (run with --ignored, ideally --release)"]
fn synthesis_matches_brute_force_on_many_goals() {
    let cfg = BruteForceConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let mut hit: HashMap<Region, usize> = HashMap::new();
    let mut worst = (f64::INFINITY, f64::NEG_INFINITY, None);
    let mut tally = |(r, d, g): (Region, f64, (Rep103Pose, f64))| {
        *hit.entry(r).or_default() += 1;
        if d < worst.0 {
            worst.2 = Some(g);
        }
        worst = (worst.0.min(d), worst.1.max(d), worst.2);
    };
    for _ in 0..1000 {
        let (goal, b) = random_goal(&mut rng);
        tally(compare(goal, b, &cfg));
    }
    // Edge goals: headings at the special values, goals on the axes.
    for theta in [0.0, 1e-9, 0.7, -0.7, PI / 2.0, -2.5, PI - 1e-9, PI, -PI] {
        for (x, y) in [
            (0.0, 0.5),
            (0.0, -1.9),
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.3, 0.4),
            (-0.2, 0.1),
            (1e-6, 1e-6),
            (3.0, 3.0),
        ] {
            tally(compare(Rep103Pose::new(x, y, theta), 1.0, &cfg));
        }
    }
    let v: serde_json::Value = serde_json::from_str(VECTORS).unwrap();
    for e in v["vectors"].as_array().unwrap() {
        let g: Vec<f64> = e["goal"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let b = e["b"].as_f64().unwrap();
        let want = e["time"].as_f64().unwrap();
        let bf = brute_force(Rep103Pose::new(g[0], g[1], g[2]), b, &cfg);
        assert!((bf.time_s - want).abs() <= 1e-9 * (1.0 + want), "{e}");
        tally(compare(Rep103Pose::new(g[0], g[1], g[2]), b, &cfg));
    }
    println!("regions hit: {hit:?}");
    println!(
        "(brute force - synthesis)/(1 + T): min {:e} (at goal, b = {:?}), max {:e}",
        worst.0, worst.2, worst.1
    );
    assert!(hit.len() >= 4, "{hit:?}");
}
