//! # lodestar-drivers
//!
//! Device protocols of the real robot, with emulators that speak them (issue 7):
//!
//! - [`scip`]: the Hokuyo URG-04LX laser range finder over SCIP 2.0 — codec,
//!   [`scip::UrgSession`] / [`scip::UrgDevice`], the merge of the units into one sweep by serial
//!   number ([`scip::SweepMerger`]), and a pty emulator ([`scip::emulator`]).
//! - [`arcos`]: the Pioneer P3-DX base over ARCOS — codec, SIP parsing, odometry in REP-103,
//!   [`arcos::ArcosSession`] / [`arcos::ArcosBridge`] with the watchdog pulse and safe stops, and
//!   a TCP/pty emulator ([`arcos::emulator`]).
//! - [`transport`]: serial ports, TCP and pseudo-terminals behind one [`transport::Link`] trait.
//!
//! # Frames
//! Every value that leaves this crate is REP-103 (x forward, y left, yaw CCW). The URG's own
//! angle convention (CCW from the sensor's front, SCIP2.md §6) and ARCOS's odometry frame (x
//! forward, y left, θ CCW, ARCOS.md §5–§6) already are REP-103, so at those boundaries only units
//! change. The emulators integrate motion with `lodestar_algo::geometry::integrate` in the paper's
//! frames and convert through `lodestar_algo::geometry::frames` only.
//!
//! # Errors and time
//! Bad input is a typed error, never a panic; every wait has a configurable deadline (the
//! defaults follow the specs; tests shorten them).
//!
//! # Using it from the service binaries
//! Scan acquisition (two URGs, identified by serial number):
//! ```no_run
//! use lodestar_algo::{laser::Scan, profile::RobotProfile};
//! use lodestar_drivers::scip::{ScanRange, SweepMerger, UrgConfig, UrgDevice};
//! use lodestar_drivers::transport::open_serial;
//!
//! let profile = RobotProfile::p3dx();
//! let mut front = UrgDevice::new(
//!     Box::new(|| open_serial("/dev/ttyACM0", 115_200)),
//!     UrgConfig::default(),
//!     Some("H0614967".into()),
//! );
//! let mut merger = SweepMerger::new(
//!     &profile.lasers,
//!     &[("front", "H0614967"), ("rear", "H1620274")],
//!     ScanRange::URG04LX_FULL,
//! )?;
//! let mut sweep = Scan::new_boxed();
//! if let Ok(scan) = front.next_scan() {
//!     merger.merge(&[&scan], 0.0, &mut sweep)?; // the rear block is marked missing
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//! Motor bridge (serial port or `tcp:HOST:PORT`, e.g. MobileSim on 8101):
//! ```no_run
//! use lodestar_algo::profile::RobotProfile;
//! use lodestar_drivers::arcos::{ArcosBridge, ArcosConfig};
//! use lodestar_drivers::transport::Endpoint;
//! use std::time::Duration;
//!
//! let endpoint = Endpoint::parse("tcp:127.0.0.1:8101", 9600)?;
//! let mut bridge = ArcosBridge::new(
//!     Box::new(move || endpoint.open(Duration::from_secs(1))),
//!     ArcosConfig::from_profile(&RobotProfile::p3dx()),
//! );
//! loop {
//!     if let Ok(Some(odometry)) = bridge.poll(Duration::from_millis(20)) {
//!         let _ = odometry.pose; // REP-103, start frame
//!     }
//!     let _ = bridge.set_velocity(0.2, 0.0); // from the controller's latest command
//! #   break;
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod arcos;
pub mod scip;
pub mod transport;
