//! Dense products of the Riccati recursion's fixed-size blocks (12 × 12, 12 × 4, 4 × 4), written as
//! plain column loops that are always inlined: inside the recursion (compiled once more for AVX2 and
//! FMA, chosen at run time) they vectorize, where nalgebra's generic products stay out-of-line calls
//! on the baseline instruction set. Every output entry is summed in the same order whichever
//! instruction set runs (LLVM neither reassociates nor fuses floating-point operations unless asked),
//! so both versions should give the same bits (not yet checked on a machine without AVX2).

use nalgebra::SMatrix;

/// `out ← beta·out + alpha·a·b` (column-major axpy form).
#[inline(always)]
pub fn mul_add<const R: usize, const K: usize, const C: usize>(
    out: &mut SMatrix<f64, R, C>,
    alpha: f64,
    a: &SMatrix<f64, R, K>,
    b: &SMatrix<f64, K, C>,
    beta: f64,
) {
    let (a, b) = (a.as_slice(), b.as_slice());
    for (j, column) in out.as_mut_slice().chunks_exact_mut(R).enumerate() {
        if beta == 0.0 {
            column.fill(0.0);
        } else if beta != 1.0 {
            column.iter_mut().for_each(|v| *v *= beta);
        }
        for (l, a_l) in a.chunks_exact(R).enumerate() {
            let scale = alpha * b[l + j * K];
            for (o, a) in column.iter_mut().zip(a_l) {
                *o += a * scale;
            }
        }
    }
}

/// `out ← beta·out + alpha·aᵀ·b`: for matrices through the transpose of `a` (a copy of K·R entries,
/// small beside the K·R·C multiplications, so the inner loop runs along contiguous columns), for
/// vectors by dot products.
#[inline(always)]
pub fn tr_mul_add<const R: usize, const K: usize, const C: usize>(
    out: &mut SMatrix<f64, R, C>,
    alpha: f64,
    a: &SMatrix<f64, K, R>,
    b: &SMatrix<f64, K, C>,
    beta: f64,
) {
    if C < 4 {
        // Matrix–vector products: one dot product per entry, no transpose.
        let (a, b) = (a.as_slice(), b.as_slice());
        for (j, column) in out.as_mut_slice().chunks_exact_mut(R).enumerate() {
            let b_j = &b[j * K..(j + 1) * K];
            for (o, a_i) in column.iter_mut().zip(a.chunks_exact(K)) {
                let dot: f64 = a_i.iter().zip(b_j).map(|(a, b)| a * b).sum();
                *o = if beta == 0.0 { 0.0 } else { *o * beta } + alpha * dot;
            }
        }
    } else {
        let at: SMatrix<f64, R, K> = a.transpose();
        mul_add(out, alpha, &at, b, beta);
    }
}

/// The Cholesky factor L (lower) of a 4 × 4 matrix, with the reciprocals of its diagonal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cholesky4 {
    l: SMatrix<f64, 4, 4>,
    inv_diag: [f64; 4],
}

impl Cholesky4 {
    /// Factors `m` (its lower triangle is read); `None` unless it is positive definite.
    #[inline(always)]
    pub fn new(m: &SMatrix<f64, 4, 4>) -> Option<Self> {
        let mut l = SMatrix::<f64, 4, 4>::zeros();
        let mut inv_diag = [0.0; 4];
        for j in 0..4 {
            let mut d = m[(j, j)];
            for p in 0..j {
                d -= l[(j, p)] * l[(j, p)];
            }
            // Also rejects NaN.
            if d.is_nan() || d <= 0.0 {
                return None;
            }
            let root = d.sqrt();
            l[(j, j)] = root;
            inv_diag[j] = 1.0 / root;
            for i in j + 1..4 {
                let mut v = m[(i, j)];
                for p in 0..j {
                    v -= l[(i, p)] * l[(j, p)];
                }
                // Divided, not multiplied by the reciprocal: correctly rounded, as nalgebra's.
                l[(i, j)] = v / root;
            }
        }
        Some(Self { l, inv_diag })
    }

    /// `b ← −(LLᵀ)⁻¹ b`, column by column.
    #[inline(always)]
    pub fn solve_negated<const C: usize>(&self, b: &mut SMatrix<f64, 4, C>) {
        for column in b.as_mut_slice().chunks_exact_mut(4) {
            for i in 0..4 {
                let (done, rest) = column.split_at_mut(i);
                let mut v = rest[0];
                for (p, y) in done.iter().enumerate() {
                    v -= self.l[(i, p)] * y;
                }
                rest[0] = v * self.inv_diag[i];
            }
            for i in (0..4).rev() {
                let (head, done) = column.split_at_mut(i + 1);
                let mut v = head[i];
                for (p, x) in done.iter().enumerate() {
                    v -= self.l[(i + 1 + p, i)] * x;
                }
                head[i] = v * self.inv_diag[i];
            }
            column.iter_mut().for_each(|v| *v = -*v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random<const R: usize, const C: usize>(rng: &mut ChaCha8Rng) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|_, _| rng.random_range(-1.0..1.0))
    }

    #[test]
    fn products_match_nalgebra() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200 {
            let (a, b, c): (
                SMatrix<f64, 12, 4>,
                SMatrix<f64, 4, 12>,
                SMatrix<f64, 12, 12>,
            ) = (random(&mut rng), random(&mut rng), random(&mut rng));
            let (alpha, beta) = (rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
            for beta in [0.0, 1.0, beta] {
                let mut out = c;
                mul_add(&mut out, alpha, &a, &b, beta);
                assert!((out - (c * beta + a * b * alpha)).amax() < 1e-12);
                let mut out = c;
                tr_mul_add(&mut out, alpha, &b, &b, beta);
                assert!((out - (c * beta + b.transpose() * b * alpha)).amax() < 1e-12);
                let mut out = b;
                tr_mul_add(&mut out, alpha, &a, &c, beta);
                assert!((out - (b * beta + a.transpose() * c * alpha)).amax() < 1e-12);
                let v: SMatrix<f64, 12, 1> = c.column(0).into_owned();
                let mut out = a.column(1).into_owned();
                tr_mul_add(&mut out, alpha, &c, &v, beta);
                assert!((out - (a.column(1) * beta + c.transpose() * v * alpha)).amax() < 1e-12);
            }
        }
    }

    #[test]
    fn cholesky_solves_positive_definite_systems_and_rejects_the_others() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..200 {
            let g: SMatrix<f64, 4, 4> = random(&mut rng);
            let m = g * g.transpose() + SMatrix::<f64, 4, 4>::identity() * 0.1;
            let rhs: SMatrix<f64, 4, 12> = random(&mut rng);
            let mut x = rhs;
            Cholesky4::new(&m)
                .expect("positive definite")
                .solve_negated(&mut x);
            assert!((m * x + rhs).amax() < 1e-9);
            // Shifted to a smallest eigenvalue of −shift: not positive definite.
            let shift = rng.random_range(1e-6..3.0);
            let lowest = m.symmetric_eigenvalues().min();
            let indefinite = m - SMatrix::<f64, 4, 4>::identity() * (lowest + shift);
            assert!(Cholesky4::new(&indefinite).is_none());
        }
    }
}
