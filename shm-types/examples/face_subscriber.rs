//! Prints one line per `FaceAttitude` sample, woken by the event service
//! through a `WaitSet` (no polling). Stops after `SAMPLES` samples (default
//! 20) or 10 s without an event.
//!
//! `cargo run -p shieldpose-shm-types --example face_subscriber [SAMPLES]`

use core::time::Duration;

use iceoryx2::prelude::*;
use shieldpose_shm_types::{ATTITUDE_SERVICE, EVENT_SERVICE, FaceAttitude, PublishEvent};

fn main() -> Result<(), Box<dyn core::error::Error>> {
    let wanted: usize = std::env::args().nth(1).map_or(Ok(20), |arg| arg.parse())?;
    let node = NodeBuilder::new().create::<ipc::Service>()?;
    let attitude =
        node.service_builder(&ATTITUDE_SERVICE.try_into()?).publish_subscribe::<FaceAttitude>().open_or_create()?;
    let event = node.service_builder(&EVENT_SERVICE.try_into()?).event().open_or_create()?;
    let subscriber = attitude.subscriber_builder().create()?;
    let listener = event.listener_builder().create()?;

    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let _guard = waitset.attach_notification(&listener)?;
    let mut printed = 0;
    while printed < wanted {
        let mut woken = false;
        waitset.wait_and_process_once_with_timeout(
            |_| {
                woken = true;
                CallbackProgression::Continue
            },
            Duration::from_secs(10),
        )?;
        if !woken {
            println!("no event for 10 s, giving up");
            break;
        }
        // Drain the listener's event ids, then every waiting sample.
        let mut attitude_events = 0;
        listener.try_wait(|activation| {
            if PublishEvent::from_event_id(activation.id.as_value()) == Some(PublishEvent::Attitude) {
                attitude_events += 1;
            }
        })?;
        while let Some(sample) = subscriber.receive()? {
            let supports = sample.in_use();
            let flagged: Vec<String> = supports
                .iter()
                .filter(|support| !support.status.is_empty())
                .map(|support| {
                    let names: Vec<&str> = support.status.names().collect();
                    format!("{}:{}", support.support_id, names.join("|"))
                })
                .collect();
            let mean_height =
                supports.iter().map(|support| support.height_mm).sum::<f64>() / supports.len().max(1) as f64;
            println!(
                "cycle {:6}  supports {:3}  mean height {:8.1} mm  flags [{}]  ({attitude_events} event(s))",
                sample.cycle,
                supports.len(),
                mean_height,
                flagged.join(" ")
            );
            printed += 1;
        }
    }
    Ok(())
}
