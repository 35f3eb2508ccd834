//! criterion benchmarks of the per-sample work of each stage of `lodestar bench`'s pipeline
//! (the same code the graph's services and the UDS chain's stages run, `lodestar_bench::work`),
//! on the bench source's sweep: the compute part of each hop, to set beside the hop latencies
//! and the wake-up floor.
//!
//! `cargo bench -p lodestar-bench --bench stage_work -- --warm-up-time 1 --measurement-time 3`
//!
//! - `landmarks/{256,1024,2048}`: the copy from the sample, the tracker (gated: the landmark is
//!   tracked from the first scan on; at 256 beams it spans too few beams and is lost in every
//!   scan), the observation filled.
//! - `orientation`: the geometric heading estimator on a detected reading.
//! - `control`: the controller's step on an estimate, the plan made beforehand.
#![allow(missing_docs)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use lodestar_bench::work::{ControlWork, LandmarksWork, OrientationWork, bench_scan};
use lodestar_msgs::{HeadingEstimate, LandmarkObservation, Sample, VelocityCommand};
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("landmarks");
    for beams in [256, 1024, 2048] {
        let mut scan = bench_scan(beams);
        let mut lm = LandmarksWork::new().unwrap();
        let mut obs = LandmarkObservation::ZEROED;
        // One scan before the timed runs, so that the check below holds when a filter skips
        // this size's measurement.
        lm.on_scan(&scan, &mut obs);
        let mut seq = 0u64;
        g.bench_with_input(BenchmarkId::from_parameter(beams), &beams, |b, _| {
            b.iter(|| {
                seq += 1;
                scan.header.seq = seq;
                scan.header.source_stamp_ns = seq * 1_000_000;
                lm.on_scan(black_box(&scan), &mut obs);
                black_box(&obs);
            })
        });
        // At 256 beams (0.94° apart) the 0.2 m cylinder at 2.2 m spans about 5 beams, too few
        // for the detector: every scan is a loss there, in the graph as here.
        assert!(
            beams < 1024 || obs.status == u8::from(lodestar_msgs::LandmarkStatus::Detected),
            "the bench sweep's landmark must be detected at {beams} beams: {} {}",
            obs.status,
            obs.lost_reason
        );
    }
    g.finish();

    // A detected reading of the 1024-beam sweep, as the orientation stage receives it.
    let scan = bench_scan(1024);
    let mut lm = LandmarksWork::new().unwrap();
    let mut obs = LandmarkObservation::ZEROED;
    lm.on_scan(&scan, &mut obs);
    let mut or = OrientationWork::new().unwrap();
    let mut est = HeadingEstimate::ZEROED;
    c.bench_function("orientation", |b| {
        b.iter(|| {
            or.on_observation(black_box(&obs), &mut est);
            black_box(&est);
        })
    });

    let mut ct = ControlWork::new().unwrap();
    let mut cmd = VelocityCommand::ZEROED;
    ct.on_estimate(&est, &mut cmd);
    assert!(
        ct.has_plan(),
        "the control stage must plan from the reading"
    );
    let mut stamp = est.header.source_stamp_ns;
    c.bench_function("control", |b| {
        b.iter(|| {
            stamp += 1_000_000;
            est.header.source_stamp_ns = stamp;
            ct.on_estimate(black_box(&est), &mut cmd);
            black_box(&cmd);
        })
    });
}

criterion_group!(stage_work, benches);
criterion_main!(stage_work);
