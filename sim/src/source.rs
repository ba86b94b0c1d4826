//! The twin as an adapters [`Source`], for the daemon's host tests in-process, and a runner that
//! drives it into a [`Sink`] (candump log or CAN interface) with a truth log.

use std::collections::VecDeque;
use std::io::Write;

use shieldpose_adapters::{CanFrame, Clock, ReceivedFrame, Sink, Source};

use crate::twin::{TruthRow, Twin};

/// When a [`TwinSource`] advances simulated time.
#[derive(Debug, Clone, Copy)]
pub enum TwinPace<C> {
    /// One frame period per [`Source::poll`] that finds nothing pending: deterministic, the
    /// caller's cycle is the twin's clock.
    PerPoll,
    /// Every frame period whose timestamp (`start_time_ns` + t) is not after `C::now_ns()`:
    /// real time with a system clock, or a manual clock in tests.
    Clock(C),
}

/// A clock that never advances, the type parameter of a [`TwinPace::PerPoll`] source.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn now_ns(&self) -> u64 {
        0
    }
}

/// The twin delivering its sensor frames through the [`Source`] trait, timestamped with
/// simulated time. Valve frames go back in through [`TwinSource::accept_frame`] (or the
/// twin's [`Twin::set_valve`] via [`TwinSource::twin_mut`]).
///
/// Allocates only at construction and when the period's frames outgrow the reserved queue
/// (never for a fixed number of supports).
pub struct TwinSource<C = NoClock> {
    twin: Twin,
    pace: TwinPace<C>,
    pending: VecDeque<ReceivedFrame>,
    scratch: Vec<ReceivedFrame>,
    truth: Option<Vec<TruthRow>>,
    name: String,
}

impl TwinSource<NoClock> {
    /// A source advancing one frame period per poll.
    pub fn per_poll(twin: Twin) -> Self {
        Self::new(twin, TwinPace::PerPoll)
    }
}

impl<C: Clock> TwinSource<C> {
    /// A source with the given pacing.
    pub fn new(twin: Twin, pace: TwinPace<C>) -> Self {
        let per_period = usize::from(twin.scenario().supports) * crate::twin::FRAMES_PER_SUPPORT;
        Self {
            twin,
            pace,
            pending: VecDeque::with_capacity(4 * per_period),
            scratch: Vec::with_capacity(per_period),
            truth: None,
            name: "twin".to_owned(),
        }
    }

    /// Also collect truth rows (drain them with [`TwinSource::drain_truth`]).
    pub fn with_truth(mut self) -> Self {
        self.truth = Some(Vec::new());
        self
    }

    /// The twin.
    pub fn twin(&self) -> &Twin {
        &self.twin
    }

    /// The twin, to set valves in-process.
    pub fn twin_mut(&mut self) -> &mut Twin {
        &mut self.twin
    }

    /// Offers a frame sent toward the supports (valve commands); see [`Twin::accept_frame`].
    pub fn accept_frame(&mut self, frame: &CanFrame) -> bool {
        self.twin.accept_frame(frame)
    }

    /// Moves the truth rows collected so far into `out`.
    pub fn drain_truth(&mut self, out: &mut Vec<TruthRow>) {
        if let Some(rows) = self.truth.as_mut() {
            out.append(rows);
        }
    }

    fn advance_one(&mut self) {
        self.scratch.clear();
        self.twin.step_frame(&mut self.scratch, self.truth.as_mut());
        self.pending.extend(self.scratch.iter().copied());
    }
}

impl<C: Clock> Source for TwinSource<C> {
    fn poll(&mut self, out: &mut [ReceivedFrame]) -> Result<usize, shieldpose_adapters::Error> {
        match &self.pace {
            TwinPace::PerPoll => {
                if self.pending.is_empty() && !self.twin.is_finished() {
                    self.advance_one();
                }
            }
            TwinPace::Clock(clock) => {
                let now = clock.now_ns();
                while !self.twin.is_finished() && self.twin.next_frame_ns() <= now {
                    self.advance_one();
                }
            }
        }
        let n = out.len().min(self.pending.len());
        for slot in out.iter_mut().take(n) {
            // `n` is at most the queue's length.
            if let Some(frame) = self.pending.pop_front() {
                *slot = frame;
            }
        }
        Ok(n)
    }

    fn is_finished(&self) -> bool {
        self.twin.is_finished() && self.pending.is_empty()
    }

    fn name(&self) -> &str {
        &self.name
    }
}

/// Writes truth rows as CSV (header first).
pub struct TruthWriter<W: Write> {
    out: W,
}

impl<W: Write> TruthWriter<W> {
    /// Writes the header to `out`.
    ///
    /// # Errors
    /// The writer's I/O error.
    pub fn new(mut out: W) -> std::io::Result<Self> {
        writeln!(out, "{}", TruthRow::CSV_HEADER)?;
        Ok(Self { out })
    }

    /// Writes one row.
    ///
    /// # Errors
    /// The writer's I/O error.
    pub fn write(&mut self, row: &TruthRow) -> std::io::Result<()> {
        row.write_csv(&mut self.out)
    }

    /// Flushes and returns the writer.
    ///
    /// # Errors
    /// The writer's I/O error.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Summary of [`run`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunSummary {
    /// Frame periods simulated.
    pub periods: u64,
    /// Frames sent to the sink.
    pub frames: u64,
    /// Truth rows written.
    pub truth_rows: u64,
    /// Simulated time at the end (s).
    pub end_s: f64,
}

/// Runs `twin` to its end (or until `until_s` of simulated time): every period's frames go to
/// `send` (with their simulated timestamps), truth rows to `truth`, and `pace` is called with
/// each period's timestamp before its frames are sent (a real-time runner sleeps there; tests
/// pass a no-op).
///
/// # Errors
/// The first error of `send`, `truth` or `pace`, as given.
pub fn run<E>(
    twin: &mut Twin,
    until_s: Option<f64>,
    mut send: impl FnMut(&ReceivedFrame) -> Result<(), E>,
    mut truth: impl FnMut(&TruthRow) -> Result<(), E>,
    mut pace: impl FnMut(u64) -> Result<(), E>,
) -> Result<RunSummary, E> {
    let mut frames = Vec::new();
    let mut rows = Vec::new();
    let mut summary = RunSummary::default();
    while !twin.is_finished() {
        let t_next = twin.next_frame_ns();
        if let Some(limit) = until_s
            && (t_next - twin.scenario().start_time_ns) as f64 * 1e-9 > limit + 1e-9
        {
            break;
        }
        frames.clear();
        rows.clear();
        twin.step_frame(&mut frames, Some(&mut rows));
        pace(t_next)?;
        for f in &frames {
            send(f)?;
        }
        for r in &rows {
            truth(r)?;
        }
        summary.periods += 1;
        summary.frames += frames.len() as u64;
        summary.truth_rows += rows.len() as u64;
        summary.end_s = twin.time_s();
    }
    Ok(summary)
}

/// A [`Sink`] adaptor for [`run`]: sends each frame, ignoring its timestamp (a CAN interface
/// stamps frames itself).
///
/// # Errors
/// The sink's error.
pub fn send_to_sink<S: Sink>(sink: &mut S, frame: &ReceivedFrame) -> Result<(), shieldpose_adapters::Error> {
    sink.send(&frame.frame)
}

#[cfg(test)]
mod tests {
    use std::cell::Cell;

    use shieldpose_adapters::{CandumpOptions, CandumpSource, CandumpWriter, Pace, ReplayTimestamps, SignalBuffer};
    use shieldpose_kinematics::Geometry;

    use super::*;
    use crate::scenario::Scenario;

    fn twin() -> Twin {
        let mut sc = Scenario::new([2000.0, 1995.0]);
        sc.supports = 2;
        sc.duration_s = 1.0;
        sc.effects = crate::mechanics::Effects::RIGID;
        Twin::new(sc, &Geometry::paper()).expect("twin")
    }

    #[test]
    fn per_poll_source_delivers_each_period() {
        let mut source = TwinSource::per_poll(twin()).with_truth();
        let mut out = [ReceivedFrame::EMPTY; 4];
        // 2 supports x 3 frames per period; a 4-slot buffer drains a period in two polls.
        assert_eq!(source.poll(&mut out).expect("poll"), 4);
        assert_eq!(source.poll(&mut out).expect("poll"), 2);
        let mut total = 6;
        while !source.is_finished() {
            total += source.poll(&mut out).expect("poll");
        }
        assert_eq!(total, 11 * 6);
        let mut rows = Vec::new();
        source.drain_truth(&mut rows);
        assert_eq!(rows.len(), 11 * 2);
    }

    struct Manual(Cell<u64>);
    impl Clock for Manual {
        fn now_ns(&self) -> u64 {
            self.0.get()
        }
    }

    #[test]
    fn clock_paced_source_follows_the_clock() {
        let t = twin();
        let start = t.scenario().start_time_ns;
        let clock = Manual(Cell::new(start - 1));
        let mut source = TwinSource::new(t, TwinPace::Clock(&clock));
        let mut out = [ReceivedFrame::EMPTY; 64];
        assert_eq!(source.poll(&mut out).expect("poll"), 0);
        clock.0.set(start + 250_000_000);
        // Frames of t = 0, 0.1, 0.2 s are due.
        assert_eq!(source.poll(&mut out).expect("poll"), 18);
        assert!(out[..18].iter().all(|f| f.timestamp_ns <= start + 250_000_000));
    }

    /// Frames written as a candump log replay and decode with the default layout.
    #[test]
    fn candump_round_trip() {
        let mut t = twin();
        let mut writer = CandumpWriter::new(Vec::new(), "vcan0");
        let summary =
            run::<shieldpose_adapters::Error>(&mut t, None, |f| writer.write_received(f), |_| Ok(()), |_| Ok(()))
                .expect("run");
        let log = writer.into_inner();
        let options = CandumpOptions {
            pace: Pace::AsFastAsPossible,
            timestamps: ReplayTimestamps::Recorded,
            ..CandumpOptions::default()
        };
        let mut replay = CandumpSource::from_reader(std::io::Cursor::new(log), "log", options);
        let map = shieldpose_adapters::layout::default_map();
        let mut buf = SignalBuffer::new();
        let mut out = [ReceivedFrame::EMPTY; 16];
        let mut count = 0;
        loop {
            let n = replay.poll(&mut out).expect("poll");
            if n == 0 {
                break;
            }
            for f in &out[..n] {
                map.decode(&f.frame, &mut buf).expect("default-layout frame");
            }
            count += n;
        }
        assert_eq!(count as u64, summary.frames);
        assert_eq!(summary.frames, 11 * 6);
    }
}
