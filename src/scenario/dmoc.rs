//! One DMOC solve of a mission, as `kestrel dmoc` asks for it (thesis ch. 3): the mission's first
//! agent rest to rest from its start to a region's centre, past the obstacles as constraints or,
//! with a corridor, along a BiTRRT path in the free space around it ([`crate::leg`]).

use crate::dmoc::free_time::{self, Evaluation, FreeTimeSettings};
use crate::dmoc::on_group::{self, GroupMethod, GroupSqpResult, GroupTranscription};
use crate::dmoc::so3xr3::{
    DiscreteTrajectory, FlownCheck, So3xr3Nlp, So3xr3Problem, VariableLayout,
};
use crate::dmoc::{Objective, Transcription};
use crate::leg::{self, LegFailure, LegSettings, MotionSettings};
use crate::mission::Mission;
use crate::optim::sqp::{self, SqpIteration, SqpSettings, SqpStatus};
use crate::path::bitrrt::Space;
use crate::trajectory::timing::TimingLimits;
use crate::world::octree::Octree;

use super::{ScenarioError, dmoc_ends, dmoc_problem};

/// Which SQP solves the problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum QpChoice {
    /// On the group, stage-wise QPs by the Riccati interior point.
    Riccati,
    /// The 9-entry form, sparse QPs by Clarabel, with the step-local augmentation weight ρ.
    Clarabel { augmentation: f64 },
}

/// What to solve: every choice `kestrel dmoc` offers; `None` takes the mission's `[planner.dmoc]`.
#[derive(Debug, Clone, PartialEq)]
pub struct DmocRequest {
    /// The region to reach (default: the first).
    pub to: Option<String>,
    pub transcription: Option<Transcription>,
    pub objective: Option<Objective>,
    pub method: Option<GroupMethod>,
    pub qp: QpChoice,
    /// Along a BiTRRT path in balls of free space instead of the obstacles as constraints.
    pub corridor: bool,
    /// At full size straight from the guess instead of by continuation in the spheres' size.
    pub direct: bool,
}

/// A request that cannot be solved as asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DmocRequestError {
    #[error("the `thesis` transcription is solved on the group only: use --qp riccati")]
    ThesisNeedsRiccati,
    #[error("--corridor needs --qp riccati")]
    CorridorNeedsRiccati,
    #[error("free_final_time (in [planner.dmoc]) needs --qp riccati and no --corridor")]
    FreeTimeNeedsRiccati,
    #[error(
        "--qp clarabel solves the 9-entry form, whose obstacle rows are spheres; this mission has \
         boxes or cylinders: use the default --qp riccati (their signed distance), or --corridor"
    )]
    ClarabelNeedsSpheres,
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The corridor's leg failed (no path, or DMOC along it).
    #[error("DMOC through the corridor failed: {0}")]
    Corridor(LegFailure),
}

/// What `kestrel dmoc --json` reports.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DmocReport {
    pub transcription: &'static str,
    pub qp_solver: &'static str,
    /// Obstacles kept out by a corridor around a BiTRRT path instead of sphere constraints.
    pub corridor: bool,
    /// Solved by continuation in the spheres' size (1 %, then full).
    pub continuation: bool,
    /// Final time T, s (optimized with `free_final_time`).
    pub duration_s: f64,
    /// With `free_final_time`: every J*(T) evaluated by the search.
    pub final_time_search: Vec<Evaluation>,
    pub objective_kind: &'static str,
    pub variables: usize,
    pub equalities: usize,
    pub inequalities: usize,
    pub bounds: usize,
    pub iterations: usize,
    pub qp_solves: u32,
    pub solve_time_s: f64,
    pub objective: f64,
    pub constraint_violation: f64,
    pub kkt_residual: f64,
    pub status: SqpStatus,
    /// The result flown in the simulator with the geometric controller.
    pub flown: FlownCheck,
    pub convergence: Vec<SqpIteration>,
}

/// A solve: the report, the problem (its duration the one solved for), the trajectory, and the
/// duration the mission asked for.
#[derive(Debug, Clone)]
pub struct DmocSolve {
    pub report: DmocReport,
    pub problem: So3xr3Problem,
    pub trajectory: DiscreteTrajectory,
    pub nominal_duration_s: f64,
}

/// What either solver returns.
struct Outcome {
    status: SqpStatus,
    trajectory: DiscreteTrajectory,
    objective: f64,
    constraint_violation: f64,
    kkt_residual: f64,
    iterations: Vec<SqpIteration>,
    qp_solves: u32,
}

impl From<GroupSqpResult> for Outcome {
    fn from(r: GroupSqpResult) -> Self {
        Self {
            status: r.status,
            trajectory: r.trajectory,
            objective: r.objective,
            constraint_violation: r.constraint_violation,
            kkt_residual: r.kkt_residual,
            iterations: r.iterations,
            qp_solves: r.qp_solves,
        }
    }
}

/// Solves `request` on `mission`; `clock` (s, monotone) times the solve and bounds the corridor's
/// BiTRRT search by the mission's `time_limit_s`.
pub fn solve(
    mission: &Mission,
    request: &DmocRequest,
    clock: &dyn Fn() -> f64,
) -> Result<DmocSolve, DmocRequestError> {
    let mut settings = mission.planner.dmoc.clone();
    if let Some(method) = request.method {
        settings.method = method;
    }
    let qp = request.qp;
    let objective = request.objective.unwrap_or(settings.objective);
    let form =
        settings.group_transcription(request.transcription.unwrap_or(settings.transcription));
    if form != GroupTranscription::So3xr3 && qp != QpChoice::Riccati {
        return Err(DmocRequestError::ThesisNeedsRiccati);
    }
    if request.corridor && qp != QpChoice::Riccati {
        return Err(DmocRequestError::CorridorNeedsRiccati);
    }
    if settings.free_final_time && (request.corridor || qp != QpChoice::Riccati) {
        return Err(DmocRequestError::FreeTimeNeedsRiccati);
    }
    // Continuation in the obstacles' size: the default for a plain on-group solve.
    let continuation = !request.direct
        && !request.corridor
        && !settings.free_final_time
        && qp == QpChoice::Riccati;
    let to = request.to.as_deref();
    let mut evaluations = Vec::new();
    let (mut problem, result, solve_time_s, flown, duration_s) = if request.corridor {
        let (from, goal) = dmoc_ends(mission, to)?;
        let agent = mission.agents.first().ok_or(ScenarioError::NoAgent)?;
        let tree = Octree::build(&mission.world, agent.safety_radius);
        let space = Space::new(&mission.world, &tree, agent.safety_radius);
        let started = clock();
        let limit = mission.planner.bitrrt.time_limit_s;
        let segment = settings.segment_settings(objective, form, settings.kkt_tolerance);
        let limits = TimingLimits {
            max_speed: settings.cruise_speed,
            ..TimingLimits::default()
        };
        let leg_settings = LegSettings {
            bitrrt: &mission.planner.bitrrt,
            seed: mission.planner.seed,
            stop: &|| clock() - started > limit,
            motion: MotionSettings {
                vehicle: &agent.vehicle,
                limits: &limits,
                segment: &segment,
                corridors: &mission.world.corridors,
            },
        };
        let path = match leg::plan_path(&space, from, goal, &leg_settings) {
            Ok(path) => path,
            Err(failure) => return Err(DmocRequestError::Corridor(failure)),
        };
        let solve_started = clock();
        let solution = leg::solve_along(&path.smoothed, &space, &leg_settings.motion)
            .map_err(DmocRequestError::Corridor)?;
        let seconds = clock() - solve_started;
        // Flown against the world's obstacles (the clearance of the centre to their surfaces).
        let flown = solution.problem.fly_with(&solution.sqp.trajectory, &|p| {
            space.clearance(p) + agent.safety_radius
        });
        let duration_s = solution.problem.duration;
        let result: Outcome = solution.sqp.into();
        (solution.problem, result, seconds, Some(flown), duration_s)
    } else {
        let problem = dmoc_problem(mission, to)?;
        if matches!(qp, QpChoice::Clarabel { .. }) && !problem.shaped.is_empty() {
            return Err(DmocRequestError::ClarabelNeedsSpheres);
        }
        let mut duration_s = problem.duration;
        let started = clock();
        let result = match qp {
            QpChoice::Riccati => {
                let sqp = settings.sqp_settings(form, settings.kkt_tolerance);
                let guess = problem.initial_guess();
                let r = if settings.free_final_time {
                    let free = free_time::solve(
                        &problem,
                        objective,
                        &guess,
                        &sqp,
                        &FreeTimeSettings::default(),
                    );
                    duration_s = free.duration_s;
                    evaluations = free.evaluations;
                    free.result
                } else if continuation {
                    on_group::solve_by_continuation(
                        &problem,
                        objective,
                        &guess,
                        &sqp,
                        &on_group::CONTINUATION_SCALES,
                    )
                } else {
                    on_group::solve(&problem, objective, &guess, &sqp)
                };
                r.into()
            }
            QpChoice::Clarabel { augmentation } => {
                let lay = VariableLayout {
                    phases: problem.phases,
                };
                let nlp = So3xr3Nlp {
                    problem: &problem,
                    objective,
                    augmentation,
                };
                let r = sqp::solve(
                    &nlp,
                    &lay.flatten(&problem.initial_guess()),
                    &SqpSettings {
                        tolerance: settings.kkt_tolerance,
                        max_iterations: settings.max_iterations,
                        ..SqpSettings::default()
                    },
                );
                Outcome {
                    status: r.status,
                    trajectory: lay.unflatten(&r.x),
                    objective: r.objective,
                    constraint_violation: r.constraint_violation,
                    kkt_residual: r.kkt_residual,
                    iterations: r.iterations,
                    qp_solves: r.qp_solves,
                }
            }
        };
        let seconds = clock() - started;
        (problem, result, seconds, None, duration_s)
    };
    // The flight check and the recording use the final time solved for.
    let nominal_duration_s = problem.duration;
    problem.duration = duration_s;
    let d = problem.dimensions();
    let report = DmocReport {
        transcription: form.name(),
        qp_solver: match qp {
            QpChoice::Riccati => "riccati",
            QpChoice::Clarabel { .. } => "clarabel",
        },
        corridor: request.corridor,
        continuation,
        duration_s,
        final_time_search: evaluations,
        objective_kind: objective.name(),
        variables: d.variables,
        equalities: d.equalities,
        inequalities: d.inequalities,
        bounds: d.bounds,
        iterations: result.iterations.len(),
        qp_solves: result.qp_solves,
        solve_time_s,
        objective: result.objective,
        constraint_violation: result.constraint_violation,
        kkt_residual: result.kkt_residual,
        status: result.status,
        flown: flown.unwrap_or_else(|| problem.fly(&result.trajectory)),
        convergence: result.iterations,
    };
    Ok(DmocSolve {
        report,
        problem,
        trajectory: result.trajectory,
        nominal_duration_s,
    })
}
