//! iceoryx2 plumbing shared by the tools: the explicit config file, a node that ends its waits
//! on SIGTERM/SIGINT, and waiting for the daemon's services instead of failing when the daemon
//! is not up yet (systemd starts the tools beside it, and they outlive its restarts).

use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenError;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
pub use shieldpose_shm_types::ipc;
use shieldpose_shm_types::{AlarmRecord, FaceAttitude, IpcError, ServiceNames};
use std::path::Path;
use std::time::Duration;
use tracing::info;

/// Everything that stops a subscriber tool.
#[derive(Debug, thiserror::Error)]
pub enum SubscriberError {
    /// iceoryx2 could not set up or use a port.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// A log file could not be created or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
}

/// Loads `path` as the process-wide iceoryx2 config (first thing, before any node exists).
///
/// # Errors
/// [`SubscriberError::Ipc`] when the file cannot be read or parsed.
pub fn load_iceoryx2_config(path: Option<&Path>) -> Result<(), SubscriberError> {
    if let Some(path) = path {
        let fp = FilePath::new(path.as_os_str().as_encoded_bytes()).map_err(ipc("iceoryx2 config path"))?;
        Config::setup_global_config_from_file(&fp).map_err(ipc("loading the iceoryx2 config"))?;
        info!(path = %path.display(), "iceoryx2 config loaded");
    }
    Ok(())
}

/// A node named `name` that turns SIGTERM/SIGINT into the end of its waits (`wait` returns an
/// error, a WaitSet returns `TerminationRequest`).
///
/// # Errors
/// [`SubscriberError::Ipc`].
pub fn node(name: &str) -> Result<Node<ipc::Service>, SubscriberError> {
    Ok(NodeBuilder::new()
        .name(&name.try_into().map_err(ipc("node name"))?)
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(ipc("creating the node"))?)
}

/// The daemon's attitude and event services, opened.
pub struct DaemonServices {
    /// The attitude service.
    pub attitude: PubSubFactory<ipc::Service, FaceAttitude, ()>,
    /// The event service.
    pub event: EventFactory<ipc::Service>,
}

/// Converts a service name.
///
/// # Errors
/// [`SubscriberError::Ipc`] for a name iceoryx2 refuses.
pub fn service_name(name: &str) -> Result<ServiceName, SubscriberError> {
    Ok(name.try_into().map_err(ipc(name))?)
}

/// Waits until the daemon's services exist and opens them; `None` when a termination signal
/// arrived (or `give_up` passed) first. Logs once that it is waiting.
///
/// # Errors
/// [`SubscriberError::Ipc`] for errors other than "does not exist yet".
pub fn wait_for_daemon(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    give_up: Option<Duration>,
) -> Result<Option<DaemonServices>, SubscriberError> {
    let attitude_name = service_name(&names.attitude)?;
    let event_name = service_name(&names.event)?;
    let start = std::time::Instant::now();
    let mut said = false;
    loop {
        let attitude = node.service_builder(&attitude_name).publish_subscribe::<FaceAttitude>().open();
        if let Ok(attitude) = attitude {
            // The daemon creates the attitude service first and the event service right after:
            // between the two, "does not exist" only means "not yet".
            match node.service_builder(&event_name).event().open() {
                Ok(event) => return Ok(Some(DaemonServices { attitude, event })),
                Err(EventOpenError::DoesNotExist) => {}
                Err(e) => return Err(ipc(&names.event)(e).into()),
            }
        }
        if !said {
            info!(service = %names.attitude, "waiting for shieldposed's services");
            said = true;
        }
        if give_up.is_some_and(|g| start.elapsed() >= g) {
            return Ok(None);
        }
        if node.wait(Duration::from_millis(100)).is_err() {
            return Ok(None);
        }
    }
}

/// An attitude subscriber with `buffer` samples, clamped to what the service admits; returns it
/// with the buffer size used.
///
/// # Errors
/// [`SubscriberError::Ipc`].
pub fn attitude_subscriber(
    services: &DaemonServices,
    buffer: usize,
) -> Result<(Subscriber<ipc::Service, FaceAttitude, ()>, usize), SubscriberError> {
    let max = services.attitude.static_config().subscriber_max_buffer_size();
    let size = buffer.clamp(1, max.max(1));
    let sub = services.attitude.subscriber_builder().buffer_size(size).create().map_err(ipc("attitude subscriber"))?;
    Ok((sub, size))
}

/// A listener on the daemon's event service.
///
/// # Errors
/// [`SubscriberError::Ipc`].
pub fn listener(services: &DaemonServices) -> Result<Listener<ipc::Service>, SubscriberError> {
    Ok(services.event.listener_builder().create().map_err(ipc("event listener"))?)
}

/// A subscriber on the alarm service with the largest buffer it admits (so its history, the
/// active alarms, fits); `None` while `shieldpose alarm` has not created the service (callers
/// retry).
pub fn alarm_subscriber(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
) -> Option<Subscriber<ipc::Service, AlarmRecord, ()>> {
    let name = service_name(&names.alarm).ok()?;
    let svc = node.service_builder(&name).publish_subscribe::<AlarmRecord>().open().ok()?;
    let max = svc.static_config().subscriber_max_buffer_size();
    svc.subscriber_builder().buffer_size(max).create().ok()
}
