//! One process of a chain: its place ([`StageSpec`]), the transport-independent work of a source,
//! relay, sink and the supervisor, and the child side of the parent protocol.
//!
//! # The stages' work
//! Every relay does the real service's per-sample work ([`crate::work`], through [`Relay`]):
//! `landmarks` runs the detector and tracker on the scan, `orientation` the geometric heading
//! estimator, `control` the primitive executor on the supervisor's plan; later relays (chains
//! of more than 4 hops) forward the command. Each stamps its hop last, after the work
//! ([`relay`]). With [`StageSpec::with_supervisor`] (the default chain, see
//! [`ChainConfig::supervisor`](crate::ChainConfig::supervisor)) a `supervisor` process
//! consumes the observations (link 1) and the commands (link 3) as the graph's does and runs its
//! state machine on each, at the graph's nice value ([`SUPERVISOR_NICE`]); it is not on the
//! measured path, but competes for the CPU. The stop marker is forwarded by every relay and
//! ends every consumer (the supervisor once it came on both of its inputs). [`dispatch`] picks
//! a consumer's work from its place.
//!
//! # Parent protocol (stdin/stdout lines, control path only)
//! A child sets up its endpoints, prints `ready`, and (the source only) waits for a `go` line on
//! stdin. When it is done it prints `done <json>` ([`StageReport`]); a sink first writes its
//! [`Record`]s to [`StageSpec::record_path`] and exits; a producer then waits for its stdin to
//! close ([`await_release`]), which the parent does once every sink has exited. The data path
//! itself never touches these pipes.

use crate::config::Transport;
use crate::payload::{Kind, Payload};
use crate::work::{ControlWork, LandmarksWork, OrientationWork, WorkError};
use lodestar_msgs::{
    Header, HeadingEstimate, LandmarkObservation, MAX_HOPS, NodeRole, Scan, VelocityCommand,
    monotonic_now_ns,
};
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Read, Write};
use std::path::PathBuf;

/// `Header::seq` of the stop marker that ends a run (forwarded by every relay).
pub const STOP_SEQ: u64 = u64::MAX;

/// The links the supervisor reads: the observations (landmarks → orientation) and the commands
/// (control → motor), as the graph's supervisor subscribes to both.
pub const SUPERVISOR_LINKS: [usize; 2] = [1, 3];

/// The supervisor's nice value: the bench graph's (`nice = 10`, so that the data path goes
/// first on a shared CPU).
pub const SUPERVISOR_NICE: i32 = 10;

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
    /// `SCHED_FIFO` at this priority (`None`: the normal policy).
    #[serde(default)]
    pub rt_priority: Option<i32>,
    /// EEVDF time slice, µs (`None`: the kernel's default; see `Sched::Slices`).
    #[serde(default)]
    pub slice_us: Option<u32>,
    /// iceoryx2 `config.global.prefix` of the run.
    pub prefix: String,
    /// The run's folder: iceoryx2 root path, UDS sockets, sink records.
    pub dir: PathBuf,
    /// iceoryx2 subscriber buffer.
    pub buffer: usize,
    /// The chain has the supervisor (index `hops + 1`), a consumer of [`SUPERVISOR_LINKS`]
    /// (needs `hops >= 4`).
    #[serde(default)]
    pub with_supervisor: bool,
}

impl StageSpec {
    /// Whether this process is the source.
    pub fn is_source(&self) -> bool {
        self.index == 0
    }

    /// Whether this process is a sink (the last stage, an extra subscriber, the supervisor):
    /// it publishes nothing and ends on the stop marker.
    pub fn is_sink(&self) -> bool {
        self.index >= self.hops || self.branch > 0
    }

    /// Whether this process is the supervisor (index `hops + 1`).
    pub fn is_supervisor(&self) -> bool {
        self.with_supervisor && self.branch == 0 && self.index == self.hops + 1
    }

    /// Whether this process is a sink that records what it receives (every sink but the
    /// supervisor).
    pub fn is_recorder(&self) -> bool {
        self.is_sink() && !self.is_supervisor()
    }

    /// The link this process reads (`None` for the source and the supervisor, which reads
    /// [`SUPERVISOR_LINKS`]).
    pub fn input_link(&self) -> Option<usize> {
        if self.is_supervisor() {
            return None;
        }
        self.index.checked_sub(1)
    }

    /// The link this process writes (`None` for sinks).
    pub fn output_link(&self) -> Option<usize> {
        (!self.is_sink()).then_some(self.index)
    }

    /// The stage's name: `scan`, `landmarks`, `orientation`, `control`, `relayN`, the final
    /// sink `motor`; extra sinks `recorder`, `viewer`, `sinkN`; `supervisor`.
    pub fn name(&self) -> String {
        stage_name(self.hops, self.index, self.branch)
    }

    /// The (index, branch) of every consumer of `link` (the supervisor last).
    pub fn consumers_of(&self, link: usize) -> Vec<(usize, usize)> {
        let mut c = if link == 0 {
            (0..self.subscribers).map(|b| (1, b)).collect()
        } else {
            vec![(link + 1, 0)]
        };
        if self.with_supervisor && SUPERVISOR_LINKS.contains(&link) {
            c.push((self.hops + 1, 0));
        }
        c
    }

    /// The role stamped into this stage's hop (the supervisor stamps none).
    pub fn role(&self) -> NodeRole {
        if self.is_supervisor() {
            return NodeRole::Mission;
        }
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

    /// The UDS socket on which consumer `(index, branch)` reads `link` (the supervisor has
    /// one per input).
    pub fn socket_path(&self, (index, branch): (usize, usize), link: usize) -> PathBuf {
        self.dir.join(format!("in-{index}-{branch}-{link}.sock"))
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

/// The name of stage `index` / `branch` in a chain of `hops` links (index `hops + 1` is the
/// supervisor).
pub fn stage_name(hops: usize, index: usize, branch: usize) -> String {
    const MAIN: [&str; 4] = ["scan", "landmarks", "orientation", "control"];
    const EXTRA: [&str; 3] = ["", "recorder", "viewer"];
    if branch > 0 {
        return EXTRA
            .get(branch)
            .map_or_else(|| format!("sink{branch}"), |s| s.to_string());
    }
    if index > hops {
        return "supervisor".to_string();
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

/// One received sample at a sink: the source stamp, the publish stamps, the receipt and each
/// link's consumer work.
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
    /// Each link's consumer work ([`Header::link_works`]; 0: not measured).
    pub works: [u64; MAX_HOPS],
}

/// u64 words per [`Record`] in a record file.
pub const RECORD_WORDS: usize = 3 + 2 * MAX_HOPS;

impl Record {
    fn to_words(self) -> [u64; RECORD_WORDS] {
        let mut w = [0u64; RECORD_WORDS];
        w[0] = self.source_ns;
        w[1] = self.hop_count;
        w[2..2 + MAX_HOPS].copy_from_slice(&self.hops);
        w[2 + MAX_HOPS..2 + 2 * MAX_HOPS].copy_from_slice(&self.works);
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
                let mut works = [0u64; MAX_HOPS];
                works.copy_from_slice(&w[2 + MAX_HOPS..2 + 2 * MAX_HOPS]);
                Record {
                    source_ns: w[0],
                    hop_count: w[1].min(MAX_HOPS as u64),
                    hops,
                    recv_ns: w[RECORD_WORDS - 1],
                    works,
                }
            })
            .collect()
    }

    /// The valid publish stamps.
    pub fn hops(&self) -> &[u64] {
        &self.hops[..(self.hop_count as usize).min(MAX_HOPS)]
    }

    /// The work of each link's consumer, one per publish stamp (for
    /// [`Breakdown::add`](crate::report::Breakdown::add)).
    pub fn link_works(&self) -> &[u64] {
        &self.works[..self.hops().len()]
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

    /// Notes a received sample with header `h`, had at `recv_ns` after a wake-up at `woke_ns`
    /// (0: not measured). Returns `true` for the stop marker (which is not recorded).
    pub fn record(&mut self, h: &Header, recv_ns: u64, woke_ns: u64) -> bool {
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
                works: h.link_works(woke_ns, recv_ns),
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

/// A relay's per-sample work: the real service's ([`crate::work`]), from input type `I` to
/// output type `O`.
pub trait Relay<I: Payload, O: Payload> {
    /// Writes `out`'s payload (not its header) from `input`.
    fn work(&mut self, input: &I, out: &mut O);
}

impl Relay<Scan, LandmarkObservation> for LandmarksWork {
    fn work(&mut self, input: &Scan, out: &mut LandmarkObservation) {
        self.on_scan(input, out);
    }
}

impl Relay<LandmarkObservation, HeadingEstimate> for OrientationWork {
    fn work(&mut self, input: &LandmarkObservation, out: &mut HeadingEstimate) {
        self.on_observation(input, out);
    }
}

impl Relay<HeadingEstimate, VelocityCommand> for ControlWork {
    fn work(&mut self, input: &HeadingEstimate, out: &mut VelocityCommand) {
        self.on_estimate(input, out);
    }
}

/// The relays after `control` in chains of more than 4 hops: they forward the command.
#[derive(Debug, Clone, Copy, Default)]
pub struct Forward;

impl Relay<VelocityCommand, VelocityCommand> for Forward {
    fn work(&mut self, input: &VelocityCommand, out: &mut VelocityCommand) {
        *out = *input;
    }
}

/// A relay's step on one input: the work (skipped for the stop marker, which is forwarded as
/// is), then the output's header stamped last (so the hop includes the work), with the work
/// since the relay woke for the input at `woke_ns` (0: not measured). `seq` is this relay's own
/// sequence number.
pub fn relay<I: Payload, O: Payload, W: Relay<I, O>>(
    work: &mut W,
    input: &I,
    out: &mut O,
    seq: u64,
    role: NodeRole,
    woke_ns: u64,
) {
    let up = *input.header();
    let stop = up.seq == STOP_SEQ;
    if !stop {
        work.work(input, out);
    }
    let seq = if stop { STOP_SEQ } else { seq };
    *out.header_mut() = Header::derive_after_wake(&up, seq, role, monotonic_now_ns(), woke_ns);
}

/// A transport's consumer loops, for [`dispatch`].
pub trait Consumers {
    /// The transport's error.
    type Error: From<WorkError>;
    /// Runs a relay reading `I`, doing `work`, writing `O`.
    fn relay<I: Payload, O: Payload, W: Relay<I, O>>(
        self,
        work: W,
    ) -> Result<StageReport, Self::Error>;
    /// Runs a sink reading `I` (it records).
    fn sink<I: Payload>(self) -> Result<StageReport, Self::Error>;
    /// Runs the supervisor.
    fn supervisor(self) -> Result<StageReport, Self::Error>;
}

/// Runs consumer `spec` (not the source) with `c`: the relay work of its place, a sink, or the
/// supervisor.
pub fn dispatch<C: Consumers>(spec: &StageSpec, c: C) -> Result<StageReport, C::Error> {
    if spec.is_supervisor() {
        return c.supervisor();
    }
    let shape = |what: &str| WorkError {
        service: "stage",
        detail: format!("{}: {what}", spec.name()),
    };
    match (spec.input_kind(), spec.output_kind()) {
        (Some(Kind::Scan), Some(Kind::Landmark)) => c.relay(LandmarksWork::new()?),
        (Some(Kind::Landmark), Some(Kind::Heading)) => c.relay(OrientationWork::new()?),
        (Some(Kind::Heading), Some(Kind::Command)) => c.relay(ControlWork::new()?),
        (Some(Kind::Command), Some(Kind::Command)) => c.relay(Forward),
        (Some(Kind::Scan), None) => c.sink::<Scan>(),
        (Some(Kind::Landmark), None) => c.sink::<LandmarkObservation>(),
        (Some(Kind::Heading), None) => c.sink::<HeadingEstimate>(),
        (Some(Kind::Command), None) => c.sink::<VelocityCommand>(),
        (None, _) => Err(shape("a consumer without input").into()),
        (Some(_), Some(_)) => Err(shape("no relay for these samples").into()),
    }
}

/// The source's pacing: ticks at absolute times `start + i / rate` (none at saturation), from a
/// periodic timer the kernel re-arms (`lodestar_node::sys::Periodic`), as the graph's bench
/// source paces: nothing is armed between a publish and the next wait.
#[derive(Debug)]
pub struct Pacer {
    timer: Option<lodestar_node::sys::Periodic>,
}

impl Pacer {
    /// Starts now at `rate_hz` (`None`: saturation): the first sample is due at once.
    pub fn start(rate_hz: Option<f64>) -> std::io::Result<Self> {
        use lodestar_node::sys::Periodic;
        let timer = match rate_hz.and_then(Periodic::period_ns) {
            Some(p) => Some(Periodic::start(monotonic_now_ns(), p)?),
            None => None,
        };
        Ok(Self { timer })
    }

    /// Blocks until the next sample is due (at once while earlier ones are owed); signals do
    /// not cut the wait short (the stages end on their stop marker).
    pub fn wait(&mut self) -> std::io::Result<()> {
        if let Some(t) = &mut self.timer {
            while !t.wait()? {}
        }
        Ok(())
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
            rt_priority: None,
            slice_us: None,
            prefix: "x_".into(),
            dir: "/tmp".into(),
            buffer: 2,
            with_supervisor: true,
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
    fn the_supervisor_reads_observations_and_commands() {
        let sup = spec(5, 0);
        assert!(sup.is_supervisor() && sup.is_sink() && !sup.is_recorder());
        assert_eq!(sup.name(), "supervisor");
        assert_eq!((sup.input_link(), sup.output_link()), (None, None));
        assert!(spec(4, 0).is_recorder() && spec(1, 1).is_recorder());
        assert_eq!(spec(0, 0).consumers_of(1), [(2, 0), (5, 0)]);
        assert_eq!(spec(0, 0).consumers_of(2), [(3, 0)]);
        assert_eq!(spec(0, 0).consumers_of(3), [(4, 0), (5, 0)]);
        assert_ne!(sup.socket_path((5, 0), 1), sup.socket_path((5, 0), 3));
        let plain = StageSpec {
            with_supervisor: false,
            ..spec(0, 0)
        };
        assert_eq!(plain.consumers_of(1), [(2, 0)]);
        assert!(
            !StageSpec {
                with_supervisor: false,
                ..sup
            }
            .is_supervisor()
        );
    }

    #[test]
    fn relays_do_the_work_and_forward_the_stop_marker() {
        let mut scan = crate::work::bench_scan(1024);
        scan.header = Header::source(3, NodeRole::Scan, 100, 110);
        let mut work = LandmarksWork::new().unwrap();
        let mut obs = LandmarkObservation::ZERO;
        let woke = monotonic_now_ns();
        relay(&mut work, &*scan, &mut obs, 9, NodeRole::Landmarks, woke);
        assert_eq!(obs.header.seq, 9);
        let hop = obs.header.hops()[1];
        assert!(hop.work_ns > 0, "the detector's work is stamped");
        assert_eq!(u64::from(hop.work_ns), hop.stamp_ns - woke);
        assert_eq!(obs.header.source_stamp_ns, 100);
        assert_eq!(obs.header.hops().len(), 2);
        assert_eq!(obs.scan_seq, 3);
        assert_eq!(
            obs.status,
            u8::from(lodestar_msgs::LandmarkStatus::Detected)
        );
        scan.header = Header::source(STOP_SEQ, NodeRole::Scan, 200, 210);
        let mut stop = LandmarkObservation::ZERO;
        relay(&mut work, &*scan, &mut stop, 10, NodeRole::Landmarks, 0);
        assert_eq!(stop.header.seq, STOP_SEQ);
        assert_eq!(stop.scan_seq, 0, "no work on the stop marker");
        let mut c = VelocityCommand::ZERO;
        c.header = obs.header;
        c.v_m_s = 0.25;
        let mut out = VelocityCommand::ZERO;
        relay(&mut Forward, &c, &mut out, 1, NodeRole::Motor, 0);
        assert_eq!(out.v_m_s, 0.25);
        assert_eq!(
            out.header.hops()[2].work_ns,
            0,
            "not measured without a wake-up"
        );
    }

    #[test]
    fn recorder_checks_order_and_stamps() {
        let mut r = Recorder::new("motor".into(), 1);
        let h = Header::source(1, NodeRole::Scan, 100, 110);
        assert!(!r.record(&h, 120, 115));
        let h2 = Header::source(2, NodeRole::Scan, 200, 210);
        assert!(!r.record(&h2, 205, 0)); // receipt before the last hop
        assert!(!r.record(&h, 300, 0)); // out of order
        let stop = Header { seq: STOP_SEQ, ..h };
        assert!(r.record(&stop, 400, 0));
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
        assert_eq!(
            recs[0].link_works(),
            [5],
            "the sink's own share, from its wake-up"
        );
        assert!(Record::parse_file(&[1, 2, 3]).is_empty());
    }

    /// Each link's consumer work, through the record file: the next hop's stamped work, the
    /// sink's from its wake-up (not measured without one).
    #[test]
    fn a_record_gives_each_links_consumer_work() {
        let src = Header::source(1, NodeRole::Scan, 100, 110);
        let lm = Header::derive_after_wake(&src, 1, NodeRole::Landmarks, 150, 140);
        let mut r = Recorder::new("motor".into(), 2);
        assert!(!r.record(&lm, 170, 160));
        let src2 = Header::source(2, NodeRole::Scan, 200, 210);
        let later = Header::derive_after_wake(&src2, 2, NodeRole::Landmarks, 250, 240);
        assert!(!r.record(&later, 170, 0));
        let path = std::env::temp_dir().join(format!("rec-work-{}.bin", std::process::id()));
        r.finish(&path).unwrap();
        let recs = Record::parse_file(&std::fs::read(&path).unwrap());
        std::fs::remove_file(&path).unwrap();
        assert_eq!(recs[0].hops(), [110, 150]);
        assert_eq!(recs[0].link_works(), [10, 10]);
        assert_eq!(recs[1].link_works(), [10, 0]);
    }
}
