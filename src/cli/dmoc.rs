//! `kestrel dmoc`: one DMOC solve of a mission's first agent from its start to a region (thesis ch. 3).

use std::path::{Path, PathBuf};
use std::time::Instant;

use kestrel::dmoc::free_time::{self, FreeTimeSettings};
use kestrel::dmoc::on_group::{self, GroupMethod, GroupTranscription};
use kestrel::dmoc::settings::{Objective, Transcription};
use kestrel::dmoc::so3xr3::{
    DiscreteTrajectory, FlownCheck, So3xr3Nlp, So3xr3Problem, VariableLayout,
};
use kestrel::mission::Mission;
use kestrel::optim::sqp::{self, SqpIteration, SqpSettings, SqpStatus};

use super::input::load_mission;
use super::status::{Status, usage_error};

/// The JSON of `kestrel dmoc --json`.
#[derive(serde::Serialize)]
struct DmocReport {
    transcription: &'static str,
    qp_solver: &'static str,
    /// Obstacles kept out by a corridor around a BiTRRT path instead of sphere constraints.
    corridor: bool,
    /// Solved by continuation in the spheres' size (1 %, then full).
    continuation: bool,
    /// Final time T, s (optimized with `free_final_time`).
    duration_s: f64,
    /// With `free_final_time`: every J*(T) evaluated by the search.
    final_time_search: Vec<kestrel::dmoc::free_time::Evaluation>,
    objective_kind: &'static str,
    variables: usize,
    equalities: usize,
    inequalities: usize,
    bounds: usize,
    iterations: usize,
    qp_solves: u32,
    solve_time_s: f64,
    objective: f64,
    constraint_violation: f64,
    kkt_residual: f64,
    status: SqpStatus,
    /// The result flown in the simulator with the geometric controller.
    flown: FlownCheck,
    convergence: Vec<SqpIteration>,
}

/// The problem of `mission` through a corridor: a BiTRRT path from its first agent's start to the
/// centre of region `to`, then DMOC with the nodes kept in balls of free space around it (every
/// obstacle shape, checked densely; see [`kestrel::dmoc::segment`]).
fn corridor_solve(
    mission: &Mission,
    to: Option<&str>,
    objective: Objective,
    transcription: GroupTranscription,
) -> Result<(kestrel::dmoc::segment::SegmentSolution, f64, FlownCheck), String> {
    use kestrel::dmoc::segment::{self, SegmentOutcome};
    use kestrel::path::bitrrt::{self, BitrrtOutcome, Space};
    use kestrel::trajectory::timing::TimingLimits;
    let base = kestrel::scenario::dmoc_ends(mission, to).map_err(|e| e.to_string())?;
    let agent = mission.agents.first().ok_or("the mission has no agent")?;
    let tree = kestrel::world::octree::Octree::build(&mission.world, agent.safety_radius);
    let space = Space::new(&mission.world, &tree, agent.safety_radius);
    let started = Instant::now();
    let limit = mission.planner.bitrrt.time_limit_s;
    let path = match bitrrt::plan(
        &space,
        base.0,
        base.1,
        &mission.planner.bitrrt,
        mission.planner.seed,
        &|| started.elapsed().as_secs_f64() > limit,
    ) {
        BitrrtOutcome::Found(p) => p.smoothed,
        BitrrtOutcome::NoPath { iterations, reason } => {
            return Err(format!(
                "no BiTRRT path within {iterations} iterations: {reason}"
            ));
        }
        BitrrtOutcome::InvalidEndpoint { which } => {
            return Err(format!("the {which} is not in free space"));
        }
    };
    let d = &mission.planner.dmoc;
    let settings = d.segment_settings(objective, transcription, d.kkt_tolerance);
    let limits = TimingLimits {
        max_speed: d.cruise_speed,
        ..TimingLimits::default()
    };
    let solve_started = Instant::now();
    match segment::plan(
        &path,
        &agent.vehicle,
        &limits,
        &|p| space.free_radius(p),
        &settings,
    ) {
        SegmentOutcome::Solved(s) => {
            let seconds = solve_started.elapsed().as_secs_f64();
            // Flown against the world's obstacles (the clearance of the centre to their surfaces).
            let flown = s.problem.fly_with(&s.sqp.trajectory, &|p| {
                space.clearance(p) + agent.safety_radius
            });
            Ok((*s, seconds, flown))
        }
        SegmentOutcome::Failed { reason, .. } => Err(reason),
    }
}

/// The QP solver of the SQP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum QpKind {
    /// On the group, stage-wise QPs by the Riccati interior point, exact Hessian.
    Riccati,
    /// The 9-entry form, sparse QPs by Clarabel with convexified Hessian blocks.
    Clarabel,
}

/// Optimize one trajectory with DMOC (thesis ch. 3): the mission's first agent, rest to rest from
/// its start to a region's centre past the mission's obstacles.
///
/// One DMOC solve (thesis ch. 3): the mission's first agent rest to rest from its start to a
/// region's centre (default the first region) past the mission's obstacles (spheres as |p − c|² ≥
/// r² rows; boxes and vertical cylinders through their exact signed distance, sd(p) ≥ safety
/// radius, which is C¹ outside the shape; its curvature, which jumps between face, edge and corner
/// regions, is left out of the Hessian), in the `so3xr3` transcription or the thesis's SE(3) one
/// (eqs 3.30–3.31, Ξ_cay of eq 3.34, or its linearization 3.36 with `linearized_xi = true` in
/// `[planner.dmoc]`; on the group only); with `--corridor`, any obstacle shapes: a BiTRRT path is
/// planned first and the nodes are kept in balls of free space around it (as the executive does),
/// the result checked densely.
///
/// Default `--qp riccati`: by continuation in the spheres' size (solved first with every radius at
/// 1 %, then at full size from that solution; `--direct` solves at full size straight from the
/// guess), with the attitude kept on the group (R ← R cay(δ), the rotation equations as
/// cay⁻¹(RₖᵀRₖ₊₁) = hωₖ₊₁) and the exact Hessian of the Lagrangian with IPOPT-style inertia
/// correction. `--method interior-point` (the default; `method` in `[planner.dmoc]`): IPOPT's
/// algorithm on the program itself — slacks on the rotor bounds and obstacle rows, a monotone
/// barrier, the filter line search of Wächter & Biegler — whose every Newton step is one Riccati
/// factorization of the stage-wise KKT system (marked `ipm` in the convergence).
///
/// A run that stalls (steps cut below 1 % five times in a row, where IPOPT would restore
/// feasibility) is solved again by the SQP, and a guess that already satisfies every constraint (a
/// previous solution) goes to the SQP directly. `--method sqp`: the SQP alone, every iteration a
/// stage-wise QP solved to 1e-9 by a Riccati interior point, ℓ1 merit line search with second-order
/// correction; a QP the obstacle and corridor rows make infeasible is solved again with those rows
/// elastic (ℓ1-penalized), and a problem whose violation stops falling in elastic mode ends with
/// status `infeasible`.
///
/// `--qp clarabel` (spheres only): the 9-entry form with sparse Clarabel QPs (Hessian blocks plus a
/// step-local augmented-Lagrangian term of weight `--augmentation`, convexified by clipping) —
/// converges linearly, kept as the reference implementation. Prints the convergence per iteration;
/// `--json` gives `transcription`, `qp_solver`, `objective_kind`, `variables`, `equalities`,
/// `inequalities`, `bounds`, `iterations`, `solve_time_s`, `objective`, `constraint_violation` (of
/// the 9-entry equalities), `kkt_residual`, `status`, the flight check and the convergence; `-o`
/// records the trajectory, poses and rotor speeds on `sim_time` and the convergence on
/// `sqp_iteration`.
///
/// With `free_final_time = true` the final time is optimized too (thesis eq 3.24): a golden-section
/// search over T ∈ [T/2, 2T] of the optimal objective, each solve warm-started from the last (on
/// the chapter-3 problem, `missions/dmoc_two_obstacles.toml` with `free_final_time = true` added to
/// its `[planner.dmoc]`: T* = 3.401 s, energy 72.158, 22 solves, 0.5 s); the JSON then has
/// `duration_s` and every evaluation in `final_time_search`. Exit status 1 when the tolerance is
/// not reached.
#[derive(clap::Args)]
pub struct Args {
    /// Mission file (TOML).
    mission: PathBuf,
    /// The region to reach (default: the first).
    #[arg(long)]
    to: Option<String>,
    /// The transcription (default: the mission's `[planner.dmoc]`).
    #[arg(long, value_enum)]
    transcription: Option<Transcription>,
    /// The objective (default: the mission's).
    #[arg(long, value_enum)]
    objective: Option<Objective>,
    /// Machine-readable output.
    #[arg(long)]
    json: bool,
    /// Also record the trajectory, the vehicle's pose, rotor speeds and the convergence.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// QP solver of the SQP: `riccati` (attitude on the group, stage-wise QPs solved by a Riccati
    /// interior point, exact Hessian) or `clarabel` (the 9-entry form, sparse QPs solved by
    /// Clarabel with convexified Hessian blocks).
    #[arg(long, value_enum, default_value_t = QpKind::Riccati)]
    qp: QpKind,
    /// Keep the trajectory in balls of free space around a BiTRRT path instead of imposing the
    /// obstacles (spheres only) as constraints: every obstacle shape, as the executive does.
    #[arg(long)]
    corridor: bool,
    /// Solve at the spheres' full size straight from the initial guess. By default (with
    /// `--qp riccati`) the spheres are first shrunk to 1 % of their radius and the solution
    /// continued to full size, which finds better optima.
    #[arg(long)]
    direct: bool,
    /// How the on-group program is solved (default: the mission's `[planner.dmoc] method`):
    /// `interior-point`, one Riccati factorization per iteration with the SQP as fallback, or `sqp`.
    #[arg(long, value_enum)]
    method: Option<GroupMethod>,
    /// With `--qp clarabel`: weight ρ of the step-local augmented-Lagrangian term added to each
    /// Hessian block before it is convexified (0: the exact blocks).
    #[arg(long, default_value_t = 10.0)]
    augmentation: f64,
}

pub fn run(args: Args) -> Status {
    if !(args.augmentation >= 0.0 && args.augmentation.is_finite()) {
        return usage_error("--augmentation must be a finite number ≥ 0");
    }
    let qp = match args.qp {
        QpKind::Riccati => QpChoice::Riccati,
        QpKind::Clarabel => QpChoice::Clarabel {
            augmentation: args.augmentation,
        },
    };
    let mut mission = match load_mission(&args.mission) {
        Ok(m) => m,
        Err(status) => return status,
    };
    if let Some(method) = args.method {
        mission.planner.dmoc.method = method;
    }
    solve(
        qp,
        args.corridor,
        args.direct,
        &mission,
        args.to.as_deref(),
        args.transcription,
        args.objective,
        args.json,
        args.output.as_deref(),
    )
}

/// Which SQP solves the problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum QpChoice {
    /// On the group, stage-wise QPs by the Riccati interior point.
    Riccati,
    /// The 9-entry form, sparse QPs by Clarabel, with the step-local augmentation weight ρ.
    Clarabel { augmentation: f64 },
}

/// What either solver returns, for the report and the recording.
struct Outcome {
    status: SqpStatus,
    trajectory: DiscreteTrajectory,
    objective: f64,
    constraint_violation: f64,
    kkt_residual: f64,
    iterations: Vec<SqpIteration>,
    qp_solves: u32,
}

impl From<on_group::GroupSqpResult> for Outcome {
    fn from(r: on_group::GroupSqpResult) -> Self {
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

#[allow(clippy::too_many_arguments)]
fn solve(
    qp: QpChoice,
    corridor: bool,
    direct: bool,
    mission: &Mission,
    to: Option<&str>,
    transcription: Option<Transcription>,
    objective: Option<Objective>,
    json: bool,
    output: Option<&Path>,
) -> Status {
    let settings = &mission.planner.dmoc;
    let transcription = transcription.unwrap_or(settings.transcription);
    let objective = objective.unwrap_or(settings.objective);
    let form = settings.group_transcription(transcription);
    if form != GroupTranscription::So3xr3 && qp != QpChoice::Riccati {
        eprintln!(
            "error: the `thesis` transcription is solved on the group only: use --qp riccati"
        );
        return Status::USAGE;
    }
    if corridor && qp != QpChoice::Riccati {
        eprintln!("error: --corridor needs --qp riccati");
        return Status::USAGE;
    }
    // Continuation in the obstacles' size: the default for a plain on-group solve.
    let continuation = !direct && !corridor && !settings.free_final_time && qp == QpChoice::Riccati;
    if settings.free_final_time && (corridor || qp != QpChoice::Riccati) {
        eprintln!(
            "error: free_final_time (in [planner.dmoc]) needs --qp riccati and no --corridor"
        );
        return Status::USAGE;
    }
    let solved = if corridor {
        match corridor_solve(mission, to, objective, form) {
            Ok(solved) => Some(solved),
            Err(e) => {
                eprintln!("error: DMOC through the corridor failed: {e}");
                return Status::FAILURE;
            }
        }
    } else {
        None
    };
    let mut problem = match &solved {
        Some((s, _, _)) => s.problem.clone(),
        None => match kestrel::scenario::dmoc_problem(mission, to) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("error: {e}");
                return Status::USAGE;
            }
        },
    };
    if matches!(qp, QpChoice::Clarabel { .. }) && !problem.shaped.is_empty() && solved.is_none() {
        eprintln!(
            "error: --qp clarabel solves the 9-entry form, whose obstacle rows are spheres; this \
             mission has boxes or cylinders: use the default --qp riccati (their signed distance), \
             or --corridor"
        );
        return Status::USAGE;
    }
    let started = Instant::now();
    let mut duration_s = problem.duration;
    let mut evaluations = Vec::new();
    let result = match (&solved, qp) {
        (Some((s, _, _)), _) => s.sqp.clone().into(),
        (None, QpChoice::Riccati) => {
            let sqp = settings.sqp_settings(form, settings.kkt_tolerance);
            let r = if settings.free_final_time {
                let free = free_time::solve(
                    &problem,
                    objective,
                    &problem.initial_guess(),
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
                    &problem.initial_guess(),
                    &sqp,
                    &on_group::CONTINUATION_SCALES,
                )
            } else {
                on_group::solve(&problem, objective, &problem.initial_guess(), &sqp)
            };
            r.into()
        }
        (None, QpChoice::Clarabel { augmentation }) => {
            let lay = VariableLayout {
                phases: problem.phases,
            };
            let nlp = So3xr3Nlp {
                problem: &problem,
                objective,
                augmentation,
            };
            let x0 = lay.flatten(&problem.initial_guess());
            let r = sqp::solve(
                &nlp,
                &x0,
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
    // The flight check and the recording use the final time solved for.
    let nominal_duration = problem.duration;
    problem.duration = duration_s;
    let solve_time_s = solved
        .as_ref()
        .map_or_else(|| started.elapsed().as_secs_f64(), |(_, t, _)| *t);
    let d = problem.dimensions();
    let report = DmocReport {
        transcription: form.name(),
        qp_solver: match qp {
            QpChoice::Riccati => "riccati",
            QpChoice::Clarabel { .. } => "clarabel",
        },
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
        corridor,
        continuation,
        duration_s,
        final_time_search: evaluations,
        flown: match &solved {
            Some((_, _, flown)) => *flown,
            None => problem.fly(&result.trajectory),
        },
        convergence: result.iterations.clone(),
    };
    if let Some(path) = output
        && let Err(e) = record(
            mission,
            &problem,
            &result.trajectory,
            &result.iterations,
            path,
        )
    {
        eprintln!("error: cannot write {}: {e}", path.display());
        return Status::USAGE;
    }
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        );
    } else {
        for (i, it) in result.iterations.iter().enumerate() {
            println!(
                "{i:>3} f {:>14.8} viol {:>9.2e} kkt {:>9.2e} step {:>6.4} qp {:>3} δ {:>7.1e}{}{}{}",
                it.objective,
                it.constraint_violation,
                it.kkt_residual,
                it.step,
                it.qp_iterations,
                it.regularization,
                if it.second_order_correction {
                    " soc"
                } else {
                    ""
                },
                if it.elastic { " elastic" } else { "" },
                if it.interior_point { " ipm" } else { "" }
            );
        }
        println!(
            "{:?} after {} iterations ({} QPs) in {:.3} s: objective {:.9}, violation {:.2e}, KKT {:.2e}",
            report.status,
            report.iterations,
            report.qp_solves,
            report.solve_time_s,
            report.objective,
            report.constraint_violation,
            report.kkt_residual
        );
        println!(
            "flown with the geometric controller: tracking error ≤ {:.3} m, {:.3} m from the goal at the end, clearance {:.3} m",
            report.flown.max_tracking_error_m,
            report.flown.final_error_m,
            report.flown.min_clearance_m
        );
        if !report.final_time_search.is_empty() {
            println!(
                "free final time: T* = {:.4} s after {} solves (nominal {:.4} s)",
                report.duration_s,
                report.final_time_search.len(),
                nominal_duration
            );
        }
    }
    if result.status == SqpStatus::Solved {
        Status::SUCCESS
    } else {
        Status::FAILURE
    }
}

/// Records the solve: the world, the optimized path, the vehicle's pose and rotor speeds at every node
/// on `sim_time`, and the solver's convergence on the `sqp_iteration` sequence.
fn record(
    mission: &Mission,
    problem: &So3xr3Problem,
    x: &kestrel::dmoc::so3xr3::DiscreteTrajectory,
    iterations: &[SqpIteration],
    path: &Path,
) -> Result<(), kestrel::record::RecordError> {
    use kestrel::record::blueprint::{Blueprint, Layout as View, ViewKind};
    use kestrel::record::{RrdWriter, scene};
    use rerun::{LineStrips3D, Scalars, SeriesLines, TimeCell, Transform3D};
    let mut rec = RrdWriter::create(path, &format!("dmoc-{}", mission.name), "dmoc")?;
    rec.set_recording_name(&format!("{} — DMOC", mission.name))?;
    rec.send_blueprint(&Blueprint::new(View::horizontal(
        "kestrel",
        vec![
            scene::world_view(&[]),
            View::vertical(
                "Series",
                vec![
                    View::view(
                        ViewKind::TimeSeries,
                        "Rotor speeds (rpm)",
                        &format!(
                            "/agents/{}/rotors",
                            mission.agents.first().map_or("agent", |a| a.name.as_str())
                        ),
                    ),
                    View::view(ViewKind::TimeSeries, "Convergence", "/dmoc/convergence"),
                ],
                None,
            ),
        ],
        Some(vec![3.0, 2.0]),
    )))?;
    scene::log_world(&mut rec, mission)?;
    // The convergence first: the viewer then opens on `sim_time`, the timeline logged last.
    for (name, label) in [
        ("objective", "objective"),
        ("violation", "log10 constraint violation"),
        ("kkt", "log10 KKT residual"),
    ] {
        rec.log_static(
            format!("dmoc/convergence/{name}"),
            &SeriesLines::new().with_names([label]),
        )?;
    }
    for (i, it) in iterations.iter().enumerate() {
        let at = [("sqp_iteration", TimeCell::from_sequence(i as i64))];
        rec.log_at(
            "dmoc/convergence/objective",
            &at,
            &Scalars::single(it.objective),
        )?;
        rec.log_at(
            "dmoc/convergence/violation",
            &at,
            &Scalars::single(it.constraint_violation.max(1e-16).log10()),
        )?;
        rec.log_at(
            "dmoc/convergence/kkt",
            &at,
            &Scalars::single(it.kkt_residual.max(1e-16).log10()),
        )?;
    }
    let f32x3 = |v: &nalgebra::Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
    let agent = mission.agents.first().map_or("agent", |a| a.name.as_str());
    if let Some(a) = mission.agents.first() {
        scene::log_quadrotor_marker(
            &mut rec,
            &format!("agents/{agent}/body"),
            a.vehicle.arm_length as f32,
            scene::rgba(scene::AGENT_COLORS[0]),
        )?;
    }
    rec.log_static(
        format!("agents/{agent}/dmoc/trajectory"),
        &LineStrips3D::new([x.position.iter().map(f32x3).collect::<Vec<_>>()])
            .with_radii([0.03])
            .with_colors([scene::rgba([40, 220, 120, 255])]),
    )?;
    let h = problem.step();
    for (k, (r, p)) in x.rotation.iter().zip(&x.position).enumerate() {
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(
            &nalgebra::Rotation3::from_matrix_unchecked(*r),
        );
        rec.log_sim(
            format!("agents/{agent}/body"),
            k as f64 * h,
            &Transform3D::from_translation_rotation(
                f32x3(p),
                rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
            ),
        )?;
    }
    for i in 0..4 {
        rec.log_static(
            format!("agents/{agent}/rotors/{}", i + 1),
            &SeriesLines::new().with_names([format!("rotor {} (rpm)", i + 1)]),
        )?;
        for (k, u) in x.controls.iter().enumerate() {
            rec.log_sim(
                format!("agents/{agent}/rotors/{}", i + 1),
                k as f64 * h,
                &Scalars::single((u[i] * kestrel::dmoc::so3xr3::CONTROL_SCALE).sqrt()),
            )?;
        }
    }
    rec.finish()?;
    Ok(())
}
