//! Publishes made-up `FaceAttitude` samples the way `shieldposed` does:
//! loan uninitialised, initialise in place, fill, send, then notify the
//! event service so subscribers wake. Stops after `CYCLES` cycles (default
//! 50, every 100 ms).
//!
//! `cargo run -p shieldpose-shm-types --example fake_publisher [CYCLES]`

use core::time::Duration;

use iceoryx2::prelude::*;
use shieldpose_shm_types::{
    ATTITUDE_SERVICE, EVENT_SERVICE, FaceAttitude, PublishEvent, SolverOutcome, SupportAttitude, SupportStatus,
};

const SUPPORTS: u16 = 8;

fn main() -> Result<(), Box<dyn core::error::Error>> {
    let cycles: u64 = std::env::args().nth(1).map_or(Ok(50), |arg| arg.parse())?;
    let node = NodeBuilder::new().create::<ipc::Service>()?;
    let attitude =
        node.service_builder(&ATTITUDE_SERVICE.try_into()?).publish_subscribe::<FaceAttitude>().open_or_create()?;
    let event = node.service_builder(&EVENT_SERVICE.try_into()?).event().open_or_create()?;
    let publisher = attitude.publisher_builder().create()?;
    let notifier = event.notifier_builder().create()?;

    for cycle in 0..cycles {
        let mut sample = publisher.loan_uninit()?;
        let face = FaceAttitude::init_in_place(sample.payload_mut());
        face.cycle = cycle;
        for index in 0..SUPPORTS {
            let phase = (cycle as f64 + f64::from(index)) * 0.1;
            face.supports[usize::from(index)] = SupportAttitude {
                support_id: index + 1,
                solver_outcome: SolverOutcome::Converged.code(),
                status: if index == 3 { SupportStatus::STALE } else { SupportStatus::EMPTY },
                height_mm: 2_500.0 + 100.0 * phase.sin(),
                pitch_deg: 2.0 * phase.cos(),
                ..SupportAttitude::ZEROED
            };
        }
        face.supports_in_use = u32::from(SUPPORTS);
        // SAFETY: `init_in_place` initialised the whole payload.
        unsafe { sample.assume_init() }.send()?;
        notifier.notify_with_custom_event_id(EventId::new(PublishEvent::Attitude.event_id()))?;
        if node.wait(Duration::from_millis(100)).is_err() {
            break; // SIGINT / SIGTERM
        }
    }
    Ok(())
}
