//! The window heading estimator's update is allocation-free: a counting global allocator
//! (counting only on the measuring thread) runs many updates — noisy readings, lost readings,
//! an outlier, a window restart, missing odometry — through both entry points and the
//! [`Estimator`] enum, and asserts that nothing allocates.

use lodestar_algo::estimator::{
    Estimator, HeadingSource, MAX_WINDOW, WindowConfig, WindowEstimator,
};
use lodestar_algo::geometry::{Pose, Reduced, World, integrate, world_to_reduced};
use lodestar_testkit::{CountingAlloc, allocations};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::f64::consts::FRAC_PI_2;

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn window_updates_do_not_allocate() {
    // Inputs prepared before counting.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let l = World::new(1.0, 2.0);
    let (mut q, mut odom) = (Pose::START, Pose::START);
    let mut inputs = Vec::with_capacity(400);
    for k in 0..400 {
        let (v, w) = (
            0.3 + 0.2 * (0.1 * k as f64).sin(),
            0.5 * (0.05 * k as f64).cos(),
        );
        q = integrate(&q, v, w, 0.1);
        odom = integrate(&odom, v * 1.02, w + 0.01, 0.1);
        let mut r = world_to_reduced(&q, l);
        r.x_m += 0.002 * rng.sample::<f64, _>(StandardNormal);
        r.y_m += 0.002 * rng.sample::<f64, _>(StandardNormal);
        match k % 97 {
            10 => r.x_m += 0.5, // an outlier
            20 | 21 => r = Reduced::new(f64::NAN, f64::NAN),
            _ => {}
        }
        let mut o = odom;
        if k % 53 == 30 {
            o.theta_rad = f64::NAN;
        }
        inputs.push((r, o));
    }
    let mut small = WindowEstimator::with_config(WindowConfig {
        window: 2,
        ..WindowConfig::default()
    });
    let mut large = WindowEstimator::with_config(WindowConfig {
        window: MAX_WINDOW,
        ..WindowConfig::default()
    });
    let mut heading_only = WindowEstimator::new(FRAC_PI_2);
    let mut via_enum = Estimator::new(HeadingSource::Window, FRAC_PI_2);
    let mut sum = 0.0;
    let n = allocations(|| {
        for (k, &(r, o)) in inputs.iter().enumerate() {
            sum += small.update_pose(r, o).theta_rad;
            sum += large.update_pose(r, o).theta_rad;
            sum += heading_only.update(r, o.theta_rad).theta_rad;
            sum += via_enum.update_pose(r, o).theta_rad;
            if k == 200 {
                large.reset();
            }
        }
    });
    assert_eq!(n, 0, "{n} allocations");
    assert!(sum.is_finite());
    assert!(small.rejected() > 0, "the outliers were exercised");
}
