//! Diagnosis of the sim-to-real gap of the rigid attitude model: where the residuals lie, which
//! unmodelled physical effect explains them, how far they shrink once it is added, all checked
//! on withheld rows.
//!
//! The input is one row per observed pose ([`input`]): the column lengths the system knows
//! (S1, S2), the rodless-chamber pressures (p1, p2) and an independent measurement of the support
//! height and canopy pitch. The rigid model ([`shieldpose_kinematics`]) predicts height and pitch
//! from S1, S2 alone; the residual `r = measured - rigid` is what the effects must explain.
//!
//! # Effect models
//!
//! Every effect is a small perturbation of the mechanism, driven by the forces of the rigid
//! statics at that row's pose and pressures: group forces `F_i = n p_i A1`, the link axial forces
//! `N_AC`, `N_BD` (compression positive) and the pin force on the canopy at E, `P_E`. Every
//! perturbation is a change of the column lengths `dS = (dS1, dS2)` or of the *link and hinge
//! geometry* `dg = (dL_AC, dL_BD, dE_a, dE_b)` (two effective link lengths and the shift of the
//! canopy's hinge hole relative to the shield's pin E, in the canopy frame: `a` along u(theta6),
//! `b` along perp(u(theta6))). Its effect on the attitude is first-order,
//!
//! ```text
//!   (dh, dpitch) = J_S dS + J_g dg
//! ```
//!
//! with `J_S` = d(h, pitch)/d(S1, S2) (the attitude Jacobian of the kinematics) and `J_g` the
//! sensitivity to the four geometry perturbations, both evaluated per row at the rigid pose by
//! central differences of the real solver on perturbed geometries ([`model`]). Perturbations are
//! at most ~10 mm on lengths of ~1000 mm, so the neglected second-order terms are ~0.01 mm; the
//! tests generate data with the exact nonlinear model (perturbed geometry, re-solved loop) and
//! fit this linearised one.
//!
//! - `compression` (parameter: effective bulk modulus beta_e, MPa; fitted as the compliance
//!   ratio `x = beta_ref / beta_e`, `beta_ref` the configured 1820 MPa, so that "no compression"
//!   is `x = 0` and not `beta_e = inf`). The known lengths are set/flow lengths; the real column
//!   is shorter by `c_i = F_i / (n k(L_i))`, Eq. (17) `k = beta_e (A1 / L1 + A2 / (L - L1))`,
//!   `L1 = L_i - 1193` (Eq. (18)) at the real length `L_i = S_i - o_i - c_i` (fixed point):
//!   `dS_i = -c_i`.
//! - `clearance` (parameter: diametral pin clearance c, hole minus pin, mm, one value for both
//!   pin classes of Table 4: 101/100 at B, D, E and 140/139 at A, C). A pin sits against its hole
//!   in the direction of the joint force, so the hole centre of the body receiving force `P`
//!   lies `c/2` from the pin centre, against `P`. For the two-force links this shortens the
//!   effective link by `c/2` at each end when it is in compression and lengthens it in tension:
//!   `dL_AC = -c sgn(N_AC)`, `dL_BD = -c sgn(N_BD)`, where the sign is the expected one under the
//!   statics' force uncertainty, `erf(N / (sqrt 2 sigma))` ([`model::expected_sign`];
//!   [`model::link_force_sigma_n`] propagates the uncertainty of the pressure readings, the
//!   self-weights and the shield's centre of gravity through the statics, row by row (the
//!   configured masses are plausible values, not weighed ones): a force within its uncertainty
//!   of zero leaves the pin's side unknown; a shield far heavier or lighter than configured
//!   moves them further, so the whole diagnosis is also run at half and twice its weight,
//!   [`select::ShieldWeight`]); at E the canopy sinks along its pin force:
//!   `dE = -(c/2) P_E / |P_E|`. The sign follows the load; the size does not. One `c` for all
//!   five pins: of Table 4's two classes (140 mm pins A, C; 101 mm pins B, D, E) the data fix
//!   one mix, reported beside it as `large_pin_weight` (the 140 mm pins' weight in `c`) with the
//!   correlation of the two classes' signatures (`pin_class_correlation`;
//!   [`select::large_pin_weight`]).
//! - `elastic` (parameters: link compliance lambda and shield end compliance kappa, mm/MN, the
//!   canopy's flexural compliance `phi = 1 GN m^2 / EI`, and `psi` for the unmeasured roof
//!   contact): the links shorten under their axial force, `dL_AC = -lambda N_AC`,
//!   `dL_BD = -lambda N_BD`, and the shield, a cantilever from its link lugs at C, bends at E
//!   across its line C->E under the canopy's pin force and its own weight: `dE = kappa P_t t`,
//!   `t = perp(u(theta4))`, `P_t` the transverse end load ([`model::shield_bending_load_n`]),
//!   `kappa = L_CE^3 / (3 EI)` its end compliance. The canopy bends as a beam on its supports E,
//!   F, G under the column, pin and roof loads of the statics (the roof load spread over the
//!   canopy as on an elastic roof, resultant and line of action from the statics): the tip sinks
//!   off the chord F-G, which enters the height directly, and the hinge hole E moves off the
//!   chord, which enters through the loop closure (`dE_b`) and turns the chord F-G, whose
//!   direction is the pitch (`pi - theta6`, REFERENCE.md). Under MN roof loads the overhang ahead
//!   of G dominates: a few mm at the tip for EI ~ 1 GN m^2 ([`model::canopy_bending`] has the
//!   derivation and the assumptions). How far the roof touches the canopy is not measured: the
//!   contact's length is fitted: `psi = phi dL` for a contact `dL` metres longer than tip-to-E,
//!   the bending of each row tabulated over contacts from 2.25 m shorter to 1.25 m longer and
//!   interpolated ([`model::RowModel::canopy_under`]; to first order in `dL` the model is linear
//!   in `phi` and `psi`). One effect, four parameters; reported as `canopy_ei_gn_m2` with its
//!   interval and `roof_contact_beyond_hinge_mm`.
//! - `sensor_offset` (parameters: o1, o2 mm, sensor reading minus true length): `dS_i = -o_i`.
//!   Rows of several supports (the `support` column) are diagnosed as one type of support: the
//!   physical parameters above are shared, and each support has its own o1, o2 (its own length
//!   sensors) and its own roof contact `psi` (its own roof) ([`model::Theta`]).
//!
//! # Selection
//!
//! Every subset of the four effects (16 models, the rigid one included) is fitted by nonlinear
//! least squares ([`fit`], the `levenberg-marquardt` crate) on training rows and scored on
//! withheld rows: K contiguous blocks in time order (`t_s` where every row of a support has it,
//! else file order; K = 5; of each support's rows where there are several, so each block holds a
//! stretch of every support), so each block is predicted by a fit that never saw its neighbours.
//! Residuals are weighted by the noise floor of each channel, estimated from the residual scatter
//! of the full model fitted on all rows whose pins have one side to sit on: a constant (the
//! reference's noise) plus a part growing with the roof load (the effects' own model error, above
//! all the unmeasured spread of the roof load over the canopy, see [`select`]). A row whose pins
//! could sit on more than one side also carries the spread of those sides' poses
//! ([`model::RowModel::pin_spread`]). A subset with fewer
//! effects is preferred unless the best subset beats it on the withheld rows by more than noise:
//! by more than twice the standard error of the paired per-row difference of withheld chi^2 and
//! by more than a materiality margin ([`select::SelectionRule`]). A block that the verdict's
//! model, or the verdict with one more effect, fitted without it predicts to more than its
//! noise is extrapolated to, not predicted ([`select::BlindBlock`]): it is named and left out of
//! the selection, made once more on the others where they are at least half. The elastic
//! compliances are bounded at zero in the fit (no material has a negative one; a free fit would bend a weakly
//! determined compliance negative to soak up another part's mismatch); fits with a negative
//! compression compliance or clearance are not eligible, nor a compression whose bulk modulus is
//! confidently stiffer than any column's fluid ([`select::MAX_BULK_MODULUS_MPA`]: it is then a
//! sliver of another load-dependent effect, not oil). Where two effects are confounded
//! (their free parameters correlate above 0.95 in the joint fit, a parameter held at its bound
//! not counted, or two different subsets are equally good)
//! the diagnosis says so and names the data that would separate them. Before the selection, a
//! reference reading far off the full model fitted to all rows ([`select::MISREAD_SIGMAS`]) is
//! left out as a misread and the diagnosis made again without it.
//!
//! # Layout
//! - [`input`]: the CSV reader.
//! - [`model`]: per-row rigid solution, statics and sensitivities; the effect equations.
//! - [`fit`]: the least-squares fit of one subset on some rows.
//! - [`select`]: the whole diagnosis ([`diagnose`]) and its result ([`Diagnosis`]).
//! - [`report`]: terminal summary and the Markdown + SVG report; [`svg`]: the plot writer.
//! - [`synth`]: the diagnosis's own synthetic data generator (tests and `--blind-check-source
//!   synthetic`; *not* an independent model).
//! - [`blind`]: the blind-check driver, generic over a [`blind::DatasetSource`].
//! - [`twin_source`]: the digital twin (`shieldpose-sim`) as the independent blind-check source,
//!   and the mapping of the twin's parameters to the diagnosis's.
#![deny(missing_docs)]

pub mod blind;
pub mod fit;
pub mod input;
pub mod model;
pub mod report;
pub mod select;
pub mod svg;
pub mod synth;
pub mod twin_source;

pub use input::{Dataset, Observation, SkippedRow, parse_csv};
pub use model::Effect;
pub use select::{Diagnosis, Options, diagnose};

/// Why a diagnosis could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiagnoseError {
    /// The CSV has no header line.
    #[error(
        "the input is empty: expected a CSV header line with s_front_mm, s_rear_mm, p_front_mpa, p_rear_mpa, h_meas_mm, pitch_meas_deg"
    )]
    Empty,
    /// A required column is missing from the header.
    #[error(
        "the CSV header has no column `{name}` (required: s_front_mm, s_rear_mm, p_front_mpa, p_rear_mpa, h_meas_mm, pitch_meas_deg)"
    )]
    MissingColumn {
        /// The missing column's name.
        name: &'static str,
    },
    /// A column name appears twice in the header.
    #[error("the CSV header names column `{name}` twice")]
    DuplicateColumn {
        /// The repeated name.
        name: String,
    },
    /// `--support ID` names a support that no parsed row is of.
    #[error("no row of support `{id}` in the input ({})", known_supports(.known))]
    UnknownSupport {
        /// The support asked for.
        id: String,
        /// The supports the input has, in order of first appearance.
        known: Vec<String>,
    },
    /// Too few rows survive parsing and solving to diagnose anything.
    #[error(
        "only {usable} usable rows ({skipped} skipped): the diagnosis needs at least {needed} (more, at several heights and loads, for a trustworthy answer)"
    )]
    TooFewRows {
        /// Rows that parsed and solved.
        usable: usize,
        /// Rows needed.
        needed: usize,
        /// Rows skipped as malformed or unsolvable.
        skipped: usize,
    },
    /// The geometry cannot be perturbed to compute the sensitivities (it is at the edge of
    /// assembling).
    #[error("cannot compute the geometry sensitivities: {what}")]
    Sensitivity {
        /// What failed.
        what: String,
    },
    /// The synthetic generator could not make a dataset.
    #[error("synthetic data generation failed: {what}")]
    Generator {
        /// What failed.
        what: String,
    },
}

/// The supports of an input for [`DiagnoseError::UnknownSupport`]'s message (the first 20 of a
/// whole face's).
fn known_supports(known: &[String]) -> String {
    if known.is_empty() {
        "it has no `support` column".into()
    } else {
        format!("its supports: {}", list_ids(known, 20))
    }
}

/// Up to `max` identifiers, comma-separated, then how many more: a whole face's supports, or a
/// long list of input lines, in one line of a message.
pub(crate) fn list_ids(ids: &[impl AsRef<str>], max: usize) -> String {
    let shown = ids.iter().take(max).map(AsRef::as_ref).collect::<Vec<&str>>().join(", ");
    if ids.len() > max { format!("{shown}, and {} more", ids.len() - max) } else { shown }
}
