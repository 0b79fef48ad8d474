//! Start-up between the hosts: the run's `Hello` (the same scenario, rate,
//! controllers and wire layout on both), asking the other host until it
//! answers, the slave host's measure of the clocks, and the bridge's ports on
//! this host's iceoryx2 status and control services.

use super::*;

pub(crate) fn hello(config: &ProcessConfig) -> Result<Hello, BridgeError> {
    let sc = config.scenario()?;
    Ok(Hello {
        wire_layout: WIRE_LAYOUT_VERSION,
        scenario: sc.name.clone(),
        rate_hz: sc.timing.rate_hz,
        ticks: sc.ticks(),
        controllers: [sc.master.controller.kind.name().into(), sc.slave.controller.kind.name().into()],
        run_id: config.run_id.clone(),
    })
}

/// Asks `key` until an answer decodes as `T`, for at most `wait`.
pub(crate) fn ask<T: serde::de::DeserializeOwned>(
    session: &zenoh::Session,
    key: &str,
    remote: Role,
    wait: Duration,
    stop: &StopFlag,
) -> Result<Option<T>, BridgeError> {
    let t0 = Instant::now();
    while t0.elapsed() < wait {
        if stop.is_set() {
            return Ok(None);
        }
        let replies = session.get(key).timeout(QUERY_TIMEOUT).wait().map_err(z("asking the other host"))?;
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result()
                && let Ok(v) = serde_json::from_slice::<T>(&sample.payload().to_bytes())
            {
                return Ok(Some(v));
            }
        }
        std::thread::sleep(PROBE_EVERY);
    }
    Err(BridgeError::NoAnswer { remote: remote.name(), key: key.into(), waited_s: wait.as_secs_f64() })
}

/// The slave host's estimate of the clocks' offset against the master host's
/// `clock` queryable.
pub(crate) fn measure_clock(
    session: &zenoh::Session,
    keys: &Keys,
    method: ClockSync,
    wait: Duration,
    stop: &StopFlag,
) -> Result<Option<ClockOffset>, BridgeError> {
    let mut exchanges = Vec::with_capacity(CLOCK_EXCHANGES);
    let mut master_realtime = None;
    let t0 = Instant::now();
    while exchanges.len() < CLOCK_EXCHANGES {
        if stop.is_set() {
            return Ok(None);
        }
        if t0.elapsed() > wait {
            return Err(BridgeError::NoAnswer {
                remote: Role::Master.name(),
                key: keys.clock(),
                waited_s: wait.as_secs_f64(),
            });
        }
        let t1 = monotonic_ns();
        let replies =
            session.get(keys.clock()).timeout(QUERY_TIMEOUT).wait().map_err(z("asking the clock"))?;
        let Ok(reply) = replies.recv() else {
            // No answer (the master host not reachable yet): ask again soon,
            // not at once.
            std::thread::sleep(PROBE_EVERY);
            continue;
        };
        let t4 = monotonic_ns();
        let Ok(sample) = reply.result() else {
            std::thread::sleep(PROBE_EVERY);
            continue;
        };
        let bytes = sample.payload().to_bytes();
        if bytes.len() != 24 {
            continue;
        }
        let word = |i: usize| u64::from_le_bytes(bytes[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
        exchanges.push(Exchange { t1, t2: word(0), t3: word(1), t4 });
        master_realtime = Some(word(2) as i64);
    }
    Ok(match method {
        ClockSync::Estimate => ClockOffset::estimate(&exchanges),
        ClockSync::Trust => master_realtime.map(|m| ClockOffset::trusted(m, realtime_minus_monotonic_ns())),
    })
}

/// The bridge's ports on this host's iceoryx2 services.
#[derive(Debug)]
pub(crate) struct LocalPorts {
    /// READY and DONE (its own, and the other side's DONE for the channel).
    pub(crate) status: iceoryx2::port::publisher::Publisher<ipc::Service, Status, ()>,
    /// This host's processes' READY, DONE, STOPPED.
    pub(crate) statuses: iceoryx2::port::subscriber::Subscriber<ipc::Service, Status, ()>,
    /// The launcher's START and STOP.
    pub(crate) control_in: iceoryx2::port::subscriber::Subscriber<ipc::Service, Control, ()>,
    /// The other host's START (slave host) and STOP.
    pub(crate) control_out: iceoryx2::port::publisher::Publisher<ipc::Service, Control, ()>,
}

impl LocalPorts {
    pub(crate) fn open(ipc: &Ipc) -> Result<Self, BridgeError> {
        Ok(Self {
            status: ipc.publisher::<Status>(services::STATUS)?,
            statuses: ipc.subscriber::<Status>(services::STATUS)?,
            control_in: ipc.subscriber::<Control>(services::CONTROL)?,
            control_out: ipc.publisher::<Control>(services::CONTROL)?,
        })
    }

    pub(crate) fn announce(&self, process: u32, state: u32) {
        let _ = self.status.send_copy(Status { process, state, pid: u64::from(std::process::id()) });
    }

    pub(crate) fn command(&self, command: u32, epoch_ns: u64) {
        let _ = self.control_out.send_copy(Control { command, reserved: 0, epoch_ns });
    }

    /// Slave host: until its side and channel are READY (false: stopped).
    pub(crate) fn wait_for_ready(&self, wait: Duration, stop: &StopFlag) -> Result<bool, BridgeError> {
        let mut seen = Vec::new();
        let t0 = Instant::now();
        while !(seen.contains(&Process::Slave) && seen.contains(&Process::Channel)) {
            if stop.is_set() {
                return Ok(false);
            }
            if t0.elapsed() > wait {
                return Err(BridgeError::Runtime(RuntimeError::StartTimeout(wait.as_secs())));
            }
            while let Ok(Some(s)) = self.statuses.receive() {
                if s.payload().state == Status::READY
                    && let Some(p) = process_from_code(s.payload().process)
                {
                    seen.push(p);
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(true)
    }

    /// Master host: the launcher's START epoch (`None`: stopped first).
    pub(crate) fn wait_for_start(&self, stop: &StopFlag) -> Option<u64> {
        while !stop.is_set() {
            if let Ok(Some(c)) = self.control_in.receive() {
                match c.payload().command {
                    Control::START => return Some(c.payload().epoch_ns),
                    Control::STOP => stop.set(),
                    _ => {}
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }
}
