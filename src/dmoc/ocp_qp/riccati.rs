//! The Riccati recursion that solves the Newton system of one interior-point iteration: the
//! factorization (with the inertia check and the terminal multiplier's Gramian) and the
//! backward–forward solve of an equality-constrained LQ problem with it.

use nalgebra::{Cholesky, SMatrix};

use super::{
    ControlMatrix, ControlVector, CrossMatrix, InputMatrix, NU, NX, OcpQp, RiccatiError,
    StateMatrix, StateVector,
};
use crate::dmoc::stage_kernels::{Cholesky4, mul_add, tr_mul_add};

/// The factorized Newton system of one interior-point iteration.
pub(super) struct Factorization {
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
pub(super) struct Blocks {
    pub(super) q_xx: StateMatrix,
    pub(super) q_ux: CrossMatrix,
    pub(super) q_uu: ControlMatrix,
}

impl Factorization {
    /// Storage for the factorization of a problem with `n` stages, reused by every interior-point
    /// iteration (it is overwritten, not accumulated).
    pub(super) fn with_stages(n: usize) -> Self {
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
pub(super) fn factorize(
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
pub(super) fn solve_lq(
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
