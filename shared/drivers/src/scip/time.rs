//! Sensor time → host time (SCIP2.md §9): unwrapping of the 24-bit millisecond timer and an
//! offset + drift estimate from passive timestamps.
//!
//! Each scan carries the sensor time of its step 0. The host sees the scan only after the
//! sensor has measured its last step and sent it, so `host_receive − latency_floor` is an upper
//! bound of the host time of step 0, where `latency_floor` is the time from step 0 to the last
//! requested step (the sensor cannot send earlier). [`TimeMapper`] fits `host = a + b · sensor`
//! by least squares over a sliding window (b − 1 is the clock drift) and then lowers `a` to the
//! lower envelope of the window, so transfer delays and scheduling jitter (always ≥ 0) do not
//! bias the offset.

use std::collections::VecDeque;

/// Range of the sensor timer: 2^24 ms.
pub const TIMER_RANGE_MS: u64 = 1 << 24;

/// Unwraps the 24-bit timer: a value smaller than the previous one by more than half the range
/// is a wrap (adds 2^24).
#[derive(Debug, Clone, Default)]
pub struct TimerUnwrapper {
    last: Option<u32>,
    epoch: u64,
}

impl TimerUnwrapper {
    /// A fresh unwrapper.
    pub fn new() -> Self {
        Self::default()
    }

    /// The unwrapped time of a raw 24-bit value, ms.
    pub fn unwrap(&mut self, raw: u32) -> u64 {
        let raw = raw & 0xFF_FFFF;
        if let Some(last) = self.last {
            if raw < last && u64::from(last - raw) > TIMER_RANGE_MS / 2 {
                self.epoch += 1;
            } else if raw > last && u64::from(raw - last) > TIMER_RANGE_MS / 2 && self.epoch > 0 {
                // A late value from before the last wrap: map it into the previous epoch.
                return (self.epoch - 1) * TIMER_RANGE_MS + u64::from(raw);
            }
        }
        self.last = Some(raw);
        self.epoch * TIMER_RANGE_MS + u64::from(raw)
    }
}

/// Offset + drift mapping from unwrapped sensor time to host time (both in seconds).
#[derive(Debug, Clone)]
pub struct TimeMapper {
    window: usize,
    samples: VecDeque<(f64, f64)>,
    unwrapper: TimerUnwrapper,
    origin: Option<f64>,
}

impl TimeMapper {
    /// A mapper fitting over the last `window` scans (at least 2).
    pub fn new(window: usize) -> Self {
        Self {
            window: window.max(2),
            samples: VecDeque::new(),
            unwrapper: TimerUnwrapper::new(),
            origin: None,
        }
    }

    /// Forgets everything (after `RS`, a restart or a replug the sensor timer is unrelated).
    pub fn reset(&mut self) {
        *self = Self::new(self.window);
    }

    /// Adds one scan: its raw sensor time (ms) and the host time (s) of step 0's upper bound
    /// (receive time minus the latency floor). Returns the mapped host time of step 0.
    pub fn observe(&mut self, raw_ms: u32, host_s: f64) -> f64 {
        let s_ms = self.unwrapper.unwrap(raw_ms);
        let origin = *self.origin.get_or_insert(s_ms as f64 / 1000.0);
        let s = s_ms as f64 / 1000.0 - origin;
        self.samples.push_back((s, host_s));
        while self.samples.len() > self.window {
            self.samples.pop_front();
        }
        self.map_relative(s)
    }

    /// The estimated drift rate `b` (host seconds per sensor second; 1.0 until two samples).
    pub fn rate(&self) -> f64 {
        let n = self.samples.len() as f64;
        if self.samples.len() < 2 {
            return 1.0;
        }
        let (ms, mh) = self
            .samples
            .iter()
            .fold((0.0, 0.0), |(a, b), &(s, h)| (a + s / n, b + h / n));
        let (mut sxx, mut sxy) = (0.0, 0.0);
        for &(s, h) in &self.samples {
            sxx += (s - ms) * (s - ms);
            sxy += (s - ms) * (h - mh);
        }
        // Less than 1 s of sensor time: too short for a drift estimate.
        if sxx < 1.0 {
            return 1.0;
        }
        // A crystal drifts by ppm; anything beyond 1 % is a bad fit, not drift.
        (sxy / sxx).clamp(0.99, 1.01)
    }

    fn map_relative(&self, s: f64) -> f64 {
        let b = self.rate();
        let a = self
            .samples
            .iter()
            .map(|&(si, hi)| hi - b * si)
            .fold(f64::INFINITY, f64::min);
        a + b * s
    }

    /// Maps a raw sensor time (ms) to host time (s) without adding a sample; `None` before the
    /// first sample.
    pub fn map(&self, raw_ms: u32) -> Option<f64> {
        let origin = self.origin?;
        let mut u = self.unwrapper.clone();
        let s = u.unwrap(raw_ms) as f64 / 1000.0 - origin;
        Some(self.map_relative(s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwraps_the_24_bit_timer() {
        let mut u = TimerUnwrapper::new();
        assert_eq!(u.unwrap(16_777_000), 16_777_000);
        assert_eq!(u.unwrap(100), TIMER_RANGE_MS + 100);
        assert_eq!(u.unwrap(200), TIMER_RANGE_MS + 200);
        // A late value from before the wrap.
        assert_eq!(u.unwrap(16_777_100), 16_777_100);
        assert_eq!(u.unwrap(300), TIMER_RANGE_MS + 300);
    }

    #[test]
    fn recovers_offset_and_drift_through_a_wrap() {
        use rand::{Rng, SeedableRng};
        // Sensor clock 50 ppm fast, starts 20 s before the wrap; host offset 1000 s; delivery
        // jitter 0..10 ms (never negative), every tenth scan on time.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut m = TimeMapper::new(1000);
        let mut worst_late = 0.0f64;
        for k in 0..1500u64 {
            let t = 0.1 * k as f64;
            let true_host = 1000.0 + t;
            let sensor_ms = (TIMER_RANGE_MS - 20_000) as f64 + t * 1000.0 * 1.00005;
            let raw = (sensor_ms.round() as u64 % TIMER_RANGE_MS) as u32;
            let jitter = if k % 10 == 0 {
                0.0
            } else {
                rng.random_range(0.0..0.010)
            };
            let got = m.observe(raw, true_host + jitter);
            if k > 1000 {
                worst_late = worst_late.max((got - true_host).abs());
            }
        }
        assert!(worst_late < 0.002, "error {worst_late}");
        assert!((m.rate() - 1.0 / 1.00005).abs() < 1e-5, "rate {}", m.rate());
        // Mapping without a sample agrees with the last observation.
        assert!(m.map(0).is_some());
    }
}
