//! The stage-wise quadratic programs of DMOC on the group — 12 states (attitude increment, position,
//! angular velocity, velocity) and 4 rotor controls per stage, fixed at compile time — solved by a primal-dual
//! interior-point method (Mehrotra's predictor–corrector) whose Newton systems are solved by a Riccati
//! recursion, in O(N) per iteration instead of a sparse LDLᵀ of the whole KKT matrix (the approach of
//! HPIPM: Frison & Diehl, "HPIPM: a high-performance quadratic programming framework for model
//! predictive control", 2020). No Rust crate solves these QPs, so this one is written by hand.
//!
//!   min Σₖ ½ xₖᵀQₖxₖ + uₖᵀSₖxₖ + ½ uₖᵀRₖuₖ + qₖᵀxₖ + rₖᵀuₖ  +  ½ x_NᵀQ_N x_N + q_Nᵀx_N
//!   s.t. x₀ = x̄₀,  xₖ₊₁ = Aₖxₖ + Bₖuₖ + cₖ,  x_N = x̄_N (optional),  rows: d + aᵀxₖ + bᵀuₖ ≥ 0.
//!
//! The fixed final state is handled exactly by a terminal multiplier ν: the backward recursion carries
//! the value function's gradient as an affine function of ν and the forward pass gives x_N as one, so ν
//! solves one NX×NX system per factorization. The Riccati recursion also checks the inertia: it needs
//! Rₖ + BₖᵀPₖ₊₁Bₖ positive definite at every stage (the Hessian positive definite on the null space of
//! the dynamics), and reports the first stage where it is not, so the caller can regularize.

use nalgebra::{Cholesky, SMatrix, SVector};

use super::stage_kernels::{Cholesky4, mul_add, tr_mul_add};

/// State dimension (attitude increment, position, angular velocity, velocity).
pub const NX: usize = 12;
/// Control dimension (four rotors).
pub const NU: usize = 4;

pub type StateVector = SVector<f64, NX>;
pub type ControlVector = SVector<f64, NU>;
pub type StateMatrix = SMatrix<f64, NX, NX>;
pub type ControlMatrix = SMatrix<f64, NU, NU>;
/// ∂x/∂u shaped (NX × NU).
pub type InputMatrix = SMatrix<f64, NX, NU>;
/// The u–x cross block of the Hessian (NU × NX).
pub type CrossMatrix = SMatrix<f64, NU, NX>;

/// One inequality row of a stage, feasible when `constant + x·xₖ + u·uₖ ≥ 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub constant: f64,
    pub x: StateVector,
    pub u: ControlVector,
    /// Elastic weight ν: the row may be violated by t ≥ 0 at the cost ν t (so it is never
    /// infeasible; its multiplier stays below ν). `None`: a hard row.
    pub elastic: Option<f64>,
}

impl Row {
    /// A hard row `constant + x·xₖ + u·uₖ ≥ 0`.
    pub fn hard(constant: f64, x: StateVector, u: ControlVector) -> Self {
        Self {
            constant,
            x,
            u,
            elastic: None,
        }
    }
}

/// Stage k < N: its cost, dynamics to k + 1 and rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    pub q_xx: StateMatrix,
    pub q_ux: CrossMatrix,
    pub q_uu: ControlMatrix,
    pub q_x: StateVector,
    pub q_u: ControlVector,
    pub a: StateMatrix,
    pub b: InputMatrix,
    pub c: StateVector,
    pub rows: Vec<Row>,
}

impl Stage {
    /// A stage with zero cost, the given dynamics and no rows.
    pub fn new(a: StateMatrix, b: InputMatrix, c: StateVector) -> Self {
        Self {
            q_xx: StateMatrix::zeros(),
            q_ux: CrossMatrix::zeros(),
            q_uu: ControlMatrix::zeros(),
            q_x: StateVector::zeros(),
            q_u: ControlVector::zeros(),
            a,
            b,
            c,
            rows: Vec::new(),
        }
    }
}

/// The QP: N stages, the final cost and rows (on x_N; their `u` parts must be zero), the initial state
/// and optionally a fixed final state.
#[derive(Debug, Clone, PartialEq)]
pub struct OcpQp {
    pub stages: Vec<Stage>,
    pub final_xx: StateMatrix,
    pub final_x: StateVector,
    pub final_rows: Vec<Row>,
    pub initial: StateVector,
    pub terminal: Option<StateVector>,
}

/// Interior-point settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IpmSettings {
    /// Tolerance on the stationarity (relative to the largest multiplier, when that exceeds 1), the
    /// dynamics and row residuals and every complementarity product. Default 1e-9.
    pub tolerance: f64,
    /// Iterations. Default 60.
    pub max_iterations: u32,
    /// One step of iterative refinement per Newton direction once the mean complementarity gap is
    /// below this: the barrier weights of the active rows (λ/s) then grow large enough to cost
    /// digits. Default 1e-4.
    pub refine_below_gap: f64,
    /// When the iterations run out, the best iterate is still returned if its residual is below
    /// this (an inexact but useful QP step, as IPOPT's "acceptable" level). Default 1e-6.
    pub acceptable_tolerance: f64,
    /// Fraction of the step to the boundary. Default 0.995.
    pub boundary_fraction: f64,
    /// Weight ρ of the exact penalty ρ/2 |x_N − x̄_N|² added with a fixed final state: it leaves the
    /// solution unchanged and makes the free-final-state recursion well posed. Default 1e3.
    pub terminal_penalty: f64,
}

impl Default for IpmSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-9,
            max_iterations: 60,
            refine_below_gap: 1e-4,
            acceptable_tolerance: 1e-6,
            boundary_fraction: 0.995,
            terminal_penalty: 1e3,
        }
    }
}

/// The solution with its multipliers, in the convention L = cost + Σ πₖᵀ(Aₖxₖ + Bₖuₖ + cₖ − xₖ₊₁)
/// + νᵀ(x_N − x̄_N) − Σ λ·row.
#[derive(Debug, Clone, PartialEq)]
pub struct OcpSolution {
    pub x: Vec<StateVector>,
    pub u: Vec<ControlVector>,
    /// πₖ multiplies the dynamics from stage k to k + 1 (N entries).
    pub costate: Vec<StateVector>,
    /// ν, zero without a fixed final state.
    pub terminal_multiplier: StateVector,
    /// λ per row, stage by stage, the final rows last.
    pub row_multipliers: Vec<Vec<f64>>,
    /// The violation t of each row (zero for hard rows), in the same layout.
    pub elastic_slacks: Vec<Vec<f64>>,
    pub iterations: u32,
}

/// Why a QP was not solved.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    #[error("the Hessian is not positive definite on the dynamics' null space at stage {stage}")]
    Indefinite { stage: usize },
    #[error("the fixed final state is not reachable (singular terminal system)")]
    Unreachable,
    #[error(
        "the interior point did not converge in {iterations} iterations (residual {residual:.1e})"
    )]
    NotConverged { iterations: u32, residual: f64 },
}

/// The factorized Newton system of one interior-point iteration.
struct Factorization {
    /// Value-function Hessians P₀…P_N.
    p: Vec<StateMatrix>,
    /// Cholesky factors of Rₖ + BₖᵀPₖ₊₁Bₖ.
    chol: Vec<Cholesky4>,
    /// Feedback gains K and Ŝ = S + BᵀPA.
    gain: Vec<CrossMatrix>,
    s_hat: Vec<CrossMatrix>,
    /// Sensitivities to ν: Σₖ of the value gradient and the feedforward's K_ν,k.
    sigma: Vec<StateMatrix>,
    k_sigma: Vec<SMatrix<f64, NU, NX>>,
    /// Cholesky factor of −∂x_N/∂ν = Σₖ (BₖᵀΣₖ₊₁)ᵀ R̂ₖ⁻¹ (BₖᵀΣₖ₊₁) (a controllability Gramian,
    /// positive definite when the final state is reachable), with a fixed final state.
    terminal: Option<Cholesky<f64, nalgebra::Const<NX>>>,
}

/// The barrier-augmented cost blocks of one stage.
struct Blocks {
    q_xx: StateMatrix,
    q_ux: CrossMatrix,
    q_uu: ControlMatrix,
}

impl Factorization {
    /// Storage for the factorization of a problem with `n` stages, reused by every interior-point
    /// iteration (it is overwritten, not accumulated).
    fn with_stages(n: usize) -> Self {
        Self {
            p: vec![StateMatrix::zeros(); n + 1],
            chol: Vec::with_capacity(n),
            gain: vec![CrossMatrix::zeros(); n],
            s_hat: vec![CrossMatrix::zeros(); n],
            sigma: vec![StateMatrix::zeros(); n + 1],
            k_sigma: vec![SMatrix::<f64, NU, NX>::zeros(); n],
            terminal: None,
        }
    }
}

/// `m` ← (m + mᵀ)/2, in place.
fn symmetrize(m: &mut StateMatrix) {
    for j in 0..NX {
        for i in 0..j {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}

/// Factorizes the Newton system into `f` (sized by [`Factorization::with_stages`] for `qp`).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn factorize(
    qp: &OcpQp,
    blocks: &[Blocks],
    final_xx: &StateMatrix,
    rho: f64,
    f: &mut Factorization,
) -> Result<(), RiccatiError> {
    let n = qp.stages.len();
    f.p[n] = final_xx + StateMatrix::identity() * rho;
    f.sigma[n] = StateMatrix::identity();
    f.chol.clear();
    f.terminal = None;
    let mut gramian = StateMatrix::zeros();
    // Products are formed in place (no temporaries of 12 × 12 copied on return).
    let mut pb = InputMatrix::zeros();
    let mut closed = StateMatrix::zeros();
    let mut p_closed = StateMatrix::zeros();
    let mut z = CrossMatrix::zeros();
    let mut bs = CrossMatrix::zeros();
    for k in (0..n).rev() {
        let st = &qp.stages[k];
        let (p_now, p_next) = f.p.split_at_mut(k + 1);
        let p_next = &p_next[0];
        mul_add(&mut pb, 1.0, p_next, &st.b, 0.0);
        let mut r_hat = blocks[k].q_uu;
        tr_mul_add(&mut r_hat, 1.0, &st.b, &pb, 1.0);
        let sh = &mut f.s_hat[k];
        sh.copy_from(&blocks[k].q_ux);
        tr_mul_add(sh, 1.0, &pb, &st.a, 1.0);
        let r_hat = (r_hat + r_hat.transpose()) * 0.5;
        let c = Cholesky4::new(&r_hat).ok_or(RiccatiError::Indefinite { stage: k })?;
        let kk = &mut f.gain[k];
        kk.copy_from(sh);
        c.solve_negated(kk);
        // Joseph form [I; K]ᵀ H [I; K] + (A + BK)ᵀP(A + BK): positive semi-definite in floating point
        // even when barrier weights of active rows reach 1e12, where Q + AᵀPA − ŜᵀR̂⁻¹Ŝ is not.
        // With Z = S + ½RK, the cross and control terms KᵀS + SᵀK + KᵀRK are KᵀZ + ZᵀK.
        closed.copy_from(&st.a);
        mul_add(&mut closed, 1.0, &st.b, kk, 1.0);
        mul_add(&mut p_closed, 1.0, p_next, &closed, 0.0);
        z.copy_from(&blocks[k].q_ux);
        mul_add(&mut z, 0.5, &blocks[k].q_uu, kk, 1.0);
        let pk = &mut p_now[k];
        pk.copy_from(&blocks[k].q_xx);
        tr_mul_add(pk, 1.0, &closed, &p_closed, 1.0);
        tr_mul_add(pk, 2.0, kk, &z, 1.0);
        symmetrize(pk);
        if qp.terminal.is_some() {
            let (s_now, s_next) = f.sigma.split_at_mut(k + 1);
            tr_mul_add(&mut bs, 1.0, &st.b, &s_next[0], 0.0);
            let ks = &mut f.k_sigma[k];
            ks.copy_from(&bs);
            c.solve_negated(ks);
            tr_mul_add(&mut gramian, -1.0, &bs, ks, 1.0);
            tr_mul_add(&mut s_now[k], 1.0, &closed, &s_next[0], 0.0);
        }
        f.chol.push(c);
    }
    f.chol.reverse();
    if qp.terminal.is_some() {
        let g = (gramian + gramian.transpose()) * 0.5;
        f.terminal = Some(Cholesky::new(g).ok_or(RiccatiError::Unreachable)?);
    }
    Ok(())
}

/// The solution of one equality-constrained LQ problem with the factorized Hessian: gradients g_x, g_u,
/// dynamics offsets c, initial state e₀ and final state e_N. Returns (x, u, π, ν).
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn solve_lq(
    qp: &OcpQp,
    f: &Factorization,
    g_x: &[StateVector],
    g_u: &[ControlVector],
    offsets: &[StateVector],
    e0: &StateVector,
    e_n: Option<StateVector>,
    rho: f64,
) -> (
    Vec<StateVector>,
    Vec<ControlVector>,
    Vec<StateVector>,
    StateVector,
) {
    let n = qp.stages.len();
    let mut pv = vec![StateVector::zeros(); n + 1];
    pv[n] = g_x[n] - e_n.unwrap_or_default() * rho;
    let mut feed = vec![ControlVector::zeros(); n];
    for k in (0..n).rev() {
        let st = &qp.stages[k];
        let mut v = pv[k + 1];
        mul_add(&mut v, 1.0, &f.p[k + 1], &offsets[k], 1.0);
        let mut r_hat = g_u[k];
        tr_mul_add(&mut r_hat, 1.0, &st.b, &v, 1.0);
        f.chol[k].solve_negated(&mut r_hat);
        feed[k] = r_hat;
        let mut q_hat = g_x[k];
        tr_mul_add(&mut q_hat, 1.0, &st.a, &v, 1.0);
        tr_mul_add(&mut q_hat, 1.0, &f.s_hat[k], &feed[k], 1.0);
        pv[k] = q_hat;
    }
    let mut x = vec![StateVector::zeros(); n + 1];
    let mut u = vec![ControlVector::zeros(); n];
    x[0] = *e0;
    forward(qp, f, &feed, offsets, None, &mut x, &mut u);
    let mut nu = StateVector::zeros();
    if let (Some(target), Some(gramian)) = (e_n, &f.terminal) {
        // x_N(ν) = x_N(0) − Gν: solve for the ν that reaches the target, then fly again with it.
        nu = -gramian.solve(&(target - x[n]));
        forward(qp, f, &feed, offsets, Some(&nu), &mut x, &mut u);
    }
    let costate = (1..=n)
        .map(|k| {
            let mut pi = pv[k];
            mul_add(&mut pi, 1.0, &f.p[k], &x[k], 1.0);
            if f.terminal.is_some() {
                mul_add(&mut pi, 1.0, &f.sigma[k], &nu, 1.0);
            }
            pi
        })
        .collect();
    (x, u, costate, nu)
}

/// The forward pass of [`solve_lq`]: uₖ = Kₖxₖ + kₖ (+ K_ν,k ν) and the dynamics, from x₀ as given.
#[inline(always)]
fn forward(
    qp: &OcpQp,
    f: &Factorization,
    feed: &[ControlVector],
    offsets: &[StateVector],
    nu: Option<&StateVector>,
    x: &mut [StateVector],
    u: &mut [ControlVector],
) {
    for (k, st) in qp.stages.iter().enumerate() {
        let mut uk = feed[k];
        mul_add(&mut uk, 1.0, &f.gain[k], &x[k], 1.0);
        if let Some(nu) = nu {
            mul_add(&mut uk, 1.0, &f.k_sigma[k], nu, 1.0);
        }
        u[k] = uk;
        let mut next = offsets[k];
        mul_add(&mut next, 1.0, &st.a, &x[k], 1.0);
        mul_add(&mut next, 1.0, &st.b, &uk, 1.0);
        x[k + 1] = next;
    }
}

/// Whether a row involves the state and the control (bounds on u and rows on x are most rows; their
/// zero parts are skipped in the O(NX²) updates).
fn parts(row: &Row) -> (bool, bool) {
    (
        row.x.iter().any(|v| *v != 0.0),
        row.u.iter().any(|v| *v != 0.0),
    )
}

/// `m` ← `m` + w a bᵀ, skipping the zero entries of b (an obstacle row touches 3 of 12 states).
#[inline(always)]
fn add_outer<const R: usize, const C: usize>(
    m: &mut SMatrix<f64, R, C>,
    w: f64,
    a: &SVector<f64, R>,
    b: &SVector<f64, C>,
) {
    for (j, bj) in b.iter().enumerate() {
        if *bj != 0.0 {
            let scale = w * bj;
            for (o, ai) in m.column_mut(j).iter_mut().zip(a.iter()) {
                *o += ai * scale;
            }
        }
    }
}

/// One number per row of every stage (the final rows last), in one allocation: slacks, multipliers,
/// residuals and their steps, indexed `v[k][i]` like nested vectors without an allocation per stage.
#[derive(Debug, Clone, PartialEq)]
struct PerRow {
    values: Vec<f64>,
    /// Where stage k's rows start in `values`; one more entry for the end.
    start: std::rc::Rc<[usize]>,
}

impl PerRow {
    /// `f(k, i)` for row i of stage k, in the layout `start`.
    fn from_fn(start: &std::rc::Rc<[usize]>, mut f: impl FnMut(usize, usize) -> f64) -> Self {
        let mut values = Vec::with_capacity(start.last().copied().unwrap_or(0));
        for k in 0..start.len().saturating_sub(1) {
            for i in 0..start[k + 1] - start[k] {
                values.push(f(k, i));
            }
        }
        Self {
            values,
            start: start.clone(),
        }
    }

    /// The nested layout of [`OcpSolution`].
    fn to_nested(&self) -> Vec<Vec<f64>> {
        (0..self.start.len() - 1)
            .map(|k| self[k].to_vec())
            .collect()
    }
}

impl std::ops::Index<usize> for PerRow {
    type Output = [f64];
    fn index(&self, k: usize) -> &[f64] {
        &self.values[self.start[k]..self.start[k + 1]]
    }
}

impl std::ops::IndexMut<usize> for PerRow {
    fn index_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.values[self.start[k]..self.start[k + 1]]
    }
}

/// A row's value at (x, u).
fn row_value(row: &Row, x: &StateVector, u: &ControlVector) -> f64 {
    row.constant + row.x.dot(x) + row.u.dot(u)
}

/// Solves `qp` from the zero trajectory.
pub fn solve(qp: &OcpQp, settings: &IpmSettings) -> Result<OcpSolution, RiccatiError> {
    match interior_point(qp, settings, None, None, 0.0)? {
        Outcome::Solved(solution) => Ok(solution),
        Outcome::Direction(_) => unreachable!("only a single step returns a direction"),
    }
}

/// One Newton step of the primal-dual barrier equations of a nonlinear program whose linearization
/// at the current point is `qp` (the QP's zero step is that point): the rows' slacks s and
/// multipliers λ are the program's own, and complementarity aims at sᵢλᵢ = `mu` (the barrier
/// parameter; Wächter & Biegler, "On the implementation of an interior-point filter line-search
/// algorithm for large-scale nonlinear programming", 2006, eq. 11). Rows must be hard.
/// `regularization` δ is added to the Hessian's diagonal at every free state (k > 0) and every
/// control (IPOPT's inertia correction), without copying the QP.
pub fn barrier_direction(
    qp: &OcpQp,
    settings: &IpmSettings,
    slacks: &[Vec<f64>],
    multipliers: &[Vec<f64>],
    mu: f64,
    regularization: f64,
) -> Result<BarrierDirection, RiccatiError> {
    let start = Start {
        slacks,
        multipliers,
    };
    match interior_point(qp, settings, Some(start), Some(mu), regularization)? {
        Outcome::Direction(d) => Ok(d),
        Outcome::Solved(_) => unreachable!("a single step never iterates to a solution"),
    }
}

/// The Newton step of [`barrier_direction`]: the primal step, the new equality multipliers (full
/// values, not increments), and the steps of the rows' slacks and multipliers.
#[derive(Debug, Clone, PartialEq)]
pub struct BarrierDirection {
    pub x: Vec<StateVector>,
    pub u: Vec<ControlVector>,
    pub costate: Vec<StateVector>,
    pub terminal_multiplier: StateVector,
    pub slack_step: Vec<Vec<f64>>,
    pub multiplier_step: Vec<Vec<f64>>,
}

/// The rows' slacks and multipliers to start from (instead of s = max(value, 1), λ = 1).
#[derive(Debug, Clone, Copy)]
struct Start<'a> {
    slacks: &'a [Vec<f64>],
    multipliers: &'a [Vec<f64>],
}

enum Outcome {
    Solved(OcpSolution),
    Direction(BarrierDirection),
}

/// Mehrotra's iterations to a solution, or with `single` = μ one Newton step towards sλ = μ.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn interior_point(
    qp: &OcpQp,
    settings: &IpmSettings,
    start_from: Option<Start>,
    single: Option<f64>,
    delta: f64,
) -> Result<Outcome, RiccatiError> {
    let n = qp.stages.len();
    let rho = if qp.terminal.is_some() {
        settings.terminal_penalty
    } else {
        0.0
    };
    let rows_of = |k: usize| -> &[Row] {
        if k < n {
            &qp.stages[k].rows
        } else {
            &qp.final_rows
        }
    };
    let mut x = vec![StateVector::zeros(); n + 1];
    let mut u = vec![ControlVector::zeros(); n];
    x[0] = qp.initial;
    let mut costate = vec![StateVector::zeros(); n];
    let mut nu = StateVector::zeros();
    let mut fac = Factorization::with_stages(n);
    // The layout of every per-row quantity: stage k's rows start at start[k].
    let start: std::rc::Rc<[usize]> = std::iter::once(0)
        .chain((0..=n).scan(0, |end, k| {
            *end += rows_of(k).len();
            Some(*end)
        }))
        .collect();
    let fits = |v: &[Vec<f64>]| v.len() == n + 1 && (0..=n).all(|k| v[k].len() == rows_of(k).len());
    let given = start_from.filter(|w| fits(w.multipliers) && fits(w.slacks));
    // Slacks and multipliers, row by row: s = max(value, 1), λ = 1, unless given.
    let mut s = PerRow::from_fn(&start, |k, i| match given {
        Some(w) => w.slacks[k][i],
        None => {
            let uk = if k < n { u[k] } else { ControlVector::zeros() };
            row_value(&rows_of(k)[i], &x[k], &uk).max(1.0)
        }
    });
    // Elastic rows (the ℓ1 elastic form of SNOPT's elastic mode): value + t − s = 0 with
    // t ≥ 0 at cost ν t; t's own multiplier w = ν − λ is kept implicit, so 0 < λ < ν.
    let weight_of = |k: usize, i: usize| rows_of(k)[i].elastic;
    let mut t = PerRow::from_fn(&start, |k, i| {
        if rows_of(k)[i].elastic.is_some() {
            1.0
        } else {
            0.0
        }
    });
    let mut lam = PerRow::from_fn(&start, |k, i| match (rows_of(k)[i].elastic, given) {
        (Some(nu), _) => (nu / 2.0).min(1.0),
        (None, Some(w)) => w.multipliers[k][i],
        (None, None) => 1.0,
    });
    // Complementarity pairs: every s λ, and t w for the elastic rows.
    let m: usize = s.values.len()
        + (0..=n)
            .map(|k| rows_of(k).iter().filter(|r| r.elastic.is_some()).count())
            .sum::<usize>();
    let products = |s: &PerRow, t: &PerRow, lam: &PerRow| -> Vec<f64> {
        let mut out = Vec::with_capacity(m);
        for k in 0..=n {
            for i in 0..s[k].len() {
                out.push(s[k][i] * lam[k][i]);
                if let Some(nu) = weight_of(k, i) {
                    out.push(t[k][i] * (nu - lam[k][i]));
                }
            }
        }
        out
    };
    let control = |u: &[ControlVector], k: usize| if k < n { u[k] } else { ControlVector::zeros() };
    // Which parts each row involves, looked up once (every iteration skips the zero parts).
    let row_parts: Vec<Vec<(bool, bool)>> = (0..=n)
        .map(|k| rows_of(k).iter().map(parts).collect())
        .collect();
    let mut residual = f64::INFINITY;
    let mut best: Option<(f64, OcpSolution)> = None;
    for iteration in 0..settings.max_iterations {
        // Residuals of the current iterate.
        let r_p = PerRow::from_fn(&start, |k, i| {
            let uk = control(&u, k);
            row_value(&rows_of(k)[i], &x[k], &uk) + t[k][i] - s[k][i]
        });
        let pairs = products(&s, &t, &lam);
        let gap: f64 = pairs.iter().sum();
        let mu = if m > 0 { gap / m as f64 } else { 0.0 };
        // Termination asks every product sᵢλᵢ (and tᵢwᵢ) to be small, not only their mean.
        let largest_product = pairs.iter().copied().fold(0.0f64, f64::max);
        // Gradient of the cost minus the rows' multipliers, per stage.
        let mut grad_x = vec![StateVector::zeros(); n + 1];
        let mut grad_u = vec![ControlVector::zeros(); n];
        for k in 0..n {
            let st = &qp.stages[k];
            grad_x[k] = st.q_xx * x[k] + st.q_ux.transpose() * u[k] + st.q_x;
            if k > 0 {
                grad_x[k] += x[k] * delta;
            }
            grad_u[k] = st.q_ux * x[k] + st.q_uu * u[k] + st.q_u + u[k] * delta;
        }
        grad_x[n] = qp.final_xx * x[n] + qp.final_x + x[n] * delta;
        for k in 0..=n {
            for ((r, l), &(hx, hu)) in rows_of(k).iter().zip(&lam[k]).zip(&row_parts[k]) {
                if hx {
                    grad_x[k] -= r.x * *l;
                }
                if hu && k < n {
                    grad_u[k] -= r.u * *l;
                }
            }
        }
        // Convergence: stationarity at the free states and controls, dynamics, rows, gap (not
        // needed for a single Newton step, which never stops early).
        let mut stationarity = 0.0f64;
        let mut dynamics = 0.0f64;
        for k in (0..n).filter(|_| single.is_none()) {
            let st = &qp.stages[k];
            let su = grad_u[k] + st.b.transpose() * costate[k];
            stationarity = stationarity.max(su.amax());
            if k > 0 {
                let sx = grad_x[k] + st.a.transpose() * costate[k] - costate[k - 1];
                stationarity = stationarity.max(sx.amax());
            }
            let d = st.a * x[k] + st.b * u[k] + st.c - x[k + 1];
            dynamics = dynamics.max(d.amax());
        }
        if qp.terminal.is_none() && n > 0 {
            stationarity = stationarity.max((grad_x[n] - costate[n - 1]).amax());
        }
        let terminal_error = qp.terminal.map_or(0.0, |t| (t - x[n]).amax());
        let row_error = r_p.values.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
        // Stationarity relative to the multipliers' size: it is a sum of terms that large, and
        // rounding leaves residuals in proportion.
        let scale = costate
            .iter()
            .map(|p| p.amax())
            .chain(lam.values.iter().copied())
            .fold(1.0 + nu.amax(), f64::max);
        residual = (stationarity / scale)
            .max(dynamics)
            .max(terminal_error)
            .max(row_error)
            .max(largest_product);
        let done = residual <= settings.tolerance && iteration > 0;
        // Only an acceptable iterate can be returned, so only those are copied.
        let better = residual <= settings.acceptable_tolerance
            && residual < best.as_ref().map_or(f64::INFINITY, |b| b.0);
        if done || (iteration > 0 && better) {
            let solution = OcpSolution {
                x: x.clone(),
                u: u.clone(),
                costate: costate.clone(),
                terminal_multiplier: nu,
                row_multipliers: lam.to_nested(),
                elastic_slacks: t.to_nested(),
                iterations: iteration,
            };
            if done {
                return Ok(Outcome::Solved(solution));
            }
            best = Some((residual, solution));
        }
        // Barrier-augmented Hessian blocks and the factorization shared by predictor and corrector.
        let mut blocks: Vec<Blocks> = qp
            .stages
            .iter()
            .enumerate()
            .map(|(k, st)| Blocks {
                q_xx: if k > 0 {
                    st.q_xx + StateMatrix::identity() * delta
                } else {
                    st.q_xx
                },
                q_ux: st.q_ux,
                q_uu: st.q_uu + ControlMatrix::identity() * delta,
            })
            .collect();
        let mut final_xx = qp.final_xx + StateMatrix::identity() * delta;
        // The row's weight in the condensed system: λ/s, or 1/(s/λ + t/w) for an elastic row.
        let row_weight = |k: usize, i: usize| match weight_of(k, i) {
            None => lam[k][i] / s[k][i],
            Some(nu) => 1.0 / (s[k][i] / lam[k][i] + t[k][i] / (nu - lam[k][i])),
        };
        // What the complementarity targets add to the row's residual: r_c/λ, and −r_c2/w if elastic.
        let row_shift = |k: usize, i: usize, r_c: f64, r_c2: f64| match weight_of(k, i) {
            None => r_c / lam[k][i],
            Some(nu) => r_c / lam[k][i] - r_c2 / (nu - lam[k][i]),
        };
        for (k, parts_k) in row_parts.iter().enumerate() {
            for (i, (r, &(hx, hu))) in rows_of(k).iter().zip(parts_k).enumerate() {
                let w = row_weight(k, i);
                if let Some(b) = blocks.get_mut(k) {
                    if hx {
                        add_outer(&mut b.q_xx, w, &r.x, &r.x);
                    }
                    if hx && hu {
                        add_outer(&mut b.q_ux, w, &r.u, &r.x);
                    }
                    if hu {
                        add_outer(&mut b.q_uu, w, &r.u, &r.u);
                    }
                } else if hx {
                    add_outer(&mut final_xx, w, &r.x, &r.x);
                }
            }
        }
        factorize(qp, &blocks, &final_xx, rho, &mut fac)?;
        let offsets: Vec<StateVector> = (0..n)
            .map(|k| {
                let st = &qp.stages[k];
                st.a * x[k] + st.b * u[k] + st.c - x[k + 1]
            })
            .collect();
        let e0 = qp.initial - x[0];
        let e_n = qp.terminal.map(|t| t - x[n]);
        // One Newton direction for complementarity targets r_c (s∘λ − target) and r_c2 (t∘w − target,
        // elastic rows): returns the steps.
        let direction = |r_c: &PerRow, r_c2: &PerRow| {
            let mut g_x = grad_x.clone();
            let mut g_u = grad_u.clone();
            for k in 0..=n {
                for (i, r) in rows_of(k).iter().enumerate() {
                    let extra =
                        row_weight(k, i) * (r_p[k][i] + row_shift(k, i, r_c[k][i], r_c2[k][i]));
                    let (hx, hu) = row_parts[k][i];
                    if hx {
                        g_x[k] += r.x * extra;
                    }
                    if hu && k < n {
                        g_u[k] += r.u * extra;
                    }
                }
            }
            let (mut dx, mut du, mut pi, mut nu_new) =
                solve_lq(qp, &fac, &g_x, &g_u, &offsets, &e0, e_n, rho);
            // One step of iterative refinement on the condensed system, with the same factorization.
            if mu < settings.refine_below_gap {
                let mut r_x = vec![StateVector::zeros(); n + 1];
                let mut r_u = vec![ControlVector::zeros(); n];
                let mut defect = vec![StateVector::zeros(); n];
                for k in 0..n {
                    let (b, st) = (&blocks[k], &qp.stages[k]);
                    r_u[k] = b.q_uu * du[k] + b.q_ux * dx[k] + g_u[k] + st.b.transpose() * pi[k];
                    if k > 0 {
                        r_x[k] = b.q_xx * dx[k]
                            + b.q_ux.transpose() * du[k]
                            + g_x[k]
                            + st.a.transpose() * pi[k]
                            - pi[k - 1];
                    }
                    defect[k] = st.a * dx[k] + st.b * du[k] + offsets[k] - dx[k + 1];
                }
                if n > 0 {
                    r_x[n] = final_xx * dx[n] + g_x[n] + nu_new - pi[n - 1]
                        + e_n.map_or(StateVector::zeros(), |t| (dx[n] - t) * rho);
                }
                let (cx, cu, cpi, cnu) = solve_lq(
                    qp,
                    &fac,
                    &r_x,
                    &r_u,
                    &defect,
                    &StateVector::zeros(),
                    e_n.map(|t| t - dx[n]),
                    rho,
                );
                for k in 0..=n {
                    dx[k] += cx[k];
                    if k < n {
                        du[k] += cu[k];
                        pi[k] += cpi[k];
                    }
                }
                nu_new += cnu;
            }
            let mut ds = PerRow::from_fn(&start, |_, _| 0.0);
            let mut dl = ds.clone();
            let mut dt = ds.clone();
            for k in 0..=n {
                let duk = if k < n { du[k] } else { ControlVector::zeros() };
                for (i, r) in rows_of(k).iter().enumerate() {
                    let dv = r.x.dot(&dx[k]) + r.u.dot(&duk);
                    match weight_of(k, i) {
                        None => {
                            let dsi = dv + r_p[k][i];
                            ds[k][i] = dsi;
                            dl[k][i] = -(r_c[k][i] + lam[k][i] * dsi) / s[k][i];
                        }
                        Some(nu) => {
                            let dli = -row_weight(k, i)
                                * (dv + r_p[k][i] + row_shift(k, i, r_c[k][i], r_c2[k][i]));
                            ds[k][i] = (-r_c[k][i] - s[k][i] * dli) / lam[k][i];
                            dl[k][i] = dli;
                            dt[k][i] = (-r_c2[k][i] + t[k][i] * dli) / (nu - lam[k][i]);
                        }
                    }
                }
            }
            // The costates from the stationarity of the full-step point in the states, backwards from
            // the final one: the Riccati form π = Px + p loses digits once barrier weights are huge.
            for k in (1..n).rev() {
                let st = &qp.stages[k];
                let (xk, uk) = (x[k] + dx[k], u[k] + du[k]);
                let mut g = st.q_xx * xk
                    + xk * delta
                    + st.q_ux.transpose() * uk
                    + st.q_x
                    + st.a.transpose() * pi[k];
                for (i, r) in st.rows.iter().enumerate() {
                    if row_parts[k][i].0 {
                        g -= r.x * (lam[k][i] + dl[k][i]);
                    }
                }
                pi[k - 1] = g;
            }
            (dx, du, pi, nu_new, ds, dl, dt)
        };
        let max_step = |ds: &PerRow, dl: &PerRow, dt: &PerRow| {
            let mut alpha = 1.0f64;
            for k in 0..=n {
                for i in 0..s[k].len() {
                    if ds[k][i] < 0.0 {
                        alpha = alpha.min(-s[k][i] / ds[k][i]);
                    }
                    if dl[k][i] < 0.0 {
                        alpha = alpha.min(-lam[k][i] / dl[k][i]);
                    }
                    if let Some(nu) = weight_of(k, i) {
                        if dt[k][i] < 0.0 {
                            alpha = alpha.min(-t[k][i] / dt[k][i]);
                        }
                        // w = ν − λ falls by dλ.
                        if dl[k][i] > 0.0 {
                            alpha = alpha.min((nu - lam[k][i]) / dl[k][i]);
                        }
                    }
                }
            }
            alpha
        };
        if let Some(target) = single {
            let r_c = PerRow::from_fn(&start, |k, i| s[k][i] * lam[k][i] - target);
            let zero = PerRow::from_fn(&start, |_, _| 0.0);
            let (dx, du, pi, nu_new, ds, dl, _) = direction(&r_c, &zero);
            return Ok(Outcome::Direction(BarrierDirection {
                x: x.iter().zip(&dx).map(|(a, b)| a + b).collect(),
                u: du,
                costate: pi,
                terminal_multiplier: nu_new,
                slack_step: ds.to_nested(),
                multiplier_step: dl.to_nested(),
            }));
        }
        let r_c_affine = PerRow::from_fn(&start, |k, i| s[k][i] * lam[k][i]);
        let r_c2_affine = PerRow::from_fn(&start, |k, i| {
            weight_of(k, i).map_or(0.0, |nu| t[k][i] * (nu - lam[k][i]))
        });
        let mut step = direction(&r_c_affine, &r_c2_affine);
        if m > 0 {
            let alpha = max_step(&step.4, &step.5, &step.6);
            let mut gap_affine = 0.0;
            for k in 0..=n {
                for i in 0..s[k].len() {
                    gap_affine +=
                        (s[k][i] + alpha * step.4[k][i]) * (lam[k][i] + alpha * step.5[k][i]);
                    if let Some(nu) = weight_of(k, i) {
                        gap_affine += (t[k][i] + alpha * step.6[k][i])
                            * (nu - lam[k][i] - alpha * step.5[k][i]);
                    }
                }
            }
            let sigma_c = (gap_affine / gap).powi(3).clamp(0.0, 1.0);
            // Centring never aims below a tenth of the tolerance: a smaller gap only inflates the
            // barrier weights of the active rows and costs digits in the multipliers.
            let target = (sigma_c * mu).max(0.1 * settings.tolerance);
            let r_c = PerRow::from_fn(&start, |k, i| {
                s[k][i] * lam[k][i] + step.4[k][i] * step.5[k][i] - target
            });
            let r_c2 = PerRow::from_fn(&start, |k, i| {
                weight_of(k, i).map_or(0.0, |nu| {
                    t[k][i] * (nu - lam[k][i]) - step.6[k][i] * step.5[k][i] - target
                })
            });
            step = direction(&r_c, &r_c2);
        }
        let (dx, du, pi, nu_new, ds, dl, dt) = step;
        let alpha = if m > 0 {
            (settings.boundary_fraction * max_step(&ds, &dl, &dt)).min(1.0)
        } else {
            1.0
        };
        for k in 0..=n {
            x[k] += dx[k] * alpha;
            if k < n {
                u[k] += du[k] * alpha;
                costate[k] = costate[k] * (1.0 - alpha) + pi[k] * alpha;
            }
            for i in 0..s[k].len() {
                s[k][i] += alpha * ds[k][i];
                lam[k][i] += alpha * dl[k][i];
                t[k][i] += alpha * dt[k][i];
            }
        }
        nu = nu * (1.0 - alpha) + nu_new * alpha;
    }
    match best {
        Some((r, mut solution)) if r <= settings.acceptable_tolerance => {
            solution.iterations = settings.max_iterations;
            Ok(Outcome::Solved(solution))
        }
        _ => Err(RiccatiError::NotConverged {
            iterations: settings.max_iterations,
            residual,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::qp::{ClarabelQp, Qp, QpSolver};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A random stable-ish LQ problem with control bounds and state rows.
    fn random_qp(rng: &mut ChaCha8Rng, n: usize, terminal: bool) -> OcpQp {
        let mut stages = Vec::new();
        for _ in 0..n {
            let a =
                StateMatrix::identity() + StateMatrix::from_fn(|_, _| rng.random_range(-0.1..0.1));
            let b = InputMatrix::from_fn(|_, _| rng.random_range(-0.5..0.5));
            let c = StateVector::from_fn(|_, _| rng.random_range(-0.05..0.05));
            let mut st = Stage::new(a, b, c);
            let lx = StateMatrix::from_fn(|_, _| rng.random_range(-0.3..0.3));
            st.q_xx = lx * lx.transpose() + StateMatrix::identity() * 0.1;
            st.q_uu = ControlMatrix::identity() * rng.random_range(0.5..2.0);
            st.q_ux = CrossMatrix::from_fn(|_, _| rng.random_range(-0.01..0.01));
            st.q_x = StateVector::from_fn(|_, _| rng.random_range(-1.0..1.0));
            st.q_u = ControlVector::from_fn(|_, _| rng.random_range(-1.0..1.0));
            for i in 0..NU {
                let mut lo = ControlVector::zeros();
                lo[i] = 1.0;
                st.rows.push(Row::hard(0.6, StateVector::zeros(), lo));
                st.rows.push(Row::hard(0.6, StateVector::zeros(), -lo));
            }
            let dir = StateVector::from_fn(|_, _| rng.random_range(-1.0..1.0));
            st.rows.push(Row::hard(0.3, dir, ControlVector::zeros()));
            stages.push(st);
        }
        OcpQp {
            stages,
            final_xx: StateMatrix::identity(),
            final_x: StateVector::zeros(),
            final_rows: Vec::new(),
            initial: StateVector::from_fn(|_, _| rng.random_range(-0.2..0.2)),
            terminal: terminal.then(|| StateVector::from_fn(|_, _| rng.random_range(-0.2..0.2))),
        }
    }

    /// One random value in [0.1, 2) per row of every stage, the final rows last (slacks or
    /// multipliers to take a barrier step from).
    fn row_values(qp: &OcpQp, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
        qp.stages
            .iter()
            .map(|st| st.rows.as_slice())
            .chain(std::iter::once(qp.final_rows.as_slice()))
            .map(|rows| rows.iter().map(|_| rng.random_range(0.1..2.0)).collect())
            .collect()
    }

    /// The same QP in Clarabel's sparse form over (x₀, u₀, x₁, …, x_N), with one explicit slack
    /// variable t ≥ 0 of cost ν t per elastic row after them: the independent oracle.
    fn clarabel_solution(qp: &OcpQp) -> (Vec<f64>, f64) {
        let n = qp.stages.len();
        let xi = |k: usize| k * (NX + NU);
        let ui = |k: usize| k * (NX + NU) + NX;
        let elastic = qp
            .stages
            .iter()
            .flat_map(|st| &st.rows)
            .filter(|r| r.elastic.is_some())
            .count();
        let nv = n * (NX + NU) + NX + elastic;
        let mut dense = Qp {
            n: nv,
            q: vec![0.0; nv],
            ..Qp::default()
        };
        let push_p = |r: usize, c: usize, v: f64, p: &mut Vec<(usize, usize, f64)>| {
            if r <= c && v != 0.0 {
                p.push((r, c, v));
            }
        };
        let mut p = Vec::new();
        for (k, st) in qp.stages.iter().enumerate() {
            for i in 0..NX {
                for j in 0..NX {
                    push_p(xi(k) + i, xi(k) + j, st.q_xx[(i, j)], &mut p);
                }
                dense.q[xi(k) + i] = st.q_x[i];
            }
            for i in 0..NU {
                for j in 0..NU {
                    push_p(ui(k) + i, ui(k) + j, st.q_uu[(i, j)], &mut p);
                }
                for j in 0..NX {
                    push_p(xi(k) + j, ui(k) + i, st.q_ux[(i, j)], &mut p);
                }
                dense.q[ui(k) + i] = st.q_u[i];
            }
        }
        for i in 0..NX {
            for j in 0..NX {
                push_p(xi(n) + i, xi(n) + j, qp.final_xx[(i, j)], &mut p);
            }
            dense.q[xi(n) + i] = qp.final_x[i];
        }
        dense.p = p;
        let mut row = 0;
        for i in 0..NX {
            dense.a_eq.push((row, xi(0) + i, 1.0));
            dense.b_eq.push(qp.initial[i]);
            row += 1;
        }
        for (k, st) in qp.stages.iter().enumerate() {
            for i in 0..NX {
                dense.a_eq.push((row, xi(k + 1) + i, 1.0));
                for j in 0..NX {
                    dense.a_eq.push((row, xi(k) + j, -st.a[(i, j)]));
                }
                for j in 0..NU {
                    dense.a_eq.push((row, ui(k) + j, -st.b[(i, j)]));
                }
                dense.b_eq.push(st.c[i]);
                row += 1;
            }
        }
        if let Some(t) = qp.terminal {
            for i in 0..NX {
                dense.a_eq.push((row, xi(n) + i, 1.0));
                dense.b_eq.push(t[i]);
                row += 1;
            }
        }
        let mut irow = 0;
        let mut slack = n * (NX + NU) + NX;
        for (k, st) in qp.stages.iter().enumerate() {
            for r in &st.rows {
                for j in 0..NX {
                    dense.a_in.push((irow, xi(k) + j, -r.x[j]));
                }
                for j in 0..NU {
                    dense.a_in.push((irow, ui(k) + j, -r.u[j]));
                }
                dense.b_in.push(r.constant);
                if let Some(nu) = r.elastic {
                    dense.a_in.push((irow, slack, -1.0));
                    dense.q[slack] = nu;
                    irow += 1;
                    dense.a_in.push((irow, slack, -1.0));
                    dense.b_in.push(0.0);
                    slack += 1;
                }
                irow += 1;
            }
        }
        let sol = ClarabelQp::default()
            .solve(&dense)
            .expect("clarabel solves");
        (sol.x, sol.objective)
    }

    fn objective(qp: &OcpQp, s: &OcpSolution) -> f64 {
        let mut f = 0.0;
        for (k, st) in qp.stages.iter().enumerate() {
            let (x, u) = (s.x[k], s.u[k]);
            f += 0.5 * x.dot(&(st.q_xx * x))
                + u.dot(&(st.q_ux * x))
                + 0.5 * u.dot(&(st.q_uu * u))
                + st.q_x.dot(&x)
                + st.q_u.dot(&u);
        }
        let xn = s.x[qp.stages.len()];
        f + 0.5 * xn.dot(&(qp.final_xx * xn)) + qp.final_x.dot(&xn)
    }

    #[test]
    fn random_stage_wise_qps_match_clarabel() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for case in 0..12 {
            let terminal = case % 2 == 0;
            let qp = random_qp(&mut rng, 20, terminal);
            let ours = solve(&qp, &IpmSettings::default()).expect("solved");
            let (theirs, f_theirs) = clarabel_solution(&qp);
            let f_ours = objective(&qp, &ours);
            assert!(
                (f_ours - f_theirs).abs() <= 1e-6 * (1.0 + f_theirs.abs()),
                "case {case}: {f_ours} vs {f_theirs}"
            );
            for k in 0..qp.stages.len() {
                for i in 0..NU {
                    let d = (ours.u[k][i] - theirs[k * (NX + NU) + NX + i]).abs();
                    assert!(d < 1e-4, "case {case} u[{k}][{i}] differs by {d}");
                }
            }
            assert!(
                ours.iterations < 30,
                "case {case}: {} iterations",
                ours.iterations
            );
        }
    }

    #[test]
    fn multipliers_satisfy_the_kkt_conditions() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let qp = random_qp(&mut rng, 15, true);
        let s = solve(&qp, &IpmSettings::default()).expect("solved");
        let n = qp.stages.len();
        for k in 1..n {
            let st = &qp.stages[k];
            let mut g = st.q_xx * s.x[k]
                + st.q_ux.transpose() * s.u[k]
                + st.q_x
                + st.a.transpose() * s.costate[k]
                - s.costate[k - 1];
            for (r, l) in st.rows.iter().zip(&s.row_multipliers[k]) {
                g -= r.x * *l;
            }
            assert!(g.amax() < 1e-8, "stationarity at x[{k}]: {}", g.amax());
        }
        let g_n = qp.final_xx * s.x[n] + qp.final_x + s.terminal_multiplier - s.costate[n - 1];
        assert!(g_n.amax() < 1e-7, "stationarity at x_N: {}", g_n.amax());
        for lam in s.row_multipliers.iter().flatten() {
            assert!(*lam >= 0.0);
        }
    }

    /// One barrier Newton step from random slacks and multipliers satisfies the Newton equations:
    /// the dynamics and end states exactly, the rows' linearization s + Δs = row(x, u), the
    /// linearized complementarity λΔs + sΔλ = μ − sλ, and stationarity in the controls and the final
    /// state with the new multipliers (the costates are recovered from the states' stationarity,
    /// so the controls' is the independent check).
    #[test]
    fn a_barrier_step_solves_the_newton_equations() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for terminal in [false, true] {
            let qp = random_qp(&mut rng, 12, terminal);
            let n = qp.stages.len();
            let rows = |k: usize| -> &[Row] {
                if k < n {
                    &qp.stages[k].rows
                } else {
                    &qp.final_rows
                }
            };
            let (s, lam) = (row_values(&qp, &mut rng), row_values(&qp, &mut rng));
            let mu = 0.05;
            let d =
                barrier_direction(&qp, &IpmSettings::default(), &s, &lam, mu, 0.0).expect("step");
            assert!((d.x[0] - qp.initial).amax() < 1e-12);
            if let Some(t) = qp.terminal {
                assert!((d.x[n] - t).amax() < 1e-9, "{}", (d.x[n] - t).amax());
            }
            for k in 0..=n {
                let uk = if k < n {
                    d.u[k]
                } else {
                    ControlVector::zeros()
                };
                if k < n {
                    let st = &qp.stages[k];
                    let defect = st.a * d.x[k] + st.b * d.u[k] + st.c - d.x[k + 1];
                    assert!(defect.amax() < 1e-9, "dynamics {k}: {}", defect.amax());
                    let mut g = st.q_uu * d.u[k]
                        + st.q_ux * d.x[k]
                        + st.q_u
                        + st.b.transpose() * d.costate[k];
                    for (i, r) in st.rows.iter().enumerate() {
                        g -= r.u * (lam[k][i] + d.multiplier_step[k][i]);
                    }
                    assert!(g.amax() < 1e-8, "stationarity in u[{k}]: {}", g.amax());
                }
                for (i, r) in rows(k).iter().enumerate() {
                    let (ds, dl) = (d.slack_step[k][i], d.multiplier_step[k][i]);
                    let linearized = s[k][i] + ds - row_value(r, &d.x[k], &uk);
                    assert!(linearized.abs() < 1e-9, "row {k}.{i}: {linearized}");
                    let complementarity =
                        lam[k][i] * ds + s[k][i] * dl - (mu - s[k][i] * lam[k][i]);
                    assert!(complementarity.abs() < 1e-9, "complementarity {k}.{i}");
                }
            }
            let rho = if terminal {
                IpmSettings::default().terminal_penalty
            } else {
                0.0
            };
            let g_n = qp.final_xx * d.x[n] + qp.final_x + d.terminal_multiplier - d.costate[n - 1]
                + qp.terminal
                    .map_or(StateVector::zeros(), |t| (d.x[n] - t) * rho);
            assert!(g_n.amax() < 1e-7, "stationarity at x_N: {}", g_n.amax());
        }
    }

    /// Rows that contradict each other (x₁ ≥ 0.5 and x₁ ≤ −0.5 at every stage) and the bounds: hard,
    /// the QP is infeasible and the iterations say so; elastic, it is solved with the ℓ1 cost of the
    /// violation, as Clarabel solves the same QP with explicit slacks, and every multiplier stays
    /// below its weight.
    #[test]
    fn elastic_rows_make_an_infeasible_qp_solvable_and_match_explicit_slacks() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for case in 0..6 {
            let terminal = case % 2 == 0;
            let mut qp = random_qp(&mut rng, 12, terminal);
            let unit = StateVector::ith(1, 1.0);
            for st in &mut qp.stages {
                st.rows.push(Row::hard(-0.5, unit, ControlVector::zeros()));
                st.rows.push(Row::hard(-0.5, -unit, ControlVector::zeros()));
            }
            assert!(
                matches!(
                    solve(&qp, &IpmSettings::default()),
                    Err(RiccatiError::NotConverged { .. })
                ),
                "case {case}: the hard form is infeasible"
            );
            let nu = if case < 3 { 5.0 } else { 50.0 };
            for st in &mut qp.stages {
                let m = st.rows.len();
                for r in &mut st.rows[m - 3..] {
                    r.elastic = Some(nu);
                }
            }
            let ours = solve(&qp, &IpmSettings::default()).expect("elastic solves");
            let (theirs, f_theirs) = clarabel_solution(&qp);
            let violation: f64 = ours
                .elastic_slacks
                .iter()
                .zip(&qp.stages)
                .flat_map(|(t, st)| t.iter().zip(&st.rows))
                .map(|(t, r)| r.elastic.map_or(0.0, |nu| nu * t))
                .sum();
            let f_ours = objective(&qp, &ours) + violation;
            assert!(
                (f_ours - f_theirs).abs() <= 1e-6 * (1.0 + f_theirs.abs()),
                "case {case}: {f_ours} vs {f_theirs}"
            );
            for k in 0..qp.stages.len() {
                for i in 0..NU {
                    // The ℓ1 pieces leave the objective flat along some directions: Clarabel's own
                    // tolerance (its objective is the higher by ~1e-6 here) leaves ~1e-3 there.
                    let d = (ours.u[k][i] - theirs[k * (NX + NU) + NX + i]).abs();
                    assert!(d < 2e-3, "case {case} u[{k}][{i}] differs by {d}");
                }
                for (r, (l, t)) in qp.stages[k]
                    .rows
                    .iter()
                    .zip(ours.row_multipliers[k].iter().zip(&ours.elastic_slacks[k]))
                {
                    let value = r.constant + r.x.dot(&ours.x[k]) + r.u.dot(&ours.u[k]);
                    assert!(value + t >= -1e-8 && *t >= -1e-12, "case {case}");
                    match r.elastic {
                        Some(nu) => assert!(*l <= nu + 1e-9, "case {case}: λ {l} > ν {nu}"),
                        None => assert_eq!(*t, 0.0),
                    }
                }
            }
            assert!(ours.iterations < 40, "case {case}: {}", ours.iterations);
        }
    }

    /// The regularization argument is the QP with δ on the diagonal of every free state's and
    /// control's Hessian, without the copy.
    #[test]
    fn a_regularized_barrier_step_is_the_step_of_the_regularized_qp() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for terminal in [false, true] {
            let qp = random_qp(&mut rng, 10, terminal);
            let (s, lam) = (row_values(&qp, &mut rng), row_values(&qp, &mut rng));
            let delta = 0.37;
            let mut explicit = qp.clone();
            for (k, st) in explicit.stages.iter_mut().enumerate() {
                if k > 0 {
                    st.q_xx += StateMatrix::identity() * delta;
                }
                st.q_uu += ControlMatrix::identity() * delta;
            }
            explicit.final_xx += StateMatrix::identity() * delta;
            let settings = IpmSettings::default();
            let a = barrier_direction(&qp, &settings, &s, &lam, 0.05, delta).expect("step");
            let b = barrier_direction(&explicit, &settings, &s, &lam, 0.05, 0.0).expect("step");
            let gap = |p: &[StateVector], q: &[StateVector]| {
                p.iter()
                    .zip(q)
                    .map(|(p, q)| (p - q).amax())
                    .fold(0.0, f64::max)
            };
            assert!(gap(&a.x, &b.x) < 1e-10 && gap(&a.costate, &b.costate) < 1e-10);
            let du = a.u.iter().zip(&b.u).map(|(p, q)| (p - q).amax());
            assert!(du.fold(0.0, f64::max) < 1e-10);
            // A different δ gives a different step: the argument is used.
            let c = barrier_direction(&qp, &settings, &s, &lam, 0.05, 0.0).expect("step");
            assert!(gap(&a.x, &c.x) > 1e-6);
        }
    }

    #[test]
    fn an_indefinite_stage_is_reported() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut qp = random_qp(&mut rng, 5, false);
        qp.stages[2].q_uu = -ControlMatrix::identity() * 100.0;
        assert_eq!(
            solve(&qp, &IpmSettings::default()),
            Err(RiccatiError::Indefinite { stage: 2 })
        );
    }
}
