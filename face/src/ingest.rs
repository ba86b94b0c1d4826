//! The Zenoh side: every support PC's streams of one face into the [`FaceState`] and the history
//! store.
//!
//! [`Ingest::start`] opens a session from the caller's `zenoh::Config` (on the surface: the
//! router the bridges connect to), then declares
//! - a liveliness subscriber with history on `shieldpose/<face>/*/alive`: a token appearing
//!   marks its PC online, its disappearance (bridge stopped or killed, link lease expired)
//!   offline; history delivers the tokens already present at start-up;
//! - a subscriber on `shieldpose/<face>/**`: each sample's key is taken apart by
//!   [`keys::parse`] and its payload decoded by [`wire::decode_expecting`] for the kind the key
//!   promises, then applied to the state and offered to the store.
//!
//! Both run as Zenoh callbacks: they hold the state's lock for one short update and only ever
//! `try_send` to the store, so neither the database nor a web client can slow them down. A
//! payload that does not decode (another layout version, truncated, foreign) is never applied:
//! it is counted per PC (shown in the link metrics) and logged with its specific error, at most
//! once per 10 s per PC. Samples on keys outside the scheme are counted and logged likewise.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use shieldpose_bridge::keys::{self, Stream};
use shieldpose_bridge::wire::{self, Kind, Message};
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};

use crate::state::{AlarmOutcome, AttitudeOutcome, FaceState};
use crate::store::StoreWriter;
use crate::{SharedState, lock, wall_clock_ns};

/// Least time between two log lines about refused payloads of one PC.
const LOG_EVERY: Duration = Duration::from_secs(10);

/// The ingest could not start.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    /// The session could not be opened (bad endpoint, port in use, unreadable certificate).
    #[error("cannot open the Zenoh session: {0}")]
    Open(String),
    /// A subscriber could not be declared.
    #[error("cannot subscribe to {selector}: {reason}")]
    Subscribe {
        /// The key expression.
        selector: String,
        /// Zenoh's message.
        reason: String,
    },
}

/// Counters of samples the ingest could not attribute to a PC.
#[derive(Debug, Default)]
pub struct IngestStats {
    /// Samples on keys outside `shieldpose/<face>/<pc>/<stream>`.
    pub foreign_keys: AtomicU64,
    /// Payloads that failed to decode (all PCs; per PC in the link metrics).
    pub decode_errors: AtomicU64,
    /// Samples applied (attitude, alarm, stats, target).
    pub applied: AtomicU64,
}

/// Rate-limited logging of refused payloads, per PC.
#[derive(Default)]
struct LogLimiter {
    last: Mutex<HashMap<String, (Instant, u64)>>,
}

impl LogLimiter {
    /// `Some(suppressed)` when a line may be logged now for `who` (with the count of lines
    /// suppressed since the last one), `None` to stay quiet.
    fn allow(&self, who: &str) -> Option<u64> {
        let mut last = self.last.lock().unwrap_or_else(PoisonError::into_inner);
        // Bounded: names are validated key chunks, and a table this large means something is
        // flooding; forget everyone rather than grow.
        if last.len() > 1024 {
            last.clear();
        }
        match last.get_mut(who) {
            Some((at, suppressed)) if at.elapsed() < LOG_EVERY => {
                *suppressed += 1;
                None
            }
            Some((at, suppressed)) => {
                *at = Instant::now();
                Some(std::mem::take(suppressed))
            }
            None => {
                last.insert(who.to_string(), (Instant::now(), 0));
                Some(0)
            }
        }
    }
}

/// What both callbacks share.
struct Sink {
    face: String,
    state: SharedState,
    store: Option<StoreWriter>,
    stats: Arc<IngestStats>,
    log: LogLimiter,
}

impl Sink {
    fn on_liveliness(&self, sample: &Sample) {
        let key = sample.key_expr().as_str();
        let Some(parsed) = keys::parse(key).filter(|k| k.face == self.face && k.stream == Stream::Alive) else {
            self.foreign(key);
            return;
        };
        let online = sample.kind() == SampleKind::Put;
        let now = wall_clock_ns();
        let changed = lock(&self.state).set_online(parsed.pc, online, now);
        if changed {
            tracing::info!(pc = parsed.pc, "support PC {}", if online { "online" } else { "offline" });
            if let Some(store) = &self.store {
                store.pc_event(parsed.pc, online, now);
            }
        }
    }

    fn foreign(&self, key: &str) {
        self.stats.foreign_keys.fetch_add(1, Ordering::Relaxed);
        if let Some(suppressed) = self.log.allow("") {
            tracing::warn!(key, suppressed, "sample on a key outside shieldpose/{}/<pc>/<stream> ignored", self.face);
        }
    }

    fn on_sample(&self, sample: &Sample) {
        let key = sample.key_expr().as_str();
        let Some(parsed) = keys::parse(key).filter(|k| k.face == self.face) else {
            self.foreign(key);
            return;
        };
        if sample.kind() != SampleKind::Put {
            return;
        }
        let kind = match parsed.stream {
            Stream::Attitude => Kind::Attitude,
            Stream::Alarm => Kind::Alarm,
            Stream::Stats => Kind::Stats,
            Stream::Target => Kind::Target,
            // Liveliness tokens come through the liveliness subscriber; a put here is noise.
            Stream::Alive => return,
        };
        let now = wall_clock_ns();
        let payload = sample.payload().to_bytes();
        let message = match wire::decode_expecting(&payload, kind) {
            Ok(message) => message,
            Err(error) => {
                self.stats.decode_errors.fetch_add(1, Ordering::Relaxed);
                let text = error.to_string();
                lock(&self.state).note_decode_error(parsed.pc, &text, now);
                if let Some(suppressed) = self.log.allow(parsed.pc) {
                    tracing::warn!(pc = parsed.pc, key, error = %text, suppressed, "payload refused");
                }
                return;
            }
        };
        self.apply(parsed.pc, &message, now);
    }

    fn apply(&self, pc: &str, message: &Message, now: u64) {
        match message {
            Message::Attitude { header, face } => {
                let outcome = lock(&self.state).apply_attitude(pc, header, face, now);
                if outcome == AttitudeOutcome::Applied
                    && let Some(store) = &self.store
                {
                    store.offer_attitude(pc, face, now);
                }
            }
            Message::Alarm { header, record } => {
                let outcome = lock(&self.state).apply_alarm(pc, header, record, now);
                match outcome {
                    AlarmOutcome::Rejected(reason) => {
                        if let Some(suppressed) = self.log.allow(pc) {
                            tracing::warn!(
                                pc,
                                rule = record.rule,
                                support = record.support_id,
                                reason,
                                suppressed,
                                "alarm record not applied"
                            );
                        }
                    }
                    _ => {
                        if let Some(store) = &self.store {
                            store.alarm(pc, record, now);
                        }
                    }
                }
            }
            Message::Stats { header, stats } => {
                lock(&self.state).apply_stats(pc, header, stats, now);
            }
            Message::Target { header, .. } => lock(&self.state).note_target(pc, header, now),
        }
        self.stats.applied.fetch_add(1, Ordering::Relaxed);
    }
}

/// The running ingest: the session and its two subscribers (dropping them undeclares them).
pub struct Ingest {
    session: zenoh::Session,
    samples: Subscriber<()>,
    alive: Subscriber<()>,
    stats: Arc<IngestStats>,
}

impl std::fmt::Debug for Ingest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ingest").field("zid", &self.session.zid()).finish_non_exhaustive()
    }
}

impl Ingest {
    /// Opens a session from `config` and subscribes to face `face` (see the module
    /// documentation), applying to `state` and offering history to `store`.
    ///
    /// # Errors
    /// [`IngestError`] with Zenoh's reason.
    pub async fn start(
        config: zenoh::Config,
        face: &str,
        state: SharedState,
        store: Option<StoreWriter>,
    ) -> Result<Self, IngestError> {
        let session = zenoh::open(config).await.map_err(|e| IngestError::Open(e.to_string()))?;
        Self::on_session(session, face, state, store).await
    }

    /// As [`Self::start`] on an already open session (tests, or a caller that shares it).
    ///
    /// # Errors
    /// [`IngestError::Subscribe`] with Zenoh's reason.
    pub async fn on_session(
        session: zenoh::Session,
        face: &str,
        state: SharedState,
        store: Option<StoreWriter>,
    ) -> Result<Self, IngestError> {
        let stats = Arc::new(IngestStats::default());
        let sink = Arc::new(Sink {
            face: face.to_string(),
            state,
            store,
            stats: Arc::clone(&stats),
            log: LogLimiter::default(),
        });
        // Liveliness first, so that a PC's first attitude finds it online already.
        let selector = keys::alive_selector(face);
        let alive_sink = Arc::clone(&sink);
        let alive = session
            .liveliness()
            .declare_subscriber(&selector)
            .history(true)
            .callback(move |sample| alive_sink.on_liveliness(&sample))
            .await
            .map_err(|e| IngestError::Subscribe { selector: selector.clone(), reason: e.to_string() })?;
        let selector = keys::face_selector(face);
        let samples = session
            .declare_subscriber(&selector)
            .callback(move |sample| sink.on_sample(&sample))
            .await
            .map_err(|e| IngestError::Subscribe { selector: selector.clone(), reason: e.to_string() })?;
        tracing::info!(face, zid = %session.zid(), "subscribed to {selector} and its liveliness tokens");
        Ok(Self { session, samples, alive, stats })
    }

    /// Counters of unattributable samples.
    pub fn stats(&self) -> &Arc<IngestStats> {
        &self.stats
    }

    /// The session (e.g. to publish targets from the surface).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// Undeclares the subscribers and closes the session.
    pub async fn close(self) {
        let Self { session, samples, alive, .. } = self;
        if let Err(e) = samples.undeclare().await {
            tracing::debug!("undeclaring the subscriber: {e}");
        }
        if let Err(e) = alive.undeclare().await {
            tracing::debug!("undeclaring the liveliness subscriber: {e}");
        }
        if let Err(e) = session.close().await {
            tracing::warn!("closing the Zenoh session: {e}");
        }
    }
}

/// Applies one decoded payload of `pc` received at `recv_ns` (what the subscriber callback does
/// after decoding; public for replaying recorded payloads and for tests).
pub fn apply_payload(
    state: &mut FaceState,
    pc: &str,
    payload: &[u8],
    expected: Kind,
    recv_ns: u64,
) -> Result<(), wire::WireError> {
    match wire::decode_expecting(payload, expected) {
        Ok(Message::Attitude { header, face }) => {
            state.apply_attitude(pc, &header, &face, recv_ns);
        }
        Ok(Message::Alarm { header, record }) => {
            state.apply_alarm(pc, &header, &record, recv_ns);
        }
        Ok(Message::Stats { header, stats }) => {
            state.apply_stats(pc, &header, &stats, recv_ns);
        }
        Ok(Message::Target { header, .. }) => state.note_target(pc, &header, recv_ns),
        Err(e) => {
            state.note_decode_error(pc, &e.to_string(), recv_ns);
            return Err(e);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::{Store, StoreOptions};
    use shieldpose_bridge::wire::Stamp;
    use shieldpose_config::zenoh::{ZenohMode, ZenohSection};
    use shieldpose_shm_types::{
        AlarmRecord, AlarmRule, AlarmTransition, DaemonStats, FaceAttitude, NO_CYCLE, SupportAttitude, SupportStatus,
    };

    fn face(ids: &[u16], height: f64) -> Box<FaceAttitude> {
        let mut face = Box::new(FaceAttitude::ZEROED);
        for (slot, &id) in ids.iter().enumerate() {
            let mut s = SupportAttitude::unsolved(id);
            s.status = SupportStatus::HELD;
            s.height_mm = height + f64::from(id);
            s.pitch_deg = -0.5;
            face.supports[slot] = s;
        }
        face.supports_in_use = ids.len() as u32;
        face.wall_clock_ns = wall_clock_ns();
        face
    }

    fn stamp(sequence: u64) -> Stamp {
        Stamp { sequence, session_id: 77, sent_wall_ns: wall_clock_ns() }
    }

    #[test]
    fn refused_payloads_are_counted_and_never_applied() {
        let mut state = FaceState::new("f", 3000);
        state.set_online("pc1", true, 1);
        let mut good = Vec::new();
        wire::encode_attitude(stamp(0), &face(&[1, 2], 2000.0), &mut good);
        apply_payload(&mut state, "pc1", &good, Kind::Attitude, wall_clock_ns()).unwrap();
        assert_eq!(state.snapshot(wall_clock_ns()).supports.len(), 2);
        // Truncated, another layout version, and an attitude on the alarm key.
        let mut other_version = Vec::new();
        wire::encode_attitude(stamp(1), &face(&[1, 2, 3], 1000.0), &mut other_version);
        other_version[8] = 9;
        for (payload, kind) in
            [(&good[..good.len() - 3], Kind::Attitude), (&other_version[..], Kind::Attitude), (&good[..], Kind::Alarm)]
        {
            assert!(apply_payload(&mut state, "pc1", payload, kind, wall_clock_ns()).is_err());
        }
        let snap = state.snapshot(wall_clock_ns());
        assert_eq!(snap.supports.len(), 2, "nothing of a refused payload is applied");
        assert_eq!(snap.supports[0].height_mm, 2001.0);
        let link = &snap.pcs[0].link;
        assert_eq!(link.decode_errors, 3);
        assert!(link.last_decode_error.as_deref().unwrap().contains("expected"), "{:?}", link.last_decode_error);
        assert_eq!(link.streams.attitude.received, 1);
    }

    fn free_port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
    }

    fn section(mode: ZenohMode, port: u16) -> ZenohSection {
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let (connect, listen) = match mode {
            ZenohMode::Router => (vec![], vec![endpoint]),
            _ => (vec![endpoint], vec![]),
        };
        ZenohSection { mode, connect, listen, lease_ms: 1000, tls: None, access: None }
    }

    async fn wait_until(what: &str, limit: Duration, mut check: impl FnMut() -> bool) -> Duration {
        let start = Instant::now();
        while !check() {
            assert!(start.elapsed() < limit, "{what}: not within {limit:?}");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        start.elapsed()
    }

    /// A router (the surface) and a client (a bridge) over TCP on localhost: online, data,
    /// alarms, a refused payload, a foreign key, and offline when the client goes.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn over_zenoh_end_to_end() {
        let port = free_port();
        let state: SharedState = Arc::new(Mutex::new(FaceState::new("f1", 3000)));
        let path = crate::store::tests::temp_db("ingest");
        let store = Store::open(&StoreOptions::new(&path, Duration::from_secs(10), Duration::from_secs(3600))).unwrap();
        let router = shieldpose_bridge::zconf::zenoh_config(&section(ZenohMode::Router, port), "f1").unwrap();
        let ingest = Ingest::start(router, "f1", Arc::clone(&state), Some(store.writer())).await.unwrap();

        let client = shieldpose_bridge::zconf::zenoh_config(&section(ZenohMode::Client, port), "f1").unwrap();
        let bridge = zenoh::open(client).await.unwrap();
        let token = bridge.liveliness().declare_token(keys::key("f1", "pc1", Stream::Alive)).await.unwrap();
        wait_until("pc1 online", Duration::from_secs(5), || {
            lock(&state).snapshot(wall_clock_ns()).pcs.first().is_some_and(|p| p.online)
        })
        .await;

        let attitude = bridge.declare_publisher(keys::key("f1", "pc1", Stream::Attitude)).await.unwrap();
        let mut buf = Vec::new();
        for seq in [0, 1, 3] {
            wire::encode_attitude(stamp(seq), &face(&[4, 5, 6], 2000.0), &mut buf);
            attitude.put(buf.clone()).await.unwrap();
        }
        let record = AlarmRecord {
            sequence: 0,
            wall_clock_ns: wall_clock_ns(),
            cycle: NO_CYCLE,
            value: 30.0,
            limit: 25.0,
            rule: AlarmRule::Yield.code(),
            support_id: 5,
            transition: AlarmTransition::Raise.code(),
            reserved0: 0,
            reserved1: 0,
            active_alarms: 1,
            layout_version: 1,
        };
        wire::encode_alarm(stamp(0), &record, &mut buf);
        bridge.put(keys::key("f1", "pc1", Stream::Alarm), buf.clone()).await.unwrap();
        wire::encode_stats(stamp(0), &DaemonStats::ZEROED, &mut buf);
        bridge.put(keys::key("f1", "pc1", Stream::Stats), buf.clone()).await.unwrap();
        // Refused: garbage on the attitude key. Ignored: a key outside the scheme.
        bridge.put(keys::key("f1", "pc1", Stream::Attitude), vec![1_u8, 2, 3]).await.unwrap();
        bridge.put("shieldpose/f1/pc1/attitude/x", vec![0_u8; 4]).await.unwrap();

        wait_until("data applied", Duration::from_secs(5), || {
            let snap = lock(&state).snapshot(wall_clock_ns());
            snap.pcs.first().is_some_and(|p| p.link.decode_errors == 1 && p.stats.is_some())
                && snap.supports.len() == 3
                && snap.alarms.len() == 1
        })
        .await;
        let snap = lock(&state).snapshot(wall_clock_ns());
        let states: Vec<_> = snap.supports.iter().map(|s| (s.support_id, s.state)).collect();
        assert_eq!(states, [(4, "ok"), (5, "alarm"), (6, "ok")]);
        assert_eq!(snap.supports[0].height_mm, 2004.0);
        let link = &snap.pcs[0].link;
        assert_eq!((link.streams.attitude.received, link.streams.attitude.lost), (3, 1));
        assert!(link.last_decode_error.as_deref().unwrap().contains("shorter than"), "{link:?}");
        assert_eq!(link.latency_us.samples, 3);
        wait_until("foreign key counted", Duration::from_secs(5), || {
            ingest.stats().foreign_keys.load(Ordering::Relaxed) == 1
        })
        .await;

        // The bridge goes (a clean close here; a killed one closes its socket just the same).
        drop(attitude);
        drop(token);
        bridge.close().await.unwrap();
        let took = wait_until("pc1 offline", Duration::from_secs(3), || {
            lock(&state).snapshot(wall_clock_ns()).supports.iter().all(|s| s.state == "offline")
        })
        .await;
        assert!(took < Duration::from_secs(3));

        let writer = store.writer();
        writer.sync().unwrap();
        let events = store.reader().pc_events(0, 10).unwrap();
        assert_eq!(events.iter().map(|e| e.online).collect::<Vec<_>>(), [false, true]);
        assert_eq!(store.reader().recent_alarms(0, 10).unwrap().len(), 1);
        assert_eq!(store.reader().attitude_rows().unwrap(), 3, "one decimated sample of 3 supports");
        ingest.close().await;
        store.close();
    }
}
