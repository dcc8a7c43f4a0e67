//! DMOC with a free final time (thesis eq 3.24: the step Δt is a decision variable). The final time
//! couples every stage, so instead of one more variable in the stage-wise QPs it is optimized in an
//! outer loop: the optimal objective J*(T) is minimized over T by golden-section search, each J*(T)
//! a full solve warm-started from the previous optimum re-timed to T.

use super::on_group::{self, GroupSqpResult, GroupSqpSettings};
use super::so3xr3::{DiscreteTrajectory, So3xr3Problem};
use crate::dmoc::objective::Objective;
use crate::optim::sqp::SqpStatus;

/// Settings of the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeTimeSettings {
    /// The final time is searched in [lower × T₀, upper × T₀], T₀ the problem's duration.
    /// Defaults 0.5 and 2.
    pub lower: f64,
    pub upper: f64,
    /// Width of the final bracket, s. Default 1e-3.
    pub tolerance_s: f64,
}

impl Default for FreeTimeSettings {
    fn default() -> Self {
        Self {
            lower: 0.5,
            upper: 2.0,
            tolerance_s: 1e-3,
        }
    }
}

/// One evaluation of J*(T).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Evaluation {
    pub duration_s: f64,
    pub objective: f64,
    pub status: SqpStatus,
    pub iterations: usize,
}

/// The best solve found and every evaluation, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeTimeResult {
    pub duration_s: f64,
    pub result: GroupSqpResult,
    pub evaluations: Vec<Evaluation>,
}

/// `x` re-timed from `from` to `to` seconds: the same path, rates scaled by from/to.
fn retime(x: &DiscreteTrajectory, from: f64, to: f64) -> DiscreteTrajectory {
    let s = from / to;
    let mut y = x.clone();
    for w in &mut y.angular_velocity {
        *w *= s;
    }
    for v in &mut y.velocity {
        *v *= s;
    }
    y
}

/// Minimizes the optimal objective over the final time. A solve that does not converge counts as
/// +∞, so the search stays among feasible durations; J*(T) is assumed unimodal on the bracket.
pub fn solve(
    problem: &So3xr3Problem,
    objective: Objective,
    initial: &DiscreteTrajectory,
    settings: &GroupSqpSettings,
    search: &FreeTimeSettings,
) -> FreeTimeResult {
    let t0 = problem.duration;
    let mut evaluations = Vec::new();
    let mut best: Option<(f64, GroupSqpResult)> = None;
    let mut warm = (initial.clone(), t0);
    let mut evaluate = |t: f64,
                        evaluations: &mut Vec<Evaluation>,
                        best: &mut Option<(f64, GroupSqpResult)>|
     -> f64 {
        let p = So3xr3Problem {
            duration: t,
            ..problem.clone()
        };
        let guess = retime(&warm.0, warm.1, t);
        let r = on_group::solve(&p, objective, &guess, settings);
        let value = if r.status == SqpStatus::Solved {
            r.objective
        } else {
            f64::INFINITY
        };
        evaluations.push(Evaluation {
            duration_s: t,
            objective: r.objective,
            status: r.status,
            iterations: r.iterations.len(),
        });
        // The best solved duration; until one solves, the first attempt (the nominal duration).
        let better = match best {
            None => true,
            Some((_, b)) => {
                r.status == SqpStatus::Solved
                    && (b.status != SqpStatus::Solved || value < b.objective)
            }
        };
        if r.status == SqpStatus::Solved {
            warm = (r.trajectory.clone(), t);
        }
        if better {
            *best = Some((t, r));
        }
        value
    };
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (search.lower * t0, search.upper * t0);
    // The nominal duration first: its solve from the given guess warm-starts the others.
    evaluate(t0, &mut evaluations, &mut best);
    let mut c = b - phi * (b - a);
    let mut d = a + phi * (b - a);
    let mut fc = evaluate(c, &mut evaluations, &mut best);
    let mut fd = evaluate(d, &mut evaluations, &mut best);
    while b - a > search.tolerance_s {
        if fc <= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - phi * (b - a);
            fc = evaluate(c, &mut evaluations, &mut best);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + phi * (b - a);
            fd = evaluate(d, &mut evaluations, &mut best);
        }
    }
    let (duration_s, result) = best.expect("the nominal duration is always evaluated");
    FreeTimeResult {
        duration_s,
        result,
        evaluations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_free_final_time_is_a_minimum_of_the_optimal_energy_over_the_duration() {
        let mut p = So3xr3Problem::chapter3();
        p.obstacles.clear();
        p.phases = 40;
        let settings = GroupSqpSettings::default();
        let r = solve(
            &p,
            Objective::Energy,
            &p.initial_guess(),
            &settings,
            &FreeTimeSettings::default(),
        );
        assert_eq!(r.result.status, SqpStatus::Solved);
        assert!(r.duration_s > 0.5 * p.duration && r.duration_s < 2.0 * p.duration);
        // Independently: the optimum at the found duration is no worse than 1 % either side.
        for f in [0.99, 1.01] {
            let q = So3xr3Problem {
                duration: r.duration_s * f,
                ..p.clone()
            };
            let other = on_group::solve(&q, Objective::Energy, &p.initial_guess(), &settings);
            assert_eq!(other.status, SqpStatus::Solved);
            assert!(
                other.objective >= r.result.objective - 1e-9,
                "T = {}: {} < {}",
                q.duration,
                other.objective,
                r.result.objective
            );
        }
        // The nominal duration is not the optimum here: the search moved.
        assert!((r.duration_s - p.duration).abs() > 0.05);
    }
}
