//! The thesis's SE(3) transcription (eqs 3.30–3.31) on the group: per step, with ξ_k = (ω_k, v_k)
//! the body twist of the interval after node k (both body-frame) and u_k the control of node k + 1,
//!
//!   cay⁻¹(R_kᵀR_{k+1}) − h ω_k = 0,    p_{k+1} − p_k − h R_k B_cay(hω_k) v_k = 0          (3.30)
//!   M⁻¹[Ξᵀ(hξ_{k+1}) Mξ_{k+1} − Ξᵀ(−hξ_k) Mξ_k − h A_L u_k] + h g R_{k+1}ᵀe3 = 0         (3.31)
//!
//! with M = diag(J, m I), A_L u the body wrench (τ, F e3), gravity the external force, and Ξ the
//! Cayley form Ξ_cay of eq 3.34 or its linearization I − ½ ad_ξ (eq 3.36). Ξᵀ(σhξ)Mξ works out to
//!
//!   (Jω + σ(h/2) ω×Jω + (h²/4) ω(ωᵀJω) + (h²m/4) v×(ω×v),   m[v + σ(h/2) ω×v + (h²/4) ω(ω·v)]),
//!
//! the h² terms dropped when linearized. Rows are laid out as in the so3xr3 form (rotational
//! momentum, rotation, linear momentum, position); the rest state at both ends is ξ_0 = ξ_N = 0.

use nalgebra::{Matrix3, SMatrix, Vector3};

use super::{
    ANG, ATT, Constants, Hessian, POS, R_MOM, R_POS, R_ROT, R_VEL, StepLinearization, VEL,
    add_rotation_hessian, basis, block3, rotation_jacobians, second_order_in_attitude,
};
use crate::dmoc::ocp_qp::{InputMatrix, StateMatrix, StateVector};
use crate::dmoc::so3xr3::{DiscreteTrajectory, dcay_inv_t_partials, momentum_hessian};
use crate::dynamics::quadrotor::G;
use crate::geometry::lie::{dcay, hat, vee};

/// g(x, y) = y + ½ x×y (+ ¼ x xᵀy unless linearized) and its partials in x and y.
fn g_and_partials(
    x: &Vector3<f64>,
    y: &Vector3<f64>,
    linearized: bool,
) -> (Vector3<f64>, Matrix3<f64>, Matrix3<f64>) {
    if linearized {
        (
            y + x.cross(y) * 0.5,
            -hat(y) * 0.5,
            Matrix3::identity() + hat(x) * 0.5,
        )
    } else {
        let (dx, dy) = dcay_inv_t_partials(x, y);
        (y + x.cross(y) * 0.5 + x * (x.dot(y) * 0.25), dx, dy)
    }
}

/// The momentum Ξᵀ(σhξ)Mξ of ξ = (ω, v) and its Jacobian blocks (∂/∂ω, ∂/∂v of each part).
struct Momentum {
    angular: Vector3<f64>,
    linear: Vector3<f64>,
    /// ∂angular/∂ω, ∂angular/∂v, ∂linear/∂ω, ∂linear/∂v.
    d: [Matrix3<f64>; 4],
}

fn momentum(c: &Constants, w: &Vector3<f64>, v: &Vector3<f64>, sigma: f64, lin: bool) -> Momentum {
    let h = c.h;
    let x = w * (sigma * h);
    let jw = c.j * w;
    let (ga, gax, gay) = g_and_partials(&x, &jw, lin);
    let (gl, glx, gly) = g_and_partials(&x, v, lin);
    let mut angular = ga;
    let mut d_aw = gax * (sigma * h) + gay * c.j;
    let mut d_av = Matrix3::zeros();
    if !lin {
        // (h²m/4) v×(ω×v) = (h²m/4)(ω|v|² − v(v·ω)).
        let k = h * h * c.m / 4.0;
        angular += (w * v.norm_squared() - v * v.dot(w)) * k;
        d_aw += (Matrix3::identity() * v.norm_squared() - v * v.transpose()) * k;
        d_av += (w * v.transpose() * 2.0 - Matrix3::identity() * v.dot(w) - v * w.transpose()) * k;
    }
    Momentum {
        angular,
        linear: gl * c.m,
        d: [d_aw, d_av, glx * (sigma * h * c.m), gly * c.m],
    }
}

/// Hessian over (ω, v) of μ_aᵀ angular + μ_lᵀ linear of [`momentum`].
fn momentum_hessian6(
    c: &Constants,
    w: &Vector3<f64>,
    v: &Vector3<f64>,
    sigma: f64,
    lin: bool,
    mu_a: &Vector3<f64>,
    mu_l: &Vector3<f64>,
) -> SMatrix<f64, 6, 6> {
    let h = c.h;
    let m = c.m;
    let mut ww = if lin {
        let a = -hat(mu_a) * c.j;
        (a + a.transpose()) * (sigma * h / 2.0)
    } else {
        momentum_hessian(mu_a, w, &c.j, h, sigma)
    };
    // m μ_lᵀ(v + σ(h/2) ω×v + (h²/4) ω(ω·v)).
    let mut wv = -hat(mu_l) * (sigma * h / 2.0 * m);
    let mut vv = Matrix3::zeros();
    if !lin {
        let k = h * h * m / 4.0;
        ww += (mu_l * v.transpose() + v * mu_l.transpose()) * k;
        wv += (mu_l * w.transpose() + Matrix3::identity() * mu_l.dot(w)) * k;
        // μ_aᵀ (h²m/4)(ω|v|² − v(v·ω)).
        wv +=
            (mu_a * v.transpose() * 2.0 - v * mu_a.transpose() - Matrix3::identity() * mu_a.dot(v))
                * k;
        vv += (Matrix3::identity() * (2.0 * mu_a.dot(w))
            - mu_a * w.transpose()
            - w * mu_a.transpose())
            * k;
    }
    let mut out = SMatrix::<f64, 6, 6>::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&ww);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&wv);
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&wv.transpose());
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&vv);
    out
}

/// w = B_cay(hω) v = α(2v + h ω×v), α = 2/(4 + h²|ω|²), with ∂w/∂ω, ∂w/∂v, α and ∇α.
fn transport(
    h: f64,
    w: &Vector3<f64>,
    v: &Vector3<f64>,
) -> (Vector3<f64>, Matrix3<f64>, Matrix3<f64>, f64, Vector3<f64>) {
    let s = 4.0 + h * h * w.norm_squared();
    let alpha = 2.0 / s;
    let grad_alpha = w * (-4.0 * h * h / (s * s));
    let inner = v * 2.0 + w.cross(v) * h;
    let dw = inner * grad_alpha.transpose() - hat(v) * (alpha * h);
    let dv = (Matrix3::identity() * 2.0 + hat(w) * h) * alpha;
    (dcay(&(w * h)) * v, dw, dv, alpha, grad_alpha)
}

/// The 12 residuals of step k.
pub(super) fn step_residual(
    c: &Constants,
    x: &DiscreteTrajectory,
    k: usize,
    lin: bool,
) -> StateVector {
    let h = c.h;
    let (w0, v0) = (x.angular_velocity[k], x.velocity[k]);
    let (w1, v1) = (x.angular_velocity[k + 1], x.velocity[k + 1]);
    let wrench = c.wrench * x.controls[k];
    let torque = Vector3::new(wrench[1], wrench[2], wrench[3]);
    let after = momentum(c, &w1, &v1, 1.0, lin);
    let before = momentum(c, &w0, &v0, -1.0, lin);
    let gravity = x.rotation[k + 1].transpose() * Vector3::z();
    let mom_a = c.j_inv * (after.angular - before.angular - torque * h);
    let mom_l =
        (after.linear - before.linear - Vector3::z() * (h * wrench[0])) / c.m + gravity * (h * G);
    let q = x.rotation[k].transpose() * x.rotation[k + 1];
    let rot = vee(&q) * (4.0 / (1.0 + q.trace())) - w0 * h;
    let pos = x.position[k + 1] - x.position[k] - x.rotation[k] * dcay(&(w0 * h)) * v0 * h;
    let mut r = StateVector::zeros();
    r.fixed_rows_mut::<3>(R_MOM).copy_from(&mom_a);
    r.fixed_rows_mut::<3>(R_ROT).copy_from(&rot);
    r.fixed_rows_mut::<3>(R_VEL).copy_from(&mom_l);
    r.fixed_rows_mut::<3>(R_POS).copy_from(&pos);
    r
}

pub(super) fn step_linearization(
    c: &Constants,
    x: &DiscreteTrajectory,
    k: usize,
    lin: bool,
) -> StepLinearization {
    let h = c.h;
    let (w0, v0) = (x.angular_velocity[k], x.velocity[k]);
    let (w1, v1) = (x.angular_velocity[k + 1], x.velocity[k + 1]);
    let rk = x.rotation[k];
    let q = rk.transpose() * x.rotation[k + 1];
    let mut a = StateMatrix::zeros();
    let mut b = InputMatrix::zeros();
    let mut ee = StateMatrix::zeros();
    let after = momentum(c, &w1, &v1, 1.0, lin);
    let before = momentum(c, &w0, &v0, -1.0, lin);
    let m_inv = 1.0 / c.m;
    for (rows, scale, part) in [(R_MOM, None, 0usize), (R_VEL, Some(m_inv), 2usize)] {
        let s = |mtx: &Matrix3<f64>| match scale {
            Some(f) => mtx * f,
            None => c.j_inv * mtx,
        };
        ee.fixed_view_mut::<3, 3>(rows, ANG)
            .copy_from(&s(&after.d[part]));
        ee.fixed_view_mut::<3, 3>(rows, VEL)
            .copy_from(&s(&after.d[part + 1]));
        a.fixed_view_mut::<3, 3>(rows, ANG)
            .copy_from(&s(&(-before.d[part])));
        a.fixed_view_mut::<3, 3>(rows, VEL)
            .copy_from(&s(&(-before.d[part + 1])));
    }
    b.fixed_view_mut::<3, 4>(R_MOM, 0)
        .copy_from(&(-c.j_inv * c.torque_map() * h));
    b.fixed_view_mut::<3, 4>(R_VEL, 0)
        .copy_from(&(-(Vector3::z() * c.thrust_row().transpose()) * (h * m_inv)));
    // Gravity in the body frame of node k + 1: cay(−δ) R_{k+1}ᵀ e3.
    let r = x.rotation[k + 1].transpose() * Vector3::z();
    ee.fixed_view_mut::<3, 3>(R_VEL, ATT)
        .copy_from(&(hat(&r) * (h * G)));
    // Rotation on the group.
    let (da, db) = rotation_jacobians(&q);
    a.fixed_view_mut::<3, 3>(R_ROT, ATT).copy_from(&da);
    ee.fixed_view_mut::<3, 3>(R_ROT, ATT).copy_from(&db);
    a.fixed_view_mut::<3, 3>(R_ROT, ANG)
        .copy_from(&(-Matrix3::identity() * h));
    // Position: p_{k+1} − p_k − h R_k cay(δ) w.
    let (w, dw, dv, _, _) = transport(h, &w0, &v0);
    a.fixed_view_mut::<3, 3>(R_POS, ATT)
        .copy_from(&(rk * hat(&w) * h));
    a.fixed_view_mut::<3, 3>(R_POS, POS)
        .copy_from(&(-Matrix3::identity()));
    a.fixed_view_mut::<3, 3>(R_POS, ANG)
        .copy_from(&(-rk * dw * h));
    a.fixed_view_mut::<3, 3>(R_POS, VEL)
        .copy_from(&(-rk * dv * h));
    ee.fixed_view_mut::<3, 3>(R_POS, POS)
        .copy_from(&Matrix3::identity());
    StepLinearization {
        residual: step_residual(c, x, k, lin),
        a,
        b,
        e: ee,
    }
}

/// Adds step k's part of the pulled-back Lagrangian Hessian, multipliers `yk`.
pub(super) fn add_step_hessian(
    c: &Constants,
    x: &DiscreteTrajectory,
    k: usize,
    yk: &StateVector,
    lin: bool,
    hs: &mut Hessian,
) {
    let h = c.h;
    let e = basis();
    let (w0, v0) = (x.angular_velocity[k], x.velocity[k]);
    let (w1, v1) = (x.angular_velocity[k + 1], x.velocity[k + 1]);
    let mu_a = c.j_inv * block3(yk, R_MOM);
    let mu_l = block3(yk, R_VEL) / c.m;
    // Momenta: + at node k + 1, − at node k, over (ω, v).
    for (node, w, v, sigma, sign) in [(k + 1, w1, v1, 1.0, 1.0), (k, w0, v0, -1.0, -1.0)] {
        let hm = momentum_hessian6(c, &w, &v, sigma, lin, &mu_a, &mu_l) * sign;
        let mut blk = hs.node[node].fixed_view_mut::<6, 6>(ANG, ANG);
        blk += hm;
    }
    // Gravity: μ_lᵀ h g cay(−δ) r at node k + 1 (μ_l here unscaled: the term is outside M⁻¹).
    let mu_g = block3(yk, R_VEL);
    let r = x.rotation[k + 1].transpose() * Vector3::z();
    let att = second_order_in_attitude(|s| h * G * mu_g.dot(&(s * r)));
    let mut blk = hs.node[k + 1].fixed_view_mut::<3, 3>(ATT, ATT);
    blk += att;
    add_rotation_hessian(hs, x, k, &block3(yk, R_ROT));
    // Position: ν·cay(δ)w(ω, v) with ν = −h R_kᵀ μ_p, all at node k.
    let nu = -(x.rotation[k].transpose() * block3(yk, R_POS)) * h;
    let (w, dw, dv, alpha, grad_alpha) = transport(h, &w0, &v0);
    let s = 4.0 + h * h * w0.norm_squared();
    let hess_alpha = Matrix3::identity() * (-4.0 * h * h / (s * s))
        + w0 * w0.transpose() * (16.0 * h.powi(4) / (s * s * s));
    let v_cross_nu = v0.cross(&nu);
    let q_lin = 2.0 * nu.dot(&v0) + h * w0.dot(&v_cross_nu);
    let ww = hess_alpha * q_lin
        + grad_alpha * v_cross_nu.transpose() * h
        + v_cross_nu * grad_alpha.transpose() * h;
    let wv = grad_alpha * (nu * 2.0 + nu.cross(&w0) * h).transpose() - hat(&nu) * (alpha * h);
    let node = &mut hs.node[k];
    let mut blk = node.fixed_view_mut::<3, 3>(ANG, ANG);
    blk += ww;
    let mut blk = node.fixed_view_mut::<3, 3>(ANG, VEL);
    blk += wv;
    let mut blk = node.fixed_view_mut::<3, 3>(VEL, ANG);
    blk += wv.transpose();
    let mut blk = node.fixed_view_mut::<3, 3>(ATT, ATT);
    blk += second_order_in_attitude(|s| nu.dot(&(s * w)));
    for i in 0..3 {
        for j in 0..3 {
            let aw = nu.dot(&(e[i] * dw.column(j)));
            node[(ATT + i, ANG + j)] += aw;
            node[(ANG + j, ATT + i)] += aw;
            let av = nu.dot(&(e[i] * dv.column(j)));
            node[(ATT + i, VEL + j)] += av;
            node[(VEL + j, ATT + i)] += av;
        }
    }
}

/// Flies `controls` through the thesis's discrete dynamics from `x`'s first node (thesis
/// convention): g_{k+1} from g_k and ξ_k (eq 3.30), then ξ_{k+1} by Newton's method on the implicit
/// momentum equation (3.31). The independent check of a solution: its states are what its controls
/// produce.
#[cfg(test)]
pub(super) fn resimulate(c: &Constants, x: &DiscreteTrajectory, lin: bool) -> DiscreteTrajectory {
    use nalgebra::SVector;
    let h = c.h;
    let n = x.controls.len();
    let mut t = x.clone();
    for k in 0..n {
        let (w, v) = (t.angular_velocity[k], t.velocity[k]);
        t.rotation[k + 1] = t.rotation[k] * crate::geometry::lie::cay(&(w * h));
        t.position[k + 1] = t.position[k] + t.rotation[k] * dcay(&(w * h)) * v * h;
        let before = momentum(c, &w, &v, -1.0, lin);
        let wrench = c.wrench * t.controls[k];
        let gravity = t.rotation[k + 1].transpose() * Vector3::z() * (c.m * G * h);
        let target_a = before.angular + Vector3::new(wrench[1], wrench[2], wrench[3]) * h;
        let target_l = before.linear + Vector3::z() * (wrench[0] * h) - gravity;
        let (mut w1, mut v1) = (w, v);
        for _ in 0..50 {
            let p = momentum(c, &w1, &v1, 1.0, lin);
            let r = SVector::<f64, 6>::from_iterator(
                (p.angular - target_a)
                    .iter()
                    .chain((p.linear - target_l).iter())
                    .copied(),
            );
            if r.amax() < 1e-14 {
                break;
            }
            let mut jac = SMatrix::<f64, 6, 6>::zeros();
            jac.fixed_view_mut::<3, 3>(0, 0).copy_from(&p.d[0]);
            jac.fixed_view_mut::<3, 3>(0, 3).copy_from(&p.d[1]);
            jac.fixed_view_mut::<3, 3>(3, 0).copy_from(&p.d[2]);
            jac.fixed_view_mut::<3, 3>(3, 3).copy_from(&p.d[3]);
            let Some(step) = jac.lu().solve(&r) else {
                break;
            };
            w1 -= step.fixed_rows::<3>(0);
            v1 -= step.fixed_rows::<3>(3);
        }
        t.angular_velocity[k + 1] = w1;
        t.velocity[k + 1] = v1;
    }
    t
}
