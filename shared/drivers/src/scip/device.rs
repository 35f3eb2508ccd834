//! [`UrgDevice`]: a URG that recovers by itself — restarts the session after a timeout (the
//! sensor came back), reopens the port after it disappeared, and checks that the unit it finds is
//! the expected one (by serial number).

use super::session::{UrgConfig, UrgError, UrgScan, UrgSession};
use crate::transport::{Link, TransportError, after};
use std::time::{Duration, Instant};

/// Opens the link of a sensor; called again for every reopening.
pub type UrgOpener<L> = Box<dyn FnMut() -> Result<L, TransportError> + Send>;

/// Errors of a [`UrgDevice`].
#[derive(Debug, thiserror::Error)]
pub enum UrgDeviceError {
    /// The session failed (it will be restarted or the port reopened on the next call).
    #[error(transparent)]
    Session(#[from] UrgError),
    /// The port could not be opened (it will be retried).
    #[error(transparent)]
    Open(#[from] TransportError),
    /// The port holds another unit than the expected one (device order changed).
    #[error("expected sensor {expected:?}, found {found:?}")]
    WrongSensor {
        /// The configured serial.
        expected: String,
        /// The serial found.
        found: String,
    },
    /// Waiting before the next recovery attempt.
    #[error("sensor unavailable, retrying")]
    Unavailable,
}

/// A self-recovering URG: every call returns within about `scan_timeout + reply_timeouts`.
pub struct UrgDevice<L: Link> {
    open: UrgOpener<L>,
    cfg: UrgConfig,
    expected_serial: Option<String>,
    session: Option<UrgSession<L>>,
    needs_restart: bool,
    retry_at: Instant,
    /// Wait between two recovery attempts.
    pub retry_period: Duration,
    /// Successful start-ups so far.
    pub startups: u64,
}

impl<L: Link> UrgDevice<L> {
    /// A device; nothing is opened until the first [`UrgDevice::next_scan`].
    /// `expected_serial`: refuse a unit with another serial number.
    pub fn new(open: UrgOpener<L>, cfg: UrgConfig, expected_serial: Option<String>) -> Self {
        Self {
            open,
            cfg,
            expected_serial,
            session: None,
            needs_restart: false,
            retry_at: Instant::now(),
            retry_period: Duration::from_millis(500),
            startups: 0,
        }
    }

    /// Whether a session is acquiring.
    pub fn is_up(&self) -> bool {
        self.session.is_some() && !self.needs_restart
    }

    /// The serial number of the unit, once started.
    pub fn serial(&self) -> Option<&str> {
        self.session.as_ref().and_then(|s| s.serial())
    }

    /// The next scan, recovering as needed. On `Err` the caller just calls again (typically
    /// publishing the sweep with this unit marked missing meanwhile).
    pub fn next_scan(&mut self) -> Result<UrgScan, UrgDeviceError> {
        if self.session.is_none() || self.needs_restart {
            self.recover()?;
        }
        let Some(s) = self.session.as_mut() else {
            return Err(UrgDeviceError::Unavailable);
        };
        match s.next_scan() {
            Ok(scan) => Ok(scan),
            Err(e) => {
                match &e {
                    // The link is gone: reopen later.
                    UrgError::Io(_) | UrgError::Closed => self.session = None,
                    // No answer: restart on the same link later.
                    _ if e.needs_restart() => self.needs_restart = true,
                    _ => {}
                }
                if self.session.is_none() || self.needs_restart {
                    self.retry_at = after(self.retry_period);
                }
                Err(e.into())
            }
        }
    }

    fn recover(&mut self) -> Result<(), UrgDeviceError> {
        let now = Instant::now();
        if now < self.retry_at {
            std::thread::sleep((self.retry_at - now).min(self.cfg.scan_timeout));
            if Instant::now() < self.retry_at {
                return Err(UrgDeviceError::Unavailable);
            }
        }
        self.retry_at = after(self.retry_period);
        let result = match self.session.as_mut() {
            Some(s) => s.restart(),
            None => {
                let link = (self.open)()?;
                let mut s = UrgSession::new(link, self.cfg.clone());
                let r = s.restart();
                self.session = Some(s);
                r
            }
        };
        if let Err(e) = result {
            self.needs_restart = true;
            if matches!(e, UrgError::Io(_) | UrgError::Closed) {
                self.session = None;
            }
            return Err(e.into());
        }
        self.needs_restart = false;
        self.startups += 1;
        if let (Some(want), Some(found)) = (&self.expected_serial, self.serial())
            && want != found
        {
            let err = UrgDeviceError::WrongSensor {
                expected: want.clone(),
                found: found.to_owned(),
            };
            if let Some(s) = self.session.as_mut() {
                let _ = s.stop();
            }
            self.session = None;
            return Err(err);
        }
        Ok(())
    }

    /// Stops acquisition (`QT`).
    pub fn stop(&mut self) {
        if let Some(mut s) = self.session.take() {
            let _ = s.stop();
        }
    }
}
