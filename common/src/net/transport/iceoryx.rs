//! The `ipc` backend: iceoryx2 publish-subscribe of byte slices in shared memory. A
//! publisher loans a slice, the caller writes the message into it and the subscriber
//! reads that same memory: no copy between processes.

use super::{PortLimits, TransportError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::ipc_threadsafe;

// Thread-safe ports: services move them into worker threads.
type Svc = ipc_threadsafe::Service;

/// Publishers per topic: every actor of a host-wide fleet can write to one shard.
const MAX_PUBLISHERS: usize = 256;
/// Subscribers per topic (evaluators and dashboards beside the learner on weights).
const MAX_SUBSCRIBERS: usize = 16;
/// Loans a publisher holds at once: it fills one message at a time.
const MAX_LOANS: usize = 2;

fn err(what: &'static str) -> impl FnOnce(String) -> TransportError {
    move |detail| TransportError::Ipc { what, detail }
}

pub(super) struct IpcNode {
    node: Node<Svc>,
}

impl IpcNode {
    pub(super) fn open() -> Result<Self, TransportError> {
        // iceoryx2 logs to stderr on its own; only its errors are worth a line there (IOX2_LOG_LEVEL overrides).
        set_log_level_from_env_or(LogLevel::Error);
        let node = NodeBuilder::new()
            .create::<Svc>()
            .map_err(|e| err("node creation failed")(e.to_string()))?;
        Ok(Self { node })
    }

    fn service(&self, key: &str, limits: PortLimits) -> Result<PubSubFactory, TransportError> {
        let name: ServiceName =
            key.try_into()
                .map_err(|e: iceoryx2::service::service_name::ServiceNameError| {
                    err("bad service name")(format!("{key:?}: {e:?}"))
                })?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<[u8]>()
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_PUBLISHERS + MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(limits.queue_depth)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(false)
            .open_or_create()
            .map_err(|e| {
                err("service open failed (another process may use other limits on this topic)")(
                    format!("{key}: {e:?}"),
                )
            })
    }

    pub(super) fn publisher(
        &self,
        key: &str,
        limits: PortLimits,
    ) -> Result<IpcPublisher, TransportError> {
        let service = self.service(key, limits)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(limits.max_message_bytes)
            .max_loaned_samples(MAX_LOANS)
            // A full subscriber queue drops the message instead of blocking the sender.
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| err("publisher creation failed")(format!("{key}: {e:?}")))?;
        Ok(IpcPublisher { publisher, service })
    }

    pub(super) fn subscriber(
        &self,
        key: &str,
        limits: PortLimits,
    ) -> Result<IpcSubscriber, TransportError> {
        let service = self.service(key, limits)?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| err("subscriber creation failed")(format!("{key}: {e:?}")))?;
        Ok(IpcSubscriber { subscriber })
    }
}

type PubSubFactory = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [u8], ()>;

pub(super) struct IpcPublisher {
    publisher: Publisher<Svc, [u8], ()>,
    service: PubSubFactory,
}

impl IpcPublisher {
    pub(super) fn has_receivers(&self) -> bool {
        self.service.dynamic_config().number_of_subscribers() > 0
    }

    pub(super) fn send_with(
        &mut self,
        len: usize,
        fill: impl FnOnce(&mut [u8]),
    ) -> Result<bool, TransportError> {
        let mut sample = match self.publisher.loan_slice(len) {
            Ok(s) => s,
            // Every slot is still held by slow subscribers: the message is dropped.
            Err(iceoryx2::port::LoanError::ExceedsMaxLoans)
            | Err(iceoryx2::port::LoanError::OutOfMemory) => return Ok(false),
            Err(e) => return Err(err("loan failed")(format!("{e:?}"))),
        };
        fill(sample.payload_mut());
        let receivers = sample
            .send()
            .map_err(|e| err("send failed")(format!("{e:?}")))?;
        Ok(receivers > 0)
    }
}

pub(super) struct IpcSubscriber {
    subscriber: Subscriber<Svc, [u8], ()>,
}

impl IpcSubscriber {
    pub(super) fn has_message(&self) -> Result<bool, TransportError> {
        self.subscriber
            .has_samples()
            .map_err(|e| err("connection failed")(format!("{e:?}")))
    }

    pub(super) fn try_recv_with<R>(
        &mut self,
        f: impl FnOnce(&[u8]) -> R,
    ) -> Result<Option<R>, TransportError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(f(sample.payload()))),
            Ok(None) => Ok(None),
            Err(e) => Err(err("receive failed")(format!("{e:?}"))),
        }
    }
}
