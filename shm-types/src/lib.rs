//! Shared-memory payloads that `shieldposed` publishes over iceoryx2.
//!
//! Every type here crosses a process boundary as raw bytes, so each one is
//! `#[repr(C)]`, fixed size, `Copy`, holds no pointer, heap buffer or `Drop`
//! type, and derives [`ZeroCopySend`] with an explicit `type_name` (the
//! default name would contain this crate's module path, and two binaries
//! built from different paths would then refuse each other with
//! `IncompatibleTypes`). Enums cross as integer codes ([`SolverOutcome`],
//! [`DecodeErrorCode`]); status bits cross as a plain `u32`
//! ([`SupportStatus`]). Layout tests beside each type pin `size_of`,
//! `align_of` and the offsets of the fields that consumers read.
//!
//! # Layout
//!
//! - [`FaceAttitude`]: one sample per daemon cycle, the attitude of every
//!   support on the face ([`SupportAttitude`], up to [`MAX_SUPPORTS`]).
//! - [`DaemonStats`]: one sample a second, the daemon's health counters.
//! - [`AlarmRecord`]: one raise or clear of `shieldpose alarm` (not the daemon).
//! - [`TargetCommand`]: a run-time target (height, pitch) for `shieldpose control`.
//! - [`ValveCommands`]: one control cycle's valve commands ([`SupportValve`] per support).
//! - Service names ([`ATTITUDE_SERVICE`], [`STATS_SERVICE`],
//!   [`EVENT_SERVICE`], [`ALARM_SERVICE`]) all carry
//!   [`LAYOUT_VERSION`]: any layout change bumps
//!   the version, so an old subscriber finds no service instead of
//!   misreading bytes.
//!
//! # Waking subscribers
//!
//! Subscribers do not poll. After each `send` the daemon notifies the event
//! service [`EVENT_SERVICE`] with [`PublishEvent::Attitude`] or
//! [`PublishEvent::Stats`] as the event id; a subscriber attaches a listener
//! of that service to a `WaitSet` and drains its subscribers when woken.
//!
//! # Writing a sample in place
//!
//! [`FaceAttitude`] is 64 KiB. Writing it through `loan()` + `Default` would
//! build it on the stack and copy it; instead loan uninitialised memory and
//! zero it where it lies:
//!
//! ```
//! use core::mem::MaybeUninit;
//! use shieldpose_shm_types::{FaceAttitude, SupportAttitude};
//!
//! // Stands in for `publisher.loan_uninit()?.payload_mut()`.
//! let mut slot = Box::new(MaybeUninit::<FaceAttitude>::uninit());
//! let face = FaceAttitude::init_in_place(&mut slot);
//! face.cycle = 7;
//! face.supports[0] = SupportAttitude::unsolved(1);
//! face.supports_in_use = 1;
//! assert_eq!(face.in_use().len(), 1);
//! // Then: `unsafe { sample.assume_init() }.send()?` (the slot is initialised).
//! ```
//!
//! A publisher that writes every in-use entry each cycle (the daemon) uses
//! [`FaceAttitude::write_in_place`] instead: it writes each byte once (header,
//! entries, zeroed tail) rather than zeroing 64 KiB and then overwriting most of it.
#![deny(missing_docs)]

use core::mem::MaybeUninit;

use iceoryx2::prelude::ZeroCopySend;

/// Version of the payload layouts in this crate.
///
/// It is part of every service name and of every payload's `type_name`, and
/// [`FaceAttitude::layout_version`] / [`DaemonStats::layout_version`] repeat it
/// so that a recorded sample says which layout it was written with. Bump it
/// (and the `v1` in the names below; a test checks they agree) whenever a
/// field is added, removed, reordered, resized or changes meaning.
pub const LAYOUT_VERSION: u32 = 1;

/// Expands to `"shieldpose/v1/<name>"`; the `v1` must equal [`LAYOUT_VERSION`]
/// (checked by `service_names_carry_the_layout_version`).
macro_rules! service_name {
    ($name:literal) => {
        concat!("shieldpose/v1/", $name)
    };
}

/// The three service names of one daemon instance: the constants below for the default
/// instance (`None`), `shieldpose/v1/<instance>/...` for a named one (two CAN buses on one PC,
/// or parallel tests).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    /// Publish-subscribe service of [`FaceAttitude`].
    pub attitude: String,
    /// Publish-subscribe service of [`DaemonStats`].
    pub stats: String,
    /// Event service ([`PublishEvent`]).
    pub event: String,
    /// Publish-subscribe service of [`AlarmRecord`] (published by `shieldpose alarm`, which
    /// notifies [`PublishEvent::Alarm`] on [`Self::event`]).
    pub alarm: String,
    /// Publish-subscribe service of [`TargetCommand`] (published by `shieldpose target`, read by
    /// `shieldpose control`).
    pub target: String,
    /// Publish-subscribe service of [`ValveCommands`] (published by `shieldpose control`, which
    /// notifies [`PublishEvent::Valve`] on [`Self::event`]).
    pub valve: String,
}

impl ServiceNames {
    /// Names for `instance` (`None` or empty: the default [`ATTITUDE_SERVICE`] etc.).
    pub fn for_instance(instance: Option<&str>) -> Self {
        match instance.filter(|i| !i.is_empty()) {
            None => ServiceNames {
                attitude: ATTITUDE_SERVICE.into(),
                stats: STATS_SERVICE.into(),
                event: EVENT_SERVICE.into(),
                alarm: ALARM_SERVICE.into(),
                target: TARGET_SERVICE.into(),
                valve: VALVE_SERVICE.into(),
            },
            Some(i) => ServiceNames {
                attitude: format!("shieldpose/v{LAYOUT_VERSION}/{i}/attitude"),
                stats: format!("shieldpose/v{LAYOUT_VERSION}/{i}/stats"),
                event: format!("shieldpose/v{LAYOUT_VERSION}/{i}/event"),
                alarm: format!("shieldpose/v{LAYOUT_VERSION}/{i}/alarm"),
                target: format!("shieldpose/v{LAYOUT_VERSION}/{i}/target"),
                valve: format!("shieldpose/v{LAYOUT_VERSION}/{i}/valve"),
            },
        }
    }
}

/// iceoryx2 publish-subscribe service carrying one [`FaceAttitude`] per cycle.
pub const ATTITUDE_SERVICE: &str = service_name!("attitude");

/// iceoryx2 publish-subscribe service carrying one [`DaemonStats`] a second.
pub const STATS_SERVICE: &str = service_name!("stats");

/// iceoryx2 event service the daemon notifies after each publish, so that
/// subscribers can sleep in a `WaitSet` instead of polling. The event id is a
/// [`PublishEvent`] code.
pub const EVENT_SERVICE: &str = service_name!("event");

/// iceoryx2 publish-subscribe service carrying [`AlarmRecord`]s: one per raise or clear, published
/// by `shieldpose alarm` (not by the daemon), which then notifies [`PublishEvent::Alarm`] on
/// [`EVENT_SERVICE`].
pub const ALARM_SERVICE: &str = service_name!("alarm");

/// iceoryx2 publish-subscribe service carrying [`TargetCommand`]s: run-time targets for
/// `shieldpose control` (published by `shieldpose target` or a face planner).
pub const TARGET_SERVICE: &str = service_name!("target");

/// An iceoryx2 call that failed: what was being done, and iceoryx2's error as text (each call
/// has its own error type; the text is what an operator needs). It ends the loop that meets it,
/// so building it may allocate. The daemon's, the control loop's and the subscribers' errors
/// wrap it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcError {
    /// What was being done ("loaning an attitude sample").
    pub what: String,
    /// iceoryx2's error (its `Debug` text).
    pub detail: String,
}

impl core::fmt::Display for IpcError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "iceoryx2: {}: {}", self.what, self.detail)
    }
}

impl std::error::Error for IpcError {}

/// Maps an iceoryx2 error to an [`IpcError`] saying what was being done:
/// `sample.send().map_err(ipc("sending the attitude sample"))?`.
pub fn ipc<E: core::fmt::Debug>(what: &str) -> impl FnOnce(E) -> IpcError + '_ {
    move |e| IpcError { what: what.to_string(), detail: format!("{e:?}") }
}

/// Opens (or creates) the target service `name` ([`ServiceNames::target`]) with the one set of
/// parameters every party uses: `shieldpose control` subscribes, `shieldpose target` and the
/// surface bridge publish, and whichever starts first creates it. iceoryx2 refuses to open a
/// service with attributes other than its creator's, so they are defined here only: a subscriber
/// buffer of up to 256 records and up to 16 publishers.
///
/// # Errors
/// iceoryx2's error (e.g. a service of that name with another payload type).
pub fn open_target_service(
    node: &iceoryx2::node::Node<iceoryx2::service::ipc::Service>,
    name: &iceoryx2::service::service_name::ServiceName,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<iceoryx2::service::ipc::Service, TargetCommand, ()>,
    iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError,
> {
    node.service_builder(name)
        .publish_subscribe::<TargetCommand>()
        .subscriber_max_buffer_size(256)
        .max_publishers(16)
        .open_or_create()
}

/// iceoryx2 publish-subscribe service carrying one [`ValveCommands`] per control cycle, published
/// by `shieldpose control`, which then notifies [`PublishEvent::Valve`] on [`EVENT_SERVICE`].
pub const VALVE_SERVICE: &str = service_name!("valve");

/// Capacity of [`FaceAttitude::supports`]: one slot per possible support id
/// (support controllers are CAN nodes 1..=255, so 256 slots always suffice).
pub const MAX_SUPPORTS: usize = 256;

/// Number of slots in [`DaemonStats::decode_errors_total`]. Larger than the
/// number of [`DecodeErrorCode`]s so that a new error kind can be added
/// without a layout change; unused slots stay zero.
pub const DECODE_ERROR_SLOTS: usize = 8;

/// Value of [`DaemonStats::last_unknown_id`] when no unknown id was seen.
/// It cannot be a real id: a Linux `canid_t` never has all flag bits set.
pub const NO_CAN_ID: u32 = u32::MAX;

/// What an event on [`EVENT_SERVICE`] announces. Crosses as the iceoryx2
/// event id (`EventId::new(event.event_id())`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum PublishEvent {
    /// A new [`FaceAttitude`] sample was sent on [`ATTITUDE_SERVICE`].
    Attitude = 1,
    /// A new [`DaemonStats`] sample was sent on [`STATS_SERVICE`].
    Stats = 2,
    /// A new [`AlarmRecord`] was sent on [`ALARM_SERVICE`] (by `shieldpose alarm`).
    Alarm = 3,
    /// A new [`ValveCommands`] sample was sent on [`VALVE_SERVICE`] (by `shieldpose control`).
    Valve = 4,
}

impl PublishEvent {
    /// The iceoryx2 event id value for this event.
    pub const fn event_id(self) -> usize {
        self as usize
    }

    /// The event for an iceoryx2 event id value, `None` for ids this layout
    /// version does not define (ignore them: a newer daemon may send more).
    pub const fn from_event_id(id: usize) -> Option<Self> {
        match id {
            1 => Some(Self::Attitude),
            2 => Some(Self::Stats),
            3 => Some(Self::Alarm),
            4 => Some(Self::Valve),
            _ => None,
        }
    }
}

/// Status bits of one support in one cycle ([`SupportAttitude::status`]).
///
/// A `u32` in a `#[repr(C)]` wrapper, so it crosses shared memory unchanged.
/// An empty set means every input was fresh and in range and the solver
/// converged. Bits not defined here are reserved and stay zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, ZeroCopySend)]
#[type_name("shieldpose::v1::SupportStatus")]
#[repr(C)]
pub struct SupportStatus {
    /// The raw bit set.
    pub bits: u32,
}

impl SupportStatus {
    /// No flag set: fresh inputs, converged solution.
    pub const EMPTY: Self = Self::from_bits(0);
    /// A column length input is older than the configured `stale_ms`; the
    /// geometry was solved from the last good values.
    pub const STALE: Self = Self::from_bits(1 << 0);
    /// A column length input has never been received since start-up (or the
    /// sensor dropped out entirely); geometric fields are NaN.
    pub const MISSING: Self = Self::from_bits(1 << 1);
    /// A column length lies outside its configured stroke (shorter than
    /// closed or longer than fully extended); the solution is an
    /// extrapolation outside the support's workspace.
    pub const OUT_OF_STROKE: Self = Self::from_bits(1 << 2);
    /// The lemniscate linkage cannot close for these column lengths (no
    /// geometric solution exists); geometric fields are NaN.
    pub const CANNOT_CLOSE: Self = Self::from_bits(1 << 3);
    /// The linkage is at or near a toggle (singular) position: the Jacobian
    /// is near-singular and small length errors give large angle errors.
    pub const TOGGLE: Self = Self::from_bits(1 << 4);
    /// The solver stopped at its iteration limit without meeting its
    /// tolerance; fields hold the last iterate.
    pub const NOT_CONVERGED: Self = Self::from_bits(1 << 5);
    /// The left-right column length difference (front or rear) exceeds the
    /// configured threshold: the canopy is twisted or a sensor is wrong.
    pub const LR_MISMATCH: Self = Self::from_bits(1 << 6);
    /// A column pressure lies outside the configured plausible range.
    pub const PRESSURE_RANGE: Self = Self::from_bits(1 << 7);
    /// The roof load is below the roof-contact threshold (the daemon's
    /// `checks.roof_contact_min_kn`, default 100 kN): the canopy is not set
    /// against the roof, or so lightly that the load's position would be the
    /// pressure readings' error, so the roof-load position is NaN.
    pub const NO_ROOF_LOAD: Self = Self::from_bits(1 << 8);
    /// A frame for this support was rejected since its last good value
    /// (out-of-range value, wrong length, ...); the rejected value was not used.
    pub const DECODE_ERROR: Self = Self::from_bits(1 << 9);
    /// A pressure input is older than `stale_ms`; forces use the last good values.
    pub const PRESSURE_STALE: Self = Self::from_bits(1 << 10);
    /// A pressure input has never been received; pressures and forces are NaN.
    pub const PRESSURE_MISSING: Self = Self::from_bits(1 << 11);
    /// Inputs did not change since the previous cycle, so the previous
    /// solution was carried over without solving (informational, not a fault).
    pub const HELD: Self = Self::from_bits(1 << 12);
    /// The pose closes within the stroke but its canopy pitch exceeds the
    /// support's mechanical limit (`solver.max_pitch_deg` of the geometry):
    /// a sensor is wrong or the model does not describe this support.
    pub const PITCH_LIMIT: Self = Self::from_bits(1 << 13);

    /// Flags after which the geometric fields must not be used as a
    /// measurement (they are NaN or meaningless).
    pub const GEOMETRY_INVALID: Self = Self::from_bits(Self::MISSING.bits | Self::CANNOT_CLOSE.bits);

    /// Every defined flag with its name, in bit order (for logs and displays).
    pub const ALL: [(Self, &'static str); 14] = [
        (Self::STALE, "STALE"),
        (Self::MISSING, "MISSING"),
        (Self::OUT_OF_STROKE, "OUT_OF_STROKE"),
        (Self::CANNOT_CLOSE, "CANNOT_CLOSE"),
        (Self::TOGGLE, "TOGGLE"),
        (Self::NOT_CONVERGED, "NOT_CONVERGED"),
        (Self::LR_MISMATCH, "LR_MISMATCH"),
        (Self::PRESSURE_RANGE, "PRESSURE_RANGE"),
        (Self::NO_ROOF_LOAD, "NO_ROOF_LOAD"),
        (Self::DECODE_ERROR, "DECODE_ERROR"),
        (Self::PRESSURE_STALE, "PRESSURE_STALE"),
        (Self::PRESSURE_MISSING, "PRESSURE_MISSING"),
        (Self::HELD, "HELD"),
        (Self::PITCH_LIMIT, "PITCH_LIMIT"),
    ];

    /// Wraps a raw bit set (unknown bits are kept, not dropped, so a newer
    /// daemon's flags survive a round trip through an older tool).
    pub const fn from_bits(bits: u32) -> Self {
        Self { bits }
    }

    /// `true` when no bit is set.
    pub const fn is_empty(self) -> bool {
        self.bits == 0
    }

    /// `true` when every bit of `other` is set in `self`.
    pub const fn contains(self, other: Self) -> bool {
        self.bits & other.bits == other.bits
    }

    /// `true` when any bit of `other` is set in `self`.
    pub const fn intersects(self, other: Self) -> bool {
        self.bits & other.bits != 0
    }

    /// The union of both sets.
    #[must_use]
    pub const fn union(self, other: Self) -> Self {
        Self::from_bits(self.bits | other.bits)
    }

    /// Sets the bits of `other`.
    pub fn insert(&mut self, other: Self) {
        self.bits |= other.bits;
    }

    /// Clears the bits of `other`.
    pub fn remove(&mut self, other: Self) {
        self.bits &= !other.bits;
    }

    /// Names of the defined flags that are set, in bit order.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::ALL.into_iter().filter(move |(flag, _)| self.contains(*flag)).map(|(_, name)| name)
    }
}

impl core::ops::BitOr for SupportStatus {
    type Output = Self;

    fn bitor(self, rhs: Self) -> Self {
        self.union(rhs)
    }
}

impl core::ops::BitOrAssign for SupportStatus {
    fn bitor_assign(&mut self, rhs: Self) {
        self.insert(rhs);
    }
}

/// How the attitude solver ended for one support, as an integer code
/// ([`SupportAttitude::solver_outcome`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum SolverOutcome {
    /// The solver did not run this cycle (inputs missing, or not yet solved).
    NotRun = 0,
    /// Converged within tolerance.
    Converged = 1,
    /// Stopped at the iteration limit; the result is the last iterate.
    IterationLimit = 2,
    /// Converged, but the Jacobian is near-singular (linkage near toggle).
    NearSingular = 3,
    /// No solution exists for these lengths (the linkage cannot close).
    NoSolution = 4,
}

impl SolverOutcome {
    /// The code stored in shared memory.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The outcome for a stored code, `None` for codes this version does not
    /// know (treat as a failure).
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::NotRun),
            1 => Some(Self::Converged),
            2 => Some(Self::IterationLimit),
            3 => Some(Self::NearSingular),
            4 => Some(Self::NoSolution),
            _ => None,
        }
    }
}

/// Attitude of one hydraulic roof support in one cycle.
///
/// Lengths in millimetres, angles in degrees, pressures in megapascals,
/// forces in kilonewtons, times in nanoseconds (the unit is each field's
/// suffix). Every quantity is an `f64`: the solver works in `f64`, so a
/// subscriber sees bit for bit what `shieldpose solve` prints for the same
/// inputs (integration tests compare for equality, not within a tolerance),
/// and the 256-byte row (64 KiB for a full face) costs nothing measurable in
/// a zero-copy transport. Fields that cannot be computed this cycle are NaN
/// and the reason is in [`Self::status`].
///
/// Angle conventions follow the kinematics crate (REFERENCE.md): side view,
/// +x pointing away from the coal face, angles counter-clockwise from +x; the
/// face side is "front"; left/right are as seen standing in the travelling
/// road facing the face.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("shieldpose::v1::SupportAttitude")]
#[repr(C)]
pub struct SupportAttitude {
    /// Support id (its controller's CAN node number, 1..=255); 0 marks an
    /// unused slot.
    pub support_id: u16,
    /// [`SolverOutcome`] code of this cycle's solve.
    pub solver_outcome: u8,
    /// Reserved, zero. Keeps the layout free of implicit padding.
    pub reserved0: u8,
    /// Status flags ([`SupportStatus`]).
    pub status: SupportStatus,
    /// Solver iterations used this cycle (0 when held or not run).
    pub solver_iterations: u32,
    /// Reserved, zero. Keeps the layout free of implicit padding.
    pub reserved1: u32,
    /// Work time of this support's solve this cycle (ns): its input checks, forward kinematics,
    /// statics and derived values. The daemon solves supports in groups (several supports' forward
    /// solves at once, one per SIMD lane) and times each group: a support reports an equal share of
    /// its group's time. 0 when the support was held, or not solved (a column length missing).
    pub solve_time_ns: u64,
    /// Receive timestamp (unix ns) of the newest frame used for this support.
    pub newest_input_ns: u64,
    /// Front column group length: mean of front-left and front-right.
    pub front_column_mm: f64,
    /// Rear column group length: mean of rear-left and rear-right.
    pub rear_column_mm: f64,
    /// Front-left column length as measured.
    pub column_fl_mm: f64,
    /// Front-right column length as measured.
    pub column_fr_mm: f64,
    /// Rear-left column length as measured.
    pub column_rl_mm: f64,
    /// Rear-right column length as measured.
    pub column_rr_mm: f64,
    /// Support height: the canopy tip above the floor (the paper's h, Eq. (4)).
    pub height_mm: f64,
    /// Canopy pitch = pi - theta6, positive head-up (canopy tip, face end,
    /// higher than its heel).
    pub pitch_deg: f64,
    /// Shield angle theta4 (direction C->E), degrees from +x (away from the
    /// face), counter-clockwise, as in the kinematics crate.
    pub shield_angle_deg: f64,
    /// Front link angle theta2 (B->D), same convention.
    pub front_link_angle_deg: f64,
    /// Rear link angle theta1 (A->C), same convention.
    pub rear_link_angle_deg: f64,
    /// Front column angle theta8 (I->G), same convention (90 = vertical).
    pub front_column_inclination_deg: f64,
    /// Rear column angle theta7 (H->F), same convention.
    pub rear_column_inclination_deg: f64,
    /// Front left-right difference, front-left minus front-right.
    pub front_lr_difference_mm: f64,
    /// Rear left-right difference, rear-left minus rear-right.
    pub rear_lr_difference_mm: f64,
    /// Canopy roll implied by the left-right differences and the configured
    /// column spacing, positive when the left side is higher.
    pub canopy_roll_deg: f64,
    /// Front group pressure: mean of front-left and front-right.
    pub front_pressure_mpa: f64,
    /// Rear group pressure: mean of rear-left and rear-right.
    pub rear_pressure_mpa: f64,
    /// Front-left column pressure as measured.
    pub pressure_fl_mpa: f64,
    /// Front-right column pressure as measured.
    pub pressure_fr_mpa: f64,
    /// Rear-left column pressure as measured.
    pub pressure_rl_mpa: f64,
    /// Rear-right column pressure as measured.
    pub pressure_rr_mpa: f64,
    /// Axial force of the front column pair (pressure times piston area,
    /// both columns).
    pub front_force_kn: f64,
    /// Axial force of the rear column pair.
    pub rear_force_kn: f64,
    /// Magnitude of the roof-load resultant on the canopy (statics).
    pub roof_load_kn: f64,
    /// Position of the roof-load resultant along the canopy, measured from
    /// the canopy tip towards the rear.
    pub roof_load_from_tip_mm: f64,
    /// One-sigma uncertainty of [`Self::height_mm`] propagated from the
    /// column length uncertainty.
    pub sigma_height_mm: f64,
    /// One-sigma uncertainty of [`Self::pitch_deg`].
    pub sigma_pitch_deg: f64,
}

impl SupportAttitude {
    /// An unused slot: every field zero (all-zero bits are this value, which
    /// is what [`FaceAttitude::init_in_place`] relies on).
    pub const ZEROED: Self = Self {
        support_id: 0,
        solver_outcome: SolverOutcome::NotRun as u8,
        reserved0: 0,
        status: SupportStatus::EMPTY,
        solver_iterations: 0,
        reserved1: 0,
        solve_time_ns: 0,
        newest_input_ns: 0,
        front_column_mm: 0.0,
        rear_column_mm: 0.0,
        column_fl_mm: 0.0,
        column_fr_mm: 0.0,
        column_rl_mm: 0.0,
        column_rr_mm: 0.0,
        height_mm: 0.0,
        pitch_deg: 0.0,
        shield_angle_deg: 0.0,
        front_link_angle_deg: 0.0,
        rear_link_angle_deg: 0.0,
        front_column_inclination_deg: 0.0,
        rear_column_inclination_deg: 0.0,
        front_lr_difference_mm: 0.0,
        rear_lr_difference_mm: 0.0,
        canopy_roll_deg: 0.0,
        front_pressure_mpa: 0.0,
        rear_pressure_mpa: 0.0,
        pressure_fl_mpa: 0.0,
        pressure_fr_mpa: 0.0,
        pressure_rl_mpa: 0.0,
        pressure_rr_mpa: 0.0,
        front_force_kn: 0.0,
        rear_force_kn: 0.0,
        roof_load_kn: 0.0,
        roof_load_from_tip_mm: 0.0,
        sigma_height_mm: 0.0,
        sigma_pitch_deg: 0.0,
    };

    /// A support that has no usable inputs yet: status [`SupportStatus::MISSING`]
    /// and [`SupportStatus::PRESSURE_MISSING`], solver not run, every
    /// quantity NaN.
    pub const fn unsolved(support_id: u16) -> Self {
        let nan = f64::NAN;
        Self {
            support_id,
            solver_outcome: SolverOutcome::NotRun as u8,
            reserved0: 0,
            status: SupportStatus::MISSING.union(SupportStatus::PRESSURE_MISSING),
            solver_iterations: 0,
            reserved1: 0,
            solve_time_ns: 0,
            newest_input_ns: 0,
            front_column_mm: nan,
            rear_column_mm: nan,
            column_fl_mm: nan,
            column_fr_mm: nan,
            column_rl_mm: nan,
            column_rr_mm: nan,
            height_mm: nan,
            pitch_deg: nan,
            shield_angle_deg: nan,
            front_link_angle_deg: nan,
            rear_link_angle_deg: nan,
            front_column_inclination_deg: nan,
            rear_column_inclination_deg: nan,
            front_lr_difference_mm: nan,
            rear_lr_difference_mm: nan,
            canopy_roll_deg: nan,
            front_pressure_mpa: nan,
            rear_pressure_mpa: nan,
            pressure_fl_mpa: nan,
            pressure_fr_mpa: nan,
            pressure_rl_mpa: nan,
            pressure_rr_mpa: nan,
            front_force_kn: nan,
            rear_force_kn: nan,
            roof_load_kn: nan,
            roof_load_from_tip_mm: nan,
            sigma_height_mm: nan,
            sigma_pitch_deg: nan,
        }
    }

    /// The decoded solver outcome; `None` for an unknown code.
    pub const fn outcome(&self) -> Option<SolverOutcome> {
        SolverOutcome::from_code(self.solver_outcome)
    }

    /// `true` when the geometric fields hold a measurement (no flag of
    /// [`SupportStatus::GEOMETRY_INVALID`] is set).
    pub const fn has_geometry(&self) -> bool {
        !self.status.intersects(SupportStatus::GEOMETRY_INVALID)
    }
}

impl Default for SupportAttitude {
    fn default() -> Self {
        Self::ZEROED
    }
}

/// The whole face in one cycle: published once per daemon cycle on
/// [`ATTITUDE_SERVICE`].
///
/// The first [`Self::supports_in_use`] entries of [`Self::supports`] are
/// valid, in ascending support id order; the rest are [`SupportAttitude::ZEROED`].
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("shieldpose::v1::FaceAttitude")]
#[repr(C)]
pub struct FaceAttitude {
    /// Cycle number, counting from 0 at daemon start.
    pub cycle: u64,
    /// `CLOCK_MONOTONIC` at publish time, counted from the daemon's start (for intervals on this
    /// host; not comparable between daemon runs or with another process's clock).
    pub monotonic_ns: u64,
    /// `CLOCK_REALTIME` at publish time, nanoseconds since the unix epoch.
    pub wall_clock_ns: u64,
    /// Receive timestamp (unix ns, the sources' clock) of the newest frame
    /// consumed this cycle; `wall_clock_ns - newest_frame_ns` is the
    /// input-to-publish latency of that frame.
    pub newest_frame_ns: u64,
    /// Number of valid entries at the start of [`Self::supports`].
    pub supports_in_use: u32,
    /// [`LAYOUT_VERSION`] of the daemon that wrote the sample.
    pub layout_version: u32,
    /// Per-support attitudes.
    pub supports: [SupportAttitude; MAX_SUPPORTS],
}

impl FaceAttitude {
    /// An empty face: no support in use, every slot zeroed. Equal to the
    /// all-zero bit pattern except [`Self::layout_version`].
    pub const ZEROED: Self = Self {
        cycle: 0,
        monotonic_ns: 0,
        wall_clock_ns: 0,
        newest_frame_ns: 0,
        supports_in_use: 0,
        layout_version: LAYOUT_VERSION,
        supports: [SupportAttitude::ZEROED; MAX_SUPPORTS],
    };

    /// Initialises `slot` (typically `publisher.loan_uninit()?.payload_mut()`)
    /// to [`Self::ZEROED`] without building the 64 KiB value on the stack,
    /// and returns it ready to fill in.
    pub fn init_in_place(slot: &mut MaybeUninit<Self>) -> &mut Self {
        // SAFETY: every field of `FaceAttitude` (integers, `f64`, arrays of
        // them, the `u32` wrapper `SupportStatus`) is valid for the all-zero
        // bit pattern, and `write_bytes` covers the whole value, so the slot is
        // fully initialised before `assume_init_mut`.
        let face = unsafe {
            slot.as_mut_ptr().write_bytes(0, 1);
            slot.assume_init_mut()
        };
        face.layout_version = LAYOUT_VERSION;
        face
    }

    /// Writes a whole face into `slot` (typically `publisher.loan_uninit()?.payload_mut()`) in one
    /// pass, without first zeroing its 64 KiB as [`Self::init_in_place`] does: the header is set
    /// to [`Self::ZEROED`]'s except `supports_in_use = in_use` (clamped to [`MAX_SUPPORTS`]),
    /// `fill(k, entry)` initialises each entry `k < in_use` and returns it (the value written
    /// through [`MaybeUninit::write`]), and the entries from `in_use` on are zeroed
    /// ([`SupportAttitude::ZEROED`]).
    ///
    /// Why: a loaned sample is memory of an earlier sample, so every byte must be written each
    /// time (no stale data from an older cycle, the unused tail defined), but a byte need not be
    /// written twice; for a full face the zeroing before the fill was a 64 KiB `memset` per cycle.
    ///
    /// # Panics
    /// If `fill` returns a reference to anything but the entry it was given (the entry would
    /// otherwise be left uninitialised).
    pub fn write_in_place<F>(slot: &mut MaybeUninit<Self>, in_use: usize, mut fill: F) -> &mut Self
    where
        F: for<'e> FnMut(usize, &'e mut MaybeUninit<SupportAttitude>) -> &'e mut SupportAttitude,
    {
        let in_use = in_use.min(MAX_SUPPORTS);
        let face = slot.as_mut_ptr();
        // SAFETY: `face` points to writable memory for a whole `FaceAttitude`. The header fields
        // are written one by one (all of its bytes: the layout has no padding, pinned by the
        // layout tests); `supports` is an array of `SupportAttitude`, which has the layout of
        // `MaybeUninit<SupportAttitude>`, so each entry below `in_use` is handed to `fill` as
        // one, and the check that `fill` returned that very entry proves it initialised (a
        // `&mut SupportAttitude` is only valid over an initialised value); the rest are zeroed,
        // a valid bit pattern (see `SupportAttitude::ZEROED`). So every byte of the value is
        // initialised before `assume_init_mut`.
        unsafe {
            (&raw mut (*face).cycle).write(0);
            (&raw mut (*face).monotonic_ns).write(0);
            (&raw mut (*face).wall_clock_ns).write(0);
            (&raw mut (*face).newest_frame_ns).write(0);
            (&raw mut (*face).supports_in_use).write(in_use as u32);
            (&raw mut (*face).layout_version).write(LAYOUT_VERSION);
            let first = (&raw mut (*face).supports).cast::<MaybeUninit<SupportAttitude>>();
            for k in 0..in_use {
                let entry = &mut *first.add(k);
                let expected = entry.as_ptr();
                let written: *const SupportAttitude = fill(k, entry);
                assert!(core::ptr::eq(written, expected), "fill must return the entry it was given");
            }
            first.add(in_use).write_bytes(0, MAX_SUPPORTS - in_use);
            slot.assume_init_mut()
        }
    }

    /// The valid part of [`Self::supports`] (clamped to [`MAX_SUPPORTS`] so
    /// a corrupt count cannot index out of bounds).
    pub fn in_use(&self) -> &[SupportAttitude] {
        let count = (self.supports_in_use as usize).min(MAX_SUPPORTS);
        &self.supports[..count]
    }

    /// The entry of `support_id`, if it is in use (binary search; the valid
    /// entries are sorted by id).
    pub fn support(&self, support_id: u16) -> Option<&SupportAttitude> {
        let in_use = self.in_use();
        in_use.binary_search_by_key(&support_id, |entry| entry.support_id).ok().map(|index| &in_use[index])
    }
}

impl Default for FaceAttitude {
    fn default() -> Self {
        Self::ZEROED
    }
}

/// What an [`AlarmRecord`] is about: one code per rule of `shieldpose alarm`. Crosses as
/// [`AlarmRecord::rule`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u16)]
pub enum AlarmRule {
    /// Support height below the low limit.
    HeightLow = 1,
    /// Support height above the high limit.
    HeightHigh = 2,
    /// Canopy pitch beyond the head-up limit (positive pitch).
    PitchHeadUp = 3,
    /// Canopy pitch beyond the low-head limit (negative pitch).
    PitchLowHead = 4,
    /// Left-right column length difference (front or rear) too large: a twisted canopy.
    Twist = 5,
    /// A column group pressure below the setting pressure: the support is not set.
    NotSet = 6,
    /// A column group pressure above the rated pressure: the support is yielding.
    Yield = 7,
    /// Roof-load resultant too close to the canopy tip.
    TipLoading = 8,
    /// Roof-load resultant behind the rear column.
    HeelLoading = 9,
    /// A sensor of the support is stale or missing.
    StaleSensor = 10,
    /// The attitude solver failed (cannot close, not converged, toggle, pitch limit).
    SolverFailure = 11,
    /// The daemon missed cycle deadlines (from [`DaemonStats`]).
    DeadlineMiss = 12,
    /// No attitude sample for too long, or the daemon's notifier died.
    DaemonGone = 13,
}

impl AlarmRule {
    /// Every rule, in code order.
    pub const ALL: [Self; 13] = [
        Self::HeightLow,
        Self::HeightHigh,
        Self::PitchHeadUp,
        Self::PitchLowHead,
        Self::Twist,
        Self::NotSet,
        Self::Yield,
        Self::TipLoading,
        Self::HeelLoading,
        Self::StaleSensor,
        Self::SolverFailure,
        Self::DeadlineMiss,
        Self::DaemonGone,
    ];

    /// The code stored in shared memory.
    pub const fn code(self) -> u16 {
        self as u16
    }

    /// The rule for a stored code, `None` for codes this version does not know.
    pub const fn from_code(code: u16) -> Option<Self> {
        if code >= 1 && code as usize <= Self::ALL.len() { Some(Self::ALL[code as usize - 1]) } else { None }
    }

    /// A short stable name (log fields, CSV, TOML section names).
    pub const fn name(self) -> &'static str {
        match self {
            Self::HeightLow => "height_low",
            Self::HeightHigh => "height_high",
            Self::PitchHeadUp => "pitch_head_up",
            Self::PitchLowHead => "pitch_low_head",
            Self::Twist => "twist",
            Self::NotSet => "not_set",
            Self::Yield => "yield",
            Self::TipLoading => "tip_loading",
            Self::HeelLoading => "heel_loading",
            Self::StaleSensor => "stale_sensor",
            Self::SolverFailure => "solver_failure",
            Self::DeadlineMiss => "deadline_miss",
            Self::DaemonGone => "daemon_gone",
        }
    }
}

/// Whether an [`AlarmRecord`] raises or clears its alarm ([`AlarmRecord::transition`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum AlarmTransition {
    /// The condition held for the rule's raise time: the alarm is now active.
    Raise = 1,
    /// The clear condition held for the rule's clear time: the alarm is no longer active.
    Clear = 2,
}

impl AlarmTransition {
    /// The code stored in shared memory.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The transition for a stored code, `None` for unknown codes.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            1 => Some(Self::Raise),
            2 => Some(Self::Clear),
            _ => None,
        }
    }
}

/// Value of [`AlarmRecord::cycle`] for an alarm not tied to an attitude sample (daemon gone
/// detected by a timeout, deadline misses from [`DaemonStats`]).
pub const NO_CYCLE: u64 = u64::MAX;

/// One alarm raise or clear, published by `shieldpose alarm` on [`ALARM_SERVICE`].
///
/// An alarm is identified by ([`Self::rule`], [`Self::support_id`]); a face-wide alarm
/// (deadline misses, daemon gone) has support id 0. Units of [`Self::value`] and
/// [`Self::limit`] are the rule's (mm, deg, MPa, ms, count).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("shieldpose::v1::AlarmRecord")]
#[repr(C)]
pub struct AlarmRecord {
    /// Record number since the alarm tool started, counting from 0.
    pub sequence: u64,
    /// `CLOCK_REALTIME` of the transition, nanoseconds since the unix epoch.
    pub wall_clock_ns: u64,
    /// Attitude cycle whose evaluation made the transition, or [`NO_CYCLE`].
    pub cycle: u64,
    /// The measured value at the transition (NaN when there is none, e.g. daemon gone).
    pub value: f64,
    /// The threshold it was compared with (raise limit on raise, clear limit on clear).
    pub limit: f64,
    /// [`AlarmRule`] code.
    pub rule: u16,
    /// Support id, 0 for a face-wide alarm.
    pub support_id: u16,
    /// [`AlarmTransition`] code.
    pub transition: u8,
    /// Reserved, zero. Keeps the layout free of implicit padding.
    pub reserved0: u8,
    /// Reserved, zero.
    pub reserved1: u16,
    /// Alarms active after this transition (all rules, all supports).
    pub active_alarms: u32,
    /// [`LAYOUT_VERSION`] of the tool that wrote the record.
    pub layout_version: u32,
}

impl AlarmRecord {
    /// The decoded rule; `None` for an unknown code.
    pub const fn rule(&self) -> Option<AlarmRule> {
        AlarmRule::from_code(self.rule)
    }

    /// The decoded transition; `None` for an unknown code.
    pub const fn transition(&self) -> Option<AlarmTransition> {
        AlarmTransition::from_code(self.transition)
    }
}

/// Who set a [`TargetCommand`] ([`TargetCommand::source`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum TargetSource {
    /// The control configuration file (reported in [`SupportValve`], never sent).
    Config = 1,
    /// An operator through `shieldpose target`.
    Operator = 2,
    /// An automatic face planner (roof following, horizon control).
    Planner = 3,
}

impl TargetSource {
    /// The code stored in shared memory.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The source for a stored code, `None` for codes this version does not know.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            1 => Some(Self::Config),
            2 => Some(Self::Operator),
            3 => Some(Self::Planner),
            _ => None,
        }
    }
}

/// A run-time target for one support, published on [`TARGET_SERVICE`].
///
/// `shieldpose control` takes, per support, the record with the highest [`Self::sequence`] it
/// has seen from each publisher (a repeated record changes nothing). A record with
/// [`Self::CLEAR`] in [`Self::flags`] removes the support's target: its valves hold.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("shieldpose::v1::TargetCommand")]
#[repr(C)]
pub struct TargetCommand {
    /// Record number of the publisher, counting from 0.
    pub sequence: u64,
    /// `CLOCK_REALTIME` when the target was set, nanoseconds since the unix epoch.
    pub wall_clock_ns: u64,
    /// Wanted support height (canopy tip above the floor, as [`SupportAttitude::height_mm`]).
    pub height_mm: f64,
    /// Wanted canopy pitch, positive head-up (as [`SupportAttitude::pitch_deg`]).
    pub pitch_deg: f64,
    /// Support id (1..=255).
    pub support_id: u16,
    /// [`TargetSource`] code.
    pub source: u8,
    /// Bit set: [`Self::CLEAR`].
    pub flags: u8,
    /// [`LAYOUT_VERSION`] of the writer.
    pub layout_version: u32,
}

impl TargetCommand {
    /// Flag: remove the support's target instead of setting one (height and pitch are ignored).
    pub const CLEAR: u8 = 1 << 0;

    /// The decoded source; `None` for an unknown code.
    pub const fn source(&self) -> Option<TargetSource> {
        TargetSource::from_code(self.source)
    }
}

/// Valve command codes of [`SupportValve::front`] / [`SupportValve::rear`], the same codes as
/// the valve CAN frame 0x480 + n.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum ValveCode {
    /// Valves closed.
    #[default]
    Hold = 0,
    /// Raise the column group.
    Raise = 1,
    /// Lower the column group.
    Lower = 2,
}

impl ValveCode {
    /// The code stored in shared memory and in the valve frame.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The command for a stored code, `None` for codes this version does not know.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::Hold),
            1 => Some(Self::Raise),
            2 => Some(Self::Lower),
            _ => None,
        }
    }
}

/// Why the control loop holds a support's valves ([`SupportValve::inhibit`]); a plain `u32` bit
/// set. Empty: the loop is free to move the columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, ZeroCopySend)]
#[type_name("shieldpose::v1::Inhibit")]
#[repr(C)]
pub struct Inhibit {
    /// The raw bit set.
    pub bits: u32,
}

impl Inhibit {
    /// Nothing inhibits.
    pub const EMPTY: Self = Self { bits: 0 };
    /// No target for this support.
    pub const NO_TARGET: Self = Self { bits: 1 << 0 };
    /// The target is outside the workspace or needs a length outside the stroke margins.
    pub const TARGET_UNREACHABLE: Self = Self { bits: 1 << 1 };
    /// The support's attitude carries a stale/missing/invalid-data flag.
    pub const DATA: Self = Self { bits: 1 << 2 };
    /// An alarm is active for this support or face-wide.
    pub const ALARM: Self = Self { bits: 1 << 3 };
    /// No attitude sample for the configured number of control cycles: the daemon is gone.
    pub const DAEMON_GONE: Self = Self { bits: 1 << 4 };
    /// Front group at its stroke limit in the direction it should move.
    pub const FRONT_STROKE: Self = Self { bits: 1 << 5 };
    /// Rear group at its stroke limit in the direction it should move.
    pub const REAR_STROKE: Self = Self { bits: 1 << 6 };
    /// A command ran for the maximum duration without reaching the target (a valve, pump or
    /// sensor fault): the group holds until a new target is set.
    pub const TIMEOUT: Self = Self { bits: 1 << 7 };
    /// The support is not in the daemon's face.
    pub const NOT_IN_FACE: Self = Self { bits: 1 << 8 };

    /// Every flag with its name, in bit order.
    pub const ALL: [(Self, &'static str); 9] = [
        (Self::NO_TARGET, "NO_TARGET"),
        (Self::TARGET_UNREACHABLE, "TARGET_UNREACHABLE"),
        (Self::DATA, "DATA"),
        (Self::ALARM, "ALARM"),
        (Self::DAEMON_GONE, "DAEMON_GONE"),
        (Self::FRONT_STROKE, "FRONT_STROKE"),
        (Self::REAR_STROKE, "REAR_STROKE"),
        (Self::TIMEOUT, "TIMEOUT"),
        (Self::NOT_IN_FACE, "NOT_IN_FACE"),
    ];

    /// `true` when no bit is set.
    pub const fn is_empty(self) -> bool {
        self.bits == 0
    }

    /// `true` when any bit of `other` is set.
    pub const fn intersects(self, other: Self) -> bool {
        self.bits & other.bits != 0
    }

    /// Sets the bits of `other`.
    pub fn insert(&mut self, other: Self) {
        self.bits |= other.bits;
    }

    /// Names of the defined flags that are set, in bit order.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::ALL.into_iter().filter(move |(flag, _)| self.bits & flag.bits == flag.bits).map(|(_, name)| name)
    }
}

/// The control loop's output for one support in one control cycle.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("shieldpose::v1::SupportValve")]
#[repr(C)]
pub struct SupportValve {
    /// Support id; 0 marks an unused slot.
    pub support_id: u16,
    /// Front group [`ValveCode`].
    pub front: u8,
    /// Rear group [`ValveCode`].
    pub rear: u8,
    /// Why the valves hold ([`Inhibit`]).
    pub inhibit: Inhibit,
    /// Target height (NaN without a target).
    pub target_height_mm: f64,
    /// Target pitch (NaN without a target).
    pub target_pitch_deg: f64,
    /// Set length of the front group: the target's inverse-kinematics length plus the
    /// compression compensation (NaN without a target).
    pub set_front_mm: f64,
    /// Set length of the rear group.
    pub set_rear_mm: f64,
    /// Front group length error, set minus fed-back length (mm; NaN without data).
    pub error_front_mm: f64,
    /// Rear group length error.
    pub error_rear_mm: f64,
}

impl SupportValve {
    /// An unused slot (all zero).
    pub const ZEROED: Self = Self {
        support_id: 0,
        front: 0,
        rear: 0,
        inhibit: Inhibit::EMPTY,
        target_height_mm: 0.0,
        target_pitch_deg: 0.0,
        set_front_mm: 0.0,
        set_rear_mm: 0.0,
        error_front_mm: 0.0,
        error_rear_mm: 0.0,
    };
}

/// One control cycle's valve commands for the whole face, published on [`VALVE_SERVICE`].
///
/// The first [`Self::supports_in_use`] entries of [`Self::supports`] are valid, in ascending
/// support id order.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("shieldpose::v1::ValveCommands")]
#[repr(C)]
pub struct ValveCommands {
    /// Control cycle number, counting from 0.
    pub cycle: u64,
    /// `CLOCK_REALTIME` at publish time (unix ns).
    pub wall_clock_ns: u64,
    /// [`FaceAttitude::cycle`] of the attitude sample the commands were computed from
    /// ([`NO_CYCLE`] when there was none).
    pub attitude_cycle: u64,
    /// Number of valid entries at the start of [`Self::supports`].
    pub supports_in_use: u32,
    /// [`LAYOUT_VERSION`] of the writer.
    pub layout_version: u32,
    /// Per-support commands.
    pub supports: [SupportValve; MAX_SUPPORTS],
}

impl ValveCommands {
    /// No support in use.
    pub const ZEROED: Self = Self {
        cycle: 0,
        wall_clock_ns: 0,
        attitude_cycle: NO_CYCLE,
        supports_in_use: 0,
        layout_version: LAYOUT_VERSION,
        supports: [SupportValve::ZEROED; MAX_SUPPORTS],
    };

    /// The valid part of [`Self::supports`] (clamped to [`MAX_SUPPORTS`]).
    pub fn in_use(&self) -> &[SupportValve] {
        let count = (self.supports_in_use as usize).min(MAX_SUPPORTS);
        &self.supports[..count]
    }
}

/// Kinds of rejected CAN frame, as integer codes indexing
/// [`DaemonStats::decode_errors_total`].
///
/// Mirrors `shieldpose_adapters::DecodeErrorKind` code for code (a test in the
/// adapters crate checks it); this crate does not depend on adapters so that
/// subscribers need not build the CAN stack.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum DecodeErrorCode {
    /// The frame's id is not in the frame map.
    UnknownId = 0,
    /// The frame's data length differs from the length the map requires.
    WrongLength = 1,
    /// A signal's value lies outside its declared minimum..maximum (or is not
    /// a number); the value was discarded.
    OutOfRange = 2,
    /// A classic frame arrived for an id the map declares CAN FD, or the
    /// other way round.
    FdMismatch = 3,
    /// A CAN error frame (bus error report from the controller).
    ErrorFrame = 4,
    /// A remote transmission request frame, which carries no data.
    RemoteFrame = 5,
}

impl DecodeErrorCode {
    /// Every code, in code order.
    pub const ALL: [Self; 6] =
        [Self::UnknownId, Self::WrongLength, Self::OutOfRange, Self::FdMismatch, Self::ErrorFrame, Self::RemoteFrame];

    /// The integer code (index into [`DaemonStats::decode_errors_total`]).
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The kind for a code, `None` for unknown codes.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::UnknownId),
            1 => Some(Self::WrongLength),
            2 => Some(Self::OutOfRange),
            3 => Some(Self::FdMismatch),
            4 => Some(Self::ErrorFrame),
            5 => Some(Self::RemoteFrame),
            _ => None,
        }
    }

    /// A short stable name, e.g. for tables and log fields.
    pub const fn name(self) -> &'static str {
        match self {
            Self::UnknownId => "unknown_id",
            Self::WrongLength => "wrong_length",
            Self::OutOfRange => "out_of_range",
            Self::FdMismatch => "fd_mismatch",
            Self::ErrorFrame => "error_frame",
            Self::RemoteFrame => "remote_frame",
        }
    }
}

/// Percentiles of a duration over one statistics interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("shieldpose::v1::TimingSummary")]
#[repr(C)]
pub struct TimingSummary {
    /// Number of measurements in the interval (0: the other fields are 0).
    pub samples: u64,
    /// Median.
    pub p50_ns: u64,
    /// 99th percentile.
    pub p99_ns: u64,
    /// Maximum.
    pub max_ns: u64,
}

/// Daemon health, published once a second on [`STATS_SERVICE`].
///
/// Counters ending in `_total` count since daemon start and never decrease
/// (rates are differences between samples); `interval_*` fields, rates and
/// [`TimingSummary`] percentiles cover the last [`Self::interval_ns`] only.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("shieldpose::v1::DaemonStats")]
#[repr(C)]
pub struct DaemonStats {
    /// [`LAYOUT_VERSION`] of the daemon that wrote the sample.
    pub layout_version: u32,
    /// Supports configured (the daemon's [`FaceAttitude::supports_in_use`]).
    pub supports_in_use: u32,
    /// Statistics sample number, counting from 0.
    pub sequence: u64,
    /// `CLOCK_MONOTONIC` at the end of the interval, counted from the daemon's start.
    pub monotonic_ns: u64,
    /// `CLOCK_REALTIME` at the end of the interval (unix ns).
    pub wall_clock_ns: u64,
    /// Length of the interval the rates and percentiles cover.
    pub interval_ns: u64,
    /// Cycles run since start.
    pub cycles_total: u64,
    /// CAN frames received since start (good and rejected).
    pub frames_total: u64,
    /// Frames received per second over the interval.
    pub frames_per_s: f64,
    /// Rejected frames since start, indexed by [`DecodeErrorCode`] code.
    pub decode_errors_total: [u64; DECODE_ERROR_SLOTS],
    /// The most recent unknown id as a Linux `canid_t` (bit 31 set for an
    /// extended id), or [`NO_CAN_ID`].
    pub last_unknown_id: u32,
    /// Distinct unknown ids seen since start (saturating at the daemon's
    /// tracking capacity).
    pub distinct_unknown_ids: u32,
    /// Errors of the frame source since start (malformed candump lines,
    /// socket read errors, reconnects).
    pub source_errors_total: u64,
    /// Signals currently older than `stale_ms`.
    pub stale_sensors: u32,
    /// Signals currently never received.
    pub missing_sensors: u32,
    /// Supports currently flagged [`SupportStatus::STALE`].
    pub stale_supports: u32,
    /// Supports currently flagged [`SupportStatus::MISSING`].
    pub missing_supports: u32,
    /// Work time per cycle (drain, solve, publish), over the interval.
    pub cycle_work: TimingSummary,
    /// Frame receive timestamp to publish, over the interval.
    pub input_to_publish: TimingSummary,
    /// Cycles whose work exceeded the deadline, since start.
    pub deadline_misses_total: u64,
    /// Support solves that ended other than converged, since start.
    pub solver_failures_total: u64,
    /// Cycles run in the interval.
    pub interval_cycles: u64,
    /// Deadline misses in the interval.
    pub interval_deadline_misses: u64,
}

impl DaemonStats {
    /// All counters zero, no unknown id seen.
    pub const ZEROED: Self = Self {
        layout_version: LAYOUT_VERSION,
        supports_in_use: 0,
        sequence: 0,
        monotonic_ns: 0,
        wall_clock_ns: 0,
        interval_ns: 0,
        cycles_total: 0,
        frames_total: 0,
        frames_per_s: 0.0,
        decode_errors_total: [0; DECODE_ERROR_SLOTS],
        last_unknown_id: NO_CAN_ID,
        distinct_unknown_ids: 0,
        source_errors_total: 0,
        stale_sensors: 0,
        missing_sensors: 0,
        stale_supports: 0,
        missing_supports: 0,
        cycle_work: TimingSummary { samples: 0, p50_ns: 0, p99_ns: 0, max_ns: 0 },
        input_to_publish: TimingSummary { samples: 0, p50_ns: 0, p99_ns: 0, max_ns: 0 },
        deadline_misses_total: 0,
        solver_failures_total: 0,
        interval_cycles: 0,
        interval_deadline_misses: 0,
    };

    /// Rejected frames of one kind since start.
    pub const fn decode_errors(&self, kind: DecodeErrorCode) -> u64 {
        self.decode_errors_total[kind as usize]
    }

    /// Rejected frames of every kind since start.
    pub fn decode_errors_sum(&self) -> u64 {
        self.decode_errors_total.iter().sum()
    }
}

impl Default for DaemonStats {
    fn default() -> Self {
        Self::ZEROED
    }
}

#[cfg(test)]
mod tests {
    use core::mem::{align_of, offset_of, size_of};

    use iceoryx2::prelude::ZeroCopySend;

    use super::*;

    #[test]
    fn support_attitude_layout_is_pinned() {
        assert_eq!(size_of::<SupportAttitude>(), 256);
        assert_eq!(align_of::<SupportAttitude>(), 8);
        assert_eq!(offset_of!(SupportAttitude, support_id), 0);
        assert_eq!(offset_of!(SupportAttitude, solver_outcome), 2);
        assert_eq!(offset_of!(SupportAttitude, status), 4);
        assert_eq!(offset_of!(SupportAttitude, solver_iterations), 8);
        assert_eq!(offset_of!(SupportAttitude, solve_time_ns), 16);
        assert_eq!(offset_of!(SupportAttitude, newest_input_ns), 24);
        assert_eq!(offset_of!(SupportAttitude, front_column_mm), 32);
        assert_eq!(offset_of!(SupportAttitude, column_fl_mm), 48);
        assert_eq!(offset_of!(SupportAttitude, column_rr_mm), 72);
        assert_eq!(offset_of!(SupportAttitude, height_mm), 80);
        assert_eq!(offset_of!(SupportAttitude, pitch_deg), 88);
        assert_eq!(offset_of!(SupportAttitude, canopy_roll_deg), 152);
        assert_eq!(offset_of!(SupportAttitude, front_pressure_mpa), 160);
        assert_eq!(offset_of!(SupportAttitude, front_force_kn), 208);
        assert_eq!(offset_of!(SupportAttitude, roof_load_kn), 224);
        assert_eq!(offset_of!(SupportAttitude, roof_load_from_tip_mm), 232);
        assert_eq!(offset_of!(SupportAttitude, sigma_pitch_deg), 248);
    }

    #[test]
    fn face_attitude_layout_is_pinned() {
        assert_eq!(size_of::<FaceAttitude>(), 40 + 256 * MAX_SUPPORTS);
        assert_eq!(size_of::<FaceAttitude>(), 65_576);
        assert_eq!(align_of::<FaceAttitude>(), 8);
        assert_eq!(offset_of!(FaceAttitude, cycle), 0);
        assert_eq!(offset_of!(FaceAttitude, monotonic_ns), 8);
        assert_eq!(offset_of!(FaceAttitude, wall_clock_ns), 16);
        assert_eq!(offset_of!(FaceAttitude, newest_frame_ns), 24);
        assert_eq!(offset_of!(FaceAttitude, supports_in_use), 32);
        assert_eq!(offset_of!(FaceAttitude, layout_version), 36);
        assert_eq!(offset_of!(FaceAttitude, supports), 40);
    }

    #[test]
    fn daemon_stats_layout_is_pinned() {
        assert_eq!(size_of::<TimingSummary>(), 32);
        assert_eq!(align_of::<TimingSummary>(), 8);
        assert_eq!(size_of::<DaemonStats>(), 256);
        assert_eq!(align_of::<DaemonStats>(), 8);
        assert_eq!(offset_of!(DaemonStats, sequence), 8);
        assert_eq!(offset_of!(DaemonStats, cycles_total), 40);
        assert_eq!(offset_of!(DaemonStats, frames_per_s), 56);
        assert_eq!(offset_of!(DaemonStats, decode_errors_total), 64);
        assert_eq!(offset_of!(DaemonStats, last_unknown_id), 128);
        assert_eq!(offset_of!(DaemonStats, source_errors_total), 136);
        assert_eq!(offset_of!(DaemonStats, stale_sensors), 144);
        assert_eq!(offset_of!(DaemonStats, cycle_work), 160);
        assert_eq!(offset_of!(DaemonStats, input_to_publish), 192);
        assert_eq!(offset_of!(DaemonStats, deadline_misses_total), 224);
        assert_eq!(offset_of!(DaemonStats, interval_deadline_misses), 248);
    }

    #[test]
    fn alarm_record_layout_is_pinned() {
        assert_eq!(size_of::<AlarmRecord>(), 56);
        assert_eq!(align_of::<AlarmRecord>(), 8);
        assert_eq!(offset_of!(AlarmRecord, sequence), 0);
        assert_eq!(offset_of!(AlarmRecord, wall_clock_ns), 8);
        assert_eq!(offset_of!(AlarmRecord, cycle), 16);
        assert_eq!(offset_of!(AlarmRecord, value), 24);
        assert_eq!(offset_of!(AlarmRecord, limit), 32);
        assert_eq!(offset_of!(AlarmRecord, rule), 40);
        assert_eq!(offset_of!(AlarmRecord, support_id), 42);
        assert_eq!(offset_of!(AlarmRecord, transition), 44);
        assert_eq!(offset_of!(AlarmRecord, active_alarms), 48);
        assert_eq!(offset_of!(AlarmRecord, layout_version), 52);
        // SAFETY: calling `type_name` is harmless (see `type_names_are_explicit_and_versioned`).
        assert_eq!(unsafe { <AlarmRecord as ZeroCopySend>::type_name() }, "shieldpose::v1::AlarmRecord");
        assert_eq!(ALARM_SERVICE, "shieldpose/v1/alarm");
        assert_eq!(ServiceNames::for_instance(Some("x")).alarm, "shieldpose/v1/x/alarm");
        for rule in AlarmRule::ALL {
            assert_eq!(AlarmRule::from_code(rule.code()), Some(rule));
        }
        assert_eq!(AlarmRule::from_code(0), None);
        assert_eq!(AlarmRule::from_code(14), None);
        for t in [AlarmTransition::Raise, AlarmTransition::Clear] {
            assert_eq!(AlarmTransition::from_code(t.code()), Some(t));
        }
    }

    #[test]
    fn control_layouts_are_pinned() {
        assert_eq!(size_of::<TargetCommand>(), 40);
        assert_eq!(align_of::<TargetCommand>(), 8);
        assert_eq!(offset_of!(TargetCommand, sequence), 0);
        assert_eq!(offset_of!(TargetCommand, wall_clock_ns), 8);
        assert_eq!(offset_of!(TargetCommand, height_mm), 16);
        assert_eq!(offset_of!(TargetCommand, pitch_deg), 24);
        assert_eq!(offset_of!(TargetCommand, support_id), 32);
        assert_eq!(offset_of!(TargetCommand, source), 34);
        assert_eq!(offset_of!(TargetCommand, flags), 35);
        assert_eq!(offset_of!(TargetCommand, layout_version), 36);
        assert_eq!(size_of::<SupportValve>(), 56);
        assert_eq!(align_of::<SupportValve>(), 8);
        assert_eq!(offset_of!(SupportValve, front), 2);
        assert_eq!(offset_of!(SupportValve, rear), 3);
        assert_eq!(offset_of!(SupportValve, inhibit), 4);
        assert_eq!(offset_of!(SupportValve, target_height_mm), 8);
        assert_eq!(offset_of!(SupportValve, error_rear_mm), 48);
        assert_eq!(size_of::<ValveCommands>(), 32 + 56 * MAX_SUPPORTS);
        assert_eq!(offset_of!(ValveCommands, attitude_cycle), 16);
        assert_eq!(offset_of!(ValveCommands, supports_in_use), 24);
        assert_eq!(offset_of!(ValveCommands, supports), 32);
        assert_eq!(size_of::<Inhibit>(), 4);
        // SAFETY: calling `type_name` is harmless (see `type_names_are_explicit_and_versioned`).
        let names = unsafe {
            [
                <TargetCommand as ZeroCopySend>::type_name(),
                <ValveCommands as ZeroCopySend>::type_name(),
                <SupportValve as ZeroCopySend>::type_name(),
                <Inhibit as ZeroCopySend>::type_name(),
            ]
        };
        assert_eq!(names[0], "shieldpose::v1::TargetCommand");
        assert_eq!(names[1], "shieldpose::v1::ValveCommands");
        assert_eq!(TARGET_SERVICE, "shieldpose/v1/target");
        assert_eq!(VALVE_SERVICE, "shieldpose/v1/valve");
        let named = ServiceNames::for_instance(Some("x"));
        assert_eq!((named.target.as_str(), named.valve.as_str()), ("shieldpose/v1/x/target", "shieldpose/v1/x/valve"));
        for code in 0..=3 {
            assert_eq!(ValveCode::from_code(code).map(ValveCode::code), (code < 3).then_some(code));
            assert_eq!(TargetSource::from_code(code).map(TargetSource::code), (code >= 1).then_some(code));
        }
        let mut seen = 0;
        for (flag, name) in Inhibit::ALL {
            assert_eq!(flag.bits.count_ones(), 1, "{name}");
            assert_eq!(seen & flag.bits, 0, "{name}");
            seen |= flag.bits;
        }
        assert_eq!(ValveCommands::ZEROED.in_use().len(), 0);
    }

    #[test]
    fn support_status_layout_is_a_plain_u32() {
        assert_eq!(size_of::<SupportStatus>(), 4);
        assert_eq!(align_of::<SupportStatus>(), 4);
    }

    #[test]
    fn service_names_carry_the_layout_version() {
        let version = format!("/v{LAYOUT_VERSION}/");
        for name in [ATTITUDE_SERVICE, STATS_SERVICE, EVENT_SERVICE, ALARM_SERVICE, TARGET_SERVICE, VALVE_SERVICE] {
            assert!(name.starts_with("shieldpose"), "{name}");
            assert!(name.contains(&version), "{name} lacks {version}");
        }
        assert_eq!(ATTITUDE_SERVICE, "shieldpose/v1/attitude");
        assert_eq!(STATS_SERVICE, "shieldpose/v1/stats");
        assert_eq!(EVENT_SERVICE, "shieldpose/v1/event");
    }

    #[test]
    fn type_names_are_explicit_and_versioned() {
        // SAFETY (of the calls): `type_name` is an unsafe trait fn only
        // because implementing it wrongly is unsafe; calling it is harmless.
        let names = unsafe {
            [
                <FaceAttitude as ZeroCopySend>::type_name(),
                <SupportAttitude as ZeroCopySend>::type_name(),
                <DaemonStats as ZeroCopySend>::type_name(),
                <TimingSummary as ZeroCopySend>::type_name(),
                <SupportStatus as ZeroCopySend>::type_name(),
            ]
        };
        let version = format!("::v{LAYOUT_VERSION}::");
        for name in names {
            assert!(name.starts_with("shieldpose::"), "{name}");
            assert!(name.contains(&version), "{name} lacks {version}");
        }
        assert_eq!(names[0], "shieldpose::v1::FaceAttitude");
    }

    #[test]
    fn init_in_place_equals_the_zeroed_constant() {
        let mut slot = Box::new(MaybeUninit::<FaceAttitude>::uninit());
        let face = FaceAttitude::init_in_place(&mut slot);
        assert_eq!(*face, FaceAttitude::ZEROED);
        assert_eq!(face.layout_version, LAYOUT_VERSION);
        assert!(face.in_use().is_empty());
        assert_eq!(FaceAttitude::default(), FaceAttitude::ZEROED);
    }

    #[test]
    fn write_in_place_covers_every_byte() {
        // Memory that held a full face of an earlier cycle: nothing of it may survive.
        let mut slot = Box::new(MaybeUninit::<FaceAttitude>::uninit());
        let mut old = SupportAttitude::unsolved(9);
        old.height_mm = 1234.0;
        // SAFETY: a `FaceAttitude` is plain data; every byte is written before the read below.
        unsafe {
            slot.as_mut_ptr().write_bytes(0xA5, 1);
        }
        let face = FaceAttitude::write_in_place(&mut slot, 2, |k, entry| {
            entry.write(SupportAttitude { support_id: k as u16 + 1, ..SupportAttitude::ZEROED })
        });
        let mut expected = Box::new(FaceAttitude::ZEROED);
        expected.supports_in_use = 2;
        expected.supports[0].support_id = 1;
        expected.supports[1].support_id = 2;
        assert_eq!(*face, *expected);
        assert_eq!(face.layout_version, LAYOUT_VERSION);
        assert_eq!(face.in_use().len(), 2);
        // A full face leaves no tail; an over-large count is clamped.
        let face = FaceAttitude::write_in_place(&mut slot, MAX_SUPPORTS + 5, |_, entry| entry.write(old));
        assert_eq!(face.supports_in_use as usize, MAX_SUPPORTS);
        assert!(face.in_use().iter().all(|s| s.support_id == 9));
    }

    #[test]
    #[should_panic(expected = "fill must return the entry it was given")]
    fn write_in_place_refuses_a_foreign_entry() {
        let mut slot = Box::new(MaybeUninit::<FaceAttitude>::uninit());
        let other: &'static mut SupportAttitude = Box::leak(Box::new(SupportAttitude::ZEROED));
        let mut other = Some(other);
        let _ = FaceAttitude::write_in_place(&mut slot, 1, move |_, _| other.take().expect("called once"));
    }

    #[test]
    fn in_use_clamps_a_corrupt_count() {
        let mut face = Box::new(FaceAttitude::ZEROED);
        face.supports_in_use = u32::MAX;
        assert_eq!(face.in_use().len(), MAX_SUPPORTS);
    }

    #[test]
    fn support_lookup_by_id() {
        let mut face = Box::new(FaceAttitude::ZEROED);
        for (slot, id) in [3_u16, 7, 200].into_iter().enumerate() {
            face.supports[slot] = SupportAttitude::unsolved(id);
        }
        face.supports_in_use = 3;
        assert_eq!(face.support(7).map(|s| s.support_id), Some(7));
        assert!(face.support(4).is_none());
        assert!(!face.support(200).is_some_and(SupportAttitude::has_geometry));
    }

    #[test]
    fn status_flags_are_distinct_single_bits() {
        let mut seen = 0_u32;
        for (flag, name) in SupportStatus::ALL {
            assert_eq!(flag.bits.count_ones(), 1, "{name}");
            assert_eq!(seen & flag.bits, 0, "{name} reuses a bit");
            seen |= flag.bits;
        }
        let status = SupportStatus::STALE | SupportStatus::LR_MISMATCH;
        assert_eq!(status.names().collect::<Vec<_>>(), ["STALE", "LR_MISMATCH"]);
        let mut status = status;
        status.remove(SupportStatus::STALE);
        assert_eq!(status, SupportStatus::LR_MISMATCH);
        assert!(status.contains(SupportStatus::LR_MISMATCH));
        assert!(!status.intersects(SupportStatus::GEOMETRY_INVALID));
    }

    #[test]
    fn enum_codes_round_trip() {
        for outcome in [
            SolverOutcome::NotRun,
            SolverOutcome::Converged,
            SolverOutcome::IterationLimit,
            SolverOutcome::NearSingular,
            SolverOutcome::NoSolution,
        ] {
            assert_eq!(SolverOutcome::from_code(outcome.code()), Some(outcome));
        }
        assert_eq!(SolverOutcome::from_code(200), None);
        for (index, kind) in DecodeErrorCode::ALL.into_iter().enumerate() {
            assert_eq!(usize::from(kind.code()), index);
            assert_eq!(DecodeErrorCode::from_code(kind.code()), Some(kind));
        }
        assert!(DecodeErrorCode::ALL.len() <= DECODE_ERROR_SLOTS);
        for event in [PublishEvent::Attitude, PublishEvent::Stats, PublishEvent::Alarm, PublishEvent::Valve] {
            assert_eq!(PublishEvent::from_event_id(event.event_id()), Some(event));
        }
        assert_eq!(PublishEvent::from_event_id(0), None);
    }

    #[test]
    fn unsolved_support_is_all_nan_and_flagged() {
        let support = SupportAttitude::unsolved(12);
        assert_eq!(support.support_id, 12);
        assert!(support.height_mm.is_nan() && support.roof_load_kn.is_nan());
        assert!(!support.has_geometry());
        assert_eq!(support.outcome(), Some(SolverOutcome::NotRun));
    }

    #[test]
    fn stats_helpers() {
        let mut stats = DaemonStats::default();
        assert_eq!(stats.last_unknown_id, NO_CAN_ID);
        stats.decode_errors_total[DecodeErrorCode::OutOfRange as usize] = 3;
        stats.decode_errors_total[DecodeErrorCode::UnknownId as usize] = 2;
        assert_eq!(stats.decode_errors(DecodeErrorCode::OutOfRange), 3);
        assert_eq!(stats.decode_errors_sum(), 5);
    }
}
