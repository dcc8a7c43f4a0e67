//! `kestrel bench lgvi`: a torque-free rigid body with non-symmetric inertia tumbling about its
//! intermediate axis for 10⁶ steps, integrated by the LGVI and by RK4 at the same step.

use std::time::Instant;

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::dynamics::lgvi::{Lgvi, LgviSettings, rk4_step};
use crate::dynamics::rigid_body::{Wrench, tumbling_body};

/// The figures of one integrator.
#[derive(Debug, Clone, Serialize)]
pub struct IntegratorRow {
    pub integrator: &'static str,
    pub steps: u64,
    pub step_s: f64,
    pub max_rel_energy_error: f64,
    pub final_rel_energy_error: f64,
    pub max_momentum_error: f64,
    pub max_orthogonality_error: f64,
    pub steps_per_s: f64,
}

fn free(_: &Matrix3<f64>, _: &Vector3<f64>) -> Wrench {
    Wrench::default()
}

/// Runs both integrators for `steps` steps of `h` seconds.
pub fn run(steps: u64, h: f64) -> Vec<IntegratorRow> {
    let (body, s0) = tumbling_body();
    let e0 = body.kinetic_energy(&s0);
    let pi0 = body.spatial_angular_momentum(&s0);
    let lgvi = Lgvi::new(body, LgviSettings::new(h));
    let inv = body.inertia.try_inverse().unwrap_or_else(Matrix3::identity);
    let mut rows = Vec::new();
    for name in ["lgvi", "rk4"] {
        let mut s = s0;
        let (mut max_e, mut max_pi, mut max_orth) = (0.0f64, 0.0f64, 0.0f64);
        let started = Instant::now();
        let mut done = 0;
        for _ in 0..steps {
            s = if name == "lgvi" {
                match lgvi.step(&s, &free) {
                    Ok(next) => next,
                    Err(_) => break,
                }
            } else {
                rk4_step(&body, &inv, &s, h, &free)
            };
            done += 1;
            max_e = max_e.max(((body.kinetic_energy(&s) - e0) / e0).abs());
            max_pi = max_pi.max((body.spatial_angular_momentum(&s) - pi0).norm());
            max_orth = max_orth.max(s.orthogonality_error());
        }
        let elapsed = started.elapsed().as_secs_f64();
        rows.push(IntegratorRow {
            integrator: name,
            steps: done,
            step_s: h,
            max_rel_energy_error: max_e,
            final_rel_energy_error: ((body.kinetic_energy(&s) - e0) / e0).abs(),
            max_momentum_error: max_pi,
            max_orthogonality_error: max_orth,
            steps_per_s: done as f64 / elapsed.max(1e-9),
        });
    }
    rows
}
