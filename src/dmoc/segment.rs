//! One executive segment made dynamically feasible by DMOC. The BiTRRT path is timed by a single
//! minimum-jerk profile along its whole length (rest at both ends only); node k is kept in the ball of
//! free space centred where that timed path is at t_k, and the so3xr3 problem is solved on the group
//! from a differentially flat initial guess (attitude from the thrust direction, equal rotor speeds
//! from the thrust). Between nodes the balls guarantee nothing, so the interpolated result is checked
//! densely against free space.

use nalgebra::{Matrix3, Rotation3, Vector3, Vector4};

use super::on_group::{self, GroupSqpResult, GroupSqpSettings};
use super::so3xr3::{CONTROL_SCALE, CorridorBall, DiscreteTrajectory, So3xr3Problem};
use crate::dmoc::objective::Objective;
use crate::dmoc::ocp_qp::RiccatiError;
use crate::dynamics::quadrotor::{G, QuadrotorParams};
use crate::geometry::lie::cay_inv;
use crate::optim::sqp::{SqpIteration, SqpStatus};
use crate::trajectory::timing::{NodeMotion, TimingLimits, min_jerk_duration, min_jerk_profile};

/// Settings of a segment's DMOC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentSettings {
    /// Node spacing, s. Default 0.1.
    pub step_s: f64,
    /// Fewest and most phases N. Defaults 8 and 100.
    pub min_phases: usize,
    pub max_phases: usize,
    /// Largest corridor ball radius, m. Default 1.
    pub corridor_cap_m: f64,
    /// Free space kept between a ball and the nearest obstacle, m. Default 0.005.
    pub corridor_margin_m: f64,
    /// Spacing of the dense free-space check of the result, s. Default 0.01.
    pub check_step_s: f64,
    pub objective: Objective,
    pub sqp: GroupSqpSettings,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        Self {
            step_s: 0.1,
            min_phases: 8,
            max_phases: 100,
            corridor_cap_m: 1.0,
            corridor_margin_m: 0.005,
            check_step_s: 0.01,
            objective: Objective::Energy,
            sqp: GroupSqpSettings::default(),
        }
    }
}

/// A solved segment.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentSolution {
    pub motion: NodeMotion,
    /// The problem solved (its corridor included).
    pub problem: So3xr3Problem,
    /// The solve: every state and control, objective, violation, KKT residual, iterations.
    pub sqp: GroupSqpResult,
    /// Smallest free radius along the flown motion, m.
    pub min_free_radius_m: f64,
}

/// What DMOC made of a segment.
#[derive(Debug, Clone, PartialEq)]
pub enum SegmentOutcome {
    Solved(Box<SegmentSolution>),
    /// No dynamically feasible trajectory in the corridor: why, and the SQP's iterations.
    Failed {
        failure: SegmentFailure,
        iterations: Vec<SqpIteration>,
    },
}

/// Why DMOC found no dynamically feasible trajectory for a segment.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentFailure {
    #[error("empty path")]
    EmptyPath,
    #[error("the segment has no length")]
    NoLength,
    /// A node's ball of free space would be smaller than 1 mm.
    #[error(
        "the corridor is too narrow at ({:.2}, {:.2}, {:.2}): {free_m:.3} m of free space",
        at.x, at.y, at.z
    )]
    TooNarrow { at: Vector3<f64>, free_m: f64 },
    /// The solver ended without reaching its tolerance.
    #[error(
        "DMOC stopped ({status:?}{}) after {iterations} iterations: violation {violation:.1e}, \
         KKT residual {kkt_residual:.1e}",
        qp_error.map_or_else(String::new, |e| format!(": {e}"))
    )]
    Stopped {
        status: SqpStatus,
        qp_error: Option<RiccatiError>,
        iterations: usize,
        violation: f64,
        kkt_residual: f64,
    },
    /// Between the nodes, the interpolated motion leaves free space.
    #[error("the optimized motion leaves free space at t = {t:.2} s ({free_m:.3} m)")]
    LeavesFreeSpace { t: f64, free_m: f64 },
}

/// A polyline by arc length.
struct ArcLength<'a> {
    path: &'a [Vector3<f64>],
    cumulative: Vec<f64>,
}

impl<'a> ArcLength<'a> {
    fn new(path: &'a [Vector3<f64>]) -> Self {
        let mut cumulative = vec![0.0];
        for w in path.windows(2) {
            let last = cumulative.last().copied().unwrap_or(0.0);
            cumulative.push(last + (w[1] - w[0]).norm());
        }
        Self { path, cumulative }
    }

    fn length(&self) -> f64 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    fn at(&self, s: f64) -> Vector3<f64> {
        let i = self
            .cumulative
            .partition_point(|&c| c <= s)
            .clamp(1, self.path.len().max(2) - 1);
        let (a, b) = (self.cumulative[i - 1], self.cumulative[i]);
        let w = if b > a {
            ((s - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.path[i - 1] * (1.0 - w) + self.path[i] * w
    }
}

/// The flat initial guess through `positions` (rest at both ends): velocities by differences, the
/// attitude turning e3 to the needed thrust direction with zero yaw, equal rotor speeds.
fn flat_guess(
    vehicle: &QuadrotorParams,
    h: f64,
    positions: Vec<Vector3<f64>>,
) -> DiscreteTrajectory {
    let n = positions.len() - 1;
    let m = vehicle.mass;
    let mut velocity = vec![Vector3::zeros(); n + 1];
    for k in 1..=n {
        velocity[k] = (positions[k] - positions[k - 1]) / h;
    }
    let mut rotation = vec![Matrix3::identity(); n + 1];
    let mut controls = Vec::with_capacity(n);
    let per_rotor = 4.0 * vehicle.thrust_coefficient * CONTROL_SCALE;
    for k in 0..n {
        let f = ((velocity[k + 1] - velocity[k]) / h + Vector3::z() * G) * m;
        if k > 0 {
            rotation[k] = Rotation3::rotation_between(&Vector3::z(), &f)
                .map_or_else(Matrix3::identity, |r| r.into_inner());
        }
        controls.push(Vector4::repeat(f.norm() / per_rotor));
    }
    let mut angular_velocity = vec![Vector3::zeros(); n + 1];
    for k in 1..=n {
        angular_velocity[k] = cay_inv(&(rotation[k - 1].transpose() * rotation[k])) / h;
    }
    DiscreteTrajectory {
        rotation,
        position: positions,
        angular_velocity,
        velocity,
        controls,
    }
}

/// The nodes DMOC starts from and centres its corridor balls on: `path` timed as one minimum-jerk
/// profile over its whole arc length, nodes about `step_s` apart. A DMOC solution stays within the
/// corridor around them, so the navigator screens a segment against the others with this motion
/// before it pays for the solve. `None` for a path without length.
pub fn centre_motion(
    path: &[Vector3<f64>],
    limits: &TimingLimits,
    settings: &SegmentSettings,
) -> Option<NodeMotion> {
    centre_nodes(path, limits, settings).map(|(_, h, nodes)| NodeMotion::new(h, nodes))
}

/// [`centre_motion`]'s duration, node spacing and nodes.
fn centre_nodes(
    path: &[Vector3<f64>],
    limits: &TimingLimits,
    settings: &SegmentSettings,
) -> Option<(f64, f64, Vec<Vector3<f64>>)> {
    let arc = ArcLength::new(path);
    let length = arc.length();
    if path.len() < 2 || length < 1e-6 {
        return None;
    }
    let duration = min_jerk_duration(length, limits);
    let phases = ((duration / settings.step_s).ceil() as usize).clamp(
        settings.min_phases,
        settings.max_phases.max(settings.min_phases),
    );
    let h = duration / phases as f64;
    let nodes = (0..=phases)
        .map(|k| arc.at(length * min_jerk_profile(k as f64 * h / duration).0))
        .collect();
    Some((duration, h, nodes))
}

/// DMOC for the segment along `path` (its ends are the rest states), with `free_radius` the radius of
/// free space around a point for the vehicle's centre (negative outside it).
pub fn plan(
    path: &[Vector3<f64>],
    vehicle: &QuadrotorParams,
    limits: &TimingLimits,
    free_radius: &dyn Fn(&Vector3<f64>) -> f64,
    settings: &SegmentSettings,
) -> SegmentOutcome {
    let failed = |failure| SegmentOutcome::Failed {
        failure,
        iterations: Vec::new(),
    };
    let (Some(&start), Some(&goal)) = (path.first(), path.last()) else {
        return failed(SegmentFailure::EmptyPath);
    };
    let Some((duration, h, nodes)) = centre_nodes(path, limits, settings) else {
        return failed(SegmentFailure::NoLength);
    };
    let phases = nodes.len() - 1;
    let mut corridor = Vec::with_capacity(phases);
    for (k, center) in nodes.iter().enumerate().take(phases).skip(1) {
        let radius = free_radius(center).min(settings.corridor_cap_m) - settings.corridor_margin_m;
        if radius < 1e-3 {
            return failed(SegmentFailure::TooNarrow {
                at: *center,
                free_m: radius + settings.corridor_margin_m,
            });
        }
        corridor.push(CorridorBall {
            node: k,
            center: *center,
            radius,
        });
    }
    let problem = So3xr3Problem {
        vehicle: vehicle.clone(),
        phases,
        duration,
        start,
        goal,
        obstacles: Vec::new(),
        corridor,
        shaped: Vec::new(),
    };
    let guess = flat_guess(vehicle, h, nodes);
    let result = on_group::solve(&problem, settings.objective, &guess, &settings.sqp);
    if result.status != SqpStatus::Solved {
        return SegmentOutcome::Failed {
            failure: SegmentFailure::Stopped {
                status: result.status,
                qp_error: result.qp_error,
                iterations: result.iterations.len(),
                violation: result.constraint_violation,
                kkt_residual: result.kkt_residual,
            },
            iterations: result.iterations,
        };
    }
    let motion = NodeMotion::new(h, result.trajectory.position.clone());
    let samples = (motion.duration() / settings.check_step_s).ceil() as usize;
    let mut min_free = f64::INFINITY;
    for i in 0..=samples {
        let t = (i as f64 * settings.check_step_s).min(motion.duration());
        let p = motion.at(t).position;
        let r = free_radius(&p);
        min_free = min_free.min(r);
        if r < 0.0 {
            return SegmentOutcome::Failed {
                failure: SegmentFailure::LeavesFreeSpace { t, free_m: r },
                iterations: result.iterations,
            };
        }
    }
    SegmentOutcome::Solved(Box::new(SegmentSolution {
        motion,
        problem,
        sqp: result,
        min_free_radius_m: min_free,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Free space: everything outside a sphere of radius 1 at (2, 0.4, 1), inside [−1, 5]³.
    fn free(p: &Vector3<f64>) -> f64 {
        let sphere = (p - Vector3::new(2.0, 0.4, 1.0)).norm() - 1.0;
        let faces = (p - Vector3::repeat(-1.0))
            .min()
            .min((Vector3::repeat(5.0) - p).min());
        sphere.min(faces)
    }

    #[test]
    fn a_bent_path_around_an_obstacle_becomes_a_feasible_trajectory_in_free_space() {
        let path = vec![
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(2.0, -0.9, 1.0),
            Vector3::new(4.0, 0.0, 1.5),
        ];
        let vehicle = QuadrotorParams::hummingbird();
        let limits = TimingLimits::default();
        let outcome = plan(&path, &vehicle, &limits, &free, &SegmentSettings::default());
        let SegmentOutcome::Solved(s) = outcome else {
            panic!("not solved: {outcome:?}");
        };
        assert!(
            s.sqp.constraint_violation < 1e-6,
            "{}",
            s.sqp.constraint_violation
        );
        assert!(s.min_free_radius_m > 0.0);
        assert!((s.motion.at(0.0).position - path[0]).norm() < 1e-6);
        let end = s.motion.at(s.motion.duration()).position;
        assert!((end - path[2]).norm() < 1e-6);
        let (lo, hi) = vehicle.squared_speed_limits();
        for u in &s.sqp.trajectory.controls {
            for i in 0..4 {
                assert!(
                    u[i] * CONTROL_SCALE >= lo * (1.0 - 1e-9)
                        && u[i] * CONTROL_SCALE <= hi * (1.0 + 1e-9)
                );
            }
        }
        // Re-simulating the optimized controls through the discrete dynamics reproduces the nodes.
        let n = s.sqp.trajectory.controls.len();
        let problem = So3xr3Problem {
            vehicle: vehicle.clone(),
            phases: n,
            duration: s.motion.duration(),
            start: path[0],
            goal: path[2],
            obstacles: Vec::new(),
            corridor: Vec::new(),
            shaped: Vec::new(),
        };
        let rest = flat_guess(&vehicle, problem.step(), vec![path[0]; n + 1]);
        let flown = problem.resimulate(&rest, &s.sqp.trajectory.controls);
        let worst = (0..=n)
            .map(|k| (flown.position[k] - s.motion.positions[k]).norm())
            .fold(0.0f64, f64::max);
        // Open-loop re-simulation amplifies the 1e-9 residuals by ~1e3 over 90 steps: 20 µm is tight.
        assert!(
            worst < 2e-5,
            "re-simulated nodes differ by {worst} m (violation {})",
            s.sqp.constraint_violation
        );
    }

    #[test]
    fn the_thesis_transcription_flies_the_same_segment() {
        use crate::dmoc::on_group::GroupTranscription;
        let path = vec![
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(2.0, -0.9, 1.0),
            Vector3::new(4.0, 0.0, 1.5),
        ];
        let mut settings = SegmentSettings::default();
        settings.sqp.transcription = GroupTranscription::Thesis { linearized: false };
        let outcome = plan(
            &path,
            &QuadrotorParams::hummingbird(),
            &TimingLimits::default(),
            &free,
            &settings,
        );
        let SegmentOutcome::Solved(s) = outcome else {
            panic!("not solved: {outcome:?}");
        };
        assert!(s.sqp.constraint_violation < 1e-6 && s.min_free_radius_m > 0.0);
        assert!((s.motion.at(s.motion.duration()).position - path[2]).norm() < 1e-6);
    }

    #[test]
    fn a_corridor_through_an_obstacle_is_refused() {
        let path = vec![Vector3::new(0.0, 0.4, 1.0), Vector3::new(4.0, 0.4, 1.0)];
        let outcome = plan(
            &path,
            &QuadrotorParams::hummingbird(),
            &TimingLimits::default(),
            &free,
            &SegmentSettings::default(),
        );
        assert!(
            matches!(
                &outcome,
                SegmentOutcome::Failed {
                    failure: SegmentFailure::TooNarrow { .. },
                    ..
                }
            ),
            "{outcome:?}"
        );
    }
}
