//! iceoryx2 nodes and ports of one run instance.
//!
//! Every process opens the services through [`Ipc`], so each service is created
//! with one set of settings wherever it is first opened. The instance's
//! configuration uses the prefix `teleop_<instance>_`, which is what keeps two
//! runs' shared-memory files apart. Ports of `ipc::Service` are not `Send`: they
//! are created in the thread that uses them (the process's main thread).

use std::fmt::Debug;

use crate::wire::{ProfileRequest, ProfileResponse, instance_prefix, services};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::RuntimeError;

/// Per-service settings (all processes use the same).
#[derive(Debug, Clone, Copy)]
struct Spec {
    buffer: usize,
    history: usize,
    max_publishers: usize,
    max_subscribers: usize,
}

fn spec(leaf: &str) -> Spec {
    match leaf {
        // A channel wake can release a burst (after a stall); a side drains every
        // tick. 1024 samples hold 0.1 s at 10 kHz.
        services::MASTER_TO_CHANNEL
        | services::SLAVE_TO_CHANNEL
        | services::CHANNEL_TO_MASTER
        | services::CHANNEL_TO_SLAVE => {
            Spec { buffer: 1024, history: 0, max_publishers: 1, max_subscribers: 2 }
        }
        services::GRANT_TO_MASTER | services::GRANT_TO_SLAVE => {
            Spec { buffer: 64, history: 0, max_publishers: 1, max_subscribers: 1 }
        }
        services::CONTROL => Spec { buffer: 8, history: 1, max_publishers: 1, max_subscribers: 4 },
        _ => Spec { buffer: 16, history: 0, max_publishers: 4, max_subscribers: 2 },
    }
}

/// Another process may be creating the same service at this instant (iceoryx2
/// then reports it as in creation or not yet complete): try again for up to a
/// second before giving up with the last error.
fn open_with_retry<T, E: std::error::Error + Send + Sync + 'static>(
    what: &str,
    mut open: impl FnMut() -> Result<T, E>,
) -> Result<T, RuntimeError> {
    let mut attempt = 1;
    loop {
        match open() {
            Ok(f) => return Ok(f),
            Err(e) if attempt >= 50 => return Err(RuntimeError::ipc(what, e)),
            Err(_) => {
                attempt += 1;
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
        }
    }
}

/// The profile service's port factory, server and client types.
type ProfileFactory = iceoryx2::service::port_factory::request_response::PortFactory<
    ipc::Service,
    ProfileRequest,
    (),
    ProfileResponse,
    (),
>;
/// The channel's end of the profile service.
pub type ProfileServer =
    iceoryx2::port::server::Server<ipc::Service, ProfileRequest, (), ProfileResponse, ()>;
/// `teleop profile set`'s end of the profile service.
pub type ProfileClient =
    iceoryx2::port::client::Client<ipc::Service, ProfileRequest, (), ProfileResponse, ()>;

/// The iceoryx2 configuration of an instance.
pub fn instance_config(instance: &str) -> Result<Config, RuntimeError> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(instance_prefix(instance).as_bytes())
        .map_err(|e| RuntimeError::ipc("instance prefix", e))?;
    Ok(cfg)
}

/// A node of one instance and the ports it opens.
#[derive(Debug)]
pub struct Ipc {
    node: Node<ipc::Service>,
    instance: String,
}

impl Ipc {
    /// Creates the node `name` in `instance`. Dead nodes of earlier runs of the
    /// instance (a SIGKILLed run) are cleaned up by iceoryx2 on creation.
    pub fn new(instance: &str, name: &str) -> Result<Self, RuntimeError> {
        let cfg = instance_config(instance)?;
        let node_name: NodeName = name.try_into().map_err(|e| RuntimeError::ipc("node name", e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&cfg)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| RuntimeError::ipc(format!("creating node {name}"), e))?;
        Ok(Self { node, instance: instance.to_string() })
    }

    /// The underlying node.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    fn service_name(&self, leaf: &str) -> Result<ServiceName, RuntimeError> {
        services::name(&self.instance, leaf)
            .as_str()
            .try_into()
            .map_err(|e| RuntimeError::ipc("service name", e))
    }

    fn pubsub<T: Debug + ZeroCopySend>(
        &self,
        leaf: &str,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        RuntimeError,
    > {
        let s = spec(leaf);
        let name = self.service_name(leaf)?;
        open_with_retry(&format!("opening service {leaf}"), || {
            self.node
                .service_builder(&name)
                .publish_subscribe::<T>()
                .subscriber_max_buffer_size(s.buffer)
                .history_size(s.history)
                .max_publishers(s.max_publishers)
                .max_subscribers(s.max_subscribers)
                .enable_safe_overflow(true)
                .open_or_create()
        })
    }

    /// A publisher on `leaf`.
    pub fn publisher<T: Debug + ZeroCopySend>(
        &self,
        leaf: &str,
    ) -> Result<Publisher<ipc::Service, T, ()>, RuntimeError> {
        self.pubsub::<T>(leaf)?
            .publisher_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("publisher {leaf}"), e))
    }

    /// A subscriber on `leaf` with the service's full buffer.
    pub fn subscriber<T: Debug + ZeroCopySend>(
        &self,
        leaf: &str,
    ) -> Result<Subscriber<ipc::Service, T, ()>, RuntimeError> {
        self.pubsub::<T>(leaf)?
            .subscriber_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("subscriber {leaf}"), e))
    }

    fn event(
        &self,
        leaf: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, RuntimeError> {
        let name = self.service_name(leaf)?;
        open_with_retry(&format!("opening event {leaf}"), || {
            self.node.service_builder(&name).event().max_notifiers(4).max_listeners(2).open_or_create()
        })
    }

    /// A notifier on the event service `leaf`.
    pub fn notifier(&self, leaf: &str) -> Result<Notifier<ipc::Service>, RuntimeError> {
        self.event(leaf)?
            .notifier_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("notifier {leaf}"), e))
    }

    /// A listener on the event service `leaf`.
    pub fn listener(&self, leaf: &str) -> Result<Listener<ipc::Service>, RuntimeError> {
        self.event(leaf)?
            .listener_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("listener {leaf}"), e))
    }
}

impl Ipc {
    fn profile_service(&self) -> Result<ProfileFactory, RuntimeError> {
        let name = self.service_name(services::PROFILE)?;
        open_with_retry("opening the profile service", || {
            self.node
                .service_builder(&name)
                .request_response::<ProfileRequest, ProfileResponse>()
                .max_servers(1)
                .max_clients(4)
                .open_or_create()
        })
    }

    /// The channel's end of the profile service.
    pub fn profile_server(&self) -> Result<ProfileServer, RuntimeError> {
        self.profile_service()?.server_builder().create().map_err(|e| RuntimeError::ipc("profile server", e))
    }

    /// `teleop profile set`'s end of the profile service.
    pub fn profile_client(&self) -> Result<ProfileClient, RuntimeError> {
        self.profile_service()?.client_builder().create().map_err(|e| RuntimeError::ipc("profile client", e))
    }
}

/// True if any node of `instance` is alive (another run uses the name).
pub fn instance_has_live_nodes(instance: &str) -> Result<bool, RuntimeError> {
    let cfg = instance_config(instance)?;
    let mut alive = false;
    Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Alive(_) = state {
            alive = true;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| RuntimeError::ipc("listing nodes", e))?;
    Ok(alive)
}

/// Removes what dead nodes of `instance` left behind (after a SIGKILL).
pub fn cleanup_dead_nodes(instance: &str) -> Result<usize, RuntimeError> {
    let cfg = instance_config(instance)?;
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| RuntimeError::ipc("listing nodes", e))?;
    let mut cleaned = 0;
    for view in dead {
        if view.try_remove_stale_resources().is_ok() {
            cleaned += 1;
        }
    }
    Ok(cleaned)
}
