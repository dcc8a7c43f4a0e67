//! Convex quadratic programs, min ½ xᵀPx + qᵀx subject to A_eq x = b_eq and A_in x ≤ b_in, behind a
//! small interface so the trajectory optimizer can swap solvers (Clarabel's interior point today; a
//! structure-exploiting one later).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// A QP in triplet form (row, column, value); `p` holds the upper triangle of P.
#[derive(Debug, Clone, Default)]
pub struct Qp {
    pub n: usize,
    pub p: Vec<(usize, usize, f64)>,
    pub q: Vec<f64>,
    pub a_eq: Vec<(usize, usize, f64)>,
    pub b_eq: Vec<f64>,
    pub a_in: Vec<(usize, usize, f64)>,
    pub b_in: Vec<f64>,
}

/// A solved QP: primal x and the multipliers of the equality and inequality rows.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    pub x: Vec<f64>,
    pub y_eq: Vec<f64>,
    pub y_in: Vec<f64>,
    pub objective: f64,
    pub iterations: u32,
}

/// Why a QP was not solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    #[error("the QP is malformed: {0}")]
    Malformed(String),
    #[error("the QP solver stopped with status {0}")]
    NotSolved(String),
}

/// Anything that solves [`Qp`]s.
pub trait QpSolver {
    fn solve(&mut self, qp: &Qp) -> Result<QpSolution, QpError>;
}

/// Clarabel (interior point, sparse LDLᵀ); presolve and equilibration left at Clarabel's defaults.
#[derive(Debug, Clone, Default)]
pub struct ClarabelQp {
    /// Verbose solver output (off by default).
    pub verbose: bool,
}

fn csc(m: usize, n: usize, t: &[(usize, usize, f64)]) -> CscMatrix<f64> {
    let (i, rest): (Vec<usize>, Vec<(usize, f64)>) =
        t.iter().map(|(r, c, v)| (*r, (*c, *v))).unzip();
    let (j, v): (Vec<usize>, Vec<f64>) = rest.into_iter().unzip();
    CscMatrix::new_from_triplets(m, n, i, j, v)
}

impl QpSolver for ClarabelQp {
    fn solve(&mut self, qp: &Qp) -> Result<QpSolution, QpError> {
        let (m_eq, m_in) = (qp.b_eq.len(), qp.b_in.len());
        if qp.q.len() != qp.n {
            return Err(QpError::Malformed(format!(
                "q has {} entries for {} variables",
                qp.q.len(),
                qp.n
            )));
        }
        let bad = |t: &[(usize, usize, f64)], rows: usize| {
            t.iter()
                .any(|(r, c, v)| *r >= rows || *c >= qp.n || !v.is_finite())
        };
        if bad(&qp.p, qp.n)
            || bad(&qp.a_eq, m_eq)
            || bad(&qp.a_in, m_in)
            || qp.p.iter().any(|(r, c, _)| r > c)
        {
            return Err(QpError::Malformed(
                "an entry is out of range, not finite, or below P's diagonal".into(),
            ));
        }
        let p = csc(qp.n, qp.n, &qp.p);
        let mut a_rows: Vec<(usize, usize, f64)> = qp.a_eq.clone();
        a_rows.extend(qp.a_in.iter().map(|(r, c, v)| (r + m_eq, *c, *v)));
        let a = csc(m_eq + m_in, qp.n, &a_rows);
        let mut b = qp.b_eq.clone();
        b.extend(&qp.b_in);
        let mut cones = Vec::new();
        if m_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(m_eq));
        }
        if m_in > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(m_in));
        }
        let settings = DefaultSettings::<f64> {
            verbose: self.verbose,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&p, &qp.q, &a, &b, &cones, settings)
            .map_err(|e| QpError::Malformed(format!("{e:?}")))?;
        solver.solve();
        let s = &solver.solution;
        match s.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(QpSolution {
                x: s.x.clone(),
                y_eq: s.z[..m_eq].to_vec(),
                y_in: s.z[m_eq..].to_vec(),
                objective: s.obj_val,
                iterations: s.iterations,
            }),
            other => Err(QpError::NotSolved(format!("{other:?}"))),
        }
    }
}
