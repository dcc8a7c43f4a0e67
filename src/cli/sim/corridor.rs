//! `kestrel sim --corridor`: a corridor (and those joined after it) flown by the camera alone,
//! printed and recorded.

use super::*;

/// `kestrel sim --corridor`: the corridor (and those joined after it) flown by the camera.
pub(super) fn fly_corridor(
    args: &Args,
    mission: &kestrel::mission::Mission,
    index: usize,
    agent: &kestrel::mission::Agent,
    name: &str,
    controller: ControllerKind,
) -> Status {
    use kestrel::servo::fly_corridors;
    let corridors = &mission.world.corridors;
    let Some(first) = corridors.iter().position(|c| c.name == name) else {
        let known: Vec<&str> = corridors.iter().map(|c| c.name.as_str()).collect();
        return usage_error(if known.is_empty() {
            format!(
                "the mission has no corridors (add [[world.corridors]]), so none is called `{name}`"
            )
        } else {
            format!(
                "no corridor `{name}` in the mission; it has: {}",
                known.join(", ")
            )
        });
    };
    let legs = mission.world.corridor_chain(first);
    let c = legs[0];
    if !args.offset.is_finite() || args.offset.abs() >= c.width / 2.0 {
        return usage_error(format!(
            "--offset {} m puts the start outside corridor `{name}` (half-width {} m)",
            args.offset,
            c.width / 2.0
        ));
    }
    if !args.heading.is_finite() || args.heading.abs() >= 80.0 {
        return usage_error("--heading must be within ±80° of the corridor's axis");
    }
    let settings = SimSettings {
        controller,
        seed: mission.planner.seed,
        ..SimSettings::default()
    };
    let time_limit = args
        .duration
        .unwrap_or_else(|| kestrel::servo::corridors_time_limit(&legs, &mission.planner.servo));
    let start = c.point(0.0, args.offset);
    let yaw = c.heading() + args.heading.to_radians();
    let mut vehicle = Vehicle::hovering(agent.vehicle.clone(), settings, start, yaw);
    let out = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}-{}-{name}.rrd", mission.name, agent.name)));
    let title = RecordingTitle {
        stream: "sim",
        recording_id: format!("sim-{}-{}-{name}", mission.name, agent.name),
        name: format!("{} — {} along {name}", mission.name, agent.name),
    };
    let mut result = None;
    let written = write_recording(
        &out,
        &title,
        &record::corridor::corridor_blueprint(&agent.name),
        mission,
        |rec| {
            let axis: Vec<_> = legs.iter().flat_map(|l| [l.entry, l.exit]).collect();
            let color = record::scene::AGENT_COLORS[index % record::scene::AGENT_COLORS.len()];
            let mut flight = record::flight::FlightRecorder::new(rec, &agent.name, &axis, color)?;
            let mut camera =
                record::corridor::CorridorRecorder::new(rec, &agent.name, &agent.camera, 10.0)?;
            let mut failed = Ok(());
            let mut on_frame = |sample: &kestrel::dynamics::sim::Sample,
                                frame: &kestrel::vision::Frame,
                                controls: &_,
                                truth| {
                if failed.is_ok() {
                    failed = camera
                        .record(rec, sample.time, frame, controls, truth)
                        .and_then(|()| flight.record(rec, sample, &sample.state.position));
                }
            };
            let flown = fly_corridors(
                &mut vehicle,
                &legs,
                &agent.camera,
                &mission.planner.servo,
                mission.planner.seed,
                time_limit,
                &|p| mission.world.clearance(p),
                &mut on_frame,
            );
            failed?;
            flight.flush(rec)?;
            result = Some(flown);
            Ok(())
        },
    );
    if let Err(e) = written {
        return usage_error(e);
    }
    let Some(f) = result else {
        return usage_error("the flight did not run");
    };
    let converged = f
        .converged_after_s
        .map_or("never".to_string(), |t| format!("after {t:.1} s"));
    println!(
        "{} flew {} by the camera from {:+.2} m, {:+.1}°: {}; converged (|y| < 2 cm, |ψ| < 1°) {converged}; \
         RMS lateral after {}; {} |y| {:.3} m, |ψ| {:.2}°; min clearance {:.3} m{}; {} of {} frames with features; wrote {}",
        agent.name,
        legs.iter()
            .map(|l| l.name.as_str())
            .collect::<Vec<_>>()
            .join(" → "),
        args.offset,
        args.heading,
        if f.completed {
            "reached the exit"
        } else {
            "did NOT reach the exit"
        },
        f.rms_lateral_m.map_or("–".into(), |r| format!("{r:.4} m")),
        if f.completed {
            "at the exit"
        } else {
            "where it stopped"
        },
        f.final_lateral_m,
        f.final_heading_rad.to_degrees(),
        f.min_clearance_m,
        if f.wall_contact {
            " (WALL CONTACT)"
        } else {
            ""
        },
        f.frames_with_features,
        f.frames,
        out.display()
    );
    if let Some(why) = &f.failure {
        eprintln!("the simulator failed: {why}");
    }
    if let Some(limit) = &f.time_limit {
        eprintln!("{limit}");
    }
    if f.completed && !f.wall_contact && f.failure.is_none() {
        Status::SUCCESS
    } else {
        Status::FAILURE
    }
}
