//! `kestrel dmoc`: one DMOC solve of a mission's first agent from its start to a region (thesis ch. 3).
//! The solve is the library's ([`kestrel::scenario::dmoc`]); this file parses, prints and records.

use std::path::PathBuf;
use std::time::Instant;

use kestrel::dmoc::on_group::GroupMethod;
use kestrel::dmoc::settings::{Objective, Transcription};
use kestrel::optim::sqp::SqpStatus;
use kestrel::record::dmoc::record_dmoc;
use kestrel::scenario::dmoc::{self, DmocRequest, DmocRequestError, DmocSolve, QpChoice};

use super::input::load_mission;
use super::status::{Status, failure, usage_error};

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
    let mission = match load_mission(&args.mission) {
        Ok(m) => m,
        Err(status) => return status,
    };
    let request = DmocRequest {
        to: args.to,
        transcription: args.transcription,
        objective: args.objective,
        method: args.method,
        qp: match args.qp {
            QpKind::Riccati => QpChoice::Riccati,
            QpKind::Clarabel => QpChoice::Clarabel {
                augmentation: args.augmentation,
            },
        },
        corridor: args.corridor,
        direct: args.direct,
    };
    let epoch = Instant::now();
    let solved = match dmoc::solve(&mission, &request, &|| epoch.elapsed().as_secs_f64()) {
        Ok(solved) => solved,
        Err(e @ DmocRequestError::Corridor(_)) => return failure(e),
        Err(e) => return usage_error(e),
    };
    if let Some(path) = &args.output
        && let Err(e) = record_dmoc(
            &mission,
            &solved.problem,
            &solved.trajectory,
            &solved.report.convergence,
            path,
        )
    {
        eprintln!("error: cannot write {}: {e}", path.display());
        return Status::USAGE;
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&solved.report).unwrap_or_default()
        );
    } else {
        print(&solved);
    }
    if solved.report.status == SqpStatus::Solved {
        Status::SUCCESS
    } else {
        Status::FAILURE
    }
}

/// The convergence, one line per iteration, then the outcome and the flight check.
fn print(solved: &DmocSolve) {
    let report = &solved.report;
    for (i, it) in report.convergence.iter().enumerate() {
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
        report.flown.max_tracking_error_m, report.flown.final_error_m, report.flown.min_clearance_m
    );
    if !report.final_time_search.is_empty() {
        println!(
            "free final time: T* = {:.4} s after {} solves (nominal {:.4} s)",
            report.duration_s,
            report.final_time_search.len(),
            solved.nominal_duration_s
        );
    }
}
