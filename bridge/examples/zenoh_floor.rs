//! Zenoh's own floor on this machine, with no iceoryx2 and no Teleop: one
//! process publishes a sample of the bridge's size (113 bytes) at 1 kHz, the
//! other echoes it straight back, with the bridge's QoS (block, real-time
//! priority, express) and its session configuration (peer mode, TCP, no
//! multicast scouting). The round trip halved is what Zenoh alone costs one
//! way; the echo process's CPU is what a bridge that sends one sample and
//! receives one every millisecond costs at the least. `scripts/bench-hosts.sh`
//! runs it across the same two network namespaces as the bridges
//! (`FLOOR_ONLY=1` for this part alone).
//!
//! ```text
//! zenoh_floor echo --listen tcp/10.201.15.2:7448 [--callback]
//! zenoh_floor ping --connect tcp/10.201.15.2:7448 [--seconds 30] [--rate-hz 1000]
//! zenoh_floor tcp-echo --listen tcp/10.201.15.2:7449     # plain TCP, no Zenoh
//! zenoh_floor tcp-ping --connect tcp/10.201.15.2:7449 [--seconds 30]
//! ```

use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

/// The bridge's sample on the wire ([`teleop_bridge::message::SAMPLE_BYTES`]).
const BYTES: usize = teleop_bridge::message::SAMPLE_BYTES;
/// The last message: tells the echo to report and stop.
const END: u8 = 0xFF;

fn session(endpoint_key: &str, endpoint: &str) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v).unwrap_or_else(|e| panic!("zenoh config {k}: {e}"));
    };
    set(&mut c, "mode", "\"peer\"");
    set(&mut c, "scouting/multicast/enabled", "false");
    set(&mut c, endpoint_key, &format!("[\"{endpoint}\"]"));
    if std::env::args().any(|a| a == "--lowlatency") {
        // Zenoh's low-latency unicast transport: no transmission pipeline
        // (each message written at once), which needs QoS off.
        set(&mut c, "transport/unicast/lowlatency", "true");
        set(&mut c, "transport/unicast/qos/enabled", "false");
    }
    zenoh::open(c).wait().unwrap_or_else(|e| panic!("opening the session: {e}"))
}

fn publisher(s: &zenoh::Session, key: &'static str) -> zenoh::pubsub::Publisher<'static> {
    s.declare_publisher(key)
        .congestion_control(CongestionControl::Block)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .unwrap_or_else(|e| panic!("publisher {key}: {e}"))
}

/// This process's CPU time (ns): user and system, all threads.
fn cpu_ns() -> u64 {
    teleop_runtime::clock::process_cpu_ns()
}

/// The echo inside Zenoh's receiving task (a callback subscriber): no thread
/// hop, the least a bridge can do.
fn echo_in_callback(listen: &str) {
    let s = session("listen/endpoints", listen);
    let back = publisher(&s, "floor/pong");
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let started = std::sync::Mutex::new(None::<(Instant, u64)>);
    let echoed = std::sync::atomic::AtomicU64::new(0);
    let report = std::sync::Arc::new((started, echoed));
    let r = report.clone();
    let _inbox = s
        .declare_subscriber("floor/ping")
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            if bytes.first() == Some(&END) {
                let _ = done_tx.send(());
                return;
            }
            if let Ok(mut g) = r.0.lock() {
                g.get_or_insert_with(|| (Instant::now(), cpu_ns()));
            }
            if back.put(bytes.into_owned()).wait().is_ok() {
                r.1.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        })
        .wait()
        .unwrap_or_else(|e| panic!("subscriber: {e}"));
    let _ = done_rx.recv();
    let started = report.0.lock().ok().and_then(|g| *g);
    print_echo("echo (callback)", report.1.load(std::sync::atomic::Ordering::Relaxed), started);
}

/// What an echo did: how many it sent back, and its CPU from its first echo on.
fn print_echo(what: &str, echoed: u64, started: Option<(Instant, u64)>) {
    if let Some((t, cpu)) = started {
        let wall = t.elapsed().as_nanos().max(1) as f64;
        println!(
            "{what}: {echoed} samples echoed, CPU {:.1} % of a core (one received and one sent per period)",
            (cpu_ns() - cpu) as f64 / wall * 100.0
        );
    }
}

/// The same over a plain TCP socket (no Zenoh): what the machine itself
/// costs for a message each way through the veth.
fn tcp_echo(listen: &str) {
    use std::io::{Read, Write};
    let addr = listen.trim_start_matches("tcp/");
    let listener = std::net::TcpListener::bind(addr).unwrap_or_else(|e| panic!("bind {addr}: {e}"));
    let (mut c, _) = listener.accept().expect("accept");
    c.set_nodelay(true).expect("nodelay");
    let mut buf = [0u8; BYTES];
    let mut started: Option<(Instant, u64)> = None;
    let mut echoed = 0u64;
    while c.read_exact(&mut buf).is_ok() {
        if buf[0] == END {
            break;
        }
        started.get_or_insert_with(|| (Instant::now(), cpu_ns()));
        if c.write_all(&buf).is_ok() {
            echoed += 1;
        }
    }
    print_echo("echo (plain TCP)", echoed, started);
}

fn tcp_ping(connect: &str, seconds: f64, rate_hz: f64) {
    use std::io::{Read, Write};
    let addr = connect.trim_start_matches("tcp/");
    let zero = Instant::now();
    let mut c = loop {
        match std::net::TcpStream::connect(addr) {
            Ok(c) => break c,
            Err(_) if zero.elapsed() < Duration::from_secs(20) => {
                std::thread::sleep(Duration::from_millis(50))
            }
            Err(e) => panic!("connect {addr}: {e}"),
        }
    };
    c.set_nodelay(true).expect("nodelay");
    let mut r = c.try_clone().expect("clone");
    let count = (seconds * rate_hz) as u64;
    let receiver = std::thread::spawn(move || {
        let mut one_way = Histogram::<u64>::new(3).expect("histogram");
        let mut buf = [0u8; BYTES];
        let mut got = 0u64;
        while got < count && r.read_exact(&mut buf).is_ok() {
            let now = zero.elapsed().as_nanos() as u64;
            let sent = u64::from_le_bytes(buf[1..9].try_into().expect("8 bytes"));
            let _ = one_way.record(now.saturating_sub(sent) / 2);
            got += 1;
        }
        (one_way, got)
    });
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let (t0, cpu0) = (Instant::now(), cpu_ns());
    let mut buf = [0u8; BYTES];
    for i in 0..count {
        let due = t0 + period * i as u32;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        buf[1..9].copy_from_slice(&(zero.elapsed().as_nanos() as u64).to_le_bytes());
        c.write_all(&buf).expect("write");
    }
    let (one_way, got) = receiver.join().expect("receiver");
    let cpu = (cpu_ns() - cpu0) as f64 / t0.elapsed().as_nanos().max(1) as f64 * 100.0;
    buf[0] = END;
    let _ = c.write_all(&buf);
    print_one_way("ping (plain TCP)", count, rate_hz, got, &one_way, cpu);
}

fn print_one_way(what: &str, count: u64, rate_hz: f64, got: u64, one_way: &Histogram<u64>, cpu: f64) {
    let us = |q: f64| one_way.value_at_quantile(q) as f64 / 1e3;
    println!(
        "{what}: {count} sent at {rate_hz} Hz, {got} echoed; one way (round trip / 2): p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs; CPU {cpu:.1} % of a core",
        us(0.5),
        us(0.99),
        us(0.999),
        one_way.max() as f64 / 1e3
    );
}

fn echo(listen: &str) {
    let s = session("listen/endpoints", listen);
    let back = publisher(&s, "floor/pong");
    let inbox = s.declare_subscriber("floor/ping").wait().unwrap_or_else(|e| panic!("subscriber: {e}"));
    let mut started: Option<(Instant, u64)> = None;
    let mut echoed = 0u64;
    while let Ok(sample) = inbox.recv() {
        let bytes = sample.payload().to_bytes();
        if bytes.first() == Some(&END) {
            break;
        }
        started.get_or_insert_with(|| (Instant::now(), cpu_ns()));
        if back.put(bytes.into_owned()).wait().is_ok() {
            echoed += 1;
        }
    }
    print_echo("echo", echoed, started);
}

fn ping(connect: &str, seconds: f64, rate_hz: f64) {
    let s = session("connect/endpoints", connect);
    let out = publisher(&s, "floor/ping");
    let inbox = s.declare_subscriber("floor/pong").wait().unwrap_or_else(|e| panic!("subscriber: {e}"));
    // Wait until the echo answers, then measure.
    let zero = Instant::now();
    let stamp =
        |buf: &mut [u8; BYTES]| buf[1..9].copy_from_slice(&(zero.elapsed().as_nanos() as u64).to_le_bytes());
    let mut buf = [0u8; BYTES];
    loop {
        stamp(&mut buf);
        out.put(buf.to_vec()).wait().unwrap_or_else(|e| panic!("put: {e}"));
        if inbox.recv_timeout(Duration::from_millis(200)).ok().flatten().is_some() {
            break;
        }
        assert!(zero.elapsed() < Duration::from_secs(20), "no echo from {connect} in 20 s");
    }
    while inbox.try_recv().ok().flatten().is_some() {}
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let count = (seconds * rate_hz) as u64;
    let receiver = std::thread::spawn(move || {
        let mut one_way = Histogram::<u64>::new(3).expect("histogram");
        let mut got = 0u64;
        while got < count {
            match inbox.recv_timeout(Duration::from_secs(2)) {
                Ok(Some(sample)) => {
                    let now = zero.elapsed().as_nanos() as u64;
                    let b = sample.payload().to_bytes();
                    let sent = u64::from_le_bytes(b[1..9].try_into().expect("8 bytes"));
                    let _ = one_way.record(now.saturating_sub(sent) / 2);
                    got += 1;
                }
                _ => break,
            }
        }
        (one_way, got)
    });
    let (t0, cpu0) = (Instant::now(), cpu_ns());
    for i in 0..count {
        let due = t0 + period * i as u32;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        stamp(&mut buf);
        out.put(buf.to_vec()).wait().unwrap_or_else(|e| panic!("put: {e}"));
    }
    let (one_way, got) = receiver.join().expect("receiver");
    let cpu = (cpu_ns() - cpu0) as f64 / t0.elapsed().as_nanos().max(1) as f64 * 100.0;
    let mut end = [0u8; BYTES];
    end[0] = END;
    let _ = out.put(end.to_vec()).wait();
    print_one_way("ping", count, rate_hz, got, &one_way, cpu);
    std::thread::sleep(Duration::from_millis(300));
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    match args.first().map(String::as_str) {
        Some("echo") if args.iter().any(|a| a == "--callback") => {
            echo_in_callback(&value("--listen").expect("echo needs --listen tcp/HOST:PORT"))
        }
        Some("echo") => echo(&value("--listen").expect("echo needs --listen tcp/HOST:PORT")),
        Some("tcp-echo") => tcp_echo(&value("--listen").expect("tcp-echo needs --listen tcp/HOST:PORT")),
        Some("tcp-ping") => tcp_ping(
            &value("--connect").expect("tcp-ping needs --connect tcp/HOST:PORT"),
            value("--seconds").map_or(30.0, |v| v.parse().expect("--seconds: a number")),
            value("--rate-hz").map_or(1000.0, |v| v.parse().expect("--rate-hz: a number")),
        ),
        Some("ping") => ping(
            &value("--connect").expect("ping needs --connect tcp/HOST:PORT"),
            value("--seconds").map_or(30.0, |v| v.parse().expect("--seconds: a number")),
            value("--rate-hz").map_or(1000.0, |v| v.parse().expect("--rate-hz: a number")),
        ),
        _ => {
            eprintln!(
                "usage: zenoh_floor echo --listen tcp/HOST:PORT [--callback] | ping --connect tcp/HOST:PORT [--seconds S] [--rate-hz R]\n       zenoh_floor tcp-echo --listen tcp/HOST:PORT | tcp-ping --connect tcp/HOST:PORT [--seconds S] [--rate-hz R]"
            );
            std::process::exit(2);
        }
    }
}
