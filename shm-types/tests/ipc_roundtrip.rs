//! The payloads go through a real iceoryx2 IPC service: loaned uninitialised,
//! initialised in place, sent, received, and the listener woken by the event
//! service. Service names are made unique per process so parallel test runs
//! do not meet.

use core::time::Duration;

use iceoryx2::prelude::*;
use shieldpose_shm_types::{
    ATTITUDE_SERVICE, DaemonStats, EVENT_SERVICE, FaceAttitude, PublishEvent, STATS_SERVICE, SupportAttitude,
    SupportStatus,
};

fn unique(name: &str) -> ServiceName {
    let unique = format!("{name}/test-{}", std::process::id());
    ServiceName::new(&unique).expect("test service names are valid")
}

#[test]
fn face_attitude_and_stats_round_trip_over_ipc() -> Result<(), Box<dyn core::error::Error>> {
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>()?;

    let attitude =
        node.service_builder(&unique(ATTITUDE_SERVICE)).publish_subscribe::<FaceAttitude>().open_or_create()?;
    let stats = node.service_builder(&unique(STATS_SERVICE)).publish_subscribe::<DaemonStats>().open_or_create()?;
    let event = node.service_builder(&unique(EVENT_SERVICE)).event().open_or_create()?;

    let attitude_subscriber = attitude.subscriber_builder().create()?;
    let stats_subscriber = stats.subscriber_builder().create()?;
    let listener = event.listener_builder().create()?;
    let attitude_publisher = attitude.publisher_builder().create()?;
    let stats_publisher = stats.publisher_builder().create()?;
    let notifier = event.notifier_builder().create()?;

    let mut sample = attitude_publisher.loan_uninit()?;
    let face = FaceAttitude::init_in_place(sample.payload_mut());
    face.cycle = 42;
    face.supports_in_use = 2;
    face.supports[0] = SupportAttitude::unsolved(1);
    face.supports[1] =
        SupportAttitude { support_id: 2, height_mm: 2_345.5, status: SupportStatus::STALE, ..SupportAttitude::ZEROED };
    // SAFETY: `init_in_place` initialised the whole payload.
    let sample = unsafe { sample.assume_init() };
    sample.send()?;
    notifier.notify_with_custom_event_id(EventId::new(PublishEvent::Attitude.event_id()))?;

    // DaemonStats is small: writing it by value is fine.
    let daemon_stats = DaemonStats { cycles_total: 100, ..DaemonStats::ZEROED };
    stats_publisher.loan_uninit()?.write_payload(daemon_stats).send()?;

    let mut woken = Vec::new();
    listener.timed_wait(
        |activation| woken.push(PublishEvent::from_event_id(activation.id.as_value())),
        Duration::from_secs(5),
    )?;
    assert_eq!(woken, [Some(PublishEvent::Attitude)]);

    let received = attitude_subscriber.receive()?.expect("one attitude sample was sent");
    assert_eq!(received.cycle, 42);
    assert_eq!(received.in_use().len(), 2);
    assert_eq!(received.support(2).map(|s| s.height_mm), Some(2_345.5));
    assert!(!received.supports[0].has_geometry());
    let received_stats = stats_subscriber.receive()?.expect("one stats sample was sent");
    assert_eq!(received_stats.cycles_total, 100);
    Ok(())
}
