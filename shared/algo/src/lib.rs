//! # lodestar-algo
//!
//! The pure algorithm library of lodestar: everything that the processes, the experiments and the
//! CLI compute, with no I/O and no wall clock. Every function here works in the **paper's frames**
//! (see [`geometry`]); user-facing code converts to REP-103 at one boundary,
//! [`geometry::frames`].
//!
//! # Layout
//! - [`geometry`]: angles, poses, the world ↔ reduced transforms (paper Eq. 2–6), exact DDR
//!   integration, and the paper ↔ REP-103 frame conversions.
//! - [`profile`]: the robot profile (the Pioneer P3-DX by default), kept in one file.
//! - [`planner`]: Balkcom–Mason time-optimal trajectories.
//! - [`estimator`]: θ from landmark readings (paper Section 6.1), or from odometry.
//! - [`control`]: the straight-line and rotation controllers (Section 7), references, executor.
//! - [`sim`]: the simulated base: exact kinematics, disturbances, encoder odometry.
//! - [`mission`]: the in-process mission runner (plan → references → closed loop).
//! - [`laser`]: two simulated URG-04LX scanners and a world to ray-cast.
//! - [`detector`]: the cylinder landmark detector and tracker (Section 9).
#![forbid(unsafe_code)]

pub mod control;
pub mod detector;
pub mod estimator;
pub mod geometry;
pub mod laser;
pub mod mission;
pub mod planner;
pub mod profile;
pub mod sim;
