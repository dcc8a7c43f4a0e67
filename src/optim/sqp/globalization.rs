//! The SQP's globalization, one loop for every step: an ℓ1 merit φ = f + ν θ (θ the ℓ1 norm of the
//! constraint violation) with its penalty ν kept above the QP multipliers, an Armijo line search
//! along the step — the full step judged against the last few merits (nonmonotone, Grippo,
//! Lampariello & Lucidi 1986), then a second-order correction against the Maratos effect, then
//! backtracking — and elastic mode (SL1QP, Fletcher) when the linearized constraints cannot all hold
//! (Nocedal & Wright, Numerical Optimization, §18.3–18.5). What a step is — the QP, its solver, the
//! space it moves in — is the [`SqpStep`] the loop is given: the Euclidean step with sparse Clarabel
//! QPs ([`super::clarabel`]) and the on-group step with stage-wise Riccati QPs
//! (`dmoc::on_group`), as Clarabel separates its generic solver loop from its problem types.

use super::{SqpIteration, SqpStatus};

/// How a QP is to be solved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpMode {
    /// δ added to the Hessian's diagonal to start with (0: the exact Hessian). A step whose solver
    /// corrects the inertia grows it from there.
    pub regularization: f64,
    /// The δ the previous successful QP used (the inertia correction's memory).
    pub last_regularization: f64,
    /// With `Some(w)`, the constraints the step may relax are elastic: violated at cost `w` per unit.
    pub elastic: Option<f64>,
}

/// A solved QP.
#[derive(Debug, Clone)]
pub struct QpStep<D, Y> {
    pub direction: D,
    /// The QP's multipliers.
    pub duals: Y,
    /// The largest multiplier magnitude the ℓ1 penalty must exceed (of the constraints in θ).
    pub largest_multiplier: f64,
    /// In elastic mode, the ℓ1 violation the step leaves in the linearized constraints (Σ of the
    /// elastic slacks); 0 otherwise.
    pub kept_violation: f64,
    /// The δ the solve ended with.
    pub regularization: f64,
    /// The QP solver's iterations.
    pub iterations: u32,
}

/// Why a QP gave no step.
#[derive(Debug, Clone, PartialEq)]
pub enum QpFailure<E> {
    /// The linearized constraints seem inconsistent: elastic mode may give a step.
    Inconsistent(E),
    /// Nothing to retry.
    Failed(E),
}

/// The values of the program at a linearization point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearized {
    /// f(x).
    pub objective: f64,
    /// The KKT residual at x with the current multipliers.
    pub kkt: f64,
    /// Largest constraint violation (∞-norm).
    pub primal: f64,
    /// θ: the ℓ1 norm of the constraint violation, the merit's measure.
    pub violation: f64,
    /// The part of θ elastic mode relaxes (ℓ1).
    pub elastic_violation: f64,
}

/// A program and its QP step, as the globalization sees them. Calls come in the order of one
/// iteration: `linearize`, `solve_qp` (once or more), `merit_terms` of trial points, `correction`.
pub trait SqpStep {
    /// An iterate.
    type Point: Clone;
    /// A step from an iterate.
    type Direction;
    /// Multipliers.
    type Duals: Clone;
    /// Why a QP failed.
    type Error;

    /// The multipliers to start from at x0.
    fn initial_duals(&mut self, x0: &Self::Point) -> Self::Duals;
    /// Linearizes the program at x (kept for the QPs of this iteration) and judges x with y.
    fn linearize(&mut self, x: &Self::Point, y: &Self::Duals) -> Linearized;
    /// The QP at the current linearization.
    fn solve_qp(&mut self, mode: QpMode) -> QpOutcome<Self>;
    /// `start + ∇f(x)ᵀd`, summed in that order.
    fn objective_slope(&self, d: &Self::Direction, start: f64) -> f64;
    /// The point reached from x along d with step α (a retraction on a manifold).
    fn retract(&self, x: &Self::Point, d: &Self::Direction, alpha: f64) -> Self::Point;
    /// (f, θ) at a trial point. The step keeps the last point's constraint values for
    /// [`SqpStep::correction`].
    fn merit_terms(&mut self, x: &Self::Point) -> (f64, f64);
    /// The second-order correction of the full step d, whose constraint values the last
    /// `merit_terms` call computed: the QP again with the constraints' constants at x ⊕ d minus
    /// their linear prediction. `None` when this step cannot correct now; the direction and the
    /// QP's iterations otherwise.
    fn correction(&mut self, d: &Self::Direction, mode: QpMode) -> Option<Correction<Self>>;
    /// y moved a fraction α of the way to `target` (for [`DualUpdate::AlongStep`]).
    fn blend_duals(&self, y: &mut Self::Duals, target: &Self::Duals, alpha: f64);
}

/// What [`SqpStep::solve_qp`] gives.
pub type QpOutcome<S> = Result<
    QpStep<<S as SqpStep>::Direction, <S as SqpStep>::Duals>,
    QpFailure<<S as SqpStep>::Error>,
>;

/// A second-order correction: its direction and the QP's iterations.
pub type Correction<S> = Result<(<S as SqpStep>::Direction, u32), <S as SqpStep>::Error>;

/// How the multipliers follow an accepted step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DualUpdate {
    /// The QP's multipliers in full: they do not depend on the step length along d.
    Full,
    /// y ← y + α (y_QP − y).
    AlongStep,
}

/// The globalization's rules. The two steps use different ones (see [`Globalization::clipped`] and
/// [`Globalization::exact`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Globalization {
    /// KKT tolerance.
    pub tolerance: f64,
    /// Largest constraint violation at termination (at most `tolerance` counts).
    pub feasibility_tolerance: f64,
    /// Major iterations.
    pub max_iterations: u32,
    /// Armijo constant.
    pub armijo: f64,
    /// Smallest step before the line search gives up.
    pub min_step: f64,
    /// Earlier iterates whose merit a full step may be compared with (0: monotone).
    pub nonmonotone_memory: usize,
    /// ν is multiplied by this at the start of every iteration (never below 1): 1 keeps it, less
    /// lets a penalty inflated by a transient multiplier spike fall back.
    pub penalty_decay: f64,
    /// ν ≥ this × the largest multiplier + 10⁻³ after every QP.
    pub penalty_factor: f64,
    /// The elastic weight is at least this (and at least ν).
    pub elastic_weight_floor: f64,
    /// Keep the elastic weight from one elastic QP to the next, raised tenfold (up to 10⁸) only
    /// when a step leaves the relaxed violation almost as it was; otherwise it is taken afresh.
    pub elastic_weight_memory: bool,
    /// When the exact Hessian's step is cut below a tenth, solve the QP once more regularized by a
    /// proximal δ (relaxed after a full step, stiffened otherwise).
    pub proximal_retry: bool,
    pub duals: DualUpdate,
    /// Merit decreases below this × max(|φ|, 1) count as decreases (rounding at a solution).
    pub merit_noise: f64,
}

impl Globalization {
    /// For steps from a convexified (clipped) Hessian: monotone, ν ≥ 1.5 |y|, elastic weight ≥ 10
    /// taken afresh, multipliers blended along the step, no proximal retry.
    pub fn clipped(tolerance: f64, max_iterations: u32) -> Self {
        Self {
            tolerance,
            feasibility_tolerance: tolerance,
            max_iterations,
            armijo: 1e-4,
            min_step: 1e-10,
            nonmonotone_memory: 0,
            penalty_decay: 1.0,
            penalty_factor: 1.5,
            elastic_weight_floor: 10.0,
            elastic_weight_memory: false,
            proximal_retry: false,
            duals: DualUpdate::AlongStep,
            merit_noise: 0.0,
        }
    }

    /// For steps from the exact Hessian with inertia correction: nonmonotone full steps, ν
    /// halved per iteration and ≥ 1.1 |y|, elastic weight ≥ 100 kept, the proximal retry, the QP's
    /// multipliers in full. Letting the elastic weight follow the multipliers (which sit at the
    /// weight in elastic mode) made it grow fivefold per iteration, hence its memory.
    pub fn exact(tolerance: f64, max_iterations: u32) -> Self {
        Self {
            tolerance,
            feasibility_tolerance: 1e-11,
            max_iterations,
            armijo: 1e-4,
            min_step: 1e-8,
            nonmonotone_memory: 4,
            penalty_decay: 0.5,
            penalty_factor: 1.1,
            elastic_weight_floor: 100.0,
            elastic_weight_memory: true,
            proximal_retry: true,
            duals: DualUpdate::Full,
            merit_noise: 1e-13,
        }
    }
}

/// How [`solve`] ended.
#[derive(Debug, Clone)]
pub struct SqpRun<P, Y, E> {
    pub status: SqpStatus,
    pub x: P,
    pub y: Y,
    /// The KKT residual of the last linearization.
    pub kkt: f64,
    pub iterations: Vec<SqpIteration>,
    pub qp_solves: u32,
    /// QP solver iterations over all QPs.
    pub qp_iterations: u32,
    /// Why the last QP failed, with status `QpFailed`.
    pub qp_error: Option<E>,
}

/// Iterations of elastic mode without the violation falling (by 0.1 %) after which the program is
/// declared locally infeasible.
const INFEASIBLE_WINDOW: usize = 6;

/// Solves the program of `step` from `x0` by SQP with the rules `rules`.
pub fn solve<S: SqpStep>(
    step: &mut S,
    x0: S::Point,
    rules: &Globalization,
) -> SqpRun<S::Point, S::Duals, S::Error> {
    let mut x = x0;
    let mut y = step.initial_duals(&x);
    let mut penalty = 1.0f64;
    let mut last_delta = 0.0f64;
    // δ of the proximal retry.
    let mut proximal = 1e-4f64;
    let mut iterations = Vec::new();
    let mut qp_solves = 0u32;
    let mut qp_iterations = 0u32;
    let mut status = SqpStatus::MaxIterations;
    let mut kkt = f64::INFINITY;
    let mut history = std::collections::VecDeque::new();
    let mut qp_error = None;
    // θ of the consecutive elastic iterations up to now.
    let mut elastic_thetas: Vec<f64> = Vec::new();
    let mut elastic_weight: Option<f64> = None;
    'major: for _ in 0..rules.max_iterations {
        let at = step.linearize(&x, &y);
        kkt = at.kkt;
        let f = at.objective;
        if kkt <= rules.tolerance && at.primal <= rules.feasibility_tolerance.min(rules.tolerance) {
            status = SqpStatus::Solved;
            break;
        }
        let theta = at.violation;
        let mut first = 0.0;
        let mut elastic: Option<f64> = None;
        penalty = (rules.penalty_decay * penalty).max(1.0);
        let (qp, accepted, alpha, soc) = loop {
            let mode = QpMode {
                regularization: first,
                last_regularization: last_delta,
                elastic,
            };
            qp_solves += 1;
            let qp = match step.solve_qp(mode) {
                Ok(s) => s,
                Err(QpFailure::Inconsistent(_)) if elastic.is_none() => {
                    let weight = penalty.max(rules.elastic_weight_floor);
                    elastic = Some(if rules.elastic_weight_memory {
                        *elastic_weight.get_or_insert(weight)
                    } else {
                        weight
                    });
                    continue;
                }
                Err(QpFailure::Inconsistent(e) | QpFailure::Failed(e)) => {
                    status = SqpStatus::QpFailed;
                    qp_error = Some(e);
                    break 'major;
                }
            };
            qp_iterations += qp.iterations;
            last_delta = qp.regularization;
            penalty = penalty.max(rules.penalty_factor * qp.largest_multiplier + 1e-3);
            let merit = f + penalty * theta;
            let reference = history
                .iter()
                .map(|(fh, th): &(f64, f64)| fh + penalty * th)
                .fold(merit, f64::max);
            let kept = qp.kept_violation;
            if let (Some(nu), true) = (elastic, rules.elastic_weight_memory)
                && kept > 0.9 * at.elastic_violation
            {
                elastic_weight = Some((nu * 10.0).min(1e8));
            }
            // The merit's directional derivative along d (which satisfies the linearization, the
            // elastic constraints up to what they keep).
            let slope = step.objective_slope(&qp.direction, -penalty * (theta - kept));
            let noise = rules.merit_noise * merit.abs().max(1.0);
            let mut alpha = 1.0;
            let mut accepted: Option<S::Point> = None;
            let mut soc = false;
            let full = step.retract(&x, &qp.direction, 1.0);
            let (f1, theta1) = step.merit_terms(&full);
            if f1 + penalty * theta1 <= reference + rules.armijo * slope + noise {
                accepted = Some(full);
            } else {
                let mode = QpMode {
                    regularization: qp.regularization,
                    last_regularization: qp.regularization,
                    elastic,
                };
                if let Some(corrected) = step.correction(&qp.direction, mode) {
                    qp_solves += 1;
                    if let Ok((d2, its)) = corrected {
                        qp_iterations += its;
                        let x2 = step.retract(&x, &d2, 1.0);
                        let (f2, theta2) = step.merit_terms(&x2);
                        if f2 + penalty * theta2 <= reference + rules.armijo * slope + noise {
                            accepted = Some(x2);
                            soc = true;
                        }
                    }
                }
                if accepted.is_none() {
                    alpha = 0.5;
                    while alpha >= rules.min_step {
                        let t = step.retract(&x, &qp.direction, alpha);
                        let (ft, tt) = step.merit_terms(&t);
                        if ft + penalty * tt <= merit + rules.armijo * alpha * slope + noise {
                            accepted = Some(t);
                            break;
                        }
                        alpha *= 0.5;
                    }
                }
            }
            if rules.proximal_retry {
                if qp.regularization == 0.0
                    && first == 0.0
                    && accepted.as_ref().is_none_or(|_| alpha < 0.1)
                {
                    first = proximal.max(last_delta);
                    continue;
                }
                if first > 0.0 {
                    // Levenberg–Marquardt-like: a proximal δ that gave a full step is relaxed, one
                    // that did not is stiffened, so degenerate problems (controls without cost)
                    // still converge fast once near the solution.
                    proximal = if accepted.is_some() && alpha >= 1.0 {
                        (first / 3.0).max(1e-10)
                    } else {
                        first * 8.0
                    };
                }
            }
            break (qp, accepted, alpha, soc);
        };
        iterations.push(SqpIteration {
            objective: f,
            constraint_violation: at.primal,
            kkt_residual: kkt,
            step: if accepted.is_some() { alpha } else { 0.0 },
            qp_iterations: qp.iterations,
            second_order_correction: soc,
            elastic: elastic.is_some(),
            regularization: qp.regularization,
            interior_point: false,
        });
        let Some(next) = accepted else {
            // In elastic mode a step the merit refuses means the violation cannot fall further.
            status = if elastic.is_some() {
                SqpStatus::Infeasible
            } else {
                SqpStatus::LineSearchFailed
            };
            break;
        };
        if elastic.is_some() {
            elastic_thetas.push(theta);
        } else {
            elastic_thetas.clear();
        }
        let recent = &elastic_thetas[elastic_thetas.len().saturating_sub(INFEASIBLE_WINDOW)..];
        if recent.len() == INFEASIBLE_WINDOW && recent[INFEASIBLE_WINDOW - 1] >= 0.999 * recent[0] {
            status = SqpStatus::Infeasible;
            x = next;
            break;
        }
        history.push_back((f, theta));
        if history.len() > rules.nonmonotone_memory {
            history.pop_front();
        }
        x = next;
        match rules.duals {
            DualUpdate::Full => y = qp.duals,
            DualUpdate::AlongStep => step.blend_duals(&mut y, &qp.duals, alpha),
        }
    }
    SqpRun {
        status,
        x,
        y,
        kkt,
        iterations,
        qp_solves,
        qp_iterations,
        qp_error,
    }
}
