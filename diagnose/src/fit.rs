//! Weighted nonlinear least-squares fit of one subset of effects on some rows, with the
//! `levenberg-marquardt` crate (MINPACK's LM) on nalgebra's dynamic matrices.
//!
//! Residuals, two per row: `((r_h - dh(theta)) / sigma_h, (r_p - dpitch(theta)) / sigma_p)`, with
//! `r` the rigid model's residual and `sigma` the row's noise floor per channel ([`Weights`]). The model is nearly
//! linear in the fitting units of [`crate::model::Theta`] (the compliance ratio instead of the
//! bulk modulus keeps "absent" at zero); the Jacobian is by central differences of the model
//! (cheap: the model is a few multiply-adds per row). The parameter covariance is
//! `s^2 (J^T J)^-1` with `s^2 = SSE / (m - p)` (the weights are estimates, so the scatter is
//! re-scaled by the fit's own residual variance).

use crate::model::{Effect, RowModel, Theta, column_changes, combine, geometry_changes, predict};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn};
use shieldpose_kinematics::ColumnSpec;

/// Noise floor of the two channels, the residuals' weights: a constant part (the reference's
/// noise) and a part that grows with the row's roof load (the effects' own model error: how the
/// roof load is spread over the canopy is not measured, and the bending it causes scales with
/// the load), `sigma_i^2 = sigma^2 + (g R_i)^2`, R_i in MN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// Height noise (mm).
    pub sigma_h_mm: f64,
    /// Pitch noise (deg).
    pub sigma_pitch_deg: f64,
    /// Growth of the height scatter with the roof load (mm per MN).
    pub h_mm_per_mn: f64,
    /// Growth of the pitch scatter with the roof load (deg per MN).
    pub pitch_deg_per_mn: f64,
}

impl Weights {
    /// Constant noise of `sigma_h_mm`, `sigma_pitch_deg`, no load-dependent part.
    pub fn uniform(sigma_h_mm: f64, sigma_pitch_deg: f64) -> Self {
        Weights { sigma_h_mm, sigma_pitch_deg, h_mm_per_mn: 0.0, pitch_deg_per_mn: 0.0 }
    }

    /// The (height mm, pitch deg) standard deviations of `row`: the reference's noise at the
    /// row's roof load, and the uncertainty of a pose whose pins could sit on more than one side
    /// ([`RowModel::pin_spread`]) beside it.
    pub fn sigma(&self, row: &RowModel) -> [f64; 2] {
        self.sigma_at(row.roof_load_n.max(0.0) * 1e-6, row.pin_spread)
    }

    /// The (height mm, pitch deg) standard deviations of a row under a roof load of `r` MN whose
    /// pose is uncertain by `pin_spread` ([`Weights::sigma`]).
    pub fn sigma_at(&self, r: f64, pin_spread: [f64; 2]) -> [f64; 2] {
        let [sh, sp] = pin_spread;
        [
            self.sigma_h_mm.hypot(self.h_mm_per_mn * r).hypot(sh),
            self.sigma_pitch_deg.hypot(self.pitch_deg_per_mn * r).hypot(sp),
        ]
    }
}

/// Result of fitting one subset.
#[derive(Debug, Clone, PartialEq)]
pub struct FitResult {
    /// Subset mask (bits of [`Effect::bit`]).
    pub mask: u8,
    /// Fitted parameters; zero for effects outside the mask.
    pub theta: Theta,
    /// Indices into `theta` of the fitted (free) parameters.
    pub active: Vec<usize>,
    /// Indices into `theta` of the mask's parameters held at their physical bound of zero
    /// (see [`fit`]); not in `active`, no covariance.
    pub at_bound: Vec<usize>,
    /// Covariance of the active parameters (fitting units), `None` if `J^T J` is singular.
    pub covariance: Option<DMatrix<f64>>,
    /// Condition number of the column-normalised `J^T J`.
    pub condition: f64,
    /// Weighted sum of squared residuals.
    pub sse: f64,
    /// Whether the LM reported success.
    pub converged: bool,
}

impl FitResult {
    /// Standard deviation of `theta[i]`, if it is active and the covariance exists.
    pub fn sigma(&self, i: usize) -> Option<f64> {
        let k = self.active.iter().position(|&a| a == i)?;
        self.covariance.as_ref().map(|c| c[(k, k)].max(0.0).sqrt())
    }

    /// Standard deviation of the combination `sum c theta[i]` of the `(i, c)` in `terms`, if
    /// every `i` is active and the covariance exists.
    pub fn sigma_of(&self, terms: &[(usize, f64)]) -> Option<f64> {
        let cov = self.covariance.as_ref()?;
        let at: Vec<(usize, f64)> = terms
            .iter()
            .map(|&(i, c)| self.active.iter().position(|&a| a == i).map(|k| (k, c)))
            .collect::<Option<_>>()?;
        let var: f64 = at.iter().flat_map(|&(a, ca)| at.iter().map(move |&(b, cb)| ca * cb * cov[(a, b)])).sum();
        Some(var.max(0.0).sqrt())
    }

    /// Correlation of active parameters `i` and `j` (theta indices).
    pub fn correlation(&self, i: usize, j: usize) -> Option<f64> {
        let a = self.active.iter().position(|&x| x == i)?;
        let b = self.active.iter().position(|&x| x == j)?;
        let c = self.covariance.as_ref()?;
        let d = (c[(a, a)] * c[(b, b)]).sqrt();
        (d > 0.0).then(|| c[(a, b)] / d)
    }
}

/// The central-difference step of `theta[i]` in fitting units: 1e-4 of the compliance ratio
/// (index 0), 1e-3 mm or mm/MN otherwise. Shared by the fit's Jacobian and
/// [`crate::select::prediction_spread`], so both differentiate the model alike.
pub fn difference_step(i: usize) -> f64 {
    if i == 0 { 1e-4 } else { 1e-3 }
}

/// The theta indices a mask fits on a dataset of `groups` supports.
pub fn active_indices(mask: u8, groups: usize) -> Vec<usize> {
    Effect::in_mask(mask).flat_map(|e| e.indices(groups)).collect()
}

/// One row's two parts of the model: the column length changes dS
/// ([`crate::model::column_changes`]) and the link/hinge changes with the direct change
/// ([`crate::model::geometry_changes`]).
type Parts = ([f64; 2], ([f64; 4], [f64; 2]));

struct Problem<'a> {
    cols: &'a ColumnSpec,
    rows: &'a [&'a RowModel],
    active: &'a [usize],
    /// Each row's noise floor, [`Weights::sigma`].
    sigmas: &'a [[f64; 2]],
    /// Values of the parameters that are not fitted.
    base: Theta,
    p: DVector<f64>,
}

impl Problem<'_> {
    fn theta(&self, p: &DVector<f64>) -> Theta {
        let mut th = self.base.clone();
        for (k, &i) in self.active.iter().enumerate() {
            th[i] = p[k];
        }
        th
    }

    fn residuals_at(&self, p: &DVector<f64>) -> DVector<f64> {
        let mut r = DVector::zeros(2 * self.rows.len());
        let th = self.theta(p);
        self.fill(None, &mut r, |_, row| predict(self.cols, row, &th));
        r
    }

    /// Writes the weighted residuals of the rows into `r`, the model's (dh, dpitch) of row `k`
    /// from `model`; of the rows of support group `only` alone where it is given (the others left
    /// as they are).
    fn fill(&self, only: Option<usize>, r: &mut DVector<f64>, model: impl Fn(usize, &RowModel) -> [f64; 2]) {
        for (k, (row, sigma)) in self.rows.iter().zip(self.sigmas).enumerate() {
            if only.is_some_and(|g| g != row.group) {
                continue;
            }
            let d = model(k, row);
            r[2 * k] = (row.resid[0] - d[0]) / sigma[0];
            r[2 * k + 1] = (row.resid[1] - d[1]) / sigma[1];
        }
    }

    fn jacobian_at(&self, p: &DVector<f64>) -> DMatrix<f64> {
        let m = 2 * self.rows.len();
        let mut j = DMatrix::zeros(m, p.len());
        let (mut rp, mut rm) = (DVector::zeros(m), DVector::zeros(m));
        let base = self.theta(p);
        // Each row's two parts of the model at `p` ([`crate::model::perturbations`]): a parameter
        // moves one of them, and the other is reused as it is (the same values, so the same
        // residuals to the bit as the whole model worked out again).
        let parts: Vec<Parts> =
            self.rows.iter().map(|r| (column_changes(self.cols, r, &base), geometry_changes(r, &base))).collect();
        for c in 0..p.len() {
            let i = self.active[c];
            let h = difference_step(i);
            // A support's own parameters move that support's rows only: of a whole face, the
            // others' residuals are not worked out again for each.
            let only = Theta::group_of(i).filter(|_| self.base.groups() > 1);
            let columns = Theta::moves_column_lengths(i);
            let mut th = base.clone();
            th[i] = p[c] + h;
            rp.fill(0.0);
            self.residuals_moving(&th, only, columns, &parts, &mut rp);
            th[i] -= 2.0 * h;
            rm.fill(0.0);
            self.residuals_moving(&th, only, columns, &parts, &mut rm);
            j.set_column(c, &((&rp - &rm) / (2.0 * h)));
        }
        j
    }

    /// [`Problem::fill`] for `th` that differs from the `parts`' parameters in one entry, which
    /// moves the column lengths (`columns`) or the link and hinge geometry.
    fn residuals_moving(&self, th: &Theta, only: Option<usize>, columns: bool, parts: &[Parts], r: &mut DVector<f64>) {
        self.fill(only, r, |k, row| {
            let (ds, (dg, direct)) = &parts[k];
            if columns {
                combine(row, column_changes(self.cols, row, th), *dg, *direct)
            } else {
                let (dg, direct) = geometry_changes(row, th);
                combine(row, *ds, dg, direct)
            }
        });
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.p.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let r = self.residuals_at(&self.p);
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let j = self.jacobian_at(&self.p);
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// Parameters that no material can make negative: the link and shield compliances (`lambda`,
/// `kappa`) and the canopy's flexural compliance `phi` ([`held_with`]).
const NON_NEGATIVE: [usize; 3] = [2, 3, 4];

/// What holding `NON_NEGATIVE` parameter `i` at zero holds too, of a dataset of `groups`
/// supports: with `phi`, every support's `psi = phi dL` ([`crate::model::Theta`]).
fn held_with(i: usize, groups: usize) -> Vec<usize> {
    if i == 4 { (0..groups).map(|g| Theta::own(g, 0)).collect() } else { Vec::new() }
}

/// Fits the effects of `mask` to `rows` with weights `w`, the compliances of `NON_NEGATIVE`
/// bounded below by zero; `groups` is the number of supports of the dataset (the rows'
/// [`RowModel::group`] are below it), each with its own roof contact and sensor offsets
/// ([`Theta`]).
///
/// The bound is an active set: fit the free parameters; if a bounded one came out negative, hold
/// the most negative at zero ([`FitResult::at_bound`]) and fit the rest again, from where they
/// were. A negative compliance would be the fit bending a weakly determined parameter to soak up
/// the mismatch of another part of the model; held at its bound, the effect keeps only what the
/// physics allows and the withheld rows judge whether that is enough. Once none is negative, a
/// held one whose increase would lower the error is let go again (from zero, the others from
/// where they are): where the data then take it positive and the fit improves, it was held only
/// because an earlier fit, with other parameters still off, passed through a negative value, and
/// it stays free.
pub fn fit(cols: &ColumnSpec, rows: &[&RowModel], mask: u8, w: Weights, groups: usize) -> FitResult {
    let all = active_indices(mask, groups);
    let mut at_bound: Vec<usize> = Vec::new();
    let mut theta = Theta::zeros(groups);
    for &i in &all {
        theta[i] = Theta::start(i);
    }
    let sigmas: Vec<[f64; 2]> = rows.iter().map(|r| w.sigma(r)).collect();
    let free_of = |held: &[usize]| all.iter().copied().filter(|i| !held.contains(i)).collect::<Vec<_>>();
    let hold = |i: usize| std::iter::once(i).chain(held_with(i, groups)).collect::<Vec<_>>();
    let negative = |f: &FitResult, active: &[usize]| {
        NON_NEGATIVE
            .into_iter()
            .filter(|i| active.contains(i) && f.theta[*i] < 0.0)
            .min_by(|a, b| f.theta[*a].total_cmp(&f.theta[*b]))
    };
    // A bounded parameter is let go at most once, so held at most twice: this ends.
    let mut released: Vec<usize> = Vec::new();
    loop {
        let active = free_of(&at_bound);
        let mut f = fit_free(cols, rows, &sigmas, mask, &active, &theta);
        if let Some(i) = negative(&f, &active) {
            theta = f.theta.clone();
            for k in hold(i) {
                theta[k] = 0.0;
                at_bound.push(k);
            }
            continue;
        }
        // Only where the fit's error falls as the held one leaves its bound (the bound's
        // Karush-Kuhn-Tucker condition fails): elsewhere a refit would come back to it.
        let pulls = |i: usize| {
            let mut up = f.theta.clone();
            up[i] = BOUND_STEP;
            // The error of `up` itself: a fit of no parameter.
            fit_free(cols, rows, &sigmas, mask, &[], &up).sse < f.sse
        };
        let retry = NON_NEGATIVE.into_iter().filter(|i| at_bound.contains(i) && !released.contains(i)).find_map(|i| {
            if !pulls(i) {
                return None;
            }
            let freed = hold(i);
            let held: Vec<usize> = at_bound.iter().copied().filter(|k| !freed.contains(k)).collect();
            let active = free_of(&held);
            let g = fit_free(cols, rows, &sigmas, mask, &active, &f.theta);
            (g.theta[i] > 0.0 && negative(&g, &active).is_none() && g.sse < f.sse).then_some((i, held, g))
        });
        match retry {
            Some((i, held, g)) => {
                released.push(i);
                at_bound = held;
                theta = g.theta;
            }
            None => {
                at_bound.sort_unstable();
                f.at_bound = at_bound;
                return f;
            }
        }
    }
}

/// The fit's convergence tolerance: it stops when a step lowers the weighted squared error by at
/// most this fraction, or moves the parameters by at most this fraction of their size. The
/// crate's default is 30 machine epsilons; on data an effect does not explain, its parameters lie
/// in a flat valley, and a fit held to that crawls along it for over a thousand evaluations (a
/// null dataset of 400 rows took 16-25 s). A millionth of the error (under 0.001 of chi^2 at 400
/// rows) and of the parameters is far below their uncertainties (a percent or more), and MINPACK
/// itself suggests about the square root of epsilon, 1.5e-8.
const LM_TOL: f64 = 1e-6;

/// How far [`fit`] moves a parameter held at its bound to see whether the fit's error falls
/// (fitting units, mm/MN or a tenth of a percent of the reference canopy's compliance).
const BOUND_STEP: f64 = 1e-3;

/// The unbounded fit of the parameters `active` of `mask`, the others held at `start`'s values;
/// `sigmas` are the rows' noise floors ([`Weights::sigma`]).
fn fit_free(
    cols: &ColumnSpec,
    rows: &[&RowModel],
    sigmas: &[[f64; 2]],
    mask: u8,
    active: &[usize],
    start: &Theta,
) -> FitResult {
    let p0: Vec<f64> = active.iter().map(|&i| start[i]).collect();
    let problem = Problem { cols, rows, active, sigmas, base: start.clone(), p: DVector::from_vec(p0) };
    if active.is_empty() {
        let r = problem.residuals_at(&problem.p);
        return FitResult {
            mask,
            theta: start.clone(),
            active: Vec::new(),
            at_bound: Vec::new(),
            covariance: None,
            condition: 1.0,
            sse: r.norm_squared(),
            converged: true,
        };
    }
    let lm = LevenbergMarquardt::new().with_ftol(LM_TOL).with_xtol(LM_TOL).with_patience(200);
    let (problem, report) = lm.minimize(problem);
    let p = problem.p.clone();
    let r = problem.residuals_at(&p);
    let j = problem.jacobian_at(&p);
    let sse = r.norm_squared();
    let m = r.len();
    let n = p.len();
    let jtj = j.transpose() * &j;
    let d: Vec<f64> = (0..n).map(|k| jtj[(k, k)].max(f64::MIN_POSITIVE).sqrt()).collect();
    let scaled = DMatrix::from_fn(n, n, |a, b| jtj[(a, b)] / (d[a] * d[b]));
    let sv = scaled.clone().symmetric_eigenvalues();
    let (lo, hi) = sv.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| (lo.min(v.abs()), hi.max(v.abs())));
    let condition = if lo > 0.0 { hi / lo } else { f64::INFINITY };
    let s2 = if m > n { sse / (m - n) as f64 } else { 1.0 };
    let covariance = scaled
        .try_inverse()
        .map(|inv| DMatrix::from_fn(n, n, |a, b| inv[(a, b)] / (d[a] * d[b]) * s2))
        .filter(|c| c.iter().all(|v| v.is_finite()));
    FitResult {
        mask,
        theta: problem.theta(&p),
        active: active.to_vec(),
        at_bound: Vec::new(),
        covariance,
        condition,
        sse,
        converged: report.termination.was_successful(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Sensitivity, prepare};
    use crate::synth::{Rng, RowDesign, design_rows};
    use shieldpose_kinematics::Geometry;

    /// Noise-free rows whose residuals are exactly the effects of `th`, `n` of them.
    fn exact_rows(g: &Geometry, n: usize, seed: u64, th: &Theta) -> Vec<RowModel> {
        let sens = Sensitivity::new(g).unwrap();
        let mut rng = Rng::new(seed);
        let obs = design_rows(g, &RowDesign::default(), n, &mut rng).unwrap();
        let (mut rows, bad) = prepare(g, &sens, &obs);
        assert!(bad.is_empty());
        for r in rows.iter_mut() {
            r.resid = predict(g.columns(), r, th);
        }
        rows
    }

    /// A purely linear model recovers exact offsets from noise-free synthetic residuals.
    #[test]
    fn recovers_offsets_without_noise() {
        let g = Geometry::paper();
        let rows = exact_rows(&g, 60, 7, &Theta::from([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.5, -2.0]));
        let refs: Vec<&RowModel> = rows.iter().collect();
        let w = Weights::uniform(0.3, 0.03);
        let f = fit(g.columns(), &refs, Effect::SensorOffset.bit(), w, 1);
        assert!(f.converged);
        assert!((f.theta[6] - 1.5).abs() < 1e-6 && (f.theta[7] + 2.0).abs() < 1e-6, "{:?}", f.theta);
        assert!(f.sse < 1e-10);
        let full = fit(g.columns(), &refs, 0b1111, w, 1);
        assert!(full.sse < 1e-8, "{}", full.sse);
        assert!(full.theta[0].abs() < 1e-4, "{:?}", full.theta);
    }

    /// Three supports' rows, each with its own sensor offsets and a shared compression: one fit
    /// gets every support's offsets and the shared bulk modulus back, where one pair of offsets
    /// for all of them cannot fit.
    #[test]
    fn recovers_each_supports_offsets_with_shared_physics() {
        let g = Geometry::paper();
        let offsets = [[1.5, -2.0], [-0.5, 0.8], [2.5, 1.0]];
        let mut th = Theta::zeros(3);
        th[0] = 1.2;
        for (k, o) in offsets.iter().enumerate() {
            th[Theta::own(k, 1)] = o[0];
            th[Theta::own(k, 2)] = o[1];
        }
        let mut rows = exact_rows(&g, 90, 5, &Theta::zeros(3));
        for (i, r) in rows.iter_mut().enumerate() {
            r.group = i % 3;
            r.resid = predict(g.columns(), r, &th);
        }
        let refs: Vec<&RowModel> = rows.iter().collect();
        let w = Weights::uniform(0.3, 0.03);
        let mask = Effect::Compression.bit() | Effect::SensorOffset.bit();
        let f = fit(g.columns(), &refs, mask, w, 3);
        assert!(f.converged && f.sse < 1e-8, "{} {:?}", f.sse, f.theta);
        assert_eq!(f.active, vec![0, 6, 7, 9, 10, 12, 13]);
        assert!((f.theta[0] - 1.2).abs() < 1e-6, "{:?}", f.theta);
        for (k, o) in offsets.iter().enumerate() {
            let got = f.theta.offsets(k);
            assert!((got[0] - o[0]).abs() < 1e-6 && (got[1] - o[1]).abs() < 1e-6, "support {k}: {got:?}");
        }
        let as_one: Vec<RowModel> = rows.iter().map(|r| RowModel { group: 0, ..*r }).collect();
        let one_pair = fit(g.columns(), &as_one.iter().collect::<Vec<_>>(), mask, w, 1);
        assert!(one_pair.sse > 100.0, "{}", one_pair.sse);
    }

    /// The Jacobian's shortcut, one part of the model moved and the other reused, gives the
    /// residuals of the whole model worked out again, to the bit, for every parameter of a
    /// dataset of two supports with every effect on.
    #[test]
    fn one_part_moved_is_the_whole_model() {
        let g = Geometry::paper();
        let mut rows = exact_rows(&g, 20, 3, &Theta::zeros(2));
        for (i, r) in rows.iter_mut().enumerate() {
            r.group = i % 2;
            r.link_sign = [if i % 3 == 0 { -1.0 } else { 1.0 }, 0.4];
        }
        let refs: Vec<&RowModel> = rows.iter().collect();
        let sigmas = vec![[0.3, 0.03]; refs.len()];
        let mut base = Theta::zeros(2);
        for (i, v) in [0.9, 1.4, 0.5, 2.0, 3.0, 0.4, 1.5, -2.0, -0.3, 0.7, 0.8].into_iter().enumerate() {
            base[i] = v;
        }
        let active: Vec<usize> = (0..base.len()).collect();
        let problem = Problem {
            cols: g.columns(),
            rows: &refs,
            active: &active,
            sigmas: &sigmas,
            base: base.clone(),
            p: DVector::from_column_slice(&base),
        };
        let parts: Vec<Parts> =
            refs.iter().map(|r| (column_changes(g.columns(), r, &base), geometry_changes(r, &base))).collect();
        for i in 0..base.len() {
            let mut th = base.clone();
            th[i] += 1e-3;
            let (mut whole, mut moved) = (DVector::zeros(40), DVector::zeros(40));
            problem.fill(None, &mut whole, |_, row| predict(g.columns(), row, &th));
            problem.residuals_moving(&th, None, Theta::moves_column_lengths(i), &parts, &mut moved);
            assert!(whole.iter().zip(moved.iter()).all(|(a, b)| a.to_bits() == b.to_bits()), "entry {i}");
        }
        assert_eq!((0..11).filter(|&i| Theta::moves_column_lengths(i)).collect::<Vec<_>>(), vec![0, 6, 7, 9, 10]);
    }

    /// A compliance the data would make negative is held at zero, the others fitted freely;
    /// holding the canopy's compliance holds the contact term `psi` with it.
    #[test]
    fn compliances_are_held_at_their_bound() {
        let g = Geometry::paper();
        let w = Weights::uniform(0.3, 0.03);
        let fit_elastic = |th: [f64; 8]| {
            let rows = exact_rows(&g, 120, 11, &Theta::from(th));
            let refs: Vec<&RowModel> = rows.iter().collect();
            fit(g.columns(), &refs, Effect::Elastic.bit(), w, 1)
        };
        // A negative shield compliance in the "truth": the fit must not follow it below zero.
        let f = fit_elastic([0.0, 0.0, 2.0, -40.0, 3.0, 0.5, 0.0, 0.0]);
        assert_eq!(f.at_bound, vec![3], "{:?}", f.theta);
        assert_eq!(f.theta[3], 0.0);
        assert!(f.theta[2] >= 0.0 && f.theta[4] > 0.0, "{:?}", f.theta);
        assert_eq!(f.active, vec![2, 4, 5]);
        assert!(f.sigma(3).is_none() && f.sigma(4).is_some());
        // All positive: nothing held, the exact parameters back.
        let th = [0.0, 0.0, 2.0, 40.0, 3.0, 0.5, 0.0, 0.0];
        let f = fit_elastic(th);
        assert!(f.at_bound.is_empty(), "{:?}", f.theta);
        for (got, want) in f.theta.iter().zip(&th).skip(2).take(4) {
            assert!((got - want).abs() < 1e-3 * want.abs().max(1.0), "{:?}", f.theta);
        }
        // A canopy that stiffens under load (negative phi) holds phi and psi at zero.
        let f = fit_elastic([0.0, 0.0, 2.0, 40.0, -3.0, -0.5, 0.0, 0.0]);
        assert!(f.at_bound.contains(&4) && f.at_bound.contains(&5), "{:?} {:?}", f.at_bound, f.theta);
        assert_eq!((f.theta[4], f.theta[5]), (0.0, 0.0));
    }
}
