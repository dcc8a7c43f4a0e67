//! DMOC solved with the attitude kept on the group: each SQP step moves R_k ← R_k cay(δ_k) with
//! δ_k ∈ R³ as the QP variable, and the rotation equation is written on the group as the three
//! equations cay⁻¹(R_kᵀR_{k+1}) − h ω = 0. Same optimum as the 9-entry form (cay is a bijection onto
//! rotations by less than π), 6 fewer variables and equations per node, and QPs with a stage-wise
//! structure — x_k = (δ_k, p_k, ω_k, v_k), u_k — that [`crate::optim::ocp_qp`] solves in O(N) per
//! interior-point iteration. Two transcriptions share the machinery: the so3xr3 benchmark form (here)
//! and the thesis's SE(3) form of eqs 3.30–3.31 (the `se3` submodule).
//!
//! The QP Hessian is the exact Hessian of the Lagrangian pulled back through the retraction (Newton's
//! method on the manifold: Absil, Mahony & Sepulchre, "Optimization Algorithms on Matrix Manifolds",
//! 2008, ch. 6), so convergence is quadratic near the solution. It is indefinite in places; the Riccati
//! recursion detects when it is not positive definite on the null space of the dynamics and the step
//! is then regularized by δI, grown until the recursion succeeds (IPOPT's inertia correction). The
//! first multipliers are IPOPT's least-squares estimate. The globalization is an ℓ1-merit
//! backtracking line search along the retraction with a second-order correction (Nocedal & Wright,
//! Numerical Optimization, §18.3–18.4), full steps judged against the last few merits (nonmonotone).
//!
//! The functions every iteration runs (linearization, residuals, Hessian, QP assembly, multiplier
//! recovery) are compiled a second time for AVX2 + FMA and chosen at run time (`multiversion`), as
//! the Riccati recursion is (see `optim::stage_kernels`).

use nalgebra::{Matrix3, Matrix4, SMatrix, Vector3, Vector4};

use crate::dmoc::objective::Objective;
use crate::dmoc::so3xr3::{
    CONTROL_SCALE, DiscreteTrajectory, So3xr3Problem, dcay_inv_t_partials, momentum_hessian,
};
use crate::dynamics::quadrotor::G;
use crate::geometry::lie::{cay, hat, vee};
use crate::optim::ocp_qp::{
    self, ControlMatrix, ControlVector, CrossMatrix, InputMatrix, IpmSettings, OcpQp, RiccatiError,
    Row, Stage, StateMatrix, StateVector,
};
use crate::optim::sqp::{SqpIteration, SqpStatus};

mod interior;
mod se3;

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

/// The basis of so(3): ê_0, ê_1, ê_2.
fn basis() -> [Matrix3<f64>; 3] {
    std::array::from_fn(|i| hat(&Vector3::ith(i, 1.0)))
}

/// f(M) = cay⁻¹(M) = 4 vee(M) / (1 + tr M) and its first variation at Q in direction E.
fn cay_inv_variation(q: &Matrix3<f64>, e: &Matrix3<f64>) -> Vector3<f64> {
    let s0 = 1.0 + q.trace();
    (vee(e) - vee(q) * (e.trace() / s0)) * (4.0 / s0)
}

/// The Hessian in δ at zero of a function of R cay(δ) whose second-order part is linear in δ̂²/2:
/// H_ij = f(ê_iê_j + ê_jê_i)/2, with `f` that linear map applied to the symmetrized product.
fn second_order_in_attitude(f: impl Fn(&Matrix3<f64>) -> f64) -> Matrix3<f64> {
    let e = basis();
    Matrix3::from_fn(|i, j| f(&(e[i] * e[j] + e[j] * e[i])) * 0.5)
}

/// ∂/∂δ_k and ∂/∂δ_{k+1} of the rotation residual cay⁻¹(cay(−δ_k) Q cay(δ_{k+1})) at zero.
fn rotation_jacobians(q: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let e = basis();
    (
        Matrix3::from_columns(&e.map(|ei| cay_inv_variation(q, &(-ei * q)))),
        Matrix3::from_columns(&e.map(|ei| cay_inv_variation(q, &(q * ei)))),
    )
}

/// Adds the rotation equation's Hessian, multipliers `mu`, to nodes k and k + 1 and their coupling.
fn add_rotation_hessian(hs: &mut Hessian, x: &DiscreteTrajectory, k: usize, mu: &Vector3<f64>) {
    let q = x.rotation[k].transpose() * x.rotation[k + 1];
    let hr = rotation_hessian(&q, mu);
    let mut b = hs.node[k].fixed_view_mut::<3, 3>(ATT, ATT);
    b += hr.fixed_view::<3, 3>(0, 0);
    let mut b = hs.node[k + 1].fixed_view_mut::<3, 3>(ATT, ATT);
    b += hr.fixed_view::<3, 3>(3, 3);
    hs.coupling[k] = hr.fixed_view::<3, 3>(0, 3).into_owned();
}

/// Hessian over (δ_k, δ_{k+1}) of μᵀ cay⁻¹(cay(−δ_k) Q cay(δ_{k+1})) at zero, Q = R_kᵀR_{k+1}: the
/// second-order expansion of cay⁻¹ = 4 vee(M)/(1 + tr M) with cay(δ) = I + δ̂ + δ̂²/2 + O(|δ|³).
fn rotation_hessian(q: &Matrix3<f64>, mu: &Vector3<f64>) -> SMatrix<f64, 6, 6> {
    let s0 = 1.0 + q.trace();
    let w0 = vee(q);
    let e = basis();
    // Direction i: (a, b) with a = e_i for i < 3, b = e_{i−3} otherwise; the first variation is
    // −a Q + Q b and the second ¼(a a' + a' a)Q − ½(a Q b' + a' Q b) + ¼ Q(b b' + b' b), of which
    // only one term is nonzero for each pair (a or b of each direction vanishes).
    let first: [Matrix3<f64>; 6] =
        std::array::from_fn(|i| if i < 3 { -e[i] * q } else { q * e[i - 3] });
    let mut h = SMatrix::<f64, 6, 6>::zeros();
    for i in 0..6 {
        for j in i..6 {
            let e2 = match (i < 3, j < 3) {
                (true, true) => (e[i] * e[j] + e[j] * e[i]) * q * 0.25,
                (true, false) => -(e[i] * q * e[j - 3]) * 0.5,
                _ => q * (e[i - 3] * e[j - 3] + e[j - 3] * e[i - 3]) * 0.25,
            };
            let (e1i, e1j) = (&first[i], &first[j]);
            let bilinear = (vee(&e2)
                - w0 * (e2.trace() / s0)
                - (vee(e1i) * e1j.trace() + vee(e1j) * e1i.trace()) / (2.0 * s0)
                + w0 * (e1i.trace() * e1j.trace() / (s0 * s0)))
                * (4.0 / s0);
            let v = 2.0 * mu.dot(&bilinear);
            h[(i, j)] = v;
            h[(j, i)] = v;
        }
    }
    h
}

/// The problem's constants: step, mass, inertia and the scaled-control wrench map.
struct Constants {
    h: f64,
    m: f64,
    j: Matrix3<f64>,
    j_inv: Matrix3<f64>,
    /// (F, τ) = W u for scaled controls u.
    wrench: Matrix4<f64>,
    lo: f64,
    hi: f64,
    form: GroupTranscription,
}

impl Constants {
    fn of(problem: &So3xr3Problem, form: GroupTranscription) -> Self {
        let (lo, hi) = problem.control_bounds();
        Self {
            h: problem.step(),
            m: problem.vehicle.mass,
            j: Matrix3::from_diagonal(&problem.vehicle.inertia),
            j_inv: Matrix3::from_diagonal(&problem.vehicle.inertia.map(|v| 1.0 / v)),
            wrench: problem.vehicle.control_matrix() * CONTROL_SCALE,
            lo,
            hi,
            form,
        }
    }

    fn thrust_row(&self) -> Vector4<f64> {
        self.wrench.row(0).transpose()
    }

    fn torque_map(&self) -> SMatrix<f64, 3, 4> {
        self.wrench.fixed_rows::<3>(1).into_owned()
    }
}

/// The residuals of step k on the group.
fn step_residual(c: &Constants, x: &DiscreteTrajectory, k: usize) -> StateVector {
    if let GroupTranscription::Thesis { linearized } = c.form {
        return se3::step_residual(c, x, k, linearized);
    }
    let (h, m) = (c.h, c.m);
    let (w0, w1) = (x.angular_velocity[k], x.angular_velocity[k + 1]);
    let u = x.controls[k];
    let wrench = c.wrench * u;
    let torque = Vector3::new(wrench[1], wrench[2], wrench[3]);
    let g = |xv: Vector3<f64>, y: Vector3<f64>| y + xv.cross(&y) * 0.5 + xv * (xv.dot(&y) * 0.25);
    let mom = c.j_inv * (g(w1 * h, c.j * w1) - g(-w0 * h, c.j * w0) - torque * h);
    let q = x.rotation[k].transpose() * x.rotation[k + 1];
    let rot = vee(&q) * (4.0 / (1.0 + q.trace())) - w1 * h;
    let vel = x.velocity[k + 1]
        - x.velocity[k]
        - (x.rotation[k].column(2) * wrench[0] - Vector3::z() * (m * G)) * (h / m);
    let pos = x.position[k + 1] - x.position[k] - x.velocity[k + 1] * h;
    let mut r = StateVector::zeros();
    r.fixed_rows_mut::<3>(R_MOM).copy_from(&mom);
    r.fixed_rows_mut::<3>(R_ROT).copy_from(&rot);
    r.fixed_rows_mut::<3>(R_VEL).copy_from(&vel);
    r.fixed_rows_mut::<3>(R_POS).copy_from(&pos);
    r
}

fn step_linearization(c: &Constants, x: &DiscreteTrajectory, k: usize) -> StepLinearization {
    if let GroupTranscription::Thesis { linearized } = c.form {
        return se3::step_linearization(c, x, k, linearized);
    }
    let (h, m) = (c.h, c.m);
    let (w0, w1) = (x.angular_velocity[k], x.angular_velocity[k + 1]);
    let u = x.controls[k];
    let thrust = c.thrust_row().dot(&u);
    let rk = x.rotation[k];
    let q = rk.transpose() * x.rotation[k + 1];
    let mut a = StateMatrix::zeros();
    let mut b = InputMatrix::zeros();
    let mut ee = StateMatrix::zeros();
    // Momentum.
    let (ax1, ay1) = dcay_inv_t_partials(&(w1 * h), &(c.j * w1));
    let (ax0, ay0) = dcay_inv_t_partials(&(-w0 * h), &(c.j * w0));
    ee.fixed_view_mut::<3, 3>(R_MOM, ANG)
        .copy_from(&(c.j_inv * (ax1 * h + ay1 * c.j)));
    a.fixed_view_mut::<3, 3>(R_MOM, ANG)
        .copy_from(&(-c.j_inv * (ax0 * (-h) + ay0 * c.j)));
    b.fixed_view_mut::<3, 4>(R_MOM, 0)
        .copy_from(&(-c.j_inv * c.torque_map() * h));
    // Rotation on the group.
    let (da, db) = rotation_jacobians(&q);
    a.fixed_view_mut::<3, 3>(R_ROT, ATT).copy_from(&da);
    ee.fixed_view_mut::<3, 3>(R_ROT, ATT).copy_from(&db);
    ee.fixed_view_mut::<3, 3>(R_ROT, ANG)
        .copy_from(&(-Matrix3::identity() * h));
    // Velocity.
    a.fixed_view_mut::<3, 3>(R_VEL, ATT)
        .copy_from(&(rk * hat(&Vector3::z()) * (h / m * thrust)));
    a.fixed_view_mut::<3, 3>(R_VEL, VEL)
        .copy_from(&(-Matrix3::identity()));
    ee.fixed_view_mut::<3, 3>(R_VEL, VEL)
        .copy_from(&Matrix3::identity());
    b.fixed_view_mut::<3, 4>(R_VEL, 0)
        .copy_from(&(-(rk.column(2) * c.thrust_row().transpose()) * (h / m)));
    // Position.
    a.fixed_view_mut::<3, 3>(R_POS, POS)
        .copy_from(&(-Matrix3::identity()));
    ee.fixed_view_mut::<3, 3>(R_POS, POS)
        .copy_from(&Matrix3::identity());
    ee.fixed_view_mut::<3, 3>(R_POS, VEL)
        .copy_from(&(-Matrix3::identity() * h));
    StepLinearization {
        residual: step_residual(c, x, k),
        a,
        b,
        e: ee,
    }
}

/// How [`build_qp`] inverts each step's E_k: by a 12×12 LU, or by [`StepInverse`] where the form
/// allows. The SQP keeps the LU: its infeasible-corridor path in elastic mode is sensitive to the
/// last bits (with the block inverse it ends on an indefinite QP instead of reporting the problem
/// infeasible).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StepInversion {
    Lu,
    Blocks,
}

/// E_k⁻¹ of a so3xr3 step by its block structure: E has the momentum block M on ω, the rotation
/// blocks D on δ and −hI on ω, and identities on v and p with −hI from p's row on v, so
/// E z = r is solved by two 3×3 inverses, z_ω = M⁻¹r_mom, z_v = r_vel, z_δ = D⁻¹(r_rot + h z_ω),
/// z_p = r_pos + h z_v, instead of a 12×12 LU (and applied in 3×3 blocks, not 12×12 products).
struct StepInverse {
    momentum: Matrix3<f64>,
    rotation: Matrix3<f64>,
    h: f64,
}

impl StepInverse {
    /// `None` for the thesis form or a singular block.
    fn of(c: &Constants, s: &StepLinearization) -> Option<Self> {
        if c.form != GroupTranscription::So3xr3 {
            return None;
        }
        Some(Self {
            momentum: s
                .e
                .fixed_view::<3, 3>(R_MOM, ANG)
                .into_owned()
                .try_inverse()?,
            rotation: s
                .e
                .fixed_view::<3, 3>(R_ROT, ATT)
                .into_owned()
                .try_inverse()?,
            h: c.h,
        })
    }

    /// E⁻¹ r for every column of r.
    fn apply<const C: usize>(&self, r: &SMatrix<f64, 12, C>) -> SMatrix<f64, 12, C> {
        self.apply_signed(r, 1.0)
    }

    /// sign · E⁻¹ r, sign = ±1 (exact), column by column on 3-vectors: no 12-row temporaries.
    #[inline(always)]
    fn apply_signed<const C: usize>(
        &self,
        r: &SMatrix<f64, 12, C>,
        sign: f64,
    ) -> SMatrix<f64, 12, C> {
        let mut z = SMatrix::<f64, 12, C>::zeros();
        for j in 0..C {
            let block = |at: usize| Vector3::new(r[(at, j)], r[(at + 1, j)], r[(at + 2, j)]);
            let w = self.momentum * block(R_MOM);
            let v = block(R_VEL);
            let d = self.rotation * (block(R_ROT) + w * self.h);
            let p = block(R_POS) + v * self.h;
            for i in 0..3 {
                z[(ATT + i, j)] = sign * d[i];
                z[(POS + i, j)] = sign * p[i];
                z[(ANG + i, j)] = sign * w[i];
                z[(VEL + i, j)] = sign * v[i];
            }
        }
        z
    }
}

/// The initial conditions on the group: cay⁻¹(R_0) (zero at R_0 = I; its linearization
/// R_0 cay(δ) = I is exact at δ = −cay⁻¹(R_0)), p_0 − start, ω_0, v_0 — the rest state at the start.
fn initial_residual(problem: &So3xr3Problem, x: &DiscreteTrajectory) -> StateVector {
    let mut t = StateVector::zeros();
    t.fixed_rows_mut::<3>(ATT)
        .copy_from(&crate::geometry::lie::cay_inv(&x.rotation[0]));
    t.fixed_rows_mut::<3>(POS)
        .copy_from(&(x.position[0] - problem.start));
    t.fixed_rows_mut::<3>(ANG).copy_from(&x.angular_velocity[0]);
    t.fixed_rows_mut::<3>(VEL).copy_from(&x.velocity[0]);
    t
}

/// The final conditions: vee(skew R_N), p_N − goal, ω_N, v_N.
fn terminal_residual(problem: &So3xr3Problem, x: &DiscreteTrajectory) -> StateVector {
    let n = problem.phases;
    let mut t = StateVector::zeros();
    t.fixed_rows_mut::<3>(ATT).copy_from(&vee(&x.rotation[n]));
    t.fixed_rows_mut::<3>(POS)
        .copy_from(&(x.position[n] - problem.goal));
    t.fixed_rows_mut::<3>(ANG).copy_from(&x.angular_velocity[n]);
    t.fixed_rows_mut::<3>(VEL).copy_from(&x.velocity[n]);
    t
}

fn terminal_jacobian(x: &DiscreteTrajectory) -> StateMatrix {
    let rn = x.rotation[x.rotation.len() - 1];
    let e = basis();
    let mut c = StateMatrix::identity();
    for (i, ei) in e.iter().enumerate() {
        c.fixed_view_mut::<3, 1>(ATT, ATT + i)
            .copy_from(&vee(&(rn * ei)));
    }
    c
}

fn obstacle_rows(problem: &So3xr3Problem, x: &DiscreteTrajectory) -> Vec<ObstacleRow> {
    (1..problem.phases)
        .flat_map(|k| {
            problem.obstacles.iter().map(move |o| {
                let d = x.position[k] - o.center;
                ObstacleRow {
                    node: k,
                    value: d.norm_squared() - o.radius * o.radius,
                    gradient: d * 2.0,
                    hessian: Matrix3::identity() * 2.0,
                }
            })
        })
        .chain((1..problem.phases).flat_map(|k| {
            problem.shaped.iter().map(move |o| {
                let (sd, gradient) = o.shape.signed_distance_gradient(&x.position[k]);
                // The distance's curvature is left out: it jumps between the face, edge and corner
                // regions (the distance is only C¹), and with it the SQP needed inertia correction at
                // every iteration and crept to a KKT residual of 1e-5 in 200; without, 15 to 1e-8.
                ObstacleRow {
                    node: k,
                    value: sd - o.margin,
                    gradient,
                    hessian: Matrix3::zeros(),
                }
            })
        }))
        .chain(problem.corridor.iter().map(|b| {
            let d = x.position[b.node] - b.center;
            ObstacleRow {
                node: b.node,
                value: b.radius * b.radius - d.norm_squared(),
                gradient: d * -2.0,
                hessian: Matrix3::identity() * -2.0,
            }
        }))
        .collect()
}

#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn linearize(problem: &So3xr3Problem, c: &Constants, x: &DiscreteTrajectory) -> Linearization {
    Linearization {
        steps: (0..problem.phases)
            .map(|k| step_linearization(c, x, k))
            .collect(),
        terminal: terminal_residual(problem, x),
        terminal_jacobian: terminal_jacobian(x),
        obstacles: obstacle_rows(problem, x),
    }
}

/// Every constraint's residual at x.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn residuals(problem: &So3xr3Problem, c: &Constants, x: &DiscreteTrajectory) -> Offsets {
    Offsets {
        initial: initial_residual(problem, x),
        steps: (0..problem.phases)
            .map(|k| step_residual(c, x, k))
            .collect(),
        terminal: terminal_residual(problem, x),
        obstacles: obstacle_rows(problem, x).iter().map(|r| r.value).collect(),
    }
}

/// The objective's gradient at node k (in x_k's layout) and at control k.
fn objective_gradient(
    objective: Objective,
    h: f64,
    x: &DiscreteTrajectory,
) -> (Vec<StateVector>, Vec<ControlVector>) {
    let mut gx = vec![StateVector::zeros(); x.rotation.len()];
    let mut gu = vec![ControlVector::zeros(); x.controls.len()];
    match objective {
        Objective::Energy => {
            for (g, u) in gu.iter_mut().zip(&x.controls) {
                *g = u * (2.0 * h);
            }
        }
        Objective::Angvel => {
            for (g, w) in gx.iter_mut().zip(&x.angular_velocity) {
                g.fixed_rows_mut::<3>(ANG).copy_from(&(w * (2.0 * h)));
            }
        }
    }
    (gx, gu)
}

/// The pulled-back Lagrangian Hessian: per node an NX×NX block, per step the u–x block of node k and
/// the u–u block, and the δ_k–δ_{k+1} coupling of the rotation equation.
struct Hessian {
    node: Vec<StateMatrix>,
    cross: Vec<CrossMatrix>,
    control: Vec<ControlMatrix>,
    coupling: Vec<Matrix3<f64>>,
}

#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn hessian(
    problem: &So3xr3Problem,
    c: &Constants,
    objective: Objective,
    x: &DiscreteTrajectory,
    y: &Multipliers,
    obstacles: &[ObstacleRow],
) -> Hessian {
    let n = problem.phases;
    let h = c.h;
    let mut hs = Hessian {
        node: vec![StateMatrix::zeros(); n + 1],
        cross: vec![CrossMatrix::zeros(); n],
        control: vec![ControlMatrix::zeros(); n],
        coupling: vec![Matrix3::zeros(); n],
    };
    let e3 = Vector3::z();
    for k in 0..n {
        let yk = &y.steps[k];
        if let GroupTranscription::Thesis { linearized } = c.form {
            se3::add_step_hessian(c, x, k, yk, linearized, &mut hs);
            continue;
        }
        // Momentum: μ'ᵀ(g(hω₁, Jω₁) − g(−hω₀, Jω₀)) with μ' = J⁻¹μ.
        let mu = c.j_inv * block3(yk, R_MOM);
        let h1 = momentum_hessian(&mu, &x.angular_velocity[k + 1], &c.j, h, 1.0);
        let h0 = momentum_hessian(&mu, &x.angular_velocity[k], &c.j, h, -1.0);
        let mut b = hs.node[k + 1].fixed_view_mut::<3, 3>(ANG, ANG);
        b += h1;
        let mut b = hs.node[k].fixed_view_mut::<3, 3>(ANG, ANG);
        b -= h0;
        add_rotation_hessian(&mut hs, x, k, &block3(yk, R_ROT));
        // Velocity: −(h/m) μᵀ R_k cay(δ) e3 F(u).
        let mu = block3(yk, R_VEL);
        let rk = x.rotation[k];
        let thrust = c.thrust_row().dot(&x.controls[k]);
        let att = second_order_in_attitude(|s| -(h / c.m) * thrust * mu.dot(&(rk * s * e3)));
        let mut b = hs.node[k].fixed_view_mut::<3, 3>(ATT, ATT);
        b += att;
        let lever = (rk * hat(&e3)).transpose() * mu * (h / c.m);
        for col in 0..4 {
            for i in 0..3 {
                hs.cross[k][(col, ATT + i)] += lever[i] * c.thrust_row()[col];
            }
        }
    }
    // Final attitude: μᵀ vee(R_N cay(δ)).
    let rn = x.rotation[n];
    let mu = block3(&y.terminal, ATT);
    let att = second_order_in_attitude(|s| mu.dot(&vee(&(rn * s))));
    let mut b = hs.node[n].fixed_view_mut::<3, 3>(ATT, ATT);
    b += att;
    // Obstacles and corridor balls: −z ∇²g on p.
    for (row, z) in obstacles.iter().zip(&y.obstacles) {
        let mut b = hs.node[row.node].fixed_view_mut::<3, 3>(POS, POS);
        b -= row.hessian * *z;
    }
    match objective {
        Objective::Energy => {
            for r in &mut hs.control {
                *r += ControlMatrix::identity() * (2.0 * h);
            }
        }
        Objective::Angvel => {
            for node in &mut hs.node {
                let mut b = node.fixed_view_mut::<3, 3>(ANG, ANG);
                b += Matrix3::identity() * (2.0 * h);
            }
        }
    }
    hs
}

/// Constants of the linearized constraints: F_k, T and the obstacle values (the residuals at x, or
/// for a second-order correction those at x ⊕ d minus their linear prediction).
struct Offsets {
    /// The initial conditions: the QP's x_0 is their negation.
    initial: StateVector,
    steps: Vec<StateVector>,
    terminal: StateVector,
    obstacles: Vec<f64>,
}

impl Offsets {
    /// ℓ1 norm θ of the violation these residuals show: equalities, end conditions, rows.
    fn l1_violation(&self) -> f64 {
        self.equality_l1() + self.obstacles.iter().map(|g| (-g).max(0.0)).sum::<f64>()
    }

    /// ℓ1 norm of the equality residuals alone: initial, terminal and step conditions.
    fn equality_l1(&self) -> f64 {
        self.initial.abs().sum()
            + self.terminal.abs().sum()
            + self.steps.iter().map(|r| r.abs().sum()).sum::<f64>()
    }
}

/// The stage-wise QP of one iteration, with the explicit dynamics dx_{k+1} = −E⁻¹(A dx + B du + F)
/// and the rotation coupling δ_kᵀM δ_{k+1} rewritten through them (exact on the QP's feasible set).
/// With `elastic`, the obstacle and corridor rows may be violated at that cost per unit (the bounds
/// stay hard). Also returns E_k⁻¹ for recovering the multipliers.
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn build_qp(
    problem: &So3xr3Problem,
    c: &Constants,
    x: &DiscreteTrajectory,
    lin: &Linearization,
    hess: &Hessian,
    offsets: &Offsets,
    gradient: &(Vec<StateVector>, Vec<ControlVector>),
    regularization: f64,
    elastic: Option<f64>,
    inversion: StepInversion,
) -> (OcpQp, Vec<StateMatrix>) {
    let n = problem.phases;
    let mut stages = Vec::with_capacity(n);
    let mut e_inv = Vec::with_capacity(n);
    let mut rows_at: Vec<Vec<Row>> = vec![Vec::new(); n + 1];
    for (row, value) in lin.obstacles.iter().zip(&offsets.obstacles) {
        let mut gx = StateVector::zeros();
        gx.fixed_rows_mut::<3>(POS).copy_from(&row.gradient);
        rows_at[row.node].push(Row {
            constant: *value,
            x: gx,
            u: ControlVector::zeros(),
            elastic,
        });
    }
    for (k, (s, rows)) in lin.steps.iter().zip(&mut rows_at).enumerate() {
        let blocks = match inversion {
            StepInversion::Blocks => StepInverse::of(c, s),
            StepInversion::Lu => None,
        };
        let (inv, a, b, cc) = match blocks {
            Some(si) => (
                si.apply(&StateMatrix::identity()),
                si.apply_signed(&s.a, -1.0),
                si.apply_signed(&s.b, -1.0),
                si.apply_signed(&offsets.steps[k], -1.0),
            ),
            None => {
                let inv = s.e.try_inverse().unwrap_or_else(StateMatrix::identity);
                (inv, -inv * s.a, -inv * s.b, -inv * offsets.steps[k])
            }
        };
        let mut st = Stage::new(a, b, cc);
        st.rows.reserve_exact(8 + rows.len());
        // M (the coupling, nonzero only on δ_k × δ_{k+1}) times the rows of a, b, c that give
        // δ_{k+1}: 3×3 blocks added to the attitude rows, then columns (the same sums as with
        // zero-padded 12×12 products, without forming them).
        let m = &hess.coupling[k];
        let ma = m * a.fixed_rows::<3>(ATT);
        let mb = m * b.fixed_rows::<3>(ATT);
        let mc = m * cc.fixed_rows::<3>(ATT);
        st.q_xx = hess.node[k];
        let mut rows_att = st.q_xx.fixed_rows_mut::<3>(ATT);
        rows_att += ma;
        let mut columns_att = st.q_xx.fixed_columns_mut::<3>(ATT);
        columns_att += ma.transpose();
        st.q_ux = hess.cross[k];
        let mut columns_att = st.q_ux.fixed_columns_mut::<3>(ATT);
        columns_att += mb.transpose();
        st.q_uu = hess.control[k];
        for i in 0..ocp_qp::NU {
            st.q_uu[(i, i)] += regularization;
        }
        if k > 0 {
            for i in 0..ocp_qp::NX {
                st.q_xx[(i, i)] += regularization;
            }
        }
        st.q_x = gradient.0[k];
        let mut rows_att = st.q_x.fixed_rows_mut::<3>(ATT);
        rows_att += mc;
        st.q_u = gradient.1[k];
        for i in 0..4 {
            let unit = ControlVector::ith(i, 1.0);
            st.rows.push(Row::hard(
                x.controls[k][i] - c.lo,
                StateVector::zeros(),
                unit,
            ));
            st.rows.push(Row::hard(
                c.hi - x.controls[k][i],
                StateVector::zeros(),
                -unit,
            ));
        }
        st.rows.append(rows);
        stages.push(st);
        e_inv.push(inv);
    }
    let c_inv = lin
        .terminal_jacobian
        .try_inverse()
        .unwrap_or_else(StateMatrix::identity);
    let qp = OcpQp {
        stages,
        final_xx: hess.node[n] + StateMatrix::identity() * regularization,
        final_x: gradient.0[n],
        final_rows: Vec::new(),
        initial: -offsets.initial,
        terminal: Some(-c_inv * offsets.terminal),
    };
    (qp, e_inv)
}

/// The SQP step and the multipliers its QP gives.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn recover(
    problem: &So3xr3Problem,
    lin: &Linearization,
    hess: &Hessian,
    e_inv: &[StateMatrix],
    sol: &ocp_qp::OcpSolution,
) -> (Direction, Multipliers) {
    let n = problem.phases;
    let mut y = Multipliers::zeros(n, lin.obstacles.len());
    for (k, inv) in e_inv.iter().enumerate().take(n) {
        // π of the rewritten QP plus Mᵀδ_k is the multiplier of the original dynamics rows.
        let mut pi = sol.costate[k];
        let correction = hess.coupling[k].transpose() * block3(&sol.x[k], ATT);
        for i in 0..3 {
            pi[ATT + i] += correction[i];
        }
        // −E⁻ᵀπ by columns of E⁻¹, summed in the order the transposed product sums them.
        y.steps[k] =
            StateVector::from_fn(|i, _| -(0..12).fold(0.0, |acc, l| acc + inv[(l, i)] * pi[l]));
        let lam = &sol.row_multipliers[k];
        for i in 0..4 {
            y.lower[k][i] = lam.get(2 * i).copied().unwrap_or(0.0);
            y.upper[k][i] = lam.get(2 * i + 1).copied().unwrap_or(0.0);
        }
    }
    let c_inv_t = lin
        .terminal_jacobian
        .try_inverse()
        .unwrap_or_else(StateMatrix::identity)
        .transpose();
    y.terminal = c_inv_t * sol.terminal_multiplier;
    let mut seen = vec![8usize; n + 1];
    for (i, row) in lin.obstacles.iter().enumerate() {
        y.obstacles[i] = sol.row_multipliers[row.node][seen[row.node]];
        seen[row.node] += 1;
    }
    (
        Direction {
            x: sol.x.clone(),
            u: sol.u.clone(),
        },
        y,
    )
}

/// The KKT residual at x with multipliers y: scaled stationarity (IPOPT's s_d with s_max = 100),
/// primal infeasibility and complementarity, in the ∞-norm.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn kkt_residual(
    problem: &So3xr3Problem,
    c: &Constants,
    x: &DiscreteTrajectory,
    lin: &Linearization,
    y: &Multipliers,
    gradient: &(Vec<StateVector>, Vec<ControlVector>),
) -> KktResidual {
    let n = problem.phases;
    let stationarity = scaled_stationarity(problem, lin, y, gradient);
    let mut primal = lin.terminal.amax().max(initial_residual(problem, x).amax());
    for s in &lin.steps {
        primal = primal.max(s.residual.amax());
    }
    let mut complementarity = 0.0f64;
    for (row, z) in lin.obstacles.iter().zip(&y.obstacles) {
        primal = primal.max(-row.value);
        complementarity = complementarity.max((z * row.value).abs());
    }
    for k in 0..n {
        for i in 0..4 {
            let u = x.controls[k][i];
            primal = primal.max(c.lo - u).max(u - c.hi);
            complementarity = complementarity
                .max((y.lower[k][i] * (u - c.lo)).abs())
                .max((y.upper[k][i] * (c.hi - u)).abs());
        }
    }
    KktResidual {
        total: stationarity.max(primal).max(complementarity),
        primal,
        stationarity,
    }
}

/// The parts of [`kkt_residual`] its callers use.
struct KktResidual {
    /// The largest of the three.
    total: f64,
    /// Primal infeasibility.
    primal: f64,
    /// Scaled stationarity ([`scaled_stationarity`]).
    stationarity: f64,
}

/// |∇f + Jᵀy|∞ over the free variables, scaled as IPOPT's s_d (s_max = 100).
fn scaled_stationarity(
    problem: &So3xr3Problem,
    lin: &Linearization,
    y: &Multipliers,
    gradient: &(Vec<StateVector>, Vec<ControlVector>),
) -> f64 {
    let n = problem.phases;
    let mut gx = gradient.0.clone();
    let mut gu = gradient.1.clone();
    for k in 0..n {
        let s = &lin.steps[k];
        gx[k] += s.a.transpose() * y.steps[k];
        gx[k + 1] += s.e.transpose() * y.steps[k];
        gu[k] += s.b.transpose() * y.steps[k] - y.lower[k] + y.upper[k];
    }
    gx[n] += lin.terminal_jacobian.transpose() * y.terminal;
    for (row, z) in lin.obstacles.iter().zip(&y.obstacles) {
        let mut b = gx[row.node].fixed_rows_mut::<3>(POS);
        b -= row.gradient * *z;
    }
    let mut stationarity = 0.0f64;
    for g in &gx[1..] {
        stationarity = stationarity.max(g.amax());
    }
    for g in &gu {
        stationarity = stationarity.max(g.amax());
    }
    let s_d = (y.mean_magnitude().max(100.0)) / 100.0;
    stationarity / s_d
}

/// Solves the QP, growing the regularization δ until the Riccati recursion finds the Hessian positive
/// definite on the dynamics' null space, as IPOPT corrects the inertia: δ = `first` (0: the exact
/// Hessian), then a third of the previous iteration's δ (`last`; 1e-4 if none), then ×8 per failure.
/// Returns the solution, E⁻¹ and the δ used.
#[allow(clippy::too_many_arguments)]
fn solve_regularized(
    problem: &So3xr3Problem,
    c: &Constants,
    x: &DiscreteTrajectory,
    lin: &Linearization,
    hess: &Hessian,
    offsets: &Offsets,
    gradient: &(Vec<StateVector>, Vec<ControlVector>),
    (first, last): (f64, f64),
    elastic: Option<f64>,
    settings: &IpmSettings,
) -> Result<(ocp_qp::OcpSolution, Vec<StateMatrix>, f64), RiccatiError> {
    let mut delta = first;
    loop {
        let (qp, e_inv) = build_qp(
            problem,
            c,
            x,
            lin,
            hess,
            offsets,
            gradient,
            delta,
            elastic,
            StepInversion::Lu,
        );
        match ocp_qp::solve(&qp, settings) {
            Ok(sol) => return Ok((sol, e_inv, delta)),
            Err(RiccatiError::Indefinite { .. }) if delta < 1e8 => {
                delta = next_regularization(delta, last);
            }
            Err(e) => return Err(e),
        }
    }
}

/// The δ to try after δ failed the inertia check (IPOPT's rule): from the exact Hessian, a third of
/// the last iteration's δ (`last`; 1e-4 if none), otherwise ×8.
fn next_regularization(delta: f64, last: f64) -> f64 {
    match (delta == 0.0, last > 0.0) {
        (true, true) => (last / 3.0).max(1e-8),
        (true, false) => 1e-4,
        (false, _) => delta * 8.0,
    }
}

/// `x` (in the so3xr3 convention) in the form the solver iterates on, with its controls clipped
/// into their bounds.
fn start_of(c: &Constants, x: &DiscreteTrajectory) -> DiscreteTrajectory {
    let mut x = match c.form {
        GroupTranscription::So3xr3 => x.clone(),
        GroupTranscription::Thesis { .. } => so3xr3_to_thesis(x),
    };
    for u in &mut x.controls {
        *u = u.map(|v| v.clamp(c.lo, c.hi));
    }
    x
}

/// Initial multipliers of the equality constraints by least squares, min |∇f + Jᵀy|, as IPOPT
/// computes them: the multipliers of the QP min ∇fᵀd + ½|d|² s.t. J d = 0 (one Riccati solve, no
/// rows). They give the first QP the constraints' curvature; like IPOPT, estimates larger than 1000
/// are dropped (zero multipliers instead).
fn least_squares_multipliers(
    problem: &So3xr3Problem,
    c: &Constants,
    x: &DiscreteTrajectory,
    objective: Objective,
    settings: &IpmSettings,
) -> Option<Multipliers> {
    let n = problem.phases;
    let mut lin = linearize(problem, c, x);
    let rows = lin.obstacles.len();
    lin.obstacles.clear();
    let gradient = objective_gradient(objective, c.h, x);
    let hess = Hessian {
        node: vec![StateMatrix::identity(); n + 1],
        cross: vec![CrossMatrix::zeros(); n],
        control: vec![ControlMatrix::identity(); n],
        coupling: vec![Matrix3::zeros(); n],
    };
    let offsets = Offsets {
        initial: StateVector::zeros(),
        steps: vec![StateVector::zeros(); n],
        terminal: StateVector::zeros(),
        obstacles: Vec::new(),
    };
    let (mut qp, e_inv) = build_qp(
        problem,
        c,
        x,
        &lin,
        &hess,
        &offsets,
        &gradient,
        0.0,
        None,
        StepInversion::Lu,
    );
    for st in &mut qp.stages {
        st.rows.clear();
    }
    let sol = ocp_qp::solve(&qp, settings).ok()?;
    let (_, mut y) = recover(problem, &lin, &hess, &e_inv, &sol);
    y.obstacles = vec![0.0; rows];
    (y.largest() <= 1e3).then_some(y)
}

/// Solves `problem` from the initial guess `initial` (which need not satisfy any constraint) by
/// `settings.method`. With the interior point and its SQP fallback, the iterations of both are
/// reported (the interior point's first, marked).
pub fn solve(
    problem: &So3xr3Problem,
    objective: Objective,
    initial: &DiscreteTrajectory,
    settings: &GroupSqpSettings,
) -> GroupSqpResult {
    // A guess that already satisfies every constraint (a previous solution) is refined by the SQP:
    // near a solution its QPs settle in a few iterations, where the interior point would first
    // move into the interior at its initial barrier and come back.
    if settings.method == GroupMethod::Sqp || is_feasible(problem, settings, initial) {
        return solve_sqp(problem, objective, initial, settings);
    }
    let r = interior::solve(problem, objective, initial, settings);
    if r.status == SqpStatus::Solved {
        return r;
    }
    let mut fallback = solve_sqp(problem, objective, initial, settings);
    let mut iterations = r.iterations;
    iterations.append(&mut fallback.iterations);
    fallback.iterations = iterations;
    fallback.qp_solves += r.qp_solves;
    fallback.qp_iterations += r.qp_iterations;
    fallback
}

/// Whether `x` satisfies the equalities, the rows and the bounds to within
/// [`FEASIBLE_GUESS_TOLERANCE`].
fn is_feasible(
    problem: &So3xr3Problem,
    settings: &GroupSqpSettings,
    x: &DiscreteTrajectory,
) -> bool {
    let c = Constants::of(problem, settings.transcription);
    let tol = FEASIBLE_GUESS_TOLERANCE;
    let within_bounds = x
        .controls
        .iter()
        .flat_map(|u| u.iter())
        .all(|u| *u >= c.lo - tol && *u <= c.hi + tol);
    let r = residuals(problem, &c, &start_of(&c, x));
    within_bounds
        && r.initial.amax() <= tol
        && r.terminal.amax() <= tol
        && r.steps.iter().all(|s| s.amax() <= tol)
        && r.obstacles.iter().all(|g| *g >= -tol)
}

/// The largest violation of a guess that [`solve`] treats as feasible.
const FEASIBLE_GUESS_TOLERANCE: f64 = 1e-6;

/// [`solve`] by sequential quadratic programming.
fn solve_sqp(
    problem: &So3xr3Problem,
    objective: Objective,
    initial: &DiscreteTrajectory,
    settings: &GroupSqpSettings,
) -> GroupSqpResult {
    let n = problem.phases;
    let c = Constants::of(problem, settings.transcription);
    let mut x = start_of(&c, initial);
    let rows = obstacle_rows(problem, &x).len();
    let mut y = least_squares_multipliers(problem, &c, &x, objective, &settings.qp)
        .unwrap_or_else(|| Multipliers::zeros(n, rows));
    let mut penalty = 1.0f64;
    let mut last_delta = 0.0f64;
    // δ of the retry when the exact Hessian's step is too short (see below).
    let mut proximal = 1e-4f64;
    let mut iterations = Vec::new();
    let mut qp_solves = 0u32;
    let mut qp_iterations = 0u32;
    let mut status = SqpStatus::MaxIterations;
    let mut kkt = f64::INFINITY;
    let mut history = std::collections::VecDeque::new();
    let mut qp_error = None;
    // The violations θ of the consecutive elastic iterations up to now.
    let mut elastic_thetas: Vec<f64> = Vec::new();
    // The elastic weight, kept from one elastic QP to the next (raised only when a step leaves the
    // rows' linearized violation almost as it was): letting it follow the multipliers, which sit at
    // the weight in elastic mode, made it grow fivefold per iteration.
    let mut elastic_weight: Option<f64> = None;
    'major: for _ in 0..settings.max_iterations {
        let lin = linearize(problem, &c, &x);
        let gradient = objective_gradient(objective, c.h, &x);
        let KktResidual {
            total: residual,
            primal,
            ..
        } = kkt_residual(problem, &c, &x, &lin, &y, &gradient);
        kkt = residual;
        let f = problem.objective(&x, objective);
        if kkt <= settings.tolerance
            && primal <= settings.feasibility_tolerance.min(settings.tolerance)
        {
            status = SqpStatus::Solved;
            break;
        }
        let hess = hessian(problem, &c, objective, &x, &y, &lin.obstacles);
        let offsets = Offsets {
            initial: initial_residual(problem, &x),
            steps: lin.steps.iter().map(|s| s.residual).collect(),
            terminal: lin.terminal,
            obstacles: lin.obstacles.iter().map(|r| r.value).collect(),
        };
        let theta = offsets.l1_violation();
        // The exact Hessian first; if its step is cut below a tenth by the line search — a QP
        // convex only through the barrier terms, whose step is poor — once more regularized.
        let mut first = 0.0;
        // Elastic mode (SL1QP, Fletcher): when the linearized obstacle and corridor rows cannot all
        // hold with the bounds and the fixed final state, they may be violated at the cost of the
        // merit's penalty per unit (at least 100), so the QP models the ℓ1 merit and its step still
        // reduces it.
        let mut elastic: Option<f64> = None;
        // The penalty may fall back towards what the multipliers need (halving per iteration): one
        // inflated by a transient multiplier spike would otherwise let the line search accept only
        // tiny steps for the rest of the solve.
        penalty = (0.5 * penalty).max(1.0);
        let (sol, delta, accepted, alpha, soc, y_qp) = loop {
            let solved = solve_regularized(
                problem,
                &c,
                &x,
                &lin,
                &hess,
                &offsets,
                &gradient,
                (first, last_delta),
                elastic,
                &settings.qp,
            );
            qp_solves += 1;
            let (sol, e_inv, delta) = match solved {
                Ok(s) => s,
                Err(RiccatiError::NotConverged { .. } | RiccatiError::Unreachable)
                    if elastic.is_none() && !lin.obstacles.is_empty() =>
                {
                    elastic = Some(*elastic_weight.get_or_insert(penalty.max(100.0)));
                    continue;
                }
                Err(e) => {
                    status = SqpStatus::QpFailed;
                    qp_error = Some(e);
                    break 'major;
                }
            };
            qp_iterations += sol.iterations;
            last_delta = delta;
            let (d, y_qp) = recover(problem, &lin, &hess, &e_inv, &sol);
            penalty = penalty.max(1.1 * y_qp.largest() + 1e-3);
            // Merit φ = f + ν θ and its directional derivative along d (which satisfies the
            // linearization, the elastic rows up to their t).
            let merit = f + penalty * theta;
            // Nonmonotone reference for full steps (Grippo, Lampariello & Lucidi 1986): the largest merit
            // of the last few iterates, so a full step hit by the Maratos effect is not cut back.
            let reference = history
                .iter()
                .map(|(fh, th): &(f64, f64)| fh + penalty * th)
                .fold(merit, f64::max);
            // In elastic mode the linearized rows keep a violation of at most Σ t.
            let kept: f64 = sol.elastic_slacks.iter().flatten().sum();
            if let Some(nu) = elastic {
                let rows: f64 = offsets.obstacles.iter().map(|g| (-g).max(0.0)).sum();
                if kept > 0.9 * rows {
                    elastic_weight = Some((nu * 10.0).min(1e8));
                }
            }
            let mut slope = -penalty * (theta - kept);
            for (g, dx) in gradient.0.iter().zip(&d.x) {
                slope += g.dot(dx);
            }
            for (g, du) in gradient.1.iter().zip(&d.u) {
                slope += g.dot(du);
            }
            let merit_of = |t: &DiscreteTrajectory, at: &Offsets| {
                problem.objective(t, objective) + penalty * at.l1_violation()
            };
            let merit_at = |t: &DiscreteTrajectory| merit_of(t, &residuals(problem, &c, t));
            // Decreases below the merit's rounding error count as decreases: at a solution the step and
            // the predicted decrease are at the level of rounding.
            let noise = 1e-13 * merit.abs().max(1.0);
            let mut alpha = 1.0;
            let mut accepted: Option<DiscreteTrajectory> = None;
            let mut soc = false;
            let trial = retract(&x, &d, 1.0);
            let at_trial = residuals(problem, &c, &trial);
            if merit_of(&trial, &at_trial) <= reference + settings.armijo * slope + noise {
                accepted = Some(trial);
            } else {
                // Second-order correction: the constraints at x ⊕ d minus their linear prediction.
                let corr = Offsets {
                    initial: at_trial.initial - d.x[0],
                    steps: (0..n)
                        .map(|k| {
                            let s = &lin.steps[k];
                            at_trial.steps[k] - s.a * d.x[k] - s.b * d.u[k] - s.e * d.x[k + 1]
                        })
                        .collect(),
                    terminal: at_trial.terminal - lin.terminal_jacobian * d.x[n],
                    obstacles: lin
                        .obstacles
                        .iter()
                        .zip(&at_trial.obstacles)
                        .map(|(row, g)| g - row.gradient.dot(&block3(&d.x[row.node], POS)))
                        .collect(),
                };
                let corrected = solve_regularized(
                    problem,
                    &c,
                    &x,
                    &lin,
                    &hess,
                    &corr,
                    &gradient,
                    (delta, delta),
                    elastic,
                    &settings.qp,
                );
                qp_solves += 1;
                if let Ok((sol2, _, _)) = corrected {
                    qp_iterations += sol2.iterations;
                    let d2 = Direction {
                        x: sol2.x,
                        u: sol2.u,
                    };
                    let trial2 = retract(&x, &d2, 1.0);
                    if merit_at(&trial2) <= reference + settings.armijo * slope + noise {
                        accepted = Some(trial2);
                        soc = true;
                    }
                }
                if accepted.is_none() {
                    alpha = 0.5;
                    while alpha >= settings.min_step {
                        let t = retract(&x, &d, alpha);
                        if merit_at(&t) <= merit + settings.armijo * alpha * slope + noise {
                            accepted = Some(t);
                            break;
                        }
                        alpha *= 0.5;
                    }
                }
            }
            if delta == 0.0 && first == 0.0 && accepted.as_ref().is_none_or(|_| alpha < 0.1) {
                first = proximal.max(last_delta);
                continue;
            }
            if first > 0.0 {
                // Levenberg–Marquardt-like: a proximal δ that gave a full step is relaxed, one that
                // did not is stiffened, so degenerate problems (controls without cost) still
                // converge fast once near the solution.
                proximal = if accepted.is_some() && alpha >= 1.0 {
                    (first / 3.0).max(1e-10)
                } else {
                    first * 8.0
                };
            }
            break (sol, delta, accepted, alpha, soc, y_qp);
        };
        iterations.push(SqpIteration {
            objective: f,
            constraint_violation: primal,
            kkt_residual: kkt,
            step: if accepted.is_some() { alpha } else { 0.0 },
            qp_iterations: sol.iterations,
            second_order_correction: soc,
            elastic: elastic.is_some(),
            regularization: delta,
            interior_point: false,
        });
        let Some(next) = accepted else {
            // In elastic mode a step the merit refuses means the violation cannot fall further here.
            status = if elastic.is_some() {
                SqpStatus::Infeasible
            } else {
                SqpStatus::LineSearchFailed
            };
            break;
        };
        // Locally infeasible: elastic for the last six iterations and the violation no longer falls.
        if elastic.is_some() {
            elastic_thetas.push(theta);
        } else {
            elastic_thetas.clear();
        }
        let recent = &elastic_thetas[elastic_thetas.len().saturating_sub(6)..];
        if recent.len() == 6 && recent[5] >= 0.999 * recent[0] {
            status = SqpStatus::Infeasible;
            x = next;
            break;
        }
        history.push_back((f, theta));
        if history.len() > settings.nonmonotone_memory {
            history.pop_front();
        }
        x = next;
        // The QP's multipliers in full: they do not depend on the step length along d.
        y = y_qp;
    }
    let (constraint_violation, x) = match c.form {
        GroupTranscription::So3xr3 => (flat_violation(problem, &x), x),
        GroupTranscription::Thesis { .. } => {
            let lin = linearize(problem, &c, &x);
            let gradient = objective_gradient(objective, c.h, &x);
            let primal = kkt_residual(problem, &c, &x, &lin, &y, &gradient).primal;
            (primal, thesis_to_so3xr3(c.h, &x))
        }
    };
    GroupSqpResult {
        status,
        objective: problem.objective(&x, objective),
        constraint_violation,
        kkt_residual: kkt,
        trajectory: x,
        iterations,
        qp_solves,
        qp_iterations,
        qp_error,
    }
}

/// The spheres' scales of [`solve_by_continuation`] as `kestrel dmoc` and the benchmarks use it:
/// 1 % of the radius first, then full size. Of the 100 problems of `bench dmoc --random`, 5 % as
/// the first stage left one (seed 69) at a local optimum 0.026 % above IPOPT's; 1 % and 2 % reach
/// IPOPT's optimum or a better one on all 100 at the same cost, and 30 % is worse on 8.
pub const CONTINUATION_SCALES: [f64; 2] = [0.01, 1.0];

/// Stages inserted halfway when a continuation stage fails, before the direct solve is tried.
const MAX_CONTINUATION_HALVINGS: usize = 4;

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
