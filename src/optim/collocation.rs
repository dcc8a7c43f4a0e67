//! Trapezoidal collocation (thesis §2.1.1) of the sliding block: ẍ = u, x(0) = 0, ẋ(0) = 0,
//! x(1) = 1, ẋ(1) = 0, minimizing ∫₀¹ u² dt. The continuous optimum is u(t) = 6 − 12t with cost 12;
//! the discretization is a QP (linear defects, quadratic cost) solved exactly by one QP solve.

use super::qp::{Qp, QpError, QpSolver};

/// The discrete solution on N + 1 nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockSolution {
    pub t: Vec<f64>,
    pub x: Vec<f64>,
    pub v: Vec<f64>,
    pub u: Vec<f64>,
    /// The trapezoidal approximation of ∫ u².
    pub cost: f64,
}

/// Solves the sliding-block problem with `phases` intervals.
pub fn sliding_block(phases: usize, solver: &mut dyn QpSolver) -> Result<BlockSolution, QpError> {
    let n = phases.max(1);
    let h = 1.0 / n as f64;
    // Variables: x_k, v_k, u_k at index 3k, 3k+1, 3k+2.
    let (x, v, u) = (|k: usize| 3 * k, |k: usize| 3 * k + 1, |k: usize| 3 * k + 2);
    let mut qp = Qp {
        n: 3 * (n + 1),
        q: vec![0.0; 3 * (n + 1)],
        ..Qp::default()
    };
    for k in 0..=n {
        // ½ P_kk u_k² with the trapezoid weights h/2 at the ends and h inside.
        let w = if k == 0 || k == n { h / 2.0 } else { h };
        qp.p.push((u(k), u(k), 2.0 * w));
    }
    let mut row = 0;
    let mut eq = |qp: &mut Qp, entries: &[(usize, f64)], rhs: f64| {
        for (c, val) in entries {
            qp.a_eq.push((row, *c, *val));
        }
        qp.b_eq.push(rhs);
        row += 1;
    };
    for k in 0..n {
        // Trapezoidal defects: x' = v and v' = u.
        eq(
            &mut qp,
            &[
                (x(k + 1), 1.0),
                (x(k), -1.0),
                (v(k), -h / 2.0),
                (v(k + 1), -h / 2.0),
            ],
            0.0,
        );
        eq(
            &mut qp,
            &[
                (v(k + 1), 1.0),
                (v(k), -1.0),
                (u(k), -h / 2.0),
                (u(k + 1), -h / 2.0),
            ],
            0.0,
        );
    }
    eq(&mut qp, &[(x(0), 1.0)], 0.0);
    eq(&mut qp, &[(v(0), 1.0)], 0.0);
    eq(&mut qp, &[(x(n), 1.0)], 1.0);
    eq(&mut qp, &[(v(n), 1.0)], 0.0);
    let s = solver.solve(&qp)?;
    Ok(BlockSolution {
        t: (0..=n).map(|k| k as f64 * h).collect(),
        x: (0..=n).map(|k| s.x[x(k)]).collect(),
        v: (0..=n).map(|k| s.x[v(k)]).collect(),
        u: (0..=n).map(|k| s.x[u(k)]).collect(),
        cost: s.objective,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::qp::ClarabelQp;

    #[test]
    fn matches_the_analytic_optimum_and_converges_at_second_order() {
        let mut solver = ClarabelQp::default();
        let mut last: Option<(f64, f64)> = None;
        for phases in [10, 20, 40, 80] {
            let s = sliding_block(phases, &mut solver).expect("solves");
            let exact = |t: f64| 6.0 - 12.0 * t;
            let interior = (1..phases)
                .map(|k| (s.u[k] - exact(s.t[k])).abs())
                .fold(0.0, f64::max);
            let ends = (s.u[0] - exact(0.0))
                .abs()
                .max((s.u[phases] - exact(1.0)).abs());
            let cost_error = (s.cost - 12.0).abs();
            // Interior controls and the cost converge at second order; the two end controls, whose
            // trapezoid weight is halved, at first order.
            assert!(
                ends < 6.0 / phases as f64,
                "N = {phases}: end control error {ends}"
            );
            if let Some((prev_interior, prev_cost)) = last {
                assert!(
                    interior < prev_interior / 3.5,
                    "N = {phases}: interior error {interior} vs {prev_interior}"
                );
                assert!(
                    cost_error < prev_cost / 3.5,
                    "N = {phases}: cost error {cost_error} vs {prev_cost}"
                );
            }
            last = Some((interior, cost_error));
            assert!((s.x[phases] - 1.0).abs() < 1e-7 && s.v[phases].abs() < 1e-7);
            // The defects hold: the trajectory satisfies the trapezoidal dynamics to solver precision.
            let h = 1.0 / phases as f64;
            for k in 0..phases {
                assert!((s.x[k + 1] - s.x[k] - h / 2.0 * (s.v[k] + s.v[k + 1])).abs() < 1e-7);
                assert!((s.v[k + 1] - s.v[k] - h / 2.0 * (s.u[k] + s.u[k + 1])).abs() < 1e-7);
            }
        }
        let (interior, cost_error) = last.expect("ran");
        assert!(
            interior < 0.004 && cost_error < 0.01,
            "N = 80: {interior}, {cost_error}"
        );
    }

    #[test]
    fn malformed_qps_are_errors() {
        let mut solver = ClarabelQp::default();
        let qp = Qp {
            n: 1,
            q: vec![0.0],
            p: vec![(0, 3, 1.0)],
            ..Qp::default()
        };
        assert!(matches!(solver.solve(&qp), Err(QpError::Malformed(_))));
    }
}
