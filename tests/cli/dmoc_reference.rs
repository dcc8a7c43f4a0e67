//! The `so3xr3` transcription against the IPOPT optimum of the chapter-3 benchmark
//! (tests/data/reference, copied from shared/reference): the reference satisfies our equations and
//! bounds to IPOPT's tolerance, touches both obstacles, and has the reported objectives — an
//! independent check that the transcription is written exactly as specified.

use nalgebra::{Matrix3, Vector3, Vector4};

use kestrel::dmoc::so3xr3::{DiscreteTrajectory, So3xr3Problem, SphereObstacle};

fn load(name: &str) -> DiscreteTrajectory {
    let text = std::fs::read_to_string(
        crate::support::repo()
            .join("tests/data/reference")
            .join(name),
    )
    .expect("reference");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).expect("column");
    let mut t = DiscreteTrajectory {
        rotation: Vec::new(),
        position: Vec::new(),
        angular_velocity: Vec::new(),
        velocity: Vec::new(),
        controls: Vec::new(),
    };
    for line in lines {
        let v: Vec<f64> = line
            .split(',')
            .map(|s| s.trim().parse().unwrap_or(f64::NAN))
            .collect();
        let g = |n: &str| v[col(n)];
        t.rotation.push(Matrix3::new(
            g("R00"),
            g("R01"),
            g("R02"), //
            g("R10"),
            g("R11"),
            g("R12"), //
            g("R20"),
            g("R21"),
            g("R22"),
        ));
        t.position.push(Vector3::new(g("px"), g("py"), g("pz")));
        t.angular_velocity
            .push(Vector3::new(g("wx"), g("wy"), g("wz")));
        t.velocity.push(Vector3::new(g("vx"), g("vy"), g("vz")));
        if g("u1").is_finite() {
            t.controls
                .push(Vector4::new(g("u1"), g("u2"), g("u3"), g("u4")));
        }
    }
    t
}

#[test]
fn the_ipopt_optima_satisfy_the_transcription() {
    let problem = So3xr3Problem::chapter3();
    let d = problem.dimensions();
    assert_eq!(
        (d.variables, d.equalities, d.inequalities, d.bounds),
        (2218, 1830, 198, 400),
        "the issue's sizes"
    );
    let (lo, hi) = problem.control_bounds();
    for (file, objective) in [
        ("dmoc_so3xr3_energy_ipopt.csv", 96.871437),
        ("dmoc_so3xr3_angvel_ipopt.csv", 0.060845),
    ] {
        let x = load(file);
        assert_eq!(x.controls.len(), 100);
        let residuals = problem.equality_residuals(&x);
        assert_eq!(residuals.len(), d.equalities);
        let worst = residuals.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        assert!(worst < 1e-9, "{file}: equality residual {worst}");
        let margins = problem.obstacle_margins(&x);
        assert!(
            margins.iter().all(|m| *m > -1e-6),
            "{file}: obstacles cleared"
        );
        assert!(
            x.controls
                .iter()
                .flat_map(|u| u.iter())
                .all(|u| *u >= lo - 1e-7 && *u <= hi + 1e-7),
            "{file}: bounds"
        );
        let value = if file.contains("energy") {
            problem.energy(&x)
        } else {
            problem.angular_velocity_cost(&x)
        };
        assert!(
            (value - objective).abs() < 1e-5 * objective.max(1.0),
            "{file}: objective {value}"
        );
        if file.contains("energy") {
            // At the energy optimum both obstacles are touched.
            for o in 0..2 {
                let closest = margins
                    .iter()
                    .skip(o)
                    .step_by(2)
                    .fold(f64::INFINITY, |a, b| a.min(*b));
                assert!(closest < 1e-4, "obstacle {o} is touched: margin {closest}");
            }
        }
    }
    // The initial guess is not feasible: the check can fail.
    let guess = problem.initial_guess();
    let worst = problem
        .equality_residuals(&guess)
        .iter()
        .fold(0.0f64, |m, r| m.max(r.abs()));
    assert!(worst > 1e-2);
}

#[test]
fn the_analytic_jacobian_matches_central_differences() {
    use kestrel::dmoc::so3xr3::VariableLayout;
    let mut problem = So3xr3Problem::chapter3();
    problem.phases = 6;
    let lay = VariableLayout {
        phases: problem.phases,
    };
    // A generic point: the reference's first nodes, perturbed.
    let reference = load("dmoc_so3xr3_energy_ipopt.csv");
    let mut z: Vec<f64> = lay.flatten(&DiscreteTrajectory {
        rotation: reference.rotation[..7].to_vec(),
        position: reference.position[..7].to_vec(),
        angular_velocity: reference.angular_velocity[..7].to_vec(),
        velocity: reference.velocity[..7].to_vec(),
        controls: reference.controls[..6].to_vec(),
    });
    for (i, v) in z.iter_mut().enumerate() {
        *v += 0.05 * ((i as f64 * 0.7).sin());
    }
    let x = lay.unflatten(&z);
    let rows = problem.equality_residuals(&x).len();
    let mut dense = vec![vec![0.0; lay.len()]; rows];
    for (r, c, v) in problem.equality_jacobian(&x) {
        dense[r][c] += v;
    }
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for c in 0..lay.len() {
        let (mut zp, mut zm) = (z.clone(), z.clone());
        zp[c] += h;
        zm[c] -= h;
        let (fp, fm) = (
            problem.equality_residuals(&lay.unflatten(&zp)),
            problem.equality_residuals(&lay.unflatten(&zm)),
        );
        for r in 0..rows {
            let numeric = (fp[r] - fm[r]) / (2.0 * h);
            worst = worst.max((numeric - dense[r][c]).abs() / (1.0 + numeric.abs()));
        }
    }
    assert!(worst < 1e-6, "largest relative Jacobian error {worst}");
}

#[test]
fn the_analytic_lagrangian_hessian_matches_differences_of_the_jacobian() {
    use kestrel::dmoc::settings::Objective;
    use kestrel::dmoc::so3xr3::{So3xr3Nlp, VariableLayout};
    use kestrel::optim::sqp::Nlp;
    let mut problem = So3xr3Problem::chapter3();
    problem.phases = 5;
    let lay = VariableLayout {
        phases: problem.phases,
    };
    let reference = load("dmoc_so3xr3_energy_ipopt.csv");
    let mut z: Vec<f64> = lay.flatten(&DiscreteTrajectory {
        rotation: reference.rotation[40..46].to_vec(),
        position: reference.position[40..46].to_vec(),
        angular_velocity: reference.angular_velocity[40..46].to_vec(),
        velocity: reference.velocity[40..46].to_vec(),
        controls: reference.controls[40..45].to_vec(),
    });
    for (i, v) in z.iter_mut().enumerate() {
        *v += 0.3 * ((i as f64 * 1.3).sin());
    }
    for objective in [Objective::Energy, Objective::Angvel] {
        let nlp = So3xr3Nlp {
            problem: &problem,
            objective,
            augmentation: 0.0,
        };
        let (n, m, p) = (nlp.variables(), nlp.equalities(), nlp.inequalities());
        let y: Vec<f64> = (0..m).map(|i| (i as f64 * 0.37).cos() * 3.0).collect();
        let mult: Vec<f64> = (0..p).map(|i| 1.0 + (i as f64 * 0.5).sin()).collect();
        // ∇L = ∇f + Jᵀy − Gᵀz, exactly; its central differences are the Hessian's columns.
        let grad_l = |x: &[f64]| {
            let mut g = nlp.gradient(x);
            for (r, c, v) in nlp.equality_jacobian(x) {
                g[c] += v * y[r];
            }
            for (r, c, v) in nlp.inequality_jacobian(x) {
                g[c] -= v * mult[r];
            }
            g
        };
        let mut dense = vec![vec![0.0; n]; n];
        for b in nlp.hessian_blocks(&z, &y, &mult) {
            for (i, &vi) in b.vars.iter().enumerate() {
                for (j, &vj) in b.vars.iter().enumerate() {
                    dense[vi][vj] += b.matrix[(i, j)];
                }
            }
        }
        let eps = 1e-6;
        let mut worst: f64 = 0.0;
        for c in 0..n {
            let (mut zp, mut zm) = (z.clone(), z.clone());
            zp[c] += eps;
            zm[c] -= eps;
            let (gp, gm) = (grad_l(&zp), grad_l(&zm));
            for r in 0..n {
                let numeric = (gp[r] - gm[r]) / (2.0 * eps);
                worst = worst.max((numeric - dense[r][c]).abs() / (1.0 + numeric.abs()));
            }
        }
        assert!(
            worst < 1e-6,
            "{objective:?}: largest relative Hessian error {worst}"
        );
    }
}

#[test]
fn the_reference_controls_resimulated_reproduce_the_reference_states() {
    let problem = So3xr3Problem::chapter3();
    for name in [
        "dmoc_so3xr3_energy_ipopt.csv",
        "dmoc_so3xr3_angvel_ipopt.csv",
    ] {
        let reference = load(name);
        let flown = problem.resimulate(&reference, &reference.controls);
        let mut worst: f64 = 0.0;
        for k in 0..=problem.phases {
            worst = worst
                .max((flown.position[k] - reference.position[k]).amax())
                .max((flown.velocity[k] - reference.velocity[k]).amax())
                .max((flown.angular_velocity[k] - reference.angular_velocity[k]).amax())
                .max((flown.rotation[k] - reference.rotation[k]).amax());
        }
        // IPOPT solved to ~1e-10; over 100 steps the states stay within 1e-8 (measured: 1e-9, 2e-9).
        eprintln!("{name}: re-simulated states within {worst:.2e}");
        assert!(
            worst < 1e-8,
            "{name}: re-simulated states differ by {worst}"
        );
        // And a wrong control is caught: one rotor 1 % off in one step moves the end point.
        let mut controls = reference.controls.clone();
        controls[10][0] *= 1.01;
        let off = problem.resimulate(&reference, &controls);
        assert!((off.position[problem.phases] - reference.position[problem.phases]).norm() > 1e-3);
    }
}

#[test]
fn sqp_with_clarabel_heads_for_the_ipopt_optimum() {
    use kestrel::dmoc::settings::Objective;
    use kestrel::dmoc::so3xr3::{So3xr3Nlp, VariableLayout};
    use kestrel::optim::sqp::{SqpSettings, SqpStatus, solve};
    let problem = So3xr3Problem::chapter3();
    let lay = VariableLayout {
        phases: problem.phases,
    };
    let nlp = So3xr3Nlp {
        problem: &problem,
        objective: Objective::Energy,
        augmentation: 10.0,
    };
    let settings = SqpSettings {
        max_iterations: 30,
        ..SqpSettings::default()
    };
    let guess = problem.initial_guess();
    let start = problem
        .equality_residuals(&guess)
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()));
    let r = solve(&nlp, &lay.flatten(&guess), &settings);
    assert!(
        matches!(r.status, SqpStatus::Solved | SqpStatus::MaxIterations),
        "{:?}",
        r.status
    );
    // From a guess that violates the dynamics by `start` to a nearly feasible, nearly optimal
    // trajectory (IPOPT: 96.871437) that keeps out of both spheres.
    assert!(
        start > 1e-2 && r.constraint_violation < 1e-4,
        "{start} → {}",
        r.constraint_violation
    );
    assert!(
        (r.objective - 96.871437).abs() / 96.871437 < 1e-2,
        "objective {}",
        r.objective
    );
    let x = lay.unflatten(&r.x);
    assert!(problem.obstacle_margins(&x).iter().all(|m| *m > -1e-4));
    let (lo, hi) = problem.control_bounds();
    assert!(
        x.controls
            .iter()
            .flat_map(|u| u.iter())
            .all(|u| *u >= lo - 1e-9 && *u <= hi + 1e-9)
    );
    // The objective falls once the constraints are nearly met.
    let tail: Vec<f64> = r.iterations.iter().skip(15).map(|i| i.objective).collect();
    assert!(tail.windows(2).all(|w| w[1] <= w[0] + 1e-9), "{tail:?}");
}

#[test]
fn the_ipopt_optimum_flies_in_the_simulator_close_to_its_plan() {
    let problem = So3xr3Problem::chapter3();
    let reference = load("dmoc_so3xr3_energy_ipopt.csv");
    let flown = problem.fly(&reference);
    // Measured: tracking error ≤ 2.7 cm, final error 1 mm, clearance −1.1 cm. The optimum touches both
    // spheres, so flown it grazes them by about the tracking error.
    assert!(flown.max_tracking_error_m < 0.05, "{flown:?}");
    assert!(flown.final_error_m < 0.05, "{flown:?}");
    assert!(
        flown.min_clearance_m > -flown.max_tracking_error_m,
        "{flown:?}"
    );
    // A straight line through the spheres is flown as well, and hits them: the check can fail.
    let guess = problem.initial_guess();
    assert!(problem.fly(&guess).min_clearance_m < -0.5);
}

/// The position of the path's closest approach to each sphere, relative to its centre.
/// The controls of `t`, re-simulated by the discrete dynamics from its first node, pass through
/// every one of its nodes (independent of the solver's own equations).
fn assert_resimulates(problem: &So3xr3Problem, t: &DiscreteTrajectory) {
    let flown = problem.resimulate(t, &t.controls);
    for k in 0..=problem.phases {
        let d = (flown.position[k] - t.position[k]).amax();
        assert!(d < 1e-8, "node {k}: re-simulated position differs by {d}");
    }
}

fn closest_offsets(problem: &So3xr3Problem, t: &DiscreteTrajectory) -> Vec<Vector3<f64>> {
    problem
        .obstacles
        .iter()
        .map(|o| {
            t.position
                .iter()
                .map(|p| p - o.center)
                .min_by(|a, b| a.norm().total_cmp(&b.norm()))
                .unwrap_or_else(Vector3::zeros)
        })
        .collect()
}

#[test]
fn the_on_group_sqp_started_at_the_ipopt_optima_stays_there() {
    use kestrel::dmoc::on_group::{self, GroupSqpSettings};
    use kestrel::dmoc::settings::Objective;
    use kestrel::optim::sqp::SqpStatus;
    let problem = So3xr3Problem::chapter3();
    for (name, objective, ipopt) in [
        ("dmoc_so3xr3_energy_ipopt.csv", Objective::Energy, 96.871437),
        ("dmoc_so3xr3_angvel_ipopt.csv", Objective::Angvel, 0.060845),
    ] {
        let reference = load(name);
        let r = on_group::solve(
            &problem,
            objective,
            &reference,
            &GroupSqpSettings::default(),
        );
        assert_eq!(r.status, SqpStatus::Solved, "{name}");
        assert!(
            r.iterations.len() <= 4,
            "{name}: {} iterations",
            r.iterations.len()
        );
        assert!(
            r.constraint_violation <= 1e-8,
            "{name}: {}",
            r.constraint_violation
        );
        // IPOPT's figures have 6 decimals; the reference itself is feasible to 1e-8 only.
        assert!(
            (r.objective - ipopt).abs() <= 1e-6 * ipopt.max(1.0),
            "{name}: {} vs {ipopt}",
            r.objective
        );
    }
}

#[test]
fn the_on_group_sqp_converges_from_the_straight_line_to_a_verified_optimum() {
    use kestrel::dmoc::on_group::{self, GroupSqpSettings, flat_violation};
    use kestrel::dmoc::settings::Objective;
    use kestrel::optim::sqp::SqpStatus;
    let problem = So3xr3Problem::chapter3();
    let r = on_group::solve(
        &problem,
        Objective::Energy,
        &problem.initial_guess(),
        &GroupSqpSettings::default(),
    );
    assert_eq!(r.status, SqpStatus::Solved);
    assert!(
        r.iterations.len() <= 20,
        "{} iterations",
        r.iterations.len()
    );
    assert!(r.kkt_residual <= 1e-8 && r.constraint_violation <= 1e-8);
    assert_eq!(
        flat_violation(&problem, &r.trajectory),
        r.constraint_violation
    );
    // Independent of the on-group equations: the 9-entry residuals, and the controls re-simulated.
    assert_resimulates(&problem, &r.trajectory);
    // It is the mirror image of IPOPT's optimum (the problem is nearly symmetric about the middle
    // of the flight: the spheres' centres add up to the goal): IPOPT passes above both spheres,
    // this solution below both, with an energy 1.3e-5 higher.
    let ours = closest_offsets(&problem, &r.trajectory);
    let theirs = closest_offsets(&problem, &load("dmoc_so3xr3_energy_ipopt.csv"));
    for (o, t) in ours.iter().zip(&theirs) {
        assert!((o.norm() - 1.5).abs() < 1e-6, "touches the sphere");
        assert!(o.z < 0.0 && t.z > 0.0);
    }
    assert!((r.objective - 96.872739).abs() < 1e-5, "{}", r.objective);
    let check = problem.fly(&r.trajectory);
    assert!(check.max_tracking_error_m < 0.05 && check.final_error_m < 0.01);
    // The angular-velocity objective converges too (to a local optimum above IPOPT's).
    let a = on_group::solve(
        &problem,
        Objective::Angvel,
        &problem.initial_guess(),
        &GroupSqpSettings::default(),
    );
    assert_eq!(a.status, SqpStatus::Solved);
    assert!(a.constraint_violation <= 1e-8);
}

/// The mission's boxes and cylinders as signed-distance rows, checked with parry's distances (not the
/// closed form the rows use).
#[test]
fn dmoc_keeps_clear_of_a_box_and_a_cylinder_by_their_signed_distance() {
    use kestrel::dmoc::on_group::{self, GroupSqpSettings};
    use kestrel::dmoc::settings::Objective;
    use kestrel::dmoc::so3xr3::ShapeObstacle;
    use kestrel::geometry::shapes::Shape;
    use kestrel::optim::sqp::SqpStatus;
    let mission =
        kestrel::mission::load(&crate::support::repo().join("missions/dmoc_box_and_cylinder.toml"))
            .expect("mission");
    let agent = &mission.agents[0];
    let shaped: Vec<ShapeObstacle> = mission
        .world
        .obstacles
        .iter()
        .map(|o| ShapeObstacle {
            shape: o.shape,
            margin: agent.safety_radius,
        })
        .collect();
    assert!(matches!(shaped[0].shape, Shape::Box { .. }));
    assert!(matches!(shaped[1].shape, Shape::Cylinder { .. }));
    let problem = So3xr3Problem {
        obstacles: Vec::new(),
        shaped,
        ..So3xr3Problem::chapter3()
    };
    for continuation in [false, true] {
        let settings = GroupSqpSettings::default();
        let r = if continuation {
            on_group::solve_by_continuation(
                &problem,
                Objective::Energy,
                &problem.initial_guess(),
                &settings,
                &on_group::CONTINUATION_SCALES,
            )
        } else {
            on_group::solve(
                &problem,
                Objective::Energy,
                &problem.initial_guess(),
                &settings,
            )
        };
        assert_eq!(r.status, SqpStatus::Solved, "continuation {continuation}");
        // Interior-point iterations are single Newton steps: more of them, each far cheaper.
        let interior = r.iterations.iter().filter(|i| i.interior_point).count();
        let sqp = r.iterations.len() - interior;
        assert!(interior <= 60 && sqp <= 30, "{interior} + {sqp} iterations");
        assert!(r.kkt_residual <= 1e-8 && r.constraint_violation <= 1e-8);
        // Every interior node keeps the margin from both shapes, and both constrain the optimum.
        for o in &problem.shaped {
            let (pose, shape) = o.shape.parry();
            let distances: Vec<f64> = (1..problem.phases)
                .map(|k| {
                    let p = nalgebra::Point3::from(r.trajectory.position[k]);
                    shape.distance_to_point(&pose, &p, true)
                })
                .collect();
            let closest = distances.iter().copied().fold(f64::INFINITY, f64::min);
            assert!(closest >= o.margin - 1e-8, "{closest}");
            assert!(
                closest <= o.margin + 1e-6,
                "{:?} is not active: {closest}",
                o.shape
            );
        }
        assert_resimulates(&problem, &r.trajectory);
        let check = problem.fly(&r.trajectory);
        assert!(
            check.min_clearance_m > 0.0 && check.final_error_m < 0.01,
            "{check:?}"
        );
    }
}

#[test]
fn kestrel_dmoc_flies_a_box_world_by_signed_distance_and_through_a_corridor() {
    let mission = crate::support::repo().join("missions/thesis_two_agents.toml");
    let mission = mission.to_str().expect("utf-8 path");
    let direct = crate::support::run_ok(&["dmoc", mission, "--to", "r4", "--json"]);
    let report: serde_json::Value = serde_json::from_slice(&direct.stdout).expect("json");
    assert_eq!(report["status"], "solved", "{report:#}");
    assert!(
        report["flown"]["min_clearance_m"]
            .as_f64()
            .expect("clearance")
            > 0.0
    );
    // The 9-entry form has sphere rows only: Clarabel refuses the boxes and says what to use.
    let refused = crate::support::run(&["dmoc", mission, "--qp", "clarabel"]);
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--qp riccati"));
    let dir = tempfile::tempdir().expect("tempdir");
    let rrd = dir.path().join("dmoc.rrd");
    let out = crate::support::run_ok(&[
        "dmoc",
        mission,
        "--corridor",
        "--to",
        "r4",
        "--json",
        "-o",
        rrd.to_str().expect("utf-8 path"),
    ]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(report["status"], "solved", "{report:#}");
    assert_eq!(report["corridor"], true);
    assert!(report["constraint_violation"].as_f64().expect("violation") <= 1e-8);
    let flown = &report["flown"];
    assert!(
        flown["min_clearance_m"].as_f64().expect("clearance") > 0.0,
        "{report:#}"
    );
    assert!(flown["final_error_m"].as_f64().expect("final error") < 0.05);
    let contents = crate::support::read_rrd(&rrd);
    assert!(
        contents
            .recording_entities
            .contains("/agents/uav1/dmoc/trajectory")
    );
}

#[test]
fn kestrel_dmoc_optimizes_the_final_time_and_flies_the_result_at_that_time() {
    let repo = crate::support::repo();
    let text =
        std::fs::read_to_string(repo.join("missions/dmoc_two_obstacles.toml")).expect("mission");
    let spec = repo.join("specs/reach_goal.ltl");
    let text = text
        .replace(
            "task_file = \"../specs/reach_goal.ltl\"",
            &format!("task_file = {:?}", spec.to_str().expect("utf-8 path")),
        )
        .replace(
            "transcription = \"so3xr3\"",
            "transcription = \"so3xr3\"\nfree_final_time = true",
        );
    assert!(text.contains("free_final_time = true"));
    let dir = tempfile::tempdir().expect("tempdir");
    let mission = dir.path().join("free_time.toml");
    std::fs::write(&mission, text).expect("write");
    let out = crate::support::run_ok(&["dmoc", mission.to_str().expect("utf-8"), "--json"]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(report["status"], "solved", "{report:#}");
    let t = report["duration_s"].as_f64().expect("duration");
    assert!(t > 2.9 && t < 5.8, "T* = {t}");
    let nominal = report["final_time_search"][0]["objective"]
        .as_f64()
        .expect("first evaluation");
    assert!(report["objective"].as_f64().expect("objective") < nominal);
    // Flown at T*, not at the nominal 5.8 s: the vehicle tracks it and ends at the goal.
    let flown = &report["flown"];
    assert!(
        flown["max_tracking_error_m"].as_f64().expect("tracking") < 0.3,
        "{flown}"
    );
    assert!(
        flown["final_error_m"].as_f64().expect("final") < 0.01,
        "{flown}"
    );
}

#[test]
fn the_angular_velocity_optimum_without_active_obstacles_is_found_and_certified() {
    use kestrel::dmoc::on_group::{self, GroupSqpSettings};
    use kestrel::dmoc::settings::Objective;
    use kestrel::optim::sqp::SqpStatus;
    // With spheres too small to matter, the controls carry no cost and sit on their bounds: a
    // degenerate optimum. IPOPT's 0.060845 (which keeps ≥ 1.7 m from the full spheres) is its value.
    let mut problem = So3xr3Problem::chapter3();
    for o in &mut problem.obstacles {
        o.radius = 0.075;
    }
    let r = on_group::solve(
        &problem,
        Objective::Angvel,
        &problem.initial_guess(),
        &GroupSqpSettings::default(),
    );
    assert_eq!(
        r.status,
        SqpStatus::Solved,
        "{} iterations",
        r.iterations.len()
    );
    assert!(
        r.iterations.len() <= 40,
        "{} iterations",
        r.iterations.len()
    );
    assert!(r.constraint_violation <= 1e-8);
    assert!((r.objective - 0.060845).abs() < 2e-6, "{}", r.objective);
}

#[test]
fn continuation_in_the_spheres_size_reaches_the_ipopt_optima() {
    use kestrel::dmoc::on_group::{self, GroupMethod, GroupSqpSettings};
    use kestrel::dmoc::settings::Objective;
    use kestrel::optim::sqp::SqpStatus;
    let problem = So3xr3Problem::chapter3();
    for method in [GroupMethod::InteriorPoint, GroupMethod::Sqp] {
        for (objective, ipopt) in [
            (Objective::Energy, 96.871437),
            (Objective::Angvel, 0.060845),
        ] {
            let r = on_group::solve_by_continuation(
                &problem,
                objective,
                &problem.initial_guess(),
                &GroupSqpSettings {
                    method,
                    ..GroupSqpSettings::default()
                },
                &on_group::CONTINUATION_SCALES,
            );
            assert_eq!(r.status, SqpStatus::Solved, "{method:?} {objective:?}");
            assert!(r.constraint_violation <= 1e-8 && r.kkt_residual <= 1e-8);
            // Each method on its own: the interior point needed no SQP fallback (the SQP only
            // refines a stage whose start is already feasible: the angular-velocity optimum keeps
            // 1.7 m from the full spheres, so the small spheres' solution is feasible for them).
            let sqp = r.iterations.iter().filter(|i| !i.interior_point).count();
            match method {
                GroupMethod::InteriorPoint => assert!(sqp <= 4, "{objective:?}: {sqp}"),
                GroupMethod::Sqp => assert_eq!(sqp, r.iterations.len()),
            }
            // IPOPT's figures have 6 decimals: the same optimum to all of them.
            assert!(
                (r.objective - ipopt).abs() < 5e-7,
                "{method:?} {objective:?}: {} vs IPOPT {ipopt}",
                r.objective
            );
        }
    }
    // The energy optimum is IPOPT's own: above both spheres, as in the reference.
    let r = on_group::solve_by_continuation(
        &problem,
        Objective::Energy,
        &problem.initial_guess(),
        &GroupSqpSettings::default(),
        &on_group::CONTINUATION_SCALES,
    );
    let reference = load("dmoc_so3xr3_energy_ipopt.csv");
    let worst = (0..=problem.phases)
        .map(|k| (r.trajectory.position[k] - reference.position[k]).norm())
        .fold(0.0f64, f64::max);
    assert!(worst < 1e-4, "{worst} m from IPOPT's trajectory");
}

/// A sphere centred exactly on the straight line (#20): at the middle node of the guess the row
/// |p − c|² ≥ r² has a zero gradient. A continuation stage that starts deep inside the sphere, where
/// its QP fails, is preceded by one halfway; the result is an optimum at least as good as IPOPT's
/// (76.1023, 68 iterations), verified by re-simulating its controls and flying it.
#[test]
fn a_sphere_centred_on_the_straight_line_is_solved_by_continuation() {
    use kestrel::dmoc::on_group::{self, GroupSqpSettings};
    use kestrel::dmoc::settings::Objective;
    use kestrel::optim::sqp::SqpStatus;
    let problem = So3xr3Problem {
        duration: 4.5,
        goal: Vector3::new(6.0, 8.0, 3.0),
        obstacles: vec![SphereObstacle {
            center: Vector3::new(3.0, 4.0, 1.5),
            radius: 1.5,
        }],
        ..So3xr3Problem::chapter3()
    };
    let guess = problem.initial_guess();
    let middle = guess.position[problem.phases / 2];
    assert!(
        (middle - problem.obstacles[0].center).norm() < 1e-9,
        "the guess passes through the centre"
    );
    let r = on_group::solve_by_continuation(
        &problem,
        Objective::Energy,
        &guess,
        &GroupSqpSettings::default(),
        &on_group::CONTINUATION_SCALES,
    );
    assert_eq!(r.status, SqpStatus::Solved, "{:?}", r.qp_error);
    assert!(r.constraint_violation <= 1e-8 && r.kkt_residual <= 1e-8);
    assert!(
        r.objective <= 76.102344 * (1.0 + 1e-6),
        "{} is worse than IPOPT's 76.1023",
        r.objective
    );
    assert_resimulates(&problem, &r.trajectory);
    for k in 0..=problem.phases {
        let out = (r.trajectory.position[k] - problem.obstacles[0].center).norm();
        assert!(out >= 1.5 - 1e-8, "node {k} is {out} m from the centre");
    }
    let check = problem.fly(&r.trajectory);
    assert!(check.max_tracking_error_m < 0.05 && check.final_error_m < 0.01);
}

/// `kestrel bench dmoc --random`'s first 100 problems against IPOPT's results on the same problems
/// (tests/data/reference/dmoc_random_ipopt.csv, from tests/tools/dmoc_crosscheck.py): every one is
/// solved to 1e-8 and reaches IPOPT's optimum to 1e-6 relative or a better one (issue #20's target;
/// the continuation from 5 % of the radii stopped 0.026 % above it on seed 69). A wrong
/// transcription or solver would miss these values.
#[test]
fn the_random_problems_are_all_solved_at_or_near_ipopts_optima() {
    use kestrel::bench::dmoc_random::random_problem;
    use kestrel::dmoc::on_group::{self, GroupSqpSettings};
    use kestrel::dmoc::settings::Objective;
    use kestrel::optim::sqp::SqpStatus;
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/reference/dmoc_random_ipopt.csv"),
    )
    .expect("the IPOPT results");
    let mut rows = 0;
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        let seed: u64 = fields[0].parse().expect("seed");
        let ipopt: f64 = fields[2].parse().expect("objective");
        let problem = random_problem(seed);
        let r = on_group::solve_by_continuation(
            &problem,
            Objective::Energy,
            &problem.initial_guess(),
            &GroupSqpSettings::default(),
            &on_group::CONTINUATION_SCALES,
        );
        assert_eq!(r.status, SqpStatus::Solved, "seed {seed}: {:?}", r.qp_error);
        assert!(
            r.constraint_violation <= 1e-8 && r.kkt_residual <= 1e-8,
            "seed {seed}"
        );
        assert!(
            r.objective <= ipopt * (1.0 + 1e-6),
            "seed {seed}: {} against IPOPT's {ipopt}",
            r.objective
        );
        rows += 1;
    }
    assert_eq!(rows, 100);
}
