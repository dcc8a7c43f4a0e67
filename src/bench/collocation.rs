//! `kestrel bench collocation`: the thesis's chapter-2 sliding block (§2.1.1) by trapezoidal
//! collocation on ever finer grids, against its analytic optimum u(t) = 6 − 12t, cost 12, with the
//! observed order of convergence of each error between consecutive grids.

use std::time::Instant;

use crate::optim::collocation::sliding_block;
use crate::optim::qp::{ClarabelQp, QpError};

/// One grid of the sliding-block study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CollocationRow {
    pub phases: usize,
    /// The trapezoidal approximation of ∫ u², and its error against the optimum 12.
    pub cost: f64,
    pub cost_error: f64,
    /// max |u_k − (6 − 12 t_k)| over the interior nodes, and over the two end nodes (whose trapezoid
    /// weight is halved).
    pub interior_control_error: f64,
    pub end_control_error: f64,
    /// max |x_k − (3t_k² − 2t_k³)| over all nodes.
    pub position_error: f64,
    /// log₂ of the error ratio to the previous (half as fine) grid; `None` on the first.
    pub cost_order: Option<f64>,
    pub interior_control_order: Option<f64>,
    pub end_control_order: Option<f64>,
    /// Median QP solve time, s.
    pub median_s: f64,
}

/// Solves the sliding block on N = 5, 10, …, 5·2⁷ intervals, `reps` times each.
pub fn run(reps: usize) -> Result<Vec<CollocationRow>, QpError> {
    let mut solver = ClarabelQp::default();
    let mut rows: Vec<CollocationRow> = Vec::new();
    for k in 0..8 {
        let phases = 5usize << k;
        let mut times = Vec::new();
        let mut solution = None;
        for _ in 0..reps.max(1) {
            let started = Instant::now();
            solution = Some(sliding_block(phases, &mut solver)?);
            times.push(started.elapsed().as_secs_f64());
        }
        let Some(s) = solution else { continue };
        times.sort_by(f64::total_cmp);
        let control = |t: f64| 6.0 - 12.0 * t;
        let interior = (1..phases)
            .map(|k| (s.u[k] - control(s.t[k])).abs())
            .fold(0.0, f64::max);
        let ends = (s.u[0] - control(0.0))
            .abs()
            .max((s.u[phases] - control(1.0)).abs());
        let position =
            s.t.iter()
                .zip(&s.x)
                .map(|(t, x)| (x - (3.0 * t * t - 2.0 * t * t * t)).abs())
                .fold(0.0, f64::max);
        let cost_error = (s.cost - 12.0).abs();
        let order = |now: f64, before: Option<f64>| before.map(|b| (b / now).log2());
        let last = rows.last();
        rows.push(CollocationRow {
            phases,
            cost: s.cost,
            cost_error,
            interior_control_error: interior,
            end_control_error: ends,
            position_error: position,
            cost_order: order(cost_error, last.map(|r| r.cost_error)),
            interior_control_order: order(interior, last.map(|r| r.interior_control_error)),
            end_control_order: order(ends, last.map(|r| r.end_control_error)),
            median_s: times[times.len() / 2],
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_study_observes_second_order_for_the_cost_and_first_at_the_ends() {
        let rows = run(1).expect("solves");
        assert_eq!(rows.len(), 8);
        for pair in rows.windows(2) {
            let (coarse, fine) = (&pair[0], &pair[1]);
            assert!(fine.cost_error < coarse.cost_error);
            assert!(fine.interior_control_error < coarse.interior_control_error);
            assert!(fine.end_control_error < coarse.end_control_error);
            assert!(fine.position_error < coarse.position_error);
        }
        // Once the grids resolve the solution (N ≥ 80), the orders are the method's: 2 for the cost
        // and the interior controls, 1 for the two end controls.
        for r in rows.iter().filter(|r| r.phases >= 80) {
            let (cost, interior, ends) = (
                r.cost_order.expect("order"),
                r.interior_control_order.expect("order"),
                r.end_control_order.expect("order"),
            );
            assert!(
                (cost - 2.0).abs() < 0.05,
                "N = {}: cost order {cost}",
                r.phases
            );
            assert!(
                (interior - 2.0).abs() < 0.1,
                "N = {}: interior order {interior}",
                r.phases
            );
            assert!(
                (ends - 1.0).abs() < 0.1,
                "N = {}: end order {ends}",
                r.phases
            );
        }
        assert!((rows[7].cost - 12.0).abs() < 2e-4);
    }
}
