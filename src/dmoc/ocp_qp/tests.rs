//! The Riccati interior point against Clarabel, the KKT conditions and the Newton equations.

use super::*;
use crate::optim::qp::{ClarabelQp, Qp, QpSolver};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random stable-ish LQ problem with control bounds and state rows.
fn random_qp(rng: &mut ChaCha8Rng, n: usize, terminal: bool) -> OcpQp {
    let mut stages = Vec::new();
    for _ in 0..n {
        let a = StateMatrix::identity() + StateMatrix::from_fn(|_, _| rng.random_range(-0.1..0.1));
        let b = InputMatrix::from_fn(|_, _| rng.random_range(-0.5..0.5));
        let c = StateVector::from_fn(|_, _| rng.random_range(-0.05..0.05));
        let mut st = Stage::new(a, b, c);
        let lx = StateMatrix::from_fn(|_, _| rng.random_range(-0.3..0.3));
        st.q_xx = lx * lx.transpose() + StateMatrix::identity() * 0.1;
        st.q_uu = ControlMatrix::identity() * rng.random_range(0.5..2.0);
        st.q_ux = CrossMatrix::from_fn(|_, _| rng.random_range(-0.01..0.01));
        st.q_x = StateVector::from_fn(|_, _| rng.random_range(-1.0..1.0));
        st.q_u = ControlVector::from_fn(|_, _| rng.random_range(-1.0..1.0));
        for i in 0..NU {
            let mut lo = ControlVector::zeros();
            lo[i] = 1.0;
            st.rows.push(Row::hard(0.6, StateVector::zeros(), lo));
            st.rows.push(Row::hard(0.6, StateVector::zeros(), -lo));
        }
        let dir = StateVector::from_fn(|_, _| rng.random_range(-1.0..1.0));
        st.rows.push(Row::hard(0.3, dir, ControlVector::zeros()));
        stages.push(st);
    }
    OcpQp {
        stages,
        final_xx: StateMatrix::identity(),
        final_x: StateVector::zeros(),
        final_rows: Vec::new(),
        initial: StateVector::from_fn(|_, _| rng.random_range(-0.2..0.2)),
        terminal: terminal.then(|| StateVector::from_fn(|_, _| rng.random_range(-0.2..0.2))),
    }
}

/// One random value in [0.1, 2) per row of every stage, the final rows last (slacks or
/// multipliers to take a barrier step from).
fn row_values(qp: &OcpQp, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    qp.stages
        .iter()
        .map(|st| st.rows.as_slice())
        .chain(std::iter::once(qp.final_rows.as_slice()))
        .map(|rows| rows.iter().map(|_| rng.random_range(0.1..2.0)).collect())
        .collect()
}

/// The same QP in Clarabel's sparse form over (x₀, u₀, x₁, …, x_N), with one explicit slack
/// variable t ≥ 0 of cost ν t per elastic row after them: the independent oracle.
fn clarabel_solution(qp: &OcpQp) -> (Vec<f64>, f64) {
    let n = qp.stages.len();
    let xi = |k: usize| k * (NX + NU);
    let ui = |k: usize| k * (NX + NU) + NX;
    let elastic = qp
        .stages
        .iter()
        .flat_map(|st| &st.rows)
        .filter(|r| r.elastic.is_some())
        .count();
    let nv = n * (NX + NU) + NX + elastic;
    let mut dense = Qp {
        n: nv,
        q: vec![0.0; nv],
        ..Qp::default()
    };
    let push_p = |r: usize, c: usize, v: f64, p: &mut Vec<(usize, usize, f64)>| {
        if r <= c && v != 0.0 {
            p.push((r, c, v));
        }
    };
    let mut p = Vec::new();
    for (k, st) in qp.stages.iter().enumerate() {
        for i in 0..NX {
            for j in 0..NX {
                push_p(xi(k) + i, xi(k) + j, st.q_xx[(i, j)], &mut p);
            }
            dense.q[xi(k) + i] = st.q_x[i];
        }
        for i in 0..NU {
            for j in 0..NU {
                push_p(ui(k) + i, ui(k) + j, st.q_uu[(i, j)], &mut p);
            }
            for j in 0..NX {
                push_p(xi(k) + j, ui(k) + i, st.q_ux[(i, j)], &mut p);
            }
            dense.q[ui(k) + i] = st.q_u[i];
        }
    }
    for i in 0..NX {
        for j in 0..NX {
            push_p(xi(n) + i, xi(n) + j, qp.final_xx[(i, j)], &mut p);
        }
        dense.q[xi(n) + i] = qp.final_x[i];
    }
    dense.p = p;
    let mut row = 0;
    for i in 0..NX {
        dense.a_eq.push((row, xi(0) + i, 1.0));
        dense.b_eq.push(qp.initial[i]);
        row += 1;
    }
    for (k, st) in qp.stages.iter().enumerate() {
        for i in 0..NX {
            dense.a_eq.push((row, xi(k + 1) + i, 1.0));
            for j in 0..NX {
                dense.a_eq.push((row, xi(k) + j, -st.a[(i, j)]));
            }
            for j in 0..NU {
                dense.a_eq.push((row, ui(k) + j, -st.b[(i, j)]));
            }
            dense.b_eq.push(st.c[i]);
            row += 1;
        }
    }
    if let Some(t) = qp.terminal {
        for i in 0..NX {
            dense.a_eq.push((row, xi(n) + i, 1.0));
            dense.b_eq.push(t[i]);
            row += 1;
        }
    }
    let mut irow = 0;
    let mut slack = n * (NX + NU) + NX;
    for (k, st) in qp.stages.iter().enumerate() {
        for r in &st.rows {
            for j in 0..NX {
                dense.a_in.push((irow, xi(k) + j, -r.x[j]));
            }
            for j in 0..NU {
                dense.a_in.push((irow, ui(k) + j, -r.u[j]));
            }
            dense.b_in.push(r.constant);
            if let Some(nu) = r.elastic {
                dense.a_in.push((irow, slack, -1.0));
                dense.q[slack] = nu;
                irow += 1;
                dense.a_in.push((irow, slack, -1.0));
                dense.b_in.push(0.0);
                slack += 1;
            }
            irow += 1;
        }
    }
    let sol = ClarabelQp::default()
        .solve(&dense)
        .expect("clarabel solves");
    (sol.x, sol.objective)
}

fn objective(qp: &OcpQp, s: &OcpSolution) -> f64 {
    let mut f = 0.0;
    for (k, st) in qp.stages.iter().enumerate() {
        let (x, u) = (s.x[k], s.u[k]);
        f += 0.5 * x.dot(&(st.q_xx * x))
            + u.dot(&(st.q_ux * x))
            + 0.5 * u.dot(&(st.q_uu * u))
            + st.q_x.dot(&x)
            + st.q_u.dot(&u);
    }
    let xn = s.x[qp.stages.len()];
    f + 0.5 * xn.dot(&(qp.final_xx * xn)) + qp.final_x.dot(&xn)
}

#[test]
fn random_stage_wise_qps_match_clarabel() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for case in 0..12 {
        let terminal = case % 2 == 0;
        let qp = random_qp(&mut rng, 20, terminal);
        let ours = solve(&qp, &IpmSettings::default()).expect("solved");
        let (theirs, f_theirs) = clarabel_solution(&qp);
        let f_ours = objective(&qp, &ours);
        assert!(
            (f_ours - f_theirs).abs() <= 1e-6 * (1.0 + f_theirs.abs()),
            "case {case}: {f_ours} vs {f_theirs}"
        );
        for k in 0..qp.stages.len() {
            for i in 0..NU {
                let d = (ours.u[k][i] - theirs[k * (NX + NU) + NX + i]).abs();
                assert!(d < 1e-4, "case {case} u[{k}][{i}] differs by {d}");
            }
        }
        assert!(
            ours.iterations < 30,
            "case {case}: {} iterations",
            ours.iterations
        );
    }
}

#[test]
fn multipliers_satisfy_the_kkt_conditions() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let qp = random_qp(&mut rng, 15, true);
    let s = solve(&qp, &IpmSettings::default()).expect("solved");
    let n = qp.stages.len();
    for k in 1..n {
        let st = &qp.stages[k];
        let mut g = st.q_xx * s.x[k]
            + st.q_ux.transpose() * s.u[k]
            + st.q_x
            + st.a.transpose() * s.costate[k]
            - s.costate[k - 1];
        for (r, l) in st.rows.iter().zip(&s.row_multipliers[k]) {
            g -= r.x * *l;
        }
        assert!(g.amax() < 1e-8, "stationarity at x[{k}]: {}", g.amax());
    }
    let g_n = qp.final_xx * s.x[n] + qp.final_x + s.terminal_multiplier - s.costate[n - 1];
    assert!(g_n.amax() < 1e-7, "stationarity at x_N: {}", g_n.amax());
    for lam in s.row_multipliers.iter().flatten() {
        assert!(*lam >= 0.0);
    }
}

/// One barrier Newton step from random slacks and multipliers satisfies the Newton equations:
/// the dynamics and end states exactly, the rows' linearization s + Δs = row(x, u), the
/// linearized complementarity λΔs + sΔλ = μ − sλ, and stationarity in the controls and the final
/// state with the new multipliers (the costates are recovered from the states' stationarity,
/// so the controls' is the independent check).
#[test]
fn a_barrier_step_solves_the_newton_equations() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for terminal in [false, true] {
        let qp = random_qp(&mut rng, 12, terminal);
        let n = qp.stages.len();
        let rows = |k: usize| -> &[Row] {
            if k < n {
                &qp.stages[k].rows
            } else {
                &qp.final_rows
            }
        };
        let (s, lam) = (row_values(&qp, &mut rng), row_values(&qp, &mut rng));
        let mu = 0.05;
        let d = barrier_direction(&qp, &IpmSettings::default(), &s, &lam, mu, 0.0).expect("step");
        assert!((d.x[0] - qp.initial).amax() < 1e-12);
        if let Some(t) = qp.terminal {
            assert!((d.x[n] - t).amax() < 1e-9, "{}", (d.x[n] - t).amax());
        }
        for k in 0..=n {
            let uk = if k < n {
                d.u[k]
            } else {
                ControlVector::zeros()
            };
            if k < n {
                let st = &qp.stages[k];
                let defect = st.a * d.x[k] + st.b * d.u[k] + st.c - d.x[k + 1];
                assert!(defect.amax() < 1e-9, "dynamics {k}: {}", defect.amax());
                let mut g =
                    st.q_uu * d.u[k] + st.q_ux * d.x[k] + st.q_u + st.b.transpose() * d.costate[k];
                for (i, r) in st.rows.iter().enumerate() {
                    g -= r.u * (lam[k][i] + d.multiplier_step[k][i]);
                }
                assert!(g.amax() < 1e-8, "stationarity in u[{k}]: {}", g.amax());
            }
            for (i, r) in rows(k).iter().enumerate() {
                let (ds, dl) = (d.slack_step[k][i], d.multiplier_step[k][i]);
                let linearized = s[k][i] + ds - row_value(r, &d.x[k], &uk);
                assert!(linearized.abs() < 1e-9, "row {k}.{i}: {linearized}");
                let complementarity = lam[k][i] * ds + s[k][i] * dl - (mu - s[k][i] * lam[k][i]);
                assert!(complementarity.abs() < 1e-9, "complementarity {k}.{i}");
            }
        }
        let rho = if terminal {
            IpmSettings::default().terminal_penalty
        } else {
            0.0
        };
        let g_n = qp.final_xx * d.x[n] + qp.final_x + d.terminal_multiplier - d.costate[n - 1]
            + qp.terminal
                .map_or(StateVector::zeros(), |t| (d.x[n] - t) * rho);
        assert!(g_n.amax() < 1e-7, "stationarity at x_N: {}", g_n.amax());
    }
}

/// Rows that contradict each other (x₁ ≥ 0.5 and x₁ ≤ −0.5 at every stage) and the bounds: hard,
/// the QP is infeasible and the iterations say so; elastic, it is solved with the ℓ1 cost of the
/// violation, as Clarabel solves the same QP with explicit slacks, and every multiplier stays
/// below its weight.
#[test]
fn elastic_rows_make_an_infeasible_qp_solvable_and_match_explicit_slacks() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for case in 0..6 {
        let terminal = case % 2 == 0;
        let mut qp = random_qp(&mut rng, 12, terminal);
        let unit = StateVector::ith(1, 1.0);
        for st in &mut qp.stages {
            st.rows.push(Row::hard(-0.5, unit, ControlVector::zeros()));
            st.rows.push(Row::hard(-0.5, -unit, ControlVector::zeros()));
        }
        assert!(
            matches!(
                solve(&qp, &IpmSettings::default()),
                Err(RiccatiError::NotConverged { .. })
            ),
            "case {case}: the hard form is infeasible"
        );
        let nu = if case < 3 { 5.0 } else { 50.0 };
        for st in &mut qp.stages {
            let m = st.rows.len();
            for r in &mut st.rows[m - 3..] {
                r.elastic = Some(nu);
            }
        }
        let ours = solve(&qp, &IpmSettings::default()).expect("elastic solves");
        let (theirs, f_theirs) = clarabel_solution(&qp);
        let violation: f64 = ours
            .elastic_slacks
            .iter()
            .zip(&qp.stages)
            .flat_map(|(t, st)| t.iter().zip(&st.rows))
            .map(|(t, r)| r.elastic.map_or(0.0, |nu| nu * t))
            .sum();
        let f_ours = objective(&qp, &ours) + violation;
        assert!(
            (f_ours - f_theirs).abs() <= 1e-6 * (1.0 + f_theirs.abs()),
            "case {case}: {f_ours} vs {f_theirs}"
        );
        for k in 0..qp.stages.len() {
            for i in 0..NU {
                // The ℓ1 pieces leave the objective flat along some directions: Clarabel's own
                // tolerance (its objective is the higher by ~1e-6 here) leaves ~1e-3 there.
                let d = (ours.u[k][i] - theirs[k * (NX + NU) + NX + i]).abs();
                assert!(d < 2e-3, "case {case} u[{k}][{i}] differs by {d}");
            }
            for (r, (l, t)) in qp.stages[k]
                .rows
                .iter()
                .zip(ours.row_multipliers[k].iter().zip(&ours.elastic_slacks[k]))
            {
                let value = r.constant + r.x.dot(&ours.x[k]) + r.u.dot(&ours.u[k]);
                assert!(value + t >= -1e-8 && *t >= -1e-12, "case {case}");
                match r.elastic {
                    Some(nu) => assert!(*l <= nu + 1e-9, "case {case}: λ {l} > ν {nu}"),
                    None => assert_eq!(*t, 0.0),
                }
            }
        }
        assert!(ours.iterations < 40, "case {case}: {}", ours.iterations);
    }
}

/// The regularization argument is the QP with δ on the diagonal of every free state's and
/// control's Hessian, without the copy.
#[test]
fn a_regularized_barrier_step_is_the_step_of_the_regularized_qp() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for terminal in [false, true] {
        let qp = random_qp(&mut rng, 10, terminal);
        let (s, lam) = (row_values(&qp, &mut rng), row_values(&qp, &mut rng));
        let delta = 0.37;
        let mut explicit = qp.clone();
        for (k, st) in explicit.stages.iter_mut().enumerate() {
            if k > 0 {
                st.q_xx += StateMatrix::identity() * delta;
            }
            st.q_uu += ControlMatrix::identity() * delta;
        }
        explicit.final_xx += StateMatrix::identity() * delta;
        let settings = IpmSettings::default();
        let a = barrier_direction(&qp, &settings, &s, &lam, 0.05, delta).expect("step");
        let b = barrier_direction(&explicit, &settings, &s, &lam, 0.05, 0.0).expect("step");
        let gap = |p: &[StateVector], q: &[StateVector]| {
            p.iter()
                .zip(q)
                .map(|(p, q)| (p - q).amax())
                .fold(0.0, f64::max)
        };
        assert!(gap(&a.x, &b.x) < 1e-10 && gap(&a.costate, &b.costate) < 1e-10);
        let du = a.u.iter().zip(&b.u).map(|(p, q)| (p - q).amax());
        assert!(du.fold(0.0, f64::max) < 1e-10);
        // A different δ gives a different step: the argument is used.
        let c = barrier_direction(&qp, &settings, &s, &lam, 0.05, 0.0).expect("step");
        assert!(gap(&a.x, &c.x) > 1e-6);
    }
}

#[test]
fn an_indefinite_stage_is_reported() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut qp = random_qp(&mut rng, 5, false);
    qp.stages[2].q_uu = -ControlMatrix::identity() * 100.0;
    assert_eq!(
        solve(&qp, &IpmSettings::default()),
        Err(RiccatiError::Indefinite { stage: 2 })
    );
}
