//! The recording of one DMOC solve (`kestrel dmoc -o`): the world, the optimized path, the vehicle's
//! pose and rotor speeds at every node on `sim_time`, and the convergence on `sqp_iteration`.

use std::path::Path;

use rerun::{LineStrips3D, Scalars, SeriesLines, TimeCell, Transform3D};

use super::blueprint::{Blueprint, Layout as View, ViewKind};
use super::{RecordError, RrdWriter, scene};
use crate::dmoc::so3xr3::{CONTROL_SCALE, DiscreteTrajectory, So3xr3Problem};
use crate::mission::Mission;
use crate::optim::sqp::SqpIteration;

/// Records the solve: the world, the optimized path, the vehicle's pose and rotor speeds at every node
/// on `sim_time`, and the solver's convergence on the `sqp_iteration` sequence.
pub fn record_dmoc(
    mission: &Mission,
    problem: &So3xr3Problem,
    x: &DiscreteTrajectory,
    iterations: &[SqpIteration],
    path: &Path,
) -> Result<(), RecordError> {
    let mut rec = RrdWriter::create(path, &format!("dmoc-{}", mission.name), "dmoc")?;
    rec.set_recording_name(&format!("{} — DMOC", mission.name))?;
    rec.send_blueprint(&Blueprint::new(View::horizontal(
        "kestrel",
        vec![
            scene::world_view(&[]),
            View::vertical(
                "Series",
                vec![
                    View::view(
                        ViewKind::TimeSeries,
                        "Rotor speeds (rpm)",
                        &format!(
                            "/agents/{}/rotors",
                            mission.agents.first().map_or("agent", |a| a.name.as_str())
                        ),
                    ),
                    View::view(ViewKind::TimeSeries, "Convergence", "/dmoc/convergence"),
                ],
                None,
            ),
        ],
        Some(vec![3.0, 2.0]),
    )))?;
    scene::log_world(&mut rec, mission)?;
    // The convergence first: the viewer then opens on `sim_time`, the timeline logged last.
    for (name, label) in [
        ("objective", "objective"),
        ("violation", "log10 constraint violation"),
        ("kkt", "log10 KKT residual"),
    ] {
        rec.log_static(
            format!("dmoc/convergence/{name}"),
            &SeriesLines::new().with_names([label]),
        )?;
    }
    for (i, it) in iterations.iter().enumerate() {
        let at = [("sqp_iteration", TimeCell::from_sequence(i as i64))];
        rec.log_at(
            "dmoc/convergence/objective",
            &at,
            &Scalars::single(it.objective),
        )?;
        rec.log_at(
            "dmoc/convergence/violation",
            &at,
            &Scalars::single(it.constraint_violation.max(1e-16).log10()),
        )?;
        rec.log_at(
            "dmoc/convergence/kkt",
            &at,
            &Scalars::single(it.kkt_residual.max(1e-16).log10()),
        )?;
    }
    let f32x3 = |v: &nalgebra::Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
    let agent = mission.agents.first().map_or("agent", |a| a.name.as_str());
    if let Some(a) = mission.agents.first() {
        scene::log_quadrotor_marker(
            &mut rec,
            &format!("agents/{agent}/body"),
            a.vehicle.arm_length as f32,
            scene::rgba(scene::AGENT_COLORS[0]),
        )?;
    }
    rec.log_static(
        format!("agents/{agent}/dmoc/trajectory"),
        &LineStrips3D::new([x.position.iter().map(f32x3).collect::<Vec<_>>()])
            .with_radii([0.03])
            .with_colors([scene::rgba([40, 220, 120, 255])]),
    )?;
    let h = problem.step();
    for (k, (r, p)) in x.rotation.iter().zip(&x.position).enumerate() {
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(
            &nalgebra::Rotation3::from_matrix_unchecked(*r),
        );
        rec.log_sim(
            format!("agents/{agent}/body"),
            k as f64 * h,
            &Transform3D::from_translation_rotation(
                f32x3(p),
                rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
            ),
        )?;
    }
    for i in 0..4 {
        rec.log_static(
            format!("agents/{agent}/rotors/{}", i + 1),
            &SeriesLines::new().with_names([format!("rotor {} (rpm)", i + 1)]),
        )?;
        for (k, u) in x.controls.iter().enumerate() {
            rec.log_sim(
                format!("agents/{agent}/rotors/{}", i + 1),
                k as f64 * h,
                &Scalars::single((u[i] * CONTROL_SCALE).sqrt()),
            )?;
        }
    }
    rec.finish()?;
    Ok(())
}
