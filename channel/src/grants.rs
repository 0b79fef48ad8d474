//! Where the virtual clock's grants go (MODEL §7, the lockstep): each side's
//! grant service and wake-up event over iceoryx2 ([`ShmGrants`]), or memory
//! ([`MemGrants`], for the clock's conformance suite).

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use teleop_common::control::Role;
use teleop_common::vocab::PerRole;
use teleop_runtime::RuntimeError;
use teleop_runtime::ipc::Ipc;
use teleop_runtime::wire::{Grant, services};

/// Where the virtual clock's grants go: to each side's grant service and its
/// wake-up event ([`ShmGrants`]), or to memory ([`MemGrants`], for tests).
pub trait GrantPorts {
    /// Grants `receiver` every tick through `tick`.
    fn grant(&mut self, receiver: Role, tick: u64) -> Result<(), RuntimeError>;
}

/// A receiver's grant port (virtual clock).
#[derive(Debug)]
pub struct GrantPort {
    grants: Publisher<ipc::Service, Grant, ()>,
    wake: Notifier<ipc::Service>,
}

/// Both sides' grant ports over iceoryx2.
#[derive(Debug)]
pub struct ShmGrants {
    ports: PerRole<GrantPort>,
}

impl ShmGrants {
    /// Opens both sides' grant ports.
    pub fn open(ipc: &Ipc) -> Result<Self, RuntimeError> {
        let port = |grants, wake| -> Result<GrantPort, RuntimeError> {
            Ok(GrantPort { grants: ipc.publisher::<Grant>(grants)?, wake: ipc.notifier(wake)? })
        };
        Ok(Self {
            ports: PerRole {
                master: port(services::GRANT_TO_MASTER, services::MASTER_WAKE)?,
                slave: port(services::GRANT_TO_SLAVE, services::SLAVE_WAKE)?,
            },
        })
    }
}

impl GrantPorts for ShmGrants {
    #[inline]
    fn grant(&mut self, receiver: Role, tick: u64) -> Result<(), RuntimeError> {
        let port = &self.ports[receiver];
        port.grants
            .send_copy(Grant { tick })
            .map_err(|e| RuntimeError::GrantSend { tick, source: Box::new(e) })?;
        let _ = port.wake.notify();
        Ok(())
    }
}

/// Grants kept in memory, each side's in order (tests).
#[derive(Debug, Default, Clone)]
pub struct MemGrants {
    /// Every grant to each side, in order.
    pub granted: PerRole<Vec<u64>>,
}

impl GrantPorts for MemGrants {
    fn grant(&mut self, receiver: Role, tick: u64) -> Result<(), RuntimeError> {
        self.granted[receiver].push(tick);
        Ok(())
    }
}
