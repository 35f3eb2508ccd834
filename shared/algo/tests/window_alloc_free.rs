//! The window heading estimator's update is allocation-free: a counting global allocator
//! (counting only on the measuring thread) runs many updates — noisy readings, lost readings,
//! an outlier, a window restart, missing odometry — through both entry points and the
//! [`Estimator`] enum, and asserts that nothing allocates.

use lodestar_algo::estimator::{
    Estimator, HeadingSource, MAX_WINDOW, WindowConfig, WindowEstimator,
};
use lodestar_algo::geometry::{Pose, Reduced, World, integrate, world_to_reduced};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::f64::consts::FRAC_PI_2;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn bump() {
    // `try_with`: the allocator may run while thread locals are being torn down.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: every call forwards to `System` unchanged; the counter is a thread-local `Cell` with a
// const initialiser (no allocation, no reentrancy).
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|on| on.set(true));
    f();
    COUNTING.with(|on| on.set(false));
    COUNT.with(Cell::get)
}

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
