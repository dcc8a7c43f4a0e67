//! The solve: the interior point on the program (the default) or the SQP with its ℓ1-merit line
//! search, second-order correction and elastic mode, from a guess.

use super::*;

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

/// [`solve`] by sequential quadratic programming.
pub(super) fn solve_sqp(
    problem: &So3xr3Problem,
    objective: Objective,
    initial: &DiscreteTrajectory,
    settings: &GroupSqpSettings,
) -> GroupSqpResult {
    let n = problem.phases;
    let c = Constants::of(problem, settings.transcription);
    let mut x = start_of(&c, initial);
    let rows = obstacle_rows(problem, &x).len();
    let mut y = least_squares_multipliers(problem, &c, &x, objective, &settings.qp)
        .unwrap_or_else(|| Multipliers::zeros(n, rows));
    let mut penalty = 1.0f64;
    let mut last_delta = 0.0f64;
    // δ of the retry when the exact Hessian's step is too short (see below).
    let mut proximal = 1e-4f64;
    let mut iterations = Vec::new();
    let mut qp_solves = 0u32;
    let mut qp_iterations = 0u32;
    let mut status = SqpStatus::MaxIterations;
    let mut kkt = f64::INFINITY;
    let mut history = std::collections::VecDeque::new();
    let mut qp_error = None;
    // The violations θ of the consecutive elastic iterations up to now.
    let mut elastic_thetas: Vec<f64> = Vec::new();
    // The elastic weight, kept from one elastic QP to the next (raised only when a step leaves the
    // rows' linearized violation almost as it was): letting it follow the multipliers, which sit at
    // the weight in elastic mode, made it grow fivefold per iteration.
    let mut elastic_weight: Option<f64> = None;
    'major: for _ in 0..settings.max_iterations {
        let lin = linearize(problem, &c, &x);
        let gradient = objective_gradient(objective, c.h, &x);
        let KktResidual {
            total: residual,
            primal,
            ..
        } = kkt_residual(problem, &c, &x, &lin, &y, &gradient);
        kkt = residual;
        let f = problem.objective(&x, objective);
        if kkt <= settings.tolerance
            && primal <= settings.feasibility_tolerance.min(settings.tolerance)
        {
            status = SqpStatus::Solved;
            break;
        }
        let hess = hessian(problem, &c, objective, &x, &y, &lin.obstacles);
        let offsets = Offsets {
            initial: initial_residual(problem, &x),
            steps: lin.steps.iter().map(|s| s.residual).collect(),
            terminal: lin.terminal,
            obstacles: lin.obstacles.iter().map(|r| r.value).collect(),
        };
        let theta = offsets.l1_violation();
        // The exact Hessian first; if its step is cut below a tenth by the line search — a QP
        // convex only through the barrier terms, whose step is poor — once more regularized.
        let mut first = 0.0;
        // Elastic mode (SL1QP, Fletcher): when the linearized obstacle and corridor rows cannot all
        // hold with the bounds and the fixed final state, they may be violated at the cost of the
        // merit's penalty per unit (at least 100), so the QP models the ℓ1 merit and its step still
        // reduces it.
        let mut elastic: Option<f64> = None;
        // The penalty may fall back towards what the multipliers need (halving per iteration): one
        // inflated by a transient multiplier spike would otherwise let the line search accept only
        // tiny steps for the rest of the solve.
        penalty = (0.5 * penalty).max(1.0);
        let (sol, delta, accepted, alpha, soc, y_qp) = loop {
            let solved = solve_regularized(
                problem,
                &c,
                &x,
                &lin,
                &hess,
                &offsets,
                &gradient,
                (first, last_delta),
                elastic,
                &settings.qp,
            );
            qp_solves += 1;
            let (sol, e_inv, delta) = match solved {
                Ok(s) => s,
                Err(RiccatiError::NotConverged { .. } | RiccatiError::Unreachable)
                    if elastic.is_none() && !lin.obstacles.is_empty() =>
                {
                    elastic = Some(*elastic_weight.get_or_insert(penalty.max(100.0)));
                    continue;
                }
                Err(e) => {
                    status = SqpStatus::QpFailed;
                    qp_error = Some(e);
                    break 'major;
                }
            };
            qp_iterations += sol.iterations;
            last_delta = delta;
            let (d, y_qp) = recover(problem, &lin, &hess, &e_inv, &sol);
            penalty = penalty.max(1.1 * y_qp.largest() + 1e-3);
            // Merit φ = f + ν θ and its directional derivative along d (which satisfies the
            // linearization, the elastic rows up to their t).
            let merit = f + penalty * theta;
            // Nonmonotone reference for full steps (Grippo, Lampariello & Lucidi 1986): the largest merit
            // of the last few iterates, so a full step hit by the Maratos effect is not cut back.
            let reference = history
                .iter()
                .map(|(fh, th): &(f64, f64)| fh + penalty * th)
                .fold(merit, f64::max);
            // In elastic mode the linearized rows keep a violation of at most Σ t.
            let kept: f64 = sol.elastic_slacks.iter().flatten().sum();
            if let Some(nu) = elastic {
                let rows: f64 = offsets.obstacles.iter().map(|g| (-g).max(0.0)).sum();
                if kept > 0.9 * rows {
                    elastic_weight = Some((nu * 10.0).min(1e8));
                }
            }
            let mut slope = -penalty * (theta - kept);
            for (g, dx) in gradient.0.iter().zip(&d.x) {
                slope += g.dot(dx);
            }
            for (g, du) in gradient.1.iter().zip(&d.u) {
                slope += g.dot(du);
            }
            let merit_of = |t: &DiscreteTrajectory, at: &Offsets| {
                problem.objective(t, objective) + penalty * at.l1_violation()
            };
            let merit_at = |t: &DiscreteTrajectory| merit_of(t, &residuals(problem, &c, t));
            // Decreases below the merit's rounding error count as decreases: at a solution the step and
            // the predicted decrease are at the level of rounding.
            let noise = 1e-13 * merit.abs().max(1.0);
            let mut alpha = 1.0;
            let mut accepted: Option<DiscreteTrajectory> = None;
            let mut soc = false;
            let trial = retract(&x, &d, 1.0);
            let at_trial = residuals(problem, &c, &trial);
            if merit_of(&trial, &at_trial) <= reference + settings.armijo * slope + noise {
                accepted = Some(trial);
            } else {
                // Second-order correction: the constraints at x ⊕ d minus their linear prediction.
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
                    &c,
                    &x,
                    &lin,
                    &hess,
                    &corr,
                    &gradient,
                    (delta, delta),
                    elastic,
                    &settings.qp,
                );
                qp_solves += 1;
                if let Ok((sol2, _, _)) = corrected {
                    qp_iterations += sol2.iterations;
                    let d2 = Direction {
                        x: sol2.x,
                        u: sol2.u,
                    };
                    let trial2 = retract(&x, &d2, 1.0);
                    if merit_at(&trial2) <= reference + settings.armijo * slope + noise {
                        accepted = Some(trial2);
                        soc = true;
                    }
                }
                if accepted.is_none() {
                    alpha = 0.5;
                    while alpha >= settings.min_step {
                        let t = retract(&x, &d, alpha);
                        if merit_at(&t) <= merit + settings.armijo * alpha * slope + noise {
                            accepted = Some(t);
                            break;
                        }
                        alpha *= 0.5;
                    }
                }
            }
            if delta == 0.0 && first == 0.0 && accepted.as_ref().is_none_or(|_| alpha < 0.1) {
                first = proximal.max(last_delta);
                continue;
            }
            if first > 0.0 {
                // Levenberg–Marquardt-like: a proximal δ that gave a full step is relaxed, one that
                // did not is stiffened, so degenerate problems (controls without cost) still
                // converge fast once near the solution.
                proximal = if accepted.is_some() && alpha >= 1.0 {
                    (first / 3.0).max(1e-10)
                } else {
                    first * 8.0
                };
            }
            break (sol, delta, accepted, alpha, soc, y_qp);
        };
        iterations.push(SqpIteration {
            objective: f,
            constraint_violation: primal,
            kkt_residual: kkt,
            step: if accepted.is_some() { alpha } else { 0.0 },
            qp_iterations: sol.iterations,
            second_order_correction: soc,
            elastic: elastic.is_some(),
            regularization: delta,
            interior_point: false,
        });
        let Some(next) = accepted else {
            // In elastic mode a step the merit refuses means the violation cannot fall further here.
            status = if elastic.is_some() {
                SqpStatus::Infeasible
            } else {
                SqpStatus::LineSearchFailed
            };
            break;
        };
        // Locally infeasible: elastic for the last six iterations and the violation no longer falls.
        if elastic.is_some() {
            elastic_thetas.push(theta);
        } else {
            elastic_thetas.clear();
        }
        let recent = &elastic_thetas[elastic_thetas.len().saturating_sub(6)..];
        if recent.len() == 6 && recent[5] >= 0.999 * recent[0] {
            status = SqpStatus::Infeasible;
            x = next;
            break;
        }
        history.push_back((f, theta));
        if history.len() > settings.nonmonotone_memory {
            history.pop_front();
        }
        x = next;
        // The QP's multipliers in full: they do not depend on the step length along d.
        y = y_qp;
    }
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
        status,
        objective: problem.objective(&x, objective),
        constraint_violation,
        kkt_residual: kkt,
        trajectory: x,
        iterations,
        qp_solves,
        qp_iterations,
        qp_error,
    }
}
