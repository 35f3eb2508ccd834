//! The common header of every sample: sequence number, source stamp and per-hop publish stamps.
//!
//! Every stamp is a `CLOCK_MONOTONIC` reading in nanoseconds ([`monotonic_now_ns`]), which is one
//! clock for all processes of the machine, so stamps written by different processes can be
//! subtracted. A lockstep simulation writes simulated nanoseconds instead: the header never reads
//! a clock itself, every stamp is passed in (`now_ns`).
//!
//! A sample that derives from another (detections from a scan, a command from a detection)
//! copies the upstream header's source stamp and hops and appends its own hop
//! ([`Header::derive_from`]), so the last hop of the command that reaches the motors tells the
//! whole path from the laser reading to the wheels.

use crate::enums::{NodeRole, UnknownVariant};
use iceoryx2::prelude::ZeroCopySend;

/// How many hops a [`Header`] can record.
pub const MAX_HOPS: usize = 8;

/// One publish step on a sample's path: who published it, when, and how long after the
/// publisher woke for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.Hop.v1")]
pub struct Hop {
    /// `CLOCK_MONOTONIC` (or simulated) time of the publish, nanoseconds.
    pub stamp_ns: u64,
    /// The publisher's [`NodeRole`] as a `u8`.
    pub role: u8,
    /// Zero.
    pub reserved: [u8; 3],
    /// The publisher's **work** on this sample: `CLOCK_MONOTONIC` nanoseconds from its thread's
    /// wake-up for the input the sample derives from to this publish (saturated at `u32::MAX`,
    /// at least 1). 0: not measured (a source's hop, a publisher outside a wait loop, a lockstep
    /// run's simulated clock). The rest of the hop, from the previous publish to that wake-up,
    /// is the transport's (see [`Header::hop_delays_ns`]). These four bytes were reserved (zero)
    /// before, so a sample from an older publisher reads as "not measured".
    pub work_ns: u32,
}

impl Hop {
    /// A hop of `role` at `stamp_ns`.
    pub const fn new(role: NodeRole, stamp_ns: u64) -> Self {
        Self {
            stamp_ns,
            role: role as u8,
            reserved: [0; 3],
            work_ns: 0,
        }
    }

    /// [`Hop::new`] with the publisher's work on the sample (see [`Hop::work_ns`]): the time
    /// from its wake-up at `woke_ns` to `stamp_ns`, or 0 when `woke_ns` is 0 or later.
    pub const fn after_wake(role: NodeRole, stamp_ns: u64, woke_ns: u64) -> Self {
        let mut hop = Self::new(role, stamp_ns);
        hop.work_ns = work_between(woke_ns, stamp_ns);
        hop
    }

    /// The publisher's role.
    pub fn role(&self) -> Result<NodeRole, UnknownVariant> {
        NodeRole::try_from(self.role)
    }
}

/// [`Hop::work_ns`] from a wake-up at `woke_ns` to a publish at `stamp_ns`: 0 (not measured)
/// when `woke_ns` is 0 or later than the stamp, else the difference, at least 1.
pub const fn work_between(woke_ns: u64, stamp_ns: u64) -> u32 {
    if woke_ns == 0 || stamp_ns < woke_ns {
        return 0;
    }
    let d = stamp_ns - woke_ns;
    if d == 0 {
        1
    } else if d > u32::MAX as u64 {
        u32::MAX
    } else {
        d as u32
    }
}

/// The header every lodestar sample starts with (field `header`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.Header.v1")]
pub struct Header {
    /// Per-publisher sequence number, incremented by one per sample (gaps = lost samples).
    pub seq: u64,
    /// `CLOCK_MONOTONIC` (or simulated) time of the sensor reading this sample derives from, ns.
    pub source_stamp_ns: u64,
    /// Publish steps, oldest first; only the first `hop_count` are meaningful.
    pub hops: [Hop; MAX_HOPS],
    /// Number of valid entries in `hops` (at most [`MAX_HOPS`]).
    pub hop_count: u8,
    /// Hops that were overwritten because `hops` was full (saturating).
    pub hops_dropped: u8,
    /// Zero.
    pub reserved: [u8; 6],
}

const _: () = assert!(size_of::<Hop>() == 16);
const _: () = assert!(align_of::<Hop>() == 8);
const _: () = assert!(size_of::<Header>() == 16 + 16 * MAX_HOPS + 8);
const _: () = assert!(size_of::<Header>() == 152);
const _: () = assert!(align_of::<Header>() == 8);
const _: () = assert!(MAX_HOPS < u8::MAX as usize);

impl Header {
    /// The all-zero header (no hops).
    pub const ZEROED: Header = Header {
        seq: 0,
        source_stamp_ns: 0,
        hops: [Hop {
            stamp_ns: 0,
            role: 0,
            reserved: [0; 3],
            work_ns: 0,
        }; MAX_HOPS],
        hop_count: 0,
        hops_dropped: 0,
        reserved: [0; 6],
    };

    /// The header of a sample read directly from a sensor (or generated at its source): the
    /// reading was taken at `source_stamp_ns` and is published by `role` at `now_ns`.
    pub fn source(seq: u64, role: NodeRole, source_stamp_ns: u64, now_ns: u64) -> Self {
        let mut h = Header {
            seq,
            source_stamp_ns,
            ..Header::ZEROED
        };
        h.push_hop(role, now_ns);
        h
    }

    /// The header of a sample derived from `upstream` (the input that triggered it), published by
    /// `role` at `now_ns` with this publisher's own `seq`: copies the source stamp and the hops,
    /// then appends this hop.
    pub fn derive_from(upstream: &Header, seq: u64, role: NodeRole, now_ns: u64) -> Self {
        Self::derive_after_wake(upstream, seq, role, now_ns, 0)
    }

    /// [`Header::derive_from`] by a publisher that woke for `upstream`'s sample at `woke_ns`
    /// (`CLOCK_MONOTONIC`, as `now_ns`; 0: unknown): the new hop carries its work
    /// ([`Hop::work_ns`]).
    pub fn derive_after_wake(
        upstream: &Header,
        seq: u64,
        role: NodeRole,
        now_ns: u64,
        woke_ns: u64,
    ) -> Self {
        let mut h = *upstream;
        h.seq = seq;
        h.hop_count = h.hop_count.min(MAX_HOPS as u8);
        h.reserved = [0; 6];
        for hop in &mut h.hops[h.hop_count as usize..] {
            *hop = Hop::default();
        }
        h.push(Hop::after_wake(role, now_ns, woke_ns));
        h
    }

    /// Appends a hop. When all [`MAX_HOPS`] are used the last one is replaced (the first, the
    /// source's, and the newest are the ones latency needs) and `hops_dropped` counts it.
    pub fn push_hop(&mut self, role: NodeRole, now_ns: u64) {
        self.push(Hop::new(role, now_ns));
    }

    fn push(&mut self, hop: Hop) {
        let n = (self.hop_count as usize).min(MAX_HOPS);
        if n < MAX_HOPS {
            self.hops[n] = hop;
            self.hop_count = (n + 1) as u8;
        } else {
            self.hops[MAX_HOPS - 1] = hop;
            self.hop_count = MAX_HOPS as u8;
            self.hops_dropped = self.hops_dropped.saturating_add(1);
        }
    }

    /// The work of each link's consumer, for a sample that reached a sink which woke for it at
    /// `woke_ns` and had it at `receipt_ns`: link `k` (hop `k`'s publisher → the next stage)
    /// is the next hop's [`Hop::work_ns`], the last link the sink's own
    /// ([`work_between`]`(woke_ns, receipt_ns)`). Entries beyond the hops are 0, as is a work
    /// not measured.
    pub fn link_works(&self, woke_ns: u64, receipt_ns: u64) -> [u64; MAX_HOPS] {
        let hops = self.hops();
        let mut w = [0u64; MAX_HOPS];
        for (k, d) in w.iter_mut().enumerate().take(hops.len()) {
            *d = match hops.get(k + 1) {
                Some(next) => u64::from(next.work_ns),
                None => u64::from(work_between(woke_ns, receipt_ns)),
            };
        }
        w
    }

    /// The valid hops, oldest first (robust to a corrupt `hop_count`).
    pub fn hops(&self) -> &[Hop] {
        &self.hops[..(self.hop_count as usize).min(MAX_HOPS)]
    }

    /// The newest hop, if any.
    pub fn last_hop(&self) -> Option<&Hop> {
        self.hops().last()
    }

    /// End-to-end latency so far: the newest hop's stamp minus the source stamp. `None` without
    /// hops or when the stamps go backwards (different clocks, corrupt sample).
    pub fn latency_ns(&self) -> Option<u64> {
        self.last_hop()?.stamp_ns.checked_sub(self.source_stamp_ns)
    }

    /// Age of the source reading at `now_ns` (e.g. on receipt); `None` if `now_ns` is earlier.
    pub fn age_ns(&self, now_ns: u64) -> Option<u64> {
        now_ns.checked_sub(self.source_stamp_ns)
    }

    /// Each hop with the time since the previous one (the source stamp for the first hop);
    /// `None` where the stamps go backwards.
    pub fn hop_delays_ns(&self) -> impl Iterator<Item = (Hop, Option<u64>)> + '_ {
        let mut prev = self.source_stamp_ns;
        self.hops().iter().map(move |hop| {
            let d = hop.stamp_ns.checked_sub(prev);
            prev = hop.stamp_ns;
            (*hop, d)
        })
    }
}

/// `CLOCK_MONOTONIC` now, in nanoseconds: the stamp source for real (non-simulated) runs.
///
/// Unlike [`std::time::Instant`], the value is comparable across processes on one machine.
/// Returns 0 in the (impossible on Linux) case that the clock cannot be read.
#[allow(unsafe_code)]
pub fn monotonic_now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, exclusively borrowed `timespec` for the duration of the call;
    // clock_gettime only writes into it.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::offset_of;

    #[test]
    fn layout_is_stable() {
        assert_eq!(size_of::<Hop>(), 16);
        assert_eq!(offset_of!(Hop, stamp_ns), 0);
        assert_eq!(offset_of!(Hop, role), 8);
        assert_eq!(offset_of!(Hop, work_ns), 12);
        assert_eq!(size_of::<Header>(), 152);
        assert_eq!(align_of::<Header>(), 8);
        assert_eq!(offset_of!(Header, seq), 0);
        assert_eq!(offset_of!(Header, source_stamp_ns), 8);
        assert_eq!(offset_of!(Header, hops), 16);
        assert_eq!(offset_of!(Header, hop_count), 144);
        assert_eq!(offset_of!(Header, hops_dropped), 145);
    }

    #[test]
    fn source_then_derived_hops_trace_the_path() {
        let scan = Header::source(7, NodeRole::Scan, 1_000, 1_500);
        assert_eq!(scan.seq, 7);
        assert_eq!(scan.hops().len(), 1);
        assert_eq!(scan.latency_ns(), Some(500));

        let det = Header::derive_from(&scan, 3, NodeRole::Landmarks, 2_000);
        assert_eq!(det.seq, 3);
        assert_eq!(det.source_stamp_ns, 1_000);
        let roles: Vec<_> = det.hops().iter().map(|h| h.role().unwrap()).collect();
        assert_eq!(roles, [NodeRole::Scan, NodeRole::Landmarks]);
        assert_eq!(det.latency_ns(), Some(1_000));
        let delays: Vec<_> = det.hop_delays_ns().map(|(_, d)| d).collect();
        assert_eq!(delays, [Some(500), Some(500)]);
        // The upstream is untouched.
        assert_eq!(scan.hops().len(), 1);
        assert_eq!(det.age_ns(4_000), Some(3_000));
        assert_eq!(det.age_ns(10), None);
    }

    #[test]
    fn full_hops_keep_the_source_and_the_newest() {
        let mut h = Header::source(0, NodeRole::Scan, 0, 10);
        for i in 1..MAX_HOPS as u64 {
            h.push_hop(NodeRole::Control, 10 + i);
        }
        assert_eq!(h.hops().len(), MAX_HOPS);
        assert_eq!(h.hops_dropped, 0);
        h.push_hop(NodeRole::Motor, 100);
        h.push_hop(NodeRole::Motor, 200);
        assert_eq!(h.hops().len(), MAX_HOPS);
        assert_eq!(h.hops_dropped, 2);
        assert_eq!(h.hops()[0].role(), Ok(NodeRole::Scan));
        assert_eq!(h.last_hop().unwrap().stamp_ns, 200);
        assert_eq!(h.latency_ns(), Some(200));
    }

    #[test]
    fn corrupt_counts_and_clocks_never_panic() {
        let mut h = Header::ZEROED;
        assert_eq!(h.latency_ns(), None);
        assert!(h.last_hop().is_none());
        h.hop_count = 200; // a corrupt peer
        assert_eq!(h.hops().len(), MAX_HOPS);
        h.push_hop(NodeRole::Sim, 5);
        assert_eq!(h.hop_count as usize, MAX_HOPS);
        let d = Header::derive_from(&h, 1, NodeRole::Control, 6);
        assert_eq!(d.hops().len(), MAX_HOPS);

        let mut back = Header::source(0, NodeRole::Scan, 1_000, 999); // clock went backwards
        assert_eq!(back.latency_ns(), None);
        back.hops[0].role = 0;
        assert!(back.hops()[0].role().is_err());
    }

    #[test]
    fn derive_clears_stale_hops_beyond_the_count() {
        let mut up = Header::source(0, NodeRole::Scan, 0, 1);
        up.hops[5] = Hop::new(NodeRole::Sim, 99); // garbage beyond hop_count
        let d = Header::derive_from(&up, 1, NodeRole::Landmarks, 2);
        assert_eq!(d.hops().len(), 2);
        assert_eq!(d.hops[5], Hop::default());
    }

    #[test]
    fn a_derived_hop_carries_its_publishers_work_and_keeps_the_upstream_ones() {
        let up = Header::source(0, NodeRole::Scan, 100, 1_000);
        assert_eq!(up.hops()[0].work_ns, 0, "a source's hop has no work");
        // Woke at 1_400 for the scan published at 1_000, published at 1_900: 500 ns of work,
        // so the transport's share of the 900 ns hop is 400 ns.
        let lm = Header::derive_after_wake(&up, 1, NodeRole::Landmarks, 1_900, 1_400);
        assert_eq!(lm.hops()[1].work_ns, 500);
        let or = Header::derive_after_wake(&lm, 2, NodeRole::Orientation, 2_000, 2_000);
        assert_eq!(or.hops()[1].work_ns, 500, "upstream hops are copied");
        assert_eq!(or.hops()[2].work_ns, 1, "a measured work is at least 1 ns");
        // Not measured: no wake-up, or one after the stamp (another clock).
        assert_eq!(
            Header::derive_from(&up, 1, NodeRole::Landmarks, 5).hops()[1].work_ns,
            0
        );
        let other = Header::derive_after_wake(&up, 1, NodeRole::Landmarks, 5, 1_400);
        assert_eq!(other.hops()[1].work_ns, 0);
        assert_eq!(work_between(1, u64::MAX), u32::MAX);
        // Per link: the next hop's work, the sink's own for the last (0 without its wake-up).
        assert_eq!(or.link_works(2_100, 2_400)[..3], [500, 1, 300]);
        assert_eq!(or.link_works(0, 2_400)[..3], [500, 1, 0]);
        assert_eq!(or.link_works(2_100, 2_400)[3..], [0; MAX_HOPS - 3]);
    }

    #[test]
    fn monotonic_clock_moves_forward() {
        let a = monotonic_now_ns();
        let b = monotonic_now_ns();
        assert!(a > 0);
        assert!(b >= a);
    }
}
