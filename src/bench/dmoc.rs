//! `kestrel bench dmoc`: the chapter-3 `so3xr3` problem solved on the group (Riccati QPs) from the
//! benchmark's straight-line guess, per objective, repeated; with the IPOPT reference alongside.

use std::time::Instant;

use serde::Serialize;

use crate::mission::settings::Objective;
use crate::motion::dmoc::So3xr3Problem;
use crate::motion::dmoc_group::{self, GroupSqpSettings};
use crate::motion::sqp::SqpStatus;

/// The figures of one objective.
#[derive(Debug, Clone, Serialize)]
pub struct DmocRow {
    pub objective_kind: &'static str,
    pub runs: usize,
    pub status: SqpStatus,
    pub iterations: usize,
    pub qp_iterations: u32,
    pub objective: f64,
    pub constraint_violation: f64,
    pub kkt_residual: f64,
    pub median_s: f64,
    pub p95_s: f64,
    pub max_s: f64,
    /// CasADi 3.8.2 + IPOPT 3.14 on this machine class (issue #7).
    pub ipopt_objective: f64,
    pub ipopt_iterations: usize,
    pub ipopt_median_s: f64,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

pub fn run(reps: usize) -> Vec<DmocRow> {
    let problem = So3xr3Problem::chapter3();
    let guess = problem.initial_guess();
    let settings = GroupSqpSettings::default();
    let reps = reps.max(1);
    [
        (Objective::Energy, "energy", 96.871437, 54, 0.35),
        (Objective::Angvel, "angvel", 0.060845, 67, 0.47),
    ]
    .into_iter()
    .map(
        |(objective, name, ipopt_objective, ipopt_iterations, ipopt_median_s)| {
            let mut times = Vec::with_capacity(reps);
            let mut last = None;
            for _ in 0..reps {
                let started = Instant::now();
                let r = dmoc_group::solve(&problem, objective, &guess, &settings);
                times.push(started.elapsed().as_secs_f64());
                last = Some(r);
            }
            times.sort_by(f64::total_cmp);
            let r = last.expect("at least one run");
            DmocRow {
                objective_kind: name,
                runs: reps,
                status: r.status,
                iterations: r.iterations.len(),
                qp_iterations: r.qp_iterations,
                objective: r.objective,
                constraint_violation: r.constraint_violation,
                kkt_residual: r.kkt_residual,
                median_s: quantile(&times, 0.5),
                p95_s: quantile(&times, 0.95),
                max_s: quantile(&times, 1.0),
                ipopt_objective,
                ipopt_iterations,
                ipopt_median_s,
            }
        },
    )
    .collect()
}
