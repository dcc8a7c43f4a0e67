//! The Euclidean SQP step for smooth nonlinear programs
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
//! semi-definite only for ρ ≳ 1e5, where Clarabel fails numerically). The step is globalized by
//! [`super::globalization`] with [`Globalization::clipped`]'s rules; in elastic mode every
//! linearized constraint gets ℓ1-penalized slacks. The QP solver is set up once: the sparsity of
//! the Hessian blocks and Jacobians is fixed, so later iterations only update Clarabel's values
//! (presolve off). Termination is on the KKT residual (Nocedal & Wright, Numerical Optimization,
//! ch. 18).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, SymmetricEigen};

use super::globalization::{
    self, Correction, Globalization, Linearized, QpFailure, QpMode, QpOutcome, QpStep, SqpStep,
};
use super::{SqpIteration, SqpStatus};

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

struct QpSolution {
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

/// Solves `nlp` from `x0` (clipped into the bounds) with the clipped-Hessian globalization
/// ([`Globalization::clipped`]).
pub fn solve(nlp: &dyn Nlp, x0: &[f64], settings: &SqpSettings) -> SqpResult {
    let rules = Globalization {
        armijo: settings.armijo,
        min_step: settings.min_step,
        ..Globalization::clipped(settings.tolerance, settings.max_iterations)
    };
    solve_with(nlp, x0, &rules)
}

/// [`solve`] with any globalization rules.
pub fn solve_with(nlp: &dyn Nlp, x0: &[f64], rules: &Globalization) -> SqpResult {
    let mut step = ClarabelStep::new(nlp);
    let x0: Vec<f64> = x0
        .iter()
        .enumerate()
        .map(|(i, v)| v.clamp(step.lb[i], step.ub[i]))
        .collect();
    let run = globalization::solve(&mut step, x0, rules);
    let (x, duals) = (run.x, run.y);
    let c = nlp.equality_values(&x);
    let g = nlp.inequality_values(&x);
    let kkt = step.kkt(&x, &duals, &nlp.gradient(&x), &c, &g);
    SqpResult {
        status: run.status,
        objective: nlp.objective(&x),
        constraint_violation: violation(&c, &g),
        kkt_residual: kkt,
        x,
        y: duals.y,
        z: duals.z,
        iterations: run.iterations,
        qp_solves: run.qp_solves,
    }
}

/// The multipliers of c (y), g (z) and the finite upper and lower bounds.
#[derive(Debug, Clone)]
pub struct ClarabelDuals {
    y: Vec<f64>,
    z: Vec<f64>,
    z_upper: Vec<f64>,
    z_lower: Vec<f64>,
}

/// The program at the current linearization point.
struct At {
    x: Vec<f64>,
    grad: Vec<f64>,
    c: Vec<f64>,
    g: Vec<f64>,
    jac_c: Vec<(usize, usize, f64)>,
    jac_g: Vec<(usize, usize, f64)>,
    duals: ClarabelDuals,
    /// The QP, assembled at its first solve.
    qp: Option<QpData>,
}

/// The Euclidean SQP step: the QP of the clipped Hessian blocks and the linearized constraints,
/// solved by Clarabel (set up once, later iterations update its values).
pub struct ClarabelStep<'a> {
    nlp: &'a dyn Nlp,
    n: usize,
    m_eq: usize,
    m_in: usize,
    lb: Vec<f64>,
    ub: Vec<f64>,
    upper: Vec<usize>,
    lower: Vec<usize>,
    rows: usize,
    cones: Vec<SupportedConeT<f64>>,
    solver: Option<(DefaultSolver<f64>, Assembly, Assembly)>,
    at: Option<At>,
    /// c and g at the last trial point (for the second-order correction).
    trial: (Vec<f64>, Vec<f64>),
}

impl<'a> ClarabelStep<'a> {
    pub fn new(nlp: &'a dyn Nlp) -> Self {
        let n = nlp.variables();
        let (m_eq, m_in) = (nlp.equalities(), nlp.inequalities());
        let (lb, ub) = nlp.bounds();
        let upper: Vec<usize> = (0..n).filter(|&i| ub[i].is_finite()).collect();
        let lower: Vec<usize> = (0..n).filter(|&i| lb[i].is_finite()).collect();
        let rows = m_eq + m_in + upper.len() + lower.len();
        let mut cones = Vec::new();
        if m_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(m_eq));
        }
        if rows > m_eq {
            cones.push(SupportedConeT::NonnegativeConeT(rows - m_eq));
        }
        Self {
            nlp,
            n,
            m_eq,
            m_in,
            lb,
            ub,
            upper,
            lower,
            rows,
            cones,
            solver: None,
            at: None,
            trial: (Vec::new(), Vec::new()),
        }
    }

    /// The KKT residual ([`kkt_residual`]) with the constraint violation.
    fn kkt(&self, x: &[f64], d: &ClarabelDuals, grad: &[f64], c: &[f64], g: &[f64]) -> f64 {
        kkt_residual(
            self.n,
            grad,
            &self.nlp.equality_jacobian(x),
            &self.nlp.inequality_jacobian(x),
            &d.y,
            &d.z,
            (&self.upper, &d.z_upper),
            (&self.lower, &d.z_lower),
            x,
            &self.lb,
            &self.ub,
            g,
        )
        .max(violation(c, g))
    }

    /// The QP of the current linearization: ½ dᵀPd + qᵀd, A d = −c, −G d ≤ g, d ≤ ub − x,
    /// −d ≤ x − lb.
    fn assemble(&self, at: &At) -> QpData {
        let (m_eq, m_in) = (self.m_eq, self.m_in);
        let x = &at.x;
        let blocks = self.nlp.hessian_blocks(x, &at.duals.y, &at.duals.z);
        let mut a = at.jac_c.clone();
        a.extend(at.jac_g.iter().map(|(r, col, v)| (r + m_eq, *col, -v)));
        for (k, &i) in self.upper.iter().enumerate() {
            a.push((m_eq + m_in + k, i, 1.0));
        }
        for (k, &i) in self.lower.iter().enumerate() {
            a.push((m_eq + m_in + self.upper.len() + k, i, -1.0));
        }
        let mut b: Vec<f64> = at.c.iter().map(|v| -v).collect();
        b.extend(&at.g);
        b.extend(self.upper.iter().map(|&i| self.ub[i] - x[i]));
        b.extend(self.lower.iter().map(|&i| x[i] - self.lb[i]));
        QpData {
            p: block_triplets(&blocks, true),
            q: at.grad.clone(),
            a,
            b,
            upper: self.upper.len(),
        }
    }
}

/// A Clarabel solve that gave no step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClarabelFailure;

impl SqpStep for ClarabelStep<'_> {
    type Point = Vec<f64>;
    type Direction = Vec<f64>;
    type Duals = ClarabelDuals;
    type Error = ClarabelFailure;

    fn initial_duals(&mut self, _: &Vec<f64>) -> ClarabelDuals {
        ClarabelDuals {
            y: vec![0.0; self.m_eq],
            z: vec![0.0; self.m_in],
            z_upper: vec![0.0; self.upper.len()],
            z_lower: vec![0.0; self.lower.len()],
        }
    }

    fn linearize(&mut self, x: &Vec<f64>, y: &ClarabelDuals) -> Linearized {
        let nlp = self.nlp;
        let f = nlp.objective(x);
        let grad = nlp.gradient(x);
        let c = nlp.equality_values(x);
        let g = nlp.inequality_values(x);
        let jac_c = nlp.equality_jacobian(x);
        let jac_g = nlp.inequality_jacobian(x);
        let kkt = kkt_residual(
            self.n,
            &grad,
            &jac_c,
            &jac_g,
            &y.y,
            &y.z,
            (&self.upper, &y.z_upper),
            (&self.lower, &y.z_lower),
            x,
            &self.lb,
            &self.ub,
            &g,
        )
        .max(violation(&c, &g));
        let theta = l1(&c, &g);
        let primal = violation(&c, &g);
        self.at = Some(At {
            x: x.clone(),
            grad,
            c,
            g,
            jac_c,
            jac_g,
            duals: y.clone(),
            qp: None,
        });
        Linearized {
            objective: f,
            kkt,
            primal,
            violation: theta,
            // Elastic mode relaxes every linearized constraint.
            elastic_violation: theta,
        }
    }

    fn solve_qp(&mut self, mode: QpMode) -> QpOutcome<Self> {
        let Some(mut at) = self.at.take() else {
            return Err(QpFailure::Failed(ClarabelFailure));
        };
        let data = match at.qp.take() {
            Some(d) => d,
            None => self.assemble(&at),
        };
        let (n, rows, m_eq, m_in) = (self.n, self.rows, self.m_eq, self.m_in);
        let found = match mode.elastic {
            None => solve_qp(&mut self.solver, n, rows, &self.cones, &data, m_eq, m_in)
                .map(|s| (s, 0.0)),
            Some(weight) => solve_elastic(n, &data, m_eq, m_in, rows, weight),
        };
        at.qp = Some(data);
        self.at = Some(at);
        let Some((s, kept)) = found else {
            return Err(if mode.elastic.is_none() {
                QpFailure::Inconsistent(ClarabelFailure)
            } else {
                QpFailure::Failed(ClarabelFailure)
            });
        };
        let largest = s.y.iter().chain(&s.z).map(|v| v.abs()).fold(0.0, f64::max);
        Ok(QpStep {
            direction: s.d,
            duals: ClarabelDuals {
                y: s.y,
                z: s.z,
                z_upper: s.z_upper,
                z_lower: s.z_lower,
            },
            largest_multiplier: largest,
            kept_violation: kept,
            regularization: 0.0,
            iterations: s.iterations,
        })
    }

    fn objective_slope(&self, d: &Vec<f64>, start: f64) -> f64 {
        let grad = self.at.as_ref().map_or(&[][..], |at| &at.grad[..]);
        start + dot(grad, d)
    }

    fn retract(&self, x: &Vec<f64>, d: &Vec<f64>, alpha: f64) -> Vec<f64> {
        x.iter()
            .zip(d)
            .enumerate()
            .map(|(i, (xi, di))| (xi + alpha * di).clamp(self.lb[i], self.ub[i]))
            .collect()
    }

    fn merit_terms(&mut self, x: &Vec<f64>) -> (f64, f64) {
        let c = self.nlp.equality_values(x);
        let g = self.nlp.inequality_values(x);
        let theta = l1(&c, &g);
        self.trial = (c, g);
        (self.nlp.objective(x), theta)
    }

    fn correction(&mut self, d: &Vec<f64>, _: QpMode) -> Option<Correction<Self>> {
        // Only with the QP solver still set up (not after an elastic step).
        self.solver.as_ref()?;
        let at = self.at.as_ref()?;
        let data = at.qp.as_ref()?;
        let (m_eq, m_in) = (self.m_eq, self.m_in);
        let (c1, g1) = &self.trial;
        let ad = mul(&at.jac_c, d, m_eq);
        let gd = mul(&at.jac_g, d, m_in);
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
        let (n, rows) = (self.n, self.rows);
        Some(
            solve_qp(
                &mut self.solver,
                n,
                rows,
                &self.cones,
                &corrected,
                m_eq,
                m_in,
            )
            .map(|s| (s.d, s.iterations))
            .ok_or(ClarabelFailure),
        )
    }

    fn blend_duals(&self, y: &mut ClarabelDuals, target: &ClarabelDuals, alpha: f64) {
        let mix = |old: &mut Vec<f64>, new: &[f64]| {
            for (o, v) in old.iter_mut().zip(new) {
                *o += alpha * (v - *o);
            }
        };
        mix(&mut y.y, &target.y);
        mix(&mut y.z, &target.z);
        mix(&mut y.z_upper, &target.z_upper);
        mix(&mut y.z_lower, &target.z_lower);
    }
}

/// max(|c|∞, max(0, −g)∞).
fn violation(c: &[f64], g: &[f64]) -> f64 {
    c.iter()
        .map(|v| v.abs())
        .chain(g.iter().map(|v| (-v).max(0.0)))
        .fold(0.0, f64::max)
}

/// The ℓ1 norm of the violation: Σ|c| + Σ max(0, −g).
fn l1(c: &[f64], g: &[f64]) -> f64 {
    c.iter().map(|v| v.abs()).sum::<f64>() + g.iter().map(|v| (-v).max(0.0)).sum::<f64>()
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
) -> Option<QpSolution> {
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
) -> QpSolution {
    let upper_count = data.upper;
    QpSolution {
        d,
        y: zs[..m_eq].to_vec(),
        z: zs[m_eq..m_eq + m_in].to_vec(),
        z_upper: zs[m_eq + m_in..m_eq + m_in + upper_count].to_vec(),
        z_lower: zs[m_eq + m_in + upper_count..rows].to_vec(),
        iterations,
    }
}

/// Elastic mode: every linearized constraint gets nonnegative slacks penalized by `penalty` in ℓ1,
/// so the QP is always feasible; the slacks vanish when the true QP is feasible. Returns the step and
/// the slacks' sum (the violation the step keeps).
fn solve_elastic(
    n: usize,
    data: &QpData,
    m_eq: usize,
    m_in: usize,
    rows: usize,
    penalty: f64,
) -> Option<(QpSolution, f64)> {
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
        SolverStatus::Solved | SolverStatus::AlmostSolved => Some((
            split(
                sol.x[..n].to_vec(),
                &sol.z,
                m_eq,
                m_in,
                rows,
                sol.iterations,
                data,
            ),
            sol.x[n..].iter().sum(),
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

    #[test]
    fn the_exact_hessian_rules_drive_the_same_step_to_the_same_optima() {
        // The globalization is the step's: the on-group rules (nonmonotone, decaying penalty,
        // proximal retry, multipliers in full) on the Clarabel step reach the analytic optima too.
        let rules = Globalization::exact(1e-8, 200);
        let r = solve_with(&TOWARDS_2_1, &[-0.5, -0.5], &rules);
        assert_eq!(r.status, SqpStatus::Solved, "{r:?}");
        let s5 = 5f64.sqrt();
        assert!((r.x[0] - 2.0 / s5).abs() < 1e-9 && (r.x[1] - 1.0 / s5).abs() < 1e-9);
        assert!((r.y[0] - (s5 - 1.0)).abs() < 1e-7, "{:?}", r.y);
        let pulled = Circle {
            target: [-1.0, 3.0],
        };
        let r = solve_with(&pulled, &[0.5, 0.5], &rules);
        assert_eq!(r.status, SqpStatus::Solved, "{r:?}");
        assert!((r.x[1] - 0.9).abs() < 1e-9 && (r.x[0] - 0.19f64.sqrt()).abs() < 1e-9);
    }

    /// min |x|²  s.t.  x0 + x1 = 1 and x0 + x1 = 3: no point satisfies both; the least ℓ1
    /// violation is 2, on the whole band 1 ≤ x0 + x1 ≤ 3.
    struct Contradiction;

    impl Nlp for Contradiction {
        fn variables(&self) -> usize {
            2
        }
        fn equalities(&self) -> usize {
            2
        }
        fn inequalities(&self) -> usize {
            0
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![f64::NEG_INFINITY; 2], vec![f64::INFINITY; 2])
        }
        fn objective(&self, x: &[f64]) -> f64 {
            x[0] * x[0] + x[1] * x[1]
        }
        fn gradient(&self, x: &[f64]) -> Vec<f64> {
            vec![2.0 * x[0], 2.0 * x[1]]
        }
        fn equality_values(&self, x: &[f64]) -> Vec<f64> {
            vec![x[0] + x[1] - 1.0, x[0] + x[1] - 3.0]
        }
        fn equality_jacobian(&self, _: &[f64]) -> Vec<(usize, usize, f64)> {
            vec![(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0), (1, 1, 1.0)]
        }
        fn inequality_values(&self, _: &[f64]) -> Vec<f64> {
            Vec::new()
        }
        fn inequality_jacobian(&self, _: &[f64]) -> Vec<(usize, usize, f64)> {
            Vec::new()
        }
        fn hessian_blocks(&self, _: &[f64], _: &[f64], _: &[f64]) -> Vec<HessianBlock> {
            vec![HessianBlock {
                vars: vec![0, 1],
                matrix: DMatrix::from_diagonal_element(2, 2, 2.0),
            }]
        }
    }

    #[test]
    fn inconsistent_constraints_go_elastic_and_end_locally_infeasible() {
        for rules in [
            Globalization::clipped(1e-8, 200),
            Globalization::exact(1e-8, 200),
        ] {
            let r = solve_with(&Contradiction, &[4.0, -7.0], &rules);
            assert_eq!(r.status, SqpStatus::Infeasible, "{rules:?}: {r:?}");
            assert!(r.iterations.iter().all(|i| i.elastic), "{r:?}");
            // Stopped after the window of elastic iterations, not at the iteration limit, at a
            // point of least violation (on the band), symmetric as the objective is.
            assert!(r.iterations.len() < 20, "{}", r.iterations.len());
            let sum = r.x[0] + r.x[1];
            assert!((1.0 - 1e-6..=3.0 + 1e-6).contains(&sum), "{:?}", r.x);
            assert!((r.x[0] - r.x[1]).abs() < 1e-6, "{:?}", r.x);
        }
    }
}
