//! The `so3xr3` transcription against the IPOPT optimum of the chapter-3 benchmark
//! (tests/data/reference, copied from shared/reference): the reference satisfies our equations and
//! bounds to IPOPT's tolerance, touches both obstacles, and has the reported objectives — an
//! independent check that the transcription is written exactly as specified.

use nalgebra::{Matrix3, Vector3, Vector4};

use kestrel::motion::dmoc::{So3xr3Problem, Trajectory};

fn load(name: &str) -> Trajectory {
    let text = std::fs::read_to_string(
        crate::support::repo()
            .join("tests/data/reference")
            .join(name),
    )
    .expect("reference");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).expect("column");
    let mut t = Trajectory {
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
    use kestrel::motion::dmoc::Layout;
    let mut problem = So3xr3Problem::chapter3();
    problem.phases = 6;
    let lay = Layout {
        phases: problem.phases,
    };
    // A generic point: the reference's first nodes, perturbed.
    let reference = load("dmoc_so3xr3_energy_ipopt.csv");
    let mut z: Vec<f64> = lay.flatten(&Trajectory {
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
