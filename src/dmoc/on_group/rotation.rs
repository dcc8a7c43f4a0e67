//! Derivatives of the rotation equation cay⁻¹(RₖᵀRₖ₊₁) = hωₖ₊₁ with respect to the attitude steps
//! δ (R ← R cay(δ)): the Jacobians and the second-order terms the exact Hessian needs.

use super::*;

/// The basis of so(3): ê_0, ê_1, ê_2.
pub(super) fn basis() -> [Matrix3<f64>; 3] {
    std::array::from_fn(|i| hat(&Vector3::ith(i, 1.0)))
}

/// f(M) = cay⁻¹(M) = 4 vee(M) / (1 + tr M) and its first variation at Q in direction E.
pub(super) fn cay_inv_variation(q: &Matrix3<f64>, e: &Matrix3<f64>) -> Vector3<f64> {
    let s0 = 1.0 + q.trace();
    (vee(e) - vee(q) * (e.trace() / s0)) * (4.0 / s0)
}

/// The Hessian in δ at zero of a function of R cay(δ) whose second-order part is linear in δ̂²/2:
/// H_ij = f(ê_iê_j + ê_jê_i)/2, with `f` that linear map applied to the symmetrized product.
pub(super) fn second_order_in_attitude(f: impl Fn(&Matrix3<f64>) -> f64) -> Matrix3<f64> {
    let e = basis();
    Matrix3::from_fn(|i, j| f(&(e[i] * e[j] + e[j] * e[i])) * 0.5)
}

/// ∂/∂δ_k and ∂/∂δ_{k+1} of the rotation residual cay⁻¹(cay(−δ_k) Q cay(δ_{k+1})) at zero.
pub(super) fn rotation_jacobians(q: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let e = basis();
    (
        Matrix3::from_columns(&e.map(|ei| cay_inv_variation(q, &(-ei * q)))),
        Matrix3::from_columns(&e.map(|ei| cay_inv_variation(q, &(q * ei)))),
    )
}

/// Adds the rotation equation's Hessian, multipliers `mu`, to nodes k and k + 1 and their coupling.
pub(super) fn add_rotation_hessian(
    hs: &mut Hessian,
    x: &DiscreteTrajectory,
    k: usize,
    mu: &Vector3<f64>,
) {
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
pub(super) fn rotation_hessian(q: &Matrix3<f64>, mu: &Vector3<f64>) -> SMatrix<f64, 6, 6> {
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
