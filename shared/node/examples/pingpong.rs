//! One-way latency of a small sample between two threads blocked in turn — lodestar's ports
//! and wait loops (plain, and with a deadline attached as the watchdogged services have), against
//! a Unix stream socket pair with blocking reads of the same size. The wake-up path alone, with
//! no service work: `cargo run --release -p lodestar-node --example pingpong` under `taskset -c 0`
//! (one CPU, as `lodestar bench --pin same`).
use lodestar_msgs::{HeadingEstimate, NodeRole, VelocityCommand, topics};
use lodestar_node::{Ctx, Flow, NodeEnv, NodeError, Shutdown, Stamp, WaitSet, Waitable, waitloop};
use std::io::{Read, Write};
use std::time::{Duration, Instant};

const N: u64 = 50_000;

/// Attaches `input` to `ws`, with a (never reached) deadline as the watchdogged services do,
/// or plainly.
fn attach<'a>(ws: &WaitSet<'a>, input: &'a impl Waitable, deadline: bool) {
    if deadline {
        ws.attach_deadline(input, Duration::from_secs(10)).unwrap();
    } else {
        ws.attach_notification(input).unwrap();
    }
}

fn lodestar(deadline: bool) -> Duration {
    let env = NodeEnv::standalone("ping");
    let domain = env.domain.clone();
    let ctx = Ctx::new(env).unwrap();
    let mut ping = ctx.publish(&topics::COMMAND, NodeRole::Control).unwrap();
    let pongs = ctx.subscribe(&topics::HEADING).unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    let mut penv = NodeEnv::standalone("pong");
    penv.domain = domain.clone();
    let echo = std::thread::spawn(move || {
        let ctx = Ctx::new(penv).unwrap();
        let pings = ctx.subscribe(&topics::COMMAND).unwrap();
        let mut pong = ctx
            .publish(&topics::HEADING, NodeRole::Orientation)
            .unwrap();
        let ws = ctx.waitset().unwrap();
        attach(&ws, &pings, deadline);
        tx.send(()).unwrap();
        let mut seen = 0u64;
        waitloop::run::<NodeError>(&ctx.node, &ws, &Shutdown::callback_only(), |_| {
            while let Some(c) = pings.receive()? {
                seen += 1;
                let c: &VelocityCommand = &c;
                pong.send(Stamp::Derived(&c.header), 0, |h| h.set_theta(c.v_m_s, 0.0))?;
            }
            Ok(if seen == N {
                Flow::Stop
            } else {
                Flow::Continue
            })
        })
        .unwrap();
    });
    rx.recv().unwrap();
    let ws = ctx.waitset().unwrap();
    attach(&ws, &pongs, deadline);
    let mut answered = 0u64;
    let t0 = Instant::now();
    ping.send(Stamp::Source(0), 0, |c| c.v_m_s = 0.0).unwrap();
    waitloop::run::<NodeError>(&ctx.node, &ws, &Shutdown::callback_only(), |_| {
        while let Some(h) = pongs.receive()? {
            let _h: &HeadingEstimate = &h;
            answered += 1;
            if answered < N {
                ping.send(Stamp::Source(answered), 0, |c| c.v_m_s = answered as f64)?;
            }
        }
        Ok(if answered == N {
            Flow::Stop
        } else {
            Flow::Continue
        })
    })
    .unwrap();
    let t = t0.elapsed();
    echo.join().unwrap();
    drop(ws);
    drop((ping, pongs, ctx));
    domain.remove_all();
    t
}

fn uds() -> Duration {
    let (mut a, mut b) = std::os::unix::net::UnixStream::pair().unwrap();
    // The sizes of the samples above: a velocity command out, a heading estimate back.
    const PING: usize = size_of::<VelocityCommand>();
    const PONG: usize = size_of::<HeadingEstimate>();
    let echo = std::thread::spawn(move || {
        let (mut ping, pong) = ([0u8; PING], [0u8; PONG]);
        for _ in 0..N {
            b.read_exact(&mut ping).unwrap();
            b.write_all(&pong).unwrap();
        }
    });
    let (ping, mut pong) = ([0u8; PING], [0u8; PONG]);
    let t0 = Instant::now();
    for _ in 0..N {
        a.write_all(&ping).unwrap();
        a.read_exact(&mut pong).unwrap();
    }
    let t = t0.elapsed();
    echo.join().unwrap();
    t
}

fn main() {
    // Three repetitions side by side: the machine drifts, the ratios are what repeat.
    for _ in 0..3 {
        let l = lodestar(false);
        let d = lodestar(true);
        let u = uds();
        let one = |t: Duration| t.as_nanos() as f64 / (2 * N) as f64 / 1000.0;
        println!(
            "one way µs: lodestar {:.2}, lodestar+deadline {:.2}, uds {:.2}",
            one(l),
            one(d),
            one(u)
        );
    }
}
