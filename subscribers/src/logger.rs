//! `shieldpose log`: follows the daemon's attitude service (and the alarm service) and writes
//! CSV or JSON Lines files, rotated by size and age.
//!
//! The logger never slows the daemon: iceoryx2 delivers into the logger's own subscriber
//! buffer (sized from the config, up to the service's `subscriber_max_buffer`), and when that
//! buffer is full the oldest sample is overwritten rather than the publisher blocked. The
//! logger sleeps in a WaitSet on the daemon's event service (no polling), drains every waiting
//! sample when woken, formats rows straight from shared memory into one reused buffer and
//! writes them through a `BufWriter`. Samples the buffer overwrote show up as a gap in the cycle
//! numbers: counted, and reported as a warning with the gap. SIGTERM/SIGINT end the wait; the
//! logger then drains what is left, flushes and returns (exit 0).

use crate::conn::{self, DaemonServices, SubscriberError};
use crate::record::{Formatter, alarm_csv_header, csv_header};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use shieldpose_config::log::{LogConfig, LogFormat};
use shieldpose_shm_types::{AlarmRecord, FaceAttitude, ServiceNames};
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};
use tracing::{info, warn};

/// `BufWriter` capacity: a 256-support cycle is about 100 kB of CSV.
const WRITE_BUFFER: usize = 1 << 20;

/// What a logger run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogSummary {
    /// Attitude samples received.
    pub samples: u64,
    /// Rows (support records) written.
    pub rows: u64,
    /// Cycles missing between received samples (lost samples).
    pub lost: u64,
    /// Number of gaps (each a run of lost cycles).
    pub gaps: u64,
    /// Times the cycle number went backwards (a daemon restart).
    pub restarts: u64,
    /// Alarm records written.
    pub alarms: u64,
    /// Files opened.
    pub files: u64,
}

/// What [`LossTracker::observe`] saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CycleCheck {
    /// The first sample, or the cycle after the previous one.
    InOrder,
    /// `lost` cycles are missing before this one.
    Gap {
        /// The cycle that was expected.
        expected: u64,
        /// Number of missing cycles.
        lost: u64,
    },
    /// The cycle number went backwards: the daemon restarted (counting from 0 again).
    Restart {
        /// The cycle that was expected.
        expected: u64,
    },
}

/// Detects lost samples from the cycle numbers.
#[derive(Debug, Clone, Copy, Default)]
pub struct LossTracker {
    expected: Option<u64>,
    /// Lost cycles so far.
    pub lost: u64,
    /// Gaps so far.
    pub gaps: u64,
    /// Restarts so far.
    pub restarts: u64,
}

impl LossTracker {
    /// Accounts for a sample of `cycle`.
    pub fn observe(&mut self, cycle: u64) -> CycleCheck {
        let check = match self.expected {
            None => CycleCheck::InOrder,
            Some(e) if cycle == e => CycleCheck::InOrder,
            Some(e) if cycle > e => {
                self.lost += cycle - e;
                self.gaps += 1;
                CycleCheck::Gap { expected: e, lost: cycle - e }
            }
            Some(e) => {
                self.restarts += 1;
                CycleCheck::Restart { expected: e }
            }
        };
        self.expected = Some(cycle.wrapping_add(1));
        check
    }
}

/// `YYYYmmddTHHMMSSZ` of a unix time (UTC, proleptic Gregorian; Howard Hinnant's
/// `civil_from_days`).
pub fn utc_stamp(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let secs = unix_s % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z", secs / 3600, secs / 60 % 60, secs % 60)
}

/// A file that starts anew when it grows beyond a size or an age; each new file begins with
/// the header. Chunks are never split across files.
pub struct RotatingFile {
    dir: PathBuf,
    stem: String,
    ext: &'static str,
    header: Vec<u8>,
    max_bytes: u64,
    max_age: Option<Duration>,
    file: Option<BufWriter<File>>,
    path: PathBuf,
    bytes: u64,
    opened: Instant,
    /// Files opened so far.
    pub files: u64,
}

impl RotatingFile {
    /// A rotating file `<dir>/<stem>-<UTC>.<ext>`; nothing is created before the first write.
    pub fn new(
        dir: &Path,
        stem: &str,
        ext: &'static str,
        header: Vec<u8>,
        max_bytes: u64,
        max_age: Option<Duration>,
    ) -> Self {
        RotatingFile {
            dir: dir.to_path_buf(),
            stem: stem.to_string(),
            ext,
            header,
            max_bytes,
            max_age,
            file: None,
            path: PathBuf::new(),
            bytes: 0,
            opened: Instant::now(),
            files: 0,
        }
    }

    /// The current file's path (empty before the first write).
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SubscriberError + '_ {
        move |source| SubscriberError::Io { path: path.display().to_string(), source }
    }

    fn open_next(&mut self) -> Result<(), SubscriberError> {
        self.close()?;
        std::fs::create_dir_all(&self.dir).map_err(Self::io(&self.dir))?;
        let now = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_secs());
        let base = format!("{}-{}", self.stem, utc_stamp(now));
        let mut n = 0;
        let (path, file) = loop {
            let name = if n == 0 { format!("{base}.{}", self.ext) } else { format!("{base}-{n}.{}", self.ext) };
            let path = self.dir.join(name);
            match File::options().write(true).create_new(true).open(&path) {
                Ok(f) => break (path, f),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < 1000 => n += 1,
                Err(e) => return Err(Self::io(&path)(e)),
            }
        };
        let mut w = BufWriter::with_capacity(WRITE_BUFFER, file);
        w.write_all(&self.header).map_err(Self::io(&path))?;
        info!(path = %path.display(), "log file opened");
        self.bytes = self.header.len() as u64;
        self.opened = Instant::now();
        self.file = Some(w);
        self.path = path;
        self.files += 1;
        Ok(())
    }

    fn due(&self) -> bool {
        (self.max_bytes > 0 && self.bytes >= self.max_bytes)
            || self.max_age.is_some_and(|age| self.opened.elapsed() >= age)
    }

    /// Writes one chunk (a cycle's rows), first rotating when the file is due.
    ///
    /// # Errors
    /// [`SubscriberError::Io`].
    pub fn write(&mut self, chunk: &[u8]) -> Result<(), SubscriberError> {
        if self.file.is_none() || self.due() {
            self.open_next()?;
        }
        if let Some(f) = self.file.as_mut() {
            f.write_all(chunk).map_err(Self::io(&self.path))?;
            self.bytes += chunk.len() as u64;
        }
        Ok(())
    }

    /// Rotates an open file that is past its age (called from the idle tick, so a quiet
    /// file is closed on time too).
    ///
    /// # Errors
    /// [`SubscriberError::Io`].
    pub fn rotate_if_old(&mut self) -> Result<(), SubscriberError> {
        if self.file.is_some() && self.max_age.is_some_and(|age| self.opened.elapsed() >= age) {
            self.close()?;
        }
        Ok(())
    }

    /// Flushes the buffered data to the file.
    ///
    /// # Errors
    /// [`SubscriberError::Io`].
    pub fn flush(&mut self) -> Result<(), SubscriberError> {
        if let Some(f) = self.file.as_mut() {
            f.flush().map_err(Self::io(&self.path))?;
        }
        Ok(())
    }

    /// Flushes and closes the current file (the next write opens a new one).
    ///
    /// # Errors
    /// [`SubscriberError::Io`].
    pub fn close(&mut self) -> Result<(), SubscriberError> {
        if let Some(mut f) = self.file.take() {
            f.flush().map_err(Self::io(&self.path))?;
            f.get_ref().sync_data().map_err(Self::io(&self.path))?;
        }
        Ok(())
    }
}

/// The logger: files, formatter, reused row buffer and counters; independent of iceoryx2, so
/// it is tested with synthetic samples.
pub struct Logger {
    format: LogFormat,
    every: u64,
    attitude: RotatingFile,
    alarms: RotatingFile,
    fmt: Formatter,
    row: Vec<u8>,
    loss: LossTracker,
    summary: LogSummary,
}

impl Logger {
    /// A logger writing as `cfg` says.
    pub fn new(cfg: &LogConfig) -> Self {
        let ext = cfg.format.extension();
        let (mut header, mut alarm_header) = (Vec::new(), Vec::new());
        if cfg.format == LogFormat::Csv {
            csv_header(&mut header);
            alarm_csv_header(&mut alarm_header);
        }
        Logger {
            format: cfg.format,
            every: cfg.every.max(1),
            attitude: RotatingFile::new(&cfg.dir, &cfg.prefix, ext, header, cfg.rotate_bytes, cfg.rotate_age),
            alarms: RotatingFile::new(
                &cfg.dir,
                &format!("{}-alarms", cfg.prefix),
                ext,
                alarm_header,
                cfg.rotate_bytes,
                cfg.rotate_age,
            ),
            fmt: Formatter::default(),
            row: Vec::with_capacity(WRITE_BUFFER / 4),
            loss: LossTracker::default(),
            summary: LogSummary::default(),
        }
    }

    /// Logs one attitude sample (if its cycle is one of every N-th) and checks its cycle number.
    ///
    /// # Errors
    /// [`SubscriberError::Io`].
    pub fn face(&mut self, face: &FaceAttitude) -> Result<(), SubscriberError> {
        self.summary.samples += 1;
        match self.loss.observe(face.cycle) {
            CycleCheck::InOrder => {}
            CycleCheck::Gap { expected, lost } => warn!(
                expected,
                received = face.cycle,
                lost,
                lost_total = self.loss.lost,
                "lost attitude samples (subscriber buffer overrun, or the daemon skipped cycles)"
            ),
            CycleCheck::Restart { expected } => {
                info!(expected, received = face.cycle, "cycle number went back: the daemon restarted")
            }
        }
        if !face.cycle.is_multiple_of(self.every) {
            return Ok(());
        }
        self.row.clear();
        match self.format {
            LogFormat::Csv => self.fmt.csv_rows(face, &mut self.row),
            LogFormat::Jsonl => self.fmt.jsonl_rows(face, &mut self.row),
        }
        self.attitude.write(&self.row)?;
        self.summary.rows += face.in_use().len() as u64;
        Ok(())
    }

    /// Logs one alarm record.
    ///
    /// # Errors
    /// [`SubscriberError::Io`].
    pub fn alarm(&mut self, record: &AlarmRecord) -> Result<(), SubscriberError> {
        self.row.clear();
        self.fmt.alarm_row(record, self.format == LogFormat::Jsonl, &mut self.row);
        self.alarms.write(&self.row)?;
        self.summary.alarms += 1;
        Ok(())
    }

    /// Periodic work: flush, rotate old files.
    ///
    /// # Errors
    /// [`SubscriberError::Io`].
    pub fn tick(&mut self) -> Result<(), SubscriberError> {
        self.attitude.flush()?;
        self.alarms.flush()?;
        self.attitude.rotate_if_old()?;
        self.alarms.rotate_if_old()
    }

    /// Flushes and closes everything; the counters.
    ///
    /// # Errors
    /// [`SubscriberError::Io`].
    pub fn finish(&mut self) -> Result<LogSummary, SubscriberError> {
        self.attitude.close()?;
        self.alarms.close()?;
        Ok(self.summary())
    }

    /// The counters so far.
    pub fn summary(&self) -> LogSummary {
        LogSummary {
            lost: self.loss.lost,
            gaps: self.loss.gaps,
            restarts: self.loss.restarts,
            files: self.attitude.files + self.alarms.files,
            ..self.summary
        }
    }

    /// The current attitude file.
    pub fn attitude_path(&self) -> &Path {
        self.attitude.path()
    }
}

fn open_alarms(node: &Node<ipc::Service>, names: &ServiceNames) -> Option<Subscriber<ipc::Service, AlarmRecord, ()>> {
    let sub = conn::alarm_subscriber(node, names)?;
    info!(service = %names.alarm, "logging alarm records");
    Some(sub)
}

/// Runs the logger until SIGTERM/SIGINT: waits for the daemon's services, then logs.
///
/// # Errors
/// [`SubscriberError`] when iceoryx2 or a file fails.
pub fn run(cfg: &LogConfig) -> Result<LogSummary, SubscriberError> {
    conn::load_iceoryx2_config(cfg.iceoryx2_config.as_deref())?;
    let names = ServiceNames::for_instance(cfg.instance.as_deref());
    let node = conn::node("shieldpose-log")?;
    let mut logger = Logger::new(cfg);
    let Some(services): Option<DaemonServices> = conn::wait_for_daemon(&node, &names, None)? else {
        info!("termination requested before the daemon appeared");
        return logger.finish();
    };
    let (attitude, buffer) = conn::attitude_subscriber(&services, cfg.buffer)?;
    if buffer < cfg.buffer {
        warn!(asked = cfg.buffer, got = buffer, "subscriber buffer limited by the service's subscriber_max_buffer");
    }
    let listener = conn::listener(&services)?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(conn::ipc("creating the WaitSet"))?;
    let _guard = waitset.attach_notification(&listener).map_err(conn::ipc("attaching the listener"))?;
    info!(service = %names.attitude, buffer, dir = %cfg.dir.display(), "logging");
    let mut alarms = if cfg.alarms { open_alarms(&node, &names) } else { None };
    let tick = cfg.flush_interval.min(Duration::from_secs(1));
    let mut last_tick = Instant::now();
    let drain = |logger: &mut Logger,
                 alarms: &Option<Subscriber<ipc::Service, AlarmRecord, ()>>|
     -> Result<(), SubscriberError> {
        // Event ids only wake us; the samples are the truth, drain them all.
        let _ = listener.try_wait(|_| {});
        while let Some(sample) = attitude.receive().map_err(conn::ipc("receiving an attitude sample"))? {
            logger.face(&sample)?;
        }
        if let Some(sub) = alarms {
            while let Some(record) = sub.receive().map_err(conn::ipc("receiving an alarm record"))? {
                logger.alarm(&record)?;
            }
        }
        Ok(())
    };
    loop {
        let result = waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, tick)
            .map_err(conn::ipc("waiting"))?;
        drain(&mut logger, &alarms)?;
        if matches!(result, WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) {
            info!("termination requested: flushing");
            break;
        }
        if last_tick.elapsed() >= tick {
            logger.tick()?;
            if cfg.alarms && alarms.is_none() {
                alarms = open_alarms(&node, &names);
            }
            last_tick = Instant::now();
        }
    }
    drain(&mut logger, &alarms)?;
    let summary = logger.finish()?;
    info!(
        samples = summary.samples,
        rows = summary.rows,
        lost = summary.lost,
        gaps = summary.gaps,
        restarts = summary.restarts,
        alarms = summary.alarms,
        files = summary.files,
        "logger stopped"
    );
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shieldpose_shm_types::SupportAttitude;

    #[test]
    fn loss_tracker_counts_gaps_and_restarts() {
        let mut t = LossTracker::default();
        assert_eq!(t.observe(10), CycleCheck::InOrder);
        assert_eq!(t.observe(11), CycleCheck::InOrder);
        assert_eq!(t.observe(15), CycleCheck::Gap { expected: 12, lost: 3 });
        assert_eq!(t.observe(16), CycleCheck::InOrder);
        assert_eq!(t.observe(0), CycleCheck::Restart { expected: 17 });
        assert_eq!(t.observe(1), CycleCheck::InOrder);
        assert_eq!((t.lost, t.gaps, t.restarts), (3, 1, 1));
    }

    #[test]
    fn utc_stamps() {
        assert_eq!(utc_stamp(0), "19700101T000000Z");
        assert_eq!(utc_stamp(1_700_000_000), "20231114T221320Z");
        assert_eq!(utc_stamp(951_825_600), "20000229T120000Z");
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("shieldpose-logger-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn face(cycle: u64, supports: u16) -> Box<FaceAttitude> {
        let mut face = Box::new(FaceAttitude::ZEROED);
        face.cycle = cycle;
        for i in 0..supports {
            let mut a = SupportAttitude::ZEROED;
            a.support_id = i + 1;
            a.height_mm = 2000.0 + cycle as f64 / 3.0;
            face.supports[usize::from(i)] = a;
        }
        face.supports_in_use = u32::from(supports);
        face
    }

    #[test]
    fn rotates_by_size_with_a_header_in_every_file_and_decimates() {
        let dir = scratch("rotate");
        let cfg =
            LogConfig { dir: dir.clone(), every: 2, rotate_bytes: 4000, rotate_age: None, ..LogConfig::default() };
        let mut logger = Logger::new(&cfg);
        for cycle in 0..40 {
            logger.face(&face(cycle, 4)).unwrap();
        }
        logger.face(&face(45, 4)).unwrap();
        let s = logger.finish().unwrap();
        assert_eq!((s.samples, s.rows, s.lost, s.gaps), (41, 20 * 4, 5, 1));
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        assert!(files.len() >= 3, "{files:?}");
        assert_eq!(s.files as usize, files.len());
        let mut rows = 0;
        for f in &files {
            let text = std::fs::read_to_string(f).unwrap();
            assert!(text.starts_with("t_s,cycle,support,"), "{f:?}");
            for line in text.lines().skip(1) {
                let cycle: u64 = line.split(',').nth(1).unwrap().parse().unwrap();
                assert_eq!(cycle % 2, 0);
                rows += 1;
            }
            assert!(text.len() < 4000 + 2000, "a file grew well beyond the limit");
        }
        assert_eq!(rows, 80);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn rotates_by_age() {
        let dir = scratch("age");
        let cfg = LogConfig {
            dir: dir.clone(),
            format: LogFormat::Jsonl,
            rotate_bytes: 0,
            rotate_age: Some(Duration::from_millis(1)),
            ..LogConfig::default()
        };
        let mut logger = Logger::new(&cfg);
        logger.face(&face(0, 1)).unwrap();
        std::thread::sleep(Duration::from_millis(5));
        logger.tick().unwrap();
        logger.face(&face(1, 1)).unwrap();
        let s = logger.finish().unwrap();
        assert_eq!(s.files, 2);
        let names: Vec<String> =
            std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert!(names.iter().all(|n| n.starts_with("attitude-") && n.ends_with(".jsonl")), "{names:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn unwritable_directory_is_an_error_not_a_panic() {
        let cfg = LogConfig { dir: PathBuf::from("/proc/shieldpose-no-such-dir"), ..LogConfig::default() };
        let mut logger = Logger::new(&cfg);
        assert!(matches!(logger.face(&face(0, 1)), Err(SubscriberError::Io { .. })));
    }
}
