//! One hop's cost without the scheduler: a small sample (the heading estimate, 1 and 3
//! subscribers) sent and taken as the wait loop and a service do, three ways:
//! - `lodestar`: an outbox rings its inboxes' wake word directly, and an inbox's bit is its
//!   event (the loop takes no event), then the service receives;
//! - `iceoryx2_event`: the raw publisher + notifier and subscriber + listener of the same
//!   service type, whose notify goes through iceoryx2's event service (what lodestar's ports did
//!   before the direct notification): send, notify, `try_wait`, receive;
//! - `uds_bincode`: the same-sized payload bincode-encoded, written to a Unix stream socket pair
//!   and read back.
//!
//! One thread, so no wake-up is slept on: this is the per-sample work of the transports, not
//! their wake-ups (see `lodestar bench` for the whole pipeline, `examples/pingpong.rs` for the
//! wake-ups).
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use lodestar_msgs::{HeadingEstimate, NodeRole, topics};
use lodestar_node::{Ctx, NodeEnv, Stamp};
use std::hint::black_box;
use std::io::{Read, Write};

fn hop(c: &mut Criterion) {
    let env = NodeEnv::standalone("hop");
    let domain = env.domain.clone();
    let ctx = Ctx::new(env).unwrap();
    let mut out = ctx
        .publish(&topics::HEADING, NodeRole::Orientation)
        .unwrap();
    let mut inboxes = vec![ctx.subscribe(&topics::HEADING).unwrap()];
    let mut g = c.benchmark_group("hop");
    for subs in [1usize, 3] {
        while inboxes.len() < subs {
            inboxes.push(ctx.subscribe(&topics::HEADING).unwrap());
        }
        g.bench_function(format!("lodestar_{subs}_subscribers"), |b| {
            let mut t = 0u64;
            b.iter(|| {
                t += 1;
                out.send(Stamp::Source(t), t, |h| h.set_theta(0.1, 0.0))
                    .unwrap();
                for i in &inboxes {
                    // The bit was the event: the service takes the samples.
                    while let Some(s) = i.receive().unwrap() {
                        black_box(s.theta_rad());
                    }
                }
            })
        });
    }
    // The raw ports on a topic of their own (so that the two paths' samples do not mix).
    const RAW: lodestar_msgs::Topic<HeadingEstimate> =
        lodestar_msgs::Topic::new("lodestar/bench/hop_raw", *topics::HEADING.qos());
    let raw = RAW.open(&ctx.node).unwrap();
    let raw_out = raw.publisher().unwrap();
    let mut raw_in = vec![raw.subscriber().unwrap()];
    for subs in [1usize, 3] {
        while raw_in.len() < subs {
            raw_in.push(raw.subscriber().unwrap());
        }
        g.bench_function(format!("iceoryx2_event_{subs}_subscribers"), |b| {
            b.iter(|| {
                raw_out.publish_with(|h| h.set_theta(0.1, 0.0)).unwrap();
                for i in &raw_in {
                    // What the wait loop (take the events) and then the service (take the
                    // samples) do on a wake-up.
                    i.listener.try_wait(|_| {}).unwrap();
                    while let Some(s) = i.receive().unwrap() {
                        black_box(s.theta_rad());
                    }
                }
            })
        });
    }
    // The same number of bytes as a heading estimate, encoded, written, read and decoded.
    const SIZE: usize = size_of::<HeadingEstimate>();
    let (mut a, mut b_) = std::os::unix::net::UnixStream::pair().unwrap();
    let cfg = bincode::config::standard()
        .with_fixed_int_encoding()
        .with_little_endian();
    let payload = [0x5au8; SIZE];
    let mut wire = [0u8; SIZE + 16];
    let mut back = [0u8; SIZE + 16];
    g.bench_function("uds_bincode_1_reader", |b| {
        b.iter(|| {
            let n = bincode::encode_into_slice(payload, &mut wire, cfg).unwrap();
            a.write_all(&wire[..n]).unwrap();
            b_.read_exact(&mut back[..n]).unwrap();
            let (v, _): ([u8; SIZE], usize) = bincode::decode_from_slice(&back[..n], cfg).unwrap();
            black_box(v);
        })
    });
    g.finish();
    drop((raw_in, raw_out, raw));
    drop(inboxes);
    drop(out);
    drop(ctx);
    domain.remove_all();
}

criterion_group!(benches, hop);
criterion_main!(benches);
