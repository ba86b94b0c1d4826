//! A one-screen live view of the published attitudes: a real iceoryx2 subscriber (its own node)
//! that renders the newest [`FaceAttitude`] and [`DaemonStats`] as a plain-text table with ANSI
//! screen clearing, so it works in any terminal and over ssh. Used by the daemon's demo and by
//! `shieldpose status`.

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shieldpose_shm_types::{DaemonStats, FaceAttitude, ServiceNames, SupportAttitude};
use std::fmt::Write as _;
use std::io::Write as _;
use std::time::{Duration, Instant};

/// Subscriptions of a viewer.
pub struct Viewer {
    node: Node<ipc::Service>,
    attitude: Subscriber<ipc::Service, FaceAttitude, ()>,
    stats: Subscriber<ipc::Service, DaemonStats, ()>,
}

/// Why a viewer could not subscribe.
#[derive(Debug, thiserror::Error)]
#[error("cannot subscribe to {service}: {detail} (is shieldposed running with the same --instance?)")]
pub struct ViewError {
    service: String,
    detail: String,
}

fn fmt_num(v: f64, width: usize, prec: usize) -> String {
    if v.is_finite() { format!("{v:>width$.prec$}") } else { format!("{:>width$}", "-") }
}

/// Appends the table for `face` (and `stats`) to `out`.
pub fn render(face: &FaceAttitude, stats: Option<&DaemonStats>, out: &mut String) {
    let _ = write!(out, "shieldpose  cycle {}  supports {}  ", face.cycle, face.supports_in_use);
    let _ = if face.newest_frame_ns > 0 && face.wall_clock_ns >= face.newest_frame_ns {
        writeln!(
            out,
            "(newest frame {:.1} ms before publish)",
            (face.wall_clock_ns - face.newest_frame_ns) as f64 / 1e6
        )
    } else {
        // A cycle in which no frame arrived (the source is slower than the cycle).
        writeln!(out, "(no new frame this cycle)")
    };
    if let Some(s) = stats {
        let _ = writeln!(
            out,
            "daemon      {:.0} frames/s  work p50 {:.1} us p99 {:.1} us max {:.1} us  latency p99 {:.2} ms  \
             deadline misses {}  rejected frames {}  solver failures {}",
            s.frames_per_s,
            s.cycle_work.p50_ns as f64 / 1e3,
            s.cycle_work.p99_ns as f64 / 1e3,
            s.cycle_work.max_ns as f64 / 1e3,
            s.input_to_publish.p99_ns as f64 / 1e6,
            s.deadline_misses_total,
            s.decode_errors_sum(),
            s.solver_failures_total
        );
        let e = &s.decode_errors_total;
        let _ = writeln!(
            out,
            "rejected    unknown id {}  wrong length {}  out of range {}  fd mismatch {}  error frames {}  remote {}  \
             (distinct unknown ids {})",
            e[0], e[1], e[2], e[3], e[4], e[5], s.distinct_unknown_ids
        );
    }
    let _ = writeln!(
        out,
        "{:>4} {:>9} {:>7} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}  flags",
        "id", "height", "pitch", "front", "rear", "p_fr", "p_re", "load", "from_tip"
    );
    let _ = writeln!(
        out,
        "{:>4} {:>9} {:>7} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}",
        "", "mm", "deg", "mm", "mm", "MPa", "MPa", "kN", "mm"
    );
    for a in face.in_use() {
        render_row(a, out);
    }
}

fn render_row(a: &SupportAttitude, out: &mut String) {
    let flags: Vec<&str> = a.status.names().filter(|n| *n != "HELD").collect();
    let _ = writeln!(
        out,
        "{:>4} {} {} {} {} {} {} {} {}  {}",
        a.support_id,
        fmt_num(a.height_mm, 9, 1),
        fmt_num(a.pitch_deg, 7, 2),
        fmt_num(a.front_column_mm, 9, 1),
        fmt_num(a.rear_column_mm, 9, 1),
        fmt_num(a.front_pressure_mpa, 6, 1),
        fmt_num(a.rear_pressure_mpa, 6, 1),
        fmt_num(a.roof_load_kn, 8, 0),
        fmt_num(a.roof_load_from_tip_mm, 8, 0),
        if flags.is_empty() { "ok".to_string() } else { flags.join(",") }
    );
}

impl Viewer {
    /// Subscribes to the attitude and stats services of `instance`.
    pub fn new(instance: Option<&str>) -> Result<Self, ViewError> {
        let names = ServiceNames::for_instance(instance);
        let err = |service: &str| {
            let service = service.to_string();
            move |e: &dyn core::fmt::Debug| ViewError { service: service.clone(), detail: format!("{e:?}") }
        };
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(|e| err("node")(&e))?;
        let att_name: ServiceName = names.attitude.as_str().try_into().map_err(|e| err(&names.attitude)(&e))?;
        let attitude = node
            .service_builder(&att_name)
            .publish_subscribe::<FaceAttitude>()
            .open()
            .map_err(|e| err(&names.attitude)(&e))?
            .subscriber_builder()
            .create()
            .map_err(|e| err(&names.attitude)(&e))?;
        let st_name: ServiceName = names.stats.as_str().try_into().map_err(|e| err(&names.stats)(&e))?;
        let stats = node
            .service_builder(&st_name)
            .publish_subscribe::<DaemonStats>()
            .open()
            .map_err(|e| err(&names.stats)(&e))?
            .subscriber_builder()
            .create()
            .map_err(|e| err(&names.stats)(&e))?;
        Ok(Viewer { node, attitude, stats })
    }

    /// Renders the newest state every `refresh` for `duration` (or until SIGINT/SIGTERM, or
    /// `stop()` says so); `once`: one snapshot without screen control, as soon as one exists.
    pub fn run(&self, refresh: Duration, duration: Option<Duration>, once: bool, stop: &dyn Fn() -> bool) {
        let start = Instant::now();
        let mut face: Option<Box<FaceAttitude>> = None;
        let mut stats: Option<DaemonStats> = None;
        let mut text = String::new();
        loop {
            while let Ok(Some(s)) = self.attitude.receive() {
                match &mut face {
                    Some(f) => **f = *s,
                    None => face = Some(Box::new(*s)),
                }
            }
            while let Ok(Some(s)) = self.stats.receive() {
                stats = Some(*s);
            }
            if let Some(f) = &face {
                text.clear();
                if !once {
                    text.push_str("\x1b[H\x1b[2J");
                }
                render(f, stats.as_ref(), &mut text);
                let mut o = std::io::stdout().lock();
                let _ = o.write_all(text.as_bytes());
                let _ = o.flush();
                if once {
                    return;
                }
            }
            if stop() || duration.is_some_and(|d| start.elapsed() >= d) {
                return;
            }
            if self.node.wait(refresh).is_err() {
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_says_how_old_the_newest_frame_is_or_that_none_came() {
        let mut face = Box::new(FaceAttitude::ZEROED);
        let mut out = String::new();
        render(&face, None, &mut out);
        assert!(out.contains("(no new frame this cycle)") && !out.contains("NaN"), "{out}");
        face.wall_clock_ns = 1_700_000_000_002_500_000;
        face.newest_frame_ns = 1_700_000_000_000_000_000;
        out.clear();
        render(&face, None, &mut out);
        assert!(out.contains("(newest frame 2.5 ms before publish)"), "{out}");
    }
}
