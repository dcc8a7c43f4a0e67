//! DMOC solved with the attitude kept on the group: each SQP step moves R_k ← R_k cay(δ_k) with
//! δ_k ∈ R³ as the QP variable, and the rotation equation is written on the group as the three
//! equations cay⁻¹(R_kᵀR_{k+1}) − h ω = 0. Same optimum as the 9-entry form (cay is a bijection onto
//! rotations by less than π), 6 fewer variables and equations per node, and QPs with a stage-wise
//! structure — x_k = (δ_k, p_k, ω_k, v_k), u_k — that [`crate::dmoc::ocp_qp`] solves in O(N) per
//! interior-point iteration. Two transcriptions share the machinery: the so3xr3 benchmark form (here)
//! and the thesis's SE(3) form of eqs 3.30–3.31 (the `se3` submodule).
//!
//! The QP Hessian is the exact Hessian of the Lagrangian pulled back through the retraction (Newton's
//! method on the manifold: Absil, Mahony & Sepulchre, "Optimization Algorithms on Matrix Manifolds",
//! 2008, ch. 6), so convergence is quadratic near the solution. It is indefinite in places; the Riccati
//! recursion detects when it is not positive definite on the null space of the dynamics and the step
//! is then regularized by δI, grown until the recursion succeeds (IPOPT's inertia correction). The
//! first multipliers are IPOPT's least-squares estimate. The step (`sqp::GroupStep`) is globalized
//! by [`crate::optim::sqp::globalization`] with its exact-Hessian rules: an ℓ1-merit backtracking
//! line search along the retraction with a second-order correction (Nocedal & Wright, Numerical
//! Optimization, §18.3–18.4), full steps judged against the last few merits (nonmonotone).
//!
//! The functions every iteration runs (linearization, residuals, Hessian, QP assembly, multiplier
//! recovery) are compiled a second time for AVX2 + FMA and chosen at run time (`multiversion`), as
//! the Riccati recursion is (see `dmoc::stage_kernels`).

use nalgebra::{Matrix3, Matrix4, SMatrix, Vector3, Vector4};

use crate::dmoc::objective::Objective;
use crate::dmoc::ocp_qp::{
    self, ControlMatrix, ControlVector, CrossMatrix, InputMatrix, IpmSettings, OcpQp, RiccatiError,
    Row, Stage, StateMatrix, StateVector,
};
use crate::dmoc::so3xr3::{
    CONTROL_SCALE, DiscreteTrajectory, So3xr3Problem, dcay_inv_t_partials, momentum_hessian,
};
use crate::dynamics::quadrotor::G;
use crate::geometry::lie::{cay, hat, vee};
use crate::optim::sqp::{SqpIteration, SqpStatus};

mod interior;
mod se3;

mod continuation;
mod linearization;
mod rotation;
mod sqp;
mod step;

pub use continuation::CONTINUATION_SCALES;
pub use continuation::solve_by_continuation;
use linearization::*;
use rotation::*;
pub use sqp::solve;
use step::*;

/// Which equations the solver imposes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GroupTranscription {
    /// The so3xr3 benchmark form (ω_k, v_k on the interval before node k, v in the world frame).
    #[default]
    So3xr3,
    /// The thesis's SE(3) form, eqs 3.30–3.31 (body twist of the interval after node k), with Ξ_cay
    /// of eq 3.34 or, `linearized`, eq 3.36.
    Thesis { linearized: bool },
}

impl GroupTranscription {
    /// The name the reports use.
    pub fn name(self) -> &'static str {
        match self {
            GroupTranscription::So3xr3 => "so3xr3",
            GroupTranscription::Thesis { linearized: false } => "thesis",
            GroupTranscription::Thesis { linearized: true } => "thesis (Ξ linearized, eq 3.36)",
        }
    }
}

/// Offsets of the state blocks in x_k = (δ, p, ω, v) and of the residual blocks of a step
/// (momentum, rotation, velocity, position).
const ATT: usize = 0;
const POS: usize = 3;
const ANG: usize = 6;
const VEL: usize = 9;
const R_MOM: usize = 0;
const R_ROT: usize = 3;
const R_VEL: usize = 6;
const R_POS: usize = 9;

/// How the program on the group is solved.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Deserialize,
    serde::Serialize,
    clap::ValueEnum,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum GroupMethod {
    /// IPOPT's primal-dual interior point on the program itself, one Riccati factorization per
    /// iteration ([`interior`]); when it stalls (steps cut short by the boundary, where IPOPT would
    /// restore feasibility) the SQP solves the problem again from the same guess.
    #[default]
    InteriorPoint,
    /// The SQP alone: every iteration a whole QP, solved by the Riccati interior point.
    Sqp,
}

/// Settings of the on-group solvers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupSqpSettings {
    /// Default [`GroupMethod::InteriorPoint`].
    pub method: GroupMethod,
    /// KKT tolerance (scaled stationarity, primal feasibility, complementarity). Default 1e-8.
    pub tolerance: f64,
    /// Largest constraint violation at termination, at most `tolerance`. Default 1e-11: open-loop
    /// re-simulation of the controls amplifies residuals about 1000-fold over 100 steps, and the
    /// quadratic convergence makes the extra digits cost at most one iteration.
    pub feasibility_tolerance: f64,
    /// Major iterations. Default 100.
    pub max_iterations: u32,
    /// Armijo constant. Default 1e-4.
    pub armijo: f64,
    /// Smallest step before the line search gives up. Default 1e-8.
    pub min_step: f64,
    /// Earlier iterates whose merit a full step may be compared with (0: a monotone line search).
    /// Default 4.
    pub nonmonotone_memory: usize,
    /// The QP solver's settings.
    pub qp: IpmSettings,
    /// Default so3xr3.
    pub transcription: GroupTranscription,
}

impl Default for GroupSqpSettings {
    fn default() -> Self {
        Self {
            method: GroupMethod::InteriorPoint,
            tolerance: 1e-8,
            feasibility_tolerance: 1e-11,
            max_iterations: 100,
            armijo: 1e-4,
            min_step: 1e-8,
            nonmonotone_memory: 4,
            qp: IpmSettings::default(),
            transcription: GroupTranscription::So3xr3,
        }
    }
}

/// The result of a solve.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupSqpResult {
    pub status: SqpStatus,
    /// In the so3xr3 convention whichever the transcription ([`thesis_to_so3xr3`]).
    pub trajectory: DiscreteTrajectory,
    pub objective: f64,
    /// Largest violation of the 9-entry (`so3xr3`) equalities, the obstacle rows and the bounds at
    /// the result: the form the benchmark states, checked independently of the on-group equations
    /// (with the thesis transcription: of its equations on the group).
    pub constraint_violation: f64,
    pub kkt_residual: f64,
    pub iterations: Vec<SqpIteration>,
    pub qp_solves: u32,
    /// Interior-point iterations over all QPs.
    pub qp_iterations: u32,
    /// Why the last QP failed, with status `QpFailed`.
    pub qp_error: Option<RiccatiError>,
}

/// Step k's residual F_k and its Jacobians in x_k (A), u_k (B) and x_{k+1} (E).
#[derive(Debug, Clone)]
struct StepLinearization {
    residual: StateVector,
    a: StateMatrix,
    b: InputMatrix,
    e: StateMatrix,
}

/// A row g(p_k) ≥ 0 at node k: a sphere, g = |p_k − c|² − r², a corridor ball, g = r² − |p_k − c|²,
/// or a box or cylinder, g = sd(p_k) − margin; with its Hessian in p_k.
#[derive(Debug, Clone, Copy)]
struct ObstacleRow {
    node: usize,
    value: f64,
    gradient: Vector3<f64>,
    hessian: Matrix3<f64>,
}

#[derive(Debug, Clone)]
struct Linearization {
    steps: Vec<StepLinearization>,
    terminal: StateVector,
    terminal_jacobian: StateMatrix,
    obstacles: Vec<ObstacleRow>,
}

/// Multipliers in the convention L = f + Σ y_kᵀF_k + y_TᵀT − Σ z g − Σ (λ_lo (u − lo) + λ_hi (hi − u)).
#[derive(Debug, Clone, PartialEq)]
struct Multipliers {
    steps: Vec<StateVector>,
    terminal: StateVector,
    obstacles: Vec<f64>,
    lower: Vec<Vector4<f64>>,
    upper: Vec<Vector4<f64>>,
}

impl Multipliers {
    fn zeros(phases: usize, obstacles: usize) -> Self {
        Self {
            steps: vec![StateVector::zeros(); phases],
            terminal: StateVector::zeros(),
            obstacles: vec![0.0; obstacles],
            lower: vec![Vector4::zeros(); phases],
            upper: vec![Vector4::zeros(); phases],
        }
    }

    fn largest(&self) -> f64 {
        let mut m = self.terminal.amax();
        for y in &self.steps {
            m = m.max(y.amax());
        }
        for z in &self.obstacles {
            m = m.max(z.abs());
        }
        m
    }

    /// self + α (target − self), entry by entry.
    fn blend(&mut self, target: &Multipliers, alpha: f64) {
        let mix = |o: &mut f64, v: f64| *o += alpha * (v - *o);
        for (o, v) in self.steps.iter_mut().zip(&target.steps) {
            o.zip_apply(v, mix);
        }
        self.terminal.zip_apply(&target.terminal, mix);
        for (o, v) in self.obstacles.iter_mut().zip(&target.obstacles) {
            mix(o, *v);
        }
        for (o, v) in self.lower.iter_mut().zip(&target.lower) {
            o.zip_apply(v, mix);
        }
        for (o, v) in self.upper.iter_mut().zip(&target.upper) {
            o.zip_apply(v, mix);
        }
    }

    fn mean_magnitude(&self) -> f64 {
        let mut sum = self.terminal.abs().sum();
        let mut count = 12;
        for y in &self.steps {
            sum += y.abs().sum();
            count += 12;
        }
        for z in &self.obstacles {
            sum += z.abs();
            count += 1;
        }
        for (l, u) in self.lower.iter().zip(&self.upper) {
            sum += l.abs().sum() + u.abs().sum();
            count += 8;
        }
        sum / count as f64
    }
}

/// A step of the SQP: per node (δ, p, ω, v), per step a control increment.
#[derive(Debug, Clone)]
struct Direction {
    x: Vec<StateVector>,
    u: Vec<ControlVector>,
}

fn block3(v: &StateVector, at: usize) -> Vector3<f64> {
    Vector3::new(v[at], v[at + 1], v[at + 2])
}

/// The retraction: R ← R cay(α δ), the rest additive.
fn retract(x: &DiscreteTrajectory, d: &Direction, alpha: f64) -> DiscreteTrajectory {
    let mut y = x.clone();
    for k in 0..y.rotation.len() {
        let dk = &d.x[k];
        y.rotation[k] = x.rotation[k] * cay(&(block3(dk, ATT) * alpha));
        y.position[k] += block3(dk, POS) * alpha;
        y.angular_velocity[k] += block3(dk, ANG) * alpha;
        y.velocity[k] += block3(dk, VEL) * alpha;
    }
    for (u, du) in y.controls.iter_mut().zip(&d.u) {
        *u += du * alpha;
    }
    y
}

/// A trajectory in the so3xr3 convention (ω_k, v_k of the interval before node k, v in the world
/// frame) as the thesis's (body twist of the interval after node k).
pub fn so3xr3_to_thesis(x: &DiscreteTrajectory) -> DiscreteTrajectory {
    let n = x.rotation.len() - 1;
    let mut t = x.clone();
    for k in 0..=n {
        let after = (k + 1).min(n);
        t.angular_velocity[k] = x.angular_velocity[after];
        t.velocity[k] = x.rotation[k].transpose() * x.velocity[after];
    }
    t
}

/// The inverse convention change: the interval before node k + 1 carries the thesis's ω_k, and its
/// world velocity is the displacement over the step.
pub fn thesis_to_so3xr3(h: f64, x: &DiscreteTrajectory) -> DiscreteTrajectory {
    let n = x.rotation.len() - 1;
    let mut t = x.clone();
    t.angular_velocity[0] = Vector3::zeros();
    t.velocity[0] = Vector3::zeros();
    for k in 0..n {
        t.angular_velocity[k + 1] = x.angular_velocity[k];
        t.velocity[k + 1] = (x.position[k + 1] - x.position[k]) / h;
    }
    t
}

/// The largest violation of the 9-entry transcription's equalities, the obstacle rows and the bounds.
pub fn flat_violation(problem: &So3xr3Problem, x: &DiscreteTrajectory) -> f64 {
    let (lo, hi) = problem.control_bounds();
    let mut v = problem
        .equality_residuals(x)
        .iter()
        .fold(0.0f64, |a, r| a.max(r.abs()));
    for g in problem
        .obstacle_margins(x)
        .into_iter()
        .chain(problem.shaped_margins(x))
    {
        v = v.max(-g);
    }
    for u in &x.controls {
        for i in 0..4 {
            v = v.max(lo - u[i]).max(u[i] - hi);
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dmoc::so3xr3::SphereObstacle;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_thesis_transcription_solves_chapter_3_and_its_controls_reproduce_its_states() {
        let p = So3xr3Problem::chapter3();
        for linearized in [false, true] {
            let form = GroupTranscription::Thesis { linearized };
            let settings = GroupSqpSettings {
                transcription: form,
                ..GroupSqpSettings::default()
            };
            let r = solve(&p, Objective::Energy, &p.initial_guess(), &settings);
            assert_eq!(r.status, SqpStatus::Solved, "{form:?}");
            assert!(
                r.constraint_violation <= 1e-8 && r.kkt_residual <= 1e-8,
                "{form:?}"
            );
            // The rotation update is the so3xr3 one (R_{k+1} = R_k cay(hω)): its 9-entry residuals
            // vanish on the converted trajectory; the other equations differ between the forms.
            let flat = p.equality_residuals(&r.trajectory);
            for k in 0..p.phases {
                let rot = flat[18 * k + 3..18 * k + 12]
                    .iter()
                    .fold(0.0f64, |a, v| a.max(v.abs()));
                assert!(rot < 1e-9, "{form:?}: step {k} rotation residual {rot}");
            }
            let c = Constants::of(&p, form);
            let thesis = so3xr3_to_thesis(&r.trajectory);
            let again = se3::resimulate(&c, &thesis, linearized);
            for k in 0..=p.phases {
                let d = (again.position[k] - thesis.position[k]).amax();
                assert!(d < 1e-8, "{form:?}: node {k} re-simulated {d} m away");
            }
            assert!(
                (r.objective - 96.87).abs() < 0.05,
                "{form:?}: {} (the so3xr3 optimum is 96.87)",
                r.objective
            );
            let flown = p.fly(&r.trajectory);
            assert!(
                flown.max_tracking_error_m < 0.06 && flown.final_error_m < 0.01,
                "{flown:?}"
            );
        }
    }

    /// Linearized rows the bounds cannot satisfy: a sphere holding the start, which node 1, one step
    /// from rest, cannot leave. The hard QP fails; elastic QPs take the SQP to the least violation
    /// one step allows, and it stops there as locally infeasible instead of running out (after the
    /// interior point, which has no elastic mode, stalled).
    #[test]
    fn elastic_qps_reduce_the_violation_of_an_infeasible_problem_and_report_it() {
        let mut p = So3xr3Problem::chapter3();
        p.obstacles.push(SphereObstacle {
            center: Vector3::new(0.3, 0.0, 0.0),
            radius: 0.5,
        });
        let settings = GroupSqpSettings {
            max_iterations: 30,
            ..GroupSqpSettings::default()
        };
        let r = solve(&p, Objective::Energy, &p.initial_guess(), &settings);
        assert_eq!(r.status, SqpStatus::Infeasible);
        // The interior point stalls against the sphere and hands over to the SQP.
        let interior = r.iterations.iter().filter(|i| i.interior_point).count();
        assert!(interior <= 30, "{interior} interior-point iterations");
        let sqp = &r.iterations[interior..];
        assert!(sqp.iter().all(|i| i.elastic && !i.interior_point));
        assert!(sqp.len() < 15, "{} iterations", sqp.len());
        // Node 1 gets as far out as one step allows: the violation drops from 2.06 to about 0.157.
        let first = r.iterations[0].constraint_violation;
        assert!(
            r.constraint_violation < 0.1 * first,
            "{} of {first}",
            r.constraint_violation
        );
    }

    /// An infeasible corridor: balls moving at the flight's mean speed up to the last node, where the
    /// vehicle must already be at rest. The SQP goes elastic at once, brings the largest violation
    /// from 3.9 m down to the last few nodes' deceleration, and reports the problem as infeasible.
    #[test]
    fn an_infeasible_corridor_is_reported_after_its_violation_is_reduced() {
        let mut q = So3xr3Problem::chapter3();
        q.obstacles.clear();
        let side = Vector3::new(1.0, -1.0, 0.0).normalize();
        q.corridor = (1..q.phases)
            .map(|k| {
                let s = k as f64 / q.phases as f64;
                crate::dmoc::so3xr3::CorridorBall {
                    node: k,
                    center: q.start + (q.goal - q.start) * s + side * (8.0 * s * (1.0 - s)),
                    radius: 0.3,
                }
            })
            .collect();
        let r = solve(
            &q,
            Objective::Energy,
            &q.initial_guess(),
            &GroupSqpSettings::default(),
        );
        assert_eq!(r.status, SqpStatus::Infeasible);
        let first = r.iterations[0].constraint_violation;
        assert!(
            r.constraint_violation < 0.1 * first,
            "{} of {first}",
            r.constraint_violation
        );
        for b in &q.corridor {
            let outside = (r.trajectory.position[b.node] - b.center).norm() - b.radius;
            assert!(
                outside < 1e-3 || b.node >= q.phases - 8,
                "node {} outside by {outside}",
                b.node
            );
        }
    }

    /// A trajectory near hover with random attitudes and rates, for derivative checks.
    fn random_trajectory(problem: &So3xr3Problem, rng: &mut ChaCha8Rng) -> DiscreteTrajectory {
        let mut x = problem.initial_guess();
        let mut r3 = |s: f64| {
            Vector3::new(
                rng.random_range(-s..s),
                rng.random_range(-s..s),
                rng.random_range(-s..s),
            )
        };
        for k in 0..x.rotation.len() {
            x.rotation[k] = cay(&r3(0.6));
            x.position[k] += r3(0.5);
            x.angular_velocity[k] = r3(1.0);
            x.velocity[k] += r3(0.5);
        }
        for u in &mut x.controls {
            *u += Vector4::new(0.3, -0.2, 0.1, 0.25);
        }
        x
    }

    fn small_problem() -> So3xr3Problem {
        let mut p = So3xr3Problem::chapter3();
        p.phases = 6;
        p.duration = 0.9;
        p
    }

    /// x ⊕ ε e_i on node `node` (i < 12) or control `node` (i ≥ 12).
    fn perturbed(x: &DiscreteTrajectory, node: usize, i: usize, eps: f64) -> DiscreteTrajectory {
        let mut d = Direction {
            x: vec![StateVector::zeros(); x.rotation.len()],
            u: vec![ControlVector::zeros(); x.controls.len()],
        };
        if i < 12 {
            d.x[node][i] = eps;
        } else {
            d.u[node][i - 12] = eps;
        }
        retract(x, &d, 1.0)
    }

    #[test]
    fn the_block_inverse_of_a_step_is_its_inverse() {
        let problem = small_problem();
        let c = Constants::of(&problem, GroupTranscription::So3xr3);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..5 {
            let x = random_trajectory(&problem, &mut rng);
            for k in 0..problem.phases {
                let s = step_linearization(&c, &x, k);
                let inv = StepInverse::of(&c, &s).expect("regular blocks");
                let dense = s.e.try_inverse().expect("regular E");
                assert!((inv.apply(&StateMatrix::identity()) - dense).amax() < 1e-9 * dense.amax());
                assert!((inv.apply(&s.e) - StateMatrix::identity()).amax() < 1e-9);
            }
        }
    }

    #[test]
    fn step_jacobians_match_central_differences_along_the_retraction() {
        for form in FORMS {
            step_jacobians_match(form);
        }
    }

    /// Both transcriptions; the thesis's with Ξ_cay and with its linearization.
    const FORMS: [GroupTranscription; 3] = [
        GroupTranscription::So3xr3,
        GroupTranscription::Thesis { linearized: false },
        GroupTranscription::Thesis { linearized: true },
    ];

    fn step_jacobians_match(form: GroupTranscription) {
        let p = small_problem();
        let c = Constants::of(&p, form);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let x = random_trajectory(&p, &mut rng);
        let k = 2;
        let lin = step_linearization(&c, &x, k);
        let eps = 1e-6;
        for (node, cols, jac) in [(k, 12, &lin.a), (k + 1, 12, &lin.e)] {
            for i in 0..cols {
                let fd = (step_residual(&c, &perturbed(&x, node, i, eps), k)
                    - step_residual(&c, &perturbed(&x, node, i, -eps), k))
                    / (2.0 * eps);
                let err = (fd - jac.column(i)).amax();
                assert!(err < 1e-6, "{form:?}: node {node} column {i}: {err}");
            }
        }
        for i in 0..4 {
            let fd = (step_residual(&c, &perturbed(&x, k, 12 + i, eps), k)
                - step_residual(&c, &perturbed(&x, k, 12 + i, -eps), k))
                / (2.0 * eps);
            assert!(
                (fd - lin.b.column(i)).amax() < 1e-6,
                "{form:?}: control {i}"
            );
        }
        let tj = terminal_jacobian(&x);
        let nn = p.phases;
        for i in 0..12 {
            let fd = (terminal_residual(&p, &perturbed(&x, nn, i, eps))
                - terminal_residual(&p, &perturbed(&x, nn, i, -eps)))
                / (2.0 * eps);
            assert!((fd - tj.column(i)).amax() < 1e-6, "terminal column {i}");
        }
    }

    /// The Lagrangian along the retraction, for the second-derivative check.
    fn lagrangian(
        p: &So3xr3Problem,
        c: &Constants,
        x: &DiscreteTrajectory,
        y: &Multipliers,
    ) -> f64 {
        let mut l = p.energy(x) + y.terminal.dot(&terminal_residual(p, x));
        for k in 0..p.phases {
            l += y.steps[k].dot(&step_residual(c, x, k));
        }
        for (row, z) in obstacle_rows(p, x).iter().zip(&y.obstacles) {
            l -= z * row.value;
        }
        l
    }

    #[test]
    fn pulled_back_hessian_matches_second_differences() {
        for form in FORMS {
            hessian_matches(form);
        }
    }

    fn hessian_matches(form: GroupTranscription) {
        let p = small_problem();
        let c = Constants::of(&p, form);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let x = random_trajectory(&p, &mut rng);
        let mut y = Multipliers::zeros(p.phases, p.obstacles.len() * (p.phases - 1));
        for s in &mut y.steps {
            *s = StateVector::from_fn(|_, _| rng.random_range(-2.0..2.0));
        }
        y.terminal = StateVector::from_fn(|_, _| rng.random_range(-2.0..2.0));
        for z in &mut y.obstacles {
            *z = rng.random_range(0.0..1.0);
        }
        let lin = linearize(&p, &c, &x);
        let hs = hessian(&p, &c, Objective::Energy, &x, &y, &lin.obstacles);
        // Variables of nodes 2, 3 and control 2: second differences of L along pairs of coordinates.
        let eps = 1e-4;
        let var = |slot: usize| -> (usize, usize) {
            if slot < 12 {
                (2, slot)
            } else if slot < 24 {
                (3, slot - 12)
            } else {
                (2, 12 + slot - 24)
            }
        };
        let exact = |a: usize, b: usize| -> f64 {
            let ((na, ia), (nb, ib)) = (var(a), var(b));
            match (ia < 12, ib < 12) {
                (true, true) if na == nb => hs.node[na][(ia, ib)],
                (true, true) => {
                    let (lo, hi, i_lo, i_hi) = if na < nb {
                        (na, nb, ia, ib)
                    } else {
                        (nb, na, ib, ia)
                    };
                    assert_eq!(hi, lo + 1);
                    if i_lo < 3 && i_hi < 3 {
                        hs.coupling[lo][(i_lo, i_hi)]
                    } else {
                        0.0
                    }
                }
                (false, true) if na == nb => hs.cross[na][(ia - 12, ib)],
                (true, false) if na == nb => hs.cross[nb][(ib - 12, ia)],
                (false, false) => hs.control[na][(ia - 12, ib - 12)],
                _ => 0.0,
            }
        };
        for a in 0..28 {
            for b in a..28 {
                let ((na, ia), (nb, ib)) = (var(a), var(b));
                // One retraction of the combined direction: the pullback L(x ⊕ d) is what the QP models.
                let both = |sa: f64, sb: f64| {
                    let mut d = Direction {
                        x: vec![StateVector::zeros(); x.rotation.len()],
                        u: vec![ControlVector::zeros(); x.controls.len()],
                    };
                    for (node, i, sign) in [(na, ia, sa), (nb, ib, sb)] {
                        if i < 12 {
                            d.x[node][i] += sign * eps;
                        } else {
                            d.u[node][i - 12] += sign * eps;
                        }
                    }
                    lagrangian(&p, &c, &retract(&x, &d, 1.0), &y)
                };
                let fd = (both(1.0, 1.0) - both(1.0, -1.0) - both(-1.0, 1.0) + both(-1.0, -1.0))
                    / (4.0 * eps * eps);
                let ex = exact(a, b);
                assert!(
                    (fd - ex).abs() < 2e-3 * (1.0 + ex.abs()),
                    "{form:?}: H[{a}][{b}] (node {na} var {ia}, node {nb} var {ib}): fd {fd} exact {ex}"
                );
            }
        }
    }
}
