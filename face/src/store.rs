//! History in SQLite: decimated attitude rows per support, every alarm transition, every PC
//! online/offline event, with a retention applied periodically.
//!
//! The database runs on its own thread ([`Store::open`]), fed by a bounded channel through a
//! cloneable [`StoreWriter`]: the ingest path only ever does a `try_send`, so a slow disk can
//! never stall it. When the channel is full the message is dropped and counted
//! ([`StoreStats::dropped`], logged at most every 10 s). Queries go through a separate read-only
//! connection ([`StoreReader`]); in WAL mode readers and the writer do not block each other.
//!
//! Attitude rows are decimated per PC sample: a sample of a PC is stored when at least the
//! configured interval has passed since the last stored sample of that PC, and every sample
//! carries all of the PC's supports, so each support gets one row per interval. Times in the
//! tables are the surface's receipt times (unix ns), so that retention and query windows do not
//! depend on the support PCs' clocks; the daemon's own sample time is kept beside it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rusqlite::{Connection, OpenFlags, params};
use serde::Serialize;
use shieldpose_shm_types::{AlarmRecord, AlarmTransition, FaceAttitude};

use crate::state::rule_name;

/// Messages the channel holds before new ones are dropped.
pub const QUEUE_CAPACITY: usize = 4096;

/// Most points a history query returns (longer windows are averaged into time buckets).
pub const MAX_HISTORY_POINTS: usize = 1000;

/// Rows deleted per statement while applying the retention (keeps each write lock short).
const DELETE_CHUNK: usize = 20_000;

/// The store could not be used.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The database file could not be opened or created.
    #[error("cannot open the history database {}: {reason}", path.display())]
    Open {
        /// The configured path.
        path: PathBuf,
        /// Why (a missing directory, permissions, not a database, ...).
        reason: String,
    },
    /// A query failed.
    #[error("history database: {0}")]
    Sqlite(#[from] rusqlite::Error),
    /// The database thread has stopped.
    #[error("the history database thread has stopped")]
    Stopped,
}

/// Settings of the store.
#[derive(Debug, Clone, PartialEq)]
pub struct StoreOptions {
    /// Database file (created if missing; its directory must exist).
    pub path: PathBuf,
    /// Minimum time between two stored attitude samples of one PC.
    pub history_interval: Duration,
    /// Rows older than this are deleted.
    pub retention: Duration,
    /// How often the retention is applied.
    pub prune_every: Duration,
}

impl StoreOptions {
    /// Options with the retention applied every `min(retention / 10, 60 s)` (at least 1 s).
    pub fn new(path: impl Into<PathBuf>, history_interval: Duration, retention: Duration) -> Self {
        let prune_every = (retention / 10).clamp(Duration::from_secs(1), Duration::from_secs(60));
        Self { path: path.into(), history_interval, retention, prune_every }
    }
}

/// Counters of the store, shared between the writer handles, the database thread and the web.
#[derive(Debug, Default)]
pub struct StoreStats {
    /// Messages accepted into the channel.
    pub queued: AtomicU64,
    /// Messages dropped because the channel was full (or the thread had stopped).
    pub dropped: AtomicU64,
    /// Attitude rows written.
    pub attitude_rows: AtomicU64,
    /// Alarm transitions written.
    pub alarm_rows: AtomicU64,
    /// PC events written.
    pub pc_event_rows: AtomicU64,
    /// Rows deleted by the retention.
    pub pruned_rows: AtomicU64,
    /// Failed write transactions.
    pub write_errors: AtomicU64,
}

/// A copy of [`StoreStats`] for JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct StoreStatsView {
    /// Messages accepted into the channel.
    pub queued: u64,
    /// Messages dropped because the channel was full.
    pub dropped: u64,
    /// Attitude rows written.
    pub attitude_rows: u64,
    /// Alarm transitions written.
    pub alarm_rows: u64,
    /// PC events written.
    pub pc_event_rows: u64,
    /// Rows deleted by the retention.
    pub pruned_rows: u64,
    /// Failed write transactions.
    pub write_errors: u64,
}

impl StoreStats {
    /// The current values.
    pub fn view(&self) -> StoreStatsView {
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        StoreStatsView {
            queued: get(&self.queued),
            dropped: get(&self.dropped),
            attitude_rows: get(&self.attitude_rows),
            alarm_rows: get(&self.alarm_rows),
            pc_event_rows: get(&self.pc_event_rows),
            pruned_rows: get(&self.pruned_rows),
            write_errors: get(&self.write_errors),
        }
    }
}

/// One stored attitude row (the subset of a support's attitude the history keeps).
#[derive(Debug, Clone, Copy, PartialEq)]
struct AttitudeRow {
    support_id: u16,
    status: u32,
    height_mm: f64,
    pitch_deg: f64,
    front_column_mm: f64,
    rear_column_mm: f64,
    front_pressure_mpa: f64,
    rear_pressure_mpa: f64,
    roof_load_kn: f64,
}

enum Msg {
    Attitude { pc: String, recv_ns: u64, sample_ns: u64, cycle: u64, rows: Vec<AttitudeRow> },
    Alarm { pc: String, recv_ns: u64, record: AlarmRecord },
    PcEvent { pc: String, ts_ns: u64, online: bool },
    Prune { now_ns: u64, reply: mpsc::Sender<rusqlite::Result<u64>> },
    Sync(mpsc::Sender<()>),
    Stop,
}

/// The cloneable, never-blocking writing side of the store.
#[derive(Clone)]
pub struct StoreWriter {
    tx: SyncSender<Msg>,
    stats: Arc<StoreStats>,
    interval_ns: u64,
    last_stored: Arc<Mutex<HashMap<String, u64>>>,
    last_drop_warning: Arc<Mutex<Option<Instant>>>,
}

impl std::fmt::Debug for StoreWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StoreWriter").field("stats", &self.stats.view()).finish_non_exhaustive()
    }
}

impl StoreWriter {
    fn send(&self, msg: Msg) -> bool {
        match self.tx.try_send(msg) {
            Ok(()) => {
                self.stats.queued.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                let dropped = self.stats.dropped.fetch_add(1, Ordering::Relaxed) + 1;
                let mut last = self.last_drop_warning.lock().unwrap_or_else(PoisonError::into_inner);
                if last.is_none_or(|t| t.elapsed() >= Duration::from_secs(10)) {
                    *last = Some(Instant::now());
                    tracing::warn!(dropped, "history database queue full: history rows dropped");
                }
                false
            }
        }
    }

    /// Offers an attitude sample of `pc` received at `recv_ns`; it is queued when the history
    /// interval has passed since the PC's last stored sample. Returns whether it was queued.
    pub fn offer_attitude(&self, pc: &str, face: &FaceAttitude, recv_ns: u64) -> bool {
        {
            let mut last = self.last_stored.lock().unwrap_or_else(PoisonError::into_inner);
            match last.get_mut(pc) {
                Some(t) if recv_ns.saturating_sub(*t) < self.interval_ns && recv_ns >= *t => return false,
                Some(t) => *t = recv_ns,
                None => {
                    last.insert(pc.to_string(), recv_ns);
                }
            }
        }
        let rows = face
            .in_use()
            .iter()
            .filter(|s| s.support_id != 0)
            .map(|s| AttitudeRow {
                support_id: s.support_id,
                status: s.status.bits,
                height_mm: s.height_mm,
                pitch_deg: s.pitch_deg,
                front_column_mm: s.front_column_mm,
                rear_column_mm: s.rear_column_mm,
                front_pressure_mpa: s.front_pressure_mpa,
                rear_pressure_mpa: s.rear_pressure_mpa,
                roof_load_kn: s.roof_load_kn,
            })
            .collect();
        self.send(Msg::Attitude { pc: pc.to_string(), recv_ns, sample_ns: face.wall_clock_ns, cycle: face.cycle, rows })
    }

    /// Queues an alarm transition of `pc` received at `recv_ns`.
    pub fn alarm(&self, pc: &str, record: &AlarmRecord, recv_ns: u64) -> bool {
        self.send(Msg::Alarm { pc: pc.to_string(), recv_ns, record: *record })
    }

    /// Queues an online/offline event of `pc`.
    pub fn pc_event(&self, pc: &str, online: bool, ts_ns: u64) -> bool {
        self.send(Msg::PcEvent { pc: pc.to_string(), ts_ns, online })
    }

    /// The shared counters.
    pub fn stats(&self) -> &Arc<StoreStats> {
        &self.stats
    }

    /// Blocks until everything queued so far is written (tests, shutdown).
    ///
    /// # Errors
    /// [`StoreError::Stopped`] when the database thread is gone.
    pub fn sync(&self) -> Result<(), StoreError> {
        let (reply, done) = mpsc::channel();
        self.tx.send(Msg::Sync(reply)).map_err(|_| StoreError::Stopped)?;
        done.recv().map_err(|_| StoreError::Stopped)
    }

    /// Applies the retention now as if the time were `now_ns`, blocking until done; returns the
    /// rows deleted.
    ///
    /// # Errors
    /// [`StoreError::Stopped`], or the failed statement.
    pub fn prune_now(&self, now_ns: u64) -> Result<u64, StoreError> {
        let (reply, done) = mpsc::channel();
        self.tx.send(Msg::Prune { now_ns, reply }).map_err(|_| StoreError::Stopped)?;
        Ok(done.recv().map_err(|_| StoreError::Stopped)??)
    }
}

/// The store: its database thread, a writer and a reader.
pub struct Store {
    writer: StoreWriter,
    reader: StoreReader,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Store {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Store").field("writer", &self.writer).finish_non_exhaustive()
    }
}

fn open_error(path: &Path, reason: impl std::fmt::Display) -> StoreError {
    StoreError::Open { path: path.to_path_buf(), reason: reason.to_string() }
}

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS attitude (
    ts_ns INTEGER NOT NULL,
    pc TEXT NOT NULL,
    support_id INTEGER NOT NULL,
    sample_ns INTEGER NOT NULL,
    cycle INTEGER NOT NULL,
    status INTEGER NOT NULL,
    height_mm REAL,
    pitch_deg REAL,
    front_column_mm REAL,
    rear_column_mm REAL,
    front_pressure_mpa REAL,
    rear_pressure_mpa REAL,
    roof_load_kn REAL
);
CREATE INDEX IF NOT EXISTS attitude_by_support ON attitude (pc, support_id, ts_ns);
CREATE INDEX IF NOT EXISTS attitude_by_time ON attitude (ts_ns);
CREATE TABLE IF NOT EXISTS alarm (
    ts_ns INTEGER NOT NULL,
    pc TEXT NOT NULL,
    raised_ns INTEGER NOT NULL,
    rule INTEGER NOT NULL,
    support_id INTEGER NOT NULL,
    transition TEXT NOT NULL,
    value REAL,
    limit_value REAL,
    cycle INTEGER NOT NULL,
    active_alarms INTEGER NOT NULL
);
CREATE INDEX IF NOT EXISTS alarm_by_time ON alarm (ts_ns);
CREATE TABLE IF NOT EXISTS pc_event (
    ts_ns INTEGER NOT NULL,
    pc TEXT NOT NULL,
    online INTEGER NOT NULL
);
CREATE INDEX IF NOT EXISTS pc_event_by_time ON pc_event (ts_ns);
";

/// Unix ns as an SQLite integer (saturating at `i64::MAX`, year 2262).
fn sql_ns(ns: u64) -> i64 {
    i64::try_from(ns).unwrap_or(i64::MAX)
}

impl Store {
    /// Opens (or creates) the database, applies the schema, and starts the database thread.
    ///
    /// # Errors
    /// [`StoreError::Open`] with the path and the reason when the file cannot be opened, created
    /// or is not a usable SQLite database.
    pub fn open(options: &StoreOptions) -> Result<Self, StoreError> {
        let path = options.path.as_path();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            match std::fs::metadata(dir) {
                Ok(meta) if meta.is_dir() => {}
                Ok(_) => return Err(open_error(path, format!("{} is not a directory", dir.display()))),
                Err(e) => return Err(open_error(path, format!("directory {}: {e}", dir.display()))),
            }
        }
        if path.is_dir() {
            return Err(open_error(path, "is a directory"));
        }
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_CREATE | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|e| open_error(path, e))?;
        conn.busy_timeout(Duration::from_secs(5)).map_err(|e| open_error(path, e))?;
        let mode: String =
            conn.query_row("PRAGMA journal_mode = WAL", [], |row| row.get(0)).map_err(|e| open_error(path, e))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(open_error(path, format!("cannot switch to WAL mode (journal mode is {mode})")));
        }
        conn.execute_batch("PRAGMA synchronous = NORMAL;").map_err(|e| open_error(path, e))?;
        conn.execute_batch(SCHEMA).map_err(|e| open_error(path, e))?;
        let reader = StoreReader::open(path)?;

        let (tx, rx) = mpsc::sync_channel(QUEUE_CAPACITY);
        let stats = Arc::new(StoreStats::default());
        let retention_ns = u64::try_from(options.retention.as_nanos()).unwrap_or(u64::MAX);
        let prune_every = options.prune_every.max(Duration::from_millis(10));
        let thread_stats = Arc::clone(&stats);
        let thread = std::thread::Builder::new()
            .name("face-store".into())
            .spawn(move || db_thread(conn, rx, &thread_stats, retention_ns, prune_every))
            .map_err(|e| open_error(path, format!("cannot start the database thread: {e}")))?;
        let writer = StoreWriter {
            tx,
            stats,
            interval_ns: u64::try_from(options.history_interval.as_nanos()).unwrap_or(u64::MAX),
            last_stored: Arc::default(),
            last_drop_warning: Arc::default(),
        };
        Ok(Self { writer, reader, thread: Some(thread) })
    }

    /// A writer handle (cheap to clone).
    pub fn writer(&self) -> StoreWriter {
        self.writer.clone()
    }

    /// A reader handle (cheap to clone).
    pub fn reader(&self) -> StoreReader {
        self.reader.clone()
    }

    /// Writes everything queued so far, stops the database thread and waits for it. Writers
    /// still held elsewhere then count their messages as dropped.
    pub fn close(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        let Some(thread) = self.thread.take() else { return };
        // A blocking send: the stop must not be lost to a full queue.
        if self.writer.tx.send(Msg::Stop).is_err() {
            tracing::warn!("history database thread had already stopped");
        }
        if thread.join().is_err() {
            tracing::warn!("history database thread panicked");
        }
    }
}

impl Drop for Store {
    fn drop(&mut self) {
        self.stop();
    }
}

fn db_thread(mut conn: Connection, rx: Receiver<Msg>, stats: &StoreStats, retention_ns: u64, prune_every: Duration) {
    let wall_now = || crate::wall_clock_ns();
    let mut next_prune = Instant::now();
    let mut batch: Vec<Msg> = Vec::with_capacity(256);
    loop {
        if Instant::now() >= next_prune {
            if let Err(e) = prune(&conn, wall_now().saturating_sub(retention_ns), stats) {
                tracing::warn!("history database: retention failed: {e}");
            }
            next_prune = Instant::now() + prune_every;
        }
        let timeout = next_prune.saturating_duration_since(Instant::now());
        match rx.recv_timeout(timeout) {
            Ok(msg) => batch.push(msg),
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => break,
        }
        while batch.len() < 1024 {
            match rx.try_recv() {
                Ok(msg) => batch.push(msg),
                Err(_) => break,
            }
        }
        if write_batch(&mut conn, &mut batch, stats, retention_ns) {
            break;
        }
    }
    if let Err(e) = conn.execute_batch("PRAGMA wal_checkpoint(TRUNCATE);") {
        tracing::debug!("history database: checkpoint at close failed: {e}");
    }
}

/// Writes the data messages of `batch` in one transaction, then answers its control messages;
/// returns `true` when the batch held [`Msg::Stop`].
fn write_batch(conn: &mut Connection, batch: &mut Vec<Msg>, stats: &StoreStats, retention_ns: u64) -> bool {
    let result = (|| -> rusqlite::Result<(u64, u64, u64)> {
        let tx = conn.transaction()?;
        let (mut attitude, mut alarms, mut events) = (0, 0, 0);
        {
            let mut insert_attitude = tx.prepare_cached(
                "INSERT INTO attitude (ts_ns, pc, support_id, sample_ns, cycle, status, height_mm, pitch_deg, \
                 front_column_mm, rear_column_mm, front_pressure_mpa, rear_pressure_mpa, roof_load_kn) \
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)",
            )?;
            let mut insert_alarm = tx.prepare_cached(
                "INSERT INTO alarm (ts_ns, pc, raised_ns, rule, support_id, transition, value, limit_value, cycle, \
                 active_alarms) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
            )?;
            let mut insert_event = tx.prepare_cached("INSERT INTO pc_event (ts_ns, pc, online) VALUES (?1, ?2, ?3)")?;
            for msg in batch.iter() {
                match msg {
                    Msg::Attitude { pc, recv_ns, sample_ns, cycle, rows } => {
                        for r in rows {
                            insert_attitude.execute(params![
                                sql_ns(*recv_ns),
                                pc,
                                r.support_id,
                                sql_ns(*sample_ns),
                                sql_ns(*cycle),
                                r.status,
                                r.height_mm,
                                r.pitch_deg,
                                r.front_column_mm,
                                r.rear_column_mm,
                                r.front_pressure_mpa,
                                r.rear_pressure_mpa,
                                r.roof_load_kn
                            ])?;
                            attitude += 1;
                        }
                    }
                    Msg::Alarm { pc, recv_ns, record } => {
                        let transition = match record.transition() {
                            Some(AlarmTransition::Raise) => "raise",
                            Some(AlarmTransition::Clear) => "clear",
                            None => "unknown",
                        };
                        insert_alarm.execute(params![
                            sql_ns(*recv_ns),
                            pc,
                            sql_ns(record.wall_clock_ns),
                            record.rule,
                            record.support_id,
                            transition,
                            record.value,
                            record.limit,
                            sql_ns(record.cycle),
                            record.active_alarms
                        ])?;
                        alarms += 1;
                    }
                    Msg::PcEvent { pc, ts_ns, online } => {
                        insert_event.execute(params![sql_ns(*ts_ns), pc, online])?;
                        events += 1;
                    }
                    Msg::Prune { .. } | Msg::Sync(_) | Msg::Stop => {}
                }
            }
        }
        tx.commit()?;
        Ok((attitude, alarms, events))
    })();
    match result {
        Ok((attitude, alarms, events)) => {
            stats.attitude_rows.fetch_add(attitude, Ordering::Relaxed);
            stats.alarm_rows.fetch_add(alarms, Ordering::Relaxed);
            stats.pc_event_rows.fetch_add(events, Ordering::Relaxed);
        }
        Err(e) => {
            stats.write_errors.fetch_add(1, Ordering::Relaxed);
            tracing::warn!("history database: write failed ({} messages lost): {e}", batch.len());
        }
    }
    let mut stop = false;
    for msg in batch.drain(..) {
        match msg {
            Msg::Prune { now_ns, reply } => {
                let _ = reply.send(prune(conn, now_ns.saturating_sub(retention_ns), stats));
            }
            Msg::Sync(reply) => {
                let _ = reply.send(());
            }
            Msg::Stop => stop = true,
            Msg::Attitude { .. } | Msg::Alarm { .. } | Msg::PcEvent { .. } => {}
        }
    }
    stop
}

/// Deletes every row older than `cutoff_ns`, in chunks; returns the rows deleted.
fn prune(conn: &Connection, cutoff_ns: u64, stats: &StoreStats) -> rusqlite::Result<u64> {
    let cutoff = sql_ns(cutoff_ns);
    let mut total = 0_u64;
    for table in ["attitude", "alarm", "pc_event"] {
        let sql = format!(
            "DELETE FROM {table} WHERE rowid IN (SELECT rowid FROM {table} WHERE ts_ns < ?1 LIMIT {DELETE_CHUNK})"
        );
        let mut statement = conn.prepare_cached(&sql)?;
        loop {
            let deleted = statement.execute(params![cutoff])?;
            total += deleted as u64;
            if deleted < DELETE_CHUNK {
                break;
            }
        }
    }
    stats.pruned_rows.fetch_add(total, Ordering::Relaxed);
    Ok(total)
}

/// One point of a support's history: the mean over a time bucket (or one row when the window
/// holds few enough rows), with the bucket's extremes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HistoryPoint {
    /// Mean receipt time of the rows (unix ns).
    pub t_ns: u64,
    /// Mean height (NaN, shown as `null`, when no row had geometry).
    pub height_mm: f64,
    /// Mean pitch.
    pub pitch_deg: f64,
    /// Lowest height in the bucket.
    pub height_min_mm: f64,
    /// Highest height in the bucket.
    pub height_max_mm: f64,
    /// Lowest pitch in the bucket.
    pub pitch_min_deg: f64,
    /// Highest pitch in the bucket.
    pub pitch_max_deg: f64,
    /// Mean front column length.
    pub front_column_mm: f64,
    /// Mean rear column length.
    pub rear_column_mm: f64,
    /// Mean roof load.
    pub roof_load_kn: f64,
    /// Rows in the bucket.
    pub samples: u64,
}

/// A stored alarm transition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StoredAlarm {
    /// When the surface received it (unix ns).
    pub ts_ns: u64,
    /// The PC.
    pub pc: String,
    /// The alarm tool's time of the transition (unix ns).
    pub raised_ns: u64,
    /// Rule name.
    pub rule: String,
    /// Rule code.
    pub rule_code: u16,
    /// Support id (0: face-wide).
    pub support_id: u16,
    /// `raise` or `clear`.
    pub transition: String,
    /// Measured value.
    pub value: f64,
    /// Limit.
    pub limit: f64,
    /// Active alarms of the PC after the transition.
    pub active_alarms: u32,
}

/// A stored online/offline event.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct PcEvent {
    /// When (unix ns).
    pub ts_ns: u64,
    /// The PC.
    pub pc: String,
    /// `true`: its liveliness token appeared; `false`: it went.
    pub online: bool,
}

/// The reading side of the store: a read-only connection behind a mutex (queries are short;
/// call them from a blocking thread, e.g. `tokio::task::spawn_blocking`).
#[derive(Clone)]
pub struct StoreReader {
    conn: Arc<Mutex<Connection>>,
}

impl std::fmt::Debug for StoreReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StoreReader").finish_non_exhaustive()
    }
}

fn opt_f64(value: Option<f64>) -> f64 {
    value.unwrap_or(f64::NAN)
}

fn ns_from_sql(value: i64) -> u64 {
    u64::try_from(value).unwrap_or(0)
}

impl StoreReader {
    fn open(path: &Path) -> Result<Self, StoreError> {
        let conn =
            Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX)
                .map_err(|e| open_error(path, e))?;
        conn.busy_timeout(Duration::from_secs(5)).map_err(|e| open_error(path, e))?;
        Ok(Self { conn: Arc::new(Mutex::new(conn)) })
    }

    /// History of one support between `from_ns` and `to_ns` (receipt times), at most
    /// `max_points` points: all rows when there are few enough, else means over equal time
    /// buckets (with min/max of height and pitch per bucket).
    ///
    /// # Errors
    /// The failed query.
    pub fn history(
        &self,
        pc: &str,
        support_id: u16,
        from_ns: u64,
        to_ns: u64,
        max_points: usize,
    ) -> Result<Vec<HistoryPoint>, StoreError> {
        let conn = self.conn.lock().unwrap_or_else(PoisonError::into_inner);
        let (from, to) = (sql_ns(from_ns), sql_ns(to_ns.max(from_ns)));
        let max_points = max_points.clamp(1, 100_000) as i64;
        let count: i64 = conn.query_row(
            "SELECT COUNT(*) FROM attitude WHERE pc = ?1 AND support_id = ?2 AND ts_ns >= ?3 AND ts_ns <= ?4",
            params![pc, support_id, from, to],
            |row| row.get(0),
        )?;
        // Bucket width: one row per bucket when few enough, else the window split into
        // `max_points` equal parts (integer division rounds up so the count never exceeds it).
        let bucket = if count <= max_points { 1 } else { ((to - from) / max_points + 1).max(1) };
        let mut statement = conn.prepare_cached(
            "SELECT CAST(AVG(ts_ns) AS INTEGER), AVG(height_mm), AVG(pitch_deg), MIN(height_mm), MAX(height_mm), \
             MIN(pitch_deg), MAX(pitch_deg), AVG(front_column_mm), AVG(rear_column_mm), AVG(roof_load_kn), COUNT(*) \
             FROM attitude WHERE pc = ?1 AND support_id = ?2 AND ts_ns >= ?3 AND ts_ns <= ?4 \
             GROUP BY CASE WHEN ?5 = 1 THEN rowid ELSE (ts_ns - ?3) / ?5 END ORDER BY 1",
        )?;
        let rows = statement.query_map(params![pc, support_id, from, to, bucket], |row| {
            Ok(HistoryPoint {
                t_ns: ns_from_sql(row.get(0)?),
                height_mm: opt_f64(row.get(1)?),
                pitch_deg: opt_f64(row.get(2)?),
                height_min_mm: opt_f64(row.get(3)?),
                height_max_mm: opt_f64(row.get(4)?),
                pitch_min_deg: opt_f64(row.get(5)?),
                pitch_max_deg: opt_f64(row.get(6)?),
                front_column_mm: opt_f64(row.get(7)?),
                rear_column_mm: opt_f64(row.get(8)?),
                roof_load_kn: opt_f64(row.get(9)?),
                samples: ns_from_sql(row.get(10)?),
            })
        })?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// The most recent alarm transitions received at or after `since_ns`, newest first.
    ///
    /// # Errors
    /// The failed query.
    pub fn recent_alarms(&self, since_ns: u64, limit: usize) -> Result<Vec<StoredAlarm>, StoreError> {
        let conn = self.conn.lock().unwrap_or_else(PoisonError::into_inner);
        let mut statement = conn.prepare_cached(
            "SELECT ts_ns, pc, raised_ns, rule, support_id, transition, value, limit_value, active_alarms \
             FROM alarm WHERE ts_ns >= ?1 ORDER BY ts_ns DESC, rowid DESC LIMIT ?2",
        )?;
        let rows = statement.query_map(params![sql_ns(since_ns), limit.min(100_000) as i64], |row| {
            let code: u16 = row.get(3)?;
            Ok(StoredAlarm {
                ts_ns: ns_from_sql(row.get(0)?),
                pc: row.get(1)?,
                raised_ns: ns_from_sql(row.get(2)?),
                rule: rule_name(code),
                rule_code: code,
                support_id: row.get(4)?,
                transition: row.get(5)?,
                value: opt_f64(row.get(6)?),
                limit: opt_f64(row.get(7)?),
                active_alarms: row.get(8)?,
            })
        })?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// The most recent online/offline events at or after `since_ns`, newest first.
    ///
    /// # Errors
    /// The failed query.
    pub fn pc_events(&self, since_ns: u64, limit: usize) -> Result<Vec<PcEvent>, StoreError> {
        let conn = self.conn.lock().unwrap_or_else(PoisonError::into_inner);
        let mut statement = conn.prepare_cached(
            "SELECT ts_ns, pc, online FROM pc_event WHERE ts_ns >= ?1 ORDER BY ts_ns DESC, rowid DESC LIMIT ?2",
        )?;
        let rows = statement.query_map(params![sql_ns(since_ns), limit.min(100_000) as i64], |row| {
            Ok(PcEvent { ts_ns: ns_from_sql(row.get(0)?), pc: row.get(1)?, online: row.get(2)? })
        })?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// Rows in the attitude table (tests, diagnostics).
    ///
    /// # Errors
    /// The failed query.
    pub fn attitude_rows(&self) -> Result<u64, StoreError> {
        let conn = self.conn.lock().unwrap_or_else(PoisonError::into_inner);
        let n: i64 = conn.query_row("SELECT COUNT(*) FROM attitude", [], |row| row.get(0))?;
        Ok(ns_from_sql(n))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use shieldpose_shm_types::{AlarmRule, NO_CYCLE, SupportAttitude, SupportStatus};

    const S: u64 = 1_000_000_000;

    /// A fresh database path under the system temp directory.
    pub(crate) fn temp_db(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("shieldpose-face-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("history.sqlite")
    }

    fn face(ids: &[u16], height: f64, pitch: f64) -> Box<FaceAttitude> {
        let mut face = Box::new(FaceAttitude::ZEROED);
        for (slot, &id) in ids.iter().enumerate() {
            let mut s = SupportAttitude::unsolved(id);
            s.status = SupportStatus::EMPTY;
            s.height_mm = height;
            s.pitch_deg = pitch;
            face.supports[slot] = s;
        }
        face.supports_in_use = ids.len() as u32;
        face
    }

    fn options(path: &Path) -> StoreOptions {
        StoreOptions {
            path: path.to_path_buf(),
            history_interval: Duration::from_secs(10),
            retention: Duration::from_secs(3600),
            prune_every: Duration::from_secs(3600),
        }
    }

    #[test]
    fn attitude_is_decimated_per_pc() {
        let path = temp_db("decimate");
        let store = Store::open(&options(&path)).unwrap();
        let w = store.writer();
        let t0 = 1_800_000_000 * S;
        let f = face(&[1, 2, 3], 2000.0, 1.0);
        // 100 Hz for 60 s: one sample per 10 s per PC is stored.
        let mut queued = 0;
        for i in 0..6000_u64 {
            queued += u64::from(w.offer_attitude("pc1", &f, t0 + i * 10_000_000));
        }
        assert_eq!(queued, 6);
        assert!(w.offer_attitude("pc2", &f, t0));
        w.sync().unwrap();
        assert_eq!(store.reader().attitude_rows().unwrap(), 7 * 3);
        assert_eq!(w.stats().view().attitude_rows, 21);
        // A clock step backwards does not stop the history.
        assert!(w.offer_attitude("pc1", &f, t0 - 100 * S));
        let h = store.reader().history("pc1", 2, t0, t0 + 60 * S, 1000).unwrap();
        assert_eq!(h.len(), 6);
        assert_eq!((h[0].height_mm, h[0].pitch_deg, h[0].samples), (2000.0, 1.0, 1));
        store.close();
    }

    #[test]
    fn history_is_downsampled_to_the_point_limit() {
        let path = temp_db("downsample");
        let mut opts = options(&path);
        opts.history_interval = Duration::ZERO;
        let store = Store::open(&opts).unwrap();
        let w = store.writer();
        let t0 = 1_800_000_000 * S;
        // 5000 rows, one per second, height rising 1 mm per row; every 100th row without geometry.
        for i in 0..5000_u64 {
            let mut f = face(&[7], 1500.0 + i as f64, 0.1);
            if i % 100 == 0 {
                f.supports[0].height_mm = f64::NAN;
            }
            assert!(w.offer_attitude("pc", &f, t0 + i * S));
            if i % 1000 == 999 {
                w.sync().unwrap();
            }
        }
        w.sync().unwrap();
        let r = store.reader();
        let all = r.history("pc", 7, t0, t0 + 5000 * S, 10_000).unwrap();
        assert_eq!(all.len(), 5000);
        assert!(all[0].height_mm.is_nan(), "NaN stored as NULL, read back as NaN");
        let h = r.history("pc", 7, t0, t0 + 5000 * S, MAX_HISTORY_POINTS).unwrap();
        assert!(h.len() <= MAX_HISTORY_POINTS && h.len() >= 900, "{}", h.len());
        assert_eq!(h.iter().map(|p| p.samples).sum::<u64>(), 5000);
        assert!(h.windows(2).all(|w| w[0].t_ns < w[1].t_ns));
        assert!(h.iter().all(|p| p.height_min_mm <= p.height_mm && p.height_mm <= p.height_max_mm));
        assert!((h[1].height_mm - (1500.0 + 5.0 * 1.0 + 2.0)).abs() < 5.0, "{:?}", h[1]);
        // Another support or PC, or an empty window, gives nothing.
        assert!(r.history("pc", 8, t0, t0 + 5000 * S, 1000).unwrap().is_empty());
        assert!(r.history("other", 7, t0, t0 + 5000 * S, 1000).unwrap().is_empty());
        assert!(r.history("pc", 7, t0 + 9000 * S, t0 + 9001 * S, 1000).unwrap().is_empty());
        assert_eq!(r.history("pc", 7, t0 + 10 * S, t0 + 19 * S, 1000).unwrap().len(), 10);
        store.close();
    }

    #[test]
    fn retention_deletes_old_rows() {
        let path = temp_db("retention");
        let mut opts = options(&path);
        opts.history_interval = Duration::ZERO;
        opts.retention = Duration::from_secs(3600);
        let store = Store::open(&opts).unwrap();
        let w = store.writer();
        let t0 = 1_800_000_000 * S;
        let f = face(&[1, 2], 2000.0, 0.0);
        for i in 0..10_u64 {
            // One sample every 15 minutes over 2.5 hours.
            w.offer_attitude("pc", &f, t0 + i * 900 * S);
        }
        let record = AlarmRecord {
            sequence: 0,
            wall_clock_ns: t0,
            cycle: NO_CYCLE,
            value: 1.0,
            limit: 0.5,
            rule: AlarmRule::Twist.code(),
            support_id: 1,
            transition: AlarmTransition::Raise.code(),
            reserved0: 0,
            reserved1: 0,
            active_alarms: 1,
            layout_version: 1,
        };
        w.alarm("pc", &record, t0);
        w.alarm("pc", &record, t0 + 9000 * S);
        w.pc_event("pc", true, t0);
        w.pc_event("pc", false, t0 + 9000 * S);
        w.sync().unwrap();
        assert_eq!(store.reader().attitude_rows().unwrap(), 20);
        // Now = the last sample (135 min): the retention of 1 h keeps samples 5..=9 (75..=135 min),
        // and the alarm and the event received at 150 min.
        let now = t0 + 9 * 900 * S;
        let deleted = w.prune_now(now).unwrap();
        assert_eq!(deleted, 5 * 2 + 1 + 1);
        assert_eq!(store.reader().attitude_rows().unwrap(), 10);
        assert_eq!(store.reader().recent_alarms(0, 10).unwrap().len(), 1);
        let events = store.reader().pc_events(0, 10).unwrap();
        assert_eq!(events, [PcEvent { ts_ns: t0 + 9000 * S, pc: "pc".into(), online: false }]);
        assert_eq!(w.stats().view().pruned_rows, 12);
        assert_eq!(w.prune_now(now).unwrap(), 0);
        store.close();
    }

    #[test]
    fn the_periodic_retention_runs_on_its_own() {
        let path = temp_db("periodic");
        let mut opts = options(&path);
        opts.history_interval = Duration::ZERO;
        opts.retention = Duration::from_secs(3600);
        opts.prune_every = Duration::from_millis(50);
        let store = Store::open(&opts).unwrap();
        let w = store.writer();
        let now = crate::wall_clock_ns();
        let f = face(&[1], 2000.0, 0.0);
        w.offer_attitude("old", &f, now - 7200 * S);
        w.offer_attitude("new", &f, now);
        w.sync().unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while store.reader().attitude_rows().unwrap() != 1 {
            assert!(Instant::now() < deadline, "retention did not run");
            std::thread::sleep(Duration::from_millis(20));
        }
        store.close();
    }

    #[test]
    fn alarms_are_stored_newest_first() {
        let path = temp_db("alarms");
        let store = Store::open(&options(&path)).unwrap();
        let w = store.writer();
        let t0 = 1_800_000_000 * S;
        for (i, transition) in [AlarmTransition::Raise, AlarmTransition::Clear].into_iter().enumerate() {
            let record = AlarmRecord {
                sequence: i as u64,
                wall_clock_ns: t0 + i as u64 * S,
                cycle: 5,
                value: f64::NAN,
                limit: 0.5,
                rule: AlarmRule::DaemonGone.code(),
                support_id: 0,
                transition: transition.code(),
                reserved0: 0,
                reserved1: 0,
                active_alarms: 1 - i as u32,
                layout_version: 1,
            };
            w.alarm("pc3", &record, t0 + i as u64 * S);
        }
        w.sync().unwrap();
        let alarms = store.reader().recent_alarms(t0, 100).unwrap();
        assert_eq!(alarms.len(), 2);
        assert_eq!((alarms[0].transition.as_str(), alarms[0].rule.as_str()), ("clear", "daemon_gone"));
        assert_eq!(alarms[1].transition, "raise");
        assert!(alarms[1].value.is_nan());
        assert!(store.reader().recent_alarms(t0 + 5 * S, 100).unwrap().is_empty());
        store.close();
    }

    #[test]
    fn a_full_queue_drops_and_counts() {
        let path = temp_db("full");
        let store = Store::open(&options(&path)).unwrap();
        let w = store.writer();
        // Stall the database thread with a write transaction of a second connection, so that
        // the channel fills.
        let blocker = Connection::open(&path).unwrap();
        blocker.execute_batch("BEGIN IMMEDIATE;").unwrap();
        let mut sent = 0_u64;
        for i in 0..(QUEUE_CAPACITY as u64 + 2000) {
            sent += u64::from(w.pc_event("pc", i % 2 == 0, i));
        }
        let view = w.stats().view();
        assert!(view.dropped > 0, "{view:?}");
        assert_eq!(view.queued, sent);
        assert_eq!(view.queued + view.dropped, QUEUE_CAPACITY as u64 + 2000);
        blocker.execute_batch("COMMIT;").unwrap();
        w.sync().unwrap();
        store.close();
    }

    #[test]
    fn unopenable_paths_say_why() {
        let missing = Path::new("/nonexistent-shieldpose-dir/sub/history.sqlite");
        let err = Store::open(&StoreOptions::new(missing, Duration::from_secs(10), Duration::from_secs(3600)))
            .unwrap_err()
            .to_string();
        assert!(err.contains("/nonexistent-shieldpose-dir/sub/history.sqlite"), "{err}");
        assert!(err.contains("directory /nonexistent-shieldpose-dir/sub"), "{err}");
        let dir = temp_db("isdir");
        std::fs::create_dir_all(&dir).unwrap();
        let err = Store::open(&options(&dir)).unwrap_err().to_string();
        assert!(err.contains("is a directory"), "{err}");
        let garbage = temp_db("garbage");
        std::fs::write(&garbage, vec![0x42_u8; 8192]).unwrap();
        let err = Store::open(&options(&garbage)).unwrap_err().to_string();
        assert!(err.contains("cannot open the history database"), "{err}");
        assert!(err.contains("not a database"), "{err}");
    }
}
