//! `lodestar experiment` through the built binary: the JSON schema of `table1`, byte-identical
//! reruns, and exit code 2 on bad arguments.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn lodestar(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lodestar"))
        .args(args)
        .output()
        .expect("run lodestar")
}

/// A fresh directory under cargo's per-target temporary directory.
fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("experiment_cli_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn svgs(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "svg"))
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();
    v.sort();
    v
}

const COLUMNS: [&str; 10] = [
    "open_G",
    "open_P",
    "open_C",
    "closed_ND",
    "closed_G",
    "closed_P",
    "closed_C",
    "closed_G_NM",
    "closed_P_NM",
    "closed_C_NM",
];
const KEYS: [&str; 7] = [
    "mse_ex",
    "mse_ey",
    "te_xy",
    "mse_exr",
    "mse_eyr",
    "te_xryr",
    "mse_etheta",
];

#[test]
fn table1_json_schema() {
    let dir = out_dir("schema");
    let o = lodestar(&[
        "experiment",
        "table1",
        "--json",
        "--trials",
        "3",
        "--seed",
        "5",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    let cols = v["columns"].as_object().expect("columns object");
    assert_eq!(cols.len(), COLUMNS.len());
    for c in COLUMNS {
        let col = cols[c].as_object().unwrap_or_else(|| panic!("column {c}"));
        assert_eq!(col.len(), KEYS.len(), "{c}: {col:?}");
        for k in KEYS {
            let x = col[k].as_f64().unwrap_or_else(|| panic!("{c}.{k}"));
            assert!(x.is_finite() && x >= 0.0, "{c}.{k} = {x}");
        }
    }
    for d in ["G", "P", "C"] {
        let open = v["columns"][format!("open_{d}")]["te_xryr"]
            .as_f64()
            .unwrap();
        let closed = v["columns"][format!("closed_{d}")]["te_xryr"]
            .as_f64()
            .unwrap();
        assert!(closed < open, "{d}: closed {closed} >= open {open}");
    }
    // The plots were written into --out.
    assert!(!svgs(&dir).is_empty());
}

#[test]
fn same_seed_gives_byte_identical_stdout_and_plots() {
    for name in ["table1", "estimator-rate", "table2", "missions"] {
        let dir = out_dir(&format!("repro_{name}"));
        let args = [
            "experiment",
            name,
            "--trials",
            "2",
            "--seed",
            "9",
            "--out",
            dir.to_str().unwrap(),
        ];
        let a = lodestar(&args);
        assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
        let files_a = svgs(&dir);
        let b = lodestar(&args);
        assert!(b.status.success());
        assert_eq!(a.stdout, b.stdout, "{name}: stdout differs");
        assert_eq!(files_a, svgs(&dir), "{name}: plots differ");
        assert!(!files_a.is_empty(), "{name}: no plots");
        // A piped stderr shows no progress bar.
        assert!(
            a.stderr.is_empty(),
            "{}",
            String::from_utf8_lossy(&a.stderr)
        );
        // Another seed changes the numbers.
        let mut other = args;
        other[5] = "10";
        let c = lodestar(&other);
        assert_ne!(a.stdout, c.stdout, "{name}: seed ignored");
    }
}

#[test]
fn markdown_has_our_numbers_beside_the_papers() {
    let dir = out_dir("markdown");
    let o = lodestar(&[
        "experiment",
        "table1",
        "--trials",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let s = String::from_utf8(o.stdout).unwrap();
    assert!(s.contains("| statistic | open G |"), "{s}");
    // The paper's open-loop C terminal error is printed in parentheses.
    assert!(s.contains("(0.514)"), "{s}");
}

#[test]
fn bad_arguments_exit_with_code_2() {
    let dir = out_dir("bad");
    let d = dir.to_str().unwrap();
    for args in [
        vec!["experiment", "table3", "--out", d],
        vec!["experiment", "table1", "--trials", "0", "--out", d],
        vec!["experiment", "table1", "--trials", "-1", "--out", d],
        vec!["experiment", "table1", "--seed", "x", "--out", d],
        vec!["experiment"],
    ] {
        let o = lodestar(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!err.is_empty(), "{args:?}");
    }
    // --out naming an existing file.
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a_file");
    std::fs::write(&file, b"x").unwrap();
    let o = lodestar(&["experiment", "table1", "--out", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--out"));
    let o = lodestar(&["experiment", "table3", "--out", d]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("unknown experiment") && err.contains("table1"),
        "{err}"
    );
}

#[test]
fn list_names_every_experiment() {
    let o = lodestar(&["experiment", "list"]);
    assert!(o.status.success());
    let s = String::from_utf8(o.stdout).unwrap();
    for n in ["estimator-rate", "table1", "table2", "missions"] {
        assert!(s.contains(n), "{s}");
    }
}
