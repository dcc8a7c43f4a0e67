//! The solve: the interior point on the program (the default) or the SQP with its ℓ1-merit line
//! search, second-order correction and elastic mode, from a guess.

use super::*;
use crate::optim::sqp::globalization::{
    self, Correction, Globalization, Linearized, QpFailure, QpMode, QpOutcome, QpStep, SqpStep,
};

/// Solves `problem` from the initial guess `initial` (which need not satisfy any constraint) by
/// `settings.method`. With the interior point and its SQP fallback, the iterations of both are
/// reported (the interior point's first, marked).
pub fn solve(
    problem: &So3xr3Problem,
    objective: Objective,
    initial: &DiscreteTrajectory,
    settings: &GroupSqpSettings,
) -> GroupSqpResult {
    // A guess that already satisfies every constraint (a previous solution) is refined by the SQP:
    // near a solution its QPs settle in a few iterations, where the interior point would first
    // move into the interior at its initial barrier and come back.
    if settings.method == GroupMethod::Sqp || is_feasible(problem, settings, initial) {
        return solve_sqp(problem, objective, initial, settings);
    }
    let r = interior::solve(problem, objective, initial, settings);
    if r.status == SqpStatus::Solved {
        return r;
    }
    let mut fallback = solve_sqp(problem, objective, initial, settings);
    let mut iterations = r.iterations;
    iterations.append(&mut fallback.iterations);
    fallback.iterations = iterations;
    fallback.qp_solves += r.qp_solves;
    fallback.qp_iterations += r.qp_iterations;
    fallback
}

/// Whether `x` satisfies the equalities, the rows and the bounds to within
/// [`FEASIBLE_GUESS_TOLERANCE`].
pub(super) fn is_feasible(
    problem: &So3xr3Problem,
    settings: &GroupSqpSettings,
    x: &DiscreteTrajectory,
) -> bool {
    let c = Constants::of(problem, settings.transcription);
    let tol = FEASIBLE_GUESS_TOLERANCE;
    let within_bounds = x
        .controls
        .iter()
        .flat_map(|u| u.iter())
        .all(|u| *u >= c.lo - tol && *u <= c.hi + tol);
    let r = residuals(problem, &c, &start_of(&c, x));
    within_bounds
        && r.initial.amax() <= tol
        && r.terminal.amax() <= tol
        && r.steps.iter().all(|s| s.amax() <= tol)
        && r.obstacles.iter().all(|g| *g >= -tol)
}

/// The largest violation of a guess that [`solve`] treats as feasible.
pub(super) const FEASIBLE_GUESS_TOLERANCE: f64 = 1e-6;

/// [`solve`] by sequential quadratic programming: the on-group step ([`GroupStep`]) under the
/// exact-Hessian globalization ([`Globalization::exact`]).
pub(super) fn solve_sqp(
    problem: &So3xr3Problem,
    objective: Objective,
    initial: &DiscreteTrajectory,
    settings: &GroupSqpSettings,
) -> GroupSqpResult {
    let c = Constants::of(problem, settings.transcription);
    let rules = Globalization {
        feasibility_tolerance: settings.feasibility_tolerance,
        armijo: settings.armijo,
        min_step: settings.min_step,
        nonmonotone_memory: settings.nonmonotone_memory,
        ..Globalization::exact(settings.tolerance, settings.max_iterations)
    };
    let x0 = start_of(&c, initial);
    let mut step = GroupStep {
        problem,
        c,
        objective,
        qp: &settings.qp,
        at: None,
        trial: None,
    };
    let run = globalization::solve(&mut step, x0, &rules);
    let (x, y, c) = (run.x, run.y, step.c);
    let (constraint_violation, x) = match c.form {
        GroupTranscription::So3xr3 => (flat_violation(problem, &x), x),
        GroupTranscription::Thesis { .. } => {
            let lin = linearize(problem, &c, &x);
            let gradient = objective_gradient(objective, c.h, &x);
            let primal = kkt_residual(problem, &c, &x, &lin, &y, &gradient).primal;
            (primal, thesis_to_so3xr3(c.h, &x))
        }
    };
    GroupSqpResult {
        status: run.status,
        objective: problem.objective(&x, objective),
        constraint_violation,
        kkt_residual: run.kkt,
        trajectory: x,
        iterations: run.iterations,
        qp_solves: run.qp_solves,
        qp_iterations: run.qp_iterations,
        qp_error: run.qp_error,
    }
}

/// The program on the group at the current iterate.
struct GroupAt {
    x: DiscreteTrajectory,
    y: Multipliers,
    lin: Linearization,
    gradient: (Vec<StateVector>, Vec<ControlVector>),
    offsets: Offsets,
    /// The exact Hessian of the Lagrangian, computed at the first QP.
    hess: Option<Hessian>,
}

/// The on-group SQP step: the stage-wise QP of the exact Hessian pulled back through the
/// retraction, solved by the Riccati interior point with inertia correction ([`solve_regularized`]);
/// in elastic mode the obstacle and corridor rows may be violated at the weight per unit (the
/// bounds and the fixed final state stay hard), so the QP models the ℓ1 merit.
struct GroupStep<'a> {
    problem: &'a So3xr3Problem,
    c: Constants,
    objective: Objective,
    qp: &'a IpmSettings,
    at: Option<GroupAt>,
    /// The residuals at the last trial point.
    trial: Option<Offsets>,
}

impl SqpStep for GroupStep<'_> {
    type Point = DiscreteTrajectory;
    type Direction = Direction;
    type Duals = Multipliers;
    type Error = RiccatiError;

    fn initial_duals(&mut self, x0: &DiscreteTrajectory) -> Multipliers {
        let rows = obstacle_rows(self.problem, x0).len();
        least_squares_multipliers(self.problem, &self.c, x0, self.objective, self.qp)
            .unwrap_or_else(|| Multipliers::zeros(self.problem.phases, rows))
    }

    fn linearize(&mut self, x: &DiscreteTrajectory, y: &Multipliers) -> Linearized {
        let (problem, c) = (self.problem, &self.c);
        let lin = linearize(problem, c, x);
        let gradient = objective_gradient(self.objective, c.h, x);
        let KktResidual { total, primal, .. } = kkt_residual(problem, c, x, &lin, y, &gradient);
        let offsets = Offsets {
            initial: initial_residual(problem, x),
            steps: lin.steps.iter().map(|s| s.residual).collect(),
            terminal: lin.terminal,
            obstacles: lin.obstacles.iter().map(|r| r.value).collect(),
        };
        let at = Linearized {
            objective: problem.objective(x, self.objective),
            kkt: total,
            primal,
            violation: offsets.l1_violation(),
            elastic_violation: offsets.obstacles.iter().map(|g| (-g).max(0.0)).sum(),
        };
        self.at = Some(GroupAt {
            x: x.clone(),
            y: y.clone(),
            lin,
            gradient,
            offsets,
            hess: None,
        });
        at
    }

    fn solve_qp(&mut self, mode: QpMode) -> QpOutcome<Self> {
        let (problem, c) = (self.problem, &self.c);
        let Some(at) = self.at.as_mut() else {
            return Err(QpFailure::Failed(RiccatiError::Unreachable));
        };
        let hess = at.hess.get_or_insert_with(|| {
            hessian(problem, c, self.objective, &at.x, &at.y, &at.lin.obstacles)
        });
        let solved = solve_regularized(
            problem,
            c,
            &at.x,
            &at.lin,
            hess,
            &at.offsets,
            &at.gradient,
            (mode.regularization, mode.last_regularization),
            mode.elastic,
            self.qp,
        );
        match solved {
            Ok((sol, e_inv, delta)) => {
                let (d, y_qp) = recover(problem, &at.lin, hess, &e_inv, &sol);
                Ok(QpStep {
                    largest_multiplier: y_qp.largest(),
                    kept_violation: sol.elastic_slacks.iter().flatten().sum(),
                    direction: d,
                    duals: y_qp,
                    regularization: delta,
                    iterations: sol.iterations,
                })
            }
            // Rows that cannot all hold with the bounds and the fixed final state.
            Err(e @ (RiccatiError::NotConverged { .. } | RiccatiError::Unreachable))
                if !at.lin.obstacles.is_empty() =>
            {
                Err(QpFailure::Inconsistent(e))
            }
            Err(e) => Err(QpFailure::Failed(e)),
        }
    }

    fn objective_slope(&self, d: &Direction, start: f64) -> f64 {
        let mut slope = start;
        if let Some(at) = &self.at {
            for (g, dx) in at.gradient.0.iter().zip(&d.x) {
                slope += g.dot(dx);
            }
            for (g, du) in at.gradient.1.iter().zip(&d.u) {
                slope += g.dot(du);
            }
        }
        slope
    }

    fn retract(&self, x: &DiscreteTrajectory, d: &Direction, alpha: f64) -> DiscreteTrajectory {
        retract(x, d, alpha)
    }

    fn merit_terms(&mut self, x: &DiscreteTrajectory) -> (f64, f64) {
        let r = residuals(self.problem, &self.c, x);
        let theta = r.l1_violation();
        self.trial = Some(r);
        (self.problem.objective(x, self.objective), theta)
    }

    fn correction(&mut self, d: &Direction, mode: QpMode) -> Option<Correction<Self>> {
        let (problem, c) = (self.problem, &self.c);
        let at = self.at.as_ref()?;
        let hess = at.hess.as_ref()?;
        let at_trial = self.trial.as_ref()?;
        let n = problem.phases;
        let lin = &at.lin;
        // The constraints at x ⊕ d minus their linear prediction.
        let corr = Offsets {
            initial: at_trial.initial - d.x[0],
            steps: (0..n)
                .map(|k| {
                    let s = &lin.steps[k];
                    at_trial.steps[k] - s.a * d.x[k] - s.b * d.u[k] - s.e * d.x[k + 1]
                })
                .collect(),
            terminal: at_trial.terminal - lin.terminal_jacobian * d.x[n],
            obstacles: lin
                .obstacles
                .iter()
                .zip(&at_trial.obstacles)
                .map(|(row, g)| g - row.gradient.dot(&block3(&d.x[row.node], POS)))
                .collect(),
        };
        let corrected = solve_regularized(
            problem,
            c,
            &at.x,
            lin,
            hess,
            &corr,
            &at.gradient,
            (mode.regularization, mode.last_regularization),
            mode.elastic,
            self.qp,
        );
        Some(corrected.map(|(sol, _, _)| (Direction { x: sol.x, u: sol.u }, sol.iterations)))
    }

    fn blend_duals(&self, y: &mut Multipliers, target: &Multipliers, alpha: f64) {
        y.blend(target, alpha);
    }
}
