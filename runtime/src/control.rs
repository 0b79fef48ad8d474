//! A process's end of the launcher's `control` and `status` services: READY,
//! then START with the epoch (or STOP), STOP once a tick, DONE (or STOPPED, if
//! it ended early) at the end.

use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use teleop_common::vocab::Process;

use crate::RuntimeError;
use crate::ipc::Ipc;
use crate::signals::StopFlag;
use crate::wire::{Control, Status, process_code, services};

/// How long a process waits for the launcher's start command.
pub const START_TIMEOUT: Duration = Duration::from_secs(30);

/// How often a process waiting for START repeats its READY.
pub const READY_REPEAT: Duration = Duration::from_millis(100);

/// The control and status ports of one process.
#[derive(Debug)]
pub struct ControlPorts {
    process: Process,
    control: Subscriber<ipc::Service, Control, ()>,
    status: Publisher<ipc::Service, Status, ()>,
    stop: StopFlag,
}

impl ControlPorts {
    /// Opens both services for `process`; `stop` is set by signals and by STOP.
    pub fn open(ipc: &Ipc, process: Process, stop: &StopFlag) -> Result<Self, RuntimeError> {
        Ok(Self {
            process,
            control: ipc.subscriber::<Control>(services::CONTROL)?,
            status: ipc.publisher::<Status>(services::STATUS)?,
            stop: stop.clone(),
        })
    }

    fn announce(&self, state: u32) -> Result<(), RuntimeError> {
        self.status
            .send_copy(Status {
                process: process_code(self.process),
                state,
                pid: u64::from(std::process::id()),
            })
            .map(|_| ())
            .map_err(|e| RuntimeError::ipc("publishing a status", e))
    }

    /// Publishes READY without waiting (a restarted process joining a run).
    pub fn announce_ready(&self) -> Result<(), RuntimeError> {
        self.announce(Status::READY)
    }

    /// Publishes READY and waits for START (or STOP / a signal). Returns the
    /// epoch, or `None` if told to stop first.
    ///
    /// READY is repeated every [`READY_REPEAT`] until START: a reader that
    /// subscribes to `status` later (a bridge opening its Zenoh session first)
    /// still hears it (the service keeps no history).
    pub fn ready_then_wait_for_start(&self, timeout: Duration) -> Result<Option<u64>, RuntimeError> {
        self.announce(Status::READY)?;
        let t0 = Instant::now();
        let mut announced = t0;
        while t0.elapsed() < timeout {
            if self.stop.is_set() {
                return Ok(None);
            }
            if announced.elapsed() >= READY_REPEAT {
                self.announce(Status::READY)?;
                announced = Instant::now();
            }
            while let Ok(Some(c)) = self.control.receive() {
                match c.payload().command {
                    Control::START => return Ok(Some(c.payload().epoch_ns)),
                    Control::STOP => return Ok(None),
                    _ => {}
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Err(RuntimeError::StartTimeout(timeout.as_secs()))
    }

    /// True if a signal or the launcher's STOP asked this process to stop
    /// (checked once a tick; no allocation).
    #[inline]
    pub fn stop_requested(&self) -> bool {
        if self.stop.is_set() {
            return true;
        }
        while let Ok(Some(c)) = self.control.receive() {
            if c.payload().command == Control::STOP {
                self.stop.set();
            }
        }
        self.stop.is_set()
    }

    /// Publishes DONE (this process ran to its end) or STOPPED (it ended early);
    /// either way its log is complete.
    pub fn announce_end(&self, completed: bool) -> Result<(), RuntimeError> {
        self.announce(if completed { Status::DONE } else { Status::STOPPED })
    }
}
