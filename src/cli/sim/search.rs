//! `kestrel sim` of an MF-BUG2 agent: its search flown alone, printed and recorded.

use super::*;

/// `kestrel sim` of an `mf_bug2` agent: its search through the building, alone.
pub(super) fn fly_search(
    args: &Args,
    mission: &kestrel::mission::Mission,
    index: usize,
    agent: &kestrel::mission::Agent,
    controller: ControllerKind,
) -> Status {
    use kestrel::mf_bug2::fly_building;
    let Some(task) = agent.bug2() else {
        return usage_error("the agent does not navigate by MF-BUG2");
    };
    let time_limit = args.duration.unwrap_or(600.0);
    let settings = SimSettings {
        controller,
        seed: mission.planner.seed,
        ..SimSettings::default()
    };
    let mut vehicle = Vehicle::hovering(agent.vehicle.clone(), settings, agent.start, agent.yaw);
    let out = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}-{}-search.rrd", mission.name, agent.name)));
    let title = RecordingTitle {
        stream: "sim",
        recording_id: format!("sim-{}-{}-search", mission.name, agent.name),
        name: format!("{} — {} searching", mission.name, agent.name),
    };
    let seed = kestrel::seed::derive_seed(mission.planner.seed, &agent.name, "sensors");
    let mut result = None;
    let written = write_recording(
        &out,
        &title,
        &record::bug2::bug2_blueprint(&agent.name),
        mission,
        |rec| {
            let color = record::scene::AGENT_COLORS[index % record::scene::AGENT_COLORS.len()];
            let mut flight = record::flight::FlightRecorder::new(rec, &agent.name, &[], color)?;
            let mut recorder = record::bug2::Bug2Recorder::new(
                rec,
                &agent.name,
                &mission.world.building,
                task,
                2.0,
            )?;
            let mut failed = Ok(());
            let mut step = 0u64;
            let mut on_step = |v: &Vehicle,
                               pilot: &kestrel::mf_bug2::Pilot,
                               notes: &[kestrel::mf_bug2::Note]| {
                step += 1;
                if failed.is_ok() {
                    failed = recorder.record(rec, v.time(), pilot, &mission.world.building, notes);
                }
                if failed.is_ok() && step.is_multiple_of(10) {
                    let reference = pilot.carrot();
                    failed = flight.record(rec, &v.sample(), &reference);
                }
            };
            let flown = fly_building(
                &mut vehicle,
                &mission.world,
                task,
                &mission.planner.bug2,
                seed,
                time_limit,
                &|_| Vec::new(),
                &mut on_step,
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
    let outcome = f.outcome.as_ref().map_or_else(
        || format!("not done within {time_limit} s"),
        |o| o.name().to_string(),
    );
    println!(
        "{} searched {} by MF-BUG2: {outcome}{}; path {:.1} m, time {:.1} s, floors visited {}, hit points {}, min clearance {:.3} m{}; wrote {}",
        agent.name,
        mission.name,
        if f.success { " (success)" } else { "" },
        f.path_m,
        f.duration_s,
        f.floors_visited,
        f.hits,
        f.min_clearance_m,
        if f.contact { " (CONTACT)" } else { "" },
        out.display()
    );
    if let Some(why) = &f.failure {
        eprintln!("the simulator failed: {why}");
    }
    if f.success {
        Status::SUCCESS
    } else {
        Status::FAILURE
    }
}
