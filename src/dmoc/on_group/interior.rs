//! A primal-dual interior point on the DMOC program itself, IPOPT's algorithm (Wächter & Biegler,
//! "On the implementation of an interior-point filter line-search algorithm for large-scale
//! nonlinear programming", Math. Program. 106, 2006) with the Riccati recursion as its linear
//! solver, as FATROP does (Vanroye et al., 2023): every iteration is one Newton step of the barrier
//! equations, so one factorization, where the SQP solves a whole QP (about eight factorizations).
//!
//! The rows (rotor bounds, obstacles, corridor balls) get slacks s > 0, g(x) − s = 0, and the
//! barrier −μ Σ ln s; μ falls monotonically (Fiacco–McCormick) once the barrier problem is solved to
//! κ_ε μ. After the fraction-to-the-boundary rule the step is backtracked until the filter of
//! (violation, barrier objective) pairs accepts it (their section 2.3; an ℓ1 merit stalled on the
//! chapter-3 problem), and the Hessian's inertia is corrected as in the SQP. A run that stalls or
//! fails returns its status: the caller falls back to the SQP.

use super::{
    Constants, Direction, DiscreteTrajectory, GroupSqpResult, GroupSqpSettings, GroupTranscription,
    KktResidual, Linearization, Multipliers, Objective, Offsets, So3xr3Problem, StepInversion,
    build_qp, flat_violation, hessian, kkt_residual, least_squares_multipliers, linearize,
    next_regularization, objective_gradient, recover, residuals, retract, start_of,
    thesis_to_so3xr3,
};
use crate::dmoc::ocp_qp::{self, OcpSolution, RiccatiError};
use crate::optim::sqp::{SqpIteration, SqpStatus};

/// The initial barrier parameter (IPOPT's `mu_init`).
const MU_INIT: f64 = 0.1;
/// The barrier problem counts as solved at error κ_ε μ (IPOPT's `barrier_tol_factor`).
const KAPPA_EPSILON: f64 = 10.0;
/// μ ← min(κ_μ μ, μ^θ_μ) (IPOPT's `mu_linear_decrease_factor`, `mu_superlinear_decrease_power`).
const KAPPA_MU: f64 = 0.2;
const THETA_MU: f64 = 1.5;
/// Fraction to the boundary τ = max(τ_min, 1 − μ).
const TAU_MIN: f64 = 0.99;
/// Multipliers stay within [μ/(κ_Σ s), κ_Σ μ/s] (IPOPT's `kappa_sigma`, eq. 16).
const KAPPA_SIGMA: f64 = 1e10;
/// Slacks start at least this far inside, in the rows' units (scaled rotor speed², m²). IPOPT
/// pushes by 1e-2; a guess deep inside an obstacle (g ≈ −r²) then gets slacks so small that the
/// fraction to the boundary cuts every step to a few thousandths. With 1 (the QP interior point's
/// own start) no continuation stage of the 100 random problems of `bench dmoc --random` stalls.
const SLACK_PUSH: f64 = 1.0;
/// The filter line search's constants (IPOPT's defaults; Wächter & Biegler, section 2.3).
const GAMMA_THETA: f64 = 1e-5;
const GAMMA_PHI: f64 = 1e-8;
const DELTA_SWITCH: f64 = 1.0;
const S_THETA: f64 = 1.1;
const S_PHI: f64 = 2.3;
const ETA_PHI: f64 = 1e-4;
/// A step below this fraction counts as short; this many short steps in a row end the run.
const SHORT_STEP: f64 = 1e-2;
const SHORT_STEPS_ALLOWED: u32 = 5;
/// Interior-point iterations before giving up.
const MAX_ITERATIONS: u32 = 150;

/// Per stage: the 8 rotor bound rows (u_i − lo, hi − u_i), then the obstacle rows at that node in the
/// linearization's order, as [`build_qp`] lays them out.
fn row_values(c: &Constants, x: &DiscreteTrajectory, nodes: &[usize], obstacles: &[f64]) -> Rows {
    let mut rows: Rows = x
        .controls
        .iter()
        .map(|u| {
            let mut r = Vec::with_capacity(8);
            for i in 0..4 {
                r.push(u[i] - c.lo);
                r.push(c.hi - u[i]);
            }
            r
        })
        .collect();
    rows.push(Vec::new());
    for (node, g) in nodes.iter().zip(obstacles) {
        rows[*node].push(*g);
    }
    rows
}

type Rows = Vec<Vec<f64>>;

/// The SQP's [`Multipliers`] from `y` with the rotor bounds' multipliers from `z`: the obstacle rows'
/// constraint multipliers are `y`'s own (IPOPT's y_d, which the Hessian uses; they equal the slacks'
/// bound multipliers z only at a solution, so the first Hessians do not see the negative curvature
/// of z = 1 on every obstacle row).
fn with_bounds(y: &Multipliers, z: &Rows) -> Multipliers {
    let mut full = y.clone();
    for (k, l) in z.iter().enumerate().take(full.lower.len()) {
        for i in 0..4 {
            full.lower[k][i] = l[2 * i];
            full.upper[k][i] = l[2 * i + 1];
        }
    }
    full
}

/// The obstacle rows' entries of a row-layout quantity, in the linearization's order.
fn obstacle_entries(rows: &Rows, nodes: &[usize]) -> Vec<f64> {
    let mut seen = vec![8usize; rows.len()];
    nodes
        .iter()
        .map(|&k| {
            seen[k] += 1;
            rows[k][seen[k] - 1]
        })
        .collect()
}

/// θ = |c(x)|₁ + |g(x) − s|₁.
fn violation(offsets: &Offsets, g: &Rows, s: &Rows) -> f64 {
    let equalities = offsets.equality_l1();
    let rows: f64 = g
        .iter()
        .flatten()
        .zip(s.iter().flatten())
        .map(|(g, s)| (g - s).abs())
        .sum();
    equalities + rows
}

fn log_barrier(s: &Rows) -> f64 {
    s.iter().flatten().map(|v| v.ln()).sum()
}

/// The largest α ≤ 1 with v + α dv ≥ (1 − τ) v.
fn fraction_to_boundary(v: &Rows, dv: &Rows, tau: f64) -> f64 {
    v.iter()
        .flatten()
        .zip(dv.iter().flatten())
        .filter(|(_, d)| **d < 0.0)
        .map(|(v, d)| -tau * v / d)
        .fold(1.0, f64::min)
}

/// The iterate's parts that the barrier problem's optimality error reads.
struct BarrierIterate<'a> {
    offsets: &'a Offsets,
    g: &'a Rows,
    s: &'a Rows,
    lam: &'a Rows,
    y: &'a Multipliers,
    nodes: &'a [usize],
}

impl BarrierIterate<'_> {
    /// The largest of the Lagrangian's `stationarity`, the slacks' stationarity (y_d = z), the
    /// equalities' and the rows' (g − s) residuals.
    fn error_but_complementarity(&self, stationarity: f64) -> f64 {
        let offsets = self.offsets;
        let mut equality_error = offsets.initial.amax().max(offsets.terminal.amax());
        for r in &offsets.steps {
            equality_error = equality_error.max(r.amax());
        }
        let row_error = self
            .g
            .iter()
            .flatten()
            .zip(self.s.iter().flatten())
            .fold(0.0f64, |m, (g, s)| m.max((g - s).abs()));
        let z_obstacles = obstacle_entries(self.lam, self.nodes);
        let slack_stationarity = self
            .y
            .obstacles
            .iter()
            .zip(&z_obstacles)
            .fold(0.0f64, |m, (y, z)| m.max((y - z).abs()));
        stationarity
            .max(slack_stationarity)
            .max(equality_error)
            .max(row_error)
    }

    /// The complementarity error at barrier parameter μ: max |s λ − μ|.
    fn complementarity_error(&self, mu: f64) -> f64 {
        self.s
            .iter()
            .flatten()
            .zip(self.lam.iter().flatten())
            .fold(0.0f64, |m, (s, l)| m.max((s * l - mu).abs()))
    }
}

/// μ after the barrier problem at μ is solved to κ_ε μ, as often as it is (Fiacco–McCormick:
/// μ ← max(min(κ_μ μ, μ^θ_μ), μ_min)); `error` is the barrier problem's error at a given μ.
fn barrier_parameter(mut mu: f64, mu_min: f64, error: impl Fn(f64) -> f64) -> f64 {
    while mu > mu_min && error(mu) <= KAPPA_EPSILON * mu {
        mu = (KAPPA_MU * mu).min(mu.powf(THETA_MU)).max(mu_min);
    }
    mu
}

/// The Newton step of the barrier equations, with the Hessian regularized by δ (from `delta`, grown
/// from `last_delta`) until the Riccati recursion finds it positive definite on the dynamics' null
/// space (IPOPT's inertia correction); and the factorizations it took.
fn regularized_direction(
    exact: &ocp_qp::OcpQp,
    qp: &ocp_qp::IpmSettings,
    (s, lam): (&Rows, &Rows),
    mu: f64,
    delta: &mut f64,
    last_delta: f64,
) -> (Result<ocp_qp::BarrierDirection, RiccatiError>, u32) {
    let mut factorizations = 0u32;
    loop {
        factorizations += 1;
        match ocp_qp::barrier_direction(exact, qp, s, lam, mu, *delta) {
            Ok(d) => return (Ok(d), factorizations),
            Err(RiccatiError::Indefinite { .. }) if *delta < 1e8 => {
                *delta = next_regularization(*delta, last_delta);
            }
            Err(e) => return (Err(e), factorizations),
        }
    }
}

/// A trial point accepted by the line search: the trajectory, its residuals, rows and slacks.
type Accepted = (DiscreteTrajectory, Offsets, Rows, Rows);

/// The backtracking line search of Wächter & Biegler's filter method (their eqs. 18–22) along the
/// step `d` (the slacks along `ds`) from `x`, whose violation is θ and barrier objective φ (slope
/// along the step `slope`).
struct FilterSearch<'a> {
    problem: &'a So3xr3Problem,
    c: &'a Constants,
    objective: Objective,
    x: &'a DiscreteTrajectory,
    d: &'a Direction,
    nodes: &'a [usize],
    slacks: (&'a Rows, &'a Rows),
    theta: f64,
    phi: f64,
    slope: f64,
    mu: f64,
    /// θ_max and θ_min.
    bounds: (f64, f64),
    filter: &'a [(f64, f64)],
}

impl FilterSearch<'_> {
    /// From `alpha_max` halving down to `min_step`: the accepted point, its step length, and whether
    /// it was accepted by the switching condition (an f-type step, which does not grow the filter).
    fn run(&self, alpha_max: f64, min_step: f64) -> (Option<Accepted>, f64, bool) {
        let (problem, c, objective, (s, ds)) = (self.problem, self.c, self.objective, self.slacks);
        let (theta, phi, slope, mu) = (self.theta, self.phi, self.slope, self.mu);
        let (theta_max, theta_min) = self.bounds;
        let noise = 1e-13 * phi.abs().max(1.0);
        let mut alpha = alpha_max;
        let mut f_type = false;
        while alpha >= min_step {
            let trial = retract(self.x, self.d, alpha);
            let trial_offsets = residuals(problem, c, &trial);
            let trial_g = row_values(c, &trial, self.nodes, &trial_offsets.obstacles);
            let trial_s: Rows = s
                .iter()
                .zip(ds)
                .map(|(s, d)| s.iter().zip(d).map(|(s, d)| s + alpha * d).collect())
                .collect();
            let trial_theta = violation(&trial_offsets, &trial_g, &trial_s);
            let trial_phi = problem.objective(&trial, objective) - mu * log_barrier(&trial_s);
            // The switching condition asks for an Armijo decrease of φ; otherwise θ or φ must fall
            // enough, and the point must be acceptable to the filter.
            let switching =
                slope < 0.0 && alpha * (-slope).powf(S_PHI) > DELTA_SWITCH * theta.powf(S_THETA);
            let acceptable_to_filter = trial_theta <= theta_max
                && self
                    .filter
                    .iter()
                    .all(|&(ft, fp): &(f64, f64)| trial_theta < ft || trial_phi < fp);
            let ok = if theta <= theta_min && switching {
                f_type = true;
                trial_phi <= phi + ETA_PHI * alpha * slope + noise
            } else {
                f_type = false;
                trial_theta <= (1.0 - GAMMA_THETA) * theta
                    || trial_phi <= phi - GAMMA_PHI * theta + noise
            };
            if ok && acceptable_to_filter {
                return (
                    Some((trial, trial_offsets, trial_g, trial_s)),
                    alpha,
                    f_type,
                );
            }
            alpha *= 0.5;
        }
        (None, alpha, f_type)
    }
}

/// The bound multipliers λ ← λ + α_z Δλ, kept within a factor κ_Σ of μ / s (IPOPT's safeguard).
fn step_bound_multipliers(lam: &mut Rows, dl: &Rows, s: &Rows, alpha_dual: f64, mu: f64) {
    for ((l, dl), s) in lam.iter_mut().zip(dl).zip(s) {
        for ((l, dl), s) in l.iter_mut().zip(dl).zip(s) {
            *l = (*l + alpha_dual * dl).clamp(mu / (KAPPA_SIGMA * s), KAPPA_SIGMA * mu / s);
        }
    }
}

/// The equality multipliers moved the primal step's fraction α towards the step's own.
fn step_multipliers(y: &mut Multipliers, y_new: &Multipliers, alpha: f64) {
    for (y, y_new) in y.steps.iter_mut().zip(&y_new.steps) {
        *y += (y_new - *y) * alpha;
    }
    y.terminal += (y_new.terminal - y.terminal) * alpha;
    for (y, y_new) in y.obstacles.iter_mut().zip(&y_new.obstacles) {
        *y += (y_new - *y) * alpha;
    }
}

/// Solves `problem` from `initial` by the interior point. The status says whether it converged; the
/// caller keeps the SQP as the fallback.
pub(super) fn solve(
    problem: &So3xr3Problem,
    objective: Objective,
    initial: &DiscreteTrajectory,
    settings: &GroupSqpSettings,
) -> GroupSqpResult {
    let n = problem.phases;
    let c = Constants::of(problem, settings.transcription);
    let mut x = start_of(&c, initial);
    let mut lin = linearize(problem, &c, &x);
    let nodes: Vec<usize> = lin.obstacles.iter().map(|r| r.node).collect();
    let mut iterations = Vec::new();
    let mut status = SqpStatus::MaxIterations;
    let mut qp_error = None;
    let mut qp_iterations = 0u32;
    let mut kkt = f64::INFINITY;
    // Rows at the final node have no stage of their own in the QP.
    if nodes.iter().any(|&k| k >= n) {
        status = SqpStatus::QpFailed;
        return finish(problem, objective, &c, x, status, kkt, iterations, 0, None);
    }
    let mut y = least_squares_multipliers(problem, &c, &x, objective, &settings.qp)
        .unwrap_or_else(|| Multipliers::zeros(n, nodes.len()));
    let mut offsets = residuals(problem, &c, &x);
    let mut g = row_values(&c, &x, &nodes, &offsets.obstacles);
    let mut s: Rows = g
        .iter()
        .map(|r| r.iter().map(|v| v.max(SLACK_PUSH)).collect())
        .collect();
    let mut lam: Rows = g.iter().map(|r| vec![1.0; r.len()]).collect();
    let mut mu = MU_INIT;
    let mu_min = settings.tolerance / 10.0;
    // The filter of (θ, φ) pairs, reset when μ changes, and its bounds on θ.
    let mut filter: Vec<(f64, f64)> = Vec::new();
    let mut filter_mu = mu;
    let (mut theta_max, mut theta_min) = (None::<f64>, None::<f64>);
    let mut last_delta = 0.0f64;
    let mut short_steps = 0u32;
    for _ in 0..MAX_ITERATIONS {
        let gradient = objective_gradient(objective, c.h, &x);
        let full = with_bounds(&y, &lam);
        let KktResidual {
            total: residual,
            primal,
            stationarity,
        } = kkt_residual(problem, &c, &x, &lin, &full, &gradient);
        kkt = residual;
        let f = problem.objective(&x, objective);
        if kkt <= settings.tolerance
            && primal <= settings.feasibility_tolerance.min(settings.tolerance)
        {
            status = SqpStatus::Solved;
            break;
        }
        // The barrier problem's error; μ falls while it is solved to κ_ε μ.
        let iterate = BarrierIterate {
            offsets: &offsets,
            g: &g,
            s: &s,
            lam: &lam,
            y: &y,
            nodes: &nodes,
        };
        let primal_dual_error = iterate.error_but_complementarity(stationarity);
        let barrier_error = |mu: f64| primal_dual_error.max(iterate.complementarity_error(mu));
        mu = barrier_parameter(mu, mu_min, barrier_error);
        let hess = hessian(problem, &c, objective, &x, &full, &lin.obstacles);
        // The Newton step, with the Hessian regularized until the Riccati recursion finds it
        // positive definite on the dynamics' null space (as the SQP's `solve_regularized`).
        // The first trial is a third of the last iteration's δ (IPOPT's κ_w⁻), or the exact Hessian.
        let mut delta = if last_delta / 3.0 >= 1e-8 {
            last_delta / 3.0
        } else {
            0.0
        };
        let (exact, e_inv) = build_qp(
            problem,
            &c,
            &x,
            &lin,
            &hess,
            &offsets,
            &gradient,
            0.0,
            None,
            StepInversion::Blocks,
        );
        let (step, factorizations) =
            regularized_direction(&exact, &settings.qp, (&s, &lam), mu, &mut delta, last_delta);
        qp_iterations += factorizations;
        let dir = match step {
            Ok(s) => s,
            Err(e) => {
                status = SqpStatus::QpFailed;
                qp_error = Some(e);
                break;
            }
        };
        last_delta = delta;
        let lam_full: Rows = lam
            .iter()
            .zip(&dir.multiplier_step)
            .map(|(l, d)| l.iter().zip(d).map(|(l, d)| l + d).collect())
            .collect();
        let as_solution = OcpSolution {
            x: dir.x,
            u: dir.u,
            costate: dir.costate,
            terminal_multiplier: dir.terminal_multiplier,
            row_multipliers: lam_full,
            elastic_slacks: Vec::new(),
            iterations: 1,
        };
        let (d, y_new) = recover(problem, &lin, &hess, &e_inv, &as_solution);
        let ds = dir.slack_step;
        let dl = dir.multiplier_step;
        let tau = TAU_MIN.max(1.0 - mu);
        let alpha_max = fraction_to_boundary(&s, &ds, tau);
        let alpha_dual = fraction_to_boundary(&lam, &dl, tau);
        // The barrier objective φ = f − μ Σ ln s, its directional derivative along the step, and
        // the violation θ (which the step zeroes to first order).
        let theta = violation(&offsets, &g, &s);
        let phi = f - mu * log_barrier(&s);
        let mut slope = 0.0;
        for (gx, dx) in gradient.0.iter().zip(&d.x) {
            slope += gx.dot(dx);
        }
        for (gu, du) in gradient.1.iter().zip(&d.u) {
            slope += gu.dot(du);
        }
        for (s, ds) in s.iter().flatten().zip(ds.iter().flatten()) {
            slope -= mu * ds / s;
        }
        let theta_max = *theta_max.get_or_insert(1e4 * theta.max(1.0));
        let theta_min = *theta_min.get_or_insert(1e-4 * theta.max(1.0));
        if mu != filter_mu {
            filter.clear();
            filter_mu = mu;
        }
        let search = FilterSearch {
            problem,
            c: &c,
            objective,
            x: &x,
            d: &d,
            nodes: &nodes,
            slacks: (&s, &ds),
            theta,
            phi,
            slope,
            mu,
            bounds: (theta_max, theta_min),
            filter: &filter,
        };
        let (accepted, alpha, f_type) = search.run(alpha_max, settings.min_step);
        if accepted.is_some() && !f_type {
            filter.push(((1.0 - GAMMA_THETA) * theta, phi - GAMMA_PHI * theta));
        }
        iterations.push(SqpIteration {
            objective: f,
            constraint_violation: primal,
            kkt_residual: kkt,
            step: if accepted.is_some() { alpha } else { 0.0 },
            qp_iterations: factorizations,
            second_order_correction: false,
            elastic: false,
            regularization: delta,
            interior_point: true,
        });
        let Some((next, next_offsets, next_g, next_s)) = accepted else {
            status = SqpStatus::LineSearchFailed;
            break;
        };
        // Stagnation: steps cut to a few thousandths by the boundary or the filter for several
        // iterations in a row (where IPOPT would enter its restoration phase): the SQP takes over.
        short_steps = if alpha < SHORT_STEP {
            short_steps + 1
        } else {
            0
        };
        if short_steps >= SHORT_STEPS_ALLOWED {
            status = SqpStatus::LineSearchFailed;
            x = next;
            break;
        }
        x = next;
        offsets = next_offsets;
        g = next_g;
        s = next_s;
        step_bound_multipliers(&mut lam, &dl, &s, alpha_dual, mu);
        step_multipliers(&mut y, &y_new, alpha);
        lin = linearize(problem, &c, &x);
    }
    finish(
        problem,
        objective,
        &c,
        x,
        status,
        kkt,
        iterations,
        qp_iterations,
        qp_error,
    )
}

#[allow(clippy::too_many_arguments)]
fn finish(
    problem: &So3xr3Problem,
    objective: Objective,
    c: &Constants,
    x: DiscreteTrajectory,
    status: SqpStatus,
    kkt: f64,
    iterations: Vec<SqpIteration>,
    qp_iterations: u32,
    qp_error: Option<RiccatiError>,
) -> GroupSqpResult {
    let (constraint_violation, x) = match c.form {
        GroupTranscription::So3xr3 => (flat_violation(problem, &x), x),
        GroupTranscription::Thesis { .. } => {
            let lin: Linearization = linearize(problem, c, &x);
            let gradient = objective_gradient(objective, c.h, &x);
            let none = Multipliers::zeros(problem.phases, lin.obstacles.len());
            let primal = kkt_residual(problem, c, &x, &lin, &none, &gradient).primal;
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
        qp_solves: qp_iterations,
        qp_iterations,
        qp_error,
    }
}
