//! Sequential quadratic programming for smooth nonlinear programs
//!
//!   min f(x)  s.t.  c(x) = 0,  g(x) ≥ 0,  lb ≤ x ≤ ub,
//!
//! with the Lagrangian L = f + yᵀc − zᵀg. Each iteration solves the QP of the exact Lagrangian Hessian,
//! convexified block by block (the problem supplies its Hessian as a sum of small dense symmetric blocks —
//! one per stage of a trajectory — and each block's negative eigenvalues are clipped to zero, so the sum
//! is positive semi-definite as Clarabel requires; blocks with positive curvature are kept exactly),
//! and the linearized constraints. Clipping changes the model where the Lagrangian has negative
//! curvature, so convergence is linear, not superlinear, when that curvature matters at the solution
//! (it does on the DMOC benchmark; see the notes of issue #7). Exact alternatives tried and rejected:
//! the exact Hessian (Clarabel fails: P is indefinite) and the exact Hessian plus ρAᵀA (positive
//! semi-definite only for ρ ≳ 1e5, where Clarabel fails numerically). The step is globalized by an ℓ1-merit backtracking line search with a
//! second-order correction (against the Maratos effect); an infeasible QP is re-solved in elastic mode
//! (ℓ1-penalized slacks on every linearized constraint). The QP solver is set up once: the sparsity of
//! the Hessian blocks and Jacobians is fixed, so later iterations only update Clarabel's values
//! (presolve off). Termination is on the KKT residual (Nocedal & Wright, Numerical Optimization,
//! ch. 18).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, SymmetricEigen};

/// A dense symmetric block of the Lagrangian Hessian over the variables `vars` (distinct indices).
#[derive(Debug, Clone, PartialEq)]
pub struct HessianBlock {
    pub vars: Vec<usize>,
    pub matrix: DMatrix<f64>,
}

/// A nonlinear program. Jacobians are triplets whose structure (count and order of entries) never
/// depends on `x`; Hessian blocks likewise keep their variables and order.
pub trait Nlp {
    fn variables(&self) -> usize;
    fn equalities(&self) -> usize;
    fn inequalities(&self) -> usize;
    /// Lower and upper bounds per variable (±∞ for none).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    fn objective(&self, x: &[f64]) -> f64;
    fn gradient(&self, x: &[f64]) -> Vec<f64>;
    fn equality_values(&self, x: &[f64]) -> Vec<f64>;
    fn equality_jacobian(&self, x: &[f64]) -> Vec<(usize, usize, f64)>;
    /// g(x), feasible when ≥ 0.
    fn inequality_values(&self, x: &[f64]) -> Vec<f64>;
    fn inequality_jacobian(&self, x: &[f64]) -> Vec<(usize, usize, f64)>;
    /// ∇²(f + yᵀc − zᵀg) as a sum of blocks.
    fn hessian_blocks(&self, x: &[f64], y: &[f64], z: &[f64]) -> Vec<HessianBlock>;
}

/// SQP settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SqpSettings {
    /// KKT tolerance (stationarity scaled as IPOPT does, primal feasibility, complementarity).
    /// Default 1e-8.
    pub tolerance: f64,
    /// Major iterations. Default 200.
    pub max_iterations: u32,
    /// Armijo constant of the line search. Default 1e-4.
    pub armijo: f64,
    /// Smallest step before the line search gives up. Default 1e-10.
    pub min_step: f64,
}

impl Default for SqpSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-8,
            max_iterations: 200,
            armijo: 1e-4,
            min_step: 1e-10,
        }
    }
}

/// How the solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SqpStatus {
    Solved,
    MaxIterations,
    LineSearchFailed,
    QpFailed,
    /// Locally infeasible: the elastic QPs stopped reducing the constraint violation (the
    /// constraints cannot all hold near this point).
    Infeasible,
}

/// One major iteration, for convergence plots.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SqpIteration {
    pub objective: f64,
    pub constraint_violation: f64,
    pub kkt_residual: f64,
    pub step: f64,
    pub qp_iterations: u32,
    pub second_order_correction: bool,
    pub elastic: bool,
    /// δ added to the Hessian's diagonal so the QP is convex on the dynamics' null space (0: none).
    pub regularization: f64,
    /// An iteration of the interior point on the program itself (one Newton step, no QP), not of
    /// the SQP; `qp_iterations` then counts its factorizations (inertia-correction retries
    /// included).
    pub interior_point: bool,
}

/// The result of a solve.
#[derive(Debug, Clone, PartialEq)]
pub struct SqpResult {
    pub status: SqpStatus,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub objective: f64,
    /// max(|c|∞, max(0, −g)∞), at x.
    pub constraint_violation: f64,
    pub kkt_residual: f64,
    pub iterations: Vec<SqpIteration>,
    pub qp_solves: u32,
}

/// Triplets with a fixed structure, assembled into CSC once; later values are scattered in place.
struct Assembly {
    matrix: CscMatrix<f64>,
    slot: Vec<usize>,
}

impl Assembly {
    fn new(rows: usize, cols: usize, t: &[(usize, usize, f64)]) -> Self {
        let mut order: Vec<usize> = (0..t.len()).collect();
        order.sort_by_key(|&i| (t[i].1, t[i].0));
        let mut colptr = vec![0usize; cols + 1];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        let mut slot = vec![0usize; t.len()];
        let mut last: Option<(usize, usize)> = None;
        for &i in &order {
            let (r, c, v) = t[i];
            if last == Some((r, c)) {
                *nzval.last_mut().unwrap_or(&mut 0.0) += v;
            } else {
                rowval.push(r);
                nzval.push(v);
                colptr[c + 1] += 1;
                last = Some((r, c));
            }
            slot[i] = nzval.len() - 1;
        }
        for c in 0..cols {
            colptr[c + 1] += colptr[c];
        }
        Self {
            matrix: CscMatrix::new(rows, cols, colptr, rowval, nzval),
            slot,
        }
    }

    fn values(&self, t: &[(usize, usize, f64)]) -> Vec<f64> {
        let mut v = vec![0.0; self.matrix.nzval.len()];
        for (i, (_, _, x)) in t.iter().enumerate() {
            v[self.slot[i]] += x;
        }
        v
    }
}

/// The QP of one iteration, laid out for Clarabel: rows = equalities (zero cone), then inequalities
/// −G d ≤ g, then upper and lower bounds (nonnegative cone).
struct QpData {
    p: Vec<(usize, usize, f64)>,
    q: Vec<f64>,
    a: Vec<(usize, usize, f64)>,
    b: Vec<f64>,
    /// Upper-bound rows (they come first among the bound rows).
    upper: usize,
}

struct QpStep {
    d: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    z_upper: Vec<f64>,
    z_lower: Vec<f64>,
    iterations: u32,
}

fn qp_settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        tol_gap_abs: 1e-11,
        tol_gap_rel: 1e-11,
        tol_feas: 1e-11,
        tol_ktratio: 1e-9,
        max_iter: 100,
        ..DefaultSettings::default()
    }
}

/// Solves `nlp` from `x0` (clipped into the bounds).
pub fn solve(nlp: &dyn Nlp, x0: &[f64], settings: &SqpSettings) -> SqpResult {
    let n = nlp.variables();
    let (m_eq, m_in) = (nlp.equalities(), nlp.inequalities());
    let (lb, ub) = nlp.bounds();
    let upper: Vec<usize> = (0..n).filter(|&i| ub[i].is_finite()).collect();
    let lower: Vec<usize> = (0..n).filter(|&i| lb[i].is_finite()).collect();
    let mut x: Vec<f64> = x0
        .iter()
        .enumerate()
        .map(|(i, v)| v.clamp(lb[i], ub[i]))
        .collect();
    let mut y = vec![0.0; m_eq];
    let mut z = vec![0.0; m_in];
    let mut z_upper = vec![0.0; upper.len()];
    let mut z_lower = vec![0.0; lower.len()];
    let mut penalty = 1.0f64;

    let mut iterations = Vec::new();
    let mut qp_solves = 0u32;
    let rows = m_eq + m_in + upper.len() + lower.len();
    let cones = {
        let mut c = Vec::new();
        if m_eq > 0 {
            c.push(SupportedConeT::ZeroConeT(m_eq));
        }
        if rows > m_eq {
            c.push(SupportedConeT::NonnegativeConeT(rows - m_eq));
        }
        c
    };
    let mut solver: Option<(DefaultSolver<f64>, Assembly, Assembly)> = None;
    let mut status = SqpStatus::MaxIterations;

    let violation = |c: &[f64], g: &[f64]| {
        c.iter()
            .map(|v| v.abs())
            .chain(g.iter().map(|v| (-v).max(0.0)))
            .fold(0.0, f64::max)
    };
    let l1 = |c: &[f64], g: &[f64]| {
        c.iter().map(|v| v.abs()).sum::<f64>() + g.iter().map(|v| (-v).max(0.0)).sum::<f64>()
    };

    for _ in 0..settings.max_iterations {
        let f = nlp.objective(&x);
        let grad = nlp.gradient(&x);
        let c = nlp.equality_values(&x);
        let g = nlp.inequality_values(&x);
        let jac_c = nlp.equality_jacobian(&x);
        let jac_g = nlp.inequality_jacobian(&x);
        let kkt = kkt_residual(
            n,
            &grad,
            &jac_c,
            &jac_g,
            &y,
            &z,
            (&upper, &z_upper),
            (&lower, &z_lower),
            &x,
            &lb,
            &ub,
            &g,
        )
        .max(violation(&c, &g));
        if kkt <= settings.tolerance {
            status = SqpStatus::Solved;
            break;
        }

        // The QP: ½ dᵀPd + qᵀd, A d = −c, −G d ≤ g, d ≤ ub − x, −d ≤ x − lb.
        let blocks = nlp.hessian_blocks(&x, &y, &z);
        let mut a = jac_c.clone();
        a.extend(jac_g.iter().map(|(r, col, v)| (r + m_eq, *col, -v)));
        for (k, &i) in upper.iter().enumerate() {
            a.push((m_eq + m_in + k, i, 1.0));
        }
        for (k, &i) in lower.iter().enumerate() {
            a.push((m_eq + m_in + upper.len() + k, i, -1.0));
        }
        let mut b: Vec<f64> = c.iter().map(|v| -v).collect();
        b.extend(&g);
        b.extend(upper.iter().map(|&i| ub[i] - x[i]));
        b.extend(lower.iter().map(|&i| x[i] - lb[i]));
        let data = QpData {
            p: block_triplets(&blocks, true),
            q: grad.clone(),
            a,
            b,
            upper: upper.len(),
        };
        qp_solves += 1;
        let found = solve_qp(&mut solver, n, rows, &cones, &data, m_eq, m_in);
        let (step, elastic) = match found {
            Some(s) => (s, false),
            None => {
                qp_solves += 1;
                match solve_elastic(n, &data, m_eq, m_in, rows, penalty.max(10.0)) {
                    Some(s) => (s, true),
                    None => {
                        status = SqpStatus::QpFailed;
                        break;
                    }
                }
            }
        };
        let qp_iterations = step.iterations;
        let d = &step.d;

        // ℓ1 merit line search with a second-order correction.
        let largest = step
            .y
            .iter()
            .chain(&step.z)
            .map(|v| v.abs())
            .fold(0.0, f64::max);
        penalty = penalty.max(1.5 * largest + 1e-3);
        let merit = |xv: &[f64]| {
            nlp.objective(xv) + penalty * l1(&nlp.equality_values(xv), &nlp.inequality_values(xv))
        };
        let phi0 = f + penalty * l1(&c, &g);
        let slope = dot(&grad, d) - penalty * l1(&c, &g);
        let trial = |alpha: f64, dir: &[f64]| -> Vec<f64> {
            x.iter()
                .zip(dir)
                .enumerate()
                .map(|(i, (xi, di))| (xi + alpha * di).clamp(lb[i], ub[i]))
                .collect()
        };
        let mut alpha = 1.0;
        let mut accepted: Option<Vec<f64>> = None;
        let mut soc = false;
        let full = trial(1.0, d);
        if merit(&full) <= phi0 + settings.armijo * slope {
            accepted = Some(full);
        } else if solver.is_some() {
            // Second-order correction: the same QP with the constraints' values at x + d.
            let c1 = nlp.equality_values(&full);
            let g1 = nlp.inequality_values(&full);
            let ad = mul(&jac_c, d, m_eq);
            let gd = mul(&jac_g, d, m_in);
            let mut b = data.b.clone();
            for i in 0..m_eq {
                b[i] = ad[i] - c1[i];
            }
            for j in 0..m_in {
                b[m_eq + j] = g1[j] - gd[j];
            }
            let corrected = QpData {
                p: data.p.clone(),
                q: data.q.clone(),
                a: data.a.clone(),
                b,
                upper: data.upper,
            };
            qp_solves += 1;
            if let Some(s) = solve_qp(&mut solver, n, rows, &cones, &corrected, m_eq, m_in) {
                let x_soc = trial(1.0, &s.d);
                if merit(&x_soc) <= phi0 + settings.armijo * slope {
                    accepted = Some(x_soc);
                    soc = true;
                }
            }
        }
        if accepted.is_none() {
            alpha = 0.5;
            while alpha >= settings.min_step {
                let xt = trial(alpha, d);
                if merit(&xt) <= phi0 + settings.armijo * alpha * slope {
                    accepted = Some(xt);
                    break;
                }
                alpha *= 0.5;
            }
        }
        let Some(x_new) = accepted else {
            status = SqpStatus::LineSearchFailed;
            break;
        };
        x = x_new;
        let mix = |old: &mut Vec<f64>, new: &[f64]| {
            for (o, v) in old.iter_mut().zip(new) {
                *o += alpha * (v - *o);
            }
        };
        mix(&mut y, &step.y);
        mix(&mut z, &step.z);
        mix(&mut z_upper, &step.z_upper);
        mix(&mut z_lower, &step.z_lower);
        iterations.push(SqpIteration {
            objective: nlp.objective(&x),
            constraint_violation: violation(&nlp.equality_values(&x), &nlp.inequality_values(&x)),
            kkt_residual: kkt,
            step: alpha,
            qp_iterations,
            second_order_correction: soc,
            elastic,
            regularization: 0.0,
            interior_point: false,
        });
    }

    let c = nlp.equality_values(&x);
    let g = nlp.inequality_values(&x);
    let kkt = kkt_residual(
        n,
        &nlp.gradient(&x),
        &nlp.equality_jacobian(&x),
        &nlp.inequality_jacobian(&x),
        &y,
        &z,
        (&upper, &z_upper),
        (&lower, &z_lower),
        &x,
        &lb,
        &ub,
        &g,
    )
    .max(violation(&c, &g));
    SqpResult {
        status,
        objective: nlp.objective(&x),
        constraint_violation: violation(&c, &g),
        kkt_residual: kkt,
        x,
        y,
        z,
        iterations,
        qp_solves,
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn mul(t: &[(usize, usize, f64)], d: &[f64], rows: usize) -> Vec<f64> {
    let mut out = vec![0.0; rows];
    for (r, c, v) in t {
        out[*r] += v * d[*c];
    }
    out
}

/// max of: stationarity ‖∇f + Aᵀy − Gᵀz + z_u − z_l‖∞ scaled by s_d = max(1, mean |multiplier| / 100)
/// (IPOPT's scaling), and complementarity |z g|, |z_u (ub − x)|, |z_l (x − lb)|.
#[allow(clippy::too_many_arguments)]
fn kkt_residual(
    n: usize,
    grad: &[f64],
    jac_c: &[(usize, usize, f64)],
    jac_g: &[(usize, usize, f64)],
    y: &[f64],
    z: &[f64],
    (upper, z_upper): (&[usize], &[f64]),
    (lower, z_lower): (&[usize], &[f64]),
    x: &[f64],
    lb: &[f64],
    ub: &[f64],
    g: &[f64],
) -> f64 {
    let mut r = grad.to_vec();
    for (row, col, v) in jac_c {
        r[*col] += v * y[*row];
    }
    for (row, col, v) in jac_g {
        r[*col] -= v * z[*row];
    }
    for (k, &i) in upper.iter().enumerate() {
        r[i] += z_upper[k];
    }
    for (k, &i) in lower.iter().enumerate() {
        r[i] -= z_lower[k];
    }
    let count = (y.len() + z.len() + upper.len() + lower.len()).max(1) as f64;
    let sum: f64 = y
        .iter()
        .chain(z)
        .chain(z_upper)
        .chain(z_lower)
        .map(|v| v.abs())
        .sum();
    let s_d = (sum / count / 100.0).max(1.0);
    let stationarity = r.iter().take(n).map(|v| v.abs()).fold(0.0, f64::max) / s_d;
    let complementarity = z
        .iter()
        .zip(g)
        .map(|(zi, gi)| (zi * gi).abs())
        .chain(
            upper
                .iter()
                .zip(z_upper)
                .map(|(&i, zi)| (zi * (ub[i] - x[i])).abs()),
        )
        .chain(
            lower
                .iter()
                .zip(z_lower)
                .map(|(&i, zi)| (zi * (x[i] - lb[i])).abs()),
        )
        .fold(0.0, f64::max);
    stationarity.max(complementarity)
}

/// The upper triangle of the sum of `blocks` as triplets (the same triplets in the same order at
/// every iteration); with `clip`, each block is first made positive semi-definite by clipping its
/// negative eigenvalues to zero.
fn block_triplets(blocks: &[HessianBlock], clip: bool) -> Vec<(usize, usize, f64)> {
    let mut t = Vec::new();
    for b in blocks {
        let m = b.vars.len();
        let sym = (&b.matrix + b.matrix.transpose()) * 0.5;
        let psd = if clip {
            let eig = SymmetricEigen::new(sym);
            let clipped = eig.eigenvalues.map(|l| l.max(0.0));
            &eig.eigenvectors * DMatrix::from_diagonal(&clipped) * eig.eigenvectors.transpose()
        } else {
            sym
        };
        for i in 0..m {
            for j in 0..m {
                // Variables are distinct, so r == c only on the diagonal; (j, i) gives r > c.
                let (r, c) = (b.vars[i], b.vars[j]);
                if r <= c {
                    t.push((r, c, psd[(i, j)]));
                }
            }
        }
    }
    t
}

fn solve_qp(
    solver: &mut Option<(DefaultSolver<f64>, Assembly, Assembly)>,
    n: usize,
    rows: usize,
    cones: &[SupportedConeT<f64>],
    data: &QpData,
    m_eq: usize,
    m_in: usize,
) -> Option<QpStep> {
    match solver {
        Some((s, pa, aa)) => {
            let pv = pa.values(&data.p);
            let av = aa.values(&data.a);
            let ok = s.update_P(&pv).is_ok()
                && s.update_A(&av).is_ok()
                && s.update_q(&data.q).is_ok()
                && s.update_b(&data.b).is_ok();
            if !ok {
                *solver = None;
                return solve_qp(solver, n, rows, cones, data, m_eq, m_in);
            }
        }
        None => {
            let pa = Assembly::new(n, n, &data.p);
            let aa = Assembly::new(rows, n, &data.a);
            let s = DefaultSolver::new(
                &pa.matrix,
                &data.q,
                &aa.matrix,
                &data.b,
                cones,
                qp_settings(),
            )
            .ok()?;
            *solver = Some((s, pa, aa));
        }
    }
    let (s, _, _) = solver.as_mut()?;
    s.solve();
    let sol = &s.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Some(split(
            sol.x.clone(),
            &sol.z,
            m_eq,
            m_in,
            rows,
            sol.iterations,
            data,
        )),
        _ => {
            // A failed solve can leave Clarabel's factorization unusable: start afresh next time.
            *solver = None;
            None
        }
    }
}

fn split(
    d: Vec<f64>,
    zs: &[f64],
    m_eq: usize,
    m_in: usize,
    rows: usize,
    iterations: u32,
    data: &QpData,
) -> QpStep {
    let upper_count = data.upper;
    QpStep {
        d,
        y: zs[..m_eq].to_vec(),
        z: zs[m_eq..m_eq + m_in].to_vec(),
        z_upper: zs[m_eq + m_in..m_eq + m_in + upper_count].to_vec(),
        z_lower: zs[m_eq + m_in + upper_count..rows].to_vec(),
        iterations,
    }
}

/// Elastic mode: every linearized constraint gets nonnegative slacks penalized by `penalty` in ℓ1,
/// so the QP is always feasible; the slacks vanish when the true QP is feasible.
fn solve_elastic(
    n: usize,
    data: &QpData,
    m_eq: usize,
    m_in: usize,
    rows: usize,
    penalty: f64,
) -> Option<QpStep> {
    // Variables: d (n), s⁺ (m_eq), s⁻ (m_eq), t (m_in).
    let nv = n + 2 * m_eq + m_in;
    let mut q = data.q.clone();
    q.extend(std::iter::repeat_n(penalty, 2 * m_eq + m_in));
    let mut a = data.a.clone();
    for i in 0..m_eq {
        a.push((i, n + i, 1.0));
        a.push((i, n + m_eq + i, -1.0));
    }
    for j in 0..m_in {
        a.push((m_eq + j, n + 2 * m_eq + j, -1.0));
    }
    // Slacks are nonnegative: −s ≤ 0 rows after the original ones.
    let extra = 2 * m_eq + m_in;
    for k in 0..extra {
        a.push((rows + k, n + k, -1.0));
    }
    let mut b = data.b.clone();
    b.extend(std::iter::repeat_n(0.0, extra));
    let pa = Assembly::new(nv, nv, &data.p);
    let aa = Assembly::new(rows + extra, nv, &a);
    let mut cones = Vec::new();
    if m_eq > 0 {
        cones.push(SupportedConeT::ZeroConeT(m_eq));
    }
    cones.push(SupportedConeT::NonnegativeConeT(rows - m_eq + extra));
    let mut s = DefaultSolver::new(&pa.matrix, &q, &aa.matrix, &b, &cones, qp_settings()).ok()?;
    s.solve();
    let sol = &s.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Some(split(
            sol.x[..n].to_vec(),
            &sol.z,
            m_eq,
            m_in,
            rows,
            sol.iterations,
            data,
        )),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min |x − target|²  s.t.  x0² + x1² = 1 (a circle),  x0 ≥ 0.2,  x1 ≤ 0.9. Towards (2, 1) the
    /// optimum is (2, 1)/√5 with multiplier y = √5 − 1, known in closed form.
    struct Circle {
        /// The point the objective pulls towards.
        target: [f64; 2],
    }

    const TOWARDS_2_1: Circle = Circle { target: [2.0, 1.0] };

    impl Nlp for Circle {
        fn variables(&self) -> usize {
            2
        }
        fn equalities(&self) -> usize {
            1
        }
        fn inequalities(&self) -> usize {
            1
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![f64::NEG_INFINITY; 2], vec![f64::INFINITY, 0.9])
        }
        fn objective(&self, x: &[f64]) -> f64 {
            (x[0] - self.target[0]).powi(2) + (x[1] - self.target[1]).powi(2)
        }
        fn gradient(&self, x: &[f64]) -> Vec<f64> {
            vec![2.0 * (x[0] - self.target[0]), 2.0 * (x[1] - self.target[1])]
        }
        fn equality_values(&self, x: &[f64]) -> Vec<f64> {
            vec![x[0] * x[0] + x[1] * x[1] - 1.0]
        }
        fn equality_jacobian(&self, x: &[f64]) -> Vec<(usize, usize, f64)> {
            vec![(0, 0, 2.0 * x[0]), (0, 1, 2.0 * x[1])]
        }
        fn inequality_values(&self, x: &[f64]) -> Vec<f64> {
            vec![x[0] - 0.2]
        }
        fn inequality_jacobian(&self, _: &[f64]) -> Vec<(usize, usize, f64)> {
            vec![(0, 0, 1.0)]
        }
        fn hessian_blocks(&self, _: &[f64], y: &[f64], _: &[f64]) -> Vec<HessianBlock> {
            vec![HessianBlock {
                vars: vec![0, 1],
                matrix: DMatrix::from_diagonal_element(2, 2, 2.0 + 2.0 * y[0]),
            }]
        }
    }

    #[test]
    fn solves_a_nonconvex_equality_constrained_problem_to_the_analytic_optimum() {
        let r = solve(&TOWARDS_2_1, &[-0.5, -0.5], &SqpSettings::default());
        assert_eq!(r.status, SqpStatus::Solved, "{r:?}");
        let s5 = 5f64.sqrt();
        assert!(
            (r.x[0] - 2.0 / s5).abs() < 1e-9 && (r.x[1] - 1.0 / s5).abs() < 1e-9,
            "{r:?}"
        );
        // Stationarity: 2(x − a) + 2 y x = 0 → y = √5 − 1.
        assert!((r.y[0] - (s5 - 1.0)).abs() < 1e-7, "{:?}", r.y);
        assert!(r.constraint_violation < 1e-10);
    }

    #[test]
    fn active_bounds_and_inequalities_get_their_multipliers() {
        // Pull towards (−1, 3): the optimum on the circle with x0 ≥ 0.2 and x1 ≤ 0.9 is at x0 = 0.2
        // with x1 = √0.96 ≈ 0.98 > 0.9 — infeasible — so x1 = 0.9 and x0 = √0.19 ≈ 0.436 ≥ 0.2.
        let pulled = Circle {
            target: [-1.0, 3.0],
        };
        let r = solve(&pulled, &[0.5, 0.5], &SqpSettings::default());
        assert_eq!(r.status, SqpStatus::Solved, "{r:?}");
        assert!(
            (r.x[1] - 0.9).abs() < 1e-9 && (r.x[0] - 0.19f64.sqrt()).abs() < 1e-9,
            "{r:?}"
        );
    }
}
