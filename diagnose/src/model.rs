//! Per-row rigid model and the effect equations (see the crate docs for the physics).
//!
//! For each usable row [`prepare`] solves the rigid pose from (S1, S2), the statics from the
//! pressures, and the sensitivities
//!
//! ```text
//!   J_S = d(h, pitch_deg)/d(S1, S2)                              (attitude Jacobian)
//!   J_g = d(h, pitch_deg)/d(L_AC, L_BD, E_a, E_b)                (central differences)
//! ```
//!
//! `J_g` comes from four pairs of perturbed geometries built once per dataset (rear link length,
//! front link length, and the canopy's hinge hole moved by +-eps along and across the canopy:
//! the canopy vector E->G becomes `L_EG u5 + a u6 + b perp(u6)`, which is a new `canopy_eg_mm`
//! and `canopy_offset_rad`), each solved at the row's (S1, S2). [`predict`] then evaluates
//! `(dh, dpitch) = J_S dS + J_g dg` for a full parameter vector [`Theta`].

use crate::DiagnoseError;
use crate::input::Observation;
use serde::Serialize;
use shieldpose_kinematics::{ColumnSpec, Geometry, GeometryParams, Matrix2, Pose, Statics, Status};

/// A candidate unmodelled effect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Effect {
    /// Column oil compression under load (parameter: effective bulk modulus).
    Compression,
    /// Radial pin clearance, direction from the pin forces (parameter: the diametral clearance,
    /// hole minus pin; reported also as the radial one, half of it).
    Clearance,
    /// Compliance of the links and bending of the shield (two compliances) and bending of
    /// the canopy beam (one flexural compliance, see [`canopy_bending`]).
    Elastic,
    /// Constant offsets of the front and rear length sensors.
    SensorOffset,
}

/// Number of entries of [`Theta`] that all supports of a dataset share, before the first
/// support's own.
pub const N_SHARED: usize = 5;

/// Number of entries of [`Theta`] that each support has of its own: `psi`, `o1`, `o2`.
pub const PER_SUPPORT: usize = 3;

/// Number of entries of the parameter vector [`Theta`] of a dataset of one support.
pub const N_THETA: usize = N_SHARED + PER_SUPPORT;

/// The full parameter vector, every effect's parameters in fitting units:
/// `[x = beta_ref/beta_e, clearance c (mm), lambda (mm/MN), kappa (mm/MN), phi = EI_ref/EI,
/// psi, o1 (mm), o2 (mm)]` with `phi` the canopy's flexural compliance relative to
/// [`CANOPY_EI_REF_NMM2`] (`phi = 1` is EI = 1 GN m^2) and `psi = phi * dL` with `dL` (metres)
/// how much longer than tip-to-E the roof's contact on the canopy is ([`RowModel::canopy_under`]):
/// the contact is not measured, and its length changes the bending moments of the overhang and
/// the span. The product keeps the model linear in both for a short `dL` and makes "no bending"
/// `phi = psi = 0`.
/// An effect that is absent has its entries at zero.
///
/// A dataset of several supports ([`RowModel::group`]) shares the first five (one type of
/// support: the same oil, pins, links and canopy) and gives each support its own `psi, o1, o2`
/// (each support has its own length sensors, and its own roof touching its canopy): those of
/// support group `k` are entries `5 + 3k .. 8 + 3k`, [`Theta::psi`] and [`Theta::offsets`].
#[derive(Debug, Clone, PartialEq)]
pub struct Theta(Vec<f64>);

impl Theta {
    /// No effect (all zero) for a dataset of `groups` supports (at least one).
    pub fn zeros(groups: usize) -> Self {
        Theta(vec![0.0; N_SHARED + PER_SUPPORT * groups.max(1)])
    }

    /// The number of support groups whose own entries this vector carries.
    pub fn groups(&self) -> usize {
        (self.0.len() - N_SHARED) / PER_SUPPORT
    }

    /// Index of entry `k` (0 `psi`, 1 `o1`, 2 `o2`) of support group `group`.
    pub const fn own(group: usize, k: usize) -> usize {
        N_SHARED + PER_SUPPORT * group + k
    }

    /// Starting value of entry `i` for the fit: the paper's bulk modulus for compression
    /// (`x = 1`), Table 4's 1 mm for clearance, the reference canopy (`phi = 1`, EI =
    /// 1 GN m^2: at `phi = 0` the roof contact `dL = psi / phi` is undefined and swings across its
    /// whole table at the smallest change of `phi`, [`RowModel::canopy_under`], and a fit started
    /// there can run into a poor minimum), zero otherwise.
    pub const fn start(i: usize) -> f64 {
        match i {
            0 | 1 | 4 => 1.0,
            _ => 0.0,
        }
    }

    /// Whether entry `i` changes the column lengths ([`column_changes`]: `x` and the sensor
    /// offsets) rather than the link and hinge geometry ([`geometry_changes`]: the rest).
    pub const fn moves_column_lengths(i: usize) -> bool {
        i == 0 || (i >= N_SHARED && !(i - N_SHARED).is_multiple_of(PER_SUPPORT))
    }

    /// The support group whose own entry index `i` is (`None` for a shared one).
    pub const fn group_of(i: usize) -> Option<usize> {
        if i < N_SHARED { None } else { Some((i - N_SHARED) / PER_SUPPORT) }
    }

    /// The roof contact term `psi` of support group `group` (zero for a group this vector does
    /// not carry).
    pub fn psi(&self, group: usize) -> f64 {
        self.0.get(Self::own(group, 0)).copied().unwrap_or(0.0)
    }

    /// The sensor offsets (front, rear; mm) of support group `group` (zero for a group this
    /// vector does not carry).
    pub fn offsets(&self, group: usize) -> [f64; 2] {
        match self.0.get(Self::own(group, 1)..Self::own(group, 3)) {
            Some(o) => [o[0], o[1]],
            None => [0.0; 2],
        }
    }
}

/// One support's parameters in the order of [`Theta`].
impl From<[f64; N_THETA]> for Theta {
    fn from(v: [f64; N_THETA]) -> Self {
        Theta(v.to_vec())
    }
}

impl core::ops::Deref for Theta {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.0
    }
}

impl core::ops::DerefMut for Theta {
    fn deref_mut(&mut self) -> &mut [f64] {
        &mut self.0
    }
}

impl Effect {
    /// All four, in their canonical order (bit k of a subset mask is `ALL[k]`).
    pub const ALL: [Effect; 4] = [Effect::Compression, Effect::Clearance, Effect::Elastic, Effect::SensorOffset];

    /// The name used in the report and JSON.
    pub const fn name(self) -> &'static str {
        match self {
            Effect::Compression => "compression",
            Effect::Clearance => "clearance",
            Effect::Elastic => "elastic",
            Effect::SensorOffset => "sensor_offset",
        }
    }

    /// Parses a name as printed by [`Effect::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.name() == name)
    }

    /// Bit of this effect in a subset mask.
    pub const fn bit(self) -> u8 {
        1 << (self as u8)
    }

    /// Indices of this effect's parameters in the [`Theta`] of a dataset of `groups` supports
    /// (the roof contact term and the sensor offsets are each support's own, the others shared).
    pub fn indices(self, groups: usize) -> Vec<usize> {
        let each = |k: usize| (0..groups.max(1)).map(move |g| Theta::own(g, k));
        match self {
            Effect::Compression => vec![0],
            Effect::Clearance => vec![1],
            Effect::Elastic => (2..N_SHARED).chain(each(0)).collect(),
            Effect::SensorOffset => each(1).zip(each(2)).flat_map(|(a, b)| [a, b]).collect(),
        }
    }

    /// Index in [`Theta`] of the clearance.
    pub const CLEARANCE: usize = 1;

    /// The effects in a subset mask, in canonical order.
    pub fn in_mask(mask: u8) -> impl Iterator<Item = Effect> {
        Self::ALL.into_iter().filter(move |e| mask & e.bit() != 0)
    }

    /// Names of the effects in a mask, joined with `+` (`rigid` for none).
    pub fn mask_label(mask: u8) -> String {
        if mask == 0 {
            return "rigid".into();
        }
        Self::in_mask(mask).map(Effect::name).collect::<Vec<_>>().join("+")
    }
}

/// The rigid solution, statics and sensitivities of one row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowModel {
    /// Index of the row in the dataset's `rows`.
    pub index: usize,
    /// Which support's sensor offsets apply ([`Theta::offsets`]): the row's support among the
    /// dataset's, 0 where it has one support.
    pub group: usize,
    /// Known column lengths (S1, S2), mm.
    pub s_mm: [f64; 2],
    /// Rigid height (mm) and pitch (deg).
    pub rigid: [f64; 2],
    /// Measured minus rigid: height (mm), pitch (deg).
    pub resid_rigid: [f64; 2],
    /// What the fits explain: `resid_rigid` minus the second-order correction of the effects
    /// (see [`exact_delta`]); equal to `resid_rigid` until [`second_order`] is applied.
    pub resid: [f64; 2],
    /// d(h mm, pitch deg)/d(S1, S2 mm).
    pub j_s: Matrix2,
    /// d(h mm, pitch deg)/d(L_AC, L_BD, E_a, E_b mm): rows h, pitch.
    pub j_g: [[f64; 4]; 2],
    /// Column group forces F1, F2 (N, from the pressures).
    pub column_n: [f64; 2],
    /// Link axial forces N_AC, N_BD (N, compression positive).
    pub link_n: [f64; 2],
    /// Uncertainty of `link_n` (N, one standard deviation), [`link_force_sigma_n`].
    pub link_sigma_n: [f64; 2],
    /// The shield centre of gravity's part of `link_sigma_n` (N), [`shield_cg_link_sigma_n`] at
    /// the rigid pose, kept for the statics re-solved at the poses the effects give.
    pub cg_link_sigma_n: [f64; 2],
    /// The expected sign of each link force, [`expected_sign`] of `link_n` with its uncertainty
    /// `link_sigma_n`: which way the links' pins sit in their clearance.
    pub link_sign: [f64; 2],
    /// Half the spread of (height mm, pitch deg) over the poses of the pin sides this row could
    /// sit on in equilibrium ([`pin_side_spread`]): zero where the statics fix one side. The
    /// model's prediction of such a row is uncertain by that much whatever its parameters, so it
    /// enters the row's weight ([`crate::fit::Weights::sigma`]) beside the reference's noise.
    pub pin_spread: [f64; 2],
    /// Pin force on the canopy at E in the canopy frame (along u(theta6), along perp), N.
    pub pin_e_local_n: [f64; 2],
    /// The shield's transverse direction `perp(u(theta4))` in the canopy frame: the direction in
    /// which the shield, a cantilever from its link lugs at C, bends at E (see
    /// [`shield_bending_load_n`]).
    pub shield_t_local: [f64; 2],
    /// The shield's own weight as the equivalent transverse end load at E (N, along
    /// `shield_t_local`), see [`shield_bending_load_n`].
    pub shield_weight_t_n: f64,
    /// Roof-load resultant (N, down positive).
    pub roof_load_n: f64,
    /// Where it meets the canopy, measured from the tip (mm); `None` for a tiny load.
    pub load_from_tip_mm: Option<f64>,
    /// Uncertainty of `roof_load_n` (N, one standard deviation), [`roof_load_sigma_n`]: where
    /// the load is within a few of these of zero, `load_from_tip_mm` is a ratio of two noises
    /// (see [`Self::placed_load_from_tip_mm`]).
    pub roof_load_sigma_n: f64,
    /// Canopy bending of this row at unit flexural compliance (`phi = 1`, EI = 1 GN m^2), see
    /// [`canopy_bending`], for roof contacts reaching from the tip to `s_E + (j -
    /// CONTACT_NODE_AT_HINGE) CONTACT_GRID_STEP_MM` (node `j`, [`CONTACT_NODES`] of them; `s_E`
    /// the shield pin E, [`hinge_from_tip_mm`]): how far the roof touches the canopy is not
    /// measured, so the fit carries it as a parameter and [`RowModel::canopy_at`] interpolates.
    pub canopy_by_contact: [CanopyBending; CONTACT_NODES],
    /// Tangents of [`Self::canopy_by_contact`] per node step (central differences, one-sided
    /// at the ends), for [`RowModel::canopy_at`]'s interpolation.
    pub canopy_tangent_by_contact: [CanopyBending; CONTACT_NODES],
}

/// Spacing of the roof contact lengths of [`RowModel::canopy_by_contact`] (mm).
pub const CONTACT_GRID_STEP_MM: f64 = 250.0;
/// Number of tabulated roof contact lengths: 2250 mm shorter than tip-to-E (a load on the
/// overhang and the front of the span) to 2250 mm longer (onto the heel behind E). The contact
/// is an effective one, the length over which the model's linear pressure spreads the load: on
/// twin datasets whose true contact reached 500-1000 mm beyond E, fits ran past the 1250 mm the
/// table ended at until 2026-12-15 and, held there, took the rest with a link compliance ten
/// times the twin's and a false sensor offset (6 of 40 datasets; 0 of 40 with the longer table).
pub const CONTACT_NODES: usize = 19;
/// The node whose contact ends at the shield pin E.
pub const CONTACT_NODE_AT_HINGE: usize = 9;

impl RowModel {
    /// Where the roof load meets the canopy (mm from the tip) where the statics place it well:
    /// the load at least [`LOAD_PLACED_SIGMAS`] times its uncertainty, `None` otherwise. Why:
    /// a support lowered from the roof carries its canopy's weight on its columns, and the roof
    /// load the statics solve for is then the pressure readings' noise less the weights'; its
    /// position, a moment over that load, lands anywhere (metres beyond the tip or the heel).
    /// The breakdown by load position and its plot take only these rows.
    pub fn placed_load_from_tip_mm(&self) -> Option<f64> {
        self.load_from_tip_mm.filter(|_| self.roof_load_n >= LOAD_PLACED_SIGMAS * self.roof_load_sigma_n)
    }

    /// Canopy bending at unit compliance for a roof contact `dl_m` metres longer than tip-to-E
    /// (negative: shorter): a cubic Hermite (Catmull-Rom) interpolation of
    /// [`Self::canopy_by_contact`] with the tangents of [`Self::canopy_tangent_by_contact`], so
    /// that the fit's Jacobian is continuous; held at the end nodes outside the table. Its slope
    /// at `dl_m = 0` is the central difference over +-[`CONTACT_GRID_STEP_MM`].
    pub fn canopy_at(&self, dl_m: f64) -> CanopyBending {
        let last = CONTACT_NODES - 1;
        let u = (CONTACT_NODE_AT_HINGE as f64 + 1000.0 * dl_m / CONTACT_GRID_STEP_MM).clamp(0.0, last as f64);
        // A NaN `u` (from a NaN parameter) saturates the index to 0 and propagates to the
        // prediction, which the fit rejects.
        let k = (u as usize).min(last - 1);
        let f = u - k as f64;
        let (f2, f3) = (f * f, f * f * f);
        let (h00, h10, h01, h11) = (2.0 * f3 - 3.0 * f2 + 1.0, f3 - 2.0 * f2 + f, 3.0 * f2 - 2.0 * f3, f3 - f2);
        let (y0, y1) = (&self.canopy_by_contact[k], &self.canopy_by_contact[k + 1]);
        let (m0, m1) = (&self.canopy_tangent_by_contact[k], &self.canopy_tangent_by_contact[k + 1]);
        let at = |pick: fn(&CanopyBending) -> f64| h00 * pick(y0) + h10 * pick(m0) + h01 * pick(y1) + h11 * pick(m1);
        CanopyBending {
            tip_dh_mm: at(|b| b.tip_dh_mm),
            tip_slope_deg: at(|b| b.tip_slope_deg),
            hinge_down_mm: at(|b| b.hinge_down_mm),
        }
    }

    /// The canopy bending under the parameters `th`: with `phi = th[4]` the flexural compliance
    /// and `psi` this row's support's ([`Theta::psi`]), the bending of a roof contact `dL = psi / phi` beyond E,
    /// `phi B(dL)`, where `phi > 0` and `dL` lies in the table (beyond it, continued along the
    /// slope at E: `phi B(dL_end) + B'(0) (psi - phi dL_end)`). Where `phi <= 0` (no bending, or
    /// the unphysical sign a fit may pass through) `dL` means nothing, and the model is its
    /// first order about the contact ending at E, `phi B(0) + psi B'(0)`, linear in both; the
    /// two agree at `phi = 0`, so the fit sees a continuous model.
    pub fn canopy_under(&self, th: &Theta) -> CanopyBending {
        let (phi, psi) = (th[4], th.psi(self.group));
        let per_m = 1000.0 / CONTACT_GRID_STEP_MM;
        let b0 = &self.canopy_by_contact[CONTACT_NODE_AT_HINGE];
        let d0 = &self.canopy_tangent_by_contact[CONTACT_NODE_AT_HINGE];
        let (b, lin) = if phi > 0.0 {
            let reach = CONTACT_GRID_STEP_MM / 1000.0;
            let lo = -(CONTACT_NODE_AT_HINGE as f64) * reach;
            let hi = (CONTACT_NODES - 1 - CONTACT_NODE_AT_HINGE) as f64 * reach;
            let dl = (psi / phi).clamp(lo, hi);
            (self.canopy_at(dl), psi - phi * dl)
        } else {
            (*b0, psi)
        };
        let at = |y: f64, m: f64| phi * y + lin * per_m * m;
        CanopyBending {
            tip_dh_mm: at(b.tip_dh_mm, d0.tip_dh_mm),
            tip_slope_deg: at(b.tip_slope_deg, d0.tip_slope_deg),
            hinge_down_mm: at(b.hinge_down_mm, d0.hinge_down_mm),
        }
    }
}

/// Step of the central differences for `J_g` (mm). The model is linear to ~1e-5 over it.
const FD_STEP_MM: f64 = 0.5;

/// The perturbed geometries for `J_g`: index 2k is +eps, 2k+1 is -eps in direction k.
pub struct Sensitivity {
    plus_minus: Vec<Geometry>,
}

/// Moves the canopy's hinge hole by (a, b) in the canopy frame relative to the shield pin E:
/// the canopy vector E->G = L_EG u(theta6 + off) becomes L_EG u5 + a u6 + b perp(u6).
pub fn shift_canopy_hinge(p: &mut GeometryParams, a_mm: f64, b_mm: f64) {
    let (s, c) = p.canopy_offset_rad.sin_cos();
    let along = p.canopy_eg_mm * c + a_mm;
    let across = p.canopy_eg_mm * s + b_mm;
    p.canopy_eg_mm = along.hypot(across);
    p.canopy_offset_rad = across.atan2(along);
}

/// Applies a link and hinge perturbation `dg = (dL_AC, dL_BD, dE_a, dE_b)` to geometry parameters.
pub fn perturb(p: &GeometryParams, dg: [f64; 4]) -> GeometryParams {
    let mut q = *p;
    q.rear_link_mm += dg[0];
    q.front_link_mm += dg[1];
    shift_canopy_hinge(&mut q, dg[2], dg[3]);
    q
}

impl Sensitivity {
    /// Builds the eight perturbed geometries.
    ///
    /// # Errors
    /// [`DiagnoseError::Sensitivity`] when a perturbed geometry does not validate.
    pub fn new(g: &Geometry) -> Result<Self, DiagnoseError> {
        let mut plus_minus = Vec::with_capacity(8);
        for k in 0..4 {
            for sign in [1.0, -1.0] {
                let mut dg = [0.0; 4];
                dg[k] = sign * FD_STEP_MM;
                let gp = Geometry::new(perturb(g.params(), dg))
                    .map_err(|e| DiagnoseError::Sensitivity { what: format!("perturbation {k}: {e}") })?;
                plus_minus.push(gp);
            }
        }
        Ok(Sensitivity { plus_minus })
    }

    /// `J_g` at (S1, S2); `None` when a perturbed geometry does not close there.
    pub fn j_g(&self, s1: f64, s2: f64) -> Option<[[f64; 4]; 2]> {
        let mut out = [[0.0; 4]; 2];
        for (k, pair) in self.plus_minus.chunks_exact(2).enumerate() {
            let p = pair[0].forward_cold(s1, s2).pose?;
            let m = pair[1].forward_cold(s1, s2).pose?;
            out[0][k] = (p.height_mm - m.height_mm) / (2.0 * FD_STEP_MM);
            out[1][k] = (p.pitch_deg() - m.pitch_deg()) / (2.0 * FD_STEP_MM);
        }
        Some(out)
    }
}

/// The shield's transverse direction `perp(u(theta4))` in the canopy frame of `pose`.
pub fn shield_t_local(pose: &Pose) -> [f64; 2] {
    let (s, c) = pose.theta_rad[3].sin_cos();
    to_canopy_frame(pose, [-s, c])
}

/// The shield's weight as an equivalent transverse load at E (N, along `perp(u(theta4))`).
///
/// A cantilever of length L (C to E) deflects at its end by `P L^3 / (3 EI)` under an end load P
/// and by `w a^2 (3L - a) / (6 EI)` under a load w at `a` from the root; the weight's transverse
/// component `w_t` at the centre of gravity (`a` = its distance along C->E, clamped to the
/// shield) therefore acts like an end load `w_t a^2 (3L - a) / (2 L^3)`.
pub fn shield_weight_t_n(g: &Geometry, pose: &Pose) -> f64 {
    let p = g.params();
    let m = &p.masses;
    let len = p.shield_ce_mm;
    let a = m.shield_cg_mm[0].clamp(0.0, len);
    // Weight (0, -m g) on perp(u4) = (-sin theta4, cos theta4).
    let w_t = -m.shield_kg * m.gravity_mps2 * pose.theta_rad[3].cos();
    w_t * a * a * (3.0 * len - a) / (2.0 * len * len * len)
}

/// The transverse end load that bends the shield at E (N, along [`RowModel::shield_t_local`]):
/// the canopy's pin force on the shield (`-P_E`, P_E on the canopy) across the shield line, plus
/// the shield's weight as its equivalent end load.
///
/// The shield is a cantilever from its link lugs C-D (260 mm apart, a short root next to its
/// 1175 mm reach to E): bending moves E across the shield line by `kappa` times this load, with
/// `kappa = L_CE^3 / (3 EI_shield)` its end compliance (about 1.7 mm/MN for a welded box of
/// EI = 0.3 GN m^2). Its axial stretch, `L / (EA)` ~ 0.1 mm/MN, is a twentieth of that and not
/// modelled; a hinge (pin, lug) compliance along the pin force is folded into this direction.
pub fn shield_bending_load_n(row: &RowModel) -> f64 {
    let (pe, t) = (row.pin_e_local_n, row.shield_t_local);
    -(pe[0] * t[0] + pe[1] * t[1]) + row.shield_weight_t_n
}

/// Canopy-frame components (along u(theta6), along perp(u(theta6))) of a world vector at `pose`.
pub fn to_canopy_frame(pose: &Pose, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = pose.theta_rad[5].sin_cos();
    [v[0] * c + v[1] * s, -v[0] * s + v[1] * c]
}

/// Solves the rigid pose, statics and sensitivities of every row. Rows that do not solve are
/// returned as `(index, reason)`.
pub fn prepare(g: &Geometry, sens: &Sensitivity, rows: &[Observation]) -> (Vec<RowModel>, Vec<(usize, String)>) {
    let mut ok = Vec::with_capacity(rows.len());
    let mut bad = Vec::new();
    for (index, r) in rows.iter().enumerate() {
        match prepare_row(g, sens, index, r) {
            Ok(m) => ok.push(m),
            Err(why) => bad.push((index, why)),
        }
    }
    (ok, bad)
}

fn prepare_row(g: &Geometry, sens: &Sensitivity, index: usize, r: &Observation) -> Result<RowModel, String> {
    let sol = g.forward_cold(r.s_front_mm, r.s_rear_mm);
    let pose = match (sol.status, sol.pose) {
        (Status::Converged, Some(p)) => p,
        (st, _) => {
            return Err(format!(
                "the rigid model has no good pose for S1 = {}, S2 = {}: {st}",
                r.s_front_mm, r.s_rear_mm
            ));
        }
    };
    let cols = g.columns();
    for s in [r.s_front_mm, r.s_rear_mm] {
        if cols.stiffness_n_per_mm(s).is_none() {
            return Err(format!("column length {s} mm leaves no oil column (Eq. 17 undefined)"));
        }
    }
    let j_s = g.attitude_jacobian(&pose).ok_or("singular attitude Jacobian")?;
    let deg = 180.0 / core::f64::consts::PI;
    let j_s = Matrix2::new(j_s.m11, j_s.m12, j_s.m21 * deg, j_s.m22 * deg);
    let f1 = g.group_force_n(r.p_front_mpa);
    let f2 = g.group_force_n(r.p_rear_mpa);
    let st = g.statics(&pose, f1, f2).ok_or("singular statics")?;
    let link_n = [st.rear_link_n, st.front_link_n];
    let cg_link_sigma_n = shield_cg_link_sigma_n(g, &pose, f1, f2).ok_or("singular statics")?;
    let link_sigma_n = link_force_sigma_n(g, &pose, f1, f2, cg_link_sigma_n).ok_or("singular statics")?;
    let j_g = sens.j_g(r.s_front_mm, r.s_rear_mm).ok_or("a perturbed geometry does not close at this pose")?;
    let s_e = hinge_from_tip_mm(g.params());
    let canopy_by_contact = core::array::from_fn(|j| {
        let dl = (j as f64 - CONTACT_NODE_AT_HINGE as f64) * CONTACT_GRID_STEP_MM;
        canopy_bending(g, &pose, &st, s_e + dl)
    });
    let canopy_tangent_by_contact = core::array::from_fn(|j| {
        let (a, b) = (j.saturating_sub(1), (j + 1).min(CONTACT_NODES - 1));
        let (ya, yb, span): (&CanopyBending, &CanopyBending, f64) =
            (&canopy_by_contact[a], &canopy_by_contact[b], (b - a) as f64);
        CanopyBending {
            tip_dh_mm: (yb.tip_dh_mm - ya.tip_dh_mm) / span,
            tip_slope_deg: (yb.tip_slope_deg - ya.tip_slope_deg) / span,
            hinge_down_mm: (yb.hinge_down_mm - ya.hinge_down_mm) / span,
        }
    });
    Ok(RowModel {
        index,
        group: 0,
        s_mm: [r.s_front_mm, r.s_rear_mm],
        rigid: [pose.height_mm, pose.pitch_deg()],
        resid_rigid: [r.h_meas_mm - pose.height_mm, r.pitch_meas_deg - pose.pitch_deg()],
        resid: [r.h_meas_mm - pose.height_mm, r.pitch_meas_deg - pose.pitch_deg()],
        j_s,
        j_g,
        column_n: [f1, f2],
        link_n,
        link_sigma_n,
        cg_link_sigma_n,
        link_sign: link_signs(link_n, link_sigma_n),
        pin_spread: [0.0; 2],
        pin_e_local_n: to_canopy_frame(&pose, [st.pin_e.x, st.pin_e.y]),
        shield_t_local: shield_t_local(&pose),
        shield_weight_t_n: shield_weight_t_n(g, &pose),
        roof_load_n: st.roof_load_n,
        load_from_tip_mm: st.load_from_tip_mm,
        roof_load_sigma_n: roof_load_sigma_n(g, &pose, f1, f2).ok_or("singular statics")?,
        canopy_by_contact,
        canopy_tangent_by_contact,
    })
}

/// Distance along the canopy line from the tip to the shield pin E (mm): `tip_along + L_EG
/// cos(offset)` (3787 mm for the paper's support), the end of the reference roof contact.
pub fn hinge_from_tip_mm(p: &GeometryParams) -> f64 {
    p.tip_along_mm + p.canopy_eg_mm * p.canopy_offset_rad.cos()
}

/// Reference flexural rigidity of the canopy (N mm^2): 1 GN m^2. The fitted parameter is
/// `phi = CANOPY_EI_REF_NMM2 / EI`, so that "no bending" is `phi = 0`.
pub const CANOPY_EI_REF_NMM2: f64 = 1e15;

/// Reference roof contact, measured from the canopy tip (mm): `INFINITY` stands for the canopy's
/// length over its supports, tip to the shield pin E (`tip_along + L_EG` = 3787 mm for the
/// paper's support); the tests' reference contact. The roof pressure over it is the Winkler
/// distribution of a rigid canopy on an elastic roof, see [`canopy_bending`].
pub const CANOPY_CONTACT_FROM_TIP_MM: f64 = f64::INFINITY;

/// Steps of the numerical double integration of the canopy's bending moment, tip to E.
const CANOPY_STEPS: usize = 400;

/// Canopy bending of one row at unit flexural compliance (`phi = 1`); every entry scales
/// linearly with `phi`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CanopyBending {
    /// Change of the tip height (mm) by the tip's deflection off the chord F-G.
    pub tip_dh_mm: f64,
    /// Rotation of the canopy tangent at the tip relative to the chord F-G (deg, positive
    /// head-up). Information only: the pitch of REFERENCE.md is `pi - theta6`, the direction of
    /// the line F->G, i.e. of the chord, so this rotation does not enter the predicted pitch.
    pub tip_slope_deg: f64,
    /// Deflection of the hinge hole E off the chord F-G, toward the floor (mm); enters the loop
    /// closure as the hinge shift `dE_b = -hinge_down_mm` ([`shift_canopy_hinge`]).
    pub hinge_down_mm: f64,
}

/// Canopy bending per unit flexural compliance, from the rigid statics of the row.
///
/// # Physics
///
/// The canopy is a straight Euler-Bernoulli beam of uniform rigidity EI along its line, with the
/// coordinate `s` measured from the tip toward the heel: tip `s = 0`, front column socket G at
/// `s_G = tip_along` (2207 mm), rear socket F at `s_F = s_G + L_FG` (3287 mm), shield pin E at
/// `s_E = s_G + L_EG cos(offset)` (3787 mm). As a free body it carries, all known from the rigid
/// statics: the transverse components (along `n = perp(u6)`, toward the floor when level) of the
/// front column force at G, the rear column force at F, the pin force at E, the canopy's weight
/// and the roof load `R`. The weight is spread along the beam from the tip to E with its
/// centroid at the centre of gravity ([`linear_load`]; a box girder's mass runs its whole length,
/// and as a point load at the CG it would leave the 2.2 m overhang ahead of G unloaded, whose sag
/// under its own weight is what a lowered support shows). The roof load is distributed: a rigid canopy
/// pressed into a Winkler (elastic) roof over the contact `[0, L]` (`L = min(contact, s_E)`)
/// carries a pressure linear in `s`, `q(s) = (R/L) (4 - 6d/L + 12 (d/L - 1/2) s/L)`, whose
/// resultant is R at `d = load_from_tip` (the statics' line of action). While `L/3 <= d <= 2L/3`
/// it is positive everywhere; outside, the contact is partial and `q` is the triangle of
/// centroid d (from the tip over `3d` when `d < L/3`, toward E over `3 (L - d)` when
/// `d > 2L/3`). The hogging moment at `s` is that of the loads on the tip side of the section,
/// `M(s) = sum f_j (s - s_j)_+ + int_0^s q(t) (s - t) dt`, and the deflection toward the floor
/// `v` obeys `v'' = M / EI` (same form in `s` as in the distance from the supports, the sign
/// of a cantilever's tip sinking under a down load). `W = int int M` from the tip is evaluated
/// by the trapezoidal rule on `CANOPY_STEPS` steps; `v = W / EI` up to a rigid motion.
///
/// The rigid model's canopy frame is the chord F-G (u6 runs from F to G, the tip hangs off G in
/// that frame), so the reference is the line through the deflected F and G:
/// `delta(s) = v(s) - v(s_G) - k (s - s_G)`, `k = (v(s_F) - v(s_G)) / L_FG`. Three numbers follow:
/// - the tip's deflection off the chord, `delta(0)`, moves the tip along `n`: `dh = delta(0) n_y`
///   (`n_y = cos theta6` = -cos(pitch), so a sinking tip lowers the height);
/// - the tangent at the tip turns by `delta'(0)` against the chord (a deflection growing toward
///   the tip is head-down). The pitch the reference measures is, by the convention of
///   REFERENCE.md, `pi - theta6`: the direction of the line F->G, which is the chord itself, so
///   this rotation is *not* added to the pitch (kept as [`CanopyBending::tip_slope_deg`]; a
///   reference reading the tangent at the tip would see it in addition). The chord's own
///   rotation comes from the loop closure below;
/// - the hinge hole E lies `delta(s_E)` off the chord toward the floor: the canopy closes its loop
///   with the shield as if the hole were moved there, a hinge shift through `J_g`.
///
/// For the overhang alone (tip load case) this reduces to the textbook cantilever, e.g. a uniform
/// `q` over the overhang `a = s_G` gives `delta(0) = q a^4 / (8 EI) + theta_G a`, `theta_G` the
/// rotation at G from the span G-F-E, which here is not a separate parameter: the span's moments
/// are those of the same statics, so one EI gives both parts (the data could not separate an
/// overhang rigidity from a span rigidity anyway: both scale with the same roof load).
///
/// Neglected: shear deformation (span-to-depth ~10, a few % of the deflection), a varying
/// section (one effective EI), the axial forces' second-order moments, and the bending by the
/// roof load's real distribution where it differs from the Winkler one (an independent model's
/// contact may be shorter; only the shape of `q`, not its resultant or centroid, is assumed).
pub fn canopy_bending(g: &Geometry, pose: &Pose, st: &Statics, contact_from_tip_mm: f64) -> CanopyBending {
    let p = g.params();
    let pt = &pose.points;
    let u6 = (pt.g - pt.f) / p.canopy_fg_mm;
    let n = [-u6.y, u6.x];
    let dot = |v: [f64; 2]| v[0] * n[0] + v[1] * n[1];
    let s_g = p.tip_along_mm;
    let s_f = s_g + p.canopy_fg_mm;
    let s_e = hinge_from_tip_mm(p);
    let e1 = (pt.g - pt.i) / pose.front_mm;
    let e2 = (pt.f - pt.h) / pose.rear_mm;
    let m = &p.masses;
    let wc = m.canopy_kg * m.gravity_mps2;
    // Point loads toward the floor (along n) and where they act.
    // Roof load: transverse component of the vertical resultant, distributed over the contact.
    let r_all = dot([0.0, -st.roof_load_n]);
    // The contact ends at E unless given; a longer one reaches onto the heel behind E, which the
    // beam then includes (a short cantilever behind the hinge).
    let l = if contact_from_tip_mm.is_finite() { contact_from_tip_mm.max(1.0) } else { s_e };
    let s_end = s_e.max(l);
    let d_load = st.load_from_tip_mm.unwrap_or(0.5 * l).max(0.0);
    // A contact cannot end before the load's line of action: a contact shrinking onto it
    // concentrates the load there, so a shorter one gets that limit, a point load at `d_load`.
    let (r, d, r_point) = if d_load < l { (r_all, d_load, 0.0) } else { (0.0, 0.5 * l, r_all) };
    let points = [
        (dot([e1.x, e1.y]) * st.front_column_n, s_g),
        (dot([e2.x, e2.y]) * st.rear_column_n, s_f),
        (dot([st.pin_e.x, st.pin_e.y]), s_e),
        (r_point, d_load),
    ];
    // Self-weight: distributed along the canopy from the tip to E, centroid at the centre of
    // gravity (a point load there would leave the overhang ahead of G unloaded; its sag under its
    // own weight is what a lowered support shows).
    let (w, d_w) = (dot([0.0, -wc]), (s_g - m.canopy_cg_mm[0]).clamp(0.0, s_e));
    let q = |t: f64| -> f64 { linear_load(r, d, l, t) + linear_load(w, d_w, s_e, t) };
    let h = s_end / CANOPY_STEPS as f64;
    // Cumulative roof force Q and first moment Q1 (trapezoidal), then M, W' and W.
    let (mut big_q, mut q1) = (0.0, 0.0);
    let (mut slope, mut w) = (0.0, 0.0);
    let mut prev_q = q(0.0);
    let mut prev_m = 0.0;
    let mut ws = Vec::with_capacity(CANOPY_STEPS + 1);
    ws.push(0.0);
    for k in 1..=CANOPY_STEPS {
        let s = k as f64 * h;
        let qk = q(s);
        big_q += 0.5 * h * (prev_q + qk);
        q1 += 0.5 * h * (prev_q * (s - h) + qk * s);
        prev_q = qk;
        let mut mk = s * big_q - q1;
        for &(f, sj) in &points {
            if s > sj {
                mk += f * (s - sj);
            }
        }
        let new_slope = slope + 0.5 * h * (prev_m + mk);
        w += 0.5 * h * (slope + new_slope);
        slope = new_slope;
        prev_m = mk;
        ws.push(w);
    }
    let at = |s: f64| {
        let x = (s / h).clamp(0.0, CANOPY_STEPS as f64);
        let k = (x.floor() as usize).min(CANOPY_STEPS - 1);
        let f = x - k as f64;
        ws[k] * (1.0 - f) + ws[k + 1] * f
    };
    let ei = CANOPY_EI_REF_NMM2;
    let (wg, wf, we) = (at(s_g) / ei, at(s_f) / ei, at(s_e) / ei);
    let k = (wf - wg) / (s_f - s_g);
    // W(0) = W'(0) = 0: delta(0) = -W(s_G) + k s_G, delta'(0) = -k.
    let tip = -wg + k * s_g;
    CanopyBending { tip_dh_mm: tip * n[1], tip_slope_deg: (-k).to_degrees(), hinge_down_mm: we - wg - k * (s_e - s_g) }
}

/// Intensity at `t` (N/mm, `0 <= t`) of a load of resultant `r` (N) spread over `[0, l]` with
/// its centroid at `d` (`0 <= d <= l`), linear in `t`: the pressure of a rigid body pressed into
/// an elastic bed, `(r/l) (4 - 6d/l + 12 (d/l - 1/2) t/l)`, positive everywhere while
/// `l/3 <= d <= 2l/3`; outside that the load is the triangle of centroid `d` (over `3d` from
/// `t = 0` when `d < l/3`, over `3 (l - d)` ending at `l` when `d > 2l/3`). See
/// [`canopy_bending`].
pub fn linear_load(r: f64, d: f64, l: f64, t: f64) -> f64 {
    if d < l / 3.0 {
        let b = 3.0 * d;
        if t < b { 2.0 * r / b * (1.0 - t / b) } else { 0.0 }
    } else if d > 2.0 * l / 3.0 {
        let b = 3.0 * (l - d);
        let t0 = l - b;
        if t > t0 && t <= l { 2.0 * r / b * (t - t0) / b } else { 0.0 }
    } else if t <= l {
        r / l * (4.0 - 6.0 * d / l + 12.0 * (d / l - 0.5) * t / l)
    } else {
        0.0
    }
}

/// Uncertainty (one standard deviation) of a pressure reading, MPa: the group force the statics
/// takes from it, [`ColumnSpec::group_force_n`], is uncertain by that much of the bore area.
pub const PRESSURE_SIGMA_MPA: f64 = 0.05;
/// Relative uncertainty (one standard deviation) of the configured self-weights: the masses are
/// plausible values, not weighed ones.
pub const WEIGHT_REL_SIGMA: f64 = 0.1;
/// Uncertainty (one standard deviation, mm, along each of the shield's axes) of the configured
/// shield's centre of gravity: like its mass a plausible value, not a weighed one (a shield of
/// 1.2 m from C to E with its tail beam: about 8 % of that). It matters to the links: their
/// forces come from the column forces and the shield's own weight alone (the canopy's weight
/// goes into the roof load the statics solve for), and the shield's weight acts on them by its
/// moment about C, so 100 mm of its centre of gravity move the link forces by about 8 kN, where
/// a link near zero force decides which side of its holes the pins sit on.
pub const SHIELD_CG_SIGMA_MM: f64 = 100.0;

/// Uncertainty (one standard deviation, N) of the two link forces `(N_AC, N_BD)` that the statics
/// computes at `pose` from the column group forces `f1`, `f2` (front, rear) and the configured
/// self-weights: each pressure reading uncertain by [`PRESSURE_SIGMA_MPA`], the weights by
/// [`WEIGHT_REL_SIGMA`] and the shield's centre of gravity by [`SHIELD_CG_SIGMA_MM`] along each
/// of its axes, independent, propagated through the statics. The equilibrium is linear in the
/// column forces, the weights and the centre of gravity's position, so each link force is
/// `N = a1 F1 + a2 F2 + N_w`, with the lever gains `a_i` and the weights' part `N_w` (the link
/// forces with both columns at zero force): `sigma^2 = (a1 s_F)^2 + (a2 s_F)^2 +
/// (WEIGHT_REL_SIGMA N_w)^2 + (b_u s_G)^2 + (b_t s_G)^2`, `s_F` the group force of
/// [`PRESSURE_SIGMA_MPA`], `b_u`, `b_t` the gains of the shield's centre of gravity along and
/// across the shield and `s_G` = [`SHIELD_CG_SIGMA_MM`], that part given as `cg_sigma_n`
/// ([`shield_cg_link_sigma_n`]). Why per row: the gains grow where the roof load sits close to where
/// the links carry nothing, and there a link force is a small difference of meganewtons, so a
/// constant uncertainty would trust its sign far more than the data allow. `None` where the
/// statics are singular at `pose`.
pub fn link_force_sigma_n(g: &Geometry, pose: &Pose, f1: f64, f2: f64, cg_sigma_n: [f64; 2]) -> Option<[f64; 2]> {
    let links = |a: f64, b: f64| g.statics(pose, a, b).map(|st| [st.rear_link_n, st.front_link_n]);
    let sigma = pressure_weight_sigma(g, links, f1, f2)?;
    Some(core::array::from_fn(|k| sigma[k].hypot(cg_sigma_n[k])))
}

/// The pressure readings' ([`PRESSURE_SIGMA_MPA`]) and the self-weights' ([`WEIGHT_REL_SIGMA`])
/// part of the uncertainty of statics outputs `out(F1, F2)` that are linear in the column group
/// forces and the weights, `N = a1 F1 + a2 F2 + N_w`: `sqrt((a1 s_F)^2 + (a2 s_F)^2 +
/// (WEIGHT_REL_SIGMA N_w)^2)` per output, `N_w = out(0, 0)`. Shared by [`link_force_sigma_n`]
/// and [`roof_load_sigma_n`]. `None` where `out` is.
fn pressure_weight_sigma<const N: usize>(
    g: &Geometry,
    out: impl Fn(f64, f64) -> Option<[f64; N]>,
    f1: f64,
    f2: f64,
) -> Option<[f64; N]> {
    let base = out(f1, f2)?;
    let weights = out(0.0, 0.0)?;
    // Linear in F1 and F2: a step of one meganewton gives the gains to round-off.
    let step = 1.0e6;
    let d1 = out(f1 + step, f2)?;
    let d2 = out(f1, f2 + step)?;
    let s_f = g.columns().group_force_n(PRESSURE_SIGMA_MPA);
    Some(core::array::from_fn(|k| {
        let (a1, a2) = ((d1[k] - base[k]) / step, (d2[k] - base[k]) / step);
        (a1 * s_f).hypot(a2 * s_f).hypot(WEIGHT_REL_SIGMA * weights[k])
    }))
}

/// How many of its standard deviations ([`roof_load_sigma_n`]) the roof load must be for the
/// breakdown to place it on the canopy ([`RowModel::placed_load_from_tip_mm`]): at ten, the load,
/// and so its position (a moment over it), is good to about a tenth. With the paper's support that
/// is about 95 kN (at S1, S2 = 1800, 1810 mm), a fiftieth of the rated 5200 kN.
pub const LOAD_PLACED_SIGMAS: f64 = 10.0;

/// Uncertainty (one standard deviation, N) of the roof load the statics computes at `pose` from
/// the column group forces `f1`, `f2` and the configured self-weights: as [`link_force_sigma_n`],
/// each pressure reading uncertain by [`PRESSURE_SIGMA_MPA`] and the weights by
/// [`WEIGHT_REL_SIGMA`], propagated through the equilibrium, which is linear in them: `R = a1 F1
/// + a2 F2 + R_w`, `sigma^2 = (a1 s_F)^2 + (a2 s_F)^2 + (WEIGHT_REL_SIGMA R_w)^2`. `None` where
/// the statics are singular at `pose`.
pub fn roof_load_sigma_n(g: &Geometry, pose: &Pose, f1: f64, f2: f64) -> Option<f64> {
    let roof = |a: f64, b: f64| g.roof_load(pose, a, b).map(|r| [r.roof_load_n]);
    pressure_weight_sigma(g, roof, f1, f2).map(|[s]| s)
}

/// The shield centre of gravity's part of [`link_force_sigma_n`] (N, rear and front link): the
/// change of the link forces at `pose` with the column group forces `f1`, `f2` when the
/// configured shield's centre of gravity moves by [`SHIELD_CG_SIGMA_MM`] along the shield and
/// across it, added in quadrature (`|b_u s_G|`, `|b_t s_G|` of [`link_force_sigma_n`]). Each
/// needs a geometry of its own, so a row computes it once, at its rigid pose
/// ([`RowModel::cg_link_sigma_n`]): the millimetres the effects move the pose change these gains
/// by a fraction of a per cent. `None` where the statics are singular at `pose`.
pub fn shield_cg_link_sigma_n(g: &Geometry, pose: &Pose, f1: f64, f2: f64) -> Option<[f64; 2]> {
    let links = |g: &Geometry| g.statics(pose, f1, f2).map(|st| [st.rear_link_n, st.front_link_n]);
    let base = links(g)?;
    let shifted = |axis: usize| {
        let mut p = *g.params();
        p.masses.shield_cg_mm[axis] += SHIELD_CG_SIGMA_MM;
        let moved = links(&Geometry::new(p).ok()?)?;
        Some([moved[0] - base[0], moved[1] - base[1]])
    };
    let (along, across) = (shifted(0)?, shifted(1)?);
    Some([along[0].hypot(across[0]), along[1].hypot(across[1])])
}

/// The expected sign of a force whose computed value `n` is uncertain by `sigma` (normal):
/// `erf(n / (sqrt 2 sigma))`. Why: a link's pins sit against their holes on the side its force
/// pushes them, so the clearance shortens it by `c` in compression and lengthens it in tension;
/// where the computed force is within its uncertainty of zero the side is unknown, and a hard
/// sign would move the prediction by the whole `2c` on a guess. Far from zero it is the sign.
pub fn expected_sign(n: f64, sigma: f64) -> f64 {
    if sigma > 0.0 {
        erf(n / (core::f64::consts::SQRT_2 * sigma))
    } else if n >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// The expected signs of the link forces `link_n` with uncertainties `sigma` ([`expected_sign`]).
fn link_signs(link_n: [f64; 2], sigma: [f64; 2]) -> [f64; 2] {
    [expected_sign(link_n[0], sigma[0]), expected_sign(link_n[1], sigma[1])]
}

/// The error function, Abramowitz and Stegun 7.1.26 (absolute error below 1.5e-7).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let poly =
        t * (0.254_829_592 + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let y = 1.0 - poly * (-x * x).exp();
    if x >= 0.0 { y } else { -y }
}

/// Column compression (mm) of a group carrying `force_n` whose known length is `length_mm`, at
/// compliance ratio `x = beta_ref / beta_e`: the fixed point `c = F / (n k(L - c))`, Eq. (17) at
/// the real (compressed) length. Falls back to the known length's stiffness where the compressed
/// length leaves the stroke.
pub fn compression_mm(cols: &ColumnSpec, x: f64, force_n: f64, length_mm: f64) -> f64 {
    if x == 0.0 {
        return 0.0;
    }
    let Some(k0) = cols.stiffness_n_per_mm(length_mm) else {
        return 0.0;
    };
    let n = f64::from(cols.per_group);
    let mut c = x * force_n / (n * k0);
    for _ in 0..3 {
        let k = cols.stiffness_n_per_mm(length_mm - c).unwrap_or(k0);
        c = x * force_n / (n * k);
    }
    c
}

/// The perturbations of one row under `th`: column length changes dS, link/hinge changes dg, and
/// the direct (not through the loop closure) change of (h mm, pitch deg) by the canopy bending,
/// the tip's deflection off the chord F-G ([`CanopyBending::tip_dh_mm`]; the pitch, of the
/// chord by REFERENCE.md, has no direct part). The bending ([`RowModel::canopy_under`]) is worked
/// out once for the hinge shift and the direct part.
pub fn perturbations(cols: &ColumnSpec, row: &RowModel, th: &Theta) -> ([f64; 2], [f64; 4], [f64; 2]) {
    let (dg, direct) = geometry_changes(row, th);
    (column_changes(cols, row, th), dg, direct)
}

/// The column length changes dS of [`perturbations`]: the sensor offsets and the compression,
/// which depend on `x` and the row's support's offsets alone.
pub fn column_changes(cols: &ColumnSpec, row: &RowModel, th: &Theta) -> [f64; 2] {
    let x = th[0];
    let o = th.offsets(row.group);
    let mut ds = [0.0; 2];
    for i in 0..2 {
        ds[i] = -o[i] - compression_mm(cols, x, row.column_n[i], row.s_mm[i] - o[i]);
    }
    ds
}

/// The link/hinge changes dg (L_AC, L_BD, E_a, E_b mm) of one millimetre of diametral clearance
/// on `row`: each link shortened by it on the side its expected force sign pushes the pins
/// (`-sgn N`, [`RowModel::link_sign`]), the canopy's hinge E moved by half of it along the pin
/// force on the canopy (`-P_E / (2 |P_E|)`). The first entry is the 140 mm pins' (A, C: the rear
/// link), the others the 101 mm pins' (B, D: the front link; E).
pub fn clearance_dg_per_mm(row: &RowModel) -> [f64; 4] {
    let pe = row.pin_e_local_n;
    let pe_norm = pe[0].hypot(pe[1]);
    let dir = if pe_norm > 0.0 { [pe[0] / pe_norm, pe[1] / pe_norm] } else { [0.0, 0.0] };
    [-row.link_sign[0], -row.link_sign[1], -0.5 * dir[0], -0.5 * dir[1]]
}

/// The link/hinge changes dg and the direct change of [`perturbations`]: the clearance and the
/// elastic effect, which leave the column lengths alone.
pub fn geometry_changes(row: &RowModel, th: &Theta) -> ([f64; 4], [f64; 2]) {
    let canopy = row.canopy_under(th);
    let (c, lambda, kappa) = (th[1], th[2], th[3]);
    let per_mn = 1e-6;
    let cl = clearance_dg_per_mm(row);
    let t = row.shield_t_local;
    let bend = kappa * per_mn * shield_bending_load_n(row);
    let dg = [
        c * cl[0] - lambda * per_mn * row.link_n[0],
        c * cl[1] - lambda * per_mn * row.link_n[1],
        c * cl[2] + bend * t[0],
        c * cl[3] + bend * t[1] - canopy.hinge_down_mm,
    ];
    (dg, [canopy.tip_dh_mm, 0.0])
}

/// Predicted (dh mm, dpitch deg) of one row under the effects of `th` (first-order in the
/// perturbations; compression's stiffness at the compressed length).
pub fn predict(cols: &ColumnSpec, row: &RowModel, th: &Theta) -> [f64; 2] {
    let (ds, dg, direct) = perturbations(cols, row, th);
    combine(row, ds, dg, direct)
}

/// `(dh, dpitch) = direct + J_S dS + J_g dg` of one row, the first-order model of [`predict`]
/// (kept apart so that a fit can change one part and reuse the other to the bit).
pub fn combine(row: &RowModel, ds: [f64; 2], dg: [f64; 4], direct: [f64; 2]) -> [f64; 2] {
    let mut out = direct;
    for (k, o) in out.iter_mut().enumerate() {
        *o += row.j_s[(k, 0)] * ds[0] + row.j_s[(k, 1)] * ds[1];
        for (j, d) in dg.iter().enumerate() {
            *o += row.j_g[k][j] * d;
        }
    }
    out
}

/// The exact (nonlinear) change of (h mm, pitch deg) of a row under `th`: the geometry perturbed
/// by this row's `dg`, the loop re-solved at the perturbed column lengths. `None` if the
/// perturbed mechanism does not assemble.
pub fn exact_delta(g: &Geometry, row: &RowModel, th: &Theta) -> Option<[f64; 2]> {
    perturbed_pose(g, row, th).map(|(_, _, delta)| delta)
}

/// The row's support under the effects of `th`: the geometry perturbed by the row's `dg` (`g`
/// itself where there is none), the pose re-solved at the perturbed column lengths, and the
/// exact change of (h mm, pitch deg) that makes ([`exact_delta`]). `None` if the perturbed
/// mechanism does not assemble.
fn perturbed_pose(g: &Geometry, row: &RowModel, th: &Theta) -> Option<(Geometry, Pose, [f64; 2])> {
    let (ds, dg, d) = perturbations(g.columns(), row, th);
    let gp = if dg.iter().all(|v| *v == 0.0) { *g } else { Geometry::new(perturb(g.params(), dg)).ok()? };
    let pose = gp.forward_cold(row.s_mm[0] + ds[0], row.s_mm[1] + ds[1]).pose?;
    let delta = [pose.height_mm - row.rigid[0] + d[0], pose.pitch_deg() - row.rigid[1] + d[1]];
    Some((gp, pose, delta))
}

/// How many of the four sides of their holes the links' pins could sit on in equilibrium under
/// the effects of `th`: each side (each link's pins pushed in or out by the clearance) moves the
/// support to a pose of its own, and a side is an equilibrium when the statics at that pose push
/// the pins to it, or leave the link within [`PIN_SLACK_SIGMAS`] times its force uncertainty
/// ([`link_force_sigma_n`]) of zero (a slack link, whose pins may sit anywhere in their play).
/// Far from zero link force that is one side, the statics' sign. Where a link carries little,
/// the clearance's own pose change can flip its force, and two or three sides are equilibria:
/// which one the support takes depends on how it was loaded, which no input records, so such a
/// row's height is uncertain by up to the jump between those poses (about `2 c` times the link's
/// leverage on the height). Zero where no side closes (a force that passes through zero within
/// the pose change); one without clearance (every side is the same pose).
pub fn pin_equilibria(g: &Geometry, r: &RowModel, th: &Theta) -> u8 {
    possible_sides(g, r, th).0
}

/// Half the spread of the exact change of (height mm, pitch deg) over the poses of the pin sides
/// a row could sit on under `th` ([`possible_sides`]), for [`RowModel::pin_spread`]. Zero
/// without clearance or where one side is the equilibrium. Which side such a row's pins took
/// depends on how the support was loaded, which no input records: treating the two extremes as
/// equally likely, `(max - min) / 2` is the standard deviation of the row's pose about their
/// middle.
pub fn pin_side_spread(g: &Geometry, r: &RowModel, th: &Theta) -> [f64; 2] {
    pin_sides(g, r, th).1
}

/// [`pin_equilibria`] and [`pin_side_spread`] of one row together, from one solve of each of the
/// four sides' poses.
pub fn pin_sides(g: &Geometry, r: &RowModel, th: &Theta) -> (u8, [f64; 2]) {
    let (count, sides) = possible_sides(g, r, th);
    let spread = core::array::from_fn(|k| {
        let (lo, hi) = sides
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.delta[k]), hi.max(p.delta[k])));
        if hi >= lo { 0.5 * (hi - lo) } else { 0.0 }
    });
    (count, spread)
}

/// The pin sides row `r` could sit on under `th`, each with the links' signs and the
/// exact change of (height mm, pitch deg) its pose makes, and how many of them are equilibria
/// ([`pin_equilibria`]): the sides in equilibrium, or every side whose pose assembles where none
/// closes (the force passes through zero within the pose change, so the pins may sit anywhere).
/// Without clearance every side is the same pose: one equilibrium, no list.
pub fn possible_sides(g: &Geometry, r: &RowModel, th: &Theta) -> (u8, Vec<PinSide>) {
    if th[Effect::CLEARANCE] == 0.0 {
        return (1, Vec::new());
    }
    let outcomes: Vec<(PinSide, bool)> = solved_sides(g, r, th)
        .map(|(side, force, sigma)| {
            let eq = (0..2).all(|k| force[k].signum() == side.sign[k] || force[k].abs() <= PIN_SLACK_SIGMAS * sigma[k]);
            (side, eq)
        })
        .collect();
    let count = outcomes.iter().filter(|(_, eq)| *eq).count() as u8;
    (count, outcomes.into_iter().filter(|(_, eq)| count == 0 || *eq).map(|(side, _)| side).collect())
}

/// One side of their holes the links' pins could sit on ([`possible_sides`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinSide {
    /// The links' signs on this side, as [`RowModel::link_sign`] (rear, front): +1 or -1, or
    /// between for a slack link's pins at rest between their sides ([`pin_states`]).
    pub sign: [f64; 2],
    /// The exact change of (height mm, pitch deg) the pose of this side makes.
    pub delta: [f64; 2],
}

/// Each of the four sides ([`PIN_SIDES`]) whose pose assembles under `th`, with the link forces
/// (N) and their uncertainties at that pose ([`side_link_forces`]). A side is an equilibrium
/// ([`pin_equilibria`]) when the statics there push each link's pins to it, or leave the link
/// within [`PIN_SLACK_SIGMAS`] of slack.
fn solved_sides<'a>(
    g: &'a Geometry,
    r: &'a RowModel,
    th: &'a Theta,
) -> impl Iterator<Item = (PinSide, [f64; 2], [f64; 2])> + 'a {
    PIN_SIDES.iter().filter_map(move |&sign| {
        side_link_forces(g, r, th, sign).map(|(force, sigma, delta)| (PinSide { sign, delta }, force, sigma))
    })
}

/// The four sides of their holes the two links' pins can sit on, as the links' signs (rear,
/// front; +1 compression, the link shortened by the clearance).
pub const PIN_SIDES: [[f64; 2]; 4] = [[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]];

/// The link forces (rear, front; N, compression positive), their uncertainties
/// ([`link_force_sigma_n`]) and the exact change of (height mm, pitch deg) with the pins on
/// `side` under the effects of `th`: the statics at the pose that side gives the support, with
/// the row's column forces. `None` where that pose does not assemble or its statics are singular.
fn side_link_forces(g: &Geometry, r: &RowModel, th: &Theta, side: [f64; 2]) -> Option<([f64; 2], [f64; 2], [f64; 2])> {
    let mut q = *r;
    q.link_sign = side;
    let (gp, pose, delta) = perturbed_pose(g, &q, th)?;
    let (f1, f2) = (q.column_n[0], q.column_n[1]);
    let st = gp.statics(&pose, f1, f2)?;
    Some(([st.rear_link_n, st.front_link_n], link_force_sigma_n(&gp, &pose, f1, f2, q.cg_link_sigma_n)?, delta))
}

/// The states a row's links' pins could be in under `th`, each with the exact change of
/// (height mm, pitch deg) its pose makes and its prior probability, for reading a row's state
/// from its reference where the statics leave it open (`select`'s `PinSideRead`):
/// - each of the four sides whose pose assembles ([`PIN_SIDES`]), its prior the chance that the
///   statics at that pose push each link's pins to it, given the computed forces' uncertainty
///   ([`link_force_sigma_n`]): the product over the two links of `Phi(side * N / sigma)`, `N` the
///   link's force at that side's pose. Near one for a side in equilibrium far from zero force,
///   near zero for a side the forces push the pins off; where the masses are uncertain, a side
///   just outside [`pin_equilibria`]'s count keeps the chance its force's uncertainty leaves it;
/// - a slack link: where one link's force changes sign between its pins' two sides (the other
///   link's pins on one side), that link carries nothing and its pins rest between the sides,
///   at the pose where its force is zero (linear between the two sides' forces, `t = -1 + 2 N- /
///   (N- - N+)` as its [`RowModel::link_sign`]): the only equilibrium where neither side closes,
///   and the boundary between two that do. Its prior is half the other link's side's chance, a
///   state the statics cannot weigh against the sides.
///
/// Empty without clearance.
pub fn pin_states(g: &Geometry, r: &RowModel, th: &Theta) -> Vec<(PinSide, f64)> {
    if th[Effect::CLEARANCE] == 0.0 {
        return Vec::new();
    }
    let solved: Vec<(PinSide, [f64; 2], [f64; 2])> = solved_sides(g, r, th).collect();
    // Chance that the statics push link `k`'s pins to `side` given its force there.
    let pushed = |side: f64, force: f64, sigma: f64| 0.5 * (1.0 + expected_sign(side * force, sigma));
    let mut states: Vec<(PinSide, f64)> = solved
        .iter()
        .map(|(side, force, sigma)| (*side, (0..2).map(|k| pushed(side.sign[k], force[k], sigma[k])).product()))
        .collect();
    for k in 0..2 {
        let o = 1 - k;
        for other in [1.0, -1.0] {
            let at = |t: f64| solved.iter().find(|(side, ..)| side.sign[k] == t && side.sign[o] == other);
            let (Some((_, plus, plus_sigma)), Some((_, minus, _))) = (at(1.0), at(-1.0)) else { continue };
            if plus[k].signum() == minus[k].signum() {
                continue;
            }
            let mut sign = [other; 2];
            sign[k] = -1.0 + 2.0 * minus[k] / (minus[k] - plus[k]);
            let Some(delta) = exact_delta(g, &RowModel { link_sign: sign, ..*r }, th) else { continue };
            states.push((PinSide { sign, delta }, 0.5 * pushed(other, plus[o], plus_sigma[o])));
        }
    }
    states
}

/// How many standard deviations of its computed force ([`link_force_sigma_n`]) a link may carry
/// against a pin side and still sit there in [`pin_equilibria`]: within that, the force's sign is
/// not known, and the link may as well be slack.
pub const PIN_SLACK_SIGMAS: f64 = 2.0;

/// Second-order correction and self-consistent forces. For every row, under the effects of `th`:
/// the geometry is perturbed and the loop re-solved (the exact model), the statics are
/// re-evaluated at that perturbed pose with the row's column forces (so the pin forces, and the
/// sign of a link force near zero, are those of the real pose, as on the machine), and the
/// difference between the exact and the first-order change is taken out of the residual the
/// fits explain (`resid = resid_rigid - (exact - linear)`). Called with the full model's fit,
/// iterated; the correction of an effect a subset does not contain is of second order in a
/// perturbation that subset misses by first order anyway.
pub fn second_order(g: &Geometry, rows: &mut [RowModel], th: &Theta) {
    let cols = g.columns();
    for r in rows.iter_mut() {
        let Some((gp, pose, exact)) = perturbed_pose(g, r, th) else { continue };
        if let (Some(st), Some(sigma)) = (
            gp.statics(&pose, r.column_n[0], r.column_n[1]),
            link_force_sigma_n(&gp, &pose, r.column_n[0], r.column_n[1], r.cg_link_sigma_n),
        ) {
            r.link_n = [st.rear_link_n, st.front_link_n];
            r.link_sigma_n = sigma;
            r.link_sign = link_signs(r.link_n, sigma);
            r.pin_e_local_n = to_canopy_frame(&pose, [st.pin_e.x, st.pin_e.y]);
            r.shield_t_local = shield_t_local(&pose);
        }
        r.pin_spread = pin_side_spread(g, r, th);
        let lin = predict(cols, r, th);
        r.resid = [r.resid_rigid[0] - (exact[0] - lin[0]), r.resid_rigid[1] - (exact[1] - lin[1])];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// J_S from the kinematics agrees with J_g's machinery: lengthening both links is not a
    /// column change, but the hinge shift along the canopy line must move the tip like a rigid
    /// translation of the canopy; check J_g against one-sided differences of the real solver.
    #[test]
    fn j_g_matches_direct_differences() {
        let g = Geometry::paper();
        let sens = Sensitivity::new(&g).unwrap();
        let (s1, s2) = (1900.0, 1880.0);
        let jg = sens.j_g(s1, s2).unwrap();
        let base = g.forward_cold(s1, s2).pose.unwrap();
        for k in 0..4 {
            let mut dg = [0.0; 4];
            dg[k] = 1e-3;
            let gp = Geometry::new(perturb(g.params(), dg)).unwrap();
            let p = gp.forward_cold(s1, s2).pose.unwrap();
            let dh = (p.height_mm - base.height_mm) / 1e-3;
            let dp = (p.pitch_deg() - base.pitch_deg()) / 1e-3;
            assert!((dh - jg[0][k]).abs() < 1e-3, "k {k}: {dh} vs {}", jg[0][k]);
            assert!((dp - jg[1][k]).abs() < 1e-5, "k {k}: {dp} vs {}", jg[1][k]);
        }
    }

    /// Canopy bending at a loaded pose: the tip sinks (height down, tangent head-down), linear in
    /// the compliance, and of the size beam theory gives for the overhang: a few mm at 1 GN m^2
    /// under MN loads, between the bare overhang cantilever and twice it.
    #[test]
    fn canopy_bending_sinks_the_tip() {
        let g = Geometry::paper();
        let pose = g.forward_cold(1900.0, 1880.0).pose.unwrap();
        let st = g.column_forces_for_load(&pose, 4.0e6, 1800.0).unwrap();
        let b = canopy_bending(&g, &pose, &st, CANOPY_CONTACT_FROM_TIP_MM);
        assert!(b.tip_dh_mm < 0.0 && b.tip_slope_deg < 0.0, "{b:?}");
        // Overhang share of a uniform q = R / L over the overhang a: q a^4 / (8 EI).
        let l = g.params().tip_along_mm + g.params().canopy_eg_mm;
        let a = g.params().tip_along_mm;
        let cant = 4.0e6 / l * a.powi(4) / (8.0 * CANOPY_EI_REF_NMM2);
        assert!(-b.tip_dh_mm > 0.5 * cant && -b.tip_dh_mm < 4.0 * cant, "{b:?} vs {cant}");
        // Self-weight alone bends it little.
        let st0 = g.column_forces_for_load(&pose, 1.0, 1800.0).unwrap();
        let b0 = canopy_bending(&g, &pose, &st0, CANOPY_CONTACT_FROM_TIP_MM);
        assert!(b0.tip_dh_mm.abs() < 0.05 * b.tip_dh_mm.abs(), "{b0:?}");
    }

    /// A lowered canopy (no roof load) sags at the tip under its own weight spread along it: of
    /// the size of the bare overhang cantilever under that weight's share, `q a^4 / (8 EI)`
    /// with `q = W / s_E` (the rotation at G adds to it), where a point load at the centre of
    /// gravity, 300 mm ahead of G, would give under a fifth of it.
    #[test]
    fn self_weight_sags_the_overhang() {
        let g = Geometry::paper();
        let pose = g.forward_cold(1900.0, 1880.0).pose.unwrap();
        let st = g.column_forces_for_load(&pose, 1.0, 1800.0).unwrap();
        let b = canopy_bending(&g, &pose, &st, CANOPY_CONTACT_FROM_TIP_MM);
        let p = g.params();
        let w = p.masses.canopy_kg * p.masses.gravity_mps2;
        let a = p.tip_along_mm;
        let cant = w / hinge_from_tip_mm(p) * a.powi(4) / (8.0 * CANOPY_EI_REF_NMM2);
        assert!(b.tip_dh_mm < 0.0 && -b.tip_dh_mm > 0.8 * cant && -b.tip_dh_mm < 3.0 * cant, "{b:?} vs {cant}");
        // The same weight as a point at the centre of gravity, cantilevered from G.
        let x = p.masses.canopy_cg_mm[0];
        let point = w * x * x * (3.0 * a - x) / (6.0 * CANOPY_EI_REF_NMM2);
        assert!(-b.tip_dh_mm > 5.0 * point, "{b:?} vs {point}");
    }

    /// An input row at column lengths `s1`, `s2` (mm) and pressures `p1`, `p2` (MPa), the
    /// reference's readings zero (these tests look at the row model, not at residuals).
    fn observation(s1: f64, s2: f64, p1: f64, p2: f64) -> Observation {
        Observation {
            line: 2,
            s_front_mm: s1,
            s_rear_mm: s2,
            p_front_mpa: p1,
            p_rear_mpa: p2,
            h_meas_mm: 0.0,
            pitch_meas_deg: 0.0,
            support: None,
            t_s: None,
        }
    }

    /// The paper's support, a row whose links carry little and one far from zero force, and a
    /// clearance of 1.6 mm (`pins_near_zero_force_have_two_equilibria`).
    fn near_and_far_from_zero_force() -> (Geometry, Vec<RowModel>, Theta) {
        let g = Geometry::paper();
        let sens = Sensitivity::new(&g).unwrap();
        let (rows, bad) = prepare(
            &g,
            &sens,
            &[
                observation(1889.060105676357, 1892.6022576686125, 9.125982640692174, 24.715282891954665),
                observation(1900.0, 1880.0, 25.0, 20.0),
            ],
        );
        assert!(bad.is_empty(), "{bad:?}");
        (g, rows, Theta::from([0.86, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    }

    /// A row whose links carry little (roof load about 2.7 MN, 3 010 mm from the tip, the canopy
    /// nearly level; a blind dataset's row): with 1.6 mm of clearance "rear link in compression,
    /// front in tension" (the rigid statics' sign) and the other way round are both equilibria
    /// (so is a third side), more than 3 mm of height apart, and the row's weight carries half
    /// that. Far from zero force only the statics' side is.
    #[test]
    fn pins_near_zero_force_have_two_equilibria() {
        let (g, rows, th) = near_and_far_from_zero_force();
        let r = &rows[0];
        assert!(r.link_n[0] > 0.0 && r.link_n[1] < 0.0, "{:?}", r.link_n);
        assert!(pin_equilibria(&g, r, &th) >= 2);
        let height = |side: [f64; 2]| {
            let mut q = *r;
            q.link_sign = side;
            exact_delta(&g, &q, &th).unwrap()[0]
        };
        let jump = (height([1.0, -1.0]) - height([-1.0, 1.0])).abs();
        assert!(jump > 3.0);
        // The row's pose is uncertain by at least half that jump (the spread covers every side
        // in equilibrium), the far row's not at all.
        let spread = pin_side_spread(&g, r, &th);
        assert!(spread[0] >= 0.5 * jump - 1e-9 && spread[1] > 0.0, "{spread:?} {jump}");
        let far = &rows[1];
        assert!(far.link_n.iter().all(|n| n.abs() > 2.0e5), "{:?}", far.link_n);
        assert_eq!(pin_equilibria(&g, far, &th), 1);
        assert_eq!(pin_side_spread(&g, far, &th), [0.0; 2]);
        // Without clearance every side is the same pose: one equilibrium.
        let rigid_pins = Theta::from([0.86, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(pin_equilibria(&g, r, &rigid_pins), 1);
        assert_eq!(pin_side_spread(&g, r, &rigid_pins), [0.0; 2]);
    }

    /// The states the pins of the row of `pins_near_zero_force_have_two_equilibria` could be in:
    /// the four sides, each with its pose's change and a prior in [0, 1], the sides in
    /// equilibrium likelier than those the forces push the pins off; and slack links, whose sign
    /// lies strictly between the sides' and whose pose lies between theirs, where that link's
    /// force changes sign between its sides (checked by solving the statics there: about zero
    /// force). Far from zero force the statics' side has a prior near one and the others near
    /// zero, and no link is slack.
    #[test]
    fn pin_states_are_the_sides_and_slack_links() {
        let (g, rows, th) = near_and_far_from_zero_force();
        let r = &rows[0];
        let states = pin_states(&g, r, &th);
        let sides: Vec<&(PinSide, f64)> =
            states.iter().filter(|(s, _)| s.sign.iter().all(|v| v.abs() == 1.0)).collect();
        assert_eq!(sides.len(), 4, "{states:?}");
        assert!(states.iter().all(|(_, p)| (0.0..=1.0).contains(p)), "{states:?}");
        let (_, eq) = possible_sides(&g, r, &th);
        let least_eq = sides.iter().filter(|(s, _)| eq.iter().any(|e| e.sign == s.sign)).map(|(_, p)| *p);
        let most_off = sides.iter().filter(|(s, _)| !eq.iter().any(|e| e.sign == s.sign)).map(|(_, p)| *p);
        assert!(least_eq.fold(1.0, f64::min) > most_off.fold(0.0, f64::max), "{states:?}");
        let slack: Vec<&(PinSide, f64)> = states.iter().filter(|(s, _)| s.sign.iter().any(|v| v.abs() < 1.0)).collect();
        assert!(!slack.is_empty(), "{states:?}");
        for (s, _) in slack {
            let k = if s.sign[0].abs() < 1.0 { 0 } else { 1 };
            let at = |t: f64| {
                let mut sign = s.sign;
                sign[k] = t;
                sides.iter().find(|(x, _)| x.sign == sign).unwrap().0.delta[0]
            };
            let (lo, hi) = (at(-1.0).min(at(1.0)), at(-1.0).max(at(1.0)));
            assert!(s.delta[0] > lo - 0.05 && s.delta[0] < hi + 0.05, "{s:?} between {lo} and {hi}");
            let q = RowModel { link_sign: s.sign, ..*r };
            let (gp, pose, _) = perturbed_pose(&g, &q, &th).unwrap();
            let st = gp.statics(&pose, q.column_n[0], q.column_n[1]).unwrap();
            let force = [st.rear_link_n, st.front_link_n][k];
            assert!(force.abs() < 3.0e3, "{s:?}: the slack link carries {force} N");
        }
        let far = &rows[1];
        let states = pin_states(&g, far, &th);
        assert_eq!(states.len(), 4, "{states:?}");
        let statics_side = far.link_n.map(f64::signum);
        for (s, p) in &states {
            if s.sign == statics_side { assert!(*p > 0.999, "{states:?}") } else { assert!(*p < 1e-3, "{states:?}") }
        }
        assert!(pin_states(&g, r, &Theta::from([0.86, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])).is_empty());
    }

    /// A row of a blind dataset (roof load 1.8 MN, rear link 2.5 kN against an uncertainty of
    /// 5.3 kN) with 1.9 mm of clearance: only one side pushes both pins strictly to it, but on
    /// another the rear link carries less than twice its force uncertainty, slack, so its pins may
    /// sit there too: more equilibria than one.
    #[test]
    fn a_slack_link_is_an_equilibrium() {
        let g = Geometry::paper();
        let sens = Sensitivity::new(&g).unwrap();
        let (rows, bad) = prepare(
            &g,
            &sens,
            &[observation(1444.8869630366528, 1465.8306892296775, 8.280975361123247, 14.435132784676071)],
        );
        assert!(bad.is_empty(), "{bad:?}");
        let r = &rows[0];
        let th = Theta::from([0.0, 1.9, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let (mut strict, mut slack) = (0, 0);
        for side in PIN_SIDES {
            let (n, sigma, _) = side_link_forces(&g, r, &th, side).unwrap();
            if n[0].signum() == side[0] && n[1].signum() == side[1] {
                strict += 1;
            } else if (0..2).all(|k| n[k].signum() == side[k] || n[k].abs() <= PIN_SLACK_SIGMAS * sigma[k]) {
                slack += 1;
            }
        }
        assert_eq!(strict, 1);
        assert!(slack >= 1);
        assert_eq!(pin_equilibria(&g, r, &th), strict + slack);
    }

    /// The contact model: at a tabulated contact, `canopy_under` is that contact's bending
    /// exactly; between nodes close to it; and it meets the linear model as `phi -> 0+`.
    #[test]
    fn canopy_under_is_the_bending_of_the_fitted_contact() {
        let g = Geometry::paper();
        let sens = Sensitivity::new(&g).unwrap();
        let (s1, s2, p1, p2) = (1900.0, 1880.0, 25.0, 20.0);
        let (rows, bad) = prepare(&g, &sens, &[observation(s1, s2, p1, p2)]);
        assert!(bad.is_empty(), "{bad:?}");
        let row = &rows[0];
        let pose = g.forward_cold(s1, s2).pose.unwrap();
        let st = g.statics(&pose, g.group_force_n(p1), g.group_force_n(p2)).unwrap();
        let s_e = hinge_from_tip_mm(g.params());
        let phi = 2.0;
        let theta = |phi: f64, psi: f64| Theta::from([0.0, 0.0, 0.0, 0.0, phi, psi, 0.0, 0.0]);
        // The load acts 2690 mm from the tip: contacts from 3162 mm (dL -0.625) on carry it.
        assert!((st.load_from_tip_mm.unwrap() - 2690.0).abs() < 1.0, "{:?}", st.load_from_tip_mm);
        for (dl_m, rel) in [(-0.5, 1e-12), (0.25, 1e-12), (0.375, 0.02), (-0.375, 0.02)] {
            let b = row.canopy_under(&theta(phi, phi * dl_m));
            let exact = canopy_bending(&g, &pose, &st, s_e + 1000.0 * dl_m);
            for (got, want) in [(b.tip_dh_mm, exact.tip_dh_mm), (b.hinge_down_mm, exact.hinge_down_mm)] {
                assert!(
                    (got - phi * want).abs() <= rel * (phi * want).abs() + 1e-12,
                    "dL {dl_m}: {got} vs {}",
                    phi * want
                );
            }
        }
        let linear = row.canopy_under(&theta(0.0, 0.3));
        let near = row.canopy_under(&theta(1e-9, 0.3));
        assert!(linear.tip_dh_mm != 0.0 && (near.tip_dh_mm - linear.tip_dh_mm).abs() < 1e-6, "{near:?} vs {linear:?}");
        assert!((near.hinge_down_mm - linear.hinge_down_mm).abs() < 1e-6, "{near:?} vs {linear:?}");
    }

    /// erf against tabulated values, and the expected sign's limits.
    #[test]
    fn expected_sign_is_erf_of_the_force_over_its_uncertainty() {
        for (x, v) in [(0.0, 0.0), (0.5, 0.520_499_877_8), (1.0, 0.842_700_792_9), (2.0, 0.995_322_265_0)] {
            assert!((erf(x) - v).abs() < 2e-7 && (erf(-x) + v).abs() < 2e-7, "erf({x}) = {}", erf(x));
        }
        assert_eq!(expected_sign(3.0e5, 1.0e4), 1.0);
        assert_eq!(expected_sign(-3.0e5, 1.0e4), -1.0);
        assert_eq!(expected_sign(-1.0, 0.0), -1.0);
    }

    /// The link forces' uncertainty is the propagation of the pressure, weight and shield centre
    /// of gravity uncertainties through the statics: checked against the statics re-solved with
    /// each input moved by one standard deviation (the centre of gravity the other way: the
    /// forces are linear in them), and no smaller than the weights' part.
    #[test]
    fn link_force_sigma_propagates_pressures_and_weights() {
        let g = Geometry::paper();
        let pose = g.forward_cold(1800.0, 1810.0).pose.unwrap();
        let (f1, f2) = (g.group_force_n(20.0), g.group_force_n(12.0));
        let sigma = link_force_sigma_n(&g, &pose, f1, f2, shield_cg_link_sigma_n(&g, &pose, f1, f2).unwrap()).unwrap();
        let links = |g: &Geometry, a: f64, b: f64| {
            let st = g.statics(&pose, a, b).unwrap();
            [st.rear_link_n, st.front_link_n]
        };
        let base = links(&g, f1, f2);
        let s_f = g.group_force_n(PRESSURE_SIGMA_MPA);
        let mut heavy = *g.params();
        heavy.masses.canopy_kg *= 1.0 + WEIGHT_REL_SIGMA;
        heavy.masses.shield_kg *= 1.0 + WEIGHT_REL_SIGMA;
        let heavy = Geometry::new(heavy).unwrap();
        let moved = |axis: usize| {
            let mut p = *g.params();
            p.masses.shield_cg_mm[axis] -= SHIELD_CG_SIGMA_MM;
            Geometry::new(p).unwrap()
        };
        let (back, down) = (moved(0), moved(1));
        for k in 0..2 {
            let d1 = links(&g, f1 + s_f, f2)[k] - base[k];
            let d2 = links(&g, f1, f2 + s_f)[k] - base[k];
            let dw = links(&heavy, f1, f2)[k] - base[k];
            // Moved the other way: the forces are linear in the centre of gravity's position.
            let (du, dt) = (links(&back, f1, f2)[k] - base[k], links(&down, f1, f2)[k] - base[k]);
            let expect = (d1 * d1 + d2 * d2 + dw * dw + du * du + dt * dt).sqrt();
            assert!((sigma[k] - expect).abs() < 1e-6 * expect, "link {k}: {} vs {expect}", sigma[k]);
            assert!(sigma[k] >= dw.abs() && sigma[k] > 1.0e3, "link {k}: {sigma:?}");
        }
        // The centre of gravity's part, kept from the rigid pose, moves by under 1 % over
        // the millimetres the effects move a pose (here both columns 3 mm shorter, links 2 mm).
        let cg = shield_cg_link_sigma_n(&g, &pose, f1, f2).unwrap();
        let gp = Geometry::new(perturb(g.params(), [-2.0, -2.0, 0.0, 0.0])).unwrap();
        let moved = gp.forward_cold(1797.0, 1807.0).pose.unwrap();
        let cg_moved = shield_cg_link_sigma_n(&gp, &moved, f1, f2).unwrap();
        for k in 0..2 {
            assert!((cg_moved[k] / cg[k] - 1.0).abs() < 0.01, "link {k}: {cg:?} vs {cg_moved:?}");
            assert!(cg[k] > 1.0e3, "link {k}: {cg:?}");
        }
    }

    /// A support lowered from the roof (5 kN of roof load, the pressure readings' noise) gets no
    /// load position for the breakdown, though the statics compute one; one under a real load
    /// (1 MN) keeps the statics' position. The threshold is the doc's: about 95 kN.
    #[test]
    fn a_lowered_support_has_no_load_position() {
        let g = Geometry::paper();
        let sens = Sensitivity::new(&g).unwrap();
        let (s1, s2) = (1800.0, 1810.0);
        let pose = g.forward_cold(s1, s2).pose.unwrap();
        let per_mpa = g.group_force_n(1.0);
        let at = |roof_n: f64| {
            let st = g.column_forces_for_load(&pose, roof_n, 2400.0).unwrap();
            observation(s1, s2, st.front_column_n / per_mpa, st.rear_column_n / per_mpa)
        };
        let (rows, bad) = prepare(&g, &sens, &[at(5.0e3), at(1.0e6)]);
        assert!(bad.is_empty(), "{bad:?}");
        let (light, loaded) = (&rows[0], &rows[1]);
        assert!((light.load_from_tip_mm.unwrap() - 2400.0).abs() < 1.0, "{:?}", light.load_from_tip_mm);
        assert_eq!(light.placed_load_from_tip_mm(), None);
        assert!((loaded.placed_load_from_tip_mm().unwrap() - 2400.0).abs() < 1.0);
        let threshold_kn = LOAD_PLACED_SIGMAS * light.roof_load_sigma_n / 1e3;
        assert!((50.0..120.0).contains(&threshold_kn), "{threshold_kn} kN");
        // Linear in the pressures and the weights: the sigma is the change of the load with each
        // reading moved by its uncertainty and the weights by theirs, in quadrature.
        let s_f = g.group_force_n(PRESSURE_SIGMA_MPA);
        let roof = |a: f64, b: f64| g.roof_load(&pose, a, b).unwrap().roof_load_n;
        let (f1, f2) = (light.column_n[0], light.column_n[1]);
        let (d1, d2) = (roof(f1 + s_f, f2) - roof(f1, f2), roof(f1, f2 + s_f) - roof(f1, f2));
        let dw = WEIGHT_REL_SIGMA * roof(0.0, 0.0);
        let expect = (d1 * d1 + d2 * d2 + dw * dw).sqrt();
        assert!((light.roof_load_sigma_n - expect).abs() < 1e-6 * expect, "{} vs {expect}", light.roof_load_sigma_n);
    }

    #[test]
    fn linear_load_has_its_resultant_and_centroid() {
        for (d, l) in [(1500.0, 3787.0), (2500.0, 3787.0), (3000.0, 3787.0), (900.0, 3787.0)] {
            let n = 20_000;
            let h = l / n as f64;
            let (mut r, mut m) = (0.0, 0.0);
            for k in 0..n {
                let t = (k as f64 + 0.5) * h;
                let q = linear_load(1.0e6, d, l, t);
                assert!(q >= 0.0, "negative pressure at {t} for d = {d}");
                r += q * h;
                m += q * t * h;
            }
            assert!((r - 1.0e6).abs() < 1e-3 * 1.0e6 && (m / r - d).abs() < 1.0, "d = {d}: R {r}, at {}", m / r);
        }
    }

    #[test]
    fn compression_matches_eq17() {
        let cols = ColumnSpec::paper();
        // x = 1: the column's own Eq. (17), ~8 mm per column group at the rated load.
        let f = cols.group_force_n(31.3);
        let c = compression_mm(&cols, 1.0, f, 2119.2297);
        let c0 = cols.group_compression_mm(f, 2119.2297).unwrap();
        // Near full extension the rod-side term A2 / (L - L1) dominates Eq. (17)'s change: the
        // compressed column (longer rod-side oil column) is softer, so a little more compression.
        assert!(c > c0 && (c - c0) / c0 < 0.05, "{c} vs {c0}");
        assert_eq!(compression_mm(&cols, 0.0, f, 2000.0), 0.0);
    }

    #[test]
    fn hinge_shift_round_trip() {
        let mut p = GeometryParams::paper();
        let (eg, off) = (p.canopy_eg_mm, p.canopy_offset_rad);
        shift_canopy_hinge(&mut p, 0.3, -0.2);
        shift_canopy_hinge(&mut p, -0.3, 0.2);
        assert!((p.canopy_eg_mm - eg).abs() < 1e-9 && (p.canopy_offset_rad - off).abs() < 1e-12);
    }

    #[test]
    fn mask_labels() {
        assert_eq!(Effect::mask_label(0), "rigid");
        assert_eq!(
            Effect::mask_label(Effect::Compression.bit() | Effect::SensorOffset.bit()),
            "compression+sensor_offset"
        );
        assert_eq!(Effect::from_name("elastic"), Some(Effect::Elastic));
    }
}
