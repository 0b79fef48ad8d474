//! iceoryx2 nodes and ports of one run instance.
//!
//! Every process opens the services through [`Ipc`], so each service is created
//! with one set of settings wherever it is first opened. The instance's
//! configuration uses the prefix `teleop_<instance>_`, which is what keeps two
//! runs' shared-memory files apart. Ports of `ipc::Service` are not `Send`: they
//! are created in the thread that uses them (the process's main thread); the
//! one port used from a thread Teleop does not own (the bridge's, on Zenoh's)
//! comes from a [`ThreadSafeIpc`].

use std::fmt::Debug;

use crate::wire::{
    NODE_PREFIX, ProfileRequest, ProfileResponse, WIRE_LAYOUT_KEY, WIRE_LAYOUT_VERSION, instance_prefix,
    services,
};
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue, AttributeVerifier};

use crate::RuntimeError;

/// Per-service publish-subscribe settings (all processes use the same;
/// docs/WIRE.md lists them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Spec {
    /// `subscriber_max_buffer_size`: samples a subscriber's queue holds.
    pub buffer: usize,
    /// `history_size`: samples a late subscriber receives on connecting.
    pub history: usize,
    /// `max_publishers`.
    pub max_publishers: usize,
    /// `max_subscribers`.
    pub max_subscribers: usize,
}

/// Event services' `max_notifiers`.
pub const EVENT_MAX_NOTIFIERS: usize = 4;
/// Event services' `max_listeners`.
pub const EVENT_MAX_LISTENERS: usize = 2;
/// The profile service's `max_servers`.
pub const PROFILE_MAX_SERVERS: usize = 1;
/// The profile service's `max_clients`.
pub const PROFILE_MAX_CLIENTS: usize = 4;

/// Foreign subscribers (taps: `teleop watch`, `teleop run`'s live status,
/// Python's `teleop_tap`, `iox2 service subscribe`) each data service admits
/// besides Teleop's own receiver. Each costs the publisher one more queue to
/// push into; safe overflow means a tap that never reads loses its own oldest
/// samples and nobody else's (docs/WIRE.md).
pub const MAX_TAPS: usize = 8;

/// The settings of the publish-subscribe service `leaf`.
pub fn spec(leaf: &str) -> Spec {
    match leaf {
        // A channel wake can release a burst (after a stall); a side drains every
        // tick. 1024 samples hold 0.1 s at 10 kHz.
        services::MASTER_TO_CHANNEL
        | services::SLAVE_TO_CHANNEL
        | services::CHANNEL_TO_MASTER
        | services::CHANNEL_TO_SLAVE => {
            Spec { buffer: 1024, history: 0, max_publishers: 1, max_subscribers: 2 + MAX_TAPS }
        }
        services::GRANT_TO_MASTER | services::GRANT_TO_SLAVE => {
            Spec { buffer: 64, history: 0, max_publishers: 1, max_subscribers: 1 }
        }
        // The three processes and a bridge (and a tap: history 1 hands a late
        // one START). Across hosts the slave host's bridge publishes too.
        services::CONTROL => Spec { buffer: 8, history: 1, max_publishers: 2, max_subscribers: 4 + MAX_TAPS },
        // The profile in force: only taps read it; history 1 for a late one.
        services::PROFILES => {
            Spec { buffer: 4, history: 1, max_publishers: 1, max_subscribers: 2 + MAX_TAPS }
        }
        // A side and its outside plant, one message each way a tick; history 1
        // hands a side that subscribes late the plant's initial state.
        services::MASTER_PLANT_TORQUE | services::SLAVE_PLANT_TORQUE => {
            Spec { buffer: 64, history: 0, max_publishers: 1, max_subscribers: 1 + MAX_TAPS }
        }
        services::MASTER_PLANT_STATE | services::SLAVE_PLANT_STATE => {
            Spec { buffer: 64, history: 1, max_publishers: 1, max_subscribers: 1 + MAX_TAPS }
        }
        // STATUS: the launcher and the channel read it (and taps: a run's end);
        // the three, a bridge and the two plants Teleop may launch publish.
        _ => Spec { buffer: 16, history: 0, max_publishers: 6, max_subscribers: 2 + MAX_TAPS },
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

/// Requires (and, creating a service, defines) the wire layout attribute.
pub(crate) fn layout_verifier() -> Result<AttributeVerifier, RuntimeError> {
    let key = AttributeKey::try_from(WIRE_LAYOUT_KEY).map_err(|e| RuntimeError::ipc("attribute key", e))?;
    let value = AttributeValue::try_from(WIRE_LAYOUT_VERSION.to_string().as_str())
        .map_err(|e| RuntimeError::ipc("attribute value", e))?;
    AttributeVerifier::new().require(&key, &value).map_err(|e| RuntimeError::ipc("wire layout attribute", e))
}

/// The wire layout an existing service `name` declares (`None`: it does not
/// exist, or declares none).
pub fn service_layout(
    cfg: &Config,
    name: &ServiceName,
    pattern: MessagingPattern,
) -> Result<Option<String>, RuntimeError> {
    let details =
        ipc::Service::details(name, cfg, pattern).map_err(|e| RuntimeError::ipc("service details", e))?;
    let Some(details) = details else { return Ok(None) };
    let key = AttributeKey::try_from(WIRE_LAYOUT_KEY).map_err(|e| RuntimeError::ipc("attribute key", e))?;
    let mut found = None;
    details.static_details.attributes().iter_key_values(&key, |v| {
        found = Some(v.to_string());
        CallbackProgression::Stop
    });
    Ok(found.or_else(|| Some("none".into())))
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

/// A node of one instance and the ports it opens, of the iceoryx2 service
/// type `S`: [`Ipc`] (`ipc::Service`, ports not `Send`) everywhere but where
/// a port is used from a thread it was not made in ([`ThreadSafeIpc`]: the
/// bridge's receiving callback, on Zenoh's thread). Both open the same
/// services with the same settings.
#[derive(Debug)]
pub struct IpcOf<S: iceoryx2::service::Service> {
    node: Node<S>,
    instance: String,
}

/// The node of a Teleop process ([`IpcOf`] with `ipc::Service`).
pub type Ipc = IpcOf<ipc::Service>;

/// A node whose ports are `Send + Sync` (`ipc_threadsafe::Service`: each port
/// behind a mutex).
pub type ThreadSafeIpc = IpcOf<ipc_threadsafe::Service>;

impl<S: iceoryx2::service::Service> IpcOf<S> {
    /// Creates Teleop's node `teleop.<name>` in `instance`. Dead nodes of earlier runs of the
    /// instance (a SIGKILLed run) are cleaned up by iceoryx2 on creation.
    pub fn new(instance: &str, name: &str) -> Result<Self, RuntimeError> {
        Self::named(instance, &crate::wire::node_name(name))
    }

    /// Creates a node with exactly the name `name` (a tap's, which does not
    /// take Teleop's [`NODE_PREFIX`]).
    pub fn named(instance: &str, name: &str) -> Result<Self, RuntimeError> {
        let cfg = instance_config(instance)?;
        let node_name: NodeName = name.try_into().map_err(|e| RuntimeError::ipc("node name", e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&cfg)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| RuntimeError::ipc(format!("creating node {name}"), e))?;
        Ok(Self { node, instance: instance.to_string() })
    }

    /// The underlying node.
    pub fn node(&self) -> &Node<S> {
        &self.node
    }

    /// The instance.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// Refuses a service that exists with another wire layout (a process of
    /// another Teleop version, or a tap that created it by mistake), naming
    /// both layouts, instead of retrying an open that cannot succeed.
    fn check_layout(&self, name: &ServiceName, pattern: MessagingPattern) -> Result<(), RuntimeError> {
        match service_layout(self.node.config(), name, pattern)? {
            Some(v) if v != WIRE_LAYOUT_VERSION.to_string() => Err(RuntimeError::WireLayout {
                service: name.to_string(),
                found: v,
                expected: WIRE_LAYOUT_VERSION,
            }),
            _ => Ok(()),
        }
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
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>, RuntimeError> {
        let s = spec(leaf);
        let name = self.service_name(leaf)?;
        let verifier = layout_verifier()?;
        self.check_layout(&name, MessagingPattern::PublishSubscribe)?;
        open_with_retry(&format!("opening service {leaf}"), || {
            self.node
                .service_builder(&name)
                .publish_subscribe::<T>()
                .subscriber_max_buffer_size(s.buffer)
                .history_size(s.history)
                .max_publishers(s.max_publishers)
                .max_subscribers(s.max_subscribers)
                .enable_safe_overflow(true)
                .open_or_create_with_attributes(&verifier)
        })
    }

    /// A publisher on `leaf`.
    pub fn publisher<T: Debug + ZeroCopySend>(
        &self,
        leaf: &str,
    ) -> Result<Publisher<S, T, ()>, RuntimeError> {
        self.pubsub::<T>(leaf)?
            .publisher_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("publisher {leaf}"), e))
    }

    /// A subscriber on `leaf` with the service's full buffer.
    pub fn subscriber<T: Debug + ZeroCopySend>(
        &self,
        leaf: &str,
    ) -> Result<Subscriber<S, T, ()>, RuntimeError> {
        self.pubsub::<T>(leaf)?
            .subscriber_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("subscriber {leaf}"), e))
    }

    fn event(
        &self,
        leaf: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, RuntimeError> {
        let name = self.service_name(leaf)?;
        let verifier = layout_verifier()?;
        self.check_layout(&name, MessagingPattern::Event)?;
        open_with_retry(&format!("opening event {leaf}"), || {
            self.node
                .service_builder(&name)
                .event()
                .max_notifiers(EVENT_MAX_NOTIFIERS)
                .max_listeners(EVENT_MAX_LISTENERS)
                .open_or_create_with_attributes(&verifier)
        })
    }

    /// A notifier on the event service `leaf`.
    pub fn notifier(&self, leaf: &str) -> Result<Notifier<S>, RuntimeError> {
        self.event(leaf)?
            .notifier_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("notifier {leaf}"), e))
    }

    /// A listener on the event service `leaf`.
    pub fn listener(&self, leaf: &str) -> Result<Listener<S>, RuntimeError> {
        self.event(leaf)?
            .listener_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("listener {leaf}"), e))
    }
}

impl Ipc {
    fn profile_service(&self) -> Result<ProfileFactory, RuntimeError> {
        let name = self.service_name(services::PROFILE)?;
        let verifier = layout_verifier()?;
        self.check_layout(&name, MessagingPattern::RequestResponse)?;
        open_with_retry("opening the profile service", || {
            self.node
                .service_builder(&name)
                .request_response::<ProfileRequest, ProfileResponse>()
                .max_servers(PROFILE_MAX_SERVERS)
                .max_clients(PROFILE_MAX_CLIENTS)
                .open_or_create_with_attributes(&verifier)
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

/// A live iceoryx2 node of an instance.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveNode {
    /// Its name (`teleop.*` for Teleop's own, anything else for a tap).
    pub name: String,
    /// Its process.
    pub pid: i32,
    /// Its process's executable.
    pub executable: String,
}

impl LiveNode {
    /// True for a node of Teleop's own processes (the name starts with
    /// [`NODE_PREFIX`]); false for a tap.
    pub fn is_teleop(&self) -> bool {
        self.name.starts_with(NODE_PREFIX)
    }
}

/// The live nodes of `instance`: Teleop's own (another run) and foreign ones
/// (taps waiting for or watching a run).
pub fn live_nodes(instance: &str) -> Result<Vec<LiveNode>, RuntimeError> {
    let cfg = instance_config(instance)?;
    let mut alive = Vec::new();
    Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Alive(view) = state {
            let (name, pid, executable) = match view.details() {
                Some(d) => (d.name().to_string(), d.process_id().value(), d.executable().to_string()),
                None => (String::new(), 0, String::new()),
            };
            alive.push(LiveNode { name, pid, executable });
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
