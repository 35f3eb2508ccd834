//! Clocks. Every stamp a process writes comes from a [`Clock`]: `CLOCK_MONOTONIC` in real time
//! ([`MonotonicClock`], comparable across processes of one machine), the simulated clock in
//! lockstep ([`SimClock`], advanced by the simulator's stamps as they arrive).

use std::cell::Cell;
use std::time::Instant;

/// A source of nanosecond stamps.
pub trait Clock {
    /// Now, in nanoseconds.
    fn now_ns(&self) -> u64;
}

/// `CLOCK_MONOTONIC` (real-time runs).
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        lodestar_msgs::monotonic_now_ns()
    }
}

/// The simulated clock of a lockstep run: it stands still until [`SimClock::observe`] moves it
/// (never backwards) to the simulated time of a received sample, or the simulator
/// [`set`](SimClock::set)s it.
#[derive(Debug, Default)]
pub struct SimClock {
    now_ns: Cell<u64>,
}

impl SimClock {
    /// A simulated clock at `start_ns`.
    pub fn new(start_ns: u64) -> Self {
        Self {
            now_ns: Cell::new(start_ns),
        }
    }

    /// Moves the clock to `stamp_ns` if that is later than now.
    pub fn observe(&self, stamp_ns: u64) {
        if stamp_ns > self.now_ns.get() {
            self.now_ns.set(stamp_ns);
        }
    }

    /// Sets the clock (the simulator owns simulated time).
    pub fn set(&self, now_ns: u64) {
        self.now_ns.set(now_ns);
    }
}

impl Clock for SimClock {
    fn now_ns(&self) -> u64 {
        self.now_ns.get()
    }
}

/// The clock of a process: monotonic in real time, simulated in lockstep.
#[derive(Debug)]
pub enum RunClock {
    /// Real time.
    Monotonic(MonotonicClock),
    /// Lockstep.
    Sim(SimClock),
}

impl RunClock {
    /// The clock for a run: simulated when `lockstep`.
    pub fn for_run(lockstep: bool) -> Self {
        if lockstep {
            RunClock::Sim(SimClock::new(0))
        } else {
            RunClock::Monotonic(MonotonicClock)
        }
    }

    /// In lockstep, moves the clock forward to `stamp_ns`; no-op in real time.
    pub fn observe(&self, stamp_ns: u64) {
        if let RunClock::Sim(c) = self {
            c.observe(stamp_ns);
        }
    }
}

impl Clock for RunClock {
    fn now_ns(&self) -> u64 {
        match self {
            RunClock::Monotonic(c) => c.now_ns(),
            RunClock::Sim(c) => c.now_ns(),
        }
    }
}

/// `CLOCK_MONOTONIC` nanoseconds of an `Instant` (both are `CLOCK_MONOTONIC` on Linux; the
/// offset is read now).
pub fn instant_ns(t: Instant) -> u64 {
    let (now_i, now_ns) = (Instant::now(), lodestar_msgs::monotonic_now_ns());
    match now_i.checked_duration_since(t) {
        Some(ago) => now_ns.saturating_sub(ago.as_nanos() as u64),
        None => now_ns.saturating_add(t.duration_since(now_i).as_nanos() as u64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_only_moves_forward() {
        let c = SimClock::new(10);
        c.observe(5);
        assert_eq!(c.now_ns(), 10);
        c.observe(20);
        assert_eq!(c.now_ns(), 20);
        c.set(3);
        assert_eq!(c.now_ns(), 3);
    }

    #[test]
    fn run_clock_follows_the_mode() {
        let sim = RunClock::for_run(true);
        sim.observe(42);
        assert_eq!(sim.now_ns(), 42);
        let real = RunClock::for_run(false);
        real.observe(42);
        assert!(
            real.now_ns() > 42,
            "monotonic time since boot is far past 42 ns"
        );
    }
}
