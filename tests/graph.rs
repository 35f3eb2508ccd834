//! Integration tests over real processes (issue 5 §5). Each test runs `lodestar launch` in an
//! iceoryx2 domain of its own.
//!
//! - `graph_files_*`: every shipped graph and every `tests/graphs/valid-*.toml` is valid; every
//!   `tests/graphs/invalid-*.toml` fails with an error naming the file and the key (its first
//!   line says which: `# expect: KEY`; an optional second line `# args: ...` gives the
//!   launcher's options, e.g. `--set`, a device option, `--lockstep`), exit code 2, and starts
//!   nothing.
//! - `lockstep_reproduces_the_in_process_runner`: the oracle graph in lockstep gives the same
//!   trajectory as `lodestar_algo::mission::run` for the same seed.
//! - `missions_reach_their_goals`: the full pipeline (laser + detector) on several goals and
//!   landmark positions reaches the goal within 5 cm and 3°.
//! - `sigkill_of_the_detector_stops_the_motors`: zero velocity within 3 control periods, the
//!   death reported, exit code 1.
//! - `ctrl_c_stops_cleanly`: exit code 130, nothing left in /dev/shm, no process left.
//! - `issue_8_*`: the reference profile per graph (both profiles = runner, bit for bit; the
//!   trapezoid reaches the goal with the full pipeline), `source = "fused"` in a graph, and
//!   replanning in the supervisor (= the runner with replanning; a mission that misses the goal
//!   without it reaches it with it).
//! - `issue_7_*`: the device options (`--urg-front/--urg-rear/--base`) set the robot graphs'
//!   ports before the services' checks, and `--lockstep` is refused up front on device graphs.
//!   (The robot-emulated mission itself: `services/emulators/tests/emulators_process.rs`.)
//! - `rt_priority_runs_the_process_under_sched_fifo_or_refuses_to_start`: a graph's
//!   `rt_priority` is the process's SCHED_FIFO priority where the launcher may set it; elsewhere
//!   the launch stops with the reason (exit code 1) and nothing is left running.
//! - `slice_us_gives_the_process_its_time_slice`: a graph's `slice_us` is the process's EEVDF
//!   slice (on a kernel with custom slices; elsewhere the launcher warns and it runs all the
//!   same: a slice is a latency hint, unlike `rt_priority`).
//! - `bench_measures_the_graph_the_uds_chain_and_the_floor`: `lodestar bench` as a user runs it
//!   (`--json --out DIR`): both pipelines measured over the four hops with no drop at 200 Hz, the
//!   floor measured, the SVG written, nothing left in /dev/shm.

use lodestar_tests::*;
use std::time::Duration;

#[test]
fn graph_files_valid_ones_pass_the_check() {
    let _serial = serial();
    build_binaries();
    let mut files: Vec<_> = std::fs::read_dir(root().join("launch"))
        .unwrap()
        .chain(std::fs::read_dir(root().join("tests/graphs")).unwrap())
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy().to_string();
            n.ends_with(".toml") && n != "Cargo.toml" && !n.starts_with("invalid-")
        })
        .collect();
    files.sort();
    assert!(files.len() >= 3, "{files:?}");
    for f in files {
        let out = std::process::Command::new(bin_dir().join("lodestar"))
            .args(["launch", "--check", "--bin-dir"])
            .arg(bin_dir())
            .arg(&f)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}: {}",
            f.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn graph_files_invalid_ones_name_file_and_key_and_start_nothing() {
    let _serial = serial();
    build_binaries();
    let mut n = 0;
    for e in std::fs::read_dir(root().join("tests/graphs")).unwrap() {
        let path = e.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if !name.starts_with("invalid-") {
            continue;
        }
        n += 1;
        let text = std::fs::read_to_string(&path).unwrap();
        let key = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{name}: first line must be `# expect: KEY`"))
            .trim()
            .to_string();
        let args: Vec<&str> = text
            .lines()
            .nth(1)
            .and_then(|l| l.strip_prefix("# args: "))
            .map_or_else(Vec::new, |a| a.split_whitespace().collect());
        let prefix = unique_prefix("bad");
        let rel = format!("tests/graphs/{name}");
        let run = Launch::start(&rel, &args, &prefix);
        let f = run.finish(Duration::from_secs(20));
        let err = f.stderr_text();
        assert_eq!(f.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains(&rel),
            "{name}: the error must name the file: {err}"
        );
        assert!(
            err.contains(&key),
            "{name}: the error must name {key:?}: {err}"
        );
        assert!(
            !err.contains("[launch] started"),
            "{name}: nothing may start: {err}"
        );
        assert!(
            lodestar_node::domain::shm_files_with_prefix(&prefix).is_empty(),
            "{name}: no shared memory may be created"
        );
    }
    assert!(n >= 6, "only {n} invalid cases");
}

/// The runner's configuration for a graph's `[mission]` (the defaults the services use).
fn runner_config(
    goal: [f64; 3],
    landmark: [f64; 2],
    seed: u64,
    sigma: f64,
) -> lodestar_algo::mission::MissionConfig {
    use lodestar_algo::geometry::frames::{Rep103Point, Rep103Pose};
    use lodestar_algo::mission::{MissionConfig, Rates};
    use lodestar_algo::sim::{Disturbance, SimConfig};
    MissionConfig {
        goal: Rep103Pose::new(goal[0], goal[1], goal[2].to_radians()),
        landmark: Rep103Point::new(landmark[0], landmark[1]),
        rates: Rates::ROBOT,
        sim: SimConfig {
            disturbance: Disturbance::Gaussian { sigma },
            seed,
            ..SimConfig::default()
        },
        record_trace: true,
        ..MissionConfig::default()
    }
}

#[test]
fn lockstep_reproduces_the_in_process_runner() {
    let report = lockstep_equals_runner(
        "tests/graphs/lockstep-oracle.toml",
        &[],
        runner_config([1.2, -0.6, -45.0], [1.5, 0.8], 7, 0.05),
    );
    assert_eq!(report.attempts.len(), 1);
}

/// Runs `graph` in lockstep (with `args`) and checks it reproduces the in-process runner on
/// `cfg` (which must record its trace) bit for bit: every control tick's ground truth, the
/// mission time, the final error, the optimal time and the number of attempts. Returns the
/// runner's report.
fn lockstep_equals_runner(
    graph: &str,
    args: &[&str],
    cfg: lodestar_algo::mission::MissionConfig,
) -> lodestar_algo::mission::MissionReport {
    let _serial = serial();
    use lodestar_msgs::{GroundTruth, Pose2, topics};
    let prefix = unique_prefix("eq");
    let domain = lodestar_node::Domain::with_prefix(&prefix);
    let rec = Recorder::<GroundTruth>::start(&domain, topics::GROUND_TRUTH, "rec_truth");
    let mut all = vec!["--lockstep", "--json"];
    all.extend_from_slice(args);
    let run = Launch::start(graph, &all, &prefix);
    let f = run.finish(Duration::from_secs(60));
    let truths = rec.stop();
    domain.remove_all();
    assert_eq!(f.status.code(), Some(0), "{}", f.stderr_text());
    let json = f.json();

    // The same mission in process (the graph file's [mission] and sim params).
    let report = lodestar_algo::mission::run(cfg).unwrap();
    assert_eq!(report.outcome, lodestar_algo::mission::Outcome::Done);
    let tick_ns = 10_000_000u64;
    let mut compared = 0;
    let mut max_dev: f64 = 0.0;
    for (_, t) in &truths {
        let k = (t.sim_time_ns / tick_ns) as usize;
        let Some(row) = report.trace.get(k) else {
            continue;
        };
        let expect = Pose2::from_paper(&row.truth);
        let dev = (expect.x_m - t.pose.x_m)
            .abs()
            .max((expect.y_m - t.pose.y_m).abs())
            .max((expect.yaw_rad - t.pose.yaw_rad).abs());
        if dev > 1e-9 && max_dev <= 1e-9 {
            println!(
                "first deviation at tick {k} (t = {} s): {dev:e}; graph {:?} runner {:?}",
                row.t_s, t.pose, expect
            );
        }
        max_dev = max_dev.max(dev);
        compared += 1;
    }
    let control_ticks = report.trace.len() / 8;
    assert!(
        compared * 10 >= control_ticks * 9,
        "compared only {compared} of {control_ticks} control ticks (recorder lost samples)"
    );
    // Bit for bit. (θ̂ crosses the wire as a REP-103 yaw, θ − π/2, and comes back as yaw + π/2;
    // that is exact for the headings of this mission. Should a change make it lose an ulp, the
    // deviation is ~1e-13; a real difference — a tick off, another order of steps, another time
    // formula — shows at the 1e-4..1e-2 level.)
    assert!(
        max_dev == 0.0,
        "trajectory deviates from the runner by {max_dev:e}"
    );
    // (serde_json's default float parsing may be one ulp off: compare JSON values to 1e-12.)
    let t = json["mission_time_s"].as_f64().unwrap();
    assert!(
        (t - report.executed_time_s).abs() <= 1e-12,
        "mission time {t} vs {}",
        report.executed_time_s
    );
    let e = json["position_error_m"].as_f64().unwrap();
    assert!(
        (e - report.position_error_m).abs() <= 1e-12,
        "{e} vs {}",
        report.position_error_m
    );
    let opt = json["optimal_time_s"].as_f64().unwrap();
    assert!(
        (opt - report.optimal_time_s).abs() <= 1e-12,
        "{opt} vs {}",
        report.optimal_time_s
    );
    println!(
        "lockstep = runner: {compared} control ticks compared, max deviation {max_dev:e}, mission {t} s, error {e} m"
    );
    assert_eq!(
        json["attempts"].as_u64(),
        Some(report.attempts.len() as u64),
        "attempts: {json}"
    );
    report
}

#[test]
fn missions_reach_their_goals() {
    let _serial = serial();
    // (goal x, y, yaw_deg; landmark x, y): ahead, behind, sideways, a turn on the spot's
    // neighbourhood, landmark left and right.
    let cases: [([f64; 3], [f64; 2]); 7] = [
        ([1.5, 0.5, 90.0], [2.0, 1.0]),
        ([1.0, -1.0, -90.0], [2.0, -0.5]),
        ([-0.8, 0.6, 180.0], [0.5, -1.5]),
        ([0.5, 1.2, 45.0], [1.5, -1.0]),
        // Long rotations at up to 2.8 rad/s, then a line past the landmark abeam: failed with
        // the scan's motion skew (no de-skew) and the geometric estimator (0/0 abeam).
        ([-0.8, 0.6, 180.0], [1.0, 1.5]),
        ([2.5, -1.0, -120.0], [1.5, 1.0]),
        ([-0.8, 0.6, 180.0], [-1.0, 1.0]),
    ];
    for (i, (goal, landmark)) in cases.iter().enumerate() {
        let g = format!("{},{},{}", goal[0], goal[1], goal[2]);
        let l = format!("{},{}", landmark[0], landmark[1]);
        let seed = format!("{}", 11 + i);
        let prefix = unique_prefix("goal");
        let run = Launch::start(
            "launch/sim.toml",
            &[
                "--lockstep",
                "--json",
                "--goal",
                &g,
                "--landmark",
                &l,
                "--seed",
                &seed,
            ],
            &prefix,
        );
        let f = run.finish(Duration::from_secs(90));
        assert_eq!(f.status.code(), Some(0), "case {i}: {}", f.stderr_text());
        let j = f.json();
        let pos = j["position_error_m"].as_f64().unwrap();
        let yaw = j["yaw_error_rad"].as_f64().unwrap();
        println!(
            "case {i}: goal {g} landmark {l}: {:.1} mm, {:.2}°, {} s (optimal {} s)",
            pos * 1e3,
            yaw.to_degrees(),
            j["mission_time_s"],
            j["optimal_time_s"]
        );
        assert!(pos < 0.05 && yaw.abs() < 3f64.to_radians(), "case {i}: {j}");
        assert_eq!(j["reached"], true, "case {i}: {j}");
        assert!(
            lodestar_node::domain::shm_files_with_prefix(&prefix).is_empty(),
            "case {i}: /dev/shm leftovers"
        );
    }
}

#[test]
fn sigkill_of_the_detector_stops_the_motors() {
    let _serial = serial();
    use lodestar_msgs::{VelocityCommand, topics};
    let prefix = unique_prefix("kill");
    let domain = lodestar_node::Domain::with_prefix(&prefix);
    let to_wheels = Recorder::<VelocityCommand>::start(
        &domain,
        lodestar_node::topics::BASE_COMMAND,
        "rec_base",
    );
    let from_ctrl = Recorder::<VelocityCommand>::start(&domain, topics::COMMAND, "rec_ctrl");
    let run = Launch::start("launch/sim.toml", &["--goal", "2.5,0.0,0.0"], &prefix);
    let pid = run
        .child_pid("landmarks", Duration::from_secs(30))
        .expect("landmarks started");
    run.wait_line("state=Executing primitive=0", Duration::from_secs(30))
        .expect("mission executing");
    std::thread::sleep(Duration::from_millis(1500)); // let the robot drive
    let kill_ns = lodestar_msgs::monotonic_now_ns();
    signal(pid, lodestar_node::sys::SIGKILL);
    let f = run.finish(Duration::from_secs(30));
    let base = to_wheels.stop();
    let ctrl = from_ctrl.stop();
    domain.remove_all();
    let err = f.stderr_text();
    assert_eq!(f.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "process landmarks (pid {pid}) was killed by SIGKILL"
        )),
        "{err}"
    );
    let period_ns = 80_000_000u64; // 12.5 Hz
    let moving = |c: &VelocityCommand| c.v_m_s != 0.0 || c.omega_rad_s != 0.0;
    assert!(
        ctrl.iter().any(|(t, c)| *t < kill_ns && moving(c)),
        "the robot was moving before the kill"
    );
    // The launcher sees the death at once and stops the motors (operator abort → the bridge
    // latches zero), well before the controller's own watchdog would fire; see
    // `controller_watchdog_zeroes_and_the_detector_restarts` for that one.
    let first_zero = base
        .iter()
        .find(|(t, c)| *t >= kill_ns && !moving(c))
        .map(|(t, _)| *t)
        .expect("a zero command to the base after the kill");
    let after = (first_zero - kill_ns) as f64 * 1e-6;
    println!("motor bridge → base: zero velocity {after:.1} ms after the SIGKILL");
    assert!(
        first_zero - kill_ns <= 3 * period_ns,
        "zero only {after:.1} ms after the kill"
    );
    assert!(
        base.iter()
            .filter(|(t, _)| *t > first_zero)
            .all(|(_, c)| !moving(c)),
        "the base moved again after the zero"
    );
}

#[test]
fn controller_watchdog_zeroes_and_the_detector_restarts() {
    let _serial = serial();
    use lodestar_msgs::{CommandMode, VelocityCommand, topics};
    let prefix = unique_prefix("restart");
    let domain = lodestar_node::Domain::with_prefix(&prefix);
    let from_ctrl = Recorder::<VelocityCommand>::start(&domain, topics::COMMAND, "rec_ctrl");
    let run = Launch::start("tests/graphs/restart-detector.toml", &["--json"], &prefix);
    let pid = run
        .child_pid("landmarks", Duration::from_secs(30))
        .expect("landmarks started");
    run.wait_line("state=Executing primitive=0", Duration::from_secs(30))
        .expect("mission executing");
    std::thread::sleep(Duration::from_millis(1000));
    let kill_ns = lodestar_msgs::monotonic_now_ns();
    signal(pid, lodestar_node::sys::SIGKILL);
    run.wait_line("restarting landmarks", Duration::from_secs(10))
        .expect("restart reported");
    let f = run.finish(Duration::from_secs(60));
    let ctrl = from_ctrl.stop();
    domain.remove_all();
    let err = f.stderr_text();
    assert!(
        err.contains(&format!(
            "process landmarks (pid {pid}) was killed by SIGKILL"
        )),
        "{err}"
    );
    // While the detector is down no estimate reaches the controller: its watchdog commands zero
    // (mode Stale) 3 control periods after the last estimate, and every period after that; a
    // restart faster than that resumes tracking first. Either way the robot never drives on an
    // old command for longer than 3 control periods: no gap between commands exceeds them.
    let done_ns = ctrl
        .iter()
        .find(|(t, c)| {
            *t > kill_ns && c.mode == u8::from(CommandMode::Stopped) && c.primitive_index > 0
        })
        .map(|(t, _)| *t)
        .unwrap_or(u64::MAX);
    let window: Vec<_> = ctrl
        .iter()
        .filter(|(t, _)| *t + 80_000_000 >= kill_ns && *t <= done_ns)
        .collect();
    assert!(window.len() > 2, "commands after the kill");
    let max_gap_ms = window
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) as f64 * 1e-6)
        .fold(0.0, f64::max);
    let stale: Vec<_> = window
        .iter()
        .filter(|(_, c)| c.mode == u8::from(CommandMode::Stale))
        .collect();
    assert!(
        stale
            .iter()
            .all(|(_, c)| c.v_m_s == 0.0 && c.omega_rad_s == 0.0),
        "watchdog commands are zero"
    );
    println!(
        "after the SIGKILL: longest gap between commands {max_gap_ms:.1} ms, {} watchdog zero(s)",
        stale.len()
    );
    // 3 control periods of 80 ms (+ 20 ms for a wake-up on a loaded machine).
    assert!(max_gap_ms <= 260.0, "a command was held {max_gap_ms:.1} ms");
    // The restarted detector picks the landmark up again and the mission completes.
    assert_eq!(f.status.code(), Some(0), "{err}");
    assert_eq!(f.json()["reached"], true, "{}", f.json());
}

#[test]
fn ctrl_c_stops_cleanly() {
    let _serial = serial();
    let prefix = unique_prefix("int");
    let run = Launch::start("launch/sim.toml", &["--goal", "3.0,1.0,0.0"], &prefix);
    let pids: Vec<u32> = [
        "sim",
        "scan",
        "landmarks",
        "orientation",
        "supervisor",
        "controller",
        "motor-bridge",
    ]
    .iter()
    .map(|id| {
        run.child_pid(id, Duration::from_secs(30))
            .unwrap_or_else(|| panic!("{id} started"))
    })
    .collect();
    run.wait_line("state=Executing", Duration::from_secs(30))
        .expect("mission executing");
    signal(run.pid(), lodestar_node::sys::SIGINT);
    let f = run.finish(Duration::from_secs(30));
    let err = f.stderr_text();
    assert_eq!(f.status.code(), Some(130), "{err}");
    assert!(err.contains("SIGINT received"), "{err}");
    assert!(
        err.contains("[motor-bridge]") && err.contains("zero velocity sent"),
        "{err}"
    );
    // The motors were stopped before the rest: the bridge's last words come before the
    // other processes end.
    for pid in pids {
        assert!(!alive(pid), "process {pid} is still running");
    }
    let left = lodestar_node::domain::shm_files_with_prefix(&prefix);
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    assert!(
        !std::path::Path::new("/tmp/lodestar").join(&prefix).exists(),
        "root folder left"
    );
}

#[test]
fn lockstep_is_deterministic() {
    let _serial = serial();
    let mut outs = Vec::new();
    for _ in 0..2 {
        let prefix = unique_prefix("det");
        let run = Launch::start(
            "launch/sim.toml",
            &["--lockstep", "--json", "--seed", "5"],
            &prefix,
        );
        let f = run.finish(Duration::from_secs(60));
        assert_eq!(f.status.code(), Some(0), "{}", f.stderr_text());
        outs.push(f.stdout.last().cloned().unwrap());
    }
    assert_eq!(outs[0], outs[1], "same seed, same result");
}

// # Issue 8 in the process graph: the reference profile, the fused estimator, replanning.

/// Issue 8 §1: the trapezoidal profile, set once in the graph's `[mission] reference` (or by
/// `--profile`) for the supervisor and the controller, reproduces the runner with the same
/// limits bit for bit, and so does the cosine profile selected on the command line.
#[test]
fn issue_8_lockstep_reproduces_the_runner_for_both_profiles() {
    use lodestar_algo::control::{Limits, TRAPEZOID_SPEED_FRACTION};
    let base = runner_config([1.2, -0.6, -45.0], [1.5, 0.8], 7, 0.05);
    let trapezoid = lodestar_algo::mission::MissionConfig {
        limits: Limits::default().trapezoid(TRAPEZOID_SPEED_FRACTION),
        ..base
    };
    let t = lockstep_equals_runner("tests/graphs/lockstep-trapezoid.toml", &[], trapezoid);
    // The same graph file with the profile overridden on the command line.
    let c = lockstep_equals_runner(
        "tests/graphs/lockstep-trapezoid.toml",
        &["--profile", "cosine", "--seed", "7"],
        lodestar_algo::mission::MissionConfig {
            limits: Limits {
                reference_speed_fraction: 0.9,
                ..Limits::default()
            },
            ..base
        },
    );
    let t2 = lockstep_equals_runner(
        "tests/graphs/lockstep-oracle.toml",
        &["--profile", "trapezoid"],
        trapezoid,
    );
    assert_eq!(t.executed_time_s, t2.executed_time_s);
    println!(
        "trapezoid: {:.2} s ({:.2}× optimal), {:.1} mm, peak wheel {:.3} m/s, {:.2} m/s²; \
         cosine (f = 0.9): {:.2} s ({:.2}×), {:.1} mm, {:.3} m/s, {:.2} m/s²",
        t.executed_time_s,
        t.executed_time_s / t.optimal_time_s,
        t.position_error_m * 1e3,
        t.peak_wheel_speed_m_s,
        t.peak_wheel_accel_m_s2,
        c.executed_time_s,
        c.executed_time_s / c.optimal_time_s,
        c.position_error_m * 1e3,
        c.peak_wheel_speed_m_s,
        c.peak_wheel_accel_m_s2
    );
}

/// Issue 8 §1 with the full pipeline (laser simulation + detector): the trapezoid reaches the
/// goal.
#[test]
fn issue_8_trapezoid_reaches_the_goal_with_the_full_pipeline() {
    let _serial = serial();
    let mut results = Vec::new();
    for profile in ["cosine", "trapezoid"] {
        let prefix = unique_prefix("prof");
        let run = Launch::start(
            "launch/sim.toml",
            &["--lockstep", "--json", "--profile", profile],
            &prefix,
        );
        let f = run.finish(Duration::from_secs(90));
        assert_eq!(f.status.code(), Some(0), "{profile}: {}", f.stderr_text());
        let j = f.json();
        assert_eq!(j["reached"], true, "{profile}: {j}");
        println!(
            "sim.toml {profile}: {} s (optimal {} s), {:.1} mm, {:.2}°",
            j["mission_time_s"],
            j["optimal_time_s"],
            j["position_error_m"].as_f64().unwrap() * 1e3,
            j["yaw_error_rad"].as_f64().unwrap().to_degrees()
        );
        results.push(j["mission_time_s"].as_f64().unwrap());
    }
    assert_ne!(results[0], results[1], "the profile reached the processes");
}

/// Issue 8 §2: `source = "fused"` in a graph file drives the mission with the fused estimator
/// (the heading estimates say so) and reaches the goal.
#[test]
fn issue_8_fused_heading_source_runs_in_the_graph() {
    let _serial = serial();
    use lodestar_msgs::{HeadingEstimate, HeadingSource, topics};
    let prefix = unique_prefix("fused");
    let domain = lodestar_node::Domain::with_prefix(&prefix);
    let rec = Recorder::<HeadingEstimate>::start(&domain, topics::HEADING, "rec_heading");
    let run = Launch::start(
        "tests/graphs/lockstep-fused.toml",
        &["--lockstep", "--json"],
        &prefix,
    );
    let f = run.finish(Duration::from_secs(60));
    let headings = rec.stop();
    domain.remove_all();
    assert_eq!(f.status.code(), Some(0), "{}", f.stderr_text());
    let j = f.json();
    assert_eq!(j["reached"], true, "{j}");
    assert!(!headings.is_empty());
    assert!(
        headings
            .iter()
            .all(|(_, h)| h.source() == Ok(HeadingSource::Fused)),
        "every estimate from the fused source"
    );
    // The in-process runner on the same mission with the fused source.
    let report = lodestar_algo::mission::run(lodestar_algo::mission::MissionConfig {
        heading_source: lodestar_algo::estimator::HeadingSource::Fused,
        ..runner_config([1.2, -0.6, -45.0], [1.5, 0.8], 7, 0.05)
    })
    .unwrap();
    let e = j["position_error_m"].as_f64().unwrap();
    println!(
        "fused in the graph: {:.1} mm in {} s; in process: {:.1} mm in {} s",
        e * 1e3,
        j["mission_time_s"],
        report.position_error_m * 1e3,
        report.executed_time_s
    );
}

/// Issue 8 §3: replanning in the supervisor. Under a strong disturbance the mission misses the
/// goal without replanning and reaches it with up to 3 corrective plans; the replanning run
/// reproduces the in-process runner with the same policy bit for bit (every attempt).
#[test]
fn issue_8_replanning_in_the_graph_reproduces_the_runner_and_reaches_the_goal() {
    use lodestar_algo::mission::{MissionConfig, ReplanPolicy};
    let cfg = runner_config([1.2, -0.6, -45.0], [1.5, 0.8], 2, 0.3);
    let off = {
        let _serial = serial();
        let prefix = unique_prefix("noreplan");
        let run = Launch::start(
            "tests/graphs/lockstep-replan.toml",
            &["--lockstep", "--json", "--replan", "0"],
            &prefix,
        );
        let f = run.finish(Duration::from_secs(60));
        f.json()
    };
    // Without replanning: the runner and the graph agree, and both miss the goal.
    let runner_off = lodestar_algo::mission::run(cfg).unwrap();
    assert_eq!(off["attempts"], 1, "{off}");
    assert!(
        (off["position_error_m"].as_f64().unwrap() - runner_off.position_error_m).abs() <= 1e-12
    );
    assert_eq!(off["reached"], false, "{off}");
    let on = lockstep_equals_runner(
        "tests/graphs/lockstep-replan.toml",
        &[],
        MissionConfig {
            replan: ReplanPolicy::attempts(3),
            ..cfg
        },
    );
    assert!(on.attempts.len() > 1, "the mission replanned");
    assert!(on.attempts.len() <= 4);
    assert!(on.position_error_m < 0.05, "{}", on.position_error_m);
    assert!(on.position_error_m < runner_off.position_error_m);
    for a in &on.attempts {
        println!(
            "attempt {}: {:.2}..{:.2} s, estimated {:.1} mm, {:.2}°; truth {:.1} mm, {:.2}°",
            a.index,
            a.t_start_s,
            a.t_end_s,
            a.estimated_position_error_m * 1e3,
            a.estimated_yaw_error_rad.to_degrees(),
            a.position_error_m * 1e3,
            a.yaw_error_rad.to_degrees()
        );
    }
    println!(
        "without replanning {:.1} mm (not reached); with {:.1} mm after {} attempts",
        runner_off.position_error_m * 1e3,
        on.position_error_m * 1e3,
        on.attempts.len()
    );
}

/// Issue 8 §2: the fused graph reproduces the in-process runner on `HeadingSource::Fused`.
#[test]
fn issue_8_lockstep_reproduces_the_runner_with_the_fused_source() {
    lockstep_equals_runner(
        "tests/graphs/lockstep-fused.toml",
        &[],
        lodestar_algo::mission::MissionConfig {
            heading_source: lodestar_algo::estimator::HeadingSource::Fused,
            ..runner_config([1.2, -0.6, -45.0], [1.5, 0.8], 7, 0.05)
        },
    );
}

/// Issue 8 §2: `source = "window"` in a graph reproduces the in-process runner on
/// `HeadingSource::Window` (the service and the runner both feed it the odometry's whole pose)
/// and reaches the goal.
#[test]
fn issue_8_lockstep_reproduces_the_runner_with_the_window_source() {
    let report = lockstep_equals_runner(
        "tests/graphs/lockstep-window.toml",
        &[],
        lodestar_algo::mission::MissionConfig {
            heading_source: lodestar_algo::estimator::HeadingSource::Window,
            ..runner_config([1.2, -0.6, -45.0], [1.5, 0.8], 7, 0.05)
        },
    );
    assert!(
        report.position_error_m < 0.05,
        "{}",
        report.position_error_m
    );
}

/// Issue 7 §4: the device options set the robot graph's ports (`--check` validates the result
/// with the services' own checks), and `--lockstep` is refused up front on the device graphs.
#[test]
fn issue_7_device_options_pass_the_check_and_lockstep_is_refused_on_devices() {
    let _serial = serial();
    build_binaries();
    let check = |graph: &str, args: &[&str]| {
        let out = std::process::Command::new(bin_dir().join("lodestar"))
            .current_dir(root())
            .args(["launch", graph, "--check", "--bin-dir"])
            .arg(bin_dir())
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let devices = [
        "--urg-front",
        "/dev/ttyACM0",
        "--urg-rear",
        "/dev/ttyACM1",
        "--base",
        "/dev/ttyUSB0",
    ];
    let (code, err) = check("launch/robot.toml", &devices);
    assert_eq!(code, Some(0), "{err}");
    let (code, err) = check("launch/mobilesim.toml", &["--base", "tcp:192.168.0.5:8101"]);
    assert_eq!(code, Some(0), "{err}");
    // The two URG ports must differ: the check sees the overridden values.
    let (code, err) = check("launch/robot.toml", &["--urg-rear", "/dev/ttyACM0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("rear_port") && err.contains("--urg-rear /dev/ttyACM0"),
        "{err}"
    );
    for graph in [
        "launch/robot.toml",
        "launch/robot-emulated.toml",
        "launch/mobilesim.toml",
    ] {
        let (code, err) = check(graph, &["--lockstep"]);
        assert_eq!(code, Some(2), "{graph}: {err}");
        assert!(
            err.contains("--lockstep") && err.contains("real time"),
            "{graph}: {err}"
        );
        assert!(!err.contains("[launch] started"), "{graph}: {err}");
    }
    let (code, err) = check("launch/sim.toml", &["--urg-front", "/dev/ttyACM0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--urg-front") && err.contains("lodestar-urg"),
        "{err}"
    );
}

#[test]
fn bench_measures_the_graph_the_uds_chain_and_the_floor() {
    let _serial = serial();
    build_binaries();
    let shm_before = lodestar_node::domain::shm_files_with_prefix("lodestar_");
    let out = std::env::temp_dir().join(format!("lodestar-bench-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let rate = 200.0;
    let run = std::process::Command::new(bin_dir().join("lodestar"))
        .args([
            "bench",
            "--rate",
            "200",
            "--duration",
            "1",
            "--rounds",
            "1",
            "--json",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run lodestar bench");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "lodestar bench failed:\n{stderr}");
    let stdout = String::from_utf8_lossy(&run.stdout);
    let last = stdout.lines().last().expect("output");
    let v: serde_json::Value = serde_json::from_str(last).expect("the last line is JSON");
    let runs = v["runs"].as_array().expect("runs");
    let transports: Vec<&str> = runs
        .iter()
        .filter_map(|r| r["transport"].as_str())
        .collect();
    assert_eq!(transports, ["iceoryx2", "uds-bincode"], "{last}");
    let stages = [
        "scan",
        "landmarks",
        "orientation",
        "controller",
        "motor-bridge",
    ];
    for r in runs {
        let t = r["transport"].as_str().unwrap();
        assert_eq!(r["hops"], 4, "{t}");
        assert_eq!(r["rate_hz"], rate, "{t}");
        assert_eq!(
            (r["beams"].as_u64(), r["subscribers"].as_u64()),
            (Some(1024), Some(1))
        );
        assert_eq!(r["pin"], "same", "{t}");
        assert_eq!(r["sched"], "slices", "{t}: the default policy");
        // 1 s at 200 Hz after the warm-up, every command measured, none lost.
        let samples = r["samples"].as_u64().unwrap();
        assert!((150..=210).contains(&samples), "{t}: {samples} samples");
        assert_eq!(r["dropped"], 0, "{t}");
        let e2e = &r["e2e_ns"];
        let (p50, p99, max) = (
            e2e["p50"].as_u64(),
            e2e["p99"].as_u64(),
            e2e["max"].as_u64(),
        );
        assert!(
            matches!((p50, p99, max), (Some(a), Some(b), Some(c)) if 0 < a && a <= b && b <= c),
            "{t}: {e2e}"
        );
        let hops = r["per_hop_ns"].as_array().unwrap();
        assert_eq!(hops.len(), 4, "{t}");
        if t == "iceoryx2" {
            // The graph's hops are named after its processes.
            for (k, h) in hops.iter().enumerate() {
                assert_eq!(
                    (h["from"].as_str(), h["to"].as_str()),
                    (Some(stages[k]), Some(stages[k + 1]))
                );
            }
        }
        // End to end is the sum of the hops, sample by sample, so its median is at least the
        // largest hop's.
        let largest = hops.iter().filter_map(|h| h["p50"].as_u64()).max().unwrap();
        assert!(p50.unwrap() >= largest, "{t}: e2e p50 below a hop's");
        // Every stage stamped its work, so every hop and the whole path split into wake-ups
        // and work: each part is measured, and neither part's median exceeds the whole's by
        // more than the histograms' rounding (each part is at most the whole, sample by
        // sample).
        let part = |v: &serde_json::Value, k: &str| v[k]["p50"].as_u64();
        let within = |a: u64, b: u64| a <= b + b / 100 + 1;
        for h in hops {
            let (whole, wake, work) = (h["p50"].as_u64(), part(h, "wakeup_ns"), part(h, "work_ns"));
            assert!(
                matches!((whole, wake, work), (Some(a), Some(w), Some(k)) if w > 0 && k > 0 && within(w, a) && within(k, a)),
                "{t}: hop split {h}"
            );
        }
        let (wake, work) = (part(r, "wakeup_ns"), part(r, "work_ns"));
        assert!(
            matches!((wake, work), (Some(w), Some(k)) if w > 0 && k > 0 && within(w, p50.unwrap()) && within(k, p50.unwrap())),
            "{t}: e2e split {} {}",
            r["wakeup_ns"],
            r["work_ns"]
        );
    }
    assert!(
        v["floor_one_way_ns"]["p50"].as_u64().is_some_and(|f| f > 0),
        "{last}"
    );
    // The machine the figures come from, in the JSON and on the table's first line.
    let m = &v["machine"];
    assert!(
        m["cpus"].as_u64().is_some_and(|n| n >= 1)
            && m["cpu_model"].is_string()
            && m["virtualized"].is_boolean()
            && m["kernel"].as_str().is_some_and(|k| !k.is_empty()),
        "{m}"
    );
    // The folder of the binaries that ran: the lodestar under test's own (both resolved from
    // the running executables, so both canonical).
    assert_eq!(
        m["binaries"].as_str().map(std::path::PathBuf::from),
        Some(bin_dir()),
        "{m}"
    );
    assert!(
        stdout.lines().any(|l| l.starts_with("machine: ")),
        "no machine line:\n{stdout}"
    );
    // The table shows the split too.
    assert!(
        stdout.lines().any(|l| l.starts_with("  wake-ups")) && stdout.contains("(wake-up p50 "),
        "no split in the table:\n{stdout}"
    );
    let svg = std::fs::read_to_string(out.join("bench.svg")).expect("bench.svg written");
    assert!(svg.contains("<svg"), "not an SVG");
    // The round's graph carries the slices of the data path (as the shipped graphs do).
    let toml = std::fs::read_to_string(out.join("round-1").join("bench.toml")).expect("graph");
    assert!(toml.contains("slice_us = 550"), "{toml}");
    let shm_after = lodestar_node::domain::shm_files_with_prefix("lodestar_");
    let new: Vec<_> = shm_after
        .iter()
        .filter(|f| !shm_before.contains(f))
        .collect();
    assert!(new.is_empty(), "left in /dev/shm: {new:?}");
    let _ = std::fs::remove_dir_all(&out);
}

/// A graph file (in the temp dir) of one motor bridge whose `[[process]]` table also has the
/// line `key_line`; graph name `name`.
fn bridge_graph(name: &str, key_line: &str) -> std::path::PathBuf {
    let graph = std::env::temp_dir().join(format!("lodestar-{name}-{}.toml", std::process::id()));
    std::fs::write(
        &graph,
        format!(
            "[graph]\nname = \"{name}\"\n\n[[process]]\nid = \"bridge\"\n\
             binary = \"lodestar-motor-bridge\"\n\
             subscribes = [\"lodestar/operator/command\"]\n\
             publishes = [\"lodestar/motor/wheel_cmd\"]\n{key_line}\n"
        ),
    )
    .unwrap();
    graph
}

#[test]
fn rt_priority_runs_the_process_under_sched_fifo_or_refuses_to_start() {
    let _serial = serial();
    let graph = bridge_graph("rt", "rt_priority = 21");
    let prefix = unique_prefix("rt");
    let permitted = lodestar_node::sys::probe_fifo(21).is_ok();
    let run = Launch::start(graph.to_str().unwrap(), &["--timeout", "20"], &prefix);
    if permitted {
        let pid = run
            .child_pid("bridge", Duration::from_secs(30))
            .expect("bridge started");
        run.wait_line("started bridge (pid", Duration::from_secs(5))
            .filter(|l| l.contains("SCHED_FIFO 21"))
            .expect("the launcher says so");
        assert_eq!(lodestar_node::sys::rt_priority_of(pid).unwrap(), Some(21));
        signal(run.pid(), lodestar_node::sys::SIGINT);
        let f = run.finish(Duration::from_secs(30));
        assert_eq!(f.status.code(), Some(130), "{}", f.stderr_text());
        assert!(!alive(pid), "bridge still running");
    } else {
        let f = run.finish(Duration::from_secs(30));
        let err = f.stderr_text();
        assert_eq!(f.status.code(), Some(1), "{err}");
        assert!(
            err.contains("cannot set rt_priority 21 (SCHED_FIFO)") && err.contains("CAP_SYS_NICE"),
            "{err}"
        );
    }
    let left = lodestar_node::domain::shm_files_with_prefix(&prefix);
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    let _ = std::fs::remove_file(&graph);
}

#[test]
fn slice_us_gives_the_process_its_time_slice() {
    let _serial = serial();
    let graph = bridge_graph("slice", "slice_us = 300");
    let prefix = unique_prefix("slice");
    let slices = lodestar_node::sys::probe_slice();
    let run = Launch::start(graph.to_str().unwrap(), &["--timeout", "20"], &prefix);
    let pid = run
        .child_pid("bridge", Duration::from_secs(30))
        .expect("bridge started");
    let started = run
        .wait_line("started bridge (pid", Duration::from_secs(5))
        .expect("the launcher says so");
    assert_eq!(started.contains("slice 300 µs"), slices, "{started}");
    let slice = lodestar_node::sys::slice_of(pid).unwrap();
    if slices {
        assert_eq!(slice, Some(300));
    } else {
        assert_ne!(slice, Some(300));
    }
    signal(run.pid(), lodestar_node::sys::SIGINT);
    let f = run.finish(Duration::from_secs(30));
    assert_eq!(f.status.code(), Some(130), "{}", f.stderr_text());
    assert_eq!(
        f.stderr_text().contains("slice_us ignored"),
        !slices,
        "warned (and run) only without custom slices: {}",
        f.stderr_text()
    );
    assert!(!alive(pid), "bridge still running");
    let left = lodestar_node::domain::shm_files_with_prefix(&prefix);
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    let _ = std::fs::remove_file(&graph);
}
