//! The Lie groups SO(3) and SE(3) (thesis ch. 1, eqs 1.37–1.68): hat/vee, exponential and logarithm
//! (Rodrigues; SE(3) with the closed-form V and V⁻¹, eqs 1.51–1.59), the Cayley map and its inverse
//! (eq 1.68, 3.32–3.33), their right-trivialized differentials dexp, dcay and inverses (eq 3.34), and the
//! adjoint maps Ad and ad. Twists are ordered ξ = (ω, v), as in the thesis.
//!
//! Conventions: `dexp(x)` and `dcay(x)` are right-trivialized, i.e. exp(x + δ) ≈ exp(dexp(x) δ)·exp(x).

use nalgebra::{Matrix3, Matrix4, Matrix6, Vector3, Vector6};

/// Below this angle the trigonometric coefficients use their Taylor series.
const SMALL_ANGLE: f64 = 1e-4;

/// x̂: the skew matrix with x̂ y = x × y.
pub fn hat(x: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -x.z, x.y, x.z, 0.0, -x.x, -x.y, x.x, 0.0)
}

/// The inverse of [`hat`] on the skew-symmetric part of `m`.
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) / 2.0
}

/// (sin θ / θ, (1 − cos θ) / θ², (θ − sin θ) / θ³), accurate at every θ ≥ 0.
fn coefficients(theta: f64) -> (f64, f64, f64) {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        (1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let (s, c) = theta.sin_cos();
        (
            s / theta,
            (1.0 - c) / (theta * theta),
            (theta - s) / (theta * theta * theta),
        )
    }
}

/// exp: so(3) → SO(3), Rodrigues' formula.
pub fn so3_exp(w: &Vector3<f64>) -> Matrix3<f64> {
    let (a, b, _) = coefficients(w.norm());
    let wh = hat(w);
    Matrix3::identity() + wh * a + wh * wh * b
}

/// log: SO(3) → so(3), the rotation vector with angle in [0, π]; robust near 0 and near π.
pub fn so3_log(r: &Matrix3<f64>) -> Vector3<f64> {
    let cos = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    let skew = vee(r); // = sin θ · n
    let sin = skew.norm();
    let theta = sin.atan2(cos);
    if theta < SMALL_ANGLE {
        // θ/sin θ ≈ 1 + θ²/6.
        return skew * (1.0 + theta * theta / 6.0);
    }
    if theta < std::f64::consts::PI - 1e-3 {
        return skew * (theta / sin);
    }
    // Near π the skew part vanishes: the axis comes from the symmetric part (1 − cos θ) n nᵀ.
    let s = (r + r.transpose()) / 2.0 - Matrix3::identity() * cos;
    let i = (0..3)
        .max_by(|&a, &b| s[(a, a)].total_cmp(&s[(b, b)]))
        .unwrap_or(0);
    let mut n: Vector3<f64> = s.column(i).into_owned()
        / (s[(i, i)].max(0.0).sqrt() * (1.0 - cos).max(f64::MIN_POSITIVE).sqrt());
    n /= n.norm();
    if n.dot(&skew) < 0.0 {
        n = -n;
    }
    n * theta
}

/// Right-trivialized differential of exp on so(3) (the left Jacobian).
pub fn dexp(x: &Vector3<f64>) -> Matrix3<f64> {
    let (_, b, c) = coefficients(x.norm());
    let xh = hat(x);
    Matrix3::identity() + xh * b + xh * xh * c
}

/// Inverse of [`dexp`]: I − x̂/2 + (1/θ²)(1 − (θ/2) cot(θ/2)) x̂².
pub fn dexp_inv(x: &Vector3<f64>) -> Matrix3<f64> {
    let theta = x.norm();
    let xh = hat(x);
    let d = if theta < SMALL_ANGLE {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        let half = theta / 2.0;
        (1.0 - half * half.cos() / half.sin()) / (theta * theta)
    };
    Matrix3::identity() - xh * 0.5 + xh * xh * d
}

/// The Cayley map so(3) → SO(3): cay(x) = I + 4/(4 + |x|²) (x̂ + x̂²/2) = (I − x̂/2)⁻¹(I + x̂/2).
pub fn cay(x: &Vector3<f64>) -> Matrix3<f64> {
    let xh = hat(x);
    Matrix3::identity() + (xh + xh * xh / 2.0) * (4.0 / (4.0 + x.norm_squared()))
}

/// The inverse Cayley map: 2 vee(R − Rᵀ) / (1 + tr R) (undefined at rotations by π).
pub fn cay_inv(r: &Matrix3<f64>) -> Vector3<f64> {
    vee(r) * (4.0 / (1.0 + r.trace()))
}

/// Right-trivialized differential of the Cayley map: 2/(4 + |x|²) (2I + x̂).
pub fn dcay(x: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * 2.0 + hat(x)) * (2.0 / (4.0 + x.norm_squared()))
}

/// Inverse of [`dcay`]: I − x̂/2 + x xᵀ/4.
pub fn dcay_inv(x: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() - hat(x) * 0.5 + x * x.transpose() * 0.25
}

/// An element of SE(3) as a rotation and a translation: p ↦ R p + t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Se3 {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Se3 {
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    pub fn matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    pub fn compose(&self, other: &Se3) -> Se3 {
        Se3 {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    pub fn inverse(&self) -> Se3 {
        let rt = self.rotation.transpose();
        Se3 {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Ad_g for twists ξ = (ω, v): [[R, 0], [t̂ R, R]].
    pub fn adjoint(&self) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rotation);
        m.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(hat(&self.translation) * self.rotation));
        m
    }
}

fn split(xi: &Vector6<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (
        xi.fixed_rows::<3>(0).into_owned(),
        xi.fixed_rows::<3>(3).into_owned(),
    )
}

/// V(ω) of the SE(3) exponential (eq 1.55): I + B ω̂ + C ω̂², equal to [`dexp`] on so(3).
pub fn se3_v(w: &Vector3<f64>) -> Matrix3<f64> {
    dexp(w)
}

/// exp: se(3) → SE(3) with the closed form (R, V v).
pub fn se3_exp(xi: &Vector6<f64>) -> Se3 {
    let (w, v) = split(xi);
    Se3 {
        rotation: so3_exp(&w),
        translation: se3_v(&w) * v,
    }
}

/// log: SE(3) → se(3): ω = log R, v = V(ω)⁻¹ t.
pub fn se3_log(g: &Se3) -> Vector6<f64> {
    let w = so3_log(&g.rotation);
    let v = dexp_inv(&w) * g.translation;
    Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z)
}

/// The Cayley map on se(3) (eq 3.32): (cay(ω), dcay(ω) v).
pub fn se3_cay(xi: &Vector6<f64>) -> Se3 {
    let (w, v) = split(xi);
    Se3 {
        rotation: cay(&w),
        translation: dcay(&w) * v,
    }
}

/// Inverse of [`se3_cay`] (eq 3.33): ω = cay⁻¹(R), v = dcay(ω)⁻¹ t.
pub fn se3_cay_inv(g: &Se3) -> Vector6<f64> {
    let w = cay_inv(&g.rotation);
    let v = dcay_inv(&w) * g.translation;
    Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z)
}

/// Right-trivialized differential of the se(3) Cayley map (the Ξ matrix of eq 3.34):
/// cay(ξ + δ) ≈ cay(dcay(ξ) δ)·cay(ξ). Block lower-triangular [[D, 0], [X, D]] with D = dcay(ω) and
/// X = −4/(4 + |ω|²)² (2v + ω × v) ωᵀ − 2/(4 + |ω|²) v̂ + (D v)^ D.
pub fn se3_dcay(xi: &Vector6<f64>) -> Matrix6<f64> {
    let (w, v) = split(xi);
    let n = 4.0 + w.norm_squared();
    let d = dcay(&w);
    let x = -(v * 2.0 + w.cross(&v)) * w.transpose() * (4.0 / (n * n)) - hat(&v) * (2.0 / n)
        + hat(&(d * v)) * d;
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&d);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&d);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&x);
    m
}

/// Inverse of [`se3_dcay`], by the block formula [[D⁻¹, 0], [−D⁻¹ X D⁻¹, D⁻¹]] with D⁻¹ = I − ω̂/2 + ωωᵀ/4.
pub fn se3_dcay_inv(xi: &Vector6<f64>) -> Matrix6<f64> {
    let d = se3_dcay(xi);
    let d_inv = dcay_inv(&xi.fixed_rows::<3>(0).into_owned());
    let x = d.fixed_view::<3, 3>(3, 0).into_owned();
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&d_inv);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&d_inv);
    m.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(-(d_inv * x * d_inv)));
    m
}

/// The linearization of [`se3_dcay_inv`] about ξ = 0 (eq 3.36): I − ½ ad_ξ.
pub fn se3_dcay_inv_linearized(xi: &Vector6<f64>) -> Matrix6<f64> {
    Matrix6::identity() - se3_ad(xi) * 0.5
}

/// ad_ξ for twists ξ = (ω, v): [[ω̂, 0], [v̂, ω̂]].
pub fn se3_ad(xi: &Vector6<f64>) -> Matrix6<f64> {
    let (w, v) = split(xi);
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&hat(&w));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&hat(&w));
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&hat(&v));
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_vector(rng: &mut ChaCha8Rng, scale: f64) -> Vector3<f64> {
        Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ) * scale
    }

    fn orthogonality_error(r: &Matrix3<f64>) -> f64 {
        (r.transpose() * r - Matrix3::identity()).norm()
    }

    #[test]
    fn hat_and_vee_are_inverse_and_hat_is_the_cross_product() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..100 {
            let (x, y) = (random_vector(&mut rng, 3.0), random_vector(&mut rng, 3.0));
            assert!((vee(&hat(&x)) - x).norm() < 1e-15);
            assert!((hat(&x) * y - x.cross(&y)).norm() < 1e-14);
        }
    }

    #[test]
    fn exp_and_log_are_inverse_including_near_zero_and_near_pi() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut cases: Vec<Vector3<f64>> =
            (0..2000).map(|_| random_vector(&mut rng, 1.8)).collect();
        for scale in [0.0, 1e-12, 1e-8, 1e-5, 1e-3] {
            cases.push(random_vector(&mut rng, 1.0).normalize() * scale);
        }
        for eps in [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-2] {
            cases.push(random_vector(&mut rng, 1.0).normalize() * (std::f64::consts::PI - eps));
        }
        for w in cases
            .into_iter()
            .filter(|w| w.norm() <= std::f64::consts::PI)
        {
            let r = so3_exp(&w);
            assert!(orthogonality_error(&r) < 1e-12, "{w}");
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            let back = so3_log(&r);
            // At exactly π, ω and −ω give the same rotation.
            let err = (back - w)
                .norm()
                .min(if w.norm() > std::f64::consts::PI - 0.01 {
                    (back + w).norm()
                } else {
                    f64::INFINITY
                });
            assert!(err < 1e-9 * (1.0 + w.norm()), "log(exp({w})) = {back}");
            assert!((so3_exp(&back) - r).norm() < 1e-12);
        }
    }

    #[test]
    fn cayley_and_its_inverse_are_inverse() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..2000 {
            let x = random_vector(&mut rng, 4.0);
            let r = cay(&x);
            assert!(orthogonality_error(&r) < 1e-12);
            assert!((cay_inv(&r) - x).norm() < 1e-10 * (1.0 + x.norm_squared()));
            // The two closed forms agree: (I − x̂/2)⁻¹(I + x̂/2).
            let other = (Matrix3::identity() - hat(&x) / 2.0)
                .try_inverse()
                .expect("invertible")
                * (Matrix3::identity() + hat(&x) / 2.0);
            assert!((other - r).norm() < 1e-12);
            assert!((dcay(&x) * dcay_inv(&x) - Matrix3::identity()).norm() < 1e-12);
            assert!((dexp(&x) * dexp_inv(&x) - Matrix3::identity()).norm() < 1e-10);
        }
    }

    /// exp(x + δ) ≈ exp(D δ) exp(x): the right-trivialized differential D, checked by central differences.
    fn check_differential(
        map: fn(&Vector3<f64>) -> Matrix3<f64>,
        diff: fn(&Vector3<f64>) -> Matrix3<f64>,
        x: &Vector3<f64>,
    ) {
        let h = 1e-6;
        let base_inv = map(x).transpose();
        for i in 0..3 {
            let mut e = Vector3::zeros();
            e[i] = h;
            let plus = vee(&(map(&(x + e)) * base_inv));
            let minus = vee(&(map(&(x - e)) * base_inv));
            let column = (plus - minus) / (2.0 * h);
            let expected = diff(x).column(i).into_owned();
            assert!(
                (column - expected).norm() < 1e-7,
                "column {i} at {x}: {column} vs {expected}"
            );
        }
    }

    #[test]
    fn differentials_match_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..200 {
            let x = random_vector(&mut rng, 2.0);
            check_differential(so3_exp, dexp, &x);
            check_differential(cay, dcay, &x);
        }
        check_differential(so3_exp, dexp, &Vector3::new(1e-6, -2e-6, 0.5e-6));
    }

    #[test]
    fn se3_cayley_differential_matches_finite_differences_and_inverts() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..200 {
            let (w, v) = (random_vector(&mut rng, 2.0), random_vector(&mut rng, 2.0));
            let xi = Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z);
            let base_inv = se3_cay(&xi).inverse();
            let h = 1e-6;
            let d = se3_dcay(&xi);
            for i in 0..6 {
                let mut e = Vector6::zeros();
                e[i] = h;
                let plus = se3_log(&se3_cay(&(xi + e)).compose(&base_inv));
                let minus = se3_log(&se3_cay(&(xi - e)).compose(&base_inv));
                let column = (plus - minus) / (2.0 * h);
                assert!(
                    (column - d.column(i)).norm() < 1e-7,
                    "column {i}: {column} vs {}",
                    d.column(i)
                );
            }
            assert!((d * se3_dcay_inv(&xi) - Matrix6::identity()).norm() < 1e-12);
            // The linearization agrees to first order.
            let small = xi * 1e-4;
            assert!((se3_dcay_inv_linearized(&small) - se3_dcay_inv(&small)).norm() < 1e-7);
        }
    }

    #[test]
    fn se3_maps_round_trip_and_ad_is_the_derivative_of_conjugation() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..500 {
            let (w, v) = (random_vector(&mut rng, 2.5), random_vector(&mut rng, 3.0));
            // Inside the injectivity radius of exp (|ω| < π).
            let w = if w.norm() > 3.0 {
                w * (3.0 / w.norm())
            } else {
                w
            };
            let xi = Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z);
            let g = se3_exp(&xi);
            assert!((se3_log(&g) - xi).norm() < 1e-9);
            let c = se3_cay(&xi);
            assert!((se3_cay_inv(&c) - xi).norm() < 1e-9);
            // Ad_g ξ' is the twist of g exp(ξ') g⁻¹.
            let eta = Vector6::new(0.3, -0.2, 0.1, 0.5, 0.4, -0.6) * 1e-6;
            let conj = g.compose(&se3_exp(&eta)).compose(&g.inverse());
            let err = (se3_log(&conj) - g.adjoint() * eta).norm();
            assert!(err < 1e-12, "Ad: {err}");
            // ad_ξ η = d/dt Ad_{exp(tξ)} η at t = 0.
            let t = 1e-6;
            let numeric = (se3_exp(&(xi * t)).adjoint() * eta
                - se3_exp(&(xi * -t)).adjoint() * eta)
                / (2.0 * t);
            assert!((numeric - se3_ad(&xi) * eta).norm() < 1e-12);
            // The matrix form agrees with the pair form.
            assert!((g.matrix() * g.inverse().matrix() - Matrix4::identity()).norm() < 1e-12);
        }
    }
}
