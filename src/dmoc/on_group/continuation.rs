//! Continuation in the obstacles' size: solved first with every radius shrunk, then continued to full
//! size from that solution, with halfway stages when a stage fails.

use super::*;

/// The spheres' scales of [`solve_by_continuation`] as `kestrel dmoc` and the benchmarks use it:
/// 1 % of the radius first, then full size. Of the 100 problems of `bench dmoc --random`, 5 % as
/// the first stage left one (seed 69) at a local optimum 0.026 % above IPOPT's; 1 % and 2 % reach
/// IPOPT's optimum or a better one on all 100 at the same cost, and 30 % is worse on 8.
pub const CONTINUATION_SCALES: [f64; 2] = [0.01, 1.0];

/// Stages inserted halfway when a continuation stage fails, before the direct solve is tried.
pub(super) const MAX_CONTINUATION_HALVINGS: usize = 4;

/// [`solve`] by continuation in the obstacles' size: first with every sphere's radius scaled by
/// `scales[0]`, then each next scale from the previous solution, the last normally 1. Small spheres
/// let the first solve find the path the objective prefers before the obstacles constrain it (on
/// the chapter-3 angular-velocity objective this reaches IPOPT's optimum, where a direct solve
/// stops at a worse local one). The iterations of every stage are concatenated.
///
/// A stage that fails from the last solution (the obstacles grew too much at once: the path lies
/// deep inside them, where the linearization asks for metres of motion) is preceded by one halfway
/// between the two scales, up to [`MAX_CONTINUATION_HALVINGS`] times. If the continuation still
/// fails, the problem is solved directly from `initial`, and that result is kept when it is solved.
pub fn solve_by_continuation(
    problem: &So3xr3Problem,
    objective: Objective,
    initial: &DiscreteTrajectory,
    settings: &GroupSqpSettings,
    scales: &[f64],
) -> GroupSqpResult {
    let mut guess = initial.clone();
    let mut iterations = Vec::new();
    let (mut qp_solves, mut qp_iterations) = (0, 0);
    let mut last: Option<GroupSqpResult> = None;
    let mut targets = scales.to_vec();
    let (mut reached, mut halvings, mut i) = (None::<f64>, 0, 0);
    while i < targets.len() {
        let scale = targets[i];
        let mut stage = problem.clone();
        for o in &mut stage.obstacles {
            o.radius *= scale;
        }
        for o in &mut stage.shaped {
            o.shape = o.shape.scaled(scale);
            o.margin *= scale;
        }
        // The stages before the last only provide a starting point: solved to 1e-6.
        let stage_settings = if i + 1 < targets.len() {
            GroupSqpSettings {
                tolerance: settings.tolerance.max(1e-6),
                feasibility_tolerance: settings.feasibility_tolerance.max(1e-6),
                ..*settings
            }
        } else {
            *settings
        };
        let r = solve(&stage, objective, &guess, &stage_settings);
        iterations.extend(r.iterations.iter().copied());
        qp_solves += r.qp_solves;
        qp_iterations += r.qp_iterations;
        let solved = r.status == SqpStatus::Solved;
        if solved {
            guess = r.trajectory.clone();
            reached = Some(scale);
            i += 1;
        }
        last = Some(r);
        if !solved {
            match reached {
                Some(from) if halvings < MAX_CONTINUATION_HALVINGS && scale > from => {
                    targets.insert(i, 0.5 * (from + scale));
                    halvings += 1;
                }
                _ => break,
            }
        }
    }
    let mut r = match last {
        Some(r) if r.status == SqpStatus::Solved => r,
        failed => {
            let direct = solve(problem, objective, initial, settings);
            iterations.extend(direct.iterations.iter().copied());
            qp_solves += direct.qp_solves;
            qp_iterations += direct.qp_iterations;
            match failed {
                Some(f) if direct.status != SqpStatus::Solved => f,
                _ => direct,
            }
        }
    };
    r.iterations = iterations;
    r.qp_solves = qp_solves;
    r.qp_iterations = qp_iterations;
    r
}
