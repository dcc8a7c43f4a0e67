//! `kestrel bench dmoc`: the chapter-3 problem solved on the group (Riccati QPs) from the benchmark's
//! straight-line guess, per transcription and objective, repeated; with the IPOPT reference alongside.

use std::time::Instant;

use serde::Serialize;

use crate::dmoc::on_group::{self, GroupSqpSettings, GroupTranscription};
use crate::dmoc::settings::Objective;
use crate::dmoc::so3xr3::So3xr3Problem;
use crate::optim::sqp::SqpStatus;

/// The figures of one case.
#[derive(Debug, Clone, Serialize)]
pub struct DmocRow {
    pub transcription: &'static str,
    /// Solved by continuation in the obstacles' size (1 %, then 100 %).
    pub continuation: bool,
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
    /// The reference: CasADi 3.8.2 + IPOPT 3.14 on this machine class for so3xr3 (issue #7); for
    /// the thesis transcription the thesis's IPOPT 3.12 run (99 iterations, 3.264 s), which
    /// published no objective (null).
    pub ipopt_objective: Option<f64>,
    pub ipopt_iterations: usize,
    pub ipopt_median_s: f64,
}

/// The `q` quantile (0…1) of non-empty `sorted` values, by the nearest rank.
pub(crate) fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// One case: its transcription and objective, and the reference figures.
struct Case {
    continuation: bool,
    transcription: GroupTranscription,
    objective: Objective,
    reference: (Option<f64>, usize, f64),
}

pub fn run(reps: usize) -> Vec<DmocRow> {
    let problem = So3xr3Problem::chapter3();
    let guess = problem.initial_guess();
    let reps = reps.max(1);
    let cases = [
        Case {
            continuation: false,
            transcription: GroupTranscription::So3xr3,
            objective: Objective::Energy,
            reference: (Some(96.871437), 54, 0.35),
        },
        Case {
            continuation: false,
            transcription: GroupTranscription::So3xr3,
            objective: Objective::Angvel,
            reference: (Some(0.060845), 67, 0.47),
        },
        Case {
            continuation: false,
            transcription: GroupTranscription::Thesis { linearized: false },
            objective: Objective::Energy,
            reference: (None, 99, 3.264),
        },
        Case {
            continuation: true,
            transcription: GroupTranscription::So3xr3,
            objective: Objective::Energy,
            reference: (Some(96.871437), 54, 0.35),
        },
        Case {
            continuation: true,
            transcription: GroupTranscription::So3xr3,
            objective: Objective::Angvel,
            reference: (Some(0.060845), 67, 0.47),
        },
    ];
    cases
        .into_iter()
        .map(|case| {
            let settings = GroupSqpSettings {
                transcription: case.transcription,
                ..GroupSqpSettings::default()
            };
            let mut times = Vec::with_capacity(reps);
            let mut last = None;
            for _ in 0..reps {
                let started = Instant::now();
                let r = if case.continuation {
                    on_group::solve_by_continuation(
                        &problem,
                        case.objective,
                        &guess,
                        &settings,
                        &on_group::CONTINUATION_SCALES,
                    )
                } else {
                    on_group::solve(&problem, case.objective, &guess, &settings)
                };
                times.push(started.elapsed().as_secs_f64());
                last = Some(r);
            }
            times.sort_by(f64::total_cmp);
            let r = last.expect("at least one run");
            DmocRow {
                transcription: case.transcription.name(),
                continuation: case.continuation,
                objective_kind: case.objective.name(),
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
                ipopt_objective: case.reference.0,
                ipopt_iterations: case.reference.1,
                ipopt_median_s: case.reference.2,
            }
        })
        .collect()
}
