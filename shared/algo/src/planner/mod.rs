//! Balkcom–Mason time-optimal trajectories for a bounded-wheel-speed differential drive
//! (filled in by issue 2 §4).
