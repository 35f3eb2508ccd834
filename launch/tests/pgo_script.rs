//! The profile-guided build's scripts, where they stop before building: `launch/pgo`'s usage
//! and its refusal of unknown options, and `launch/bench --pgo` without the build (copies of
//! the two scripts in an empty folder, so that the answer does not depend on whether this
//! checkout has run `launch/pgo`). The build itself takes 15-35 min and is measured, not tested
//! (README, "Profile-guided build").

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn launch_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn run(script: &Path, args: &[&str]) -> Output {
    Command::new("bash")
        .arg(script)
        .args(args)
        .output()
        .expect("bash runs")
}

#[test]
fn pgo_prints_its_usage_and_refuses_unknown_options() {
    let script = launch_dir().join("pgo");
    let help = run(&script, &["--help"]);
    assert!(help.status.success(), "{help:?}");
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        text.contains("./launch/bench --pgo") && text.contains("llvm-tools"),
        "{text}"
    );
    let bad = run(&script, &["--rate", "10"]);
    assert_eq!(bad.status.code(), Some(2), "{bad:?}");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("unknown option") && err.contains("--rate"),
        "{err}"
    );
}

#[test]
fn bench_pgo_without_the_build_says_how_to_make_it() {
    let tmp = std::env::temp_dir().join(format!("lodestar-pgo-test-{}", std::process::id()));
    let launch = tmp.join("launch");
    std::fs::create_dir_all(&launch).unwrap();
    for name in ["bench", "pgo"] {
        std::fs::copy(launch_dir().join(name), launch.join(name)).unwrap();
    }
    let script = launch.join("bench");
    let out = run(&script, &["--rate", "10", "--pgo"]);
    let _ = std::fs::remove_dir_all(&tmp);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--pgo") && err.contains("./launch/pgo"),
        "{err}"
    );
}
