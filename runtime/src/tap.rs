//! A tap: a foreign reader of an instance's streams (docs/WIRE.md, "Tapping a
//! run"). `teleop watch`, `teleop run`'s live status and the tests use it.
//!
//! A tap opens services, never creates them (a service a tap created would get
//! the tap's settings and the run could not open it), requires the wire layout
//! attribute, and attaches to each stream as soon as the run creates it. Its
//! subscribers use the service's queue of 1024 samples with safe overflow: a
//! tap that reads too slowly loses its own oldest samples and nobody else's.

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;

use crate::RuntimeError;
use crate::ipc::Ipc;
use crate::wire::{Control, ProfileState, Status, WIRE_LAYOUT_VERSION, WireSample, services};

/// The four sample streams, in [`Stream::ALL`] order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    /// `master_to_channel`: the master's samples as it publishes them.
    MasterOut,
    /// `slave_to_channel`: the slave's samples as it publishes them.
    SlaveOut,
    /// `channel_to_slave`: master samples as the channel releases them.
    ToSlave,
    /// `channel_to_master`: slave samples as the channel releases them.
    ToMaster,
}

impl Stream {
    /// All four.
    pub const ALL: [Stream; 4] = [Stream::MasterOut, Stream::SlaveOut, Stream::ToSlave, Stream::ToMaster];

    /// The service leaf.
    pub fn leaf(self) -> &'static str {
        match self {
            Stream::MasterOut => services::MASTER_TO_CHANNEL,
            Stream::SlaveOut => services::SLAVE_TO_CHANNEL,
            Stream::ToSlave => services::CHANNEL_TO_SLAVE,
            Stream::ToMaster => services::CHANNEL_TO_MASTER,
        }
    }
}

/// One event a tap sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Seen {
    /// A sample on a stream.
    Sample(Stream, WireSample),
    /// The launcher's command (START with its epoch, or STOP).
    Control(Control),
    /// A process's status (READY, DONE, STOPPED).
    Status(Status),
    /// The profile in force per direction (the channel's announcement).
    Profiles(ProfileState),
}

type Sub<T> = Subscriber<ipc::Service, T, ()>;

/// A tap on one instance.
#[derive(Debug)]
pub struct Tap {
    ipc: Ipc,
    streams: [Option<Sub<WireSample>>; 4],
    control: Option<Sub<Control>>,
    status: Option<Sub<Status>>,
    profiles: Option<Sub<ProfileState>>,
}

impl Tap {
    /// A tap node named `name` (it must not start with `teleop.`, which marks
    /// Teleop's own nodes) on `instance`; it attaches on [`Tap::attach`].
    pub fn new(instance: &str, name: &str) -> Result<Self, RuntimeError> {
        if name.starts_with(crate::wire::NODE_PREFIX) {
            return Err(RuntimeError::ipc(
                format!("tap node name {name:?}"),
                std::io::Error::other(format!(
                    "a tap's name must not start with {:?} (Teleop's own nodes)",
                    crate::wire::NODE_PREFIX
                )),
            ));
        }
        Ok(Self {
            ipc: Ipc::named(instance, name)?,
            streams: Default::default(),
            control: None,
            status: None,
            profiles: None,
        })
    }

    /// Opens every service the run has created since the last call; true
    /// once all four streams are attached. A service of another wire layout
    /// is an error naming both layouts.
    pub fn attach(&mut self) -> Result<bool, RuntimeError> {
        for (i, stream) in Stream::ALL.into_iter().enumerate() {
            if self.streams[i].is_none() {
                self.streams[i] = self.open::<WireSample>(stream.leaf())?;
            }
        }
        if self.control.is_none() {
            self.control = self.open::<Control>(services::CONTROL)?;
        }
        if self.status.is_none() {
            self.status = self.open::<Status>(services::STATUS)?;
        }
        if self.profiles.is_none() {
            self.profiles = self.open::<ProfileState>(services::PROFILES)?;
        }
        Ok(self.streams.iter().all(Option::is_some))
    }

    /// True if `stream` is attached.
    pub fn attached(&self, stream: Stream) -> bool {
        self.streams[stream as usize].is_some()
    }

    fn open<T: std::fmt::Debug + ZeroCopySend>(&self, leaf: &str) -> Result<Option<Sub<T>>, RuntimeError> {
        let name: ServiceName = services::name(self.ipc.instance(), leaf)
            .as_str()
            .try_into()
            .map_err(|e| RuntimeError::ipc("service name", e))?;
        let factory = match self
            .ipc
            .node()
            .service_builder(&name)
            .publish_subscribe::<T>()
            .open_with_attributes(&crate::ipc::layout_verifier()?)
        {
            Ok(f) => f,
            Err(PublishSubscribeOpenError::DoesNotExist)
            | Err(PublishSubscribeOpenError::InsufficientPermissions)
            | Err(PublishSubscribeOpenError::ServiceInCorruptedState)
            | Err(PublishSubscribeOpenError::IsMarkedForDestruction)
            | Err(PublishSubscribeOpenError::HangsInCreation) => return Ok(None),
            Err(PublishSubscribeOpenError::IncompatibleAttributes) => {
                let found = crate::ipc::service_layout(
                    self.ipc.node().config(),
                    &name,
                    MessagingPattern::PublishSubscribe,
                )?
                .unwrap_or_else(|| "none".into());
                return Err(RuntimeError::WireLayout {
                    service: name.to_string(),
                    found,
                    expected: WIRE_LAYOUT_VERSION,
                });
            }
            Err(e) => return Err(RuntimeError::ipc(format!("opening {name}"), e)),
        };
        match factory.subscriber_builder().create() {
            Ok(s) => Ok(Some(s)),
            Err(e) => Err(RuntimeError::ipc(
                format!("subscribing to {name} (are {} taps attached already?)", crate::ipc::MAX_TAPS),
                e,
            )),
        }
    }

    /// Hands every sample, command and status received since the last call to
    /// `seen`, stream by stream in arrival order; returns how many.
    pub fn poll(&mut self, mut seen: impl FnMut(Seen)) -> Result<usize, RuntimeError> {
        let mut n = 0;
        for (i, stream) in Stream::ALL.into_iter().enumerate() {
            if let Some(sub) = &self.streams[i] {
                while let Some(s) = sub.receive().map_err(|e| RuntimeError::ipc("receiving a sample", e))? {
                    seen(Seen::Sample(stream, *s.payload()));
                    n += 1;
                }
            }
        }
        if let Some(sub) = &self.control {
            while let Some(s) = sub.receive().map_err(|e| RuntimeError::ipc("receiving a command", e))? {
                seen(Seen::Control(*s.payload()));
                n += 1;
            }
        }
        if let Some(sub) = &self.status {
            while let Some(s) = sub.receive().map_err(|e| RuntimeError::ipc("receiving a status", e))? {
                seen(Seen::Status(*s.payload()));
                n += 1;
            }
        }
        if let Some(sub) = &self.profiles {
            while let Some(s) = sub.receive().map_err(|e| RuntimeError::ipc("receiving the profiles", e))? {
                seen(Seen::Profiles(*s.payload()));
                n += 1;
            }
        }
        Ok(n)
    }
}
