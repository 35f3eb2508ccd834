//! One process of a chain: its place ([`StageSpec`]), the transport-independent work of a source,
//! relay and sink, and the child side of the parent protocol.
//!
//! # Parent protocol (stdin/stdout lines, control path only)
//! A child sets up its endpoints, prints `ready`, and (the source only) waits for a `go` line on
//! stdin. When it is done it prints `done <json>` ([`StageReport`]); a sink first writes its
//! [`Record`]s to [`StageSpec::record_path`] and exits; a producer then waits for its stdin to
//! close ([`await_release`]), which the parent does once every sink has exited. The data path
//! itself never touches these pipes.

use crate::config::Transport;
use crate::payload::{Kind, Payload};
use lodestar_msgs::{Header, MAX_HOPS, NodeRole, monotonic_now_ns};
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Read, Write};
use std::path::PathBuf;

/// `Header::seq` of the stop marker that ends a run (forwarded by every relay).
pub const STOP_SEQ: u64 = u64::MAX;

/// Where one process sits in a chain and what it does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageSpec {
    /// The transport.
    pub transport: Transport,
    /// Links of the main chain.
    pub hops: usize,
    /// Position: 0 = source, `hops` = final sink.
    pub index: usize,
    /// 0 on the main chain; `b >= 1`: extra sink `b` on the first link (then `index == 1`).
    pub branch: usize,
    /// Consumers of the first link.
    pub subscribers: usize,
    /// Beams per scan.
    pub beams: usize,
    /// Source rate, `None` = saturation.
    pub rate_hz: Option<f64>,
    /// Samples the source sends (warm-up included), not counting the stop marker.
    pub samples: u64,
    /// CPU to pin this process to.
    pub cpu: Option<usize>,
    /// iceoryx2 `config.global.prefix` of the run.
    pub prefix: String,
    /// The run's folder: iceoryx2 root path, UDS sockets, sink records.
    pub dir: PathBuf,
    /// iceoryx2 subscriber buffer.
    pub buffer: usize,
}

impl StageSpec {
    /// Whether this process is the source.
    pub fn is_source(&self) -> bool {
        self.index == 0
    }

    /// Whether this process is a sink (the last stage or an extra subscriber).
    pub fn is_sink(&self) -> bool {
        self.index >= self.hops || self.branch > 0
    }

    /// The link this process reads (`None` for the source).
    pub fn input_link(&self) -> Option<usize> {
        self.index.checked_sub(1)
    }

    /// The link this process writes (`None` for sinks).
    pub fn output_link(&self) -> Option<usize> {
        (!self.is_sink()).then_some(self.index)
    }

    /// The stage's name: `scan`, `landmarks`, `orientation`, `control`, `relayN`, the final
    /// sink `motor`; extra sinks `recorder`, `viewer`, `sinkN`.
    pub fn name(&self) -> String {
        stage_name(self.hops, self.index, self.branch)
    }

    /// The (index, branch) of every consumer of `link`.
    pub fn consumers_of(&self, link: usize) -> Vec<(usize, usize)> {
        if link == 0 {
            (0..self.subscribers).map(|b| (1, b)).collect()
        } else {
            vec![(link + 1, 0)]
        }
    }

    /// The role stamped into this stage's hop.
    pub fn role(&self) -> NodeRole {
        match self.index {
            0 => NodeRole::Scan,
            1 => NodeRole::Landmarks,
            2 => NodeRole::Orientation,
            3 => NodeRole::Control,
            _ => NodeRole::Motor,
        }
    }

    /// The sink's record file.
    pub fn record_path(&self) -> PathBuf {
        self.dir
            .join(format!("rec-{}-{}.bin", self.index, self.branch))
    }

    /// The UDS socket of consumer (`index`, `branch`).
    pub fn socket_path(&self, index: usize, branch: usize) -> PathBuf {
        self.dir.join(format!("in-{index}-{branch}.sock"))
    }

    /// Sample type read by this process.
    pub fn input_kind(&self) -> Option<Kind> {
        self.input_link().map(Kind::of_link)
    }

    /// Sample type written by this process.
    pub fn output_kind(&self) -> Option<Kind> {
        self.output_link().map(Kind::of_link)
    }
}

/// The name of stage `index` / `branch` in a chain of `hops` links.
pub fn stage_name(hops: usize, index: usize, branch: usize) -> String {
    const MAIN: [&str; 4] = ["scan", "landmarks", "orientation", "control"];
    const EXTRA: [&str; 3] = ["", "recorder", "viewer"];
    if branch > 0 {
        return EXTRA
            .get(branch)
            .map_or_else(|| format!("sink{branch}"), |s| s.to_string());
    }
    if index >= hops {
        return "motor".to_string();
    }
    MAIN.get(index)
        .map_or_else(|| format!("relay{index}"), |s| s.to_string())
}

/// What a child reports at the end (`done <json>`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    /// The stage's name.
    pub name: String,
    /// Samples sent (stop marker excluded).
    pub sent: u64,
    /// Samples received (stop marker excluded).
    pub received: u64,
    /// Received samples came with strictly increasing upstream `seq` and source stamps.
    pub in_order: bool,
    /// Every received sample's hop stamps never went backwards (receipt included).
    pub stamps_monotonic: bool,
    /// Records a sink could not keep (its buffer was full).
    pub records_lost: u64,
    /// Drains that found samples although no wake-up came (only a missed deadline): lost
    /// wake-ups of the transport (iceoryx2 WaitSet consumers only).
    #[serde(default)]
    pub lost_wakeups: u64,
}

/// One received sample at a sink: the source stamp, the publish stamps and the receipt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Record {
    /// `Header::source_stamp_ns`.
    pub source_ns: u64,
    /// Valid entries of `hops`.
    pub hop_count: u64,
    /// Publish stamps, oldest first.
    pub hops: [u64; MAX_HOPS],
    /// `CLOCK_MONOTONIC` when the sink had the sample (after receive / decode).
    pub recv_ns: u64,
}

/// u64 words per [`Record`] in a record file.
pub const RECORD_WORDS: usize = 3 + MAX_HOPS;

impl Record {
    fn to_words(self) -> [u64; RECORD_WORDS] {
        let mut w = [0u64; RECORD_WORDS];
        w[0] = self.source_ns;
        w[1] = self.hop_count;
        w[2..2 + MAX_HOPS].copy_from_slice(&self.hops);
        w[RECORD_WORDS - 1] = self.recv_ns;
        w
    }

    /// Parses a record file (little-endian u64 words); a truncated tail is ignored.
    pub fn parse_file(bytes: &[u8]) -> Vec<Record> {
        bytes
            .chunks_exact(RECORD_WORDS * 8)
            .map(|c| {
                let mut w = [0u64; RECORD_WORDS];
                for (i, x) in w.iter_mut().enumerate() {
                    let mut b = [0u8; 8];
                    b.copy_from_slice(&c[i * 8..i * 8 + 8]);
                    *x = u64::from_le_bytes(b);
                }
                let mut hops = [0u64; MAX_HOPS];
                hops.copy_from_slice(&w[2..2 + MAX_HOPS]);
                Record {
                    source_ns: w[0],
                    hop_count: w[1].min(MAX_HOPS as u64),
                    hops,
                    recv_ns: w[RECORD_WORDS - 1],
                }
            })
            .collect()
    }

    /// The valid publish stamps.
    pub fn hops(&self) -> &[u64] {
        &self.hops[..(self.hop_count as usize).min(MAX_HOPS)]
    }
}

/// The sink's bookkeeping: preallocated records (no allocation per sample) and order checks.
#[derive(Debug)]
pub struct Recorder {
    records: Vec<Record>,
    report: StageReport,
    last_seq: Option<u64>,
    last_source_ns: u64,
}

impl Recorder {
    /// A recorder with room for `capacity` records.
    pub fn new(name: String, capacity: usize) -> Self {
        Self {
            records: Vec::with_capacity(capacity),
            report: StageReport {
                name,
                in_order: true,
                stamps_monotonic: true,
                ..StageReport::default()
            },
            last_seq: None,
            last_source_ns: 0,
        }
    }

    /// Notes a received sample with header `h`, had at `recv_ns`. Returns `true` for the stop
    /// marker (which is not recorded).
    pub fn record(&mut self, h: &Header, recv_ns: u64) -> bool {
        if h.seq == STOP_SEQ {
            return true;
        }
        self.report.received += 1;
        if self.last_seq.is_some_and(|s| h.seq <= s) || h.source_stamp_ns <= self.last_source_ns {
            self.report.in_order = false;
        }
        self.last_seq = Some(h.seq);
        self.last_source_ns = h.source_stamp_ns;
        let mut prev = h.source_stamp_ns;
        let mut hops = [0u64; MAX_HOPS];
        for (i, hop) in h.hops().iter().enumerate() {
            if hop.stamp_ns < prev {
                self.report.stamps_monotonic = false;
            }
            prev = hop.stamp_ns;
            hops[i] = hop.stamp_ns;
        }
        if recv_ns < prev {
            self.report.stamps_monotonic = false;
        }
        if self.records.len() < self.records.capacity() {
            self.records.push(Record {
                source_ns: h.source_stamp_ns,
                hop_count: h.hops().len() as u64,
                hops,
                recv_ns,
            });
        } else {
            self.report.records_lost += 1;
        }
        false
    }

    /// Writes the records to `path` and returns the report.
    pub fn finish(self, path: &std::path::Path) -> std::io::Result<StageReport> {
        let mut bytes = Vec::with_capacity(self.records.len() * RECORD_WORDS * 8);
        for r in &self.records {
            for w in r.to_words() {
                bytes.extend_from_slice(&w.to_le_bytes());
            }
        }
        std::fs::write(path, bytes)?;
        Ok(self.report)
    }
}

/// A relay's work on one input: read it, fill the output, then stamp the output's header last
/// (so the hop includes the work). `seq` is this relay's own sequence number.
pub fn relay<In: Payload, Out: Payload>(input: &In, out: &mut Out, seq: u64, role: NodeRole) {
    let up = *input.sample_header();
    let digest = input.digest();
    out.fill(digest);
    let seq = if up.seq == STOP_SEQ { STOP_SEQ } else { seq };
    *out.sample_header_mut() = Header::derive_from(&up, seq, role, monotonic_now_ns());
}

/// The source's pacing: absolute deadlines `start + i / rate` (none at saturation).
#[derive(Debug, Clone, Copy)]
pub struct Pacer {
    start_ns: u64,
    period_ns: Option<f64>,
}

impl Pacer {
    /// Starts now at `rate_hz` (`None`: saturation).
    pub fn start(rate_hz: Option<f64>) -> Self {
        Self {
            start_ns: monotonic_now_ns(),
            period_ns: rate_hz.map(|h| 1e9 / h),
        }
    }

    /// Blocks (clock_nanosleep, absolute) until sample `i` is due.
    pub fn wait_for(&self, i: u64) {
        if let Some(p) = self.period_ns {
            crate::sys::sleep_until_ns(self.start_ns + (p * i as f64) as u64);
        }
    }
}

/// Prints `ready` and flushes.
pub fn announce_ready() -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready")?;
    out.flush()
}

/// Blocks until the parent writes `go` (the source only). EOF or anything else is an error.
pub fn await_go() -> std::io::Result<()> {
    let mut line = String::new();
    std::io::stdin().lock().read_line(&mut line)?;
    if line.trim() == "go" {
        Ok(())
    } else {
        Err(std::io::Error::new(
            std::io::ErrorKind::UnexpectedEof,
            "parent went away before go",
        ))
    }
}

/// Blocks until the parent closes stdin (a producer lingers after its stop marker so that its
/// ports, and with them the iceoryx2 connections holding the last samples, outlive every
/// consumer's last receive: a publisher that goes away before a slow subscriber connected
/// takes the undelivered samples with it).
pub fn await_release() {
    let mut sink = Vec::new();
    let _ = std::io::stdin().lock().read_to_end(&mut sink);
}

/// Ends a stage while its ports are still open: prints `done <json>`, then a producer waits
/// for its release ([`await_release`]).
pub fn finish(spec: &StageSpec, report: StageReport) -> std::io::Result<StageReport> {
    announce_done(&report)?;
    if !spec.is_sink() {
        await_release();
    }
    Ok(report)
}

/// Prints `done <json>`.
pub fn announce_done(report: &StageReport) -> std::io::Result<()> {
    let json = serde_json::to_string(report).map_err(std::io::Error::other)?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "done {json}")?;
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Transport;

    fn spec(index: usize, branch: usize) -> StageSpec {
        StageSpec {
            transport: Transport::UdsBincode,
            hops: 4,
            index,
            branch,
            subscribers: 3,
            beams: 256,
            rate_hz: Some(100.0),
            samples: 10,
            cpu: None,
            prefix: "x_".into(),
            dir: "/tmp".into(),
            buffer: 2,
        }
    }

    #[test]
    fn stages_know_their_place() {
        let names: Vec<_> = (0..=4).map(|i| spec(i, 0).name()).collect();
        assert_eq!(
            names,
            ["scan", "landmarks", "orientation", "control", "motor"]
        );
        assert_eq!(spec(1, 1).name(), "recorder");
        assert_eq!(spec(1, 2).name(), "viewer");
        assert!(spec(0, 0).is_source() && !spec(0, 0).is_sink());
        assert!(spec(4, 0).is_sink() && spec(1, 2).is_sink() && !spec(1, 0).is_sink());
        assert_eq!(spec(0, 0).consumers_of(0), [(1, 0), (1, 1), (1, 2)]);
        assert_eq!(spec(2, 0).consumers_of(2), [(3, 0)]);
        assert_eq!(spec(4, 0).input_kind(), Some(Kind::Command));
        assert_eq!(spec(1, 2).input_kind(), Some(Kind::Scan));
        assert_eq!(spec(4, 0).output_kind(), None);
    }

    #[test]
    fn recorder_checks_order_and_stamps() {
        let mut r = Recorder::new("motor".into(), 1);
        let h = Header::source(1, NodeRole::Scan, 100, 110);
        assert!(!r.record(&h, 120));
        let h2 = Header::source(2, NodeRole::Scan, 200, 210);
        assert!(!r.record(&h2, 205)); // receipt before the last hop
        assert!(!r.record(&h, 300)); // out of order
        let stop = Header { seq: STOP_SEQ, ..h };
        assert!(r.record(&stop, 400));
        assert_eq!(r.report.received, 3);
        assert!(!r.report.in_order);
        assert!(!r.report.stamps_monotonic);
        assert_eq!(r.report.records_lost, 2);
        let path = std::env::temp_dir().join(format!("rec-test-{}.bin", std::process::id()));
        let rep = r.finish(&path).unwrap();
        let recs = Record::parse_file(&std::fs::read(&path).unwrap());
        std::fs::remove_file(&path).unwrap();
        assert_eq!(rep.received, 3);
        assert_eq!(recs.len(), 1);
        assert_eq!(recs[0].hops(), [110]);
        assert_eq!(recs[0].recv_ns, 120);
        assert!(Record::parse_file(&[1, 2, 3]).is_empty());
    }
}
