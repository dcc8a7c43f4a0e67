//! `kestrel bench dmoc --random N`: DMOC on problems no one tuned for (#20). Seeded rest-to-rest
//! Hummingbird flights, N = 100, from the origin to a goal 3–10 m away in any direction, past one
//! to four spheres near the straight line (some centred on it), in a duration from the distance
//! (T = 1.4 √d s, which gives the chapter-3 problem's 5.8 s for its 16.2 m), solved from the
//! straight-line guess by continuation as `kestrel dmoc` does. The problems are printed with the
//! results so that another solver (IPOPT, through a script) can be run on the same ones.

use std::time::Instant;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::dmoc::on_group::{self, GroupSqpSettings};
use crate::dmoc::settings::Objective;
use crate::dmoc::so3xr3::{So3xr3Problem, SphereObstacle};
use crate::optim::sqp::SqpStatus;

/// Room kept between the start or the goal and every sphere, m.
const END_CLEARANCE_M: f64 = 0.3;

/// The random problem of `seed`.
pub fn random_problem(seed: u64) -> So3xr3Problem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    loop {
        // A direction uniform on the sphere, a distance, and spheres along the line.
        let z: f64 = rng.random_range(-1.0..1.0);
        let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let direction = Vector3::new(
            (1.0 - z * z).sqrt() * phi.cos(),
            (1.0 - z * z).sqrt() * phi.sin(),
            z,
        );
        let distance = rng.random_range(3.0..10.0);
        let goal = direction * distance;
        // Two unit vectors across the line.
        let across = direction
            .cross(&Vector3::z())
            .try_normalize(1e-6)
            .unwrap_or_else(Vector3::x);
        let other = direction.cross(&across);
        let spheres: Vec<SphereObstacle> = (0..rng.random_range(1..=4))
            .map(|_| {
                let radius = rng.random_range(0.4..1.5);
                let along = rng.random_range(0.25..0.75) * distance;
                // A quarter of them exactly on the line (their rows vanish at the guess).
                let off = if rng.random_range(0.0..1.0) < 0.25 {
                    0.0
                } else {
                    rng.random_range(0.0..0.8) * radius
                };
                let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                SphereObstacle {
                    center: direction * along + (across * angle.cos() + other * angle.sin()) * off,
                    radius,
                }
            })
            .collect();
        let clear = |p: &Vector3<f64>| {
            spheres
                .iter()
                .all(|s| (p - s.center).norm() >= s.radius + END_CLEARANCE_M)
        };
        if !clear(&Vector3::zeros()) || !clear(&goal) {
            continue;
        }
        return So3xr3Problem {
            duration: (1.4 * distance.sqrt() * 10.0).round() / 10.0,
            start: Vector3::zeros(),
            goal,
            obstacles: spheres,
            ..So3xr3Problem::chapter3()
        };
    }
}

/// A sphere of a problem, as printed.
#[derive(Debug, Clone, Serialize)]
pub struct SphereRow {
    pub center: [f64; 3],
    pub radius: f64,
}

/// One random problem and how it was solved.
#[derive(Debug, Clone, Serialize)]
pub struct RandomDmocRow {
    pub seed: u64,
    pub goal: [f64; 3],
    pub duration_s: f64,
    pub spheres: Vec<SphereRow>,
    pub status: SqpStatus,
    pub iterations: usize,
    pub qp_iterations: u32,
    pub objective: f64,
    pub constraint_violation: f64,
    pub kkt_residual: f64,
    pub solve_s: f64,
    /// Why the last QP failed, when it did.
    pub qp_error: Option<String>,
}

/// The benchmark: every problem and the summary.
#[derive(Debug, Clone, Serialize)]
pub struct RandomDmocBench {
    pub problems: usize,
    pub solved: usize,
    pub median_s: f64,
    pub p95_s: f64,
    pub max_s: f64,
    pub median_iterations: usize,
    pub rows: Vec<RandomDmocRow>,
}

/// Solves the problems of seeds `first_seed…first_seed + n − 1`.
pub fn run(n: usize, first_seed: u64) -> RandomDmocBench {
    let settings = GroupSqpSettings::default();
    let rows: Vec<RandomDmocRow> = (first_seed..first_seed + n as u64)
        .map(|seed| {
            let problem = random_problem(seed);
            let guess = problem.initial_guess();
            let started = Instant::now();
            let r = on_group::solve_by_continuation(
                &problem,
                Objective::Energy,
                &guess,
                &settings,
                &on_group::CONTINUATION_SCALES,
            );
            let solve_s = started.elapsed().as_secs_f64();
            RandomDmocRow {
                seed,
                goal: problem.goal.into(),
                duration_s: problem.duration,
                spheres: problem
                    .obstacles
                    .iter()
                    .map(|s| SphereRow {
                        center: s.center.into(),
                        radius: s.radius,
                    })
                    .collect(),
                status: r.status,
                iterations: r.iterations.len(),
                qp_iterations: r.qp_iterations,
                objective: r.objective,
                constraint_violation: r.constraint_violation,
                kkt_residual: r.kkt_residual,
                solve_s,
                qp_error: r.qp_error.map(|e| e.to_string()),
            }
        })
        .collect();
    let mut times: Vec<f64> = rows.iter().map(|r| r.solve_s).collect();
    times.sort_by(f64::total_cmp);
    let mut iterations: Vec<usize> = rows.iter().map(|r| r.iterations).collect();
    iterations.sort_unstable();
    let at = |q: f64| {
        if times.is_empty() {
            f64::NAN
        } else {
            super::dmoc::quantile(&times, q)
        }
    };
    RandomDmocBench {
        problems: rows.len(),
        solved: rows
            .iter()
            .filter(|r| r.status == SqpStatus::Solved)
            .count(),
        median_s: at(0.5),
        p95_s: at(0.95),
        max_s: at(1.0),
        median_iterations: iterations.get(iterations.len() / 2).copied().unwrap_or(0),
        rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_problems_are_reproducible_with_clear_ends() {
        for seed in 0..50 {
            let p = random_problem(seed);
            assert_eq!(p.goal, random_problem(seed).goal);
            let d = p.goal.norm();
            assert!((3.0..10.0).contains(&d));
            assert!((1..=4).contains(&p.obstacles.len()));
            for s in &p.obstacles {
                assert!((p.goal - s.center).norm() >= s.radius + END_CLEARANCE_M);
                assert!(s.center.norm() >= s.radius + END_CLEARANCE_M);
            }
        }
    }
}
